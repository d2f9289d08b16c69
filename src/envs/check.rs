//! `modskill check`: the model loads, the robot stands under zero action, and random actions run
//! whole episodes without divergence.

use rand::{Rng, SeedableRng};
use std::fmt::Write as _;

use super::config::EnvConfig;
use super::robot_env::REWARD_TERMS;
use super::robot_vec::{RobotEnvError, RobotVecEnv};
use super::vec_env::VecEnv;

/// What `check_env` found.
pub struct CheckReport {
    /// The lines to print.
    pub text: String,
    /// Under zero action for 5 s no env fell, and after the first second (the drop from the reset
    /// height onto the feet) the trunk stayed above the robot file's `min_standing_height` and
    /// upright (g_z < −0.9).
    pub stands: bool,
}

/// Checks the env `config` describes with `num_envs` envs (at least 1).
pub fn check_env(config: &EnvConfig, seed: u64, num_envs: usize) -> Result<CheckReport, RobotEnvError> {
    let mut text = String::new();
    let mut standing = config.clone();
    standing.num_envs = num_envs;
    standing.reset.joint_angle_noise = 0.0;
    standing.reset.base_lin_vel_noise = 0.0;
    standing.reset.base_ang_vel_noise = 0.0;
    let mut env = RobotVecEnv::new(&standing, seed)?;
    let (model, robot) = (&env.context().model, &env.context().robot);
    let _ = writeln!(
        text,
        "robot: {} ({}); model: {} ({} bodies, {:.3} kg, {} actuators, {} joints)",
        robot.name,
        robot.origin,
        model.origin,
        model.model.nbody(),
        model.total_mass(),
        model.model.nu(),
        robot.num_joints()
    );
    let motor = &standing.motor;
    let figures = |pick: fn(&super::motor::Motor) -> f64| {
        let values: Vec<String> = robot.motors.iter().map(|m| pick(m).to_string()).collect();
        let mut unique = values.clone();
        unique.dedup();
        if unique.len() == 1 {
            unique.remove(0)
        } else {
            format!("[{}]", values.join(", "))
        }
    };
    let _ = writeln!(
        text,
        "motors: {:?}, effort limit {} N·m, saturation effort {} N·m, velocity limit {} rad/s; joint damping {}, \
         frictionloss {}; cone {}, impratio {}",
        motor.kind,
        figures(|m| m.effort_limit),
        figures(|m| m.saturation_effort),
        figures(|m| m.velocity_limit),
        motor.joint_damping.map_or("the model's".to_string(), |d| d.to_string()),
        motor
            .joint_frictionloss
            .map_or("the model's".to_string(), |f| f.to_string()),
        if model.model.opt().cone == 1 {
            "elliptic"
        } else {
            "pyramidal"
        },
        model.model.opt().impratio
    );
    let _ = writeln!(
        text,
        "physics dt {} s × {} = policy dt {} s; episode {} steps",
        standing.sim_dt,
        standing.decimation,
        standing.policy_dt(),
        standing.max_episode_steps()
    );

    let steps = (5.0 / standing.policy_dt()).round() as usize;
    let landing = (1.0 / standing.policy_dt()).round() as usize;
    let zeros = vec![0.0; num_envs * env.action_size()];
    let (mut landing_low, mut min_height, mut max_gz, mut falls) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, 0);
    let mut final_height = 0.0f64;
    for t in 0..steps {
        let step = env.step(&zeros).expect("zero actions have the env's shape");
        falls += step.terminated.iter().filter(|&&t| t).count();
        for i in 0..num_envs {
            let base = env.env(i).base_state(&env.context().model);
            if t < landing {
                landing_low = landing_low.min(base.position[2]);
            } else {
                min_height = min_height.min(base.position[2]);
                max_gz = max_gz.max(base.gravity[2]);
            }
            final_height = base.position[2];
        }
    }
    let stands = falls == 0 && min_height > env.context().robot.min_standing_height && max_gz < -0.9;
    let _ = writeln!(
        text,
        "zero action, 5 s, {num_envs} envs: lowest trunk {min_height:.3} m after the first second (landing from the \
         reset height: {landing_low:.3} m; at 5 s: {final_height:.3} m), least upright g_z {max_gz:.3}, falls {falls} → {}",
        if stands { "stands" } else { "DOES NOT STAND" }
    );

    let mut random = config.clone();
    random.num_envs = num_envs;
    let mut env = RobotVecEnv::new(&random, seed)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (mut terminated, mut truncated) = (0, 0);
    let mut term_sums = [0.0f64; REWARD_TERMS.len()];
    let steps = random.max_episode_steps();
    for _ in 0..steps {
        let actions: Vec<f32> = (0..num_envs * env.action_size())
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let step = env.step(&actions).expect("actions have the env's shape");
        terminated += step.terminated.iter().filter(|&&t| t).count();
        truncated += step.truncated.iter().filter(|&&t| t).count();
        for row in step.reward_terms.chunks(REWARD_TERMS.len()) {
            for (sum, v) in term_sums.iter_mut().zip(row) {
                *sum += *v as f64;
            }
        }
    }
    let _ = writeln!(
        text,
        "random actions in [-1, 1], {} s, {num_envs} envs: {terminated} falls, {truncated} time-outs, {} divergence resets",
        random.episode_length_s,
        env.divergence_resets()
    );
    let per_step = (steps * num_envs) as f64;
    let means: Vec<String> = REWARD_TERMS
        .iter()
        .zip(term_sums)
        .map(|(n, s)| format!("{n} {:.4}", s / per_step))
        .collect();
    let _ = writeln!(text, "mean unweighted reward terms per step: {}", means.join(", "));
    Ok(CheckReport { text, stands })
}
