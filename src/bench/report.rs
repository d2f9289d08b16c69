//! The whole `modskill bench` report: physics at each env count and under each friction cone,
//! then (unless physics alone is asked for) the networks on each backend and precision, the
//! training loop at each env count, and the PyTorch reference.

use std::path::Path;

use super::networks::{networks, NetworkRow};
use super::torch::{torch_reference, TorchError};
use super::{contact_markdown, contact_settings, networks_markdown, physics, physics_markdown, training_loop};
use crate::algo::{DeviceError, DeviceKind};
use crate::config::{Config, ConfigError};
use crate::envs::RobotEnvError;
use crate::models::Precision;
use crate::robot_training::RobotTrainError;

/// Updates timed each way in the blocks' table (each about 4 s at 4096 envs on a 2-core Zen 5).
const BLOCK_ROUNDS: usize = 4;

#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Env(#[from] RobotEnvError),
    #[error(transparent)]
    Device(#[from] DeviceError),
    #[error(transparent)]
    Train(#[from] RobotTrainError),
    #[error(transparent)]
    Torch(#[from] TorchError),
    #[error("{0}")]
    Usage(String),
}

/// What to measure.
pub struct BenchSettings<'a> {
    /// The config whose env and training settings are measured.
    pub config: &'a Path,
    /// Physics alone, without the networks and the loop.
    pub physics_only: bool,
    /// Env counts of the physics table.
    pub envs: &'a [usize],
    /// Env counts of the training-loop rows.
    pub loop_envs: &'a [usize],
    /// Policy steps per physics measurement.
    pub steps: usize,
    pub backends: &'a [DeviceKind],
    pub precisions: &'a [Precision],
    /// A Python with PyTorch for the reference, if any.
    pub torch: Option<&'a Path>,
    /// The command line, for the report's header.
    pub command: &'a str,
}

/// The report as markdown.
pub fn report(s: &BenchSettings) -> Result<String, BenchError> {
    if s.envs.is_empty() || s.envs.contains(&0) || s.loop_envs.contains(&0) || s.steps == 0 {
        return Err(BenchError::Usage(
            "--envs and --loop-envs need positive env counts and --steps a positive number".into(),
        ));
    }
    let config = Config::from_file(s.config)?;
    let robot = config.env.robot()?;
    for backend in s.backends {
        backend.open()?; // fail before the physics runs, not after
    }
    let physics_rows = physics(&config.env, s.envs, s.steps)?;
    let mut md = physics_markdown(&physics_rows, s.command, s.steps);
    let largest = s.envs.iter().copied().max().unwrap_or(256);
    md.push_str(&contact_markdown(&contact_settings(&config.env, largest, s.steps)?));
    if s.physics_only {
        return Ok(md);
    }
    let envs = config.env.num_envs;
    let minibatch = envs * config.train.steps_per_env / config.ppo.minibatches;
    // bf16 products exist on flex, where the CPU has the kernel.
    let variants: Vec<(DeviceKind, Precision)> = s
        .backends
        .iter()
        .flat_map(|&b| s.precisions.iter().map(move |&p| (b, p)))
        .filter(|&(b, p)| p == Precision::F32 || (b == DeviceKind::Flex && p.runs_here()))
        .collect();
    let network_rows: Vec<NetworkRow> = variants
        .iter()
        .map(|&(b, p)| networks(b, p, envs, minibatch, config.skills.count, &robot))
        .collect::<Result<_, _>>()?;
    // The reference step taken apart where its products are recorded: f32 on flex.
    let step_apart = variants
        .contains(&(DeviceKind::Flex, Precision::F32))
        .then(|| super::step_apart::mlp_step_apart(&burn::prelude::Device::flex(), 4096))
        .flatten();
    let mut loops = Vec::new();
    for &(b, p) in &variants {
        for &n in s.loop_envs {
            loops.push(training_loop(&config, b, p, n)?);
        }
    }
    if let Some(python) = s.torch {
        md.push_str(&torch_reference(python, &network_rows)?);
    }
    md.push_str(&networks_markdown(
        &network_rows,
        step_apart.as_ref(),
        &loops,
        &physics_rows,
        minibatch,
        envs,
        &s.config.display().to_string(),
    ));
    let largest_loop = s.loop_envs.iter().copied().max().unwrap_or(0);
    if largest_loop * config.train.steps_per_env / config.ppo.minibatches > crate::algo::BLOCK_ROWS {
        let mut flex_f32 = config.clone();
        flex_f32.train.device = DeviceKind::Flex;
        flex_f32.train.precision = Precision::F32;
        let row = super::blocks::ppo_update_in_blocks(&flex_f32, largest_loop, BLOCK_ROUNDS)?;
        md.push_str(&super::blocks::blocks_markdown(&row));
    }
    Ok(md)
}
