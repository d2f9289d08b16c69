//! The paper's skill objective: DIAYN with a set of discriminators, each on its own slice of o^m
//! (SD1–SD3: one; MD: several). r^S = (1/N_d) Σ_i log q_i(k | o^{d_i}) − log p(k) (Eq. 6), scored on
//! o^m_{t+1}, then each discriminator trained with cross-entropy on the same (o^m, k) (Algorithm 1,
//! line 14).

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::prelude::*;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

use super::adam::adam;
use super::checkpoint::{load_module, load_optimizer, module_bytes, optimizer_bytes, CheckpointError};
use super::config::SkillPrior;
use super::log::NamedValues;
use super::minibatches::Minibatches;
use super::normalizer::RunningNorm;
use super::objective::{SkillObjective, SkillReward, Transitions};
use super::phases::{timed_apart, Phase};
use super::row_blocks::{gradients_over_blocks, score_in_blocks, BLOCK_ROWS};
use super::tensors::{first_non_finite, gather_rows, skill_tensor, tensor2};
use crate::config::{check, Config, ConfigError};
use crate::envs::ObsLayout;
use crate::models::{DiscriminatorSet, DiscriminatorSetConfig, DiscriminatorSpec};

/// DIAYN over the discriminator set of `[discriminator]`.
pub struct Diayn {
    set_config: DiscriminatorSetConfig,
    set: DiscriminatorSet,
    trainer: DiscriminatorTrainer,
    /// Running mean and std of o^m, when the discriminators see it normalized.
    motion_norm: RunningNorm,
    normalize_input: bool,
    skills: usize,
    /// What the discriminators saw of the last rollout `reward` scored: its o^m_{t+1}, normalized
    /// or raw; `train` learns from the same.
    input: Vec<f32>,
    device: Device,
}

/// What DIAYN keeps in a checkpoint.
#[derive(Serialize, Deserialize)]
struct DiaynState {
    #[serde(with = "serde_bytes")]
    set: Vec<u8>,
    #[serde(with = "serde_bytes")]
    optimizer: Vec<u8>,
    motion_norm: RunningNorm,
}

impl Diayn {
    /// The discriminators drawn on `draw` (seeded by the caller), moved to `device`.
    pub fn new(config: &Config, motion: &ObsLayout, draw: &Device, device: &Device) -> Result<Self, ConfigError> {
        check(
            config.skills.prior == SkillPrior::Discrete,
            "skills.prior",
            "must be \"discrete\" with objective = \"diayn\": its discriminators classify discrete skills",
        )?;
        let spec = &config.discriminator;
        let set_config = DiscriminatorSetConfig::new(spec.resolve(motion)?, config.skills.count)
            .with_hidden(spec.hidden.clone())
            .with_activation(config.policy.activation)
            .with_precision(config.train.precision);
        let set = set_config.init(draw);
        let _ = set.clone().into_record(); // draw the parameters now, in the caller's order
        Ok(Self {
            set: set.fork(device),
            set_config,
            trainer: DiscriminatorTrainer::new(spec, config.ppo.adam_epsilon),
            motion_norm: RunningNorm::new(motion.len()),
            normalize_input: spec.normalize_input,
            skills: config.skills.count,
            input: Vec::new(),
            device: device.clone(),
        })
    }

    /// o^m rows (`d_m` wide) as the discriminators take them: normalized where configured.
    fn discriminator_input(&self, motion: &[f32], d_m: usize) -> Vec<f32> {
        if !self.normalize_input {
            return motion.to_vec();
        }
        let standardizer = self.motion_norm.standardizer();
        let mut out = vec![0.0; motion.len()];
        out.par_chunks_mut(d_m)
            .zip(motion.par_chunks(d_m))
            .with_min_len(1024)
            .for_each(|(row, x)| standardizer.apply(x, row));
        out
    }

    pub fn discriminators(&self) -> &DiscriminatorSet {
        &self.set
    }
}

impl SkillObjective for Diayn {
    /// Eq. 6, scored by the discriminators in one batched pass per discriminator.
    fn reward(&mut self, transitions: &Transitions, device: &Device) -> (SkillReward, NamedValues) {
        let (motion, d_m) = (transitions.after, transitions.d_motion);
        if self.normalize_input {
            self.motion_norm.update(motion, d_m);
        }
        self.input = self.discriminator_input(motion, d_m);
        let (log_q, stats) = judge_batch(&self.set.valid(), &self.input, d_m, transitions.skills, device);
        let named = stats
            .accuracy
            .iter()
            .zip(&stats.loss)
            .enumerate()
            .flat_map(|(i, (acc, loss))| [(format!("disc{i}_accuracy"), *acc), (format!("disc{i}_loss"), *loss)])
            .collect();
        let reward = SkillReward {
            total: skill_reward(&log_q, self.skills),
            factors: discriminator_rewards(&log_q, self.skills),
        };
        (reward, named)
    }

