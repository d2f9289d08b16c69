//! Skill identity: whether a run's own objective (its discriminators) still tells its skills
//! apart in rollouts, at home and in another simulator. The objective's state lives in the run's
//! checkpoint.bin (policy.bin holds the policy alone), so a run folder without one has no identity.

use burn::prelude::*;
use std::path::Path;

use super::rollout::{EvalError, SkillTrajectory, TrainedPolicy};
use crate::algo::{Checkpoint, RunDir, SkillObjective, Transitions};

/// A run's objective, restored from its checkpoint, ready to classify rollouts.
pub struct RunObjective {
    objective: Box<dyn SkillObjective>,
    device: Device,
    code: Box<dyn Fn(usize) -> Vec<f32>>,
}

impl RunObjective {
    /// The objective of the run in `run`, at the iteration of its policy; `None` where the folder
    /// keeps no checkpoint.bin (committed runs keep only policy.bin).
    pub fn load(run: &Path, policy: &TrainedPolicy) -> Result<Option<Self>, EvalError> {
        let path = RunDir::new(run).checkpoint();
        if !path.exists() {
            return Ok(None);
        }
        let checkpoint = Checkpoint::load(&path)?;
        if checkpoint.iteration != policy.iteration {
            return Err(EvalError::Usage(format!(
                "{} is at iteration {} but policy.bin at {}: the discriminators would not be the policy's",
                path.display(),
                checkpoint.iteration,
                policy.iteration
            )));
        }
        let device = Device::flex().autodiff();
        let config = &policy.config;
        let mut objective = config
            .skills
            .objective
            .build(config, &policy.robot.motion_layout(), &device, &device)?;
        objective.restore(&checkpoint.objective, &path)?;
        let skills = config.skills.clone();
        Ok(Some(Self {
            objective,
            device,
            code: Box::new(move |k| skills.code(k)),
        }))
    }

    /// Each of the objective's classifiers' accuracy over every step of `trajectories`, the
    /// steps of each skill weighed alike (a skill that fell early counts for its steps only).
    pub fn identify(&self, trajectories: &[SkillTrajectory]) -> Vec<(String, f64)> {
        let Some(width) = trajectories.first().map(|t| t.motion_obs_width) else {
            return Vec::new();
        };
        let (mut before, mut after, mut skills, mut codes) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for t in trajectories {
            let rows = t.motion_obs.len() / width;
            if rows < 2 {
                continue;
            }
            before.extend_from_slice(&t.motion_obs[..(rows - 1) * width]);
            after.extend_from_slice(&t.motion_obs[width..]);
            skills.extend(std::iter::repeat_n(t.skill, rows - 1));
            let code = (self.code)(t.skill);
            for _ in 1..rows {
                codes.extend_from_slice(&code);
            }
        }
        if skills.is_empty() {
            return Vec::new();
        }
        let code_width = codes.len() / skills.len();
        let transitions = Transitions {
            before: &before,
            after: &after,
            d_motion: width,
            skills: &skills,
            codes: &codes,
            code_width,
        };
        self.objective.identify(&transitions, &self.device)
    }
}

/// The mean of a run's classifier accuracies (its discriminators'), where it has any.
pub fn mean_accuracy(accuracies: &[(String, f64)]) -> Option<f64> {
    (!accuracies.is_empty()).then(|| accuracies.iter().map(|(_, a)| a).sum::<f64>() / accuracies.len() as f64)
}
