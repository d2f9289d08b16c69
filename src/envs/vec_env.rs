//! The vectorized-environment interface the trainer sees. It never touches MuJoCo.

use rayon::iter::Either;
use rayon::prelude::*;

use super::layout::ObsLayout;
use super::recording::Recording;

/// Everything one `step` produces for all N envs, as flat row-major `f32` buffers.
///
/// An env that finished (terminated or truncated) this step has already been reset: its row of
/// `obs_*` is the first observation of the new episode, and its row of `final_obs_*` is the
/// observation the action led to (what GAE bootstraps from on a time-out, and what the
/// discriminators score). For an env that did not finish, the two rows are equal.
#[derive(Debug, Clone)]
pub struct StepBuffers {
    /// N × policy_obs_size: o^p after the step (after the automatic reset of finished envs).
    pub obs_policy: Vec<f32>,
    /// N × motion_obs_size: o^m after the step (after the automatic reset of finished envs).
    pub obs_motion: Vec<f32>,
    /// N × policy_obs_size: o^p reached by the action, before any reset.
    pub final_obs_policy: Vec<f32>,
    /// N × motion_obs_size: o^m reached by the action, before any reset.
    pub final_obs_motion: Vec<f32>,
    /// N × 2: the trunk's (or the body's) planar position in the world frame, after the step
    /// and any reset. Privileged: no policy observes it; a distance objective may.
    pub planar_position: Vec<f32>,
    /// N × 2: the planar position the action led to, before any reset.
    pub final_planar_position: Vec<f32>,
    /// N: the trunk's heading (yaw about the world's z, rad) after the step and any reset, for
    /// tasks that give a goal in the robot's frame (0 for a body without one).
    pub heading: Vec<f32>,
    /// N: the heading the action led to, before any reset.
    pub final_heading: Vec<f32>,
    /// N × reward_terms().len(): each reward term, unweighted, for this step.
    pub reward_terms: Vec<f32>,
    /// The episode ended in a failure state (a fall): no bootstrapping.
    pub terminated: Vec<bool>,
    /// The episode hit its time limit: bootstrap with the value of `final_obs_*`.
    pub truncated: Vec<bool>,
    /// The physics went non-finite (or the action was): the env was reset and its rewards
    /// zeroed. Always reported together with `terminated`.
    pub diverged: Vec<bool>,
}

/// One env's rows of the step buffers.
pub struct StepRow<'a> {
    pub obs_policy: &'a mut [f32],
    pub obs_motion: &'a mut [f32],
    pub final_obs_policy: &'a mut [f32],
    pub final_obs_motion: &'a mut [f32],
    pub planar_position: &'a mut [f32],
    pub final_planar_position: &'a mut [f32],
    pub heading: &'a mut f32,
    pub final_heading: &'a mut f32,
    pub reward_terms: &'a mut [f32],
    pub terminated: &'a mut bool,
    pub truncated: &'a mut bool,
    pub diverged: &'a mut bool,
}

