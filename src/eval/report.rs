//! Turning skill rollouts into numbers: the coverage row of a run, the per-skill summary,
//! and a skill's trajectory as CSV.

use std::fmt::Write as _;
use std::path::Path;

use super::audit::SkillAudit;
use super::config::{CoverageBounds, EvalConfig};
use super::coverage::{coverage, joint_coverage, marginal_coverage, Bounds};
use super::files::write_file;
use super::locomotion::{moving_height_range, planar_cells, travel_directions, PLANAR_CELL_M, TRAVEL_SECTORS};
use super::rollout::{EvalError, SkillTrajectory};
use crate::envs::Robot;

/// A run's coverage figures (fractions in [0, 1], but for the locomotion metrics' counts and heights).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CoverageRow {
    /// The paper's metric over every sample of every skill (falling ones up to their fall).
    pub marginal: f64,
    /// The same, over the three dimensions of v, of ω and of g alone: where `marginal` comes from.
    pub by_group: [f64; 3],
    /// Mean occupied fraction of the 2-D projections v_x–v_y, v_x–ω_z, g_x–g_y.
    pub joint: f64,
    /// Fraction of skills whose trunk touched the ground within the rollout.
    pub fell: f64,
    /// The paper's metric over the skills that stayed up, after the first `transient_s`.
    pub upright_marginal: f64,
    pub upright_joint: f64,
    /// Fraction of skills the physics audit flagged (over-speed or torque-bound).
    pub flagged: f64,
    /// Fraction of skills that stay up with a mean world speed above `eval.moving_speed`.
    pub moving: f64,
    /// Fraction of skills that stay up with a net world speed above `eval.moving_speed`.
    pub travelling: f64,
    /// Distinct 0.5 × 0.5 m cells the trunk visited over all skills (`locomotion::planar_cells`).
    pub planar_cells: f64,
    /// Of the 8 directions, how many the travelling skills travel in.
    pub travel_directions: f64,
    /// The lowest and highest mean trunk height of the moving skills (m; 0 when none moves).
    pub moving_height: [f64; 2],
}

/// How many figures a coverage row has.
pub const COVERAGE_FIELDS: usize = 15;
/// Of them, the first ones: what coverage files written before the locomotion metrics hold.
pub const PAPER_COVERAGE_FIELDS: usize = 11;

/// One figure of a coverage row: its name in tables, its CSV column, its value.
pub struct CoverageField {
    pub name: String,
    pub column: &'static str,
    pub value: f64,
}

impl CoverageField {
    /// The value as tables show it: a fraction in percent, a count or a height as it is.
    pub fn shown(&self) -> f64 {
        field_scale(self.column) * self.value
    }

    pub fn decimals(&self) -> usize {
        field_decimals(self.column)
    }
}

/// The decimals a coverage column is shown with: heights to the millimetre, the rest to a tenth.
pub fn field_decimals(column: &str) -> usize {
    if column.ends_with("_m") {
        3
    } else {
        1
    }
}

/// What a coverage column's values are multiplied by in tables: 100 for fractions, 1 for the
/// locomotion metrics' counts and heights.
pub fn field_scale(column: &str) -> f64 {
    match column {
        "planar_cells" | "travel_directions" | "moving_height_min_m" | "moving_height_max_m" => 1.0,
        _ => 100.0,
    }
}

impl CoverageRow {
    /// Every figure of the row, named.
    pub fn fields(&self, eval: &EvalConfig) -> [CoverageField; COVERAGE_FIELDS] {
        let field = |name: String, column, value| CoverageField { name, column, value };
        let upright = |what: &str| format!("{what}, upright skills after {} s", eval.transient_s);
        [
            field("coverage (paper's metric)".into(), "coverage", self.marginal),
            field(
                "… of the linear-velocity dimensions".into(),
                "coverage_lin_vel",
                self.by_group[0],
            ),
            field(
                "… of the angular-velocity dimensions".into(),
                "coverage_ang_vel",
                self.by_group[1],
            ),
            field(
                "… of the gravity dimensions".into(),
                "coverage_gravity",
                self.by_group[2],
            ),
            field("joint coverage (2-D cells)".into(), "joint_coverage", self.joint),
            field("skills that fell".into(), "fell_fraction", self.fell),
            field(upright("coverage"), "upright_coverage", self.upright_marginal),
            field(upright("joint coverage"), "upright_joint_coverage", self.upright_joint),
            field(
                "skills flagged by the physics audit".into(),
                "flagged_fraction",
                self.flagged,
            ),
            field(
                format!(
                    "skills that move (stay up, mean world speed > {} m/s)",
                    eval.moving_speed
                ),
                "moving_fraction",
                self.moving,
            ),
            field(
                format!("… that travel (stay up, net world speed > {} m/s)", eval.moving_speed),
                "travelling_fraction",
                self.travelling,
            ),
            field(
                format!("planar coverage (distinct {PLANAR_CELL_M} m cells the trunk visited, all skills)"),
                "planar_cells",
                self.planar_cells,
            ),
            field(
                format!("directions of travel (of {TRAVEL_SECTORS} sectors, travelling skills)"),
                "travel_directions",
                self.travel_directions,
            ),
            field(
                "lowest mean trunk height of a moving skill (m)".into(),
                "moving_height_min_m",
                self.moving_height[0],
            ),
            field(
                "highest mean trunk height of a moving skill (m)".into(),
                "moving_height_max_m",
                self.moving_height[1],
            ),
        ]
    }
}

