//! The files of a run folder: where training writes and evaluation reads.

use std::path::{Path, PathBuf};

/// The files of a run folder.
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
}
