//! A run folder trained to its end: resumed from its checkpoint when it has one, one log row per
//! iteration, the checkpoint (and policy.bin) after each, written beside the next iteration,
//! snapshots where `train.eval_every` asks, and an interrupt that loses at most the iteration in
//! progress.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use super::checkpoint::Checkpoint;
use super::checkpoint_writer::CheckpointWriter;
use super::log::{log_fields, IterationStats, MetricsLog};
use super::run_dir::{RunDir, TrainingLock};
use super::trainer::{TrainError, Trainer};
use crate::envs::VecEnv;

/// Writes the policy as it is now to the run's snapshots/, where `train.eval_every` asks for them.
fn keep_snapshot<E: VecEnv>(trainer: &Trainer<E>, dir: &RunDir) -> Result<(), TrainError> {
    if trainer.config().train.eval_every == 0 {
        return Ok(());
    }
    let path = dir.snapshot(trainer.iteration());
    std::fs::create_dir_all(dir.snapshots()).map_err(|source| TrainError::Io {
        path: dir.snapshots(),
        source,
    })?;
    trainer.policy_snapshot().save(&path)?;
    Ok(())
}

/// Trains to `config.train.iterations` in `dir`, resuming from its checkpoint when there is
/// one. `stop` (set by SIGINT/SIGTERM) ends the run after the current iteration, with a
/// checkpoint. `on_iteration` sees every iteration's stats (progress display).
/// A finished run whose checkpoint is gone (ignored by git, say) is left as it is.
pub fn train_resumably<E: VecEnv>(
    trainer: &mut Trainer<E>,
    dir: &RunDir,
    stop: &AtomicBool,
    mut on_iteration: impl FnMut(&IterationStats),
) -> Result<(), TrainError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| TrainError::Io { path, source }
    };
    std::fs::create_dir_all(&dir.root).map_err(io(&dir.root))?;
    let _lock = TrainingLock::acquire(dir).map_err(TrainError::Mismatch)?;
    let columns = trainer.log_columns();
    let mut log = if let Some(origin) = dir.checkpoint_to_resume() {
        let checkpoint = Checkpoint::load(&origin).map_err(|e| match dir.offer_previous(e) {
            Ok(offer) => TrainError::Mismatch(offer),
            Err(e) => TrainError::Checkpoint(e),
        })?;
        trainer.restore(checkpoint, &origin)?;
        let (log, notes) = MetricsLog::resume(&dir.log(), &columns, trainer.iteration())?;
        notes.iter().for_each(|n| eprintln!("note: {n}"));
        // A stop between writing the checkpoint and policy.bin left policy.bin behind it.
        if dir.policy_iteration() != Some(trainer.iteration()) {
            trainer.policy_snapshot().save(&dir.policy())?;
        }
        log
    } else if dir.finished(trainer.config().train.iterations) {
        eprintln!(
            "note: {} holds a finished run ({} iterations, policy.bin) without its checkpoint: nothing to train",
            dir.root.display(),
            trainer.config().train.iterations
        );
        return Ok(());
    } else {
        dir.refuse_orphaned_log().map_err(TrainError::Mismatch)?;
        std::fs::write(dir.config(), trainer.config().to_toml()).map_err(io(&dir.config()))?;
        keep_snapshot(trainer, dir)?;
        MetricsLog::create(&dir.log(), &columns)?
    };
    let (total, every) = (
        trainer.config().train.iterations,
        trainer.config().train.checkpoint_every,
    );
    let snapshot_every = trainer.config().train.eval_every;
    let mut checkpoints = CheckpointWriter::new(dir);
    while trainer.iteration() < total {
        let last_good = trainer.iteration();
        let stats = trainer.train_iteration()?;
        let non_finite = stats.first_non_finite().or_else(|| trainer.non_finite_parameters());
        if let Some(quantity) = non_finite {
            return Err(TrainError::Diverged {
                iteration: stats.iteration,
                quantity,
                checkpoint: dir.checkpoint(),
                last_good,
            });
        }
        let row: Vec<Option<f64>> = log_fields(&stats, trainer.env().reward_terms())
            .into_iter()
            .map(|(_, v)| v)
            .collect();
        log.append(&row)?;
        on_iteration(&stats);
        if snapshot_every > 0 && (trainer.iteration().is_multiple_of(snapshot_every) || trainer.iteration() == total) {
            keep_snapshot(trainer, dir)?;
        }
        let stopping = stop.load(Ordering::SeqCst);
        if trainer.iteration().is_multiple_of(every) || trainer.iteration() == total || stopping {
            checkpoints.write(trainer.checkpoint(), trainer.policy_snapshot())?;
        }
        if stopping {
            break;
        }
    }
    checkpoints.finish()?;
    Ok(())
}
