//! Rollout storage and generalized advantage estimation.

use crate::envs::{ActionSpace, StepBuffers};

/// One iteration's experience, T steps × N envs, flat and row-major (step-major: row t·N + i).
#[derive(Debug, Clone, Default)]
pub struct Rollout {
    pub steps: usize,
    pub envs: usize,
    pub d_input: usize,
    pub d_action: usize,
    /// The width of the policy's output per sample: the Gaussian's mean (= d_action), or the
    /// logits of a discrete choice (whose action is one index).
    pub d_output: usize,
    pub d_motion: usize,
    /// [normalize(o^p), one_hot(k)] the policy saw: T·N × d_input.
    pub inputs: Vec<f32>,
    pub actions: Vec<f32>,
    /// The policy's output at collection time, its mean or logits (for the KL of the adaptive
    /// learning rate): T·N × d_output.
    pub means: Vec<f32>,
    /// The policy's std at collection time (state-independent): d_action.
    pub std: Vec<f32>,
    pub log_probs: Vec<f32>,
    /// The critic's heads: 1, or one per reward factor of a balanced objective.
    pub heads: usize,
    /// V(x) of every head at collection time: T·N × heads.
    pub values: Vec<f32>,
    /// o^m before each step, raw: T·N × d_motion.
    pub motion_before: Vec<f32>,
    /// o^m that each action led to, raw (what the discriminators score): T·N × d_motion.
    pub motion: Vec<f32>,
    /// The planar position (privileged, world frame) before each step: T·N × 2.
    pub planar_before: Vec<f32>,
    /// The planar position each action led to, before any reset: T·N × 2.
    pub planar: Vec<f32>,
    /// Each transition's discrete skill k (0 for continuous skills).
    pub skills: Vec<usize>,
    /// Each transition's skill code (one_hot(k), or z): T·N × `skill_width`.
    pub skill_codes: Vec<f32>,
    pub skill_width: usize,
    /// ω^R r^R per step (already weighted).
    pub regularization: Vec<f32>,
    /// Each weighted regularization term per step: T·N × n_terms (for the log).
    pub terms: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    /// The skill was redrawn after this step while the episode went on (`resample_every`):
    /// for GAE the old skill's trajectory ends here, bootstrapped like a time-out.
    pub switched: Vec<bool>,
    /// The env diverged and was reset: no skill reward for this step.
    pub diverged: Vec<bool>,
    /// V(final o^p) (with the skill in effect) of steps that hit the time limit or switched
    /// skill; 0 elsewhere: T·N × heads.
    pub bootstrap: Vec<f32>,
    /// V(s_T) of the observation after the last step: N × heads.
    pub last_values: Vec<f32>,
    /// r^S (Eq. 6), filled after the rollout.
    pub skill_rewards: Vec<f32>,
    /// r = ω^S r^S + ω^R r^R (Eq. 3).
    pub rewards: Vec<f32>,
    /// With several heads, each head's reward (its factor of ω^S r^S, then ω^R r^R with the
    /// fall penalty): T·N × heads. Empty with one head, whose reward is `rewards`.
    pub head_rewards: Vec<f32>,
    /// The advantages the policy learns from (with several heads: their weighted sum).
    pub advantages: Vec<f32>,
    /// Each head's return, the critic's targets: T·N × heads.
    pub returns: Vec<f32>,
}

/// A rollout's transitions as an objective sees them, step-major (row t·N + i).
pub struct Transitions<'a> {
    /// o^m_t, before each step: T·N × d_motion.
    pub before: &'a [f32],
    /// o^m_{t+1}, the observation each action led to (a reset's is the episode's last): T·N × d_motion.
    pub after: &'a [f32],
    pub d_motion: usize,
    /// The planar position (x, y, world frame) before and after each step: T·N × 2 each.
    /// Privileged: the policy never sees it.
    pub planar_before: &'a [f32],
    pub planar_after: &'a [f32],
    /// The discrete skill k each transition was collected under (0 for continuous skills).
    pub skills: &'a [usize],
    /// Its skill's code: one_hot(k), or the continuous z (T·N × `code_width`).
    pub codes: &'a [f32],
    pub code_width: usize,
}

