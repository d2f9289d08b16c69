//! A robot is data: an MJCF and a robot file (TOML) beside it that names the bodies and joints
//! the env reads and gives the robot's figures (pose, gains, motors, heights). Every size of the
//! env (joints, feet, o^m, o^p) follows from it. Built in: the A1 and the Go2 (`robots/`); any
//! other robot is a robot file and its MJCF, named by `[env] robot = "path/to/robot.toml"`.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

use super::layout::ObsLayout;
use super::motor::Motor;
pub use super::per_joint::PerJoint;
use crate::validate::{check, ConfigError};

/// The robots compiled into the binary: (name, robot file, MJCF).
const BUILT_IN: [(&str, &str, &str); 2] = [
    (
        "a1",
        include_str!("../../robots/a1.toml"),
        include_str!("../../robots/a1.xml"),
    ),
    (
        "go2",
        include_str!("../../robots/go2.toml"),
        include_str!("../../robots/go2.xml"),
    ),
];

/// The MJCF of the built-in robot `name`.
pub fn built_in_mjcf(name: &str) -> Option<&'static str> {
    BUILT_IN.iter().find(|(n, _, _)| *n == name).map(|(_, _, xml)| *xml)
}

/// The names of the built-in robots.
pub fn built_in_robots() -> impl Iterator<Item = &'static str> {
    BUILT_IN.iter().map(|(name, _, _)| *name)
}

/// The bodies of one leg, hip to foot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Leg {
    /// The leg's name in tables and CSV columns (FR, FL, …).
    pub name: String,
    /// On the ground, it ends the episode as the trunk does (a robot on its side rests on it).
    pub hip: String,
    /// On the ground, a collision (Table I).
    pub thigh: String,
    /// On the ground, a collision, except its foot.
    pub calf: String,
    /// The foot's geom; unset: the calf's sphere geoms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub foot: Option<String>,
}

/// A robot file as written (`robots/a1.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotFile {
    pub name: String,
    /// The MJCF, relative to the robot file.
    pub mjcf: PathBuf,
    /// The body with the free joint.
    pub trunk: String,
    /// The actuated joints in the order of actions and observations.
    pub joints: Vec<String>,
    pub legs: Vec<Leg>,
    /// q_default in rad, in the order of `joints`.
    pub default_joint_angles: Vec<f64>,
    pub action_scale: f64,
    pub kp: f64,
    pub kd: f64,
    /// τ_lim in N·m.
    pub effort_limit: PerJoint,
    /// τ_sat in N·m.
    pub saturation_effort: PerJoint,
    /// v_max in rad/s.
    pub velocity_limit: PerJoint,
    /// Trunk height at the start of an episode, m.
    pub start_height: f64,
    /// `modskill check` asks the trunk to stay above this under zero action, m.
    pub min_standing_height: f64,
}

/// Where a robot's MJCF comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Mjcf {
    /// Compiled into the binary.
    BuiltIn {
        name: &'static str,
        xml: &'static str,
    },
    File(PathBuf),
}

/// A robot file that has been found and read: the file and where its MJCF is.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSource {
    pub file: RobotFile,
    pub mjcf: Mjcf,
    /// The robot file, for messages (`the built-in robot a1` or a path).
    pub origin: String,
}

impl RobotSource {
    /// `robot` is a built-in name (`a1`, `go2`) or the path of a robot file.
    pub fn find(robot: &str) -> Result<Self, ConfigError> {
        if let Some(&(name, text, xml)) = BUILT_IN.iter().find(|(name, _, _)| *name == robot) {
            let origin = format!("the built-in robot {name}");
            let file = parse(text, &origin)?;
            return Ok(Self {
                file,
                mjcf: Mjcf::BuiltIn { name, xml },
                origin,
            });
        }
        let path = Path::new(robot);
        if !path.exists() {
            let names: Vec<&str> = built_in_robots().collect();
            return Err(ConfigError::Invalid {
                field: "env.robot".into(),
                problem: format!(
                    "`{robot}` is neither a built-in robot ({}) nor a robot file that exists",
                    names.join(", ")
                ),
            });
        }
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let origin = format!("robot file {}", path.display());
        let file = parse(&text, &origin)?;
        let mjcf = Mjcf::File(path.parent().unwrap_or(Path::new("")).join(&file.mjcf));
        Ok(Self { file, mjcf, origin })
    }
}

fn parse(text: &str, origin: &str) -> Result<RobotFile, ConfigError> {
    let file: RobotFile = toml::from_str(text).map_err(|e| ConfigError::Parse {
        path: PathBuf::from(origin),
        message: e.to_string(),
    })?;
    file.validate(origin)?;
    Ok(file)
}

