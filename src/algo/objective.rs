//! A skill-discovery objective: what the intrinsic reward r^S of each transition is, and how the
//! objective learns from a rollout. The trainer sees only this trait; the paper's
//! (multi-)discriminator DIAYN (`diayn.rs`) is one implementation, and another objective is one
//! new file, one variant of `[skills] objective` (`ObjectiveKind`) and its line in `registry.rs`.

use burn::prelude::*;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

use super::checkpoint::CheckpointError;
use super::log::NamedValues;
use super::minibatches::Minibatches;
pub use super::storage::Transitions;

/// What an objective gives each transition of a rollout.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SkillReward {
    /// r^S: what Eq. 3 weighs and adds to the regularization.
    pub total: Vec<f32>,
    /// r^S's factors, one per `factor_names` (DIAYN: each discriminator's log q_i(k | o^{d_i}) − log p(k)):
    /// what a balanced run (`[skills] balance`) normalizes, each with its own critic head.
    pub factors: Vec<Vec<f32>>,
}

impl SkillReward {
    /// A reward of one factor, the total itself.
    pub fn single(total: Vec<f32>) -> Self {
        Self {
            factors: vec![total.clone()],
            total,
        }
    }
}

pub trait SkillObjective: Send {
    /// r^S of every transition and its factors, and how the objective did on this rollout
    /// (before learning from it), by name: the names of `stat_names`, in that order.
    fn reward(&mut self, transitions: &Transitions, device: &Device) -> (SkillReward, NamedValues);

    /// The names of r^S's factors (by default one, r^S itself).
    fn factor_names(&self) -> Vec<String> {
        vec!["skill".to_string()]
    }

    /// The random draws `train` will use on a rollout of `samples` transitions, made before it
    /// runs (so that it can run beside the policy's update): its minibatches, by default none.
    fn draw_training(&self, _samples: usize, _rng: &mut ChaCha8Rng) -> Vec<Minibatches> {
        Vec::new()
    }

    /// Learns from the rollout whose transitions `reward` scored last, over the minibatches
    /// `draw_training` drew (by default: nothing to learn).
    fn train(&mut self, _transitions: &Transitions, _device: &Device, _draws: &[Minibatches]) {}

    /// How well it tells the skills apart in `transitions`, without learning from them or
    /// updating any statistic: one accuracy in [0, 1] per named classifier (its discriminators),
    /// or none where the objective does not classify skills.
    fn identify(&self, _transitions: &Transitions, _device: &Device) -> Vec<(String, f64)> {
        Vec::new()
    }

    /// The names of `reward`'s statistics: the objective's log columns.
    fn stat_names(&self) -> Vec<String>;

    /// Its networks, optimizers and normalizers, as bytes for checkpoints (by default: none).
    fn state(&self) -> Vec<u8> {
        Vec::new()
    }

    /// Continues from `state`, read from the checkpoint `origin` (by default: a stateless
    /// objective, which refuses a state that is not empty).
    fn restore(&mut self, state: &[u8], origin: &Path) -> Result<(), CheckpointError> {
        if state.is_empty() {
            Ok(())
        } else {
            Err(CheckpointError::Format {
                path: origin.to_path_buf(),
                message: format!(
                    "the objective keeps no state, but the checkpoint holds {} bytes of it",
                    state.len()
                ),
            })
        }
    }

    /// The first of its network parameters that is NaN or infinite, described (by default: it has none).
    fn non_finite_parameters(&self) -> Option<String> {
        None
    }

    /// The number of its network parameters (by default: none).
    fn num_params(&self) -> usize {
        0
    }
}
