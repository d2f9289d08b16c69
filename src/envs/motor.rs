//! The robot's motors as the paper's stack models them (Isaac Lab's Unitree A1: a DC motor behind
//! the PD law), or an ideal torque source for comparison (`[env.motor]`), one per joint.
//!
//! DC motor: the torque available in each direction falls linearly with the joint's speed,
//!   τ_max(q̇) = clip(τ_sat (1 − q̇/v_max), 0, τ_lim),
//!   τ_min(q̇) = clip(τ_sat (−1 − q̇/v_max), −τ_lim, 0),
//! and the PD torque is clipped to [τ_min, τ_max]: at q̇ = v_max no torque is left that would
//! speed the joint up further. Ideal: the PD torque clipped to ±τ_lim whatever the speed.

use serde::{Deserialize, Serialize};

use super::per_joint::PerJoint;
use crate::validate::{check, ConfigError};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MotorKind {
    /// Torque falls with speed to zero at the velocity limit (Isaac Lab's `DCMotorCfg`).
    Dc,
    /// A plain ±effort_limit clip at every speed (no torque–speed curve).
    Ideal,
}

/// `[env.motor]`: the motor model, and overrides of the robot file's motor limits (each given
/// once for every joint or once per joint; the A1's are Isaac Lab's `UNITREE_A1_CFG` legs:
/// `DCMotorCfg(effort_limit=33.5, saturation_effort=33.5, velocity_limit=21.0, friction=0.0)`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotorConfig {
    pub kind: MotorKind,
    /// τ_lim: the largest torque the motor gives at any speed, in N·m (robot file; A1: 33.5).
    pub effort_limit: Option<PerJoint>,
    /// τ_sat: the stall torque of the torque–speed line, in N·m (robot file; A1: 33.5). Domain
    /// randomization's motor strength scales it (and, for an ideal motor, the effort limit).
    pub saturation_effort: Option<PerJoint>,
    /// v_max: the joint speed at which a DC motor has no torque left, in rad/s (robot file; A1: 21).
    pub velocity_limit: Option<PerJoint>,
    /// Passive joint damping in N·m·s/rad, written into MuJoCo's model for the robot's joints
    /// (integrated implicitly by the solver). Unset: the model file's own value (the built-in
    /// A1: 0, as Isaac Lab's A1, whose only damping is the PD's Kd).
    pub joint_damping: Option<f64>,
    /// Dry joint friction (MuJoCo's frictionloss) in N·m, written like `joint_damping`.
    /// Unset: the model file's own value (the built-in A1: 0, as Isaac Lab's A1's friction 0.0).
    pub joint_frictionloss: Option<f64>,
}

impl Default for MotorConfig {
    fn default() -> Self {
        Self {
            kind: MotorKind::Dc,
            effort_limit: None,
            saturation_effort: None,
            velocity_limit: None,
            joint_damping: None,
            joint_frictionloss: None,
        }
    }
}

impl MotorConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = |v: &Option<PerJoint>| match v {
            None => true,
            Some(PerJoint::All(v)) => *v > 0.0 && v.is_finite(),
            Some(PerJoint::Each(values)) => values.iter().all(|v| *v > 0.0 && v.is_finite()),
        };
        check(
            positive(&self.effort_limit),
            "env.motor.effort_limit",
            "must be a positive torque (N·m)",
        )?;
        check(
            positive(&self.saturation_effort),
            "env.motor.saturation_effort",
            "must be a positive torque (N·m)",
        )?;
        check(
            positive(&self.velocity_limit),
            "env.motor.velocity_limit",
            "must be a positive joint speed (rad/s)",
        )?;
        for (value, field) in [
            (self.joint_damping, "env.motor.joint_damping"),
            (self.joint_frictionloss, "env.motor.joint_frictionloss"),
        ] {
            check(
                value.is_none_or(|v| v >= 0.0 && v.is_finite()),
                field,
                "must be a non-negative number (or left out for the model file's own)",
            )?;
        }
        Ok(())
    }
}

/// One joint's motor: the model and its limits, resolved from the robot file and `[env.motor]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motor {
    pub kind: MotorKind,
    /// τ_lim (N·m).
    pub effort_limit: f64,
    /// τ_sat (N·m).
    pub saturation_effort: f64,
    /// v_max (rad/s).
    pub velocity_limit: f64,
}

/// What the motor made of one PD torque.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorOutput {
    /// The torque applied to the joint.
    pub torque: f64,
    /// The PD law asked for more than the motor had at this speed.
    pub saturated: bool,
}

