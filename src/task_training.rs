//! A task's env and trainer, for each way of solving it: flat (PPO on joint targets, the task's
//! reward plus Table I's regularization), hierarchical (a high-level PPO over the frozen skills
//! of a run, each held `hold_steps`), or a skill library (no training; `eval::task`).

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use crate::algo::{train_resumably, ObjectiveKind, RunDir, SkillPrior, Trainer};
use crate::config::{Config, ConfigError};
use crate::envs::{EnvConfig, RobotEnvError, RobotModel, RobotVecEnv, VecEnv};
use crate::robot_training::{progress_bar, term_weights, RobotTrainError};
use crate::tasks::{GoalTask, SkillsFrom, Task, TaskKind, TaskMethod, TaskVecEnv, VelocityTask};
use crate::trained::{SkillVecEnv, TrainedPolicy};

/// The skill policy `[task] skills` names: a run folder's policy.bin or a policy file, as
/// trained or (`skills_from = "untrained"`) as its run started.
pub fn task_skills(config: &Config) -> Result<TrainedPolicy, RobotTrainError> {
    let path = config.task.skills.as_ref().ok_or_else(|| {
        RobotTrainError::Config(ConfigError::Invalid {
            field: "task.skills".into(),
            problem: format!("names no skills, which `{:?}` needs", config.task.method),
        })
    })?;
    let trained = if path.is_dir() {
        TrainedPolicy::load(path)
    } else {
        TrainedPolicy::from_snapshot(path)
    }
    .map_err(|e| RobotTrainError::Other(format!("task.skills = {}: {e}", path.display())))?;
    match config.task.skills_from {
        SkillsFrom::Trained => Ok(trained),
        SkillsFrom::Untrained => TrainedPolicy::untrained(&trained.config)
            .map_err(|e| RobotTrainError::Other(format!("task.skills = {}: {e}", path.display()))),
    }
}

/// The config a task's policy trains with: `config` with no skill objective and a single,
/// constant skill, so that its reward is the env's (the task's terms, with the flat method
/// Table I's too).
pub fn task_policy_config(config: &Config) -> Config {
    let mut config = config.clone();
    let skills = &mut config.skills;
    skills.objective = ObjectiveKind::None;
    skills.prior = SkillPrior::Discrete;
    skills.count = 1;
    skills.balance = false;
    skills.factor_weights.clear();
    skills.resample_every = 0;
    config
}

/// The physics a task runs in: the config's env for a flat policy; for skills, the env they were
/// trained in, with the task's number of envs and threads.
pub fn task_physics(config: &Config, skills: Option<&TrainedPolicy>) -> EnvConfig {
    match skills {
        None => config.env.clone(),
        Some(skills) => EnvConfig {
            num_envs: config.env.num_envs,
            num_threads: config.env.num_threads,
            episode_length_s: config.env.episode_length_s,
            ..skills.config.env.clone()
        },
    }
}

/// The task's env for `config`'s method, and the weight of each of its reward terms.
pub fn task_env(config: &Config, env: &EnvConfig) -> Result<(Box<dyn VecEnv>, Vec<f64>), RobotTrainError> {
    let dt = env.policy_dt();
    match config.task.kind {
        TaskKind::Velocity => with_task(config, env, VelocityTask::new(&config.task.velocity, dt)),
        TaskKind::Goal => with_task(config, env, GoalTask::new(&config.task.goal)),
    }
}

fn with_task<T: Task + 'static>(
    config: &Config,
    env: &EnvConfig,
    task: T,
) -> Result<(Box<dyn VecEnv>, Vec<f64>), RobotTrainError> {
    let task_weights = task.weights(env.policy_dt(), env.rewards.scale_by_dt);
    let robot = RobotVecEnv::new(env, config.seed)?;
    let robot_terms = robot.reward_terms().len();
    let inner = TaskVecEnv::new(robot, task, config.seed).map_err(crate::algo::TrainError::from)?;
    match config.task.method {
        TaskMethod::Flat => {
            let mut env_config = config.clone();
            env_config.env = env.clone();
            let weights = term_weights(&env_config).into_iter().chain(task_weights).collect();
            Ok((Box::new(inner), weights))
        }
        TaskMethod::Hierarchical | TaskMethod::Library => {
            let skills = task_skills(config)?;
            let wrapped =
                SkillVecEnv::new(inner, skills, config.task.hold_steps).map_err(crate::algo::TrainError::from)?;
            // The skills keep themselves upright; the high level is paid for the task alone.
            let weights = std::iter::repeat_n(0.0, robot_terms).chain(task_weights).collect();
            Ok((Box::new(wrapped), weights))
        }
    }
}

/// The trainer of a flat or hierarchical task policy.
pub fn task_trainer(config: &Config) -> Result<Trainer<Box<dyn VecEnv>>, RobotTrainError> {
    if config.task.method == TaskMethod::Library {
        return Err(RobotTrainError::Other(
            "task.method = \"library\" has nothing to train: `modskill task eval` measures it".into(),
        ));
    }
    let skills = match config.task.method {
        TaskMethod::Flat => None,
        _ => Some(task_skills(config)?),
    };
    let env_config = task_physics(config, skills.as_ref());
    drop(skills);
    let (env, weights) = task_env(config, &env_config)?;
    Ok(Trainer::new(&task_policy_config(config), env, weights)?)
}

