//! PPO as rsl_rl runs it, behind rsl_rl's contract: `act` (sample an action, its log-probability
//! and the value), `process_step` (what the env's answer means for the returns), and `update`
//! (clipped surrogate, clipped value loss, entropy bonus, global grad-norm clip, adaptive-KL
//! learning rate). The trainer only calls these three.

use burn::optim::ModuleOptimizer;
use burn::prelude::*;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

use super::adam::adam;
use super::algorithm::OnPolicyAlgorithm;
use super::balance::HeadBalance;
use super::checkpoint::{load_optimizer, optimizer_bytes, CheckpointError};
use super::config::PpoConfig;
use super::grad_clip::clip_global_grad_norm;
use super::log::NamedValues;
use super::minibatches::Minibatches;
use super::phases::{timed_apart, Phase};
use super::ppo_loss::{minibatch_gradients, LossTerms};
use super::row_blocks::BLOCK_ROWS;
use super::storage::Rollout;
use super::tensors::{tensor1, tensor2, to_vec};
use crate::envs::ActionSpace;
use crate::models::{gaussian_log_prob_cpu, sample_categorical, sample_gaussian, ActorCritic};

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
    /// The policy's action std during the rollout, averaged over the actions.
    pub action_std: f64,
}

impl PpoStats {
    /// The log's columns, in order.
    const NAMES: [&'static str; 7] = [
        "policy_loss",
        "value_loss",
        "entropy",
        "kl",
        "learning_rate",
        "action_std",
        "grad_norm",
    ];

    /// The statistics by name; a categorical policy has no action std.
    fn named(&self, space: ActionSpace) -> NamedValues {
        let values = [
            self.policy_loss,
            self.value_loss,
            self.entropy,
            self.kl,
            self.learning_rate,
            self.action_std,
            self.grad_norm,
        ];
        Self::NAMES
            .iter()
            .zip(values)
            .filter(|(name, _)| Self::reported(name, space))
            .map(|(name, v)| (name.to_string(), v))
            .collect()
    }

    fn reported(name: &str, space: ActionSpace) -> bool {
        name != "action_std" || matches!(space, ActionSpace::Continuous(_))
    }
}

/// What PPO keeps in a checkpoint besides the networks.
#[derive(Serialize, Deserialize)]
struct PpoState {
    /// Adam's moments, serialized by burn.
    #[serde(with = "serde_bytes")]
    optimizer: Vec<u8>,
    /// The learning rate after the adaptive schedule's steps.
    learning_rate: f64,
    /// A balanced run's reward normalizers.
    balance: Option<HeadBalance>,
}

/// `PpoState` as checkpoints of format 4 wrote it, before balanced runs.
#[derive(Deserialize)]
struct PpoStateBeforeBalance {
    #[serde(with = "serde_bytes")]
    optimizer: Vec<u8>,
    learning_rate: f64,
}

pub struct Ppo {
    pub config: PpoConfig,
    /// The env's actions: a Gaussian policy over continuous ones, a categorical over a choice.
    pub space: ActionSpace,
    pub optimizer: ModuleOptimizer,
    pub learning_rate: f64,
    /// With a critic of several heads: how their rewards and advantages are balanced.
    pub balance: Option<HeadBalance>,
    /// A larger minibatch goes through the networks in blocks of at most this many rows
    /// (`BLOCK_ROWS`; the bench also times it whole).
    pub block_rows: usize,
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

/// rsl_rl's adaptive schedule: the learning rate ÷1.5 when KL > 2·target, ×1.5 when
/// 0 < KL < target/2, within [min_lr, max_lr].
pub fn adapted_learning_rate(learning_rate: f64, kl: f64, c: &PpoConfig) -> f64 {
    if kl > 2.0 * c.desired_kl {
        (learning_rate / 1.5).max(c.min_lr)
    } else if kl > 0.0 && kl < 0.5 * c.desired_kl {
        (learning_rate * 1.5).min(c.max_lr)
    } else {
        learning_rate
    }
}

impl Ppo {
    pub fn new(config: &PpoConfig, space: ActionSpace) -> Self {
        Self {
            config: config.clone(),
            space,
            optimizer: adam(config.adam_epsilon as f32),
            learning_rate: config.learning_rate,
            balance: None,
            block_rows: BLOCK_ROWS,
        }
    }

