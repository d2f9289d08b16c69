//! Resumable checkpoints: everything a run needs to continue exactly, in one file written
//! atomically (a temporary file, synced, then renamed over the old one).

use burn::module::Module;
use burn::optim::{AdamConfig, ModuleOptimizer};
use burn::store::ModuleRecord;
use burn::tensor::Bytes;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

use super::episodes::EpisodeTracker;
use super::normalizer::RunningNorm;
use super::skills::Skills;
use crate::config::{Config, NOT_TRAINING};

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("checkpoint {path}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path} is not a modskill checkpoint of this version: {message}")]
    Format { path: PathBuf, message: String },
    #[error("{path} is damaged and was not used: {message}; restore it from a copy, or delete the run folder to train afresh")]
    Damaged { path: PathBuf, message: String },
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    /// Iterations completed.
    pub iteration: usize,
    pub env_steps: u64,
    pub wall_time_s: f64,
    /// The resolved config the run was trained with (TOML).
    pub config: String,
    /// The burn record of the actor-critic.
    pub model: Vec<u8>,
    /// `OnPolicyAlgorithm::state`: its optimizer and schedule.
    pub algorithm: Vec<u8>,
    /// `SkillObjective::state`: its networks, optimizers and normalizers.
    pub objective: Vec<u8>,
    pub obs_norm: RunningNorm,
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
        write_atomically(
            path,
            POLICY_MAGIC,
            &bincode::serialize(self).expect("a policy serializes"),
        )
    }

    pub fn load(path: &Path) -> Result<Self, CheckpointError> {
        read(path, POLICY_MAGIC)
    }
}

/// Config fields a run may change when it is resumed besides those that do not change training
/// (`NOT_TRAINING`): how long it trains, where and in which precision its numbers are computed.
/// Any other change is refused by name.
const RESUMABLE_CHANGES: [&str; 3] = ["train.iterations:", "train.device:", "train.precision:"];

/// Whether a run trained with `saved` may continue under `now`: the networks' shapes and the
/// skill count must agree, and any other change beyond `NOT_TRAINING` and `RESUMABLE_CHANGES` needs `accept_changes`.
/// The error names the fields.
pub fn check_resumable(saved: &Config, now: &Config, accept_changes: bool, origin: &Path) -> Result<(), String> {
    let mismatch = |what: &str, saved: String, now: String| {
        format!(
            "checkpoint {} was trained with {what} = {saved}, but this run's config has {what} = {now}",
            origin.display()
        )
    };
    if saved.policy != now.policy {
        return Err(mismatch(
            "[policy]",
            format!("{:?}", saved.policy),
            format!("{:?}", now.policy),
        ));
    }
    let discriminators = |c: &Config| {
        c.discriminator
            .resolved_groups()
            .map(|groups| format!("{groups:?} {:?}", c.discriminator.hidden))
            .map_err(|e| e.to_string())
    };
    let (saved_set, now_set) = (discriminators(saved)?, discriminators(now)?);
    if saved_set != now_set {
        return Err(mismatch("the discriminator set", saved_set, now_set));
    }
    if saved.skills.count != now.skills.count {
        return Err(mismatch(
            "skills.count",
            saved.skills.count.to_string(),
            now.skills.count.to_string(),
        ));
    }
    let changed: Vec<String> = saved
        .changed_fields(now)
        .into_iter()
        .filter(|f| {
            !NOT_TRAINING
                .iter()
                .chain(&RESUMABLE_CHANGES)
                .any(|free| f.starts_with(free))
        })
        .collect();
    if !changed.is_empty() && !accept_changes {
        return Err(format!(
            "checkpoint {} was trained with another config than this run's ({}); continue with the new values \
             only on purpose (`train --resume DIR --accept-config-changes`), or put the old ones back",
            origin.display(),
            changed.join("; ")
        ));
    }
    Ok(())
}

/// A module's parameters as a burn record.
pub fn module_bytes<M: Module>(module: &M) -> Vec<u8> {
    module
        .clone()
        .into_record()
        .into_bytes()
        .expect("burn records serialize")
        .to_vec()
}

/// An optimizer's state (Adam's moments) as bytes.
pub fn optimizer_bytes(optimizer: &ModuleOptimizer) -> Vec<u8> {
    optimizer.into_bytes().expect("optimizer state serializes").to_vec()
}

/// `fresh` with the parameters of the record `bytes`, refused (naming `what`) if they do not fit.
pub fn load_module<M: Module>(fresh: M, bytes: Vec<u8>, what: &str, origin: &Path) -> Result<M, CheckpointError> {
    let format = |e: String| CheckpointError::Format {
        path: origin.to_path_buf(),
        message: format!("{what}: {e}"),
    };
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes)).map_err(|e| format(format!("{e:?}")))?;
    fresh.try_load_record(record).map_err(|e| format(format!("{e:?}")))
}

