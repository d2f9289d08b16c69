//! A trained run's skills, rolled out and audited: what `eval`, the ablation report and the
//! sim-to-sim comparison all start from.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::audit::{
    audit_csv, audit_limits, audit_markdown, audit_skill, flags_text, per_joint_text, AuditLimits, SkillAudit,
};
use super::config::EvalConfig;
use super::coverage::Bounds;
use super::files::write_file;
use super::report::{coverage_row, skill_summary, table_bounds, CoverageRow};
use super::rollout::{rollout_skills_in, EvalError, SkillTrajectory, TrainedPolicy};
use crate::envs::{ContactConfig, EnvConfig, FrictionCone, Robot, RobotEnvError, RobotModel};
use mujoco_rs::mujoco_c::mjtCone;

/// Every skill of a run rolled out in one env, with its physics audit.
pub struct EvaluatedSkills {
    /// Which physics the skills ran in, for headers ("the training model", a file, …).
    pub physics: String,
    /// The env the skills ran in, and its robot.
    pub env: EnvConfig,
    pub robot: Robot,
    pub trajectories: Vec<SkillTrajectory>,
    pub audits: Vec<SkillAudit>,
    pub limits: AuditLimits,
    /// The rollouts' length in seconds (eval.seconds).
    pub eval_seconds: f64,
}

impl EvaluatedSkills {
    /// Rolls out every skill of `policy` in `env` and audits each.
    pub fn new(policy: &TrainedPolicy, env: &EnvConfig, eval: &EvalConfig) -> Result<Self, EvalError> {
        let count = policy.config.skills.count;
        if eval.skills > count {
            return Err(EvalError::Usage(format!(
                "eval.skills = {} but the run has only {count} skills (skills.count)",
                eval.skills
            )));
        }
        let evaluated = if eval.skills == 0 { count } else { eval.skills };
        let skills: Vec<usize> = (0..evaluated).collect();
        let trajectories = rollout_skills_in(policy, env, &skills, eval)?;
        let robot = env.robot()?;
        let model = RobotModel::for_config(&robot, env).map_err(RobotEnvError::from)?;
        let limits = audit_limits(env, &robot, &model, eval);
        let audits = trajectories.iter().map(|t| audit_skill(t, &limits)).collect();
        Ok(Self {
            physics: physics_description(env, &robot, &model),
            env: env.clone(),
            robot,
            trajectories,
            audits,
            limits,
            eval_seconds: eval.seconds,
        })
    }

    /// The policy steps of a whole rollout (one that does not fall).
    pub fn rollout_steps(&self) -> usize {
        (self.eval_seconds / self.env.policy_dt()).round() as usize
    }

    /// Coverage bounds shared by every run in `runs` (the paper's normalization, or fixed).
    pub fn shared_bounds<'a>(eval: &EvalConfig, runs: impl IntoIterator<Item = &'a EvaluatedSkills>) -> Bounds {
        let trajectories: Vec<&[SkillTrajectory]> = runs.into_iter().map(|r| r.trajectories.as_slice()).collect();
        table_bounds(eval, &trajectories)
    }

    /// This run's coverage row under `bounds`.
    pub fn coverage(&self, bounds: &Bounds, eval: &EvalConfig) -> CoverageRow {
        coverage_row(&self.trajectories, &self.audits, bounds, eval)
    }

    /// skills.md: what each skill does, then its physics audit.
    pub fn markdown(&self, title: &str, eval: &EvalConfig) -> String {
        format!(
            "# {title}: what each skill does ({} s {}, {})\n\n{}\n{}",
            eval.seconds,
            eval.start(),
            self.physics,
            skill_summary(&self.trajectories, &self.limits.legs),
            audit_markdown(&self.audits, &self.limits)
        )
    }

    /// Writes skills.md and audit.csv into `dir`.
    pub fn write(&self, dir: &Path, title: &str, eval: &EvalConfig) -> Result<(), EvalError> {
        std::fs::create_dir_all(dir).map_err(|source| EvalError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        write_file(&dir.join("skills.md"), &self.markdown(title, eval))?;
        write_file(&dir.join("audit.csv"), &audit_csv(&self.audits, &self.limits.legs))
    }
}