impl Rollout {
    /// `d_input` = |o^p| + `skill_width`.
    pub fn new(
        steps: usize,
        envs: usize,
        (d_input, skill_width): (usize, usize),
        (d_action, d_output): (usize, usize),
        d_motion: usize,
        n_terms: usize,
    ) -> Self {
        let n = steps * envs;
        Self {
            steps,
            envs,
            d_input,
            d_action,
            d_output,
            d_motion,
            inputs: vec![0.0; n * d_input],
            actions: vec![0.0; n * d_action],
            means: vec![0.0; n * d_output],
            std: vec![1.0; d_action],
            log_probs: vec![0.0; n],
            heads: 1,
            values: vec![0.0; n],
            motion_before: vec![0.0; n * d_motion],
            motion: vec![0.0; n * d_motion],
            planar_before: vec![0.0; n * 2],
            planar: vec![0.0; n * 2],
            skills: vec![0; n],
            skill_codes: vec![0.0; n * skill_width],
            skill_width,
            regularization: vec![0.0; n],
            terms: vec![0.0; n * n_terms],
            terminated: vec![false; n],
            truncated: vec![false; n],
            switched: vec![false; n],
            diverged: vec![false; n],
            bootstrap: vec![0.0; n],
            last_values: vec![0.0; envs],
            skill_rewards: vec![0.0; n],
            rewards: vec![0.0; n],
            head_rewards: Vec::new(),
            advantages: vec![0.0; n],
            returns: vec![0.0; n],
        }
    }

    /// The same storage with a critic of `heads` outputs.
    pub fn with_value_heads(mut self, heads: usize) -> Self {
        let n = self.len();
        self.heads = heads;
        self.values = vec![0.0; n * heads];
        self.bootstrap = vec![0.0; n * heads];
        self.last_values = vec![0.0; self.envs * heads];
        self.returns = vec![0.0; n * heads];
        self.head_rewards = if heads > 1 { vec![0.0; n * heads] } else { Vec::new() };
        self
    }

    /// A rollout of smooth made-up values, its actions classes in a discrete space, with a critic
    /// of `heads` outputs: what PPO's update reads does not change its cost (the bench times it),
    /// and gradients computed two ways can be compared on it (tests).
    pub fn made_up(
        steps: usize,
        envs: usize,
        (d_input, skill_width): (usize, usize),
        space: ActionSpace,
        heads: usize,
    ) -> Self {
        let (d_action, d_output) = match space {
            ActionSpace::Continuous(n) => (n, n),
            ActionSpace::Discrete(n) => (1, n),
        };
        let mut r = Self::new(steps, envs, (d_input, skill_width), (d_action, d_output), 1, 1).with_value_heads(heads);
        let wave = |n: usize, phase: f32, scale: f32| (0..n).map(|i| scale * (i as f32 * 0.71 + phase).sin()).collect();
        r.inputs = wave(r.inputs.len(), 0.3, 1.0);
        r.actions = match space {
            ActionSpace::Continuous(_) => wave(r.actions.len(), 1.1, 0.8),
            ActionSpace::Discrete(n) => (0..r.actions.len()).map(|i| (i % n) as f32).collect(),
        };
        r.means = wave(r.means.len(), 2.0, 0.5);
        r.log_probs = wave(r.log_probs.len(), 0.5, 1.5);
        r.values = wave(r.values.len(), 0.9, 1.0);
        r.advantages = wave(r.advantages.len(), 1.7, 1.0);
        r.returns = wave(r.returns.len(), 2.3, 2.0);
        r.std = vec![0.9; d_action];
        r
    }

    /// Every env's skill during step `t`: its index k and its code (envs × `skill_width`).
    pub fn record_skills(&mut self, t: usize, current: &[usize], codes: &[f32]) {
        let (n, w) = (self.envs, self.skill_width);
        self.skills[t * n..(t + 1) * n].copy_from_slice(current);
        self.skill_codes[t * n * w..(t + 1) * n * w].copy_from_slice(codes);
    }

    /// Every env's o^m and planar position before step `t`.
    pub fn record_motion_before(&mut self, t: usize, motion: &[f32], planar: &[f32]) {
        let (n, d_m) = (self.envs, self.d_motion);
        self.motion_before[t * n * d_m..(t + 1) * n * d_m].copy_from_slice(motion);
        self.planar_before[t * n * 2..(t + 1) * n * 2].copy_from_slice(planar);
    }

