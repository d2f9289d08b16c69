//! What a consumer of skills needs of a skill policy: its skills (a choice among N_k, or a
//! vector z), their codes, and its action on an observation under a code. A trained run's
//! frozen policy is one; hand-made skills (a test's, a scripted controller's) are another.

use super::policy::TrainedPolicy;
use crate::algo::SkillPrior;
use crate::envs::ActionSpace;

pub trait SkillPolicy: Send {
    /// The size of the observation it acts on (the first values of each row of o^p).
    fn obs_dims(&self) -> usize;
    /// Its skills: `Discrete(N_k)`, or `Continuous(d)` for a skill vector z of d values.
    fn skill_space(&self) -> ActionSpace;
    /// The code of a skill chosen as `choice` (one value for a discrete skill, its index; d
    /// values for a continuous one): one_hot(k), or z as the policy was trained on it.
    fn code_of(&self, choice: &[f32]) -> Vec<f32>;
    /// Its actions for each row of `obs` (N × `obs_dims`) under each row of `codes`.
    fn act_with_codes(&self, obs: &[f32], codes: &[f32]) -> Vec<f32>;
}

impl SkillPolicy for TrainedPolicy {
    fn obs_dims(&self) -> usize {
        self.input.obs_dims()
    }

    fn skill_space(&self) -> ActionSpace {
        match self.config.skills.prior {
            SkillPrior::Discrete => ActionSpace::Discrete(self.skills()),
            SkillPrior::UnitSphere | SkillPrior::Gaussian => ActionSpace::Continuous(self.input.skill_width),
        }
    }

    /// One-hot of the index rounded to the nearest skill; z as given, projected onto the unit
    /// sphere for a `unit_sphere` prior (the only codes the policy saw).
    fn code_of(&self, choice: &[f32]) -> Vec<f32> {
        match self.config.skills.prior {
            SkillPrior::Discrete => self.code(discrete_choice(choice[0], self.skills())),
            SkillPrior::Gaussian => choice.to_vec(),
            SkillPrior::UnitSphere => {
                let norm = choice.iter().map(|x| x * x).sum::<f32>().sqrt();
                if norm.is_finite() && norm > 1e-6 {
                    choice.iter().map(|x| x / norm).collect()
                } else {
                    self.code(0)
                }
            }
        }
    }

    fn act_with_codes(&self, obs: &[f32], codes: &[f32]) -> Vec<f32> {
        TrainedPolicy::act_with_codes(self, obs, codes)
    }
}

/// The skill index a value names: rounded to the nearest of 0 … n − 1 (0 for a non-finite value).
pub fn discrete_choice(value: f32, n: usize) -> usize {
    if value.is_finite() {
        value.round().clamp(0.0, n.saturating_sub(1) as f32) as usize
    } else {
        0
    }
}