/// The physics a rollout ran in, as the model was actually simulated.
fn physics_description(env: &EnvConfig, robot: &Robot, loaded: &RobotModel) -> String {
    let model = loaded.origin.clone();
    let m = &loaded.model;
    let dofs = &loaded.joint_dof_adr;
    let mean = |values: &[f64]| dofs.iter().map(|&d| values[d]).sum::<f64>() / dofs.len() as f64;
    let cone = if m.opt().cone == mjtCone::mjCONE_ELLIPTIC as i32 {
        "elliptic"
    } else {
        "pyramidal"
    };
    format!(
        "{model}, {:?} motors (v_max {} rad/s, τ_sat {} N·m), joint damping {:.2} N·m·s/rad and frictionloss {:.2} N·m \
         (leg mean), {cone} cone, impratio {}",
        env.motor.kind,
        per_joint_text(&robot.motors.iter().map(|m| m.velocity_limit).collect::<Vec<_>>()),
        per_joint_text(&robot.motors.iter().map(|m| m.saturation_effort).collect::<Vec<_>>()),
        mean(m.dof_damping()),
        mean(m.dof_frictionloss()),
        m.opt().impratio
    )
}

fn per_foot_mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}

/// Physics other than the training run's, for a sim-to-sim evaluation: another MJCF (with its
/// own joint damping, friction and contact settings) and/or other contact settings.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OtherPhysics {
    pub model: Option<PathBuf>,
    pub cone: Option<FrictionCone>,
    pub impratio: Option<f64>,
}

impl OtherPhysics {
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// The training env with this physics swapped in. A model file brings its own passive
    /// joint damping, friction loss and contact settings: the training config's overrides of
    /// those are dropped, so the other model is simulated as its file says.
    pub fn env(&self, trained: &EnvConfig) -> EnvConfig {
        let mut env = trained.clone();
        if let Some(model) = &self.model {
            env.model = Some(model.clone());
            env.motor.joint_damping = None;
            env.motor.joint_frictionloss = None;
            env.contact = ContactConfig::default();
        }
        if self.cone.is_some() {
            env.contact.cone = self.cone;
        }
        if self.impratio.is_some() {
            env.contact.impratio = self.impratio;
        }
        env
    }

    /// Physics written as `model=FILE,cone=elliptic,impratio=100` (any of the three keys, at
    /// least one): what `compare --transfer` takes.
    pub fn parse(spec: &str) -> Result<Self, EvalError> {
        let bad = |why: String| {
            EvalError::Usage(format!(
                "--transfer {spec:?}: {why}; expected key=value pairs joined by commas, the keys model (an MJCF \
                 file), cone (pyramidal or elliptic) and impratio (a number ≥ 1)"
            ))
        };
        let mut other = Self::default();
        for pair in spec.split(',').filter(|p| !p.trim().is_empty()) {
            let (key, value) = pair
                .split_once('=')
                .ok_or_else(|| bad(format!("{pair:?} has no `=`")))?;
            match key.trim() {
                "model" => other.model = Some(PathBuf::from(value.trim())),
                "cone" => {
                    other.cone = Some(match value.trim() {
                        "pyramidal" => FrictionCone::Pyramidal,
                        "elliptic" => FrictionCone::Elliptic,
                        v => return Err(bad(format!("cone {v:?} is neither pyramidal nor elliptic"))),
                    })
                }
                "impratio" => {
                    let r: f64 = value
                        .trim()
                        .parse()
                        .map_err(|_| bad(format!("impratio {value:?} is not a number")))?;
                    if !(r.is_finite() && r >= 1.0) {
                        return Err(bad(format!("impratio {r} is below 1")));
                    }
                    other.impratio = Some(r);
                }
                k => return Err(bad(format!("unknown key {k:?}"))),
            }
        }
        if other.is_empty() {
            return Err(bad("it names no physics".into()));
        }
        Ok(other)
    }

