//! What becomes of a run's skills in another simulator: per skill whether it was kept, slowed,
//! changed, stopped or fell, how its height changed, and per run one summary row (the share of
//! moving skills kept, falls, the median speed ratio, skill identity there against at home).

use std::fmt::Write as _;
use std::path::Path;

use super::audit::SkillAudit;
use super::identity::mean_accuracy;
use super::skills::EvaluatedSkills;
use super::stats::median;

/// A moving skill's body-frame velocity (v_x, v_y, ω_z) counts as kept within 30 % of home's,
/// or, for slow components, within 0.1 m/s and 0.2 rad/s of it.
pub const KEPT_RELATIVE: f64 = 0.3;
pub const KEPT_ABSOLUTE: [f64; 3] = [0.1, 0.1, 0.2];

/// What became of one skill in the other simulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// It moves at home and there, with its body-frame velocity kept.
    Kept,
    /// It moves there, but its velocity is off by more than the tolerance, and slower.
    Slowed,
    /// It moves there, its velocity off by more than the tolerance, not slower: faster or
    /// in another direction.
    Changed,
    /// It moves at home, stays up there, and does not move.
    Stopped,
    /// Its trunk touched the ground there (whatever it did at home).
    Fell,
    /// It does not move at home (a pose, or it fell at home) and stays up there.
    NotAMover,
}

impl Outcome {
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Kept => "kept",
            Outcome::Slowed => "slowed",
            Outcome::Changed => "changed",
            Outcome::Stopped => "stopped",
            Outcome::Fell => "fell",
            Outcome::NotAMover => "not a mover",
        }
    }
}

/// One skill at home and there.
#[derive(Debug, Clone, PartialEq)]
pub struct SkillTransfer {
    pub skill: usize,
    pub outcome: Outcome,
    /// Mean body-frame (v_x, v_y, ω_z) at home and there.
    pub home_velocity: [f64; 3],
    pub there_velocity: [f64; 3],
    /// Mean world speed there / at home, for a skill that moves at home and stays up there.
    pub speed_ratio: Option<f64>,
    /// Mean trunk height there − at home (m).
    pub height_change: f64,
}

/// Whether `there` is within the tolerance of `home`, component by component.
pub fn velocity_kept(home: [f64; 3], there: [f64; 3]) -> bool {
    (0..3).all(|c| (there[c] - home[c]).abs() <= (KEPT_RELATIVE * home[c].abs()).max(KEPT_ABSOLUTE[c]))
}

/// What became of the skill audited `home` at home and `there` in the other simulator.
pub fn outcome(home: &SkillAudit, there: &SkillAudit, fell_there: bool) -> Outcome {
    match (home.moves, fell_there, there.moves) {
        (_, true, _) => Outcome::Fell,
        (false, false, _) => Outcome::NotAMover,
        (true, false, false) => Outcome::Stopped,
        (true, false, true) if velocity_kept(home.body_velocity, there.body_velocity) => Outcome::Kept,
        (true, false, true) if there.mean_speed < home.mean_speed => Outcome::Slowed,
        (true, false, true) => Outcome::Changed,
    }
}

/// Each skill of `home` against the same skill in `there`.
pub fn skill_transfers(home: &EvaluatedSkills, there: &EvaluatedSkills) -> Vec<SkillTransfer> {
    let rows = home.audits.iter().zip(&there.audits).zip(&there.trajectories);
    rows.map(|((h, t), t_traj)| {
        let fell = t_traj.fell_at.is_some();
        SkillTransfer {
            skill: h.skill,
            outcome: outcome(h, t, fell),
            home_velocity: h.body_velocity,
            there_velocity: t.body_velocity,
            speed_ratio: (h.moves && !fell).then(|| t.mean_speed / h.mean_speed),
            height_change: t.mean_height - h.mean_height,
        }
    })
    .collect()
}

