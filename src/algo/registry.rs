//! Which algorithm and which skill objective a config names: the one place that knows every
//! implementation of `OnPolicyAlgorithm` and of `SkillObjective`.

use burn::prelude::*;

use super::algorithm::OnPolicyAlgorithm;
use super::config::{AlgorithmKind, ObjectiveKind};
use super::diayn::Diayn;
use super::objective::SkillObjective;
use super::ppo::Ppo;
use crate::config::{Config, ConfigError};
use crate::envs::{ActionSpace, ObsLayout};

impl AlgorithmKind {
    /// The algorithm of `config`, for an env whose actions are `space`.
    pub fn build(&self, config: &Config, space: ActionSpace) -> Box<dyn OnPolicyAlgorithm> {
        match self {
            AlgorithmKind::Ppo => Box::new(Ppo::new(&config.ppo, space)),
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
        }
    }
}
