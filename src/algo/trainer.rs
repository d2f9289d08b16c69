//! The MOD-Skill training loop, the paper's Algorithm 1, over any `VecEnv`, any skill objective
//! and any on-policy algorithm; it only wires them:
//!
//! ```text
//! for each iteration:
//!     for T steps: a_t ~ π(o^p_t, k); step the envs; store (o^m_t, o^m_{t+1}, o^p_t, k)   (lines 5–11)
//!     r^S from the objective (DIAYN: (1/N_d) Σ_i log q_i(k | o^{d_i}) − log p(k), Eq. 6);
//!     r = ω^S r^S + ω^R r^R (Eq. 3)
//!     GAE; the objective learns (DIAYN: each discriminator's cross-entropy), then the
//!     policy and value function (PPO)                                              (lines 12–16)
//! ```

use burn::module::Module;
use burn::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use super::algorithm::OnPolicyAlgorithm;
use super::checkpoint::{check_resumable, load_module, module_bytes, Checkpoint, CheckpointError, PolicySnapshot};
use super::episodes::EpisodeTracker;
use super::log::NamedValues;
use super::log::{log_columns, IterationStats, LogError};
use super::normalizer::RunningNorm;
use super::objective::SkillObjective;
use super::phases::{add_apart, collect_apart, Phase, PhaseClock};
use super::policy_input::PolicyInput;
use super::registry::value_heads;
use super::skills::{RewardMix, Skills};
use super::storage::Rollout;
use super::tensors::first_non_finite;
use crate::config::{Config, ConfigError};
use crate::envs::{EnvError, ObsLayout, VecEnv};
use crate::models::{ActorCritic, ActorCriticConfig};

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Device(#[from] super::DeviceError),
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error(transparent)]
    Log(#[from] LogError),
    #[error("{0}")]
    Mismatch(String),
    #[error("run folder {path}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error(
        "training diverged at iteration {iteration}: {quantity} is not finite; the run stopped without \
         saving this iteration, so {checkpoint} still holds iteration {last_good} (lower [ppo] learning_rate or \
         max_lr, then `train --resume` the folder)"
    )]
    Diverged {
        iteration: usize,
        quantity: String,
        checkpoint: PathBuf,
        last_good: usize,
    },
}

pub struct Trainer<E: VecEnv> {
    config: Config,
    env: E,
    /// ω^R · w_j of each reward term of the env (Table I weights, scaled by dt if so configured).
    term_weights: Vec<f64>,
    device: Device,
    model_config: ActorCriticConfig,
    model: ActorCritic,
    /// PPO, or whichever on-policy algorithm `[train] algorithm` names.
    algorithm: Box<dyn OnPolicyAlgorithm>,
    /// The paper's discriminators, or whichever objective `[skills] objective` names: r^S.
    objective: Box<dyn SkillObjective>,
    /// [normalize(o^p), one_hot(k)], with the running normalizer of o^p.
    input: PolicyInput,
    rng: ChaCha8Rng,
    skills: Skills,
    episodes: EpisodeTracker,
    /// The current o^p of every env.
    obs: Vec<f32>,
    /// The current o^m of every env: what the next transition starts from.
    motion: Vec<f32>,
    /// The current planar position of every env (privileged, N × 2).
    planar: Vec<f32>,
    rollout: Rollout,
    iteration: usize,
    env_steps: u64,
    wall_time_s: f64,
    accept_config_changes: bool,
    clock: PhaseClock,
}

impl<E: VecEnv> Trainer<E> {
    /// A fresh run. `term_weights` weighs the env's reward terms into r^R.
    pub fn new(config: &Config, env: E, term_weights: Vec<f64>) -> Result<Self, TrainError> {
        Self::with_objective(config, env, term_weights, |motion, draw, device| {
            config.skills.objective.build(config, motion, draw, device)
        })
    }

