//! The bound the bench holds the training loop to: what an iteration would cost with nothing but
//! its physics and its networks' multiply-adds.

use crate::algo::{Phase, PhaseTimes};

/// What an iteration would cost if it cost nothing but its physics and its networks'
/// multiply-adds: its own physics phase (the vec env on every thread) plus its network FLOPs at
/// the matrix-product rate measured right before and right after it, the faster of the two. Both
/// are measured at the iteration's moment: on a shared machine a rate measured minutes apart
/// differs by ±15–30 %, which a ceiling from the separate physics and network tables inherits; and
/// a rate taken after it alone, at a slow moment of the machine, put a loop above its bound.
#[derive(Debug, Clone, Copy)]
pub struct IterationCeiling {
    pub matmul_gflops: f64,
    /// Env-steps/s.
    pub steps_per_s: f64,
}

/// Matrix products timed before and after each measured iteration, for its ceiling (the fastest
/// counts).
pub const MATMUL_SAMPLES_PER_ITERATION: usize = 20;

impl IterationCeiling {
    pub(super) fn of(phases: &PhaseTimes, samples: f64, flops_per_env_step: f64, matmul_gflops: f64) -> Self {
        let seconds = phases.wall(Phase::Physics) + samples * flops_per_env_step / (matmul_gflops * 1e9);
        Self {
            matmul_gflops,
            steps_per_s: samples / seconds,
        }
    }
}

/// The network work of one env step of the training loop, in FLOPs, counting a multiply-add
/// per weight for a forward pass and two more for its backward (a sample costs 2·P forward and
/// 6·P forward + backward for a network of P weights; biases and activations are left out):
/// the policy's and the discriminators' forward passes in the rollout, then every epoch of the
/// discriminator and PPO updates.
pub fn network_flops_per_env_step(config: &crate::config::Config, policy_weights: f64, disc_weights: f64) -> f64 {
    let rollout = 2.0 * policy_weights + 2.0 * disc_weights;
    let updates =
        6.0 * disc_weights * config.discriminator.epochs as f64 + 6.0 * policy_weights * config.ppo.epochs as f64;
    rollout + updates
}
