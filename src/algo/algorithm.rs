//! rsl_rl's algorithm contract: what the trainer (rsl_rl's runner) calls, whichever on-policy
//! algorithm learns. Another algorithm is one new file implementing this trait, one variant of
//! `[train] algorithm` (`AlgorithmKind`) and its line in `registry.rs`.

use burn::prelude::*;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

use super::checkpoint::CheckpointError;
use super::log::NamedValues;
use super::minibatches::Minibatches;
use super::storage::Rollout;
use crate::models::ActorCritic;

pub trait OnPolicyAlgorithm: Send {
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
    fn compute_returns(&mut self, rollout: &mut Rollout);

    /// The minibatches `update` will use on a rollout of `samples` transitions, drawn before it
    /// runs (so that it can run beside the objective's training).
    fn draw_minibatches(&self, samples: usize, rng: &mut ChaCha8Rng) -> Minibatches;

    /// The update of the policy and value function on the rollout over `minibatches`, and its
    /// statistics by name (the names of `stat_names`, in that order).
    fn update(
        &mut self,
        model: ActorCritic,
        rollout: &Rollout,
        device: &Device,
        minibatches: &Minibatches,
    ) -> (ActorCritic, NamedValues);

    /// The names of `update`'s statistics: the algorithm's log columns.
    fn stat_names(&self) -> Vec<String>;

    /// What the algorithm keeps beyond the networks (its optimizer, its schedule), as bytes.
    fn state(&self) -> Vec<u8>;

    /// Continues from `state`, read from the checkpoint `origin`.
    fn restore(&mut self, state: &[u8], origin: &Path) -> Result<(), CheckpointError>;
}
