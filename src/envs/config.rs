//! Settings of the environments. Defaults are the paper's (Section III) and the robot file's
//! (robots/a1.toml: legged_gym's A1 values from ../shared/a1-spec.md); every field is one TOML
//! key of the `[env]`, `[env.reset]`, `[env.rewards]` and `[point_mass]` tables
//! (`[env.randomization]`: `randomization_config`).

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

use super::motor::{Motor, MotorConfig};
use super::per_joint::PerJoint;
use super::randomization_config::RandomizationConfig;
use super::robot::{Mjcf, Robot, RobotSource};
use crate::validate::{check, ConfigError};

/// The robot environment (`[env]`): which robot, and how it is simulated, controlled and
/// rewarded. The robot's own figures (pose, gains, motor limits, start height) come from its
/// robot file; each one set here overrides it. A parsed config has every one of them filled in
/// (`fill_from_robot`), so the resolved config a run writes names the values it trained with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default = "EnvConfig::unfilled", deny_unknown_fields)]
pub struct EnvConfig {
    /// Parallel environments N (paper: 4096).
    pub num_envs: usize,
    /// Worker threads that step the envs; 0 = one per core.
    pub num_threads: usize,
    /// The robot: a built-in one (`a1`, `go2`) or the path of a robot file (robots/a1.toml shows
    /// what one holds).
    pub robot: String,
    /// MJCF file to load instead of the robot file's model; it must have the bodies, joints and
    /// foot geoms the robot file names (a position-servo model is turned into torque motors).
    pub model: Option<PathBuf>,
    /// Physics timestep in seconds (paper: 200 Hz).
    pub sim_dt: f64,
    /// Physics steps per policy step (paper: 4, so the policy runs at 50 Hz).
    pub decimation: usize,
    /// Episode length in seconds before truncation (20 s = 1000 policy steps).
    pub episode_length_s: f64,
    /// q* = q_default + action_scale · a (robot file; A1: 0.25).
    pub action_scale: Option<f64>,
    /// Actions are clipped to ±action_clip before use (rsl_rl's convention: 100).
    pub action_clip: f64,
    /// PD stiffness Kp in N·m/rad (robot file; paper: 20).
    pub kp: Option<f64>,
    /// PD damping Kd in N·m·s/rad (robot file; paper: 0.5).
    pub kd: Option<f64>,
    /// The motors behind the PD law: a DC motor's torque–speed limits, passive joint damping
    /// and friction (`[env.motor]`).
    pub motor: MotorConfig,
    /// MuJoCo's contact settings (`[env.contact]`).
    pub contact: ContactConfig,
    /// Reference pose q_default in rad, in the robot file's joint order (robot file; A1: FR, FL,
    /// RR, RL × hip, thigh, calf).
    pub default_joint_angles: Option<Vec<f64>>,
    /// Where episodes start.
    pub reset: ResetConfig,
    /// Weights of the regularization reward r^R (paper Table I).
    pub rewards: RegularizationConfig,
    /// Domain randomization (paper Section V-C), each term switchable.
    pub randomization: RandomizationConfig,
}

impl Default for EnvConfig {
    /// The paper's settings on the built-in A1, its figures filled in from robots/a1.toml.
    fn default() -> Self {
        Self::for_robot("a1").expect("the built-in A1 robot file is valid (tested)")
    }
}

impl EnvConfig {
    /// The default settings on `robot` (a built-in name or a robot file), its figures filled in.
    pub fn for_robot(robot: &str) -> Result<Self, ConfigError> {
        let mut config = Self {
            robot: robot.to_string(),
            ..Self::unfilled()
        };
        config.fill_from_robot()?;
        Ok(config)
    }

    /// The defaults with the robot's figures unset: what a TOML `[env]` table is read onto, so
    /// that the figures it leaves out come from its own robot.
    fn unfilled() -> Self {
        Self {
            num_envs: 4096,
            num_threads: 0,
            robot: "a1".to_string(),
            model: None,
            sim_dt: 0.005,
            decimation: 4,
            episode_length_s: 20.0,
            action_scale: None,
            action_clip: 100.0,
            kp: None,
            kd: None,
            motor: MotorConfig::default(),
            contact: ContactConfig::default(),
            default_joint_angles: None,
            reset: ResetConfig::default(),
            rewards: RegularizationConfig::default(),
            randomization: RandomizationConfig::default(),
        }
    }

