//! A trained run's skill policy, frozen: loaded from its policy.bin (or a snapshot), acting with
//! its Gaussian mean on [normalize(o^p), code(skill)] as it was trained.

use burn::module::Module;
use burn::prelude::*;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;
use std::path::{Path, PathBuf};

use crate::algo::{
    draw_parameters, module_bytes, value_heads, CheckpointError, PolicyInput, PolicySnapshot, RunDir, RunningNorm,
};
use crate::config::{Config, ConfigError};
use crate::envs::Robot;
use crate::models::ActorCritic;

#[derive(Debug, thiserror::Error)]
pub enum TrainedPolicyError {
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("{path}: {message}")]
    Policy { path: PathBuf, message: String },
    #[error("{0}")]
    Missing(String),
}

/// A trained run's policy, ready to act.
pub struct TrainedPolicy {
    pub config: Config,
    /// The robot it was trained on, with the config's overrides.
    pub robot: Robot,
    pub model: ActorCritic,
    /// [normalize(o^p), code(skill)] as the policy was trained on it.
    pub input: PolicyInput,
    pub iteration: usize,
    device: Device,
}

impl TrainedPolicy {
    /// The policy of the run in `dir` (its `policy.bin`).
    pub fn load(dir: &Path) -> Result<Self, TrainedPolicyError> {
        let path = Self::policy_file(dir)?;
        Self::from_snapshot(&path)
    }

    /// The policy of the run in `dir` whose actions are `outputs` values wide (a task policy's:
    /// a high-level one chooses among skills, a flat one drives the joints).
    pub fn load_for(dir: &Path, outputs: usize) -> Result<Self, TrainedPolicyError> {
        Self::from_snapshot_for(&Self::policy_file(dir)?, outputs)
    }

    /// The policy saved in the snapshot file `path`, its actions `outputs` values wide.
    pub fn from_snapshot_for(path: &Path, outputs: usize) -> Result<Self, TrainedPolicyError> {
        Self::from_policy_snapshot(PolicySnapshot::load(path)?, path, Some(outputs))
    }

    fn policy_file(dir: &Path) -> Result<PathBuf, TrainedPolicyError> {
        let path = RunDir::new(dir).policy();
        if !path.exists() {
            return Err(TrainedPolicyError::Missing(format!(
                "{} has no trained policy ({} is missing): train it first",
                dir.display(),
                path.display()
            )));
        }
        Ok(path)
    }

    /// The policy saved in the snapshot file `path` (a run's policy.bin, or one of its snapshots/).
    pub fn from_snapshot(path: &Path) -> Result<Self, TrainedPolicyError> {
        Self::from_policy_snapshot(PolicySnapshot::load(path)?, path, None)
    }

    /// The policy a run of `config` starts from, before any training: its networks as the
    /// trainer draws them for `config.seed`, an identity observation normalizer. The control
    /// a consumer of skills measures trained skills against.
    pub fn untrained(config: &Config) -> Result<Self, TrainedPolicyError> {
        let robot = config.env.robot()?;
        let d_obs = robot.policy_obs_size();
        let model_config = config
            .policy
            .model(d_obs, config.skills.code_width(), robot.num_joints())
            .with_value_heads(value_heads(config, &robot.motion_layout())?);
        let model = draw_parameters(config.seed, |draw| module_bytes(&model_config.init(draw)));
        let snapshot = PolicySnapshot {
            iteration: 0,
            config: config.to_toml(),
            model,
            obs_norm: RunningNorm::new(d_obs),
        };
        Self::from_policy_snapshot(snapshot, Path::new("an untrained policy"), None)
    }

    /// The policy of `snapshot`, its action `outputs` wide (default: the robot's joints).
    fn from_policy_snapshot(
        snapshot: PolicySnapshot,
        origin: &Path,
        outputs: Option<usize>,
    ) -> Result<Self, TrainedPolicyError> {
        let path = origin.to_path_buf();
        let config = Config::from_toml(&snapshot.config, &path)?;
        // Rollouts step one env at a time: the CPU serves them best, whatever trained the policy.
        let device = Device::flex();
        let robot = config.env.robot()?;
        let model_config = config
            .policy
            .model(
                snapshot.obs_norm.dims(),
                config.skills.code_width(),
                outputs.unwrap_or(robot.num_joints()),
            )
            .with_value_heads(value_heads(&config, &robot.motion_layout())?);
        let bad = |message: String| TrainedPolicyError::Policy {
            path: path.clone(),
            message,
        };
        let record =
            ModuleRecord::from_bytes(Bytes::from_bytes_vec(snapshot.model)).map_err(|e| bad(format!("{e:?}")))?;
        let model = model_config
            .init(&device)
            .try_load_record(record)
            .map_err(|e| bad(format!("{e:?}")))?;
        let input = PolicyInput::new(
            snapshot.obs_norm,
            config.policy.normalize_observations,
            config.skills.code_width(),
        );
        Ok(Self {
            config,
            robot,
            model,
            input,
            iteration: snapshot.iteration,
            device,
        })
    }

    /// The number of skills a consumer picks from (N_k; for continuous skills, how many of
    /// their evaluation codes `code` spreads).
    pub fn skills(&self) -> usize {
        self.config.skills.count
    }

    /// The code of skill `k`: one_hot(k), or the k-th evaluation z of a continuous prior.
    pub fn code(&self, k: usize) -> Vec<f32> {
        self.config.skills.code(k)
    }

    /// μ(normalize(o^p), code(k)) for each row of `obs` (N × d_obs) and its skill k.
    pub fn act(&self, obs: &[f32], skills: &[usize]) -> Vec<f32> {
        let codes: Vec<f32> = skills.iter().flat_map(|&k| self.code(k)).collect();
        self.act_with_codes(obs, &codes)
    }

    /// μ(normalize(o^p), code) for each row of `obs` and of `codes` (N × the code's width).
    pub fn act_with_codes(&self, obs: &[f32], codes: &[f32]) -> Vec<f32> {
        let w = self.input.skill_width;
        let rows = codes.len() / w;
        let input = self.input.rows(obs, codes.chunks(w).enumerate());
        let x = Tensor::<2>::from_data(TensorData::new(input, [rows, self.input.width()]), &self.device);
        self.model
            .action_mean(x)
            .into_data()
            .try_into_vec::<f32>()
            .expect("f32 actions")
    }
}
