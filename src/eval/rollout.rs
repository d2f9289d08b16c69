//! Skill rollouts: every skill's deterministic policy (the Gaussian mean), side by side in
//! parallel envs, from the settled standing pose, with randomization off.

use std::path::PathBuf;

use super::config::EvalConfig;
use crate::algo::CheckpointError;
use crate::config::ConfigError;
use crate::envs::{
    EnvConfig, EnvError, PhysicsSample, RandomizationConfig, ResetConfig, RobotEnvError, RobotVecEnv, VecEnv,
};
pub use crate::trained::TrainedPolicy;
use crate::trained::TrainedPolicyError;

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Robot(#[from] RobotEnvError),
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error(transparent)]
    Trained(#[from] TrainedPolicyError),
    #[error("{path}: {message}")]
    Policy { path: PathBuf, message: String },
    #[error("{path}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{0}")]
    Usage(String),
}

/// What one skill did, step by step, until the end or its fall.
#[derive(Debug, Clone, Default)]
pub struct SkillTrajectory {
    pub skill: usize,
    /// [v, ω, g] in the body frame (m/s, rad/s, unit vector), the coverage dimensions.
    pub motion: Vec<[f64; 9]>,
    /// The whole o^m the objective sees, flat, one row at the start and one after each step:
    /// `motion.len() + 1` rows of `motion_obs_width`.
    pub motion_obs: Vec<f32>,
    pub motion_obs_width: usize,
    pub base_position: Vec<[f64; 3]>,
    /// Where the base was when the rollout began (after settling).
    pub start_position: [f64; 3],
    /// Joint angles in policy order.
    pub joint_pos: Vec<Vec<f64>>,
    /// MuJoCo's qpos at every policy step, for replaying the rollout in MuJoCo's own viewer.
    pub qpos: Vec<Vec<f64>>,
    /// Ground contact of the feet (bit l: leg l of the robot file).
    pub feet: Vec<u8>,
    /// Seconds into the rollout at which the trunk touched the ground.
    pub fell_at: Option<f64>,
    pub dt: f64,
    /// Every physics step up to the end or the fall, for the physics audit.
    pub physics: Vec<PhysicsSample>,
}

impl SkillTrajectory {
    /// The motion samples from `from_s` seconds on.
    pub fn motion_after(&self, from_s: f64) -> &[[f64; 9]] {
        let start = ((from_s / self.dt).round() as usize).min(self.motion.len());
        &self.motion[start..]
    }
}

/// The env evaluation runs in: one env per skill, nominal physics, no reset noise, and an
/// episode long enough for settling and the whole rollout.
pub fn evaluation_env(config: &EnvConfig, skills: usize, eval: &EvalConfig) -> EnvConfig {
    EnvConfig {
        num_envs: skills,
        randomization: RandomizationConfig::default(),
        reset: ResetConfig {
            joint_angle_noise: 0.0,
            base_lin_vel_noise: 0.0,
            base_ang_vel_noise: 0.0,
            ..config.reset.clone()
        },
        episode_length_s: eval.settle_s + eval.seconds + 1.0,
        ..config.clone()
    }
}

/// Rolls out each skill in `skills` for `eval.seconds` after `eval.settle_s` of standing, in the
/// env the policy was trained in.
pub fn rollout_skills(
    policy: &TrainedPolicy,
    skills: &[usize],
    eval: &EvalConfig,
) -> Result<Vec<SkillTrajectory>, EvalError> {
    rollout_skills_in(policy, &policy.config.env, skills, eval)
}

/// Rolls out each skill in the env `env` describes (another model or other contact settings
/// than the policy was trained with: sim-to-sim), with evaluation's nominal conditions.
pub fn rollout_skills_in(
    policy: &TrainedPolicy,
    env: &EnvConfig,
    skills: &[usize],
    eval: &EvalConfig,
) -> Result<Vec<SkillTrajectory>, EvalError> {
    eval.validate()?;
    if let Some(&bad) = skills.iter().find(|&&k| k >= policy.config.skills.count) {
        return Err(EvalError::Usage(format!(
            "skill {bad} does not exist: the run has {} skills (0 … {})",
            policy.config.skills.count,
            policy.config.skills.count - 1
        )));
    }
    let config = evaluation_env(env, skills.len(), eval);
    let mut env = RobotVecEnv::new(&config, policy.config.seed)?;
    let dt = env.step_dt();
    let zeros = vec![0.0; skills.len() * env.action_size()];
    for _ in 0..(eval.settle_s / dt).round() as usize {
        env.step(&zeros)?;
    }
    env.for_each_env(|_, e, _| e.record_physics(true));
    let d_m = env.motion_obs_size();
    let start = env.refresh_obs();
    let (mut obs, start_motion) = (start.obs_policy.clone(), start.obs_motion.clone());
    let mut out: Vec<SkillTrajectory> = skills
        .iter()
        .enumerate()
        .map(|(i, &skill)| SkillTrajectory {
            skill,
            dt,
            start_position: env.env(i).base_state(&env.context().model).position,
            motion_obs: start_motion[i * d_m..(i + 1) * d_m].to_vec(),
            motion_obs_width: d_m,
            ..Default::default()
        })
        .collect();
    for t in 0..(eval.seconds / dt).round() as usize {
        let actions = policy.act(&obs, skills);
        let step = env.step(&actions)?;
        let (terminated, motion) = (step.terminated.clone(), step.final_obs_motion.clone());
        obs.copy_from_slice(&step.obs_policy);
        for (i, traj) in out.iter_mut().enumerate() {
            let physics = env.env_mut(i).0.take_physics_samples();
            if traj.fell_at.is_some() {
                continue;
            }
            if terminated[i] {
                traj.fell_at = Some((t + 1) as f64 * dt);
                continue;
            }
            let model = &env.context().model;
            let e = env.env(i);
            traj.motion.push(std::array::from_fn(|d| motion[i * d_m + d] as f64));
            traj.motion_obs.extend_from_slice(&motion[i * d_m..(i + 1) * d_m]);
            traj.base_position.push(e.base_state(model).position);
            traj.joint_pos.push(e.joint_pos(model));
            traj.qpos.push(e.qpos().to_vec());
            traj.feet.push(e.ground_contacts(model).feet);
            traj.physics.extend(physics);
        }
    }
    Ok(out)
}
