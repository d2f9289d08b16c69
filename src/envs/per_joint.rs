//! A robot's figure per joint: written once for every joint or once per joint (a robot file's
//! motor limits, their overrides in `[env.motor]`).

use serde::{Deserialize, Serialize};

use crate::validate::{check, ConfigError};

/// A figure given once for every joint, or once per joint in the order of `joints`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PerJoint {
    All(f64),
    Each(Vec<f64>),
}

impl PerJoint {
    /// One value per joint, or an error naming `field` when a list has the wrong length.
    pub fn per_joint(&self, joints: usize, field: &str) -> Result<Vec<f64>, ConfigError> {
        match self {
            PerJoint::All(v) => Ok(vec![*v; joints]),
            PerJoint::Each(values) => {
                check(
                    values.len() == joints,
                    field,
                    &format!("must be one number or {joints} (one per joint), not {}", values.len()),
                )?;
                Ok(values.clone())
            }
        }
    }
}
