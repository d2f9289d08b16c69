//! The skill prior p(k) and the reward mix of Eq. 3.

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::config::SkillsConfig;
use super::episodes::EpisodeTracker;
use super::storage::Rollout;

/// The current skill of every env: k ~ uniform{0 … N_k − 1} at each episode start
/// (and every `resample_every` steps when that is on).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skills {
    pub current: Vec<usize>,
    steps_held: Vec<usize>,
    count: usize,
    resample_every: usize,
}

impl Skills {
    pub fn new(envs: usize, count: usize, resample_every: usize, rng: &mut impl Rng) -> Self {
        let current = (0..envs).map(|_| rng.random_range(0..count)).collect();
        Self {
            current,
            steps_held: vec![0; envs],
            count,
            resample_every,
        }
    }

    pub fn count(&self) -> usize {
        self.count
    }

    /// Whether env `i`'s skill will be redrawn by the next `advance` although its episode goes on.
    pub fn due(&self, i: usize) -> bool {
        self.resample_every > 0 && self.steps_held[i] + 1 >= self.resample_every
    }

    /// Takes the resampling period of the current config (a resumed run keeps its skills).
    pub fn set_resample_every(&mut self, steps: usize) {
        self.resample_every = steps;
    }

    /// After a step: a fresh skill for every env whose episode ended or whose skill is due.
    pub fn advance(&mut self, done: impl Fn(usize) -> bool, rng: &mut impl Rng) {
        for i in 0..self.current.len() {
            let due = self.due(i);
            self.steps_held[i] += 1;
            if done(i) || due {
                self.current[i] = rng.random_range(0..self.count);
                self.steps_held[i] = 0;
            }
        }
    }
}

/// Paper Eq. 3, r = ω^S r^S + ω^R r^R, with `[skills]`' reading of its scale and the
/// remedies for termination bias.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardMix {
    /// ω^S, times the policy dt when `scale_by_dt`.
    pub skill_weight: f64,
    pub clip_total_at_zero: bool,
    pub termination_penalty: f64,
}

impl RewardMix {
    pub fn new(config: &SkillsConfig, policy_dt: f64) -> Self {
        let scale = if config.scale_by_dt { policy_dt } else { 1.0 };
        Self {
            skill_weight: config.skill_weight * scale,
            clip_total_at_zero: config.clip_total_at_zero,
            termination_penalty: config.termination_penalty,
        }
    }

    /// Every step's reward r from the rollout's r^S (none for a step that diverged) and its
    /// weighted regularization, and each step's parts into the episode sums of `episodes`.
    pub fn apply(&self, r: &mut Rollout, episodes: &mut EpisodeTracker) {
        let n_terms = r.terms.len() / r.len().max(1);
        for k in 0..r.len() {
            if r.diverged[k] {
                r.skill_rewards[k] = 0.0;
            }
            let skill = self.skill_weight * r.skill_rewards[k] as f64;
            let fell = r.terminated[k] && !r.diverged[k];
            r.rewards[k] = self.total(skill, r.regularization[k] as f64, fell) as f32;
            let terms = r.terms[k * n_terms..(k + 1) * n_terms].iter().map(|&x| x as f64);
            let values = [r.rewards[k] as f64, skill].into_iter().chain(terms);
            episodes.add(k % r.envs, values, r.terminated[k] || r.truncated[k]);
        }
    }

    /// The reward of one step from its weighted skill reward ω^S r^S, its weighted
    /// regularization ω^R r^R, and whether it ended in a fall.
    pub fn total(&self, weighted_skill: f64, weighted_regularization: f64, fell: bool) -> f64 {
        let r = weighted_skill + weighted_regularization;
        let r = if self.clip_total_at_zero { r.max(0.0) } else { r };
        if fell {
            r + self.termination_penalty
        } else {
            r
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn reward_mix_scales_clips_and_penalizes_as_configured() {
        let mut config = SkillsConfig {
            skill_weight: 2.0,
            scale_by_dt: true,
            clip_total_at_zero: true,
            termination_penalty: -5.0,
            ..SkillsConfig::default()
        };
        let mix = RewardMix::new(&config, 0.02);
        assert!((mix.skill_weight - 0.04).abs() < 1e-15);
        // Penalties above the skill reward: clipped to 0; a fall adds the penalty after the clip.
        assert_eq!(mix.total(0.05, -0.2, false), 0.0);
        assert_eq!(mix.total(0.05, -0.2, true), -5.0);
        assert!((mix.total(0.3, -0.1, false) - 0.2).abs() < 1e-12);
        config.scale_by_dt = false;
        config.clip_total_at_zero = false;
        config.termination_penalty = 0.0;
        let mix = RewardMix::new(&config, 0.02);
        assert_eq!(mix.skill_weight, 2.0);
        assert!((mix.total(0.05, -0.2, true) + 0.15).abs() < 1e-12);
    }

    #[test]
    fn skills_are_redrawn_at_episode_starts_and_when_due() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut skills = Skills::new(64, 1000, 0, &mut rng);
        let before = skills.current.clone();
        skills.advance(|i| i < 32, &mut rng);
        let changed = (0..64).filter(|&i| skills.current[i] != before[i]).count();
        assert!(
            changed >= 30 && (32..64).all(|i| skills.current[i] == before[i]),
            "{changed}"
        );
        let mut periodic = Skills::new(8, 1000, 3, &mut rng);
        let first = periodic.current.clone();
        periodic.advance(|_| false, &mut rng);
        periodic.advance(|_| false, &mut rng);
        assert_eq!(periodic.current, first);
        periodic.advance(|_| false, &mut rng);
        assert_ne!(periodic.current, first);
    }
}
