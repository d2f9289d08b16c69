//! Domain randomization (paper Section V-C): what is drawn at every episode start.

use mujoco_rs::prelude::*;
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::randomization_config::{RandomizationConfig, Randomized};
use super::robot_model::RobotModel;

/// The longest action delay, in policy steps, that the action queue holds.
pub const MAX_ACTION_DELAY: usize = 10;

/// The per-episode draws that live outside MuJoCo's model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeParams {
    /// The action applied at step t is the one the policy chose at step t − action_delay.
    pub action_delay: usize,
    /// Scale of each motor's torque, per joint.
    pub motor_strength: Vec<f64>,
    /// Factors on the PD's Kp and Kd.
    pub kp_factor: f64,
    pub kd_factor: f64,
}

impl EpisodeParams {
    /// No delay and nominal motors, for `joints` joints.
    pub fn nominal(joints: usize) -> Self {
        Self {
            action_delay: 0,
            motor_strength: vec![1.0; joints],
            kp_factor: 1.0,
            kd_factor: 1.0,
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
/// copy), always relative to the nominal values of `robot.model`, so nothing drifts across resets.
pub fn sample_episode(
    config: &RandomizationConfig,
    robot: &RobotModel,
    model: &mut MjModel,
    rng: &mut impl Rng,
) -> EpisodeParams {
    let nominal = &robot.model;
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
        model.body_mass_mut()[robot.trunk_body] = nominal.body_mass()[robot.trunk_body] + added;
    }
    if config.link_mass_scale.enabled {
        for &b in &robot.leg_bodies {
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
    let joints = robot.joint_dof_adr.len();
    let motor_strength = match config.motor_strength.enabled {
        true => (0..joints)
            .map(|_| uniform(rng, config.motor_strength.range[0], config.motor_strength.range[1]))
            .collect(),
        false => vec![1.0; joints],
    };
    // The passive joint terms: one value for every leg joint, absolute (not a factor).
    let leg_dofs = &robot.joint_dof_adr;
    if let Some(damping) = draw(&config.joint_damping, rng) {
        leg_dofs.iter().for_each(|&d| model.dof_damping_mut()[d] = damping);
    }
    if let Some(frictionloss) = draw(&config.joint_frictionloss, rng) {
        leg_dofs
            .iter()
            .for_each(|&d| model.dof_frictionloss_mut()[d] = frictionloss);
    }
    if let Some(armature) = draw(&config.joint_armature, rng) {
        leg_dofs.iter().for_each(|&d| model.dof_armature_mut()[d] = armature);
    }
    EpisodeParams {
        action_delay,
        motor_strength,
        kp_factor: draw(&config.kp_factor, rng).unwrap_or(1.0),
        kd_factor: draw(&config.kd_factor, rng).unwrap_or(1.0),
    }
}
