//! No skill objective: r^S = 0 for every transition, nothing to learn. What a task's policy
//! (a flat one, or a high-level one over frozen skills) trains with, its reward all the env's.

use burn::prelude::*;

use super::log::NamedValues;
use super::objective::{SkillObjective, SkillReward, Transitions};

pub struct NoObjective;

impl SkillObjective for NoObjective {
    fn reward(&mut self, transitions: &Transitions, _device: &Device) -> (SkillReward, NamedValues) {
        (SkillReward::single(vec![0.0; transitions.skills.len()]), Vec::new())
    }

    fn stat_names(&self) -> Vec<String> {
        Vec::new()
    }
}