    /// A folder name for this physics: the model's file stem and the contact settings.
    pub fn label(&self) -> String {
        let mut parts = Vec::new();
        if let Some(model) = &self.model {
            let stem = model
                .file_stem()
                .map_or("model".into(), |s| s.to_string_lossy().into_owned());
            parts.push(stem.replace(|c: char| !c.is_ascii_alphanumeric() && c != '-', "_"));
        }
        if let Some(cone) = self.cone {
            parts.push(format!("{cone:?}").to_lowercase());
        }
        if let Some(r) = self.impratio {
            parts.push(format!("impratio{r}"));
        }
        parts.join("-")
    }
}

/// Per skill, the training physics beside the other: net world speed, height, fall, flags.
pub fn comparison_markdown(trained: &EvaluatedSkills, other: &EvaluatedSkills) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "- trained in: {}\n- evaluated in: {}\n",
        trained.physics, other.physics
    );
    let _ = writeln!(
        md,
        "| skill | net world speed (m/s) trained / other | mean world speed (m/s) trained / other | body v_x (m/s) trained / other | height (m) trained / other \
         | fell at (s) trained / other | joint speed p95 (rad/s) trained / other | steps/s per foot trained / other \
         | flags trained / other |"
    );
    let _ = writeln!(md, "|---:|---|---|---|---|---|---|---|---|");
    let fell = |t: &SkillTrajectory| t.fell_at.map_or("–".to_string(), |f| format!("{f:.2}"));
    let rows = trained.trajectories.iter().zip(&trained.audits);
    for ((t, a), (u, b)) in rows.zip(other.trajectories.iter().zip(&other.audits)) {
        let _ = writeln!(
            md,
            "| {} | {:.2} / {:.2} | {:.2} / {:.2} | {:.2} / {:.2} | {:.3} / {:.3} | {} / {} | {:.1} / {:.1} | {:.1} / {:.1} | {} / {} |",
            t.skill,
            a.net_speed,
            b.net_speed,
            a.mean_speed,
            b.mean_speed,
            a.body_velocity[0],
            b.body_velocity[0],
            a.mean_height,
            b.mean_height,
            fell(t),
            fell(u),
            a.physics.joint_speed_p95,
            b.physics.joint_speed_p95,
            per_foot_mean(&a.physics.step_frequency),
            per_foot_mean(&b.physics.step_frequency),
            flags_text(a),
            flags_text(b)
        );
    }
    let n = trained.trajectories.len();
    let fell_count = |e: &EvaluatedSkills| e.trajectories.iter().filter(|t| t.fell_at.is_some()).count();
    let flagged = |e: &EvaluatedSkills| e.audits.iter().filter(|a| !a.physics.flags.is_empty()).count();
    let moving = |e: &EvaluatedSkills| e.audits.iter().filter(|a| a.moves).count();
    let travelling = |e: &EvaluatedSkills| e.audits.iter().filter(|a| a.travels).count();
    let _ = writeln!(
        md,
        "\nOf {n} skills, trained / other physics: {} / {} fell, {} / {} flagged, {} / {} move, {} / {} travel.",
        fell_count(trained),
        fell_count(other),
        flagged(trained),
        flagged(other),
        moving(trained),
        moving(other),
        travelling(trained),
        travelling(other)
    );
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transfer_physics_parse_from_key_value_pairs() {
        let other = OtherPhysics::parse("model=menagerie/scene.xml, cone=elliptic").unwrap();
        assert_eq!(other.model, Some(PathBuf::from("menagerie/scene.xml")));
        assert_eq!(other.cone, Some(FrictionCone::Elliptic));
        assert_eq!(OtherPhysics::parse("impratio=100").unwrap().impratio, Some(100.0));
        for (spec, named) in [
            ("cone=round", "round"),
            ("friction=2", "friction"),
            ("impratio=0.5", "below 1"),
            ("", "names no physics"),
            ("model", "no `=`"),
        ] {
            let err = OtherPhysics::parse(spec).unwrap_err().to_string();
            assert!(err.contains(named), "{spec}: {err}");
        }
    }
}
