//! The PPO update (clipped surrogate, clipped value loss, entropy bonus, global grad-norm
//! clip, adaptive-KL learning rate), as rsl_rl runs it.

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use super::config::PpoConfig;
use super::grad_clip::clip_global_grad_norm;
use super::storage::Rollout;
use crate::models::ActorCritic;

/// Means over the minibatches of one update.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PpoStats {
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub kl: f64,
    pub grad_norm: f64,
    /// The learning rate after the update's adaptations.
    pub learning_rate: f64,
}

pub struct Ppo {
    pub config: PpoConfig,
    pub optimizer: ModuleOptimizer,
    pub learning_rate: f64,
}

/// Rows `ids` of a row-major buffer of width `width`.
pub fn gather_rows(data: &[f32], width: usize, ids: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(ids.len() * width);
    for &i in ids {
        out.extend_from_slice(&data[i * width..(i + 1) * width]);
    }
    out
}

pub fn tensor2(data: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data, [rows, cols]), device)
}

pub fn tensor1(data: Vec<f32>, device: &Device) -> Tensor<1> {
    let n = data.len();
    Tensor::from_data(TensorData::new(data, [n]), device)
}

/// Normalizes the advantages to zero mean and unit std over the whole batch.
pub fn normalize_advantages(advantages: &mut [f32]) {
    let n = advantages.len() as f64;
    let mean = advantages.iter().map(|&a| a as f64).sum::<f64>() / n;
    let var = advantages.iter().map(|&a| (a as f64 - mean).powi(2)).sum::<f64>() / n;
    let std = var.sqrt() + 1e-8;
    advantages
        .iter_mut()
        .for_each(|a| *a = ((*a as f64 - mean) / std) as f32);
}

impl Ppo {
    pub fn new(config: &PpoConfig) -> Self {
        Self {
            config: config.clone(),
            optimizer: AdamConfig::new().with_epsilon(config.adam_epsilon as f32).init(),
            learning_rate: config.learning_rate,
        }
    }

    /// rsl_rl's adaptive schedule: ÷1.5 when KL > 2·target, ×1.5 when 0 < KL < target/2.
    fn adapt_learning_rate(&mut self, kl: f64) {
        let c = &self.config;
        if kl > 2.0 * c.desired_kl {
            self.learning_rate = (self.learning_rate / 1.5).max(c.min_lr);
        } else if kl > 0.0 && kl < 0.5 * c.desired_kl {
            self.learning_rate = (self.learning_rate * 1.5).min(c.max_lr);
        }
    }

    /// `epochs` passes over `minibatches` shuffled minibatches of the rollout.
    pub fn update(
        &mut self,
        mut model: ActorCritic,
        rollout: &Rollout,
        device: &Device,
        rng: &mut ChaCha8Rng,
    ) -> (ActorCritic, PpoStats) {
        let c = self.config.clone();
        let n = rollout.len();
        let size = n / c.minibatches;
        let (d_in, d_act) = (rollout.d_input, rollout.d_action);
        let old_std = tensor1(rollout.std.clone(), device).unsqueeze_dim::<2>(0);
        let mut sums = PpoStats::default();
        let mut count = 0.0;
        let mut order: Vec<usize> = (0..n).collect();
        for _ in 0..c.epochs {
            order.shuffle(rng);
            for ids in order.chunks_exact(size.max(1)).take(c.minibatches) {
                let b = ids.len();
                let pick = |data: &[f32]| ids.iter().map(|&i| data[i]).collect::<Vec<f32>>();
                let inputs = tensor2(gather_rows(&rollout.inputs, d_in, ids), b, d_in, device);
                let actions = tensor2(gather_rows(&rollout.actions, d_act, ids), b, d_act, device);
                let old_mean = tensor2(gather_rows(&rollout.means, d_act, ids), b, d_act, device);
                let old_log_prob = tensor1(pick(&rollout.log_probs), device);
                let old_value = tensor1(pick(&rollout.values), device);
                let advantage = tensor1(pick(&rollout.advantages), device);
                let target = tensor1(pick(&rollout.returns), device);

                let mean = model.action_mean(inputs.clone());
                let value = model.value(inputs);
                let log_std = model.log_std.val();

                // KL(π_old ‖ π) of diagonal Gaussians, the adaptive schedule's signal.
                let kl = {
                    let (mean, std) = (
                        mean.clone().detach(),
                        log_std.clone().detach().exp().unsqueeze_dim::<2>(0),
                    );
                    let ratio = (std.clone() / old_std.clone()).log();
                    let quad = (old_std.clone().square() + (old_mean - mean).square()) / std.square().mul_scalar(2.0);
                    (ratio + quad).sub_scalar(0.5).sum_dim(1).mean().into_scalar::<f32>() as f64
                };
                if c.adaptive_lr {
                    self.adapt_learning_rate(kl);
                }

                // Clipped surrogate: −E[min(ρ A, clip(ρ, 1 − ε, 1 + ε) A)].
                let ratio = (model.log_prob(mean, actions) - old_log_prob).exp();
                let unclipped = ratio.clone() * advantage.clone();
                let clipped = ratio.clamp(1.0 - c.clip, 1.0 + c.clip) * advantage;
                let policy_loss = unclipped.min_pair(clipped).mean().neg();
                // Value loss, clipped around the old values.
                let value_loss = if c.clip_value_loss {
                    let clipped = old_value.clone() + (value.clone() - old_value).clamp(-c.clip, c.clip);
                    (value - target.clone())
                        .square()
                        .max_pair((clipped - target).square())
                        .mean()
                } else {
                    (value - target).square().mean()
                };
                let entropy = model.entropy();
                let loss = policy_loss.clone() + value_loss.clone().mul_scalar(c.value_coef)
                    - entropy.clone().mul_scalar(c.entropy_coef);

                let mut grads = GradientsParams::from_grads(loss.backward(), &model);
                let grad_norm = clip_global_grad_norm(&model, &mut grads, c.max_grad_norm);
                model = self.optimizer.step(self.learning_rate, model, grads);

                sums.policy_loss += policy_loss.into_scalar::<f32>() as f64;
                sums.value_loss += value_loss.into_scalar::<f32>() as f64;
                sums.entropy += entropy.into_scalar::<f32>() as f64;
                sums.kl += kl;
                sums.grad_norm += grad_norm;
                count += 1.0;
            }
        }
        let stats = PpoStats {
            policy_loss: sums.policy_loss / count,
            value_loss: sums.value_loss / count,
            entropy: sums.entropy / count,
            kl: sums.kl / count,
            grad_norm: sums.grad_norm / count,
            learning_rate: self.learning_rate,
        };
        (model, stats)
    }
}
