//! rsl_rl's algorithm contract: what the trainer (rsl_rl's runner) calls, whichever on-policy
//! algorithm learns. Another algorithm is one new file implementing this trait and one variant
//! of `[train] algorithm`.

use burn::prelude::*;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

use super::checkpoint::CheckpointError;
use super::ppo::{Ppo, PpoStats};
use super::storage::Rollout;
use crate::config::Config;
use crate::models::ActorCritic;

/// `[train] algorithm`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AlgorithmKind {
    /// PPO as rsl_rl runs it (`[ppo]`).
    #[default]
    Ppo,
}

impl AlgorithmKind {
    pub fn build(&self, config: &Config) -> Box<dyn OnPolicyAlgorithm> {
        match self {
            AlgorithmKind::Ppo => Box::new(Ppo::new(&config.ppo)),
        }
    }
}

/// What an algorithm keeps beyond the networks, for checkpoints.
#[derive(Debug, Clone, PartialEq)]
pub struct AlgorithmState {
    /// The optimizer's state (Adam's moments), serialized.
    pub optimizer: Vec<u8>,
    /// The learning rate after its schedule's adaptations.
    pub learning_rate: f64,
}

pub trait OnPolicyAlgorithm {
    /// For step `t` of every env: sample actions for the policy inputs, store what the update
    /// needs in the rollout's rows of step `t`, and return the actions.
    fn act<'r>(
        &self,
        policy: &ActorCritic,
        inputs: Vec<f32>,
        t: usize,
        rollout: &'r mut Rollout,
        rng: &mut ChaCha8Rng,
    ) -> &'r [f32];

    /// After the env answered step `t`: the envs `cut` (time-outs, skill switches) ended their
    /// trajectories without a failure; `cut_inputs` are the policy inputs they ended on.
    fn process_step(&self, policy: &ActorCritic, t: usize, cut: &[usize], cut_inputs: Vec<f32>, rollout: &mut Rollout);

    /// After the last step, from every env's last policy inputs: what the returns bootstrap from.
    fn finish_rollout(&self, policy: &ActorCritic, last_inputs: Vec<f32>, rollout: &mut Rollout);

    /// Once the rewards are in the rollout: the returns and advantages the update learns from.
    fn compute_returns(&self, rollout: &mut Rollout);

    /// The update of the policy and value function on the rollout.
    fn update(
        &mut self,
        model: ActorCritic,
        rollout: &Rollout,
        device: &Device,
        rng: &mut ChaCha8Rng,
    ) -> (ActorCritic, PpoStats);

    fn state(&self) -> AlgorithmState;

    /// Continues from `state`, read from the checkpoint `origin`.
    fn restore(&mut self, state: AlgorithmState, origin: &Path) -> Result<(), CheckpointError>;
}