/// A run's transfer in one row.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferSummary {
    pub skills: usize,
    pub moving_home: usize,
    pub kept: usize,
    pub slowed: usize,
    pub changed: usize,
    pub stopped: usize,
    /// Skills that fell there, of all skills, and at home.
    pub fell: usize,
    pub fell_home: usize,
    pub median_speed_ratio: Option<f64>,
    pub median_height_change: Option<f64>,
    /// The mean accuracy of the run's discriminators at home and there (none without a checkpoint).
    pub identity_home: Option<f64>,
    pub identity_there: Option<f64>,
}

impl TransferSummary {
    pub fn new(home: &EvaluatedSkills, transfers: &[SkillTransfer], identity: Option<(f64, f64)>) -> Self {
        let count = |o: Outcome| transfers.iter().filter(|t| t.outcome == o).count();
        let ratios: Vec<f64> = transfers.iter().filter_map(|t| t.speed_ratio).collect();
        let heights: Vec<f64> = transfers.iter().map(|t| t.height_change).collect();
        Self {
            skills: transfers.len(),
            moving_home: home.audits.iter().filter(|a| a.moves).count(),
            kept: count(Outcome::Kept),
            slowed: count(Outcome::Slowed),
            changed: count(Outcome::Changed),
            stopped: count(Outcome::Stopped),
            fell: count(Outcome::Fell),
            fell_home: home.trajectories.iter().filter(|t| t.fell_at.is_some()).count(),
            median_speed_ratio: median(&ratios),
            median_height_change: median(&heights),
            identity_home: identity.map(|(h, _)| h),
            identity_there: identity.map(|(_, t)| t),
        }
    }

    /// The share of the skills that move at home kept there (none when none moves at home).
    pub fn kept_share(&self) -> Option<f64> {
        (self.moving_home > 0).then(|| self.kept as f64 / self.moving_home as f64)
    }

    /// The share of all skills kept, slowed, changed, stopped, fell, and not a mover at home.
    pub fn outcome_shares(&self) -> [f64; 6] {
        let movers = self.kept + self.slowed + self.changed + self.stopped + self.fell;
        let counts = [
            self.kept,
            self.slowed,
            self.changed,
            self.stopped,
            self.fell,
            self.skills.saturating_sub(movers),
        ];
        counts.map(|c| c as f64 / self.skills.max(1) as f64)
    }

    pub fn identity_ratio(&self) -> Option<f64> {
        match (self.identity_home, self.identity_there) {
            (Some(h), Some(t)) if h > 0.0 => Some(t / h),
            _ => None,
        }
    }

    /// The summary's CSV columns; `csv_row` writes them in this order.
    pub const CSV_HEADER: &'static str = "skills,moving_home,kept,slowed,changed,stopped,fell,fell_home,kept_share,\
median_speed_ratio,median_height_change_m,identity_home,identity_there,identity_ratio";

    pub fn csv_row(&self) -> String {
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.4}"));
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            self.skills,
            self.moving_home,
            self.kept,
            self.slowed,
            self.changed,
            self.stopped,
            self.fell,
            self.fell_home,
            opt(self.kept_share()),
            opt(self.median_speed_ratio),
            opt(self.median_height_change),
            opt(self.identity_home),
            opt(self.identity_there),
            opt(self.identity_ratio())
        )
    }

    /// One line of prose for a reader.
    pub fn sentence(&self) -> String {
        let pct = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{:.0} %", 100.0 * v));
        let identity = match (self.identity_home, self.identity_there) {
            (Some(h), Some(t)) => format!(
                "the run's discriminators tell the skills apart at {} there against {} at home (ratio {:.2})",
                pct(Some(t)),
                pct(Some(h)),
                t / h.max(f64::MIN_POSITIVE)
            ),
            _ => "skill identity: none (no checkpoint.bin of this modskill's format beside policy.bin to restore the \
                  discriminators from)"
                .into(),
        };
        format!(
            "Of {} skills, {} move at home; of those, {} kept ({}), {} slowed, {} changed, {} stopped; {} of all fell \
             there ({} at home); median speed ratio {}, median height change {}; {identity}.",
            self.skills,
            self.moving_home,
            self.kept,
            pct(self.kept_share()),
            self.slowed,
            self.changed,
            self.stopped,
            self.fell,
            self.fell_home,
            self.median_speed_ratio.map_or("–".into(), |r| format!("{r:.2}")),
            self.median_height_change.map_or("–".into(), |h| format!("{:+.3} m", h)),
        )
    }
}

