//! A folder of its own under the temp dir, removed when dropped: for the bench's checkpoint timing
//! and for tests. A test that panics keeps its folder, so its files can be read afterwards.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

#[derive(Debug)]
#[must_use = "the folder is removed when this is dropped"]
pub struct ScratchDir(PathBuf);

impl ScratchDir {
    /// An empty folder `modskill-{name}-{process}-{n}`: unique within the process (n counts the
    /// folders made) and between processes running at once.
    pub fn new(name: &str) -> std::io::Result<ScratchDir> {
        static MADE: AtomicUsize = AtomicUsize::new(0);
        let n = MADE.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("modskill-{name}-{}-{n}", std::process::id()));
        if dir.exists() {
            std::fs::remove_dir_all(&dir)?;
        }
        std::fs::create_dir_all(&dir)?;
        Ok(ScratchDir(dir))
    }

    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl std::ops::Deref for ScratchDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for ScratchDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scratch_dir_is_fresh_and_gone_once_dropped() {
        let (first, second) = (
            ScratchDir::new("scratch-test").unwrap(),
            ScratchDir::new("scratch-test").unwrap(),
        );
        assert_ne!(first.path(), second.path());
        std::fs::write(first.join("file"), "x").unwrap();
        let kept = first.to_path_buf();
        assert!(kept.join("file").exists() && second.read_dir().unwrap().next().is_none());
        drop(first);
        assert!(!kept.exists());
    }

    #[test]
    fn a_panicking_thread_keeps_its_scratch_dir() {
        let path = std::thread::spawn(|| {
            let dir = ScratchDir::new("scratch-kept").unwrap();
            let path = dir.to_path_buf();
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                let _owned = dir;
                panic!("a failing test");
            }))
            .unwrap_err();
            path
        })
        .join()
        .unwrap();
        assert!(path.exists());
        std::fs::remove_dir_all(path).unwrap();
    }
}