    /// Sets every robot figure the config leaves unset to the robot file's value.
    pub fn fill_from_robot(&mut self) -> Result<(), ConfigError> {
        let file = RobotSource::find(&self.robot)?.file;
        self.action_scale.get_or_insert(file.action_scale);
        self.kp.get_or_insert(file.kp);
        self.kd.get_or_insert(file.kd);
        self.default_joint_angles.get_or_insert(file.default_joint_angles);
        self.motor.effort_limit.get_or_insert(file.effort_limit);
        self.motor.saturation_effort.get_or_insert(file.saturation_effort);
        self.motor.velocity_limit.get_or_insert(file.velocity_limit);
        self.reset.base_height.get_or_insert(file.start_height);
        Ok(())
    }

    /// The robot this config simulates: its robot file with the config's overrides applied.
    pub fn robot(&self) -> Result<Robot, ConfigError> {
        let source = RobotSource::find(&self.robot)?;
        let file = source.file;
        let n = file.joints.len();
        let default_joint_angles = self.default_joint_angles.clone().unwrap_or(file.default_joint_angles);
        check(
            default_joint_angles.len() == n && default_joint_angles.iter().all(|q| q.is_finite()),
            "env.default_joint_angles",
            &format!("must be {n} finite angles in rad, one per joint of {}", source.origin),
        )?;
        let figure =
            |set: &Option<PerJoint>, own: &PerJoint, field: &str| set.as_ref().unwrap_or(own).per_joint(n, field);
        let effort = figure(&self.motor.effort_limit, &file.effort_limit, "env.motor.effort_limit")?;
        let saturation = figure(
            &self.motor.saturation_effort,
            &file.saturation_effort,
            "env.motor.saturation_effort",
        )?;
        let velocity = figure(
            &self.motor.velocity_limit,
            &file.velocity_limit,
            "env.motor.velocity_limit",
        )?;
        let motors = (0..n)
            .map(|j| Motor {
                kind: self.motor.kind,
                effort_limit: effort[j],
                saturation_effort: saturation[j],
                velocity_limit: velocity[j],
            })
            .collect();
        Ok(Robot {
            name: file.name,
            origin: source.origin,
            mjcf: self.model.clone().map_or(source.mjcf, Mjcf::File),
            trunk: file.trunk,
            joints: file.joints,
            legs: file.legs,
            default_joint_angles,
            action_scale: self.action_scale.unwrap_or(file.action_scale),
            kp: self.kp.unwrap_or(file.kp),
            kd: self.kd.unwrap_or(file.kd),
            motors,
            start_height: self.reset.base_height.unwrap_or(file.start_height),
            min_standing_height: file.min_standing_height,
        })
    }

    pub fn policy_dt(&self) -> f64 {
        self.sim_dt * self.decimation as f64
    }

    /// Policy steps per episode (20 s at 50 Hz = 1000).
    pub fn max_episode_steps(&self) -> usize {
        (self.episode_length_s / self.policy_dt()).round() as usize
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        check(self.num_envs > 0, "env.num_envs", "must be at least 1")?;
        check(
            self.sim_dt > 0.0 && self.sim_dt.is_finite(),
            "env.sim_dt",
            "must be a positive number of seconds",
        )?;
        check(self.decimation > 0, "env.decimation", "must be at least 1")?;
        check(
            self.max_episode_steps() > 0,
            "env.episode_length_s",
            "must be at least one policy step long",
        )?;
        check(
            self.action_scale.is_none_or(|s| s > 0.0),
            "env.action_scale",
            "must be positive",
        )?;
        check(self.action_clip > 0.0, "env.action_clip", "must be positive")?;
        check(
            self.kp.is_none_or(|k| k >= 0.0) && self.kd.is_none_or(|k| k >= 0.0),
            "env.kp / env.kd",
            "PD gains must be non-negative",
        )?;
        self.motor.validate()?;
        self.contact.validate()?;
        self.reset.validate()?;
        self.randomization.validate()?;
        self.robot().map(|_| ())
    }
}

/// MuJoCo's friction cone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum FrictionCone {
    /// Linearized with 2·(condim − 1) edges: cheaper, slightly anisotropic.
    Pyramidal,
    /// The exact friction cone (Menagerie's A1 uses it, with impratio 100).
    Elliptic,
}

/// `[env.contact]`: overrides of the model file's contact settings. Unset fields keep the
/// model's own (the built-in A1: pyramidal cone, impratio 1).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactConfig {
    pub cone: Option<FrictionCone>,
    /// Ratio of frictional to normal constraint impedance (MuJoCo's `impratio`, ≥ 1 in practice;
    /// large values make friction harder, against slipping).
    pub impratio: Option<f64>,
}

impl ContactConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        check(
            self.impratio.is_none_or(|r| r > 0.0 && r.is_finite()),
            "env.contact.impratio",
            "must be a positive number",
        )
    }
}