    /// One factor per discriminator.
    fn factor_names(&self) -> Vec<String> {
        (0..self.set.len()).map(|i| format!("disc{i}")).collect()
    }

    /// Each discriminator's accuracy on o^m_{t+1}, normalized by the statistics it trained with.
    fn identify(&self, transitions: &Transitions, device: &Device) -> Vec<(String, f64)> {
        let input = self.discriminator_input(transitions.after, transitions.d_motion);
        let (_, stats) = judge_batch(
            &self.set.valid(),
            &input,
            transitions.d_motion,
            transitions.skills,
            device,
        );
        stats
            .accuracy
            .into_iter()
            .enumerate()
            .map(|(i, accuracy)| (format!("disc{i}_accuracy"), accuracy))
            .collect()
    }

    fn draw_training(&self, samples: usize, rng: &mut ChaCha8Rng) -> Vec<Minibatches> {
        vec![self.trainer.draw(samples, rng)]
    }

    /// Algorithm 1, line 14: cross-entropy on the scored rollout's (o^m, k).
    fn train(&mut self, transitions: &Transitions, device: &Device, draws: &[Minibatches]) {
        let set = self.set.clone();
        self.set = self.trainer.train(
            set,
            &self.input,
            transitions.d_motion,
            transitions.skills,
            device,
            &draws[0],
        );
    }

    fn stat_names(&self) -> Vec<String> {
        (0..self.set.len())
            .flat_map(|i| [format!("disc{i}_accuracy"), format!("disc{i}_loss")])
            .collect()
    }

    fn state(&self) -> Vec<u8> {
        let state = DiaynState {
            set: module_bytes(&self.set),
            optimizer: optimizer_bytes(&self.trainer.optimizer),
            motion_norm: self.motion_norm.clone(),
        };
        bincode::serialize(&state).expect("DIAYN's state serializes")
    }

    fn restore(&mut self, state: &[u8], origin: &Path) -> Result<(), CheckpointError> {
        let state: DiaynState = bincode::deserialize(state).map_err(|e| CheckpointError::Format {
            path: origin.to_path_buf(),
            message: format!("the discriminators' state: {e}"),
        })?;
        self.set = load_module(self.set_config.init(&self.device), state.set, "discriminators", origin)?;
        self.trainer.optimizer = load_optimizer(
            state.optimizer,
            self.trainer.adam_epsilon,
            "discriminator optimizer",
            origin,
        )?;
        self.motion_norm = state.motion_norm;
        Ok(())
    }

    fn non_finite_parameters(&self) -> Option<String> {
        first_non_finite(&self.set).map(|p| format!("a discriminator's {p}"))
    }

    fn num_params(&self) -> usize {
        self.set.num_params()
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

/// Each discriminator's own term of Eq. 6, log q_i(k | o^{d_i}) − log p(k): the factors a
/// balanced run gives a critic head each.
pub fn discriminator_rewards(log_q: &[Vec<f32>], n_skills: usize) -> Vec<Vec<f32>> {
    let log_p = -(n_skills as f64).ln();
    log_q
        .iter()
        .map(|q| q.iter().map(|&x| (x as f64 - log_p) as f32).collect())
        .collect()
}

/// How each discriminator did on a rollout it had not been trained on.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DiscriminatorStats {
    pub accuracy: Vec<f64>,
    /// Cross-entropy −mean log q_i(k | o^{d_i}).
    pub loss: Vec<f64>,
}

/// Scores a batch with every discriminator, in blocks of rows (`score_in_blocks`): log q_i of each
/// sample's own skill, and each discriminator's accuracy and cross-entropy.
pub fn judge_batch(
    set: &DiscriminatorSet,
    motion: &[f32],
    d_motion: usize,
    skills: &[usize],
    device: &Device,
) -> (Vec<Vec<f32>>, DiscriminatorStats) {
    let n = skills.len();
    let judged: Vec<Vec<(usize, Vec<f32>)>> = score_in_blocks(n, |rows| {
        let obs = tensor2(
            motion[rows.start * d_motion..rows.end * d_motion].to_vec(),
            rows.len(),
            d_motion,
            device,
        );
        let ks = skill_tensor(&skills[rows.clone()], device);
        set.judge(obs, &ks)
            .iter()
            .map(|verdict| {
                let correct = verdict.correct(&ks);
                let log_q = verdict.log_q.clone().into_data().try_into_vec::<f32>();
                (correct, log_q.expect("f32 log-probabilities"))
            })
            .collect()
    });
    let mut log_q = vec![Vec::with_capacity(n); set.len()];
    let mut correct = vec![0; set.len()];
    for block in judged {
        for (i, (right, q)) in block.into_iter().enumerate() {
            correct[i] += right;
            log_q[i].extend(q);
        }
    }
    let stats = DiscriminatorStats {
        accuracy: correct.iter().map(|&c| c as f64 / n as f64).collect(),
        loss: log_q
            .iter()
            .map(|q| -q.iter().map(|&x| x as f64).sum::<f64>() / n as f64)
            .collect(),
    };
    (log_q, stats)
}

/// Trains the discriminators with cross-entropy on a rollout's (o^m, k) pairs.
pub struct DiscriminatorTrainer {
    pub optimizer: ModuleOptimizer,
    adam_epsilon: f64,
    learning_rate: f64,
    epochs: usize,
    minibatches: usize,
}

impl DiscriminatorTrainer {
    pub fn new(spec: &DiscriminatorSpec, adam_epsilon: f64) -> Self {
        Self {
            optimizer: adam(adam_epsilon as f32),
            adam_epsilon,
            learning_rate: spec.learning_rate,
            epochs: spec.epochs,
            minibatches: spec.minibatches,
        }
    }

