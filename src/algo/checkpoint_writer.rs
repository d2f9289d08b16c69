//! The run's checkpoint and policy.bin written on a thread of their own while the next iteration
//! trains. Written in line they held up training with the cores idle: serializing, checksumming,
//! writing and syncing ~8.6 MB took 32–72 ms beside iterations of 390–630 ms at 256 envs
//! (`modskill bench training`, its checkpoint columns, on a Zen 5).
//!
//! One write at a time, in order: the next waits for the last. The files on disk are always a
//! whole checkpoint (or, while one is being replaced, the one before it beside it as .prev), so an
//! interrupt at any moment still loses at most the last completed iteration.

use std::thread::JoinHandle;

use super::checkpoint::{Checkpoint, CheckpointError, PolicySnapshot};
use super::run_dir::RunDir;

pub struct CheckpointWriter {
    dir: RunDir,
    in_flight: Option<JoinHandle<Result<(), CheckpointError>>>,
}

impl CheckpointWriter {
    pub fn new(dir: &RunDir) -> Self {
        Self {
            dir: dir.clone(),
            in_flight: None,
        }
    }

    /// Waits for the write in flight (its error, if it failed), then starts writing these.
    pub fn write(&mut self, checkpoint: Checkpoint, policy: PolicySnapshot) -> Result<(), CheckpointError> {
        self.finish()?;
        let dir = self.dir.clone();
        let handle = std::thread::Builder::new()
            .name("checkpoint".into())
            .spawn(move || dir.save(&checkpoint, &policy))
            .map_err(|source| CheckpointError::Io {
                path: self.dir.checkpoint(),
                source,
            })?;
        self.in_flight = Some(handle);
        Ok(())
    }

    /// Waits for the write in flight; its error if it failed.
    pub fn finish(&mut self) -> Result<(), CheckpointError> {
        match self.in_flight.take() {
            None => Ok(()),
            Some(handle) => handle.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)),
        }
    }
}

/// A run that stops on an error still leaves its last checkpoint whole on disk.
impl Drop for CheckpointWriter {
    fn drop(&mut self) {
        if let Err(e) = self.finish() {
            eprintln!("error: the last checkpoint was not written: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algo::{EpisodeTracker, RunningNorm, Skills, SkillsConfig};
    use crate::scratch::ScratchDir;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn checkpoint(iteration: usize) -> Checkpoint {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        Checkpoint {
            iteration,
            env_steps: 100 * iteration as u64,
            wall_time_s: 1.5,
            config: "seed = 1".into(),
            model: vec![iteration as u8; 4096],
            algorithm: vec![1, 2, 3],
            objective: vec![4, 5],
            obs_norm: RunningNorm::new(3),
            skills: Skills::new(2, &SkillsConfig::default(), &mut rng),
            rng,
            episodes: EpisodeTracker::new(2, 1),
            obs: vec![0.5; 6],
            env: vec![9; 16],
        }
    }

    fn policy(iteration: usize) -> PolicySnapshot {
        PolicySnapshot {
            iteration,
            config: "seed = 1".into(),
            model: vec![iteration as u8; 512],
            obs_norm: RunningNorm::new(3),
        }
    }

    #[test]
    fn writes_land_in_order_with_the_previous_checkpoint_kept() {
        let root = ScratchDir::new("checkpoint-writer").unwrap();
        let dir = RunDir::new(&root);
        let mut writer = CheckpointWriter::new(&dir);
        for iteration in 1..=3 {
            writer.write(checkpoint(iteration), policy(iteration)).unwrap();
        }
        writer.finish().unwrap();
        assert_eq!(Checkpoint::load(&dir.checkpoint()).unwrap().iteration, 3);
        assert_eq!(Checkpoint::load(&dir.previous_checkpoint()).unwrap().iteration, 2);
        assert_eq!(dir.policy_iteration(), Some(3));
        assert_eq!(Checkpoint::load(&dir.checkpoint()).unwrap().model, vec![3; 4096]);
    }

    #[test]
    fn a_failed_write_is_reported_by_the_next_wait_naming_the_file() {
        let root = ScratchDir::new("checkpoint-writer-fails").unwrap();
        let not_a_folder = root.join("a-file");
        std::fs::write(&not_a_folder, b"x").unwrap();
        let mut writer = CheckpointWriter::new(&RunDir::new(&not_a_folder));
        writer.write(checkpoint(1), policy(1)).unwrap();
        let error = writer.finish().unwrap_err();
        assert!(
            matches!(&error, CheckpointError::Io { path, .. } if path.starts_with(&not_a_folder)),
            "{error:?}"
        );
        assert!(writer.finish().is_ok(), "one error is reported once");
    }
}
