//! Resumable checkpoints: everything a run needs to continue exactly, in one file written
//! atomically (a temporary file, synced, then renamed over the old one).

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

use super::adam::adam;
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
    #[serde(with = "serde_bytes")]
    pub model: Vec<u8>,
    /// `OnPolicyAlgorithm::state`: its optimizer and schedule.
    #[serde(with = "serde_bytes")]
    pub algorithm: Vec<u8>,
    /// `SkillObjective::state`: its networks, optimizers and normalizers.
    #[serde(with = "serde_bytes")]
    pub objective: Vec<u8>,
    pub obs_norm: RunningNorm,
    pub rng: ChaCha8Rng,
    pub skills: Skills,
    pub episodes: EpisodeTracker,
    /// The current policy observation of every env.
    pub obs: Vec<f32>,
    /// `VecEnv::snapshot`.
    #[serde(with = "serde_bytes")]
    pub env: Vec<u8>,
}

/// What evaluation needs of a run, small enough to keep with its results: the policy, its
/// observation normalizer and the config it was trained with.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PolicySnapshot {
    pub iteration: usize,
    pub config: String,
    #[serde(with = "serde_bytes")]
    pub model: Vec<u8>,
    pub obs_norm: RunningNorm,
}

impl PolicySnapshot {
    pub fn save(&self, path: &Path) -> Result<(), CheckpointError> {
        write_atomically(
            path,
            POLICY_FORMATS,
            &bincode::serialize(self).expect("a policy serializes"),
        )
    }