impl RobotFile {
    fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        let field = |name: &str| format!("{name} of {origin}");
        let n = self.joints.len();
        check(n > 0, &field("joints"), "must name at least one joint")?;
        check(
            (1..=7).contains(&self.legs.len()),
            &field("legs"),
            "must list between 1 and 7 legs",
        )?;
        check(
            self.default_joint_angles.len() == n && self.default_joint_angles.iter().all(|q| q.is_finite()),
            &field("default_joint_angles"),
            &format!("must be {n} finite angles in rad, one per joint"),
        )?;
        for (name, value) in [
            ("action_scale", self.action_scale),
            ("start_height", self.start_height),
            ("min_standing_height", self.min_standing_height),
        ] {
            check(
                value > 0.0 && value.is_finite(),
                &field(name),
                "must be a positive number",
            )?;
        }
        check(
            self.kp >= 0.0 && self.kd >= 0.0,
            &field("kp / kd"),
            "PD gains must be non-negative",
        )?;
        for (name, figure) in [
            ("effort_limit", &self.effort_limit),
            ("saturation_effort", &self.saturation_effort),
            ("velocity_limit", &self.velocity_limit),
        ] {
            let values = figure.per_joint(n, &field(name))?;
            check(
                values.iter().all(|v| *v > 0.0 && v.is_finite()),
                &field(name),
                "must be positive",
            )?;
        }
        Ok(())
    }
}

/// A robot as a run simulates it: its robot file with the config's overrides applied
/// (`EnvConfig::robot`), one entry per joint in policy order.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    pub name: String,
    /// The robot file, for messages.
    pub origin: String,
    /// The MJCF to load: the robot file's, or `[env] model`.
    pub mjcf: Mjcf,
    pub trunk: String,
    pub joints: Vec<String>,
    pub legs: Vec<Leg>,
    pub default_joint_angles: Vec<f64>,
    pub action_scale: f64,
    pub kp: f64,
    pub kd: f64,
    pub motors: Vec<Motor>,
    pub start_height: f64,
    pub min_standing_height: f64,
}

impl Robot {
    pub fn num_joints(&self) -> usize {
        self.joints.len()
    }

    pub fn leg_names(&self) -> Vec<&str> {
        self.legs.iter().map(|l| l.name.as_str()).collect()
    }

    /// The paper's motion observation o^m (Eq. 1), 9 + 2 n values for n joints:
    /// [v (body frame), ω (body frame), g (projected gravity), θ − θ_default, θ̇].
    pub fn motion_layout(&self) -> ObsLayout {
        ObsLayout::legged(self.num_joints())
    }

    /// o^p (Eq. 2): o^m followed by the previous action, 9 + 3 n values.
    pub fn policy_obs_size(&self) -> usize {
        self.motion_layout().len() + self.num_joints()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_built_in_robot_file_reads_and_names_its_figures_once_per_joint() {
        for name in built_in_robots() {
            let robot = RobotSource::find(name).unwrap();
            let n = robot.file.joints.len();
            assert_eq!(n, 12, "{name}");
            assert_eq!(robot.file.legs.len(), 4, "{name}");
            assert_eq!(robot.file.default_joint_angles.len(), n, "{name}");
            assert!(matches!(robot.mjcf, Mjcf::BuiltIn { .. }));
        }
    }

    #[test]
    fn per_joint_figures_take_one_value_or_one_per_joint() {
        assert_eq!(PerJoint::All(2.0).per_joint(3, "f").unwrap(), vec![2.0; 3]);
        assert_eq!(
            PerJoint::Each(vec![1.0, 2.0, 3.0]).per_joint(3, "f").unwrap(),
            vec![1.0, 2.0, 3.0]
        );
        let err = PerJoint::Each(vec![1.0, 2.0]).per_joint(3, "env.motor.velocity_limit");
        let err = err.unwrap_err().to_string();
        assert!(err.contains("env.motor.velocity_limit") && err.contains('3'), "{err}");
    }

    #[test]
    fn a_robot_file_names_what_is_wrong_in_it() {
        let dir = crate::scratch::ScratchDir::new("robot-file-test").unwrap();
        let good = include_str!("../../robots/a1.toml");
        let path = dir.join("bot.toml");
        std::fs::write(&path, good.replace("kp = 20.0", "kp = 20.0\nstiffness = 3")).unwrap();
        let err = RobotSource::find(path.to_str().unwrap()).unwrap_err().to_string();
        assert!(err.contains("stiffness") && err.contains("bot.toml"), "{err}");

        let short = good.replace("velocity_limit = 21.0", "velocity_limit = [21.0, 21.0]");
        std::fs::write(&path, short).unwrap();
        let err = RobotSource::find(path.to_str().unwrap()).unwrap_err().to_string();
        assert!(err.contains("velocity_limit") && err.contains("12"), "{err}");

        std::fs::write(&path, good).unwrap();
        let found = RobotSource::find(path.to_str().unwrap()).unwrap();
        assert_eq!(found.mjcf, Mjcf::File(dir.join("a1.xml")));

        let err = RobotSource::find("spot").unwrap_err().to_string();
        assert!(err.contains("env.robot") && err.contains("a1, go2"), "{err}");
    }
}
