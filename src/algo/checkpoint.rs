//! Resumable checkpoints: everything a run needs to continue exactly, in one file written
//! atomically (a temporary file, synced, then renamed over the old one).

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

use super::episodes::EpisodeTracker;
use super::normalizer::RunningNorm;
use super::skills::Skills;

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("checkpoint {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("checkpoint {path} is not a modskill checkpoint of this version: {message}")]
    Format { path: PathBuf, message: String },
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    /// Iterations completed.
    pub iteration: usize,
    pub env_steps: u64,
    pub wall_time_s: f64,
    /// The resolved config the run was trained with (TOML).
    pub config: String,
    /// burn records of the actor-critic and the discriminators, and the optimizers' state.
    pub model: Vec<u8>,
    pub discriminators: Vec<u8>,
    pub ppo_optimizer: Vec<u8>,
    pub discriminator_optimizer: Vec<u8>,
    pub learning_rate: f64,
    pub obs_norm: RunningNorm,
    pub motion_norm: RunningNorm,
    pub rng: ChaCha8Rng,
    pub skills: Skills,
    pub episodes: EpisodeTracker,
    /// The current policy observation of every env.
    pub obs: Vec<f32>,
    /// `VecEnv::snapshot`.
    pub env: Vec<u8>,
}

/// What evaluation needs of a run, small enough to keep with its results: the policy, its
/// observation normalizer and the config it was trained with.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PolicySnapshot {
    pub iteration: usize,
    pub config: String,
    pub model: Vec<u8>,
    pub obs_norm: RunningNorm,
}

impl PolicySnapshot {
    pub fn save(&self, path: &Path) -> Result<(), CheckpointError> {
        write_atomically(path, &bincode::serialize(self).expect("a policy serializes"))
    }

    pub fn load(path: &Path) -> Result<Self, CheckpointError> {
        read(path)
    }
}

fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), CheckpointError> {
    let io = |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    };
    let tmp = path.with_extension("tmp");
    let mut file = std::fs::File::create(&tmp).map_err(io)?;
    file.write_all(bytes).map_err(io)?;
    file.sync_all().map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

fn read<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    bincode::deserialize(&bytes).map_err(|e| CheckpointError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

impl Checkpoint {
    pub fn save(&self, path: &Path) -> Result<(), CheckpointError> {
        write_atomically(path, &bincode::serialize(self).expect("a checkpoint serializes"))
    }

    pub fn load(path: &Path) -> Result<Self, CheckpointError> {
        read(path)
    }
}