impl Motor {
    /// The range [τ_min, τ_max] of torques the motor can give at joint speed `qd`, with its
    /// strength scaled by `strength` (1 nominal).
    pub fn torque_range(&self, qd: f64, strength: f64) -> [f64; 2] {
        match self.kind {
            MotorKind::Ideal => {
                let limit = strength * self.effort_limit;
                [-limit, limit]
            }
            MotorKind::Dc => {
                let (sat, lim, ratio) = (
                    strength * self.saturation_effort,
                    self.effort_limit,
                    qd / self.velocity_limit,
                );
                [
                    (sat * (-1.0 - ratio)).clamp(-lim, 0.0),
                    (sat * (1.0 - ratio)).clamp(0.0, lim),
                ]
            }
        }
    }

    /// The torque the motor applies when the PD law asks for `tau_pd` at joint speed `qd`.
    pub fn apply(&self, tau_pd: f64, qd: f64, strength: f64) -> MotorOutput {
        let [lo, hi] = self.torque_range(qd, strength);
        let torque = tau_pd.clamp(lo, hi);
        MotorOutput {
            torque,
            saturated: torque != tau_pd,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn a1() -> Motor {
        Motor {
            kind: MotorKind::Dc,
            effort_limit: 33.5,
            saturation_effort: 33.5,
            velocity_limit: 21.0,
        }
    }

    #[test]
    fn dc_motor_at_rest_gives_the_stall_torque_both_ways() {
        assert_eq!(a1().torque_range(0.0, 1.0), [-33.5, 33.5]);
        assert_eq!(
            a1().apply(50.0, 0.0, 1.0),
            MotorOutput {
                torque: 33.5,
                saturated: true
            }
        );
        assert_eq!(
            a1().apply(-10.0, 0.0, 1.0),
            MotorOutput {
                torque: -10.0,
                saturated: false
            }
        );
    }

    #[test]
    fn dc_motor_torque_falls_with_speed_by_hand_values() {
        // q̇ = 10.5 rad/s, half of v_max: forward τ_sat (1 − 0.5) = 16.75; backward
        // τ_sat (−1 − 0.5) = −50.25, clipped to the effort limit −33.5.
        assert_eq!(a1().torque_range(10.5, 1.0), [-33.5, 16.75]);
        // At v_max nothing is left in the direction of motion; at 2 v_max nothing either way
        // but braking (τ_sat (−1 − 2) = −100.5 → −33.5).
        assert_eq!(a1().torque_range(21.0, 1.0), [-33.5, 0.0]);
        assert_eq!(a1().torque_range(42.0, 1.0), [-33.5, 0.0]);
        assert_eq!(
            a1().apply(5.0, 21.0, 1.0),
            MotorOutput {
                torque: 0.0,
                saturated: true
            }
        );
        // Beyond v_max the motor may still brake: τ_min stays at the effort limit.
        assert_eq!(a1().apply(-20.0, 30.0, 1.0).torque, -20.0);
    }

    #[test]
    fn dc_motor_is_sign_symmetric() {
        for qd in [0.0, 3.0, 10.5, 21.0, 25.0] {
            let [lo, hi] = a1().torque_range(qd, 1.0);
            let [lo_neg, hi_neg] = a1().torque_range(-qd, 1.0);
            assert_eq!((lo, hi), (-hi_neg, -lo_neg), "q̇ = {qd}");
            for tau in [-40.0, -12.0, 0.0, 7.0, 40.0] {
                assert_eq!(a1().apply(tau, qd, 1.0).torque, -a1().apply(-tau, -qd, 1.0).torque);
            }
        }
    }

    #[test]
    fn strength_scales_the_saturation_effort() {
        // 0.9 × 33.5 = 30.15 at rest; at q̇ = 10.5: 30.15 × 0.5 = 15.075.
        let [lo, hi] = a1().torque_range(0.0, 0.9);
        assert!((lo + 30.15).abs() < 1e-12 && (hi - 30.15).abs() < 1e-12);
        assert!((a1().torque_range(10.5, 0.9)[1] - 15.075).abs() < 1e-12);
        // Stronger than nominal: more torque at speed, still capped by the effort limit at rest.
        assert_eq!(a1().torque_range(0.0, 1.1), [-33.5, 33.5]);
        assert!((a1().torque_range(10.5, 1.1)[1] - 18.425).abs() < 1e-12);
    }

    #[test]
    fn ideal_motor_ignores_speed() {
        let ideal = Motor {
            kind: MotorKind::Ideal,
            ..a1()
        };
        assert_eq!(ideal.torque_range(40.0, 1.0), [-33.5, 33.5]);
        assert_eq!(ideal.apply(20.0, 40.0, 1.0).torque, 20.0);
    }

    #[test]
    fn bad_figures_are_refused_by_field() {
        let bad = MotorConfig {
            velocity_limit: Some(PerJoint::All(0.0)),
            ..MotorConfig::default()
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("env.motor.velocity_limit"));
        let bad = MotorConfig {
            joint_damping: Some(-1.0),
            ..MotorConfig::default()
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("env.motor.joint_damping"));
    }
}