impl StepBuffers {
    /// Every env's rows, to be filled in parallel.
    pub fn par_rows_mut(&mut self) -> impl IndexedParallelIterator<Item = StepRow<'_>> {
        let n = self.num_envs();
        let (p, m, r) = (
            self.obs_policy.len() / n,
            self.obs_motion.len() / n,
            self.reward_terms.len() / n,
        );
        (
            self.obs_policy.par_chunks_mut(p),
            self.obs_motion.par_chunks_mut(m),
            self.final_obs_policy.par_chunks_mut(p),
            self.final_obs_motion.par_chunks_mut(m),
            self.planar_position.par_chunks_mut(2),
            self.final_planar_position.par_chunks_mut(2),
            self.heading.par_iter_mut(),
            self.final_heading.par_iter_mut(),
            // An env without reward terms still has one (empty) row per env.
            match r {
                0 => Either::Left((0..n).into_par_iter().map(|_| <&mut [f32]>::default())),
                _ => Either::Right(self.reward_terms.par_chunks_mut(r)),
            },
            self.terminated.par_iter_mut(),
            self.truncated.par_iter_mut(),
            self.diverged.par_iter_mut(),
        )
            .into_par_iter()
            .map(
                |(
                    obs_policy,
                    obs_motion,
                    final_obs_policy,
                    final_obs_motion,
                    planar_position,
                    final_planar_position,
                    heading,
                    final_heading,
                    reward_terms,
                    terminated,
                    truncated,
                    diverged,
                )| {
                    StepRow {
                        obs_policy,
                        obs_motion,
                        final_obs_policy,
                        final_obs_motion,
                        planar_position,
                        final_planar_position,
                        heading,
                        final_heading,
                        reward_terms,
                        terminated,
                        truncated,
                        diverged,
                    }
                },
            )
    }

    pub fn new(num_envs: usize, policy_obs: usize, motion_obs: usize, reward_terms: usize) -> Self {
        Self {
            obs_policy: vec![0.0; num_envs * policy_obs],
            obs_motion: vec![0.0; num_envs * motion_obs],
            final_obs_policy: vec![0.0; num_envs * policy_obs],
            final_obs_motion: vec![0.0; num_envs * motion_obs],
            planar_position: vec![0.0; num_envs * 2],
            final_planar_position: vec![0.0; num_envs * 2],
            heading: vec![0.0; num_envs],
            final_heading: vec![0.0; num_envs],
            reward_terms: vec![0.0; num_envs * reward_terms],
            terminated: vec![false; num_envs],
            truncated: vec![false; num_envs],
            diverged: vec![false; num_envs],
        }
    }

    pub fn num_envs(&self) -> usize {
        self.terminated.len()
    }

    /// Whether env `i`'s episode ended this step, for any reason.
    pub fn done(&self, i: usize) -> bool {
        self.terminated[i] || self.truncated[i]
    }
}

/// Errors a vectorized environment reports to its caller.
/// What an env's actions are: continuous values (joint targets, a skill vector z), or one choice
/// among n (a discrete skill), given as its index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionSpace {
    Continuous(usize),
    Discrete(usize),
}

impl ActionSpace {
    /// The width of the policy's output over this space: the Gaussian's mean, or the logits.
    pub fn policy_outputs(&self) -> usize {
        match *self {
            ActionSpace::Continuous(n) | ActionSpace::Discrete(n) => n,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error("actions buffer has {got} values, expected num_envs × action_size = {num_envs} × {action_size}")]
    ActionShape {
        got: usize,
        num_envs: usize,
        action_size: usize,
    },
    #[error("cannot restore the environments: {0}")]
    Snapshot(String),
    #[error("cannot wrap the env in its skills: {0}")]
    SkillWrap(String),
    #[error("cannot put the task on this env: {0}")]
    Task(String),
    #[error("cannot record the env's states: {0}")]
    Record(String),
}

/// N environments stepped together.
pub trait VecEnv: Send {
    fn num_envs(&self) -> usize;
    /// Named slices of the motion observation o^m (what the discriminators see).
    fn motion_layout(&self) -> &ObsLayout;
    /// Size of the policy observation o^p.
    fn policy_obs_size(&self) -> usize;
    fn action_size(&self) -> usize;
    /// Names of the per-step reward terms, in the column order of `StepBuffers::reward_terms`.
    fn reward_terms(&self) -> &[&'static str];
    /// Seconds of simulated time per `step`.
    fn step_dt(&self) -> f64;
    /// Resets every env; returns the buffers with the first observations in `obs_*`
    /// (and zero rewards, no dones).
    fn reset(&mut self) -> &StepBuffers;
    /// Applies one action per env (N × action_size, row-major), advances every env by one
    /// policy step and resets the finished ones.
    fn step(&mut self, actions: &[f32]) -> Result<&StepBuffers, EnvError>;
    /// Number of envs reset because they diverged, since construction.
    fn divergence_resets(&self) -> u64;
    /// The complete state of every env, to continue exactly from it later.
    fn snapshot(&self) -> Vec<u8>;
    /// Restores a `snapshot` of a vectorized env of the same kind and size; returns the
    /// buffers with the restored observations in `obs_*` (o^p without sensor noise: the noisy
    /// one the policy saw is its trainer's to keep).
    fn restore(&mut self, snapshot: &[u8]) -> Result<&StepBuffers, EnvError>;

    fn motion_obs_size(&self) -> usize {
        self.motion_layout().len()
    }

    /// How many steps of the simulated robot one `step` is (a skill held for K steps: K), so
    /// that budgets count the same env steps at every level of a hierarchy.
    fn inner_steps(&self) -> u64 {
        1
    }

    /// How many of the last values of each row of o^p a wrapper appended (a task's command or
    /// goal): what a skill policy of the robot underneath does not read.
    fn appended_obs_size(&self) -> usize {
        0
    }

    /// What the actions are; `action_size` values per env either way (a discrete choice is one).
    fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous(self.action_size())
    }