impl CoverageRow {
    /// The row whose `fields` have the values `v`, in their order (a CSV row read back).
    pub fn from_values(v: [f64; COVERAGE_FIELDS]) -> Self {
        Self {
            marginal: v[0],
            by_group: [v[1], v[2], v[3]],
            joint: v[4],
            fell: v[5],
            upright_marginal: v[6],
            upright_joint: v[7],
            flagged: v[8],
            moving: v[9],
            travelling: v[10],
            planar_cells: v[11],
            travel_directions: v[12],
            moving_height: [v[13], v[14]],
        }
    }
}

/// Every motion sample of every skill.
pub fn all_samples(trajectories: &[SkillTrajectory]) -> Vec<[f64; 9]> {
    trajectories.iter().flat_map(|t| t.motion.iter().copied()).collect()
}

/// The samples of the skills that never fell, after the transient.
pub fn upright_samples(trajectories: &[SkillTrajectory], transient_s: f64) -> Vec<[f64; 9]> {
    trajectories
        .iter()
        .filter(|t| t.fell_at.is_none())
        .flat_map(|t| t.motion_after(transient_s).iter().copied())
        .collect()
}

/// The normalization bounds of one table: shared by all its runs.
pub fn table_bounds(eval: &EvalConfig, runs: &[&[SkillTrajectory]]) -> Bounds {
    match eval.bounds {
        CoverageBounds::Fixed => Bounds::fixed(eval.fixed_lin_vel, eval.fixed_ang_vel),
        CoverageBounds::Union => {
            let samples: Vec<Vec<[f64; 9]>> = runs.iter().map(|r| all_samples(r)).collect();
            Bounds::union(samples.iter().map(|s| s.as_slice()))
        }
    }
}

pub fn bounds_description(eval: &EvalConfig) -> String {
    match eval.bounds {
        CoverageBounds::Union => "each dimension normalized by its min/max over the union of every run in this table \
            (the paper's normalization: the numbers compare within this table only)"
            .to_string(),
        CoverageBounds::Fixed => format!(
            "each dimension normalized by fixed physical bounds (±{} m/s, ±{} rad/s, ±1 for gravity), so the \
             numbers compare across tables",
            eval.fixed_lin_vel, eval.fixed_ang_vel
        ),
    }
}

pub fn coverage_row(
    trajectories: &[SkillTrajectory],
    audits: &[SkillAudit],
    bounds: &Bounds,
    eval: &EvalConfig,
) -> CoverageRow {
    let mean3 = |c: [f64; 3]| c.iter().sum::<f64>() / 3.0;
    let all = all_samples(trajectories);
    let upright = upright_samples(trajectories, eval.transient_s);
    let fraction = |n: usize| n as f64 / trajectories.len().max(1) as f64;
    let fell = fraction(trajectories.iter().filter(|t| t.fell_at.is_some()).count());
    let per_dimension = marginal_coverage(&all, bounds, eval.bins);
    CoverageRow {
        marginal: coverage(&all, bounds, eval.bins),
        by_group: std::array::from_fn(|g| per_dimension[3 * g..3 * g + 3].iter().sum::<f64>() / 3.0),
        joint: mean3(joint_coverage(&all, bounds, eval.bins)),
        fell,
        upright_marginal: coverage(&upright, bounds, eval.bins),
        upright_joint: mean3(joint_coverage(&upright, bounds, eval.bins)),
        flagged: fraction(audits.iter().filter(|a| !a.physics.flags.is_empty()).count()),
        moving: fraction(audits.iter().filter(|a| a.moves).count()),
        travelling: fraction(audits.iter().filter(|a| a.travels).count()),
        planar_cells: planar_cells(trajectories) as f64,
        travel_directions: travel_directions(trajectories, audits) as f64,
        moving_height: moving_height_range(audits),
    }
}