    /// A fresh run with the skill objective `make` builds (for the env's o^m layout, its networks
    /// drawn on the first device, after the policy's, and trained on the second): an objective
    /// of one's own, outside `[skills] objective`.
    pub fn with_objective(
        config: &Config,
        mut env: E,
        term_weights: Vec<f64>,
        make: impl FnOnce(&ObsLayout, &Device, &Device) -> Result<Box<dyn SkillObjective>, ConfigError>,
    ) -> Result<Self, TrainError> {
        config.validate()?;
        if term_weights.len() != env.reward_terms().len() {
            return Err(TrainError::Mismatch(format!(
                "{} reward weights for the env's {} reward terms ({})",
                term_weights.len(),
                env.reward_terms().len(),
                env.reward_terms().join(", ")
            )));
        }
        let device = config.train.device.open()?.autodiff();
        let (n, skill_width) = (env.num_envs(), config.skills.code_width());
        let (d_obs, d_motion, d_action) = (env.policy_obs_size(), env.motion_obs_size(), env.action_size());
        let space = env.action_space();
        let d_output = space.policy_outputs();
        let precision = config.train.precision;
        if !precision.runs_here() {
            eprintln!("note: [train] precision = \"bf16\" needs AVX-512-BF16, which this CPU lacks: computing in f32");
        }
        let heads = value_heads(config, env.motion_layout())?;
        let model_config = config
            .policy
            .model(d_obs, skill_width, d_output)
            .with_value_heads(heads)
            .with_precision(precision);
        // The policy's parameters first, then the objective's.
        let (model, objective) = draw_parameters(config.seed, |draw| {
            let model = model_config.init(draw);
            let _ = model.clone().into_record();
            let objective = make(env.motion_layout(), draw, &device)?;
            Ok::<_, ConfigError>((model.fork(&device), objective))
        })?;
        let factors = objective.factor_names();
        if heads > 1 && factors.len() + 1 != heads {
            return Err(TrainError::Mismatch(format!(
                "the objective has {} reward factors ({}), but `{:?}` has {}: a balanced run gives each a critic head",
                factors.len(),
                factors.join(", "),
                config.skills.objective,
                heads - 1
            )));
        }
        let weights = &config.skills.factor_weights;
        if !weights.is_empty() && weights.len() != heads {
            return Err(ConfigError::Invalid {
                field: "skills.factor_weights".into(),
                problem: format!(
                    "has {} weights; the balanced run has {heads} heads ({}, regularization), one weight each",
                    weights.len(),
                    factors.join(", ")
                ),
            }
            .into());
        }
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        rng.set_stream(u64::MAX); // apart from the envs' streams
        let skills = Skills::new(n, &config.skills, &mut rng);
        let first = env.reset();
        let (obs, motion, planar) = (
            first.obs_policy.clone(),
            first.obs_motion.clone(),
            first.planar_position.clone(),
        );
        let n_terms = env.reward_terms().len();
        Ok(Self {
            rollout: Rollout::new(
                config.train.steps_per_env,
                n,
                (d_obs + skill_width, skill_width),
                (d_action, d_output),
                d_motion,
                n_terms,
            )
            .with_value_heads(heads),
            episodes: EpisodeTracker::new(n, 2 + n_terms),
            input: PolicyInput::new(
                RunningNorm::new(d_obs),
                config.policy.normalize_observations,
                skill_width,
            ),
            algorithm: config.train.algorithm.build(config, space, &factors, n),
            objective,
            term_weights: term_weights
                .iter()
                .map(|w| w * config.skills.regularization_weight)
                .collect(),
            config: config.clone(),
            env,
            device,
            model_config,
            model,
            rng,
            skills,
            obs,
            motion,
            planar,
            iteration: 0,
            env_steps: 0,
            wall_time_s: 0.0,
            clock: PhaseClock::default(),
            accept_config_changes: false,
        })
    }