    /// The env's answer to step `t`: o^m reached, how each episode ended, and each reward term
    /// weighted by `term_weights` (ω^R · w_j) with their sum ω^R r^R.
    pub fn record_env_step(&mut self, t: usize, step: &StepBuffers, term_weights: &[f64]) {
        let (n, d_m, n_terms) = (self.envs, self.d_motion, term_weights.len());
        let rows = t * n..(t + 1) * n;
        self.motion[rows.start * d_m..rows.end * d_m].copy_from_slice(&step.final_obs_motion);
        self.planar[rows.start * 2..rows.end * 2].copy_from_slice(&step.final_planar_position);
        self.terminated[rows.clone()].copy_from_slice(&step.terminated);
        self.truncated[rows.clone()].copy_from_slice(&step.truncated);
        self.diverged[rows.clone()].copy_from_slice(&step.diverged);
        for (i, row) in rows.enumerate() {
            let raw = &step.reward_terms[i * n_terms..(i + 1) * n_terms];
            let weighted = &mut self.terms[row * n_terms..(row + 1) * n_terms];
            for ((w, &x), weight) in weighted.iter_mut().zip(raw).zip(term_weights) {
                *w = (x as f64 * weight) as f32;
            }
            self.regularization[row] = weighted.iter().sum();
        }
    }

    pub fn len(&self) -> usize {
        self.steps * self.envs
    }

    /// The rollout's transitions as a skill objective sees them.
    pub fn transitions(&self) -> Transitions<'_> {
        Transitions {
            before: &self.motion_before,
            after: &self.motion,
            d_motion: self.d_motion,
            planar_before: &self.planar_before,
            planar_after: &self.planar,
            skills: &self.skills,
            codes: &self.skill_codes,
            code_width: self.skill_width,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Where a trajectory ends without a failure: time-outs and skill switches.
    fn cuts(&self) -> Vec<bool> {
        self.truncated
            .iter()
            .zip(&self.switched)
            .map(|(t, s)| *t || *s)
            .collect()
    }

    /// Fills `advantages` and `returns` from `rewards` and the values (one head).
    pub fn compute_gae(&mut self, gamma: f64, lambda: f64) {
        let cut = self.cuts();
        let (advantages, returns) = gae(
            &GaeInputs {
                steps: self.steps,
                envs: self.envs,
                rewards: &self.rewards,
                values: &self.values,
                terminated: &self.terminated,
                truncated: &cut,
                bootstrap: &self.bootstrap,
                last_values: &self.last_values,
            },
            gamma,
            lambda,
        );
        self.advantages = advantages;
        self.returns = returns;
    }

    /// GAE of every head on its own rewards and values: each head's advantages (heads lists of
    /// T·N), and its returns into `returns`.
    pub fn compute_head_gae(&mut self, gamma: f64, lambda: f64) -> Vec<Vec<f32>> {
        let (h, cut) = (self.heads, self.cuts());
        let column = |data: &[f32], head: usize| data.iter().skip(head).step_by(h).copied().collect::<Vec<f32>>();
        let mut advantages = Vec::with_capacity(h);
        for head in 0..h {
            let (a, returns) = gae(
                &GaeInputs {
                    steps: self.steps,
                    envs: self.envs,
                    rewards: &column(&self.head_rewards, head),
                    values: &column(&self.values, head),
                    terminated: &self.terminated,
                    truncated: &cut,
                    bootstrap: &column(&self.bootstrap, head),
                    last_values: &column(&self.last_values, head),
                },
                gamma,
                lambda,
            );
            for (k, r) in returns.into_iter().enumerate() {
                self.returns[k * h + head] = r;
            }
            advantages.push(a);
        }
        advantages
    }
}

/// What GAE reads, step-major (row t·N + i).
pub struct GaeInputs<'a> {
    pub steps: usize,
    pub envs: usize,
    pub rewards: &'a [f32],
    pub values: &'a [f32],
    pub terminated: &'a [bool],
    pub truncated: &'a [bool],
    pub bootstrap: &'a [f32],
    pub last_values: &'a [f32],
}

