//! Which slices of o^m each discriminator sees (paper Section V-A), as data: a preset name or a
//! list of slice-name groups from the config, checked against the env's observation layout.

use serde::{Deserialize, Serialize};

use crate::envs::ObsLayout;
use crate::validate::{check, ConfigError};

/// The observation groups of a discriminator set (`[discriminator]` in the config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DiscriminatorSpec {
    /// `sd1`, `sd2`, `sd3` or `md` (paper Section V-A), or `custom` to use `groups`.
    pub preset: String,
    /// With `preset = "custom"`: one list of o^m slice names per discriminator, e.g.
    /// `[["lin_vel", "ang_vel"], ["gravity"]]`.
    pub groups: Vec<Vec<String>>,
    /// The groups must not share a slice (the paper's o^{d_i} ∩ o^{d_j} = ∅). On by default for
    /// custom sets; the single-discriminator presets are trivially disjoint.
    pub disjoint: bool,
    /// Hidden sizes of every discriminator (paper: [256, 256, 128]).
    pub hidden: Vec<usize>,
    /// Adam learning rate of the discriminators.
    pub learning_rate: f64,
    /// Passes over each rollout's (o^m, k) pairs per iteration (Algorithm 1 updates them at
    /// every PPO update step: 5 epochs).
    pub epochs: usize,
    /// Minibatches per pass (as PPO: 4).
    pub minibatches: usize,
    /// The discriminators see o^m through a running mean/std normalizer of their own (on) or
    /// raw SI values (off). On by default: joint velocities (tens of rad/s) would otherwise
    /// drown the projected gravity (unit vector) in the same discriminator.
    pub normalize_input: bool,
}

impl Default for DiscriminatorSpec {
    fn default() -> Self {
        Self::preset("md").expect("md is a preset")
    }
}

/// The paper's four discriminator sets.
pub const PRESETS: [&str; 4] = ["sd1", "sd2", "sd3", "md"];

fn groups(list: &[&[&str]]) -> Vec<Vec<String>> {
    list.iter().map(|g| g.iter().map(|s| s.to_string()).collect()).collect()
}

fn preset_groups(name: &str) -> Result<Vec<Vec<String>>, ConfigError> {
    Ok(match name {
        "sd1" => groups(&[&["lin_vel", "ang_vel"]]),
        "sd2" => groups(&[&["lin_vel", "ang_vel", "gravity"]]),
        "sd3" => groups(&[&["lin_vel", "ang_vel", "gravity", "joint_pos", "joint_vel"]]),
        "md" => groups(&[&["lin_vel", "ang_vel"], &["gravity"], &["joint_pos", "joint_vel"]]),
        other => {
            return Err(ConfigError::Invalid {
                field: "discriminator.preset".into(),
                problem: format!("is `{other}`; expected one of {} or `custom`", PRESETS.join(", ")),
            })
        }
    })
}

impl DiscriminatorSpec {
    /// One of the paper's sets: SD1 = [v ω], SD2 = [v ω g], SD3 = [v ω g θ θ̇] (one discriminator
    /// each); MD = [v ω], [g], [θ θ̇] (three).
    /// This spec's training settings (widths, learning rate, epochs, …) with the discriminator
    /// set of preset `name` instead of its own.
    pub fn with_preset(&self, name: &str) -> Result<Self, ConfigError> {
        let set = Self::preset(name)?;
        Ok(Self {
            preset: set.preset,
            groups: set.groups,
            disjoint: set.disjoint,
            ..self.clone()
        })
    }

    pub fn preset(name: &str) -> Result<Self, ConfigError> {
        preset_groups(name)?;
        Ok(Self {
            preset: name.to_string(),
            groups: Vec::new(),
            disjoint: true,
            hidden: vec![256, 256, 128],
            learning_rate: 1e-3,
            epochs: 5,
            minibatches: 4,
            normalize_input: true,
        })
    }

    /// The groups this spec stands for: the preset's, or the config's own for `custom`.
    pub fn resolved_groups(&self) -> Result<Vec<Vec<String>>, ConfigError> {
        if self.preset == "custom" {
            return Ok(self.groups.clone());
        }
        check(
            self.groups.is_empty(),
            "discriminator.groups",
            &format!("is only read with preset = \"custom\" (preset is `{}`)", self.preset),
        )?;
        preset_groups(&self.preset)
    }

    /// Checks the training settings (the groups are checked by `resolve`).
    pub fn validate_training(&self) -> Result<(), ConfigError> {
        check(
            self.hidden.iter().all(|&w| w > 0),
            "discriminator.hidden",
            "widths must be positive",
        )?;
        check(
            self.learning_rate > 0.0,
            "discriminator.learning_rate",
            "must be positive",
        )?;
        check(self.epochs > 0, "discriminator.epochs", "must be at least 1")?;
        check(self.minibatches > 0, "discriminator.minibatches", "must be at least 1")
    }