/// Initial state of each episode (`[env.reset]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ResetConfig {
    /// Trunk height at the start of an episode in m (robot file's `start_height`; A1: 0.42, a
    /// short drop as legged_gym's).
    pub base_height: Option<f64>,
    /// Joint angles start at q_default + U(−n, n) rad (clipped to the joint range).
    pub joint_angle_noise: f64,
    /// Base linear velocity starts at U(−n, n) m/s on each axis.
    pub base_lin_vel_noise: f64,
    /// Base angular velocity starts at U(−n, n) rad/s on each axis.
    pub base_ang_vel_noise: f64,
}

impl Default for ResetConfig {
    fn default() -> Self {
        Self {
            base_height: None,
            joint_angle_noise: 0.1,
            base_lin_vel_noise: 0.2,
            base_ang_vel_noise: 0.2,
        }
    }
}

impl ResetConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        check(
            self.base_height.is_none_or(|h| h > 0.0),
            "env.reset.base_height",
            "must be positive (m)",
        )?;
        for (value, field) in [
            (self.joint_angle_noise, "env.reset.joint_angle_noise"),
            (self.base_lin_vel_noise, "env.reset.base_lin_vel_noise"),
            (self.base_ang_vel_noise, "env.reset.base_ang_vel_noise"),
        ] {
            check(
                value >= 0.0 && value.is_finite(),
                field,
                "must be a non-negative number",
            )?;
        }
        Ok(())
    }
}

/// Weights of the regularization terms (paper Table I), `[env.rewards]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RegularizationConfig {
    /// Weight of v_z² (body frame).
    pub lin_vel_z: f64,
    /// Weight of ω_x² + ω_y² (body frame).
    pub ang_vel_xy: f64,
    /// Weight of Σ τ².
    pub torque: f64,
    /// Weight of Σ q̈² (q̈ by finite difference over the policy step, as legged_gym).
    pub joint_acc: f64,
    /// Weight of Σ (a_t − a_{t−1})².
    pub action_rate: f64,
    /// Weight of the number of trunk/thigh/calf bodies touching the ground.
    pub collision: f64,
    /// Multiply every weighted term by the policy dt (0.02 s), as legged_gym does. The paper
    /// does not say; on by default because Table I's weights are legged_gym's, which assume it.
    pub scale_by_dt: bool,
}

impl Default for RegularizationConfig {
    fn default() -> Self {
        Self {
            lin_vel_z: -2.0,
            ang_vel_xy: -0.05,
            torque: -1e-5,
            joint_acc: -2.5e-7,
            action_rate: -0.01,
            collision: -1.0,
            scale_by_dt: true,
        }
    }
}

impl RegularizationConfig {
    /// The weights in the column order of `RobotEnv::REWARD_TERMS`.
    pub fn weights(&self) -> [f64; 6] {
        [
            self.lin_vel_z,
            self.ang_vel_xy,
            self.torque,
            self.joint_acc,
            self.action_rate,
            self.collision,
        ]
    }
}

/// The 2-D point-mass environment for fast algorithm tests (`[point_mass]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PointMassConfig {
    pub num_envs: usize,
    /// Seconds per step.
    pub dt: f64,
    /// Steps per episode.
    pub episode_steps: usize,
    /// Mass in kg; the action is a force in N, clipped to ±max_force per axis.
    pub mass: f64,
    pub max_force: f64,
    /// Linear drag coefficient in N·s/m.
    pub drag: f64,
    /// The position is confined to [−arena, arena]² m (the walls stop the velocity).
    pub arena: f64,
    /// Reward −|p − goal| each step, with a goal drawn per episode in [−goal_range, goal_range]²
    /// and given to the policy; without it the env has no extrinsic reward.
    pub goal_reward: bool,
    pub goal_range: f64,
}

impl Default for PointMassConfig {
    fn default() -> Self {
        Self {
            num_envs: 64,
            dt: 0.1,
            episode_steps: 50,
            mass: 1.0,
            max_force: 1.0,
            drag: 0.5,
            arena: 2.0,
            goal_reward: false,
            goal_range: 1.5,
        }
    }
}

impl PointMassConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(self.num_envs > 0, "point_mass.num_envs", "must be at least 1")?;
        check(self.dt > 0.0, "point_mass.dt", "must be positive (s)")?;
        check(self.episode_steps > 0, "point_mass.episode_steps", "must be at least 1")?;
        check(self.mass > 0.0, "point_mass.mass", "must be positive (kg)")?;
        check(self.max_force > 0.0, "point_mass.max_force", "must be positive (N)")?;
        check(self.drag >= 0.0, "point_mass.drag", "must be non-negative")?;
        check(self.arena > 0.0, "point_mass.arena", "must be positive (m)")?;
        check(
            self.goal_range >= 0.0 && self.goal_range <= self.arena,
            "point_mass.goal_range",
            "must lie in [0, arena]",
        )
    }
}
