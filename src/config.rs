//! The run configuration: one TOML file, every hyperparameter visible, the paper's values as
//! defaults. Unknown keys are errors that name the key; invalid values name the field.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

use crate::algo::{MetraConfig, PolicyConfig, PpoConfig, SkillsConfig, TrainConfig};
use crate::envs::{EnvConfig, PointMassConfig};
use crate::eval::EvalConfig;
use crate::models::DiscriminatorSpec;
use crate::tasks::TaskConfig;
pub use crate::validate::{check, ConfigError};

/// Config fields that change neither what a run learns nor its numbers: how often it saves and
/// keeps snapshots, how many threads step the envs (a seed gives the same trajectories on any
/// number), how it is evaluated. The one list both resuming a run and matching an ablation's
/// cell to a trained folder read.
pub const NOT_TRAINING: [&str; 4] = [
    "train.checkpoint_every:",
    "train.eval_every:",
    "env.num_threads:",
    "eval.",
];

/// A whole run's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Seed of every random stream of the run (envs, networks, skills).
    pub seed: u64,
    /// The robot environment: which robot, its simulation, control, rewards, randomization.
    pub env: EnvConfig,
    /// The point-mass environment (algorithm tests).
    pub point_mass: PointMassConfig,
    /// The outer loop: iterations, steps per env, checkpoints, backend.
    pub train: TrainConfig,
    /// PPO's hyperparameters.
    pub ppo: PpoConfig,
    /// The actor-critic architecture.
    pub policy: PolicyConfig,
    /// The skill prior and the reward mix.
    pub skills: SkillsConfig,
    /// Which o^m slices each discriminator sees (paper Section V-A), and their training.
    pub discriminator: DiscriminatorSpec,
    /// METRA's distance objective (`[skills] objective = "metra"` or `"factorized"`).
    pub metra: MetraConfig,
    /// Skill rollouts and the coverage metric.
    pub eval: EvalConfig,
    /// A task over the robot (`modskill task`): velocity commands or goals, solved flat, over
    /// frozen skills, or by a skill library.
    pub task: TaskConfig,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            seed: 1,
            env: EnvConfig::default(),
            point_mass: PointMassConfig::default(),
            train: TrainConfig::default(),
            ppo: PpoConfig::default(),
            policy: PolicyConfig::default(),
            skills: SkillsConfig::default(),
            discriminator: DiscriminatorSpec::default(),
            metra: MetraConfig::default(),
            eval: EvalConfig::default(),
            task: TaskConfig::default(),
        }
    }
}

impl Config {
    /// Parses and validates a config from TOML text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &Path) -> Result<Self, ConfigError> {
        let parse_error = |e: toml::de::Error| ConfigError::Parse {
            path: origin.to_path_buf(),
            message: e.to_string(),
        };
        let mut config: Config = match moved_fields(text) {
            Some(rewritten) => toml::from_str(&rewritten),
            None => toml::from_str(text),
        }
        .map_err(parse_error)?;
        config.env.fill_from_robot()?;
        config.validate()?;
        Ok(config)
    }

    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, path)
    }

    /// The config in `path` (or the defaults) with `overrides` applied, each `section.key=value`
    /// with a TOML value (`skills.clip_total_at_zero=false`, `env.motor.kind="ideal"`; a bare
    /// word is taken as a string), as if written in the file.
    pub fn with_overrides(path: Option<&Path>, overrides: &[String]) -> Result<Self, ConfigError> {
        let (text, origin) = match path {
            Some(p) => (
                std::fs::read_to_string(p).map_err(|source| ConfigError::Read {
                    path: p.to_path_buf(),
                    source,
                })?,
                p.to_path_buf(),
            ),
            None => (String::new(), PathBuf::from("the defaults")),
        };
        if overrides.is_empty() {
            return Self::from_toml(&text, &origin);
        }
        let parse_error = |message: String| ConfigError::Parse {
            path: origin.clone(),
            message,
        };
        let mut root: toml::Table = toml::from_str(&text).map_err(|e| parse_error(e.to_string()))?;
        for assignment in overrides {
            let invalid = |problem: &str| ConfigError::Invalid {
                field: assignment.clone(),
                problem: problem.to_string(),
            };
            let (key, value) = assignment
                .split_once('=')
                .ok_or_else(|| invalid("is not of the form section.key=value"))?;
            let value = toml::from_str::<toml::Table>(&format!("v = {value}"))
                .ok()
                .and_then(|mut t| t.remove("v"))
                .unwrap_or_else(|| toml::Value::String(value.trim().to_string()));
            let path: Vec<&str> = key.trim().split('.').collect();
            let (last, sections) = path.split_last().ok_or_else(|| invalid("names no key"))?;
            let mut table = &mut root;
            for section in sections {
                table = table
                    .entry(section.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                    .as_table_mut()
                    .ok_or_else(|| invalid(&format!("`{section}` is a value, not a section")))?;
            }
            table.insert(last.to_string(), value);
        }
        let text = toml::to_string(&root).map_err(|e| parse_error(e.to_string()))?;
        let described = format!("{} with --set {}", origin.display(), overrides.join(" --set "));
        Self::from_toml(&text, Path::new(&described))
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        self.env.validate()?;
        self.point_mass.validate()?;
        self.train.validate()?;
        self.ppo.validate()?;
        self.policy.validate()?;
        self.skills.validate()?;
        // The groups are checked against the env's observation layout when a trainer is built.
        self.discriminator.resolved_groups()?;
        self.discriminator.validate_training()?;
        self.metra.validate()?;
        self.task.validate()?;
        self.eval.validate()
    }

    /// The dotted names of the fields whose values differ between `self` and `other`, each as
    /// `name: self's value → other's value`.
    pub fn changed_fields(&self, other: &Config) -> Vec<String> {
        fn flatten(prefix: &str, value: &toml::Value, out: &mut Vec<(String, String)>) {
            match value {
                toml::Value::Table(table) => {
                    for (key, v) in table {
                        let name = if prefix.is_empty() {
                            key.clone()
                        } else {
                            format!("{prefix}.{key}")
                        };
                        flatten(&name, v, out);
                    }
                }
                v => out.push((prefix.to_string(), v.to_string())),
            }
        }
        let fields = |c: &Config| {
            let mut out = Vec::new();
            flatten(
                "",
                &toml::Value::try_from(c).expect("a Config always serializes"),
                &mut out,
            );
            out.into_iter().collect::<std::collections::BTreeMap<_, _>>()
        };
        let (a, b) = (fields(self), fields(other));
        let names: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
        let unset = "(unset)".to_string();
        names
            .into_iter()
            .filter(|n| a.get(*n) != b.get(*n))
            .map(|n| format!("{n}: {} → {}", a.get(n).unwrap_or(&unset), b.get(n).unwrap_or(&unset)))
            .collect()
    }

    /// The fully resolved config as TOML, to be written next to a run's results.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a Config always serializes")
    }
}

