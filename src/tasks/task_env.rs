//! An env with a task: the inner env's o^p with the task's observation appended, its reward
//! terms followed by the task's, the task's state of each env begun anew with each episode.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::task::{Pose, PoseReader, Task};
use crate::envs::{EnvError, ObsLayout, Recording, StepBuffers, VecEnv};

pub struct TaskVecEnv<E: VecEnv, T: Task> {
    inner: E,
    task: T,
    reader: PoseReader,
    states: Vec<T::State>,
    /// Each env's pose after the last step (and any reset): where the next step starts.
    poses: Vec<Pose>,
    rngs: Vec<ChaCha8Rng>,
    seed: u64,
    terms: Vec<&'static str>,
    buffers: StepBuffers,
}

impl<E: VecEnv, T: Task> TaskVecEnv<E, T> {
    /// `task` on every env of `inner`, its draws seeded by `seed` (apart from the env's own).
    pub fn new(mut inner: E, task: T, seed: u64) -> Result<Self, EnvError> {
        let reader = PoseReader::new(inner.motion_layout()).map_err(EnvError::Task)?;
        let n = inner.num_envs();
        let terms: Vec<&'static str> = inner
            .reward_terms()
            .iter()
            .chain(task.reward_terms())
            .copied()
            .collect();
        let rngs = task_rngs(seed, n);
        let buffers = StepBuffers::new(
            n,
            inner.policy_obs_size() + task.obs_size(),
            inner.motion_obs_size(),
            terms.len(),
        );
        let first = inner.reset().clone();
        let mut env = Self {
            inner,
            reader,
            states: Vec::with_capacity(n),
            poses: vec![Pose::default(); n],
            rngs,
            seed,
            terms,
            buffers,
            task,
        };
        env.begin_all(&first);
        Ok(env)
    }

    pub fn inner(&self) -> &E {
        &self.inner
    }

    pub fn task(&self) -> &T {
        &self.task
    }

    /// Each env's task state (its command, its goal).
    pub fn states(&self) -> &[T::State] {
        &self.states
    }

    fn pose_now(&self, step: &StepBuffers, i: usize) -> Pose {
        let m = self.inner.motion_obs_size();
        self.reader.pose(
            &step.obs_motion[i * m..(i + 1) * m],
            &step.planar_position[2 * i..2 * i + 2],
            step.heading[i],
        )
    }

    fn final_pose(&self, step: &StepBuffers, i: usize) -> Pose {
        let m = self.inner.motion_obs_size();
        self.reader.pose(
            &step.final_obs_motion[i * m..(i + 1) * m],
            &step.final_planar_position[2 * i..2 * i + 2],
            step.final_heading[i],
        )
    }

    /// A new episode on every env, from the inner env's first observations in `first`.
    fn begin_all(&mut self, first: &StepBuffers) {
        self.states.clear();
        for i in 0..self.inner.num_envs() {
            self.poses[i] = self.pose_now(first, i);
            let state = self.task.begin(&self.poses[i], &mut self.rngs[i]);
            self.states.push(state);
        }
        self.copy_inner(first);
        self.buffers.reward_terms.fill(0.0);
        for i in 0..self.inner.num_envs() {
            self.write_task_obs(i, true);
        }
    }

    /// The inner env's buffers into this env's, the task's columns left as they were.
    fn copy_inner(&mut self, step: &StepBuffers) {
        let (n, d_inner, d) = (
            self.inner.num_envs(),
            self.inner.policy_obs_size(),
            self.policy_obs_size(),
        );
        let b = &mut self.buffers;
        for i in 0..n {
            b.obs_policy[i * d..i * d + d_inner].copy_from_slice(&step.obs_policy[i * d_inner..(i + 1) * d_inner]);
            b.final_obs_policy[i * d..i * d + d_inner]
                .copy_from_slice(&step.final_obs_policy[i * d_inner..(i + 1) * d_inner]);
        }
        b.obs_motion.copy_from_slice(&step.obs_motion);
        b.final_obs_motion.copy_from_slice(&step.final_obs_motion);
        b.planar_position.copy_from_slice(&step.planar_position);
        b.final_planar_position.copy_from_slice(&step.final_planar_position);
        b.heading.copy_from_slice(&step.heading);
        b.final_heading.copy_from_slice(&step.final_heading);
        b.terminated.copy_from_slice(&step.terminated);
        b.truncated.copy_from_slice(&step.truncated);
        b.diverged.copy_from_slice(&step.diverged);
    }