    pub fn iteration(&self) -> usize {
        self.iteration
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The log's columns: the env's reward terms', the objective's and the algorithm's.
    pub fn log_columns(&self) -> Vec<String> {
        log_columns(
            self.env.reward_terms(),
            &self.objective.stat_names(),
            &self.algorithm.stat_names(),
        )
    }

    pub fn model(&self) -> &ActorCritic {
        &self.model
    }

    pub fn objective(&self) -> &dyn SkillObjective {
        self.objective.as_ref()
    }

    pub fn env(&self) -> &E {
        &self.env
    }

    pub fn policy_input(&self) -> &PolicyInput {
        &self.input
    }

    /// One iteration of Algorithm 1.
    pub fn train_iteration(&mut self) -> Result<IterationStats, TrainError> {
        let start = Instant::now();
        let (falls, timeouts) = self.collect_rollout()?;
        let rollout_time = start.elapsed().as_secs_f64();

        let update_start = Instant::now();
        self.clock.start(Phase::Rewards);
        let objective = self.assign_rewards();
        self.clock.start(Phase::Returns);
        self.algorithm.compute_returns(&mut self.rollout);
        self.clock.start(Phase::Updates);
        let algorithm = self.train_objective_beside_policy();
        let (phases, phase_spans) = self.clock.take();
        let update_time = update_start.elapsed().as_secs_f64();

        self.iteration += 1;
        let samples = self.rollout.len();
        self.env_steps += samples as u64 * self.env.inner_steps();
        let total_time = start.elapsed().as_secs_f64();
        self.wall_time_s += total_time;
        let skill_reward = self.rollout.skill_rewards.iter().map(|&r| r as f64).sum::<f64>() / samples as f64;
        Ok(IterationStats {
            iteration: self.iteration,
            env_steps: self.env_steps,
            wall_time_s: self.wall_time_s,
            episode: self.episodes.means(),
            skill_reward,
            objective,
            algorithm,
            falls,
            timeouts,
            divergence_resets: self.env.divergence_resets(),
            rollout_steps_per_s: samples as f64 / rollout_time,
            update_steps_per_s: samples as f64 / update_time,
            total_steps_per_s: samples as f64 / total_time,
            phases,
            phase_spans,
        })
    }

    /// The policy inputs of the envs `envs`, each with its current skill.
    fn inputs_of(&self, obs: &[f32], envs: &[usize]) -> Vec<f32> {
        inputs_of(&self.input, &self.skills, obs, envs)
    }

    /// Algorithm 1, lines 5–11: T steps of every env under the current policy. Returns the
    /// number of falls and time-outs.
    fn collect_rollout(&mut self) -> Result<(usize, usize), TrainError> {
        self.clock.start(Phase::Acting);
        let policy = self.model.valid();
        self.rollout.std = policy.std().into_data().try_into_vec::<f32>().expect("f32 std");
        let n = self.env.num_envs();
        let all_envs: Vec<usize> = (0..n).collect();
        let (mut falls, mut timeouts) = (0, 0);
        for t in 0..self.rollout.steps {
            if self.config.policy.normalize_observations {
                self.input.obs_norm.update(&self.obs, self.input.obs_dims());
            }
            let inputs = self.inputs_of(&self.obs, &all_envs);
            self.rollout.record_motion_before(t, &self.motion, &self.planar);
            let actions = self.algorithm.act(&policy, inputs, t, &mut self.rollout, &mut self.rng);
            self.clock.start(Phase::Physics);
            let step = self.env.step(actions)?;
            self.clock.start(Phase::Acting);
            self.rollout.record_env_step(t, step, &self.term_weights);
            self.rollout.record_skills(t, &self.skills.current, self.skills.codes());
            falls += step.terminated.iter().filter(|&&d| d).count();
            timeouts += step.truncated.iter().filter(|&&d| d).count();
            let done: Vec<bool> = (0..n).map(|i| step.done(i)).collect();
            let switched: Vec<bool> = (0..n).map(|i| !done[i] && self.skills.due(i)).collect();
            // Time-outs and skill switches end a trajectory that the critic bootstraps, from the
            // observation it ended on, with the skill it was collected under.
            let cut: Vec<usize> = (0..n).filter(|&i| step.truncated[i] || switched[i]).collect();
            let cut_inputs = inputs_of(&self.input, &self.skills, &step.final_obs_policy, &cut);
            self.obs.copy_from_slice(&step.obs_policy);
            self.motion.copy_from_slice(&step.obs_motion);
            self.planar.copy_from_slice(&step.planar_position);
            self.rollout.switched[t * n..(t + 1) * n].copy_from_slice(&switched);
            self.algorithm
                .process_step(&policy, t, &cut, cut_inputs, &mut self.rollout);
            self.skills.advance(|i| done[i], &mut self.rng);
        }
        let last_inputs = self.inputs_of(&self.obs, &all_envs);
        self.algorithm.finish_rollout(&policy, last_inputs, &mut self.rollout);
        Ok((falls, timeouts))
    }

    /// The objective's r^S of every transition (Eq. 6 for DIAYN), then Eq. 3 (and with several
    /// critic heads, each head's reward).
    fn assign_rewards(&mut self) -> NamedValues {
        let plain = self.device.clone().without_autodiff();
        let (reward, stats) = self.objective.reward(&self.rollout.transitions(), &plain);
        self.rollout.skill_rewards = reward.total;
        let mix = RewardMix::new(&self.config.skills, self.env.step_dt());
        mix.apply(&mut self.rollout, &mut self.episodes);
        if self.rollout.heads > 1 {
            mix.apply_heads(&mut self.rollout, &reward.factors);
        }
        stats
    }

    /// Algorithm 1, lines 14 and 15 side by side: the objective learns from this rollout while PPO
    /// updates the policy on it (neither reads what the other writes). Their minibatches are drawn
    /// first, in the order the two drew them one after the other: the same random numbers.
    fn train_objective_beside_policy(&mut self) -> NamedValues {
        let n = self.rollout.len();
        let objective_draws = self.objective.draw_training(n, &mut self.rng);
        let minibatches = self.algorithm.draw_minibatches(n, &mut self.rng);
        let (objective, algorithm) = (&mut self.objective, &mut self.algorithm);
        let (rollout, device, model) = (&self.rollout, &self.device, self.model.clone());
        let (((), objective_apart), ((model, stats), policy_apart)) = rayon::join(
            || collect_apart(|| objective.train(&rollout.transitions(), device, &objective_draws)),
            || collect_apart(|| algorithm.update(model, rollout, device, &minibatches)),
        );
        add_apart(objective_apart);
        add_apart(policy_apart);
        self.model = model;
        stats
    }

    /// Everything needed to continue exactly from here.
    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            iteration: self.iteration,
            env_steps: self.env_steps,
            wall_time_s: self.wall_time_s,
            config: self.config.to_toml(),
            model: module_bytes(&self.model),
            algorithm: self.algorithm.state(),
            objective: self.objective.state(),
            obs_norm: self.input.obs_norm.clone(),
            rng: self.rng.clone(),
            skills: self.skills.clone(),
            episodes: self.episodes.clone(),
            obs: self.obs.clone(),
            env: self.env.snapshot(),
        }
    }

    /// The trained policy and what evaluating it needs.
    pub fn policy_snapshot(&self) -> PolicySnapshot {
        PolicySnapshot {
            iteration: self.iteration,
            config: self.config.to_toml(),
            model: module_bytes(&self.model),
            obs_norm: self.input.obs_norm.clone(),
        }
    }

    /// Continues from `checkpoint`, refusing one whose architecture differs from this run's.
    /// Let `restore` continue from a checkpoint trained with other config values than this
    /// trainer's (beyond the resumable changes), with this trainer's.
    pub fn accept_config_changes(&mut self) {
        self.accept_config_changes = true;
    }

    pub fn restore(&mut self, checkpoint: Checkpoint, origin: &Path) -> Result<(), TrainError> {
        let saved = Config::from_toml(&checkpoint.config, origin)?;
        check_resumable(&saved, &self.config, self.accept_config_changes, origin).map_err(TrainError::Mismatch)?;
        if checkpoint.obs.len() != self.obs.len() {
            return Err(TrainError::Mismatch(format!(
                "checkpoint {} holds {} policy observations, but this run's envs have {}",
                origin.display(),
                checkpoint.obs.len(),
                self.obs.len()
            )));
        }
        self.model = load_module(
            self.model_config.init(&self.device),
            checkpoint.model,
            "actor-critic",
            origin,
        )?;
        self.algorithm.restore(&checkpoint.algorithm, origin)?;
        self.objective.restore(&checkpoint.objective, origin)?;
        let restored = self.env.restore(&checkpoint.env)?;
        self.motion = restored.obs_motion.clone();
        self.planar = restored.planar_position.clone();
        self.input.obs_norm = checkpoint.obs_norm;
        self.rng = checkpoint.rng;
        self.skills = checkpoint.skills;
        self.skills.set_resample_every(self.config.skills.resample_every);
        self.episodes = checkpoint.episodes;
        self.obs = checkpoint.obs;
        self.iteration = checkpoint.iteration;
        self.env_steps = checkpoint.env_steps;
        self.wall_time_s = checkpoint.wall_time_s;
        Ok(())
    }
}

