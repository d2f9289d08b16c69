//! N robot envs stepped in parallel (rayon), one MjData (and one model copy) each.

use rayon::prelude::*;

use super::config::EnvConfig;
use super::layout::ObsLayout;
use super::recording::Recording;
use super::robot_env::{RobotContext, RobotEnv, RobotEnvSnapshot, REWARD_TERMS};
use super::robot_model::{ModelError, RobotModel};
use super::vec_env::{EnvError, StepBuffers, VecEnv};
use crate::validate::ConfigError;

#[derive(Debug, thiserror::Error)]
pub enum RobotEnvError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("cannot start {threads} worker threads: {message}")]
    Threads { threads: usize, message: String },
}

pub struct RobotVecEnv {
    ctx: RobotContext,
    envs: Vec<RobotEnv>,
    buffers: StepBuffers,
    layout: ObsLayout,
    pool: Workers,
    /// `VecEnv::record_states`: the kept qpos of each recorded env (none: not recording); the
    /// physics steps are kept by the envs themselves.
    recorded: Vec<Vec<Vec<f64>>>,
}

/// The threads that step the envs: rayon's global pool, which the networks' products run on too,
/// when the config asks for one thread per core, so that physics and products share those threads
/// instead of two pools oversubscribing the cores; a pool of their own for any other count.
enum Workers {
    Global,
    Own(rayon::ThreadPool),
}

impl Workers {
    fn new(threads: usize) -> Result<Self, RobotEnvError> {
        if threads == 0 || threads == rayon::current_num_threads() {
            return Ok(Self::Global);
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map(Self::Own)
            .map_err(|e| RobotEnvError::Threads {
                threads,
                message: e.to_string(),
            })
    }

    fn install<R: Send>(&self, op: impl FnOnce() -> R + Send) -> R {
        match self {
            Self::Global => op(),
            Self::Own(pool) => pool.install(op),
        }
    }

    fn threads(&self) -> usize {
        match self {
            Self::Global => rayon::current_num_threads(),
            Self::Own(pool) => pool.current_num_threads(),
        }
    }
}

impl RobotVecEnv {
    pub fn new(config: &EnvConfig, seed: u64) -> Result<Self, RobotEnvError> {
        config.validate()?;
        let robot = config.robot()?;
        let model = RobotModel::for_config(&robot, config)?;
        let ctx = RobotContext::new(model, robot, config.clone());
        let pool = Workers::new(config.num_threads)?;
        let envs = pool.install(|| {
            (0..config.num_envs as u64)
                .into_par_iter()
                .map(|i| RobotEnv::new(&ctx, seed, i))
                .collect()
        });
        let buffers = StepBuffers::new(
            config.num_envs,
            ctx.policy_obs_size(),
            ctx.motion_obs_size(),
            REWARD_TERMS.len(),
        );
        let layout = ctx.robot.motion_layout();
        let mut env = Self {
            ctx,
            envs,
            buffers,
            layout,
            pool,
            recorded: Vec::new(),
        };
        env.write_current_obs();
        Ok(env)
    }

    pub fn context(&self) -> &RobotContext {
        &self.ctx
    }

    pub fn env(&self, i: usize) -> &RobotEnv {
        &self.envs[i]
    }

    /// Mutable access to one env and the shared context, e.g. to craft a state in a test
    /// (`RobotEnv::set_base`); call `refresh_obs` afterwards.
    pub fn env_mut(&mut self, i: usize) -> (&mut RobotEnv, &RobotContext) {
        (&mut self.envs[i], &self.ctx)
    }

    /// Recomputes the `obs_*` buffers from the envs' current states.
    pub fn refresh_obs(&mut self) -> &StepBuffers {
        self.write_current_obs();
        &self.buffers
    }

    /// Runs `f(i, env_i, context)` on every env, in parallel on the env's thread pool.
    pub fn par_for_each_env(&mut self, f: impl Fn(usize, &mut RobotEnv, &RobotContext) + Sync) {
        let ctx = &self.ctx;
        let envs = &mut self.envs;
        self.pool
            .install(|| envs.par_iter_mut().enumerate().for_each(|(i, e)| f(i, e, ctx)));
    }

    /// Runs `f(i, env_i, context)` on every env, one after the other on this thread.
    pub fn for_each_env(&mut self, mut f: impl FnMut(usize, &mut RobotEnv, &RobotContext)) {
        for (i, e) in self.envs.iter_mut().enumerate() {
            f(i, e, &self.ctx);
        }
    }

    pub fn threads(&self) -> usize {
        self.pool.threads()
    }

    fn record(&mut self) {
        for (kept, env) in self.recorded.iter_mut().zip(&self.envs) {
            kept.push(env.qpos().to_vec());
        }
    }

    fn write_current_obs(&mut self) {
        self.write_obs_with(|env, ctx, policy, motion| env.observe(ctx, policy, motion));
    }

