//! What `train` adds to each iteration at checkpoint_every = 1: the checkpoint's state taken on the
//! training thread, and its write (with policy.bin) on a thread of its own beside the next
//! iteration (`algo::CheckpointWriter`).

use std::time::Instant;

use crate::algo::{CheckpointWriter, RunDir, Trainer};
use crate::envs::VecEnv;
use crate::robot_training::RobotTrainError;
use crate::scratch::ScratchDir;

fn failed(e: &dyn std::fmt::Display) -> RobotTrainError {
    RobotTrainError::Other(format!("the bench's checkpoint folder: {e}"))
}

/// The seconds of each part of one checkpoint.
#[derive(Debug, Clone, Copy)]
pub struct Saving {
    /// On the training thread, between iterations: the networks, optimizers and envs' states copied out.
    pub taken_s: f64,
    /// On the writer's thread: serialized, checksummed, written and synced, the last one kept as .prev.
    pub written_s: f64,
}

/// One checkpoint of `trainer` taken and written, each part timed alone, into a scratch folder.
pub fn time_saving<E: VecEnv>(trainer: &Trainer<E>) -> Result<Saving, RobotTrainError> {
    let dir = ScratchDir::new("bench-saving").map_err(|e| failed(&e))?;
    let run = RunDir::new(&dir);
    let start = Instant::now();
    let (checkpoint, policy) = (trainer.checkpoint(), trainer.policy_snapshot());
    let taken_s = start.elapsed().as_secs_f64();
    let start = Instant::now();
    run.save(&checkpoint, &policy).map_err(|e| failed(&e))?;
    Ok(Saving {
        taken_s,
        written_s: start.elapsed().as_secs_f64(),
    })
}

/// The trainer's checkpoints written into a scratch folder as `train` writes them, so that a
/// measured iteration runs beside the write of the one before it.
pub struct CheckpointsBeside {
    // Declared first, dropped first: the write in flight ends before its folder is removed.
    writer: CheckpointWriter,
    _dir: ScratchDir,
}

impl CheckpointsBeside {
    pub fn new() -> Result<Self, RobotTrainError> {
        let dir = ScratchDir::new("bench-checkpoints").map_err(|e| failed(&e))?;
        Ok(Self {
            writer: CheckpointWriter::new(&RunDir::new(&dir)),
            _dir: dir,
        })
    }

    /// Starts writing `trainer`'s checkpoint as it is now (after waiting for the last write).
    pub fn write<E: VecEnv>(&mut self, trainer: &Trainer<E>) -> Result<(), RobotTrainError> {
        self.writer
            .write(trainer.checkpoint(), trainer.policy_snapshot())
            .map_err(|e| failed(&e))
    }

    /// Waits for the write in flight.
    pub fn finish(&mut self) -> Result<(), RobotTrainError> {
        self.writer.finish().map_err(|e| failed(&e))
    }
}