    /// The task's observation of env `i` after its step into `obs_policy` (and, where
    /// `also_final`, into `final_obs_policy`: the step did not end its episode).
    fn write_task_obs(&mut self, i: usize, also_final: bool) {
        let (d_inner, d) = (self.inner.policy_obs_size(), self.policy_obs_size());
        let b = &mut self.buffers;
        let row = i * d + d_inner..(i + 1) * d;
        self.task
            .observe(&self.states[i], &self.poses[i], &mut b.obs_policy[row.clone()]);
        if also_final {
            b.final_obs_policy[row.clone()].copy_from_slice(&b.obs_policy[row]);
        }
    }
}

/// One stream per env, apart from the inner env's.
fn task_rngs(seed: u64, envs: usize) -> Vec<ChaCha8Rng> {
    (0..envs as u64)
        .map(|i| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7a5c_0000_0000_0000);
            rng.set_stream(i);
            rng
        })
        .collect()
}

impl<E: VecEnv, T: Task> VecEnv for TaskVecEnv<E, T> {
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }

    fn motion_layout(&self) -> &ObsLayout {
        self.inner.motion_layout()
    }

    fn policy_obs_size(&self) -> usize {
        self.inner.policy_obs_size() + self.task.obs_size()
    }

    fn action_size(&self) -> usize {
        self.inner.action_size()
    }

    fn action_space(&self) -> crate::envs::ActionSpace {
        self.inner.action_space()
    }

    fn record_states(&mut self, envs: usize) -> Result<(), EnvError> {
        self.inner.record_states(envs)
    }

    fn take_recordings(&mut self) -> Vec<Recording> {
        self.inner.take_recordings()
    }

    fn reward_terms(&self) -> &[&'static str] {
        &self.terms
    }

    fn step_dt(&self) -> f64 {
        self.inner.step_dt()
    }

    fn inner_steps(&self) -> u64 {
        self.inner.inner_steps()
    }

    fn appended_obs_size(&self) -> usize {
        self.inner.appended_obs_size() + self.task.obs_size()
    }

    /// Every env starts over, the task's draws too: the same seed gives the same goals and
    /// commands however often the env was reset before (so every way of solving a task is
    /// measured on the same ones).
    fn reset(&mut self) -> &StepBuffers {
        let first = self.inner.reset().clone();
        self.rngs = task_rngs(self.seed, self.num_envs());
        self.begin_all(&first);
        &self.buffers
    }

    fn step(&mut self, actions: &[f32]) -> Result<&StepBuffers, EnvError> {
        let step = self.inner.step(actions)?.clone();
        self.copy_inner(&step);
        let (n_inner, n_task) = (self.inner.reward_terms().len(), self.task.obs_size());
        let n_terms = self.terms.len();
        let (d_inner, d) = (self.inner.policy_obs_size(), self.policy_obs_size());
        for i in 0..self.inner.num_envs() {
            let after = self.final_pose(&step, i);
            let row = &mut self.buffers.reward_terms[i * n_terms..(i + 1) * n_terms];
            row[..n_inner].copy_from_slice(&step.reward_terms[i * n_inner..(i + 1) * n_inner]);
            if step.diverged[i] {
                row[n_inner..].fill(0.0);
            } else {
                let before = self.poses[i];
                self.task.step(
                    &mut self.states[i],
                    &before,
                    &after,
                    &mut self.rngs[i],
                    &mut row[n_inner..],
                );
            }
            if step.done(i) {
                // The episode's last observation, as the task saw it end; then a new episode.
                let final_row = i * d + d_inner..(i + 1) * d;
                self.task
                    .observe(&self.states[i], &after, &mut self.buffers.final_obs_policy[final_row]);
                self.poses[i] = self.pose_now(&step, i);
                self.states[i] = self.task.begin(&self.poses[i], &mut self.rngs[i]);
                self.write_task_obs(i, false);
            } else {
                self.poses[i] = after;
                self.write_task_obs(i, true);
            }
        }
        debug_assert_eq!(n_task, d - d_inner);
        Ok(&self.buffers)
    }

    fn divergence_resets(&self) -> u64 {
        self.inner.divergence_resets()
    }

    fn snapshot(&self) -> Vec<u8> {
        bincode::serialize(&(self.inner.snapshot(), &self.states, &self.rngs)).expect("task state serializes")
    }

    fn restore(&mut self, snapshot: &[u8]) -> Result<&StepBuffers, EnvError> {
        let (inner, states, rngs): (Vec<u8>, Vec<T::State>, Vec<ChaCha8Rng>) =
            bincode::deserialize(snapshot).map_err(|e| EnvError::Snapshot(format!("unreadable task snapshot: {e}")))?;
        if states.len() != self.num_envs() || rngs.len() != self.num_envs() {
            return Err(EnvError::Snapshot(format!(
                "the snapshot holds the task state of {} envs (and {} random streams), this env has {}",
                states.len(),
                rngs.len(),
                self.num_envs()
            )));
        }
        let restored = self.inner.restore(&inner)?.clone();
        (self.states, self.rngs) = (states, rngs);
        self.copy_inner(&restored);
        for i in 0..self.num_envs() {
            self.poses[i] = self.pose_now(&restored, i);
            self.write_task_obs(i, true);
        }
        Ok(&self.buffers)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::{PointMassConfig, PointMassVecEnv};
    use crate::tasks::{GoalTask, GoalTaskConfig};

    fn env() -> TaskVecEnv<PointMassVecEnv, GoalTask> {
        let config = PointMassConfig {
            num_envs: 3,
            episode_steps: 5,
            ..Default::default()
        };
        let inner = PointMassVecEnv::new(&config, 2).unwrap();
        TaskVecEnv::new(inner, GoalTask::new(&GoalTaskConfig::default()), 9).unwrap()
    }

    #[test]
    fn the_goal_follows_the_body_and_a_new_episode_draws_a_new_one() {
        let mut env = env();
        assert_eq!((env.policy_obs_size(), env.reward_terms().len()), (6, 4));
        let offset = |obs: &[f32], i: usize| [obs[6 * i + 4], obs[6 * i + 5]];
        let once = env.reset().obs_policy.clone();
        let first = env.reset().obs_policy.clone();
        for i in 0..3 {
            assert_eq!(offset(&once, i), offset(&first, i), "a reset starts the draws over");
        }
        let goal = env.states()[0].goal;
        let push = [1.0, 0.0, 0.0, 1.0, -1.0, 0.0];
        let (mut progress, mut last_told) = (0.0, [0.0; 2]);
        for t in 1..=5 {
            let step = env.step(&push).unwrap().clone();
            progress += step.reward_terms[0];
            let (p, g) = ([step.final_obs_policy[0], step.final_obs_policy[1]], goal);
            let told = [step.final_obs_policy[4], step.final_obs_policy[5]];
            last_told = told;
            assert!((told[0] - (g[0] as f32 - p[0])).abs() < 1e-5 && (told[1] - (g[1] as f32 - p[1])).abs() < 1e-5);
            if t < 5 {
                assert_eq!(offset(&step.obs_policy, 0), told, "no episode end: the same row");
            } else {
                assert!(step.truncated[0]);
                assert_ne!(env.states()[0].goal, goal, "a new episode, a new goal");
            }
        }
        let start = offset(&first, 0);
        let gained = start[0].hypot(start[1]) - last_told[0].hypot(last_told[1]);
        assert!(
            (progress - gained).abs() < 1e-4,
            "progress telescopes: {progress} vs {gained}"
        );
    }

    #[test]
    fn a_restored_snapshot_continues_exactly() {
        let mut env = env();
        let push = [1.0, 0.5, -0.3, 1.0, -1.0, 0.0];
        for _ in 0..3 {
            env.step(&push).unwrap();
        }
        let snapshot = env.snapshot();
        let ahead: Vec<StepBuffers> = (0..4).map(|_| env.step(&push).unwrap().clone()).collect();
        let mut other = self::env();
        other.restore(&snapshot).unwrap();
        for expected in &ahead {
            let step = other.step(&push).unwrap();
            assert_eq!(step.obs_policy, expected.obs_policy);
            assert_eq!(step.reward_terms, expected.reward_terms);
        }
        let short = bincode::serialize(&(
            env.inner().snapshot(),
            Vec::<crate::tasks::GoalState>::new(),
            Vec::<ChaCha8Rng>::new(),
        ))
        .unwrap();
        assert!(other.restore(&short).err().unwrap().to_string().contains("0 envs"));
    }
}