impl TransferSummary {
    /// The summary `csv_row` wrote under `CSV_HEADER`, read back; none if the text is not one.
    pub fn from_csv(text: &str) -> Option<Self> {
        let mut lines = text.lines();
        let (header, row) = (lines.next()?, lines.next()?);
        if header != Self::CSV_HEADER {
            return None;
        }
        let cells: Vec<&str> = row.split(',').collect();
        let count = |i: usize| cells.get(i)?.parse::<usize>().ok();
        let value = |i: usize| cells.get(i).and_then(|c| c.parse::<f64>().ok());
        Some(Self {
            skills: count(0)?,
            moving_home: count(1)?,
            kept: count(2)?,
            slowed: count(3)?,
            changed: count(4)?,
            stopped: count(5)?,
            fell: count(6)?,
            fell_home: count(7)?,
            median_speed_ratio: value(9),
            median_height_change: value(10),
            identity_home: value(11),
            identity_there: value(12),
        })
    }
}

/// The transfer summaries a run folder keeps (`sim2sim-<label>/transfer_summary.csv`, written by
/// `eval --model …` or `compare --transfer …`), by label, in the order of their labels.
pub fn read_transfer_summaries(run: &Path) -> Vec<(String, TransferSummary)> {
    let Ok(entries) = std::fs::read_dir(run) else {
        return Vec::new();
    };
    let mut found: Vec<(String, TransferSummary)> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let label = name.strip_prefix("sim2sim-")?.to_string();
            let text = std::fs::read_to_string(e.path().join("transfer_summary.csv")).ok()?;
            Some((label, TransferSummary::from_csv(&text)?))
        })
        .collect();
    found.sort_by(|a, b| a.0.cmp(&b.0));
    found
}

/// A row of a run's transfer in the comparison and coverage tables.
pub struct TransferRow {
    pub name: &'static str,
    pub value: fn(&TransferSummary) -> Option<f64>,
}

/// The transfer rows of every comparison and coverage table, in their order.
pub const TRANSFER_ROWS: [TransferRow; 5] = [
    TransferRow {
        name: "moving skills kept (share)",
        value: TransferSummary::kept_share,
    },
    TransferRow {
        name: "skills that fell there",
        value: |s| Some(s.fell as f64),
    },
    TransferRow {
        name: "median speed there / home",
        value: |s| s.median_speed_ratio,
    },
    TransferRow {
        name: "median height change (m)",
        value: |s| s.median_height_change,
    },
    TransferRow {
        name: "skill identity there / home",
        value: TransferSummary::identity_ratio,
    },
];

/// The per-skill transfer table, then the summary sentence.
pub fn transfer_markdown(transfers: &[SkillTransfer], summary: &TransferSummary) -> String {
    let mut md = String::from(
        "| skill | outcome | body v_x, v_y (m/s), ω_z (rad/s) at home | there | speed there / home | height change (m) |\n\
         |---:|---|---|---|---:|---:|\n",
    );
    let v = |v: [f64; 3]| format!("{:+.2}, {:+.2}, {:+.2}", v[0], v[1], v[2]);
    for t in transfers {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {:+.3} |",
            t.skill,
            t.outcome.name(),
            v(t.home_velocity),
            v(t.there_velocity),
            t.speed_ratio.map_or("–".into(), |r| format!("{r:.2}")),
            t.height_change
        );
    }
    let _ = writeln!(
        md,
        "\nKept: moves at home and there with each of (v_x, v_y, ω_z) within {:.0} % of home's or within {} m/s, {} \
         m/s, {} rad/s. {}",
        100.0 * KEPT_RELATIVE,
        KEPT_ABSOLUTE[0],
        KEPT_ABSOLUTE[1],
        KEPT_ABSOLUTE[2],
        summary.sentence()
    );
    md
}