/// GAE(γ, λ): δ_t = r_t + γ V_next − V(s_t), A_t = δ_t + γλ (1 − done_t) A_{t+1}, R_t = A_t + V(s_t),
/// where V_next is V(s_{t+1}) within an episode, V(final observation) after a time-out
/// (bootstrapping through truncation) and 0 after a fall (never through termination).
pub fn gae(x: &GaeInputs, gamma: f64, lambda: f64) -> (Vec<f32>, Vec<f32>) {
    let n = x.envs;
    let mut advantages = vec![0.0f32; x.steps * n];
    let mut returns = vec![0.0f32; x.steps * n];
    for i in 0..n {
        let mut next_advantage = 0.0f64;
        for t in (0..x.steps).rev() {
            let k = t * n + i;
            let next_value = if x.terminated[k] {
                0.0
            } else if x.truncated[k] {
                x.bootstrap[k] as f64
            } else if t + 1 < x.steps {
                x.values[k + n] as f64
            } else {
                x.last_values[i] as f64
            };
            let done = x.terminated[k] || x.truncated[k];
            let delta = x.rewards[k] as f64 + gamma * next_value - x.values[k] as f64;
            let advantage = delta + if done { 0.0 } else { gamma * lambda * next_advantage };
            advantages[k] = advantage as f32;
            returns[k] = (advantage + x.values[k] as f64) as f32;
            next_advantage = advantage;
        }
    }
    (advantages, returns)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gae_matches_a_hand_computation_with_a_truncation_and_a_termination() {
        // One env, 4 steps: a time-out after step 1 (bootstrap 10), a fall after step 3.
        let (gamma, lambda) = (0.9, 0.5);
        let rewards = [1.0, 2.0, 3.0, 4.0];
        let values = [0.5, 1.0, 1.5, 2.0];
        let terminated = [false, false, false, true];
        let truncated = [false, true, false, false];
        let bootstrap = [0.0, 10.0, 0.0, 0.0];
        let (adv, ret) = gae(
            &GaeInputs {
                steps: 4,
                envs: 1,
                rewards: &rewards,
                values: &values,
                terminated: &terminated,
                truncated: &truncated,
                bootstrap: &bootstrap,
                last_values: &[100.0],
            },
            gamma,
            lambda,
        );
        // t=3: fall → δ = 4 − 2 = 2, A = 2.
        // t=2: δ = 3 + 0.9·2 − 1.5 = 3.3, A = 3.3 + 0.45·2 = 4.2.
        // t=1: time-out → δ = 2 + 0.9·10 − 1 = 10, A = 10 (no carry across the episode end).
        // t=0: δ = 1 + 0.9·1 − 0.5 = 1.4, A = 1.4 + 0.45·10 = 5.9.
        let expected = [5.9, 10.0, 4.2, 2.0];
        for t in 0..4 {
            assert!(
                (adv[t] - expected[t]).abs() < 1e-5,
                "A_{t} = {} (want {})",
                adv[t],
                expected[t]
            );
            assert!((ret[t] - (expected[t] + values[t])).abs() < 1e-5);
        }
    }

    #[test]
    fn a_skill_switch_cuts_the_trajectory_like_a_time_out() {
        let mut r = Rollout::new(2, 1, (1, 1), (1, 1), 1, 0);
        r.rewards = vec![1.0, 1.0];
        r.values = vec![0.0, 0.0];
        r.switched = vec![true, false];
        r.bootstrap = vec![4.0, 0.0];
        r.last_values = vec![8.0];
        r.compute_gae(0.5, 1.0);
        // t=1: δ = 1 + 0.5·8 = 5; t=0: the old skill's trajectory ends, δ = 1 + 0.5·4 = 3, no carry.
        assert_eq!(r.advantages, vec![3.0, 5.0]);
    }

    #[test]
    fn gae_bootstraps_the_last_step_with_the_last_value() {
        let (adv, _) = gae(
            &GaeInputs {
                steps: 1,
                envs: 2,
                rewards: &[1.0, 1.0],
                values: &[0.0, 0.0],
                terminated: &[false, false],
                truncated: &[false, false],
                bootstrap: &[0.0, 0.0],
                last_values: &[2.0, -2.0],
            },
            0.5,
            0.9,
        );
        assert_eq!(adv, vec![2.0, 0.0]);
    }
}
