//! Skill identity: whether a run's own objective (its discriminators) still tells its skills
//! apart in rollouts, at home and in another simulator. The objective's state lives in the run's
//! checkpoint.bin (policy.bin holds the policy alone), so a run folder without one has no identity.

use burn::prelude::*;
use std::path::Path;

use super::rollout::{EvalError, SkillTrajectory, TrainedPolicy};
use crate::algo::{Checkpoint, CheckpointError, RunDir, SkillObjective, SkillsConfig, Transitions};

/// A run's objective, restored from its checkpoint, ready to classify rollouts.
pub struct RunObjective {
    objective: Box<dyn SkillObjective>,
    device: Device,
    /// The run's skills, whose codes its objective was trained with.
    skills: SkillsConfig,
}

impl RunObjective {
    /// The objective of the run in `run`, at the iteration of its policy; `None` where the folder
    /// keeps no checkpoint.bin (committed runs keep only policy.bin) or one of an older modskill's
    /// format. A damaged one is an error.
    pub fn load(run: &Path, policy: &TrainedPolicy) -> Result<Option<Self>, EvalError> {
        let path = RunDir::new(run).checkpoint();
        if !path.exists() {
            return Ok(None);
        }
        let checkpoint = match Checkpoint::load(&path) {
            Ok(checkpoint) => checkpoint,
            Err(CheckpointError::Format { .. }) => return Ok(None),
            Err(other) => return Err(other.into()),
        };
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
        Ok(Some(Self {
            objective,
            device,
            skills: config.skills.clone(),
        }))
    }

    /// Each of the objective's classifiers' accuracy over the whole rollout time of every
    /// skill, `steps` policy steps each: the share of those steps at which it names the skill,
    /// each skill weighed alike, and the steps after a fall counted as not named (a skill that
    /// falls is not recognized by how it lies on the ground).
    pub fn identify(&self, trajectories: &[SkillTrajectory], steps: usize) -> Vec<(String, f64)> {
        let mut sums: Vec<(String, f64)> = Vec::new();
        for t in trajectories {
            let width = t.motion_obs_width;
            let rows = t.motion_obs.len() / width.max(1);
            if rows < 2 {
                continue;
            }
            let code = self.skills.code(t.skill);
            let skills = vec![t.skill; rows - 1];
            let codes: Vec<f32> = (1..rows).flat_map(|_| code.iter().copied()).collect();
            let planar: Vec<f32> = std::iter::once(&t.start_position)
                .chain(&t.base_position)
                .flat_map(|p| [p[0] as f32, p[1] as f32])
                .collect();
            let transitions = Transitions {
                before: &t.motion_obs[..(rows - 1) * width],
                after: &t.motion_obs[width..],
                d_motion: width,
                planar_before: &planar[..(rows - 1) * 2],
                planar_after: &planar[2..],
                skills: &skills,
                codes: &codes,
                code_width: code.len(),
            };
            let covered = (rows - 1) as f64 / steps.max(rows - 1) as f64;
            for (k, (name, accuracy)) in self
                .objective
                .identify(&transitions, &self.device)
                .into_iter()
                .enumerate()
            {
                if sums.len() <= k {
                    sums.push((name, 0.0));
                }
                sums[k].1 += accuracy * covered / trajectories.len() as f64;
            }
        }
        sums
    }
}

/// The mean of a run's classifier accuracies (its discriminators'), where it has any.
pub fn mean_accuracy(accuracies: &[(String, f64)]) -> Option<f64> {
    (!accuracies.is_empty()).then(|| accuracies.iter().map(|(_, a)| a).sum::<f64>() / accuracies.len() as f64)
}
