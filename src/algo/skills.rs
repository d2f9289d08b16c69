//! The skill prior p(k), the intrinsic reward r^S (paper Eq. 6) and the discriminators'
//! cross-entropy training.

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::config::SkillsConfig;
use super::ppo::{gather_rows, tensor2};
use crate::models::{DiscriminatorSet, DiscriminatorSpec};

/// The current skill of every env: k ~ uniform{0 … N_k − 1} at each episode start
/// (and every `resample_every` steps when that is on).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skills {
    pub current: Vec<usize>,
    steps_held: Vec<usize>,
    count: usize,
    resample_every: usize,
}

impl Skills {
    pub fn new(envs: usize, count: usize, resample_every: usize, rng: &mut impl Rng) -> Self {
        let current = (0..envs).map(|_| rng.random_range(0..count)).collect();
        Self {
            current,
            steps_held: vec![0; envs],
            count,
            resample_every,
        }
    }

    pub fn count(&self) -> usize {
        self.count
    }

    /// Whether env `i`'s skill will be redrawn by the next `advance` although its episode goes on.
    pub fn due(&self, i: usize) -> bool {
        self.resample_every > 0 && self.steps_held[i] + 1 >= self.resample_every
    }

    /// Takes the resampling period of the current config (a resumed run keeps its skills).
    pub fn set_resample_every(&mut self, steps: usize) {
        self.resample_every = steps;
    }

    /// After a step: a fresh skill for every env whose episode ended or whose skill is due.
    pub fn advance(&mut self, done: impl Fn(usize) -> bool, rng: &mut impl Rng) {
        for i in 0..self.current.len() {
            let due = self.due(i);
            self.steps_held[i] += 1;
            if done(i) || due {
                self.current[i] = rng.random_range(0..self.count);
                self.steps_held[i] = 0;
            }
        }
    }
}

/// Paper Eq. 6: r^S = (1/N_d) Σ_i log q_i(k | o^{d_i}) − log p(k), with the uniform prior
/// p(k) = 1/N_k. `log_q[i][s]` is discriminator i's log-probability of sample s's own skill.
pub fn skill_reward(log_q: &[Vec<f32>], n_skills: usize) -> Vec<f32> {
    let n_d = log_q.len() as f64;
    let log_p = -(n_skills as f64).ln();
    (0..log_q[0].len())
        .map(|s| (log_q.iter().map(|q| q[s] as f64).sum::<f64>() / n_d - log_p) as f32)
        .collect()
}

/// Paper Eq. 3, r = ω^S r^S + ω^R r^R, with `[skills]`' reading of its scale and the
/// remedies for termination bias.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardMix {
    /// ω^S, times the policy dt when `scale_by_dt`.
    pub skill_weight: f64,
    pub clip_total_at_zero: bool,
    pub termination_penalty: f64,
}

impl RewardMix {
    pub fn new(config: &SkillsConfig, policy_dt: f64) -> Self {
        let scale = if config.scale_by_dt { policy_dt } else { 1.0 };
        Self {
            skill_weight: config.skill_weight * scale,
            clip_total_at_zero: config.clip_total_at_zero,
            termination_penalty: config.termination_penalty,
        }
    }

    /// The reward of one step from its weighted skill reward ω^S r^S, its weighted
    /// regularization ω^R r^R, and whether it ended in a fall.
    pub fn total(&self, weighted_skill: f64, weighted_regularization: f64, fell: bool) -> f64 {
        let r = weighted_skill + weighted_regularization;
        let r = if self.clip_total_at_zero { r.max(0.0) } else { r };
        if fell {
            r + self.termination_penalty
        } else {
            r
        }
    }
}

/// How each discriminator did on a rollout it had not been trained on.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DiscriminatorStats {
    pub accuracy: Vec<f64>,
    /// Cross-entropy −mean log q_i(k | o^{d_i}).
    pub loss: Vec<f64>,
}

/// Scores a batch with every discriminator, in chunks to bound memory: log q_i of each
/// sample's own skill, and each discriminator's accuracy and cross-entropy.
pub fn judge_batch(
    set: &DiscriminatorSet,
    motion: &[f32],
    d_motion: usize,
    skills: &[usize],
    device: &Device,
) -> (Vec<Vec<f32>>, DiscriminatorStats) {
    const CHUNK: usize = 16_384;
    let n = skills.len();
    let mut log_q = vec![Vec::with_capacity(n); set.len()];
    let mut correct = vec![0.0; set.len()];
    for start in (0..n).step_by(CHUNK) {
        let end = (start + CHUNK).min(n);
        let obs = tensor2(
            motion[start * d_motion..end * d_motion].to_vec(),
            end - start,
            d_motion,
            device,
        );
        let ks = skill_tensor(&skills[start..end], device);
        for (i, verdict) in set.judge(obs, &ks).iter().enumerate() {
            correct[i] += verdict.accuracy(&ks) as f64 * (end - start) as f64;
            log_q[i].extend(
                verdict
                    .log_q
                    .clone()
                    .into_data()
                    .try_into_vec::<f32>()
                    .expect("f32 log-probabilities"),
            );
        }
    }
    let stats = DiscriminatorStats {
        accuracy: correct.iter().map(|c| c / n as f64).collect(),
        loss: log_q
            .iter()
            .map(|q| -q.iter().map(|&x| x as f64).sum::<f64>() / n as f64)
            .collect(),
    };
    (log_q, stats)
}