/// An Adam optimizer (with `epsilon`) continuing from the state `bytes`.
pub fn load_optimizer(
    bytes: Vec<u8>,
    epsilon: f64,
    what: &str,
    origin: &Path,
) -> Result<ModuleOptimizer, CheckpointError> {
    AdamConfig::new()
        .with_epsilon(epsilon as f32)
        .init()
        .from_bytes(Bytes::from_bytes_vec(bytes))
        .map_err(|e| CheckpointError::Format {
            path: origin.to_path_buf(),
            message: format!("{what}: {e:?}"),
        })
}

/// A file's first bytes: what it is and its format's version. Policies (policy.bin and the
/// snapshots) keep the format they have had since the checksummed header; checkpoints took their
/// third when the algorithm and the objective began to keep their own state, their fourth when
/// the env snapshots began to hold the randomized joint damping, friction loss and armature.
type Magic = [u8; 12];
const POLICY_MAGIC: &Magic = b"modskill\0ck\x02";
const CHECKPOINT_MAGIC: &Magic = b"modskill\0ck\x04";
/// The magic, then the payload's length (u64) and its FNV-1a hash (u64), little-endian.
const HEADER: usize = POLICY_MAGIC.len() + 16;

/// FNV-1a, 64 bits: enough to tell a damaged file from a good one (not an adversarial one).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    })
}

fn write_atomically(path: &Path, magic: &Magic, payload: &[u8]) -> Result<(), CheckpointError> {
    let io = |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    };
    let tmp = path.with_extension("tmp");
    let mut file = std::fs::File::create(&tmp).map_err(io)?;
    file.write_all(magic).map_err(io)?;
    file.write_all(&(payload.len() as u64).to_le_bytes()).map_err(io)?;
    file.write_all(&fnv1a(payload).to_le_bytes()).map_err(io)?;
    file.write_all(payload).map_err(io)?;
    file.sync_all().map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

fn read<T: serde::de::DeserializeOwned>(path: &Path, magic: &Magic) -> Result<T, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let damaged = |message: String| CheckpointError::Damaged {
        path: path.to_path_buf(),
        message,
    };
    if bytes.len() < HEADER || &bytes[..magic.len()] != magic {
        let version = magic.len() - 1;
        let older = bytes.len() >= HEADER
            && magic == CHECKPOINT_MAGIC
            && bytes[..version] == magic[..version]
            && bytes[version] < magic[version];
        return Err(CheckpointError::Format {
            path: path.to_path_buf(),
            message: if older {
                format!(
                    "it is a checkpoint of an older modskill (format {}; this one resumes format {}): it cannot \
                     be resumed by this one, only its policy.bin evaluated",
                    bytes[version], magic[version]
                )
            } else {
                "it does not start with a modskill header (a damaged file, or one written by another \
                 program or an older modskill)"
                    .into()
            },
        });
    }
    let word = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"));
    let (length, hash) = (word(magic.len()), word(magic.len() + 8));
    let payload = &bytes[HEADER..];
    if payload.len() as u64 != length {
        return Err(damaged(format!(
            "it holds {} bytes of data where its header says {length} (cut short or appended to)",
            payload.len()
        )));
    }
    if fnv1a(payload) != hash {
        return Err(damaged(
            "its contents do not match their checksum (bytes changed after it was written)".into(),
        ));
    }
    bincode::deserialize(payload).map_err(|e| CheckpointError::Format {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

impl Checkpoint {
    pub fn save(&self, path: &Path) -> Result<(), CheckpointError> {
        write_atomically(
            path,
            CHECKPOINT_MAGIC,
            &bincode::serialize(self).expect("a checkpoint serializes"),
        )
    }

    pub fn load(path: &Path) -> Result<Self, CheckpointError> {
        read(path, CHECKPOINT_MAGIC)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn snapshot() -> PolicySnapshot {
        PolicySnapshot {
            iteration: 43,
            config: "seed = 1".into(),
            model: (0..=255).collect(),
            obs_norm: RunningNorm::new(3),
        }
    }

    #[test]
    fn a_damaged_file_is_refused_wherever_the_damage_is() {
        let dir = std::env::temp_dir().join(format!("modskill-checksum-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("policy.bin");
        snapshot().save(&path).unwrap();
        let good = std::fs::read(&path).unwrap();
        assert_eq!(PolicySnapshot::load(&path).unwrap().iteration, 43);
        for offset in [0, 8, 16, good.len() / 2, good.len() - 8] {
            let mut bad = good.clone();
            bad[offset..offset + 8].fill(0xFF);
            std::fs::write(&path, &bad).unwrap();
            let err = PolicySnapshot::load(&path).unwrap_err().to_string();
            assert!(err.contains("policy.bin") && !err.is_empty(), "offset {offset}: {err}");
        }
        for cut in [5, HEADER, good.len() - 1] {
            std::fs::write(&path, &good[..cut]).unwrap();
            let err = PolicySnapshot::load(&path).unwrap_err().to_string();
            assert!(err.contains("policy.bin"), "cut at {cut}: {err}");
        }
        std::fs::write(&path, &good[..good.len() - 1]).unwrap();
        let err = PolicySnapshot::load(&path).unwrap_err().to_string();
        assert!(err.contains("cut short"), "{err}");
    }
}
