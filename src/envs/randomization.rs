//! Domain randomization (paper Section V-C): what is drawn at every episode start.

use mujoco_rs::prelude::*;
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::a1_model::A1Model;
use super::config::{RandomizationConfig, Randomized};

/// The longest action delay, in policy steps, that the action queue holds.
pub const MAX_ACTION_DELAY: usize = 10;

/// The per-episode draws that live outside MuJoCo's model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeParams {
    /// The action applied at step t is the one the policy chose at step t − action_delay.
    pub action_delay: usize,
    /// Scale of each motor's torque.
    pub motor_strength: [f64; 12],
}

impl Default for EpisodeParams {
    fn default() -> Self {
        Self {
            action_delay: 0,
            motor_strength: [1.0; 12],
        }
    }
}

/// x ~ U(lo, hi); exactly lo when the range is a point.
pub fn uniform(rng: &mut impl Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

fn draw(term: &Randomized, rng: &mut impl Rng) -> Option<f64> {
    term.enabled.then(|| uniform(rng, term.range[0], term.range[1]))
}

/// Draws this episode's parameters. Model-level terms are written into `model` (this env's own
/// copy), always relative to the nominal values of `a1.model`, so nothing drifts across resets.
pub fn sample_episode(
    config: &RandomizationConfig,
    a1: &A1Model,
    model: &mut MjModel,
    rng: &mut impl Rng,
) -> EpisodeParams {
    let nominal = &a1.model;
    if let Some(mu) = draw(&config.friction, rng) {
        for friction in model.geom_friction_mut() {
            friction[0] = mu;
        }
    }
    if let Some(damping_ratio) = draw(&config.restitution, rng) {
        for (solref, nominal) in model.geom_solref_mut().iter_mut().zip(nominal.geom_solref()) {
            *solref = [nominal[0], damping_ratio];
        }
    }
    if let Some(added) = draw(&config.added_base_mass, rng) {
        model.body_mass_mut()[a1.trunk_body] = nominal.body_mass()[a1.trunk_body] + added;
    }
    if config.link_mass_scale.enabled {
        for &b in &a1.leg_bodies {
            let scale = uniform(rng, config.link_mass_scale.range[0], config.link_mass_scale.range[1]);
            model.body_mass_mut()[b] = nominal.body_mass()[b] * scale;
            model.body_inertia_mut()[b] = nominal.body_inertia()[b].map(|i| i * scale);
        }
    }
    let action_delay = match draw(&config.action_delay_steps, rng) {
        // A uniform draw over the whole numbers {lo, …, hi}.
        Some(_) => {
            let [lo, hi] = config.action_delay_steps.range.map(|d| d as usize);
            rng.random_range(lo..=hi).min(MAX_ACTION_DELAY)
        }
        None => 0,
    };
    let motor_strength = match config.motor_strength.enabled {
        true => std::array::from_fn(|_| uniform(rng, config.motor_strength.range[0], config.motor_strength.range[1])),
        false => [1.0; 12],
    };
    EpisodeParams {
        action_delay,
        motor_strength,
    }
}