    /// From now on, keeps the simulator's state (MuJoCo's qpos) of the first `envs` envs at the
    /// start of every step of the robot and after each `reset`, and every physics step, for
    /// drawing and auditing their episodes; `envs = 0` stops. An env of no simulator (a point
    /// mass) refuses.
    fn record_states(&mut self, envs: usize) -> Result<(), EnvError> {
        match envs {
            0 => Ok(()),
            _ => Err(EnvError::Record("this env has no simulator state to record".into())),
        }
    }

    /// What `record_states` kept since it was called or last taken, per recorded env (after an
    /// episode's end, the next episode's).
    fn take_recordings(&mut self) -> Vec<Recording> {
        Vec::new()
    }

    fn check_actions(&self, actions: &[f32]) -> Result<(), EnvError> {
        let (num_envs, action_size) = (self.num_envs(), self.action_size());
        if actions.len() != num_envs * action_size {
            return Err(EnvError::ActionShape {
                got: actions.len(),
                num_envs,
                action_size,
            });
        }
        Ok(())
    }
}

/// A boxed env is an env: what a command that picks its env at run time (a task, flat or over
/// skills) hands the trainer.
impl<V: VecEnv + ?Sized> VecEnv for Box<V> {
    fn num_envs(&self) -> usize {
        (**self).num_envs()
    }
    fn motion_layout(&self) -> &ObsLayout {
        (**self).motion_layout()
    }
    fn policy_obs_size(&self) -> usize {
        (**self).policy_obs_size()
    }
    fn action_size(&self) -> usize {
        (**self).action_size()
    }
    fn reward_terms(&self) -> &[&'static str] {
        (**self).reward_terms()
    }
    fn step_dt(&self) -> f64 {
        (**self).step_dt()
    }
    fn reset(&mut self) -> &StepBuffers {
        (**self).reset()
    }
    fn step(&mut self, actions: &[f32]) -> Result<&StepBuffers, EnvError> {
        (**self).step(actions)
    }
    fn divergence_resets(&self) -> u64 {
        (**self).divergence_resets()
    }
    fn snapshot(&self) -> Vec<u8> {
        (**self).snapshot()
    }
    fn restore(&mut self, snapshot: &[u8]) -> Result<&StepBuffers, EnvError> {
        (**self).restore(snapshot)
    }
    fn motion_obs_size(&self) -> usize {
        (**self).motion_obs_size()
    }
    fn inner_steps(&self) -> u64 {
        (**self).inner_steps()
    }
    fn appended_obs_size(&self) -> usize {
        (**self).appended_obs_size()
    }
    fn action_space(&self) -> ActionSpace {
        (**self).action_space()
    }
    fn record_states(&mut self, envs: usize) -> Result<(), EnvError> {
        (**self).record_states(envs)
    }
    fn take_recordings(&mut self) -> Vec<Recording> {
        (**self).take_recordings()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_cover_every_env_even_without_reward_terms() {
        for terms in [0, 3] {
            let mut b = StepBuffers::new(5, 4, 2, terms);
            b.par_rows_mut().enumerate().for_each(|(i, row)| {
                row.obs_policy.fill(i as f32);
                *row.terminated = i % 2 == 0;
                assert_eq!(row.reward_terms.len(), terms);
            });
            assert_eq!(b.obs_policy[4 * 4], 4.0);
            assert_eq!(b.terminated, vec![true, false, true, false, true]);
        }
    }
}
