//! D3's factorized layout (ETH, CoRL 2025): a distance objective on the unbounded factor (the
//! trunk's planar position, METRA) beside DIAYN's discriminators on the bounded ones (gravity,
//! joints), every factor a part of r^S of its own:
//!
//! ```text
//! r^S = (φ(s′) − φ(s))ᵀ z_k  +  (1/N_d) Σ_i [log q_i(k | o^{d_i}) − log p(k)]
//! ```
//!
//! One discrete skill k names both: its direction z_k = (cos 2πk/N_k, sin 2πk/N_k) and what the
//! discriminators must recognize (D3 gives each factor a skill of its own). Run it with
//! `[skills] balance`, which normalizes each factor and gives it a critic head.

use burn::prelude::*;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

use super::checkpoint::CheckpointError;
use super::diayn::Diayn;
use super::log::NamedValues;
use super::metra::Metra;
use super::minibatches::Minibatches;
use super::objective::{SkillObjective, SkillReward, Transitions};
use crate::config::{Config, ConfigError};
use crate::envs::ObsLayout;

pub struct Factorized {
    distance: Metra,
    discriminators: Diayn,
}

#[derive(Serialize, Deserialize)]
struct FactorizedState {
    #[serde(with = "serde_bytes")]
    distance: Vec<u8>,
    #[serde(with = "serde_bytes")]
    discriminators: Vec<u8>,
}

impl Factorized {
    pub fn new(config: &Config, motion: &ObsLayout, draw: &Device, device: &Device) -> Result<Self, ConfigError> {
        Ok(Self {
            distance: Metra::new(config, motion, draw, device)?,
            discriminators: Diayn::new(config, motion, draw, device)?,
        })
    }
}

impl SkillObjective for Factorized {
    fn reward(&mut self, transitions: &Transitions, device: &Device) -> (SkillReward, NamedValues) {
        let (distance, mut stats) = self.distance.reward(transitions, device);
        let (recognized, more) = self.discriminators.reward(transitions, device);
        stats.extend(more);
        let total = distance
            .total
            .iter()
            .zip(&recognized.total)
            .map(|(a, b)| a + b)
            .collect();
        let factors = distance.factors.into_iter().chain(recognized.factors).collect();
        (SkillReward { total, factors }, stats)
    }

    fn draw_training(&self, samples: usize, rng: &mut ChaCha8Rng) -> Vec<Minibatches> {
        let mut draws = self.distance.draw_training(samples, rng);
        draws.extend(self.discriminators.draw_training(samples, rng));
        draws
    }

    /// The distance objective over its draws (METRA draws one set of minibatches), then the
    /// discriminators over theirs.
    fn train(&mut self, transitions: &Transitions, device: &Device, draws: &[Minibatches]) {
        let (distance, discriminators) = draws.split_at(1);
        self.distance.train(transitions, device, distance);
        self.discriminators.train(transitions, device, discriminators);
    }

    fn identify(&self, transitions: &Transitions, device: &Device) -> Vec<(String, f64)> {
        self.discriminators.identify(transitions, device)
    }

    fn stat_names(&self) -> Vec<String> {
        let mut names = self.distance.stat_names();
        names.extend(self.discriminators.stat_names());
        names
    }

    fn factor_names(&self) -> Vec<String> {
        let mut names = self.distance.factor_names();
        names.extend(self.discriminators.factor_names());
        names
    }

    fn state(&self) -> Vec<u8> {
        let state = FactorizedState {
            distance: self.distance.state(),
            discriminators: self.discriminators.state(),
        };
        bincode::serialize(&state).expect("the factorized objective's state serializes")
    }

    fn restore(&mut self, state: &[u8], origin: &Path) -> Result<(), CheckpointError> {
        let state: FactorizedState = bincode::deserialize(state).map_err(|e| CheckpointError::Format {
            path: origin.to_path_buf(),
            message: format!("the factorized objective's state: {e}"),
        })?;
        self.distance.restore(&state.distance, origin)?;
        self.discriminators.restore(&state.discriminators, origin)
    }

    fn non_finite_parameters(&self) -> Option<String> {
        self.distance
            .non_finite_parameters()
            .or_else(|| self.discriminators.non_finite_parameters())
    }

    fn num_params(&self) -> usize {
        self.distance.num_params() + self.discriminators.num_params()
    }
}