    pub fn load(path: &Path) -> Result<Self, CheckpointError> {
        read(path, POLICY_FORMATS)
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
    adam(epsilon as f32)
        .from_bytes(Bytes::from_bytes_vec(bytes))
        .map_err(|e| CheckpointError::Format {
            path: origin.to_path_buf(),
            message: format!("{what}: {e:?}"),
        })
}

/// A file's first bytes: what it is and its format's version. Policies (policy.bin and the
/// snapshots) have kept their payload since the checksummed header; checkpoints took their third
/// when the algorithm and the objective began to keep their own state, their fourth when the env
/// snapshots began to hold the randomized joint damping, friction loss and armature. The latest
/// version of each (policy 3, checkpoint 5) changed only the checksum, to `lane_checksum`:
/// files of the version before still read.
type Magic = [u8; 12];

/// A version of a file's format: its magic and how its header's checksum is computed.
struct Format {
    magic: &'static Magic,
    checksum: fn(&[u8]) -> u64,
}

/// The format written first, then the older ones that still read.
static POLICY_FORMATS: &[Format] = &[
    Format {
        magic: b"modskill\0ck\x03",
        checksum: lane_checksum,
    },
    Format {
        magic: b"modskill\0ck\x02",
        checksum: fnv1a,
    },
];
static CHECKPOINT_FORMATS: &[Format] = &[
    Format {
        magic: b"modskill\0ck\x05",
        checksum: lane_checksum,
    },
    Format {
        magic: b"modskill\0ck\x04",
        checksum: fnv1a,
    },
];
/// The magic, then the payload's length (u64) and its checksum (u64), little-endian.
const HEADER: usize = std::mem::size_of::<Magic>() + 16;

/// FNV-1a, 64 bits, a byte at a time: the checksum of the formats before `lane_checksum`.
fn fnv1a(bytes: &[u8]) -> u64 {
    fnv1a_from(0xcbf2_9ce4_8422_2325, bytes)
}

const FNV_PRIME: u64 = 0x100_0000_01b3;

fn fnv1a_from(hash: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(hash, |h, &b| (h ^ b as u64).wrapping_mul(FNV_PRIME))
}

/// A 64-bit checksum at memory speed, enough to tell a damaged file from a good one (not an
/// adversarial one): four independent lanes over little-endian 8-byte words, each step
/// h ← mix(h ⊕ w), then the lanes, the tail bytes and the length folded in. Every step is a
/// bijection of h, so any one damaged word or byte changes the result. FNV-1a waits for one multiply
/// per byte; here four independent multiplies take 32 bytes.
fn lane_checksum(bytes: &[u8]) -> u64 {
    // x ↦ x·P (P odd) and x ↦ x ⊕ (x >> 32) are bijections; the shift carries the high bits,
    // which a product alone never moves down, into the low ones.
    let mix = |x: u64| {
        let x = x.wrapping_mul(FNV_PRIME);
        x ^ (x >> 32)
    };
    let mut lanes = [0xcbf2_9ce4_8422_2325u64, 1, 2, 3];
    let blocks = bytes.chunks_exact(32);
    let tail = blocks.remainder();
    for block in blocks {
        for (lane, word) in lanes.iter_mut().zip(block.chunks_exact(8)) {
            *lane = mix(*lane ^ u64::from_le_bytes(word.try_into().expect("8 bytes")));
        }
    }
    let hash = lanes.iter().fold(0, |h, &lane| mix(h ^ lane));
    mix(fnv1a_from(hash, tail) ^ bytes.len() as u64)
}

fn write_atomically(path: &Path, formats: &[Format], payload: &[u8]) -> Result<(), CheckpointError> {
    let io = |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    };
    let tmp = path.with_extension("tmp");
    let mut file = std::fs::File::create(&tmp).map_err(io)?;
    let format = &formats[0];
    file.write_all(format.magic).map_err(io)?;
    file.write_all(&(payload.len() as u64).to_le_bytes()).map_err(io)?;
    file.write_all(&(format.checksum)(payload).to_le_bytes()).map_err(io)?;
    file.write_all(payload).map_err(io)?;
    file.sync_all().map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

fn read<T: serde::de::DeserializeOwned>(path: &Path, formats: &[Format]) -> Result<T, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let damaged = |message: String| CheckpointError::Damaged {
        path: path.to_path_buf(),
        message,
    };
    let format = formats
        .iter()
        .find(|f| bytes.len() >= HEADER && bytes[..f.magic.len()] == f.magic[..]);
    let Some(format) = format else {
        let (newest, oldest) = (formats[0].magic, formats[formats.len() - 1].magic);
        let version = newest.len() - 1;
        let older = bytes.len() >= HEADER
            && newest == CHECKPOINT_FORMATS[0].magic
            && bytes[..version] == newest[..version]
            && bytes[version] < oldest[version];
        return Err(CheckpointError::Format {
            path: path.to_path_buf(),
            message: if older {
                format!(
                    "it is a checkpoint of an older modskill (format {}; this one resumes formats {} to {}): it \
                     cannot be resumed by this one, only its policy.bin evaluated",
                    bytes[version], oldest[version], newest[version]
                )
            } else {
                "it does not start with a modskill header (a damaged file, or one written by another \
                 program or an older modskill)"
                    .into()
            },
        });
    };
    let magic = format.magic;
    let word = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"));
    let (length, hash) = (word(magic.len()), word(magic.len() + 8));
    let payload = &bytes[HEADER..];
    if payload.len() as u64 != length {
        return Err(damaged(format!(
            "it holds {} bytes of data where its header says {length} (cut short or appended to)",
            payload.len()
        )));
    }
    if (format.checksum)(payload) != hash {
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
            CHECKPOINT_FORMATS,
            &bincode::serialize(self).expect("a checkpoint serializes"),
        )
    }

    pub fn load(path: &Path) -> Result<Self, CheckpointError> {
        read(path, CHECKPOINT_FORMATS)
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

    /// Checkpoints written before the byte buffers were marked `serde_bytes` still read, and
    /// new ones read in an older modskill: bincode encodes both as a length and the bytes.
    #[test]
    fn byte_buffers_are_encoded_as_a_sequence_of_bytes_is() {
        #[derive(Serialize)]
        struct AsSequence {
            model: Vec<u8>,
        }
        let bytes: Vec<u8> = (0..=255).chain(0..7).collect();
        let sequence = bincode::serialize(&AsSequence { model: bytes.clone() }).unwrap();
        let snapshot = PolicySnapshot {
            model: bytes,
            ..snapshot()
        };
        let mut plain = bincode::serialize(&snapshot.iteration).unwrap();
        plain.extend(bincode::serialize(&snapshot.config).unwrap());
        plain.extend(&sequence);
        plain.extend(bincode::serialize(&snapshot.obs_norm).unwrap());
        assert_eq!(bincode::serialize(&snapshot).unwrap(), plain);
    }

    #[test]
    fn files_of_the_format_before_the_lane_checksum_still_read() {
        let dir = crate::scratch::ScratchDir::new("previous-format").unwrap();
        let path = dir.join("policy.bin");
        let payload = bincode::serialize(&snapshot()).unwrap();
        write_atomically(&path, &POLICY_FORMATS[1..], &payload).unwrap();
        assert_eq!(std::fs::read(&path).unwrap()[11], 2);
        assert_eq!(PolicySnapshot::load(&path).unwrap().iteration, 43);
        snapshot().save(&path).unwrap();
        assert_eq!(std::fs::read(&path).unwrap()[11], 3);
        assert_eq!(PolicySnapshot::load(&path).unwrap().iteration, 43);
        // A checkpoint older than the formats that read is named as one.
        let mut old = std::fs::read(&path).unwrap();
        old[11] = 3;
        let checkpoint = dir.join("checkpoint.bin");
        std::fs::write(&checkpoint, &old).unwrap();
        let err = Checkpoint::load(&checkpoint).unwrap_err().to_string();
        assert!(
            err.contains("older modskill (format 3; this one resumes formats 4 to 5)"),
            "{err}"
        );
    }

    #[test]
    fn the_lane_checksum_changes_with_any_one_byte_and_with_the_length() {
        let bytes: Vec<u8> = (0..1000u32)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8)
            .collect();
        let good = lane_checksum(&bytes);
        for at in [0, 7, 8, 31, 32, 500, 991, 992, 999] {
            for flip in [1u8, 0x80] {
                let mut bad = bytes.clone();
                bad[at] ^= flip;
                assert_ne!(lane_checksum(&bad), good, "byte {at} ^ {flip:#x}");
            }
        }
        // Words swapped between lanes, and trailing zeros.
        let mut swapped = bytes.clone();
        swapped.copy_within(0..8, 8);
        swapped[..8].copy_from_slice(&bytes[8..16]);
        assert_ne!(lane_checksum(&swapped), good);
        let mut longer = bytes.clone();
        longer.push(0);
        assert_ne!(lane_checksum(&longer), good);
        assert_ne!(lane_checksum(&[]), lane_checksum(&[0]));
    }

    #[test]
    fn a_damaged_file_is_refused_wherever_the_damage_is() {
        let dir = crate::scratch::ScratchDir::new("checksum").unwrap();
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
