//! `modskill eval`: a run's skills rolled out and audited, in its training physics or beside
//! other physics (sim-to-sim), written into the run folder.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::eval::{
    bounds_description, comparison_markdown, field_scale, identity_pair, skill_transfers, transfer_csv,
    transfer_markdown, write_file, CoverageRow, EvalConfig, EvalError, EvaluatedSkills, OtherPhysics, RunObjective,
    SkillTransfer, TrainedPolicy, TransferSummary,
};

/// `eval` with `settle` seconds of zero action before each rollout, where given (`--settle`).
pub fn with_settle(mut eval: EvalConfig, settle: Option<f64>) -> Result<EvalConfig, EvalError> {
    if let Some(seconds) = settle {
        if !(seconds.is_finite() && seconds >= 0.0) {
            return Err(EvalError::Usage(format!(
                "--settle is {seconds}; expected a non-negative number of seconds"
            )));
        }
        eval.settle_s = seconds;
    }
    Ok(eval)
}

/// A coverage row as lines of text under `title`.
pub fn coverage_text(title: &str, row: &CoverageRow, eval: &EvalConfig) -> String {
    let mut text = format!("{title}; {}\n", bounds_description(eval));
    for field in row.fields(eval) {
        let unit = if field_scale(field.column) == 100.0 { "%" } else { "" };
        let _ = writeln!(text, "  {}: {:.1}{unit}", field.name, field.shown());
    }
    text
}

/// Where the evaluation of `run` goes: the run folder itself, `settle-<S>s/` for another settling
/// time, `sim2sim-<label>[-settle-<S>s]/` for other physics.
pub fn evaluation_folder(run: &Path, other: &OtherPhysics, settle: Option<f64>) -> PathBuf {
    let suffix = settle.map_or(String::new(), |seconds| format!("settle-{seconds}s"));
    match (other.is_empty(), suffix.as_str()) {
        (true, suffix) => run.join(suffix),
        (false, "") => run.join(format!("sim2sim-{}", other.label())),
        (false, suffix) => run.join(format!("sim2sim-{}-{suffix}", other.label())),
    }
}

/// Evaluates the run in `run` (in `other` physics too, unless it is empty), writes skills.md and
/// audit.csv (and comparison.md) into `evaluation_folder`, and returns what to print.
pub fn evaluate_run(run: &Path, other: &OtherPhysics, settle: Option<f64>, command: &str) -> Result<String, EvalError> {
    let policy = TrainedPolicy::load(run)?;
    let eval = with_settle(policy.config.eval.clone(), settle)?;
    let dir = evaluation_folder(run, other, settle);
    let trained = EvaluatedSkills::new(&policy, &policy.config.env, &eval)?;
    let title = format!("{} after {} iterations", run.display(), policy.iteration);
    let mut text = String::new();
    if other.is_empty() {
        let bounds = EvaluatedSkills::shared_bounds(&eval, [&trained]);
        text.push_str(&coverage_text(&title, &trained.coverage(&bounds, &eval), &eval));
        trained.write(&dir, &title, &eval)?;
        let _ = writeln!(text, "\n{}", trained.markdown(&title, &eval));
        let _ = writeln!(
            text,
            "written to {} and {}",
            dir.join("skills.md").display(),
            dir.join("audit.csv").display()
        );
        return Ok(text);
    }
    let elsewhere = evaluate_elsewhere(run, &policy, &trained, other, &eval, settle, command)?;
    let bounds = EvaluatedSkills::shared_bounds(&eval, [&trained, &elsewhere.skills]);
    for (which, skills) in [("training physics", &trained), ("other physics", &elsewhere.skills)] {
        let row = skills.coverage(&bounds, &eval);
        text.push_str(&coverage_text(
            &format!("{title}, {which} ({})", skills.physics),
            &row,
            &eval,
        ));
    }
    let _ = writeln!(text, "\n{}\nwritten to {}", elsewhere.comparison, dir.display());
    Ok(text)
}

/// A run's skills evaluated in other physics, beside its evaluation at home.
pub struct Elsewhere {
    pub skills: EvaluatedSkills,
    pub summary: TransferSummary,
    /// comparison.md's body: the physics side by side, then the transfer.
    pub comparison: String,
}

/// Evaluates the run in `run` (its policy `policy`, evaluated at home as `home`) in `other`
/// physics, and writes skills.md, audit.csv, comparison.md, transfer.csv and
/// transfer_summary.csv into its `evaluation_folder`.
pub fn evaluate_elsewhere(
    run: &Path,
    policy: &TrainedPolicy,
    home: &EvaluatedSkills,
    other: &OtherPhysics,
    eval: &EvalConfig,
    settle: Option<f64>,
    command: &str,
) -> Result<Elsewhere, EvalError> {
    let dir = evaluation_folder(run, other, settle);
    let title = format!("{} after {} iterations", run.display(), policy.iteration);
    let skills = EvaluatedSkills::new(policy, &other.env(&policy.config.env), eval)?;
    skills.write(&dir, &format!("{title}, sim-to-sim"), eval)?;
    let (transfers, summary) = transfer(run, policy, home, &skills)?;
    write_transfer(&dir, &transfers, &summary)?;
    let comparison = format!(
        "{}\n## Transfer\n\n{}",
        comparison_markdown(home, &skills),
        transfer_markdown(&transfers, &summary)
    );
    write_file(
        &dir.join("comparison.md"),
        &format!("# {title}: sim-to-sim\n\n- command: `{command}`\n{comparison}"),
    )?;
    Ok(Elsewhere {
        skills,
        summary,
        comparison,
    })
}

/// Each skill of `run` at home against `elsewhere`, and the run's summary row, with skill
/// identity from the run's own discriminators where its checkpoint keeps them.
pub fn transfer(
    run: &Path,
    policy: &TrainedPolicy,
    home: &EvaluatedSkills,
    elsewhere: &EvaluatedSkills,
) -> Result<(Vec<SkillTransfer>, TransferSummary), EvalError> {
    let transfers = skill_transfers(home, elsewhere);
    let steps = home.rollout_steps();
    let identity = RunObjective::load(run, policy)?.and_then(|objective| {
        identity_pair(
            &objective.identify(&home.trajectories, steps),
            &objective.identify(&elsewhere.trajectories, steps),
        )
    });
    let summary = TransferSummary::new(home, &transfers, identity);
    Ok((transfers, summary))
}

/// The files a run's transfer is kept in: `transfer.csv` (per skill) and `transfer_summary.csv`
/// (its one row, which the comparison and the ablation report read).
pub fn write_transfer(dir: &Path, transfers: &[SkillTransfer], summary: &TransferSummary) -> Result<(), EvalError> {
    write_file(&dir.join("transfer.csv"), &transfer_csv(transfers))?;
    write_file(
        &dir.join("transfer_summary.csv"),
        &format!("{}\n{}\n", TransferSummary::CSV_HEADER, summary.csv_row()),
    )
}