/// Per-skill behaviour: mean forward, lateral and yaw velocity, base height, tilt, and the
/// fraction of time each foot is on the ground.
pub fn skill_summary(trajectories: &[SkillTrajectory], legs: &[String]) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "| skill | v_x (m/s) | v_y (m/s) | ω_z (rad/s) | height (m) | tilt (°) | feet on ground {} | fell at (s) |",
        legs.join("/")
    );
    let _ = writeln!(md, "|---:|---:|---:|---:|---:|---:|---|---:|");
    for t in trajectories {
        let n = t.motion.len().max(1) as f64;
        let mean = |f: &dyn Fn(usize) -> f64| (0..t.motion.len()).map(f).sum::<f64>() / n;
        let tilt = mean(&|s| (-t.motion[s][8]).clamp(-1.0, 1.0).acos().to_degrees());
        let feet: Vec<String> = (0..legs.len())
            .map(|leg| format!("{:.2}", mean(&|s| (t.feet[s] >> leg & 1) as f64)))
            .collect();
        let _ = writeln!(
            md,
            "| {} | {:.2} | {:.2} | {:.2} | {:.3} | {:.1} | {} | {} |",
            t.skill,
            mean(&|s| t.motion[s][0]),
            mean(&|s| t.motion[s][1]),
            mean(&|s| t.motion[s][5]),
            mean(&|s| t.base_position[s][2]),
            tilt,
            feet.join(" / "),
            t.fell_at.map_or("–".to_string(), |f| format!("{f:.2}"))
        );
    }
    md
}

/// The columns `names` of a run's log.csv, row by row (None where a cell is empty).
pub fn read_log_columns(path: &Path, names: &[&str]) -> Result<Vec<Vec<Option<f64>>>, EvalError> {
    let bad = |message: String| EvalError::Policy {
        path: path.to_path_buf(),
        message,
    };
    let mut reader = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
    let headers = reader.headers().map_err(|e| bad(e.to_string()))?.clone();
    let columns: Vec<usize> = names
        .iter()
        .map(|name| {
            headers
                .iter()
                .position(|h| h == *name)
                .ok_or_else(|| bad(format!("no column `{name}`")))
        })
        .collect::<Result<_, _>>()?;
    reader
        .records()
        .map(|record| {
            let r = record.map_err(|e| bad(e.to_string()))?;
            Ok(columns
                .iter()
                .map(|&i| r.get(i).and_then(|v| v.parse::<f64>().ok()))
                .collect())
        })
        .collect()
}

/// The rollout's MuJoCo qpos with time, one row per policy step: what MuJoCo's viewer replays
/// (README, "Replaying a skill in MuJoCo's viewer").
pub fn write_qpos_csv(t: &SkillTrajectory, path: &Path) -> Result<(), EvalError> {
    let width = t.qpos.first().map_or(0, Vec::len);
    let mut out = String::from("time_s");
    for i in 0..width {
        let _ = write!(out, ",qpos_{i}");
    }
    out.push('\n');
    for (s, qpos) in t.qpos.iter().enumerate() {
        let _ = write!(out, "{:.2}", (s + 1) as f64 * t.dt);
        for v in qpos {
            let _ = write!(out, ",{v:.6}");
        }
        out.push('\n');
    }
    write_file(path, &out)
}

/// One skill's trajectory: time, base position, v, ω, g, joint angles, foot contacts; the
/// columns named by the robot's joints (without a `_joint` suffix) and legs.
pub fn write_trajectory_csv(t: &SkillTrajectory, robot: &Robot, path: &Path) -> Result<(), EvalError> {
    let io = |source| EvalError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut out = String::from("time_s,x,y,z,v_x,v_y,v_z,w_x,w_y,w_z,g_x,g_y,g_z");
    for joint in &robot.joints {
        let _ = write!(out, ",{}", joint.strip_suffix("_joint").unwrap_or(joint));
    }
    for leg in robot.leg_names() {
        let _ = write!(out, ",{leg}_contact");
    }
    out.push('\n');
    for s in 0..t.motion.len() {
        let _ = write!(out, "{:.2}", (s + 1) as f64 * t.dt);
        for v in t.base_position[s].iter().chain(&t.motion[s]).chain(&t.joint_pos[s]) {
            let _ = write!(out, ",{v:.5}");
        }
        for leg in 0..robot.legs.len() {
            let _ = write!(out, ",{}", t.feet[s] >> leg & 1);
        }
        out.push('\n');
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    std::fs::write(path, out).map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_qpos_csv_has_time_and_every_qpos_value_per_step() {
        let trajectory = SkillTrajectory {
            qpos: vec![vec![0.1, 0.2, 0.3], vec![0.4, 0.5, 0.6]],
            dt: 0.02,
            ..Default::default()
        };
        let dir = crate::scratch::ScratchDir::new("qpos-test").unwrap();
        let path = dir.join("qpos.csv");
        write_qpos_csv(&trajectory, &path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines,
            [
                "time_s,qpos_0,qpos_1,qpos_2",
                "0.02,0.100000,0.200000,0.300000",
                "0.04,0.400000,0.500000,0.600000"
            ]
        );
    }
}