    /// The epochs' minibatches over `samples` transitions.
    pub fn draw(&self, samples: usize, rng: &mut ChaCha8Rng) -> Minibatches {
        Minibatches::draw(samples, self.epochs, self.minibatches, rng)
    }

    pub fn train(
        &mut self,
        mut set: DiscriminatorSet,
        motion: &[f32],
        d_motion: usize,
        skills: &[usize],
        device: &Device,
        minibatches: &Minibatches,
    ) -> DiscriminatorSet {
        for ids in minibatches.iter() {
            let grads = gradients_over_blocks(&set, ids, BLOCK_ROWS, |block, _| {
                let obs = tensor2(gather_rows(motion, d_motion, block), block.len(), d_motion, device);
                let ks: Vec<usize> = block.iter().map(|&i| skills[i]).collect();
                DiscriminatorSet::cross_entropy(&set.judge(obs, &skill_tensor(&ks, device)))
            });
            set = timed_apart(Phase::Adam, || self.optimizer.step(self.learning_rate, set, grads));
        }
        set
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rows_scores_are_the_same_to_the_bit_whatever_block_of_rows_holds_it() {
        let device = Device::flex();
        device.seed(3);
        let layout = ObsLayout::a1_motion();
        let columns = DiscriminatorSpec::preset("md").unwrap().resolve(&layout).unwrap();
        let set = DiscriminatorSetConfig::new(columns, 16).init(&device);
        let (d, n) = (layout.len(), 2 * BLOCK_ROWS + 300);
        let motion: Vec<f32> = (0..n * d).map(|i| 2.0 * (i as f32 * 0.137).sin()).collect();
        let skills: Vec<usize> = (0..n).map(|i| (i * 7) % 16).collect();
        let (all, stats) = judge_batch(&set, &motion, d, &skills, &device);
        // The same rows from row 700 on, each at another place in another block; and BLOCK_ROWS rows
        // from row 1000, one block whole.
        let (shift, start) = (700, 1000);
        let (shifted, _) = judge_batch(&set, &motion[shift * d..], d, &skills[shift..], &device);
        let one = start..start + BLOCK_ROWS;
        let (whole, _) = judge_batch(
            &set,
            &motion[one.start * d..one.end * d],
            d,
            &skills[one.clone()],
            &device,
        );
        let bits = |q: &[f32]| q.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(all.len(), set.len());
        for i in 0..set.len() {
            assert_eq!(all[i].len(), n);
            assert_eq!(
                bits(&all[i][shift..]),
                bits(&shifted[i]),
                "discriminator {i}, rows shifted"
            );
            assert_eq!(
                bits(&all[i][one.clone()]),
                bits(&whole[i]),
                "discriminator {i}, one block whole"
            );
            let loss = -all[i].iter().map(|&q| q as f64).sum::<f64>() / n as f64;
            assert_eq!(stats.loss[i], loss);
            let correct = stats.accuracy[i] * n as f64;
            assert!((correct - correct.round()).abs() < 1e-9, "a count of rows: {correct}");
        }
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
}
