//! The physics audit of task episodes: what the skill audit asks of a skill (joint speeds
//! against the motors' limit, time at the torque limit, power, feet), asked of every episode a
//! way of solving a task ran, so that a solved task is also one the real robot could solve.

use std::fmt::Write as _;

use super::audit::{audit_physics, AuditFlag, AuditLimits, PhysicsAudit};
use crate::envs::PhysicsSample;

/// The audits of a task's episodes, averaged over them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TaskAudit {
    pub episodes: usize,
    /// Seconds audited, all episodes together.
    pub seconds: f64,
    /// The shares of episodes flagged over-speed and torque-bound.
    pub over_speed: f64,
    pub torque_bound: f64,
    /// Means over the episodes.
    pub speed_over_limit_p95: f64,
    pub saturated_fraction: f64,
    pub mean_power: f64,
    pub airborne_fraction: f64,
    /// Steps per second of a foot, the mean over the feet.
    pub step_frequency: f64,
}

impl TaskAudit {
    /// Averages `audits`, one per episode; none gives all zeros.
    pub fn new(audits: &[PhysicsAudit]) -> Self {
        let n = audits.len().max(1) as f64;
        let mean = |f: &dyn Fn(&PhysicsAudit) -> f64| audits.iter().map(f).sum::<f64>() / n;
        let flagged = |flag: AuditFlag| mean(&|a| f64::from(u8::from(a.flags.contains(&flag))));
        Self {
            episodes: audits.len(),
            seconds: audits.iter().map(|a| a.seconds).sum(),
            over_speed: flagged(AuditFlag::OverSpeed),
            torque_bound: flagged(AuditFlag::TorqueBound),
            speed_over_limit_p95: mean(&|a| a.speed_over_limit_p95),
            saturated_fraction: mean(&|a| a.saturated_fraction),
            mean_power: mean(&|a| a.mean_power),
            airborne_fraction: mean(&|a| a.airborne_fraction),
            step_frequency: mean(&|a| a.step_frequency.iter().sum::<f64>() / a.step_frequency.len().max(1) as f64),
        }
    }

    /// The audit of every episode's physics steps (one slice per episode); episodes that lasted
    /// no physics step, or did not record them, are left out.
    pub fn of<'a>(episodes: impl Iterator<Item = &'a [PhysicsSample]>, limits: &AuditLimits) -> Self {
        let audits: Vec<PhysicsAudit> = episodes
            .filter(|physics| !physics.is_empty())
            .map(|physics| audit_physics(physics, limits))
            .collect();
        Self::new(&audits)
    }

    pub fn markdown(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "Physics audit of the {} episodes (MuJoCo's state at every physics step): {:.1} % over-speed (the 95th \
             percentile of |q̇| / v_max above 1; mean of that percentile {:.2}), {:.1} % torque-bound; joints at the \
             torque limit {:.1} % of the time, mechanical power {:.0} W, all feet off the ground {:.1} % of the time, \
             {:.2} steps/s per foot.",
            self.episodes,
            100.0 * self.over_speed,
            self.speed_over_limit_p95,
            100.0 * self.torque_bound,
            100.0 * self.saturated_fraction,
            self.mean_power,
            100.0 * self.airborne_fraction,
            self.step_frequency,
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::{TaskEpisode, TaskSummary};
    use crate::tasks::TaskKind;

    fn limits() -> AuditLimits {
        AuditLimits {
            velocity_limit: vec![10.0, 10.0],
            legs: vec!["L".into()],
            mass: 10.0,
            physics_dt: 0.005,
            moving_speed: 0.1,
            saturated_fraction: 0.3,
        }
    }

    fn episode(speed: f64, saturated: bool) -> TaskEpisode {
        let sample = PhysicsSample {
            joint_vel: vec![speed, 0.0],
            torque: vec![2.0, 0.0],
            saturated: vec![saturated, saturated],
            feet: 1,
        };
        TaskEpisode {
            physics: vec![sample; 100],
            ..Default::default()
        }
    }

    #[test]
    fn the_audit_flags_the_episodes_that_break_the_motors_limits() {
        let episodes = [episode(5.0, false), episode(20.0, true), TaskEpisode::default()];
        let summary = TaskSummary::new(TaskKind::Goal, &episodes, &[]).audited(&limits());
        let audit = summary.audit.expect("audited");
        assert_eq!(audit.episodes, 2, "the episode without physics steps is left out");
        assert!((audit.seconds - 2.0 * 100.0 * 0.005).abs() < 1e-12);
        assert_eq!(audit.over_speed, 0.5);
        assert_eq!(audit.torque_bound, 0.5);
        assert!((audit.saturated_fraction - 0.5).abs() < 1e-12);
        // |τ q̇| = 2 · 5 and 2 · 20 W.
        assert!((audit.mean_power - 25.0).abs() < 1e-9);
        assert!(
            summary.measured.iter().all(|e| e.physics.is_empty()),
            "the samples are dropped"
        );
    }
}