/// transfer.csv: one row per skill.
pub fn transfer_csv(transfers: &[SkillTransfer]) -> String {
    let mut csv =
        String::from("skill,outcome,home_vx,home_vy,home_wz,there_vx,there_vy,there_wz,speed_ratio,height_change_m\n");
    for t in transfers {
        let [a, b, c] = t.home_velocity;
        let [d, e, f] = t.there_velocity;
        let _ = writeln!(
            csv,
            "{},{},{a:.4},{b:.4},{c:.4},{d:.4},{e:.4},{f:.4},{},{:.4}",
            t.skill,
            t.outcome.name(),
            t.speed_ratio.map_or(String::new(), |r| format!("{r:.4}")),
            t.height_change
        );
    }
    csv
}

/// The identity pair (home, there) from two classifications, where both have any.
pub fn identity_pair(home: &[(String, f64)], there: &[(String, f64)]) -> Option<(f64, f64)> {
    Some((mean_accuracy(home)?, mean_accuracy(there)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mover(body_velocity: [f64; 3], mean_speed: f64) -> SkillAudit {
        SkillAudit {
            moves: true,
            body_velocity,
            mean_speed,
            ..SkillAudit::default()
        }
    }

    #[test]
    fn kept_is_within_thirty_percent_or_the_slow_floor() {
        assert!(velocity_kept([1.0, 0.0, 0.0], [0.75, 0.05, -0.15]));
        assert!(!velocity_kept([1.0, 0.0, 0.0], [0.65, 0.0, 0.0]), "35 % slower");
        assert!(
            velocity_kept([0.05, 0.0, 0.0], [0.14, 0.0, 0.0]),
            "slow: 0.09 m/s off is within 0.1"
        );
        assert!(!velocity_kept([0.05, 0.0, 0.0], [0.16, 0.0, 0.0]));
        assert!(
            !velocity_kept([0.0, 0.0, 1.0], [0.0, 0.0, -1.0]),
            "turning the other way"
        );
        assert!(velocity_kept([0.0, 0.0, 1.0], [0.0, 0.0, 1.25]));
    }

    #[test]
    fn a_summary_reads_back_as_written() {
        let summary = TransferSummary {
            skills: 16,
            moving_home: 10,
            kept: 6,
            slowed: 2,
            changed: 1,
            stopped: 1,
            fell: 3,
            fell_home: 0,
            median_speed_ratio: Some(0.8125),
            median_height_change: Some(-0.0125),
            identity_home: None,
            identity_there: None,
        };
        let text = format!("{}\n{}\n", TransferSummary::CSV_HEADER, summary.csv_row());
        assert_eq!(TransferSummary::from_csv(&text), Some(summary));
        assert_eq!(TransferSummary::from_csv("skills\n16\n"), None);
    }

    #[test]
    fn outcomes_follow_their_definitions() {
        let home = mover([-1.0, 0.0, 0.2], 1.0);
        assert_eq!(outcome(&home, &mover([-0.9, 0.1, 0.1], 0.9), false), Outcome::Kept);
        assert_eq!(outcome(&home, &mover([-0.3, 0.0, 0.2], 0.3), false), Outcome::Slowed);
        assert_eq!(
            outcome(&home, &mover([1.0, 0.0, 0.2], 1.0), false),
            Outcome::Changed,
            "reversed"
        );
        assert_eq!(outcome(&home, &SkillAudit::default(), false), Outcome::Stopped);
        assert_eq!(outcome(&home, &mover([-1.0, 0.0, 0.2], 1.0), true), Outcome::Fell);
        let pose = SkillAudit::default();
        assert_eq!(outcome(&pose, &mover([1.0, 0.0, 0.0], 1.0), false), Outcome::NotAMover);
        assert_eq!(outcome(&pose, &pose, true), Outcome::Fell);
    }
}