    /// PPO over a critic of one head per reward factor and one for the regularization.
    pub fn balanced(mut self, balance: HeadBalance) -> Self {
        self.balance = Some(balance);
        self
    }
}

impl OnPolicyAlgorithm for Ppo {
    /// rsl_rl's `act`, for step `t` of every env: stores the policy input x = [normalize(o^p),
    /// one_hot(k)], a ~ N(μ(x), σ) (or a ~ softmax(logits(x)) for a discrete choice), μ(x) (the
    /// logits), log π(a | x) and V(x) in the rollout's rows of step `t`, and returns the actions.
    fn act<'r>(
        &self,
        policy: &ActorCritic,
        inputs: Vec<f32>,
        t: usize,
        rollout: &'r mut Rollout,
        rng: &mut ChaCha8Rng,
    ) -> &'r [f32] {
        let (n, d_in, na) = (rollout.envs, rollout.d_input, rollout.d_action);
        let rows = t * n..(t + 1) * n;
        let r = rollout;
        r.inputs[rows.start * d_in..rows.end * d_in].copy_from_slice(&inputs);
        let x = tensor2(inputs, n, d_in, &policy.log_std.val().device());
        // Side by side: at a few hundred envs their first and last products are too small to
        // thread, and each would leave a core idle.
        let (mean, value) = rayon::join(
            || to_vec(policy.action_mean(x.clone())),
            || to_vec(policy.values(x.clone())),
        );
        let actions = &mut r.actions[rows.start * na..rows.end * na];
        match self.space {
            ActionSpace::Continuous(_) => {
                sample_gaussian(&mean, &r.std, rng, actions);
                gaussian_log_prob_cpu(&mean, &r.std, actions, &mut r.log_probs[rows.clone()]);
            }
            ActionSpace::Discrete(choices) => {
                sample_categorical(&mean, choices, rng, actions, &mut r.log_probs[rows.clone()]);
            }
        }
        let d_out = r.d_output;
        r.means[rows.start * d_out..rows.end * d_out].copy_from_slice(&mean);
        r.values[rows.start * r.heads..rows.end * r.heads].copy_from_slice(&value);
        &r.actions[t * n * na..(t + 1) * n * na]
    }

    /// rsl_rl's `process_step`, after the env has answered step `t`: the trajectories of the envs
    /// `cut` (time-outs and skill switches) end without a failure, so GAE bootstraps them from
    /// V of the observation they ended on, whose policy inputs are `cut_inputs`.
    fn process_step(&self, policy: &ActorCritic, t: usize, cut: &[usize], cut_inputs: Vec<f32>, rollout: &mut Rollout) {
        let (n, h) = (rollout.envs, rollout.heads);
        let bootstrap = &mut rollout.bootstrap[t * n * h..(t + 1) * n * h];
        bootstrap.fill(0.0);
        if cut.is_empty() {
            return;
        }
        let device = policy.log_std.val().device();
        let values = to_vec(policy.values(tensor2(cut_inputs, cut.len(), rollout.d_input, &device)));
        for (&i, v) in cut.iter().zip(values.chunks(h)) {
            bootstrap[i * h..(i + 1) * h].copy_from_slice(v);
        }
    }

    /// V(s_T) of every env after the rollout's last step, from its policy inputs: where GAE starts.
    fn finish_rollout(&self, policy: &ActorCritic, last_inputs: Vec<f32>, rollout: &mut Rollout) {
        let device = policy.log_std.val().device();
        let x = tensor2(last_inputs, rollout.envs, rollout.d_input, &device);
        rollout.last_values = to_vec(policy.values(x));
    }

    /// `epochs` shuffles of the rollout, each cut into `minibatches` minibatches.
    fn draw_minibatches(&self, samples: usize, rng: &mut ChaCha8Rng) -> Minibatches {
        Minibatches::draw(samples, self.config.epochs, self.config.minibatches, rng)
    }

    fn update(
        &mut self,
        mut model: ActorCritic,
        rollout: &Rollout,
        device: &Device,
        minibatches: &Minibatches,
    ) -> (ActorCritic, NamedValues) {
        let c = self.config.clone();
        let old_std = tensor1(rollout.std.clone(), device).unsqueeze_dim::<2>(0);
        let mut sums = PpoStats::default();
        let mut count = 0.0;
        for ids in minibatches.iter() {
            let (mut grads, terms) =
                minibatch_gradients(&model, rollout, ids, &old_std, self.space, &c, self.block_rows);
            let LossTerms {
                policy_loss,
                entropy,
                kl,
                value_loss,
            } = terms;
            if c.adaptive_lr {
                self.learning_rate = adapted_learning_rate(self.learning_rate, kl, &c);
            }
            let grad_norm = clip_global_grad_norm(&model, &mut grads, c.max_grad_norm);
            model = timed_apart(Phase::Adam, || self.optimizer.step(self.learning_rate, model, grads));

            sums.policy_loss += policy_loss;
            sums.value_loss += value_loss;
            sums.entropy += entropy;
            sums.kl += kl;
            sums.grad_norm += grad_norm;
            count += 1.0;
        }
        let stats = PpoStats {
            policy_loss: sums.policy_loss / count,
            value_loss: sums.value_loss / count,
            entropy: sums.entropy / count,
            kl: sums.kl / count,
            grad_norm: sums.grad_norm / count,
            learning_rate: self.learning_rate,
            action_std: rollout.std.iter().map(|&s| s as f64).sum::<f64>() / rollout.std.len() as f64,
        };
        let mut named = stats.named(self.space);
        named.extend(self.balance.iter().flat_map(|b| b.stats()));
        (model, named)
    }

    fn stat_names(&self) -> Vec<String> {
        let mut names: Vec<String> = PpoStats::NAMES
            .iter()
            .filter(|name| PpoStats::reported(name, self.space))
            .map(|n| n.to_string())
            .collect();
        names.extend(self.balance.iter().flat_map(|b| b.stat_names()));
        names
    }

    /// GAE(γ, λ) (with several heads: each head's on its normalized rewards, their advantages
    /// balanced into one), then the advantages normalized over the batch when so configured.
    fn compute_returns(&mut self, rollout: &mut Rollout) {
        let (gamma, lambda) = (self.config.gamma, self.config.lambda);
        match &mut self.balance {
            None => rollout.compute_gae(gamma, lambda),
            Some(balance) => {
                balance.normalize_rewards(rollout, gamma);
                let per_head = rollout.compute_head_gae(gamma, lambda);
                rollout.advantages = balance.combine(&per_head);
            }
        }
        if self.config.normalize_advantages {
            normalize_advantages(&mut rollout.advantages);
        }
    }

    fn state(&self) -> Vec<u8> {
        let state = PpoState {
            optimizer: optimizer_bytes(&self.optimizer),
            learning_rate: self.learning_rate,
            balance: self.balance.clone(),
        };
        bincode::serialize(&state).expect("PPO's state serializes")
    }

    fn restore(&mut self, state: &[u8], origin: &Path) -> Result<(), CheckpointError> {
        let state: PpoState = bincode::deserialize(state)
            .or_else(|e| {
                bincode::deserialize::<PpoStateBeforeBalance>(state)
                    .map(|old| PpoState {
                        optimizer: old.optimizer,
                        learning_rate: old.learning_rate,
                        balance: None,
                    })
                    .map_err(|_| e)
            })
            .map_err(|e| CheckpointError::Format {
                path: origin.to_path_buf(),
                message: format!("PPO's state: {e}"),
            })?;
        if state.balance.is_some() != self.balance.is_some() {
            return Err(CheckpointError::Format {
                path: origin.to_path_buf(),
                message: "PPO's state: the checkpoint and this run differ in `[skills] balance`".into(),
            });
        }
        self.optimizer = load_optimizer(state.optimizer, self.config.adam_epsilon, "PPO optimizer", origin)?;
        self.learning_rate = state.learning_rate;
        self.balance = state.balance;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_adaptive_learning_rate_moves_by_1_5_within_its_bounds() {
        let c = PpoConfig::default(); // desired KL 0.01, lr within [1e-5, 1e-2]
        assert!((adapted_learning_rate(1e-3, 0.05, &c) - 1e-3 / 1.5).abs() < 1e-15);
        assert!((adapted_learning_rate(1e-3, 0.001, &c) - 1.5e-3).abs() < 1e-15);
        assert_eq!(adapted_learning_rate(1e-3, 0.01, &c), 1e-3, "inside the band");
        assert_eq!(adapted_learning_rate(1e-3, 0.0, &c), 1e-3, "no KL measured");
        assert_eq!(adapted_learning_rate(1.2e-5, 1.0, &c), c.min_lr);
        assert_eq!(adapted_learning_rate(9e-3, 1e-4, &c), c.max_lr);
    }
}