/// Where `task train` writes a run when no folder is given: runs/task-<kind>-<method>-seed<seed>.
pub fn default_task_dir(config: &Config) -> PathBuf {
    PathBuf::from(format!(
        "runs/task-{:?}-{:?}-seed{}",
        config.task.kind, config.task.method, config.seed
    ))
    .to_string_lossy()
    .to_lowercase()
    .into()
}

/// Trains (or resumes) a task policy in `dir`, with a progress bar.
pub fn train_task(config: &Config, dir: &Path, stop: &AtomicBool, label: &str) -> Result<(), RobotTrainError> {
    let mut trainer = task_trainer(config)?;
    let bar = progress_bar(config.train.iterations, label);
    train_resumably(&mut trainer, &RunDir::new(dir), stop, |s| {
        bar.set_position(s.iteration as u64);
        let ret = s.episode.as_ref().map_or("–".into(), |(m, _)| format!("{:.2}", m[0]));
        bar.set_message(format!("return {ret} | {:.0} steps/s", s.total_steps_per_s));
    })?;
    bar.finish();
    Ok(())
}

/// The robot model a task's episodes run in (to draw them), and its seconds per step of the robot.
pub fn task_model(config: &Config) -> Result<(RobotModel, f64), RobotTrainError> {
    let skills = match config.task.method {
        TaskMethod::Flat => None,
        _ => Some(task_skills(config)?),
    };
    let env = task_physics(config, skills.as_ref());
    let model = RobotModel::for_config(&env.robot()?, &env).map_err(RobotEnvError::from)?;
    Ok((model, env.policy_dt()))
}

/// Added to a run's seed for its measurement's envs and draws.
pub const EVALUATION_SEED_OFFSET: u64 = 1_000_000;

/// A task measured over `episodes` whole episodes (one env each): the trained task policy in the
/// file `policy` (a run's policy.bin or one of its snapshots), or, with `task.method =
/// "library"`, the skill library of `config`'s skills. With `audit`, every episode is audited for
/// its physics; the first `record` keep their states, for drawing them.
pub fn evaluate_task(
    config: &Config,
    policy: Option<&Path>,
    episodes: usize,
    record: usize,
    audit: bool,
) -> Result<crate::eval::TaskSummary, RobotTrainError> {
    use crate::eval::{audit_limits, run_task_episodes, Controller, PolicyController, SkillLibrary, TaskSummary};
    let eval_error = |e: crate::eval::EvalError| RobotTrainError::Other(e.to_string());
    let mut config = config.clone();
    config.env.num_envs = episodes.max(1);
    // Held-out goals and commands: not the first training episodes', the same for every way.
    config.seed = config.seed.wrapping_add(EVALUATION_SEED_OFFSET);
    let skills = match config.task.method {
        TaskMethod::Flat => None,
        _ => Some(task_skills(&config)?),
    };
    let env_config = task_physics(&config, skills.as_ref());
    let library = match &skills {
        Some(skills) if config.task.method == TaskMethod::Library => {
            Some(SkillLibrary::measure(skills, &skills.config.eval, config.task.kind).map_err(eval_error)?)
        }
        _ => None,
    };
    drop(skills);
    let (mut env, _) = task_env(&config, &env_config)?;
    let range = library.as_ref().map(SkillLibrary::velocity_range);
    let mut controller: Box<dyn Controller> = match (library, policy) {
        (Some(library), _) => Box::new(library),
        (None, Some(file)) => Box::new(PolicyController(
            TrainedPolicy::from_snapshot_for(file, env.action_space().policy_outputs())
                .map_err(|e| RobotTrainError::Other(e.to_string()))?,
        )),
        (None, None) => {
            return Err(RobotTrainError::Other(format!(
                "a {:?} task is measured by its trained policy: give its file",
                config.task.method
            )))
        }
    };
    let recorded = if audit { episodes } else { record.min(episodes) };
    let (mut measured, samples) =
        run_task_episodes(env.as_mut(), controller.as_mut(), config.task.kind, recorded).map_err(eval_error)?;
    for e in measured.iter_mut().skip(record) {
        (e.states, e.commands) = (Vec::new(), Vec::new());
    }
    let summary = TaskSummary::new(config.task.kind, &measured, &samples);
    let summary = if audit {
        let robot = env_config.robot()?;
        let model = RobotModel::for_config(&robot, &env_config).map_err(RobotEnvError::from)?;
        summary.audited(&audit_limits(&env_config, &robot, &model, &config.eval))
    } else {
        summary
    };
    Ok(match (range, config.task.kind) {
        (Some(range), TaskKind::Velocity) => summary.within_range(&range, &samples),
        _ => summary,
    })
}
