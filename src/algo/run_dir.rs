//! The files of a run folder, where training writes and evaluation reads, and the rules that
//! keep them whole: the previous checkpoint kept beside the last, a missing last one resumed
//! from the previous, a log without its checkpoint never overwritten, one trainer at a time.

use std::fs::File;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};

use super::checkpoint::{Checkpoint, CheckpointError, PolicySnapshot};

/// The files of a run folder.
#[derive(Debug, Clone)]
pub struct RunDir {
    pub root: PathBuf,
}

impl RunDir {
    pub fn new(root: &Path) -> Self {
        Self {
            root: root.to_path_buf(),
        }
    }
    pub fn config(&self) -> PathBuf {
        self.root.join("config.toml")
    }
    pub fn log(&self) -> PathBuf {
        self.root.join("log.csv")
    }
    pub fn checkpoint(&self) -> PathBuf {
        self.root.join("checkpoint.bin")
    }
    /// The checkpoint before the last one, kept so that a damaged last one is not the end.
    pub fn previous_checkpoint(&self) -> PathBuf {
        self.root.join("checkpoint.prev.bin")
    }
    pub fn policy(&self) -> PathBuf {
        self.root.join("policy.bin")
    }
    /// The iteration of the policy in policy.bin, when there is a readable one.
    pub fn policy_iteration(&self) -> Option<usize> {
        super::PolicySnapshot::load(&self.policy()).ok().map(|p| p.iteration)
    }
    /// Whether the run has trained `iterations` (its policy.bin says so).
    pub fn finished(&self, iterations: usize) -> bool {
        self.policy_iteration().is_some_and(|i| i >= iterations)
    }
    /// The policy snapshots kept during training (`train.eval_every`), for coverage over training.
    pub fn snapshots(&self) -> PathBuf {
        self.root.join("snapshots")
    }
    pub fn snapshot(&self, iteration: usize) -> PathBuf {
        self.snapshots().join(format!("policy-{iteration:06}.bin"))
    }
    /// The snapshots there are, by iteration.
    pub fn list_snapshots(&self) -> Vec<(usize, PathBuf)> {
        let Ok(entries) = std::fs::read_dir(self.snapshots()) else {
            return Vec::new();
        };
        let mut found: Vec<(usize, PathBuf)> = entries
            .filter_map(|e| {
                let path = e.ok()?.path();
                let name = path.file_name()?.to_str()?;
                let iteration = name.strip_prefix("policy-")?.strip_suffix(".bin")?.parse().ok()?;
                Some((iteration, path))
            })
            .collect();
        found.sort();
        found
    }
}

impl RunDir {
    /// Keeps the last checkpoint as checkpoint.prev.bin before the next replaces it, while
    /// checkpoint.bin itself never goes missing: a hard link (a copy where links are not to be
    /// had), then the atomic replacement of checkpoint.bin.
    pub fn keep_previous_checkpoint(&self) -> Result<(), CheckpointError> {
        let (last, previous) = (self.checkpoint(), self.previous_checkpoint());
        if !last.exists() {
            return Ok(());
        }
        let io = |source| CheckpointError::Io {
            path: previous.clone(),
            source,
        };
        match std::fs::remove_file(&previous) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io(e)),
            _ => {}
        }
        if std::fs::hard_link(&last, &previous).is_err() {
            std::fs::copy(&last, &previous).map_err(io)?;
        }
        Ok(())
    }

    /// Writes the checkpoint after an iteration, the last one kept as .prev, then its policy.bin.
    pub fn save(&self, checkpoint: &Checkpoint, policy: &PolicySnapshot) -> Result<(), CheckpointError> {
        self.keep_previous_checkpoint()?;
        checkpoint.save(&self.checkpoint())?;
        policy.save(&self.policy())
    }

    /// The checkpoint a run continues from: its own or, when it is missing (a folder of an older
    /// build, which moved it aside before writing the next), the previous one.
    pub fn checkpoint_to_resume(&self) -> Option<PathBuf> {
        if self.checkpoint().exists() {
            return Some(self.checkpoint());
        }
        let previous = self.previous_checkpoint();
        previous.exists().then(|| {
            eprintln!(
                "note: {} is missing: resuming from {}",
                self.checkpoint().display(),
                previous.display()
            );
            previous
        })
    }

    /// What to tell about a checkpoint that cannot be read: the previous one offered when that
    /// one is intact (Ok, the message), or the error itself.
    pub fn offer_previous(&self, error: CheckpointError) -> Result<String, CheckpointError> {
        match Checkpoint::load(&self.previous_checkpoint()) {
            Ok(previous) => Ok(format!(
                "{error}. The previous checkpoint {} is intact (iteration {}): move it over {} to resume from there",
                self.previous_checkpoint().display(),
                previous.iteration,
                self.checkpoint().display()
            )),
            Err(_) => Err(error),
        }
    }

    /// A log of trained iterations without the checkpoint to continue them (lost with an ignored
    /// file, or never written before a hard kill) is not overwritten by a fresh start.
    pub fn refuse_orphaned_log(&self) -> Result<(), String> {
        let Ok(text) = std::fs::read_to_string(self.log()) else {
            return Ok(());
        };
        let iterations = text.lines().skip(1).filter(|line| !line.trim().is_empty()).count();
        if iterations == 0 {
            return Ok(());
        }
        Err(format!(
            "{} logs {iterations} trained iterations but has no {} to continue them from: move the folder \
             aside (or delete it) to train this run again from scratch, or use --retrain in an ablation",
            self.log().display(),
            self.checkpoint().display()
        ))
    }
}

/// Held while a process trains in a run folder: a second process (another job of a cluster
/// array sharing the cell, a second terminal) is refused instead of interleaving checkpoints.
/// The kernel drops the lock when the process ends, however it ends.
pub struct TrainingLock {
    _file: File,
}

impl TrainingLock {
    pub fn acquire(dir: &RunDir) -> Result<Self, String> {
        let path = dir.root.join(".training.lock");
        let file = File::create(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        // SAFETY: flock on a file descriptor this function owns.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            let error = std::io::Error::last_os_error();
            return Err(if error.kind() == std::io::ErrorKind::WouldBlock {
                format!(
                    "another process is training in {} (it holds {}): wait for it to finish, or stop it",
                    dir.root.display(),
                    path.display()
                )
            } else {
                format!("cannot lock {} for training: {error}", path.display())
            });
        }
        Ok(Self { _file: file })
    }
}
