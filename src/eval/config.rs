//! Settings of evaluation (`[eval]`): the paper's coverage metric (Section V-A) and the
//! safeguards against falls and transients passing for diversity.

use serde::{Deserialize, Serialize};

use crate::validate::{check, ConfigError};

/// How the 9 coverage dimensions are normalized before binning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CoverageBounds {
    /// Min/max over the union of every variant (and seed) of one table: the paper's
    /// per-table normalization; numbers compare within a table only.
    Union,
    /// The fixed physical ranges below: numbers compare across tables and runs.
    Fixed,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalConfig {
    /// Seconds each skill is rolled out for (paper: 20).
    pub seconds: f64,
    /// Seconds of zero action before the rollout, so that it starts from the settled standing
    /// pose rather than from the drop onto the ground.
    pub settle_s: f64,
    /// Uniform bins per normalized dimension (paper: 50).
    pub bins: usize,
    pub bounds: CoverageBounds,
    /// With `bounds = "fixed"`: ±range of each linear-velocity axis in m/s …
    pub fixed_lin_vel: f64,
    /// … of each angular-velocity axis in rad/s (projected gravity is always ±1).
    pub fixed_ang_vel: f64,
    /// The "stayed up" coverage ignores the first seconds of every rollout.
    pub transient_s: f64,
    /// The physics audit counts a skill as moving when it stays up and its net world speed
    /// (start-to-end displacement over the rollout time) exceeds this, in m/s.
    pub moving_speed: f64,
    /// The physics audit flags a skill whose joints are at the motor's torque limit in more
    /// than this fraction of (joint, physics step) pairs.
    pub saturated_fraction: f64,
    /// Evaluate only the first this many skills (0: all). Coverage grows with the number of
    /// skills rolled out, so runs of different N_k compare at the same number.
    pub skills: usize,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            seconds: 20.0,
            settle_s: 2.0,
            bins: 50,
            bounds: CoverageBounds::Union,
            fixed_lin_vel: 3.0,
            fixed_ang_vel: 6.0,
            transient_s: 2.0,
            moving_speed: 0.1,
            saturated_fraction: 0.5,
            skills: 0,
        }
    }
}

impl EvalConfig {
    /// Which skills a rollout takes, as a table's provenance says it.
    pub fn which_skills(&self) -> String {
        match self.skills {
            0 => "every skill's".to_string(),
            k => format!("the first {k} skills' (eval.skills)"),
        }
    }

    /// Where each rollout starts, as a table's provenance says it.
    pub fn start(&self) -> &'static str {
        if self.settle_s > 0.0 {
            "from the settled standing pose"
        } else {
            "from the drop onto the ground (eval.settle_s = 0)"
        }
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        check(self.seconds > 0.0, "eval.seconds", "must be positive")?;
        check(self.settle_s >= 0.0, "eval.settle_s", "must be non-negative")?;
        check(self.bins > 0, "eval.bins", "must be at least 1")?;
        check(self.fixed_lin_vel > 0.0, "eval.fixed_lin_vel", "must be positive")?;
        check(self.fixed_ang_vel > 0.0, "eval.fixed_ang_vel", "must be positive")?;
        check(
            self.moving_speed >= 0.0,
            "eval.moving_speed",
            "must be non-negative (m/s)",
        )?;
        check(
            (0.0..=1.0).contains(&self.saturated_fraction),
            "eval.saturated_fraction",
            "must lie in [0, 1]",
        )?;
        check(
            self.transient_s >= 0.0 && self.transient_s < self.seconds,
            "eval.transient_s",
            "must lie in [0, eval.seconds)",
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_says_whether_its_rollouts_start_settled_or_at_the_drop() {
        let settled = EvalConfig::default();
        assert!(settled.settle_s > 0.0);
        assert_eq!(settled.start(), "from the settled standing pose");
        let at_the_drop = EvalConfig {
            settle_s: 0.0,
            ..EvalConfig::default()
        };
        assert!(at_the_drop.start().contains("drop"), "{}", at_the_drop.start());
    }
}