    /// The o^m column indices each discriminator sees, in layout order, or an error naming
    /// the offending entry.
    pub fn resolve(&self, layout: &ObsLayout) -> Result<Vec<Vec<usize>>, ConfigError> {
        let groups = self.resolved_groups()?;
        check(
            !groups.is_empty(),
            "discriminator.groups",
            "must list at least one group",
        )?;
        let mut owner: Vec<Option<usize>> = vec![None; layout.len()];
        let mut columns = Vec::with_capacity(groups.len());
        for (g, group) in groups.iter().enumerate() {
            let field = format!("discriminator.groups[{g}]");
            check(
                !group.is_empty(),
                &field,
                "is empty; each discriminator needs at least one slice",
            )?;
            let mut cols = Vec::new();
            for name in group {
                let range = layout.range(name).ok_or_else(|| ConfigError::Invalid {
                    field: field.clone(),
                    problem: format!(
                        "names the slice `{name}`, which o^m does not have (it has: {})",
                        layout.names().collect::<Vec<_>>().join(", ")
                    ),
                })?;
                for c in range {
                    if cols.contains(&c) {
                        return Err(ConfigError::Invalid {
                            field,
                            problem: format!("lists `{name}` twice"),
                        });
                    }
                    if let Some(other) = owner[c].filter(|&o| o != g && self.disjoint) {
                        return Err(ConfigError::Invalid {
                            field,
                            problem: format!(
                                "shares `{name}` with discriminator.groups[{other}], but the set is declared disjoint"
                            ),
                        });
                    }
                    owner[c] = Some(g);
                    cols.push(c);
                }
            }
            cols.sort_unstable();
            columns.push(cols);
        }
        Ok(columns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn with_preset_swaps_the_set_and_keeps_the_training_settings() {
        let tuned = DiscriminatorSpec {
            epochs: 1,
            hidden: vec![32],
            ..DiscriminatorSpec::default()
        };
        let sd1 = tuned.with_preset("sd1").unwrap();
        assert_eq!(
            (sd1.preset.as_str(), sd1.epochs, sd1.hidden.clone()),
            ("sd1", 1, vec![32])
        );
        assert_eq!(
            sd1.resolved_groups().unwrap(),
            vec![vec!["lin_vel".to_string(), "ang_vel".to_string()]]
        );
        assert!(tuned.with_preset("sd7").unwrap_err().to_string().contains("sd7"));
    }

    fn custom(groups: &[&[&str]], disjoint: bool) -> DiscriminatorSpec {
        DiscriminatorSpec {
            preset: "custom".into(),
            groups: super::groups(groups),
            disjoint,
            ..Default::default()
        }
    }

    #[test]
    fn presets_are_the_papers_sets() {
        let layout = ObsLayout::a1_motion();
        let cols = |name: &str| DiscriminatorSpec::preset(name).unwrap().resolve(&layout).unwrap();
        assert_eq!(cols("sd1"), vec![(0..6).collect::<Vec<_>>()]);
        assert_eq!(cols("sd2"), vec![(0..9).collect::<Vec<_>>()]);
        assert_eq!(cols("sd3"), vec![(0..33).collect::<Vec<_>>()]);
        assert_eq!(
            cols("md"),
            vec![(0..6).collect::<Vec<_>>(), (6..9).collect(), (9..33).collect()]
        );
    }

    #[test]
    fn bad_sets_name_the_offending_entry() {
        let layout = ObsLayout::a1_motion();
        let err = |spec: DiscriminatorSpec| spec.resolve(&layout).unwrap_err().to_string();
        let e = err(custom(&[&["lin_vel"], &["foot_height"]], true));
        assert!(e.contains("groups[1]") && e.contains("foot_height"), "{e}");
        let e = err(custom(&[&["lin_vel"], &[]], true));
        assert!(e.contains("groups[1]") && e.contains("empty"), "{e}");
        let e = err(custom(&[&["lin_vel", "gravity"], &["gravity"]], true));
        assert!(
            e.contains("groups[1]") && e.contains("gravity") && e.contains("disjoint"),
            "{e}"
        );
        let e = err(custom(&[], true));
        assert!(e.contains("discriminator.groups"), "{e}");
        let e = DiscriminatorSpec::preset("sd4").unwrap_err().to_string();
        assert!(e.contains("sd4") && e.contains("md"), "{e}");
        // Overlap is fine when the set does not claim to be disjoint.
        let ok = custom(&[&["lin_vel", "gravity"], &["gravity"]], false)
            .resolve(&layout)
            .unwrap();
        assert_eq!(ok[1], vec![6, 7, 8]);
    }
}
