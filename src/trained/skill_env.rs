//! A frozen skill policy wrapped as a `VecEnv` whose action is a skill: each step holds the skill
//! for `hold` steps of the skill policy on the inner env, so that a high-level policy (a task's)
//! picks skills instead of joint targets.
//!
//! The action of one env is the skill: for discrete skills one value, the index k (rounded to
//! the nearest skill in 0 … N_k − 1); for continuous skills the vector z. The skill policy reads
//! the first values of each row of o^p, its own observation: a task wrapped inside appends its
//! observation (the command, the goal) after them, for the high-level policy. A step counts as
//! `hold` env steps of the inner env (`inner_steps`). The step's reward terms
//! are the inner env's summed over the held steps, up to the end of an episode; an episode that
//! ends during the hold ends the step there (its final observation is the inner env's), and the
//! inner env, which resets itself, goes on under the same skill for the rest of the hold.

use super::policy::TrainedPolicy;
use super::skill_policy::SkillPolicy;
use crate::envs::{ActionSpace, EnvError, ObsLayout, Recording, StepBuffers, VecEnv};

pub struct SkillVecEnv<E: VecEnv, P: SkillPolicy = TrainedPolicy> {
    inner: E,
    policy: P,
    hold: usize,
    buffers: StepBuffers,
    /// Each env's current skill code (envs × the code's width).
    codes: Vec<f32>,
    /// The inner env's current observations.
    inner_obs: Vec<f32>,
    /// The skill policy's part of them (the first `obs_dims` values of each row).
    skill_obs: Vec<f32>,
    inner_motion: Vec<f32>,
    /// The envs whose episode has ended within the current hold.
    ended: Vec<bool>,
}

impl<E: VecEnv, P: SkillPolicy> SkillVecEnv<E, P> {
    /// `inner` driven by `policy`, each skill held for `hold` (≥ 1) of its steps.
    pub fn new(mut inner: E, policy: P, hold: usize) -> Result<Self, EnvError> {
        let shape = EnvError::SkillWrap;
        if hold == 0 {
            return Err(shape("the hold must be at least one step".into()));
        }
        let own = inner.policy_obs_size() - inner.appended_obs_size().min(inner.policy_obs_size());
        if own != policy.obs_dims() {
            return Err(shape(format!(
                "the skill policy takes {} observation values, the env gives {own}{}",
                policy.obs_dims(),
                match inner.appended_obs_size() {
                    0 => String::new(),
                    task => format!(" (and its task {task} more)"),
                }
            )));
        }
        let n = inner.num_envs();
        let first = inner.reset();
        let (inner_obs, inner_motion) = (first.obs_policy.clone(), first.obs_motion.clone());
        let mut buffers = first.clone();
        buffers.reward_terms.fill(0.0);
        let first_skill = vec![0.0; policy.skill_space().policy_outputs()];
        let codes = (0..n).flat_map(|_| policy.code_of(&first_skill)).collect();
        Ok(Self {
            buffers,
            codes,
            skill_obs: vec![0.0; n * policy.obs_dims()],
            inner_obs,
            inner_motion,
            ended: vec![false; n],
            inner,
            policy,
            hold,
        })
    }

    pub fn inner(&self) -> &E {
        &self.inner
    }

    pub fn policy(&self) -> &P {
        &self.policy
    }

    pub fn hold(&self) -> usize {
        self.hold
    }

    /// Each env's skill code from its action: one_hot(round(k)) or z.
    fn set_codes(&mut self, actions: &[f32]) {
        let n = self.num_envs();
        let (a, w) = (self.action_size(), self.codes.len() / n);
        for (code, choice) in self.codes.chunks_mut(w).zip(actions.chunks(a)) {
            code.copy_from_slice(&self.policy.code_of(choice));
        }
    }

    /// The skill policy's observation: the first `obs_dims` values of each row of the inner o^p.
    fn update_skill_obs(&mut self) {
        let (d, inner) = (self.policy.obs_dims(), self.inner.policy_obs_size());
        for (mine, row) in self.skill_obs.chunks_mut(d).zip(self.inner_obs.chunks(inner)) {
            mine.copy_from_slice(&row[..d]);
        }
    }
}