/// The TOML `text` with fields of an older layout moved to where they are now, or None when it
/// has none: `[ppo] normalize_observations` is `[policy] normalize_observations` (so run
/// folders and checkpoints written before the move stay readable).
fn moved_fields(text: &str) -> Option<String> {
    let mut root: toml::Table = toml::from_str(text).ok()?;
    let value = root.get_mut("ppo")?.as_table_mut()?.remove("normalize_observations")?;
    let policy = root
        .entry("policy")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()?;
    policy.entry("normalize_observations").or_insert(value);
    toml::to_string(&root).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::{ObsLayout, RandomizationConfig};

    fn parse(text: &str) -> Result<Config, ConfigError> {
        Config::from_toml(text, Path::new("test.toml"))
    }

    #[test]
    fn empty_file_gives_the_paper_defaults() {
        let config = parse("").unwrap();
        assert_eq!(config, Config::default());
        assert_eq!(config.env.num_envs, 4096);
        assert_eq!(config.env.max_episode_steps(), 1000);
        assert!((config.env.policy_dt() - 0.02).abs() < 1e-12);
    }

    #[test]
    fn unknown_field_is_named() {
        let err = parse("[env]\nnum_env = 4\n").unwrap_err().to_string();
        assert!(err.contains("num_env"), "{err}");
        assert!(err.contains("test.toml"), "{err}");
    }

    #[test]
    fn negative_env_count_is_named() {
        let err = parse("[env]\nnum_envs = -4\n").unwrap_err().to_string();
        assert!(err.contains("num_envs"), "{err}");
    }

    #[test]
    fn zero_envs_is_named() {
        let err = parse("[env]\nnum_envs = 0\n").unwrap_err().to_string();
        assert!(err.contains("env.num_envs"), "{err}");
    }

    #[test]
    fn zero_skills_is_named() {
        let err = parse("[skills]\ncount = 0\n").unwrap_err().to_string();
        assert!(err.contains("skills.count"), "{err}");
    }

    #[test]
    fn unknown_policy_and_backend_names_are_named() {
        let err = parse("[policy]\narch = \"transformer\"\n").unwrap_err().to_string();
        assert!(err.contains("transformer") && err.contains("arch"), "{err}");
        let err = parse("[train]\ndevice = \"tpu\"\n").unwrap_err().to_string();
        assert!(err.contains("tpu") && err.contains("device"), "{err}");
    }

    #[test]
    fn inverted_randomization_range_is_named() {
        let err = parse("[env.randomization.friction]\nenabled = true\nrange = [1.0, 0.5]\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("env.randomization.friction.range"), "{err}");
    }

    #[test]
    fn a_randomization_term_switched_on_alone_takes_its_default_range() {
        let config = Config::with_overrides(
            None,
            &[
                "env.randomization.friction.enabled=true".into(),
                "env.randomization.kd_factor.range=[0.9, 1.1]".into(),
                "env.randomization.observation_noise.enabled=true".into(),
            ],
        )
        .unwrap();
        let r = &config.env.randomization;
        assert!(r.friction.enabled);
        assert_eq!(r.friction.range, RandomizationConfig::default().friction.range);
        assert!(!r.kd_factor.enabled);
        assert_eq!(r.kd_factor.range, [0.9, 1.1]);
        assert!(r.observation_noise.enabled);
        assert_eq!(r.observation_noise.joint_velocity, 1.5);
        let err = parse(
            "[env.randomization.joint_damping]
enabled = true
range = [-1.0, 1.0]
",
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("env.randomization.joint_damping.range"), "{err}");
        let err = parse(
            "[env.randomization.joint_damping]
enable = true
",
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("enable"), "{err}");
    }

    #[test]
    fn discriminator_sets_come_from_a_config_line() {
        let config = parse("[discriminator]\npreset = \"sd2\"\n").unwrap();
        assert_eq!(
            config.discriminator.resolve(&ObsLayout::a1_motion()).unwrap(),
            vec![(0..9).collect::<Vec<_>>()]
        );
        let custom = "[discriminator]\npreset = \"custom\"\ngroups = [[\"lin_vel\"], [\"joint_vel\", \"gravity\"]]\n";
        let config = parse(custom).unwrap();
        assert_eq!(config.discriminator.resolve(&ObsLayout::a1_motion()).unwrap().len(), 2);
        let err = parse("[discriminator]\npreset = \"sd9\"\n").unwrap_err().to_string();
        assert!(err.contains("discriminator.preset") && err.contains("sd9"), "{err}");
        let overlapping =
            parse("[discriminator]\npreset = \"custom\"\ngroups = [[\"lin_vel\"], [\"lin_vel\"]]\n").unwrap();
        let err = overlapping
            .discriminator
            .resolve(&ObsLayout::a1_motion())
            .unwrap_err()
            .to_string();
        assert!(err.contains("discriminator.groups[1]"), "{err}");
    }

    #[test]
    fn overrides_set_nested_fields_and_name_bad_ones() {
        let set = |items: &[&str]| {
            let items: Vec<String> = items.iter().map(|s| s.to_string()).collect();
            Config::with_overrides(None, &items)
        };
        let config = set(&[
            "skills.clip_total_at_zero=false",
            "env.motor.kind=\"ideal\"",
            "env.num_envs=7",
        ])
        .unwrap();
        assert!(!config.skills.clip_total_at_zero);
        assert_eq!(config.env.motor.kind, crate::envs::MotorKind::Ideal);
        assert_eq!(config.env.num_envs, 7);
        assert_eq!(
            set(&["env.contact.cone=elliptic"]).unwrap().env.contact.cone,
            Some(crate::envs::FrictionCone::Elliptic)
        );
        let err = set(&["skills.clip_total=false"]).unwrap_err().to_string();
        assert!(err.contains("clip_total"), "{err}");
        let err = set(&["skills.count"]).unwrap_err().to_string();
        assert!(
            err.contains("skills.count") && err.contains("section.key=value"),
            "{err}"
        );
        let err = set(&["seed.x=1"]).unwrap_err().to_string();
        assert!(err.contains("seed.x=1") && err.contains("expected u64"), "{err}");
    }

    #[test]
    fn changed_fields_are_named_with_both_values() {
        let a = Config::default();
        let mut b = a.clone();
        b.ppo.learning_rate = 0.005;
        b.env.motor.joint_damping = Some(1.0);
        let changes = a.changed_fields(&b);
        assert_eq!(changes.len(), 2, "{changes:?}");
        assert!(
            changes.contains(&"ppo.learning_rate: 0.001 → 0.005".to_string()),
            "{changes:?}"
        );
        assert!(
            changes.contains(&"env.motor.joint_damping: (unset) → 1.0".to_string()),
            "{changes:?}"
        );
        assert!(a.changed_fields(&a.clone()).is_empty());
    }

    #[test]
    fn resolved_config_round_trips() {
        let mut config = Config::default();
        config.env.randomization.push.enabled = true;
        config.env.model = Some(PathBuf::from("scene.xml"));
        let again = parse(&config.to_toml()).unwrap();
        assert_eq!(again, config);
    }

    #[test]
    fn an_older_layout_is_read_with_its_moved_fields_in_their_new_place() {
        let old = parse("[ppo]\nnormalize_observations = false\nlearning_rate = 0.002\n").unwrap();
        assert!(!old.policy.normalize_observations);
        assert_eq!(old.ppo.learning_rate, 0.002);
        let mut today = Config::default();
        today.policy.normalize_observations = false;
        today.ppo.learning_rate = 0.002;
        assert_eq!(old, today);
        assert!(parse("[policy]\nnormalize_observations = false\n").is_ok());
    }
}
