//! Training a robot: the env, its reward weights and the trainer, put together for the CLI
//! and the ablations.

use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;
use std::sync::atomic::AtomicBool;

use crate::algo::{train_resumably, IterationStats, RunDir, TrainError, Trainer};
use crate::config::Config;
use crate::envs::{RobotEnvError, RobotVecEnv};

#[derive(Debug, thiserror::Error)]
pub enum RobotTrainError {
    #[error(transparent)]
    Env(#[from] RobotEnvError),
    #[error(transparent)]
    Train(#[from] TrainError),
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error("{0}")]
    Other(String),
}

/// ω_j of Table I for each reward term, times the policy dt when `scale_by_dt`.
pub fn term_weights(config: &Config) -> Vec<f64> {
    let rewards = &config.env.rewards;
    let scale = if rewards.scale_by_dt {
        config.env.policy_dt()
    } else {
        1.0
    };
    rewards.weights().iter().map(|w| w * scale).collect()
}

pub fn robot_trainer(config: &Config) -> Result<Trainer<RobotVecEnv>, RobotTrainError> {
    let env = RobotVecEnv::new(&config.env, config.seed)?;
    Ok(Trainer::new(config, env, term_weights(config))?)
}

/// Where `train` writes a run when no folder is given: runs/<arch>-<discriminator preset>-seed<seed>.
pub fn default_run_dir(config: &Config) -> std::path::PathBuf {
    std::path::PathBuf::from(format!(
        "runs/{}-{}-seed{}",
        config.policy.arch.name(),
        config.discriminator.preset,
        config.seed
    ))
}

/// One line of headline numbers.
pub fn headline(s: &IterationStats) -> String {
    let ret = s
        .episode
        .as_ref()
        .map_or("–".to_string(), |(m, _)| format!("{:.2}", m[0]));
    let accuracies: Vec<String> = s
        .objective
        .iter()
        .filter(|(name, _)| name.ends_with("_accuracy"))
        .map(|(_, a)| format!("{a:.2}"))
        .collect();
    let std = s.value("action_std").map_or("–".to_string(), |v| format!("{v:.2}"));
    format!(
        "return {ret} | r^S/step {:.2} | disc acc {} | std {std} | {:.0} steps/s",
        s.skill_reward,
        accuracies.join("/"),
        s.total_steps_per_s
    )
}

/// The progress bar of a run of `iterations`, prefixed by `label`.
pub fn progress_bar(iterations: usize, label: &str) -> ProgressBar {
    let bar = ProgressBar::new(iterations as u64);
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{elapsed_precise} < {eta_precise}] {bar:30} {pos}/{len} {msg}")
            .expect("a valid template"),
    );
    bar.set_prefix(label.to_string());
    bar
}

/// Trains (or resumes) a robot run in `dir` with a progress bar. A resumed run whose checkpoint
/// was trained with other config values is refused unless `accept_config_changes`.
pub fn train_robot(
    config: &Config,
    dir: &Path,
    stop: &AtomicBool,
    label: &str,
    accept_config_changes: bool,
) -> Result<(), RobotTrainError> {
    let mut trainer = robot_trainer(config)?;
    if accept_config_changes {
        trainer.accept_config_changes();
    }
    let bar = progress_bar(config.train.iterations, label);
    train_resumably(&mut trainer, &RunDir::new(dir), stop, |s| {
        bar.set_position(s.iteration as u64);
        bar.set_message(headline(s));
    })?;
    if stop.load(std::sync::atomic::Ordering::SeqCst) {
        bar.abandon(); // stays where the interrupt left it
    } else {
        bar.finish();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_one_weights_are_scaled_by_the_policy_dt() {
        let config = Config::default();
        let w = term_weights(&config);
        assert!((w[0] - (-2.0 * 0.02)).abs() < 1e-12);
        assert!((w[5] + 0.02).abs() < 1e-12);
        let mut raw = Config::default();
        raw.env.rewards.scale_by_dt = false;
        assert_eq!(term_weights(&raw)[4], -0.01);
    }
}