    /// Writes every env's current observation into the buffers (`obs_*` and `final_obs_*`) with `observe`.
    fn write_obs_with(&mut self, observe: impl Fn(&mut RobotEnv, &RobotContext, &mut [f32], &mut [f32])) {
        let ctx = &self.ctx;
        let b = &mut self.buffers;
        let (np, nm) = (ctx.policy_obs_size(), ctx.motion_obs_size());
        for (i, env) in self.envs.iter_mut().enumerate() {
            let (p, m) = (i * np..(i + 1) * np, i * nm..(i + 1) * nm);
            observe(env, ctx, &mut b.obs_policy[p.clone()], &mut b.obs_motion[m.clone()]);
            b.final_obs_policy[p.clone()].copy_from_slice(&b.obs_policy[p]);
            b.final_obs_motion[m.clone()].copy_from_slice(&b.obs_motion[m]);
            env.write_planar_position(&ctx.model, &mut b.planar_position[2 * i..2 * i + 2]);
            b.heading[i] = env.base_state(&ctx.model).heading() as f32;
            b.final_heading[i] = b.heading[i];
            b.final_planar_position[2 * i..2 * i + 2].copy_from_slice(&b.planar_position[2 * i..2 * i + 2]);
        }
    }
}

impl VecEnv for RobotVecEnv {
    fn num_envs(&self) -> usize {
        self.envs.len()
    }

    fn motion_layout(&self) -> &ObsLayout {
        &self.layout
    }

    fn policy_obs_size(&self) -> usize {
        self.ctx.policy_obs_size()
    }

    fn action_size(&self) -> usize {
        self.ctx.num_joints()
    }

    fn reward_terms(&self) -> &[&'static str] {
        &REWARD_TERMS
    }

    fn step_dt(&self) -> f64 {
        self.ctx.config.policy_dt()
    }

    fn reset(&mut self) -> &StepBuffers {
        let ctx = &self.ctx;
        self.pool
            .install(|| self.envs.par_iter_mut().for_each(|env| env.reset(ctx)));
        let b = &mut self.buffers;
        b.reward_terms.fill(0.0);
        for flags in [&mut b.terminated, &mut b.truncated, &mut b.diverged] {
            flags.fill(false);
        }
        self.record();
        self.refresh_obs()
    }

    fn step(&mut self, actions: &[f32]) -> Result<&StepBuffers, EnvError> {
        self.check_actions(actions)?;
        let ctx = &self.ctx;
        let rows = self.buffers.par_rows_mut();
        self.pool.install(|| {
            (self.envs.par_iter_mut(), actions.par_chunks(ctx.num_joints()), rows)
                .into_par_iter()
                .for_each(|(env, action, row)| env.step(ctx, action, row))
        });
        self.record();
        Ok(&self.buffers)
    }

    fn record_states(&mut self, envs: usize) -> Result<(), EnvError> {
        if envs > self.envs.len() {
            return Err(EnvError::Record(format!(
                "{envs} envs asked for, the env has {}",
                self.envs.len()
            )));
        }
        self.recorded = vec![Vec::new(); envs];
        self.for_each_env(|i, env, _| env.record_physics(i < envs));
        Ok(())
    }

    fn take_recordings(&mut self) -> Vec<Recording> {
        let envs = self.recorded.len();
        let physics_per_step = self.ctx.config.decimation;
        std::mem::replace(&mut self.recorded, vec![Vec::new(); envs])
            .into_iter()
            .zip(&mut self.envs)
            .map(|(states, env)| Recording {
                states,
                physics: env.take_physics_samples(),
                physics_per_step,
            })
            .collect()
    }

    fn divergence_resets(&self) -> u64 {
        self.envs.iter().map(RobotEnv::divergences).sum()
    }

    /// The bincode encoding of every env's `RobotEnvSnapshot` as one `Vec`, the envs encoded in
    /// parallel: bincode writes a `Vec` as its length (u64, little-endian) and then each element's
    /// own encoding, so the parts put together are the same bytes. The checkpoint's state is taken
    /// on the training thread, between iterations, and at 4096 envs this was most of it.
    fn snapshot(&self) -> Vec<u8> {
        let parts: Vec<Vec<u8>> = self.pool.install(|| {
            self.envs
                .par_iter()
                .map(|env| bincode::serialize(&env.snapshot()).expect("env snapshots serialize"))
                .collect()
        });
        let mut bytes = Vec::with_capacity(8 + parts.iter().map(Vec::len).sum::<usize>());
        bytes.extend_from_slice(&(parts.len() as u64).to_le_bytes());
        parts.iter().for_each(|part| bytes.extend_from_slice(part));
        bytes
    }

    fn restore(&mut self, snapshot: &[u8]) -> Result<&StepBuffers, EnvError> {
        let snapshots: Vec<RobotEnvSnapshot> = bincode::deserialize(snapshot).map_err(|e| {
            EnvError::Snapshot(format!(
                "unreadable robot env snapshot ({e}); a checkpoint of a modskill older than robot files \
                 (its envs' state held 12-joint arrays) cannot be resumed, only retrained"
            ))
        })?;
        if snapshots.len() != self.envs.len() {
            return Err(EnvError::Snapshot(format!(
                "the snapshot holds {} envs, this env has {}",
                snapshots.len(),
                self.envs.len()
            )));
        }
        for (i, (env, s)) in self.envs.iter_mut().zip(&snapshots).enumerate() {
            env.restore(s)
                .map_err(|e| EnvError::Snapshot(format!("env {i}: {e}")))?;
        }
        // Noise-free: drawing noise now would move the envs' random streams off the snapshot's.
        // The policy's noisy o^p of that moment is the trainer's to keep (its checkpoint).
        self.write_obs_with(|env, ctx, policy, motion| env.observe_noise_free(ctx, policy, motion));
        Ok(&self.buffers)
    }
}
