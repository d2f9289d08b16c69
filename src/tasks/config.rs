//! `[task]`: which task a high-level or flat policy learns, how it is solved, and each task's
//! settings.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

use crate::validate::{check, ConfigError};

/// `[task] kind`: what the robot is asked to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    /// Track a body-frame velocity command (v_x, v_y, ω_z), redrawn every `velocity.resample_s`.
    Velocity,
    /// Reach a goal point drawn around the start.
    #[default]
    Goal,
}

/// `[task] method`: how the task is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskMethod {
    /// PPO from scratch on joint targets, on the task reward plus Table I's regularization.
    #[default]
    Flat,
    /// A high-level PPO policy choosing a skill of `skills` every `hold_steps` steps.
    Hierarchical,
    /// No training: the skill of `skills` whose measured motion fits the command or points at
    /// the goal, re-chosen every `hold_steps` steps.
    Library,
}

/// `[task] skills_from`: the skill policy of `skills` as trained, or its untrained start (the
/// control: what a repertoire of random networks is worth).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SkillsFrom {
    #[default]
    Trained,
    Untrained,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TaskConfig {
    pub kind: TaskKind,
    pub method: TaskMethod,
    /// The run folder (or policy file) of the skills a hierarchical or library method uses.
    pub skills: Option<PathBuf>,
    pub skills_from: SkillsFrom,
    /// Policy steps each chosen skill is held (10 at 50 Hz: 0.2 s, a 5 Hz high level).
    pub hold_steps: usize,
    /// Whole episodes (one env each) a measurement of the task runs.
    pub eval_episodes: usize,
    pub velocity: VelocityTaskConfig,
    pub goal: GoalTaskConfig,
}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            kind: TaskKind::Goal,
            method: TaskMethod::Flat,
            skills: None,
            skills_from: SkillsFrom::Trained,
            hold_steps: 10,
            eval_episodes: 64,
            velocity: VelocityTaskConfig::default(),
            goal: GoalTaskConfig::default(),
        }
    }
}

/// `[task.velocity]`: legged_gym's command tracking.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VelocityTaskConfig {
    /// Range of the commanded forward speed v_x (m/s).
    pub lin_vel_x: [f64; 2],
    /// Range of the commanded lateral speed v_y (m/s).
    pub lin_vel_y: [f64; 2],
    /// Range of the commanded yaw rate ω_z (rad/s).
    pub yaw_rate: [f64; 2],
    /// A new command every this many seconds (and at each episode start).
    pub resample_s: f64,
    /// σ of the tracking terms exp(−‖error‖² / σ) (legged_gym: 0.25).
    pub sigma: f64,
    /// Weight of the linear tracking term (legged_gym: 1), times the policy dt where
    /// `[env.rewards] scale_by_dt`.
    pub lin_vel_weight: f64,
    /// Weight of the yaw-rate tracking term (legged_gym: 0.5), likewise.
    pub yaw_rate_weight: f64,
    /// A step tracks when its planar speed error is below this (m/s).
    pub tolerance: f64,
}

impl Default for VelocityTaskConfig {
    fn default() -> Self {
        Self {
            lin_vel_x: [-1.0, 1.0],
            lin_vel_y: [-0.5, 0.5],
            yaw_rate: [-1.0, 1.0],
            resample_s: 5.0,
            sigma: 0.25,
            lin_vel_weight: 1.0,
            yaw_rate_weight: 0.5,
            tolerance: 0.2,
        }
    }
}

/// `[task.goal]`: reach a point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GoalTaskConfig {
    /// Goals are drawn at a distance in [min_distance, radius] of the start (m), in a uniform direction.
    pub radius: f64,
    pub min_distance: f64,
    /// Reached when the trunk comes this close (m).
    pub success_radius: f64,
    /// Reward per metre of progress toward the goal.
    pub progress_weight: f64,
    /// Reward on arrival (once per episode).
    pub arrival_bonus: f64,
}

impl Default for GoalTaskConfig {
    fn default() -> Self {
        Self {
            radius: 3.0,
            min_distance: 1.0,
            success_radius: 0.5,
            progress_weight: 5.0,
            arrival_bonus: 5.0,
        }
    }
}

fn check_range(range: [f64; 2], field: &str) -> Result<(), ConfigError> {
    check(
        range[0].is_finite() && range[1].is_finite() && range[0] <= range[1],
        field,
        "must be [low, high] with low ≤ high",
    )
}

impl TaskConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(self.hold_steps >= 1, "task.hold_steps", "must be at least 1")?;
        check(self.eval_episodes >= 1, "task.eval_episodes", "must be at least 1")?;
        if self.method != TaskMethod::Flat {
            check(
                self.skills.is_some(),
                "task.skills",
                "names no skills: a hierarchical or library method needs a run folder of trained skills",
            )?;
        }
        let v = &self.velocity;
        check_range(v.lin_vel_x, "task.velocity.lin_vel_x")?;
        check_range(v.lin_vel_y, "task.velocity.lin_vel_y")?;
        check_range(v.yaw_rate, "task.velocity.yaw_rate")?;
        check(
            v.resample_s > 0.0 && v.resample_s.is_finite(),
            "task.velocity.resample_s",
            "must be positive",
        )?;
        check(
            v.sigma > 0.0 && v.sigma.is_finite(),
            "task.velocity.sigma",
            "must be positive",
        )?;
        check(v.tolerance > 0.0, "task.velocity.tolerance", "must be positive")?;
        check(
            v.lin_vel_weight.is_finite() && v.yaw_rate_weight.is_finite(),
            "task.velocity.lin_vel_weight",
            "and yaw_rate_weight must be finite",
        )?;
        let g = &self.goal;
        check(
            g.min_distance >= 0.0 && g.radius >= g.min_distance && g.radius.is_finite(),
            "task.goal.radius",
            "must be at least task.goal.min_distance (≥ 0) and finite",
        )?;
        check(
            g.success_radius > 0.0 && g.success_radius.is_finite(),
            "task.goal.success_radius",
            "must be positive",
        )?;
        check(
            g.progress_weight.is_finite() && g.arrival_bonus.is_finite(),
            "task.goal.progress_weight",
            "and arrival_bonus must be finite",
        )?;
        Ok(())
    }
}