/// Runs `draw` with the process's parameter stream seeded by `seed`. burn draws parameters from
/// one stream per backend, shared by the process, and lazily: whoever initializes networks
/// seeds it and draws everything at once, in a fixed order, holding the stream. They are drawn
/// on flex whatever the device, so a seed gives the same initial networks on every backend.
pub fn draw_parameters<R>(seed: u64, draw: impl FnOnce(&Device) -> R) -> R {
    static PARAMETER_STREAM: Mutex<()> = Mutex::new(());
    let _held = PARAMETER_STREAM.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    let device = Device::flex().autodiff();
    device.seed(seed);
    draw(&device)
}

/// [normalize(o^p), one_hot(k)] of the envs `envs`, each with its current skill.
fn inputs_of(input: &PolicyInput, skills: &Skills, obs: &[f32], envs: &[usize]) -> Vec<f32> {
    input.rows(obs, envs.iter().map(|&i| (i, skills.code(i))))
}

impl<E: VecEnv> Trainer<E> {
    /// The first network parameter (of the actor-critic or the objective) that is not finite.
    pub fn non_finite_parameters(&self) -> Option<String> {
        first_non_finite(&self.model)
            .map(|p| format!("the actor-critic's {p}"))
            .or_else(|| self.objective.non_finite_parameters())
    }
}
