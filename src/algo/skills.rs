//! The skill prior p(k) (or p(z)) and the reward mix of Eq. 3.

use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::config::{unit_vector, SkillPrior, SkillsConfig};
use super::episodes::EpisodeTracker;
use super::storage::Rollout;

/// The current skill of every env, drawn from the prior p at each episode start (and every
/// `resample_every` steps when that is on): k ~ uniform{0 … N_k − 1} given as one_hot(k), or a
/// continuous z (uniform on the unit sphere, or N(0, I)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skills {
    /// Each env's discrete skill k (0 for continuous skills).
    pub current: Vec<usize>,
    /// Each env's skill code, what the policy sees: envs × `width`.
    codes: Vec<f32>,
    width: usize,
    prior: SkillPrior,
    steps_held: Vec<usize>,
    count: usize,
    resample_every: usize,
}

impl Skills {
    pub fn new(envs: usize, config: &SkillsConfig, rng: &mut impl Rng) -> Self {
        let mut skills = Self {
            current: vec![0; envs],
            codes: vec![0.0; envs * config.code_width()],
            width: config.code_width(),
            prior: config.prior,
            steps_held: vec![0; envs],
            count: config.count,
            resample_every: config.resample_every,
        };
        (0..envs).for_each(|i| skills.draw(i, rng));
        skills
    }

    /// A fresh skill for env `i`.
    fn draw(&mut self, i: usize, rng: &mut impl Rng) {
        let code = &mut self.codes[i * self.width..(i + 1) * self.width];
        match self.prior {
            SkillPrior::Discrete => {
                let k = rng.random_range(0..self.count);
                self.current[i] = k;
                code.fill(0.0);
                code[k] = 1.0;
            }
            SkillPrior::UnitSphere => code.copy_from_slice(&unit_vector(self.width, rng)),
            SkillPrior::Gaussian => code.iter_mut().for_each(|z| *z = rng.sample(StandardNormal)),
        }
    }

    pub fn count(&self) -> usize {
        self.count
    }

    /// The width of a skill code: N_k or the dimension of z.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Env `i`'s skill code.
    pub fn code(&self, i: usize) -> &[f32] {
        &self.codes[i * self.width..(i + 1) * self.width]
    }

    /// Every env's skill code, envs × `width`.
    pub fn codes(&self) -> &[f32] {
        &self.codes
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
                self.draw(i, rng);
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

    /// Each critic head's reward of every step (`r.head_rewards`): ω^S times each factor of r^S
    /// (none for a step that diverged), then ω^R r^R with the fall penalty, unclipped.
    pub fn apply_heads(&self, r: &mut Rollout, factors: &[Vec<f32>]) {
        let h = r.heads;
        debug_assert_eq!(factors.len() + 1, h);
        for k in 0..r.len() {
            let row = &mut r.head_rewards[k * h..(k + 1) * h];
            for (x, factor) in row.iter_mut().zip(factors) {
                *x = if r.diverged[k] {
                    0.0
                } else {
                    (self.skill_weight * factor[k] as f64) as f32
                };
            }
            let fell = r.terminated[k] && !r.diverged[k];
            row[h - 1] = (r.regularization[k] as f64 + if fell { self.termination_penalty } else { 0.0 }) as f32;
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
        let config = |resample_every| SkillsConfig {
            count: 1000,
            resample_every,
            ..SkillsConfig::default()
        };
        let mut skills = Skills::new(64, &config(0), &mut rng);
        let before = skills.current.clone();
        skills.advance(|i| i < 32, &mut rng);
        let changed = (0..64).filter(|&i| skills.current[i] != before[i]).count();
        assert!(
            changed >= 30 && (32..64).all(|i| skills.current[i] == before[i]),
            "{changed}"
        );
        let mut periodic = Skills::new(8, &config(3), &mut rng);
        let first = periodic.current.clone();
        periodic.advance(|_| false, &mut rng);
        periodic.advance(|_| false, &mut rng);
        assert_eq!(periodic.current, first);
        periodic.advance(|_| false, &mut rng);
        assert_ne!(periodic.current, first);
    }

    #[test]
    fn discrete_skills_are_one_hot_and_continuous_ones_are_drawn_from_their_prior() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let discrete = Skills::new(
            5,
            &SkillsConfig {
                count: 4,
                ..SkillsConfig::default()
            },
            &mut rng,
        );
        for i in 0..5 {
            let code = discrete.code(i);
            assert_eq!(code.len(), 4);
            assert_eq!(code[discrete.current[i]], 1.0);
            assert_eq!(code.iter().sum::<f32>(), 1.0);
        }
        let sphere = SkillsConfig {
            prior: SkillPrior::UnitSphere,
            objective: super::super::config::ObjectiveKind::Diayn,
            dims: 3,
            ..SkillsConfig::default()
        };
        let skills = Skills::new(200, &sphere, &mut rng);
        assert_eq!(skills.width(), 3);
        for i in 0..200 {
            let norm: f32 = skills.code(i).iter().map(|z| z * z).sum::<f32>().sqrt();
            assert!((norm - 1.0).abs() < 1e-5, "|z| = {norm}");
        }
        // Uniform on the sphere: each coordinate's mean near 0 over 200 draws.
        for d in 0..3 {
            let mean = (0..200).map(|i| skills.code(i)[d]).sum::<f32>() / 200.0;
            assert!(mean.abs() < 0.15, "coordinate {d} mean {mean}");
        }
        // Evaluation codes of 2-D skills spread evenly on the circle.
        let circle = SkillsConfig {
            prior: SkillPrior::UnitSphere,
            dims: 2,
            count: 4,
            ..SkillsConfig::default()
        };
        assert!((circle.code(1)[1] - 1.0).abs() < 1e-6 && circle.code(1)[0].abs() < 1e-6);
        assert_eq!(
            SkillsConfig {
                count: 3,
                ..SkillsConfig::default()
            }
            .code(2),
            vec![0.0, 0.0, 1.0]
        );
    }
}