impl<E: VecEnv, P: SkillPolicy> VecEnv for SkillVecEnv<E, P> {
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }

    fn motion_layout(&self) -> &ObsLayout {
        self.inner.motion_layout()
    }

    fn policy_obs_size(&self) -> usize {
        self.inner.policy_obs_size()
    }

    /// One value (the skill index) for discrete skills, the dimension of z for continuous ones.
    fn action_size(&self) -> usize {
        match self.policy.skill_space() {
            ActionSpace::Discrete(_) => 1,
            ActionSpace::Continuous(d) => d,
        }
    }

    /// A choice among the N_k skills, or the vector z.
    fn action_space(&self) -> ActionSpace {
        self.policy.skill_space()
    }

    fn inner_steps(&self) -> u64 {
        self.hold as u64 * self.inner.inner_steps()
    }

    fn record_states(&mut self, envs: usize) -> Result<(), EnvError> {
        self.inner.record_states(envs)
    }

    fn take_recordings(&mut self) -> Vec<Recording> {
        self.inner.take_recordings()
    }

    fn reward_terms(&self) -> &[&'static str] {
        self.inner.reward_terms()
    }

    fn step_dt(&self) -> f64 {
        self.inner.step_dt() * self.hold as f64
    }

    fn reset(&mut self) -> &StepBuffers {
        let first = self.inner.reset();
        self.inner_obs.copy_from_slice(&first.obs_policy);
        self.inner_motion.copy_from_slice(&first.obs_motion);
        self.buffers.clone_from(first);
        self.buffers.reward_terms.fill(0.0);
        &self.buffers
    }

    fn step(&mut self, actions: &[f32]) -> Result<&StepBuffers, EnvError> {
        self.check_actions(actions)?;
        self.set_codes(actions);
        let (n, n_terms) = (self.num_envs(), self.inner.reward_terms().len());
        let (d_p, d_m) = (self.inner.policy_obs_size(), self.inner.motion_obs_size());
        let b = &mut self.buffers;
        b.reward_terms.fill(0.0);
        for flags in [&mut b.terminated, &mut b.truncated, &mut b.diverged] {
            flags.fill(false);
        }
        self.ended.fill(false);
        for _ in 0..self.hold {
            self.update_skill_obs();
            let low = self.policy.act_with_codes(&self.skill_obs, &self.codes);
            let step = self.inner.step(&low)?;
            let b = &mut self.buffers;
            for i in 0..n {
                if self.ended[i] {
                    continue;
                }
                let terms = &step.reward_terms[i * n_terms..(i + 1) * n_terms];
                for (sum, x) in b.reward_terms[i * n_terms..(i + 1) * n_terms].iter_mut().zip(terms) {
                    *sum += x;
                }
                if step.done(i) {
                    self.ended[i] = true;
                    (b.terminated[i], b.truncated[i], b.diverged[i]) =
                        (step.terminated[i], step.truncated[i], step.diverged[i]);
                    b.final_obs_policy[i * d_p..(i + 1) * d_p]
                        .copy_from_slice(&step.final_obs_policy[i * d_p..(i + 1) * d_p]);
                    b.final_obs_motion[i * d_m..(i + 1) * d_m]
                        .copy_from_slice(&step.final_obs_motion[i * d_m..(i + 1) * d_m]);
                    b.final_planar_position[2 * i..2 * i + 2]
                        .copy_from_slice(&step.final_planar_position[2 * i..2 * i + 2]);
                    b.final_heading[i] = step.final_heading[i];
                }
            }
            self.inner_obs.copy_from_slice(&step.obs_policy);
            self.inner_motion.copy_from_slice(&step.obs_motion);
            b.planar_position.copy_from_slice(&step.planar_position);
            b.heading.copy_from_slice(&step.heading);
        }
        let b = &mut self.buffers;
        b.obs_policy.copy_from_slice(&self.inner_obs);
        b.obs_motion.copy_from_slice(&self.inner_motion);
        for i in (0..n).filter(|&i| !self.ended[i]) {
            b.final_obs_policy[i * d_p..(i + 1) * d_p].copy_from_slice(&self.inner_obs[i * d_p..(i + 1) * d_p]);
            b.final_obs_motion[i * d_m..(i + 1) * d_m].copy_from_slice(&self.inner_motion[i * d_m..(i + 1) * d_m]);
            b.final_planar_position[2 * i..2 * i + 2].copy_from_slice(&b.planar_position[2 * i..2 * i + 2]);
            b.final_heading[i] = b.heading[i];
        }
        Ok(&self.buffers)
    }

    fn divergence_resets(&self) -> u64 {
        self.inner.divergence_resets()
    }

    /// The inner env's state and the observation the skill policy acts on next: an inner
    /// env restores its o^p without sensor noise, and the frozen policy has no trainer to keep it.
    fn snapshot(&self) -> Vec<u8> {
        bincode::serialize(&(self.inner.snapshot(), &self.inner_obs)).expect("skill env state serializes")
    }

    fn restore(&mut self, snapshot: &[u8]) -> Result<&StepBuffers, EnvError> {
        let (inner, obs): (Vec<u8>, Vec<f32>) = bincode::deserialize(snapshot)
            .map_err(|e| EnvError::Snapshot(format!("unreadable skill env snapshot: {e}")))?;
        if obs.len() != self.inner_obs.len() {
            return Err(EnvError::Snapshot(format!(
                "the snapshot holds {} observation values, this skill env's inner env has {}",
                obs.len(),
                self.inner_obs.len()
            )));
        }
        let restored = self.inner.restore(&inner)?;
        self.inner_motion.copy_from_slice(&restored.obs_motion);
        self.buffers.clone_from(restored);
        self.buffers.obs_policy.copy_from_slice(&obs);
        self.inner_obs = obs;
        Ok(&self.buffers)
    }
}
