//! Which algorithm and which skill objective a config names: the one place that knows every
//! implementation of `OnPolicyAlgorithm` and of `SkillObjective`.

use burn::prelude::*;

use super::algorithm::OnPolicyAlgorithm;
use super::balance::HeadBalance;
use super::config::{AlgorithmKind, ObjectiveKind};
use super::diayn::Diayn;
use super::factorized::Factorized;
use super::metra::Metra;
use super::no_objective::NoObjective;
use super::objective::SkillObjective;
use super::ppo::Ppo;
use crate::config::{Config, ConfigError};
use crate::envs::{ActionSpace, ObsLayout};

impl AlgorithmKind {
    /// The algorithm of `config`, for `envs` envs whose actions are `space`; with `[skills]
    /// balance`, over a critic of a head per factor of r^S (`factors`) and the regularization.
    pub fn build(
        &self,
        config: &Config,
        space: ActionSpace,
        factors: &[String],
        envs: usize,
    ) -> Box<dyn OnPolicyAlgorithm> {
        let balance = config
            .skills
            .balance
            .then(|| HeadBalance::new(factors, &config.skills.factor_weights, envs));
        match self {
            AlgorithmKind::Ppo => {
                let ppo = Ppo::new(&config.ppo, space);
                Box::new(match balance {
                    Some(balance) => ppo.balanced(balance),
                    None => ppo,
                })
            }
        }
    }
}

impl ObjectiveKind {
    /// The objective of `config` for motion observations laid out as `motion`, its networks
    /// drawn on `draw` (the run's seeded parameter stream, after the policy's) and trained on
    /// `device`.
    pub fn build(
        &self,
        config: &Config,
        motion: &ObsLayout,
        draw: &Device,
        device: &Device,
    ) -> Result<Box<dyn SkillObjective>, ConfigError> {
        match self {
            ObjectiveKind::Diayn => Ok(Box::new(Diayn::new(config, motion, draw, device)?)),
            ObjectiveKind::Metra => Ok(Box::new(Metra::new(config, motion, draw, device)?)),
            ObjectiveKind::Factorized => Ok(Box::new(Factorized::new(config, motion, draw, device)?)),
            ObjectiveKind::None => Ok(Box::new(NoObjective)),
        }
    }

    /// How many factors r^S of `config`'s objective has (known before it is built, so that the
    /// critic, drawn first, gets a head per factor).
    pub fn factor_count(&self, config: &Config, motion: &ObsLayout) -> Result<usize, ConfigError> {
        let discriminators = || config.discriminator.resolve(motion).map(|groups| groups.len());
        match self {
            ObjectiveKind::Diayn => discriminators(),
            ObjectiveKind::Metra | ObjectiveKind::None => Ok(1),
            ObjectiveKind::Factorized => Ok(1 + discriminators()?),
        }
    }
}

/// The critic's heads for `config`: one, or with `[skills] balance` one per factor of r^S and
/// one for the regularization.
pub fn value_heads(config: &Config, motion: &ObsLayout) -> Result<usize, ConfigError> {
    if config.skills.balance {
        Ok(config.skills.objective.factor_count(config, motion)? + 1)
    } else {
        Ok(1)
    }
}