pub fn skill_tensor(skills: &[usize], device: &Device) -> Tensor<1, Int> {
    let ids: Vec<i64> = skills.iter().map(|&k| k as i64).collect();
    Tensor::from_data(TensorData::new(ids, [skills.len()]), device)
}

/// Trains the discriminators with cross-entropy on a rollout's (o^m, k) pairs.
pub struct DiscriminatorTrainer {
    pub optimizer: ModuleOptimizer,
    learning_rate: f64,
    epochs: usize,
    minibatches: usize,
}

impl DiscriminatorTrainer {
    pub fn new(spec: &DiscriminatorSpec, adam_epsilon: f64) -> Self {
        Self {
            optimizer: AdamConfig::new().with_epsilon(adam_epsilon as f32).init(),
            learning_rate: spec.learning_rate,
            epochs: spec.epochs,
            minibatches: spec.minibatches,
        }
    }

    pub fn train(
        &mut self,
        mut set: DiscriminatorSet,
        motion: &[f32],
        d_motion: usize,
        skills: &[usize],
        device: &Device,
        rng: &mut ChaCha8Rng,
    ) -> DiscriminatorSet {
        let n = skills.len();
        let size = (n / self.minibatches).max(1);
        let mut order: Vec<usize> = (0..n).collect();
        for _ in 0..self.epochs {
            order.shuffle(rng);
            for ids in order.chunks_exact(size).take(self.minibatches) {
                let obs = tensor2(gather_rows(motion, d_motion, ids), ids.len(), d_motion, device);
                let ks: Vec<usize> = ids.iter().map(|&i| skills[i]).collect();
                let loss = DiscriminatorSet::cross_entropy(&set.judge(obs, &skill_tensor(&ks, device)));
                let grads = GradientsParams::from_grads(loss.backward(), &set);
                set = self.optimizer.step(self.learning_rate, set, grads);
            }
        }
        set
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn reward_mix_scales_clips_and_penalizes_as_configured() {
        let mut config = SkillsConfig {
            skill_weight: 2.0,
            scale_by_dt: true,
            clip_total_at_zero: true,
            termination_penalty: -5.0,
            ..SkillsConfig::default()
        };
        let mix = RewardMix::new(&config, 0.02);
        assert!((mix.skill_weight - 0.04).abs() < 1e-15);
        // Penalties above the skill reward: clipped to 0; a fall adds the penalty after the clip.
        assert_eq!(mix.total(0.05, -0.2, false), 0.0);
        assert_eq!(mix.total(0.05, -0.2, true), -5.0);
        assert!((mix.total(0.3, -0.1, false) - 0.2).abs() < 1e-12);
        config.scale_by_dt = false;
        config.clip_total_at_zero = false;
        config.termination_penalty = 0.0;
        let mix = RewardMix::new(&config, 0.02);
        assert_eq!(mix.skill_weight, 2.0);
        assert!((mix.total(0.05, -0.2, true) + 0.15).abs() < 1e-12);
    }

    #[test]
    fn skill_reward_is_equation_6() {
        // Two discriminators, N_k = 4: r^S = ½(log q_1 + log q_2) + log 4.
        let log_q = vec![vec![0.25f32.ln(), 0.9f32.ln()], vec![0.25f32.ln(), 0.5f32.ln()]];
        let r = skill_reward(&log_q, 4);
        assert!(
            r[0].abs() < 1e-6,
            "chance-level discriminators give zero reward: {}",
            r[0]
        );
        let expected = 0.5 * (0.9f64.ln() + 0.5f64.ln()) + 4f64.ln();
        assert!((r[1] as f64 - expected).abs() < 1e-6);
    }

    #[test]
    fn skills_are_redrawn_at_episode_starts_and_when_due() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut skills = Skills::new(64, 1000, 0, &mut rng);
        let before = skills.current.clone();
        skills.advance(|i| i < 32, &mut rng);
        let changed = (0..64).filter(|&i| skills.current[i] != before[i]).count();
        assert!(
            changed >= 30 && (32..64).all(|i| skills.current[i] == before[i]),
            "{changed}"
        );
        let mut periodic = Skills::new(8, 1000, 3, &mut rng);
        let first = periodic.current.clone();
        periodic.advance(|_| false, &mut rng);
        periodic.advance(|_| false, &mut rng);
        assert_eq!(periodic.current, first);
        periodic.advance(|_| false, &mut rng);
        assert_ne!(periodic.current, first);
    }
}
