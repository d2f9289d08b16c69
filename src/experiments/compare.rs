//! `modskill compare`: any set of trained runs side by side under shared coverage bounds, with
//! their physics audits and the balance of their rewards at the end of training. What the
//! reward-scale study (and a researcher's own variants) is read from.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::coverage_curves::{coverage_over_training, coverage_panels, CoveragePoint};
use super::evaluate::evaluate_elsewhere;
use super::variants::by_variant;
use crate::algo::RunDir;
use crate::envs::REWARD_TERMS;
use crate::eval::write_file;
use crate::eval::Bounds;
use crate::eval::EvalConfig;
use crate::eval::EvaluatedSkills;
use crate::eval::{bounds_description, field_scale, read_log_columns, CoverageRow};
use crate::eval::{difference, SeedStats};
use crate::eval::{EvalError, TrainedPolicy};
use crate::eval::{OtherPhysics, SkillAudit, TransferSummary, MIN_SWING_S, TRANSFER_ROWS};
use crate::publish::{plot_panels, plot_transfer_outcomes, seed_table_header, variant_label, Curve, OutcomeBar, Panel};

/// The last logged values of a run that say how its reward was made up.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RewardBalance {
    /// Per episode, in the units the trainer optimized (ω^S r^S, scaled as configured).
    pub skill: f64,
    /// Per episode, the sum of the weighted Table I terms (negative).
    pub regularization: f64,
    pub episode_length: f64,
}

/// The mean over the last `window` logged iterations of each quantity.
pub fn reward_balance(log: &Path, window: usize) -> Result<RewardBalance, EvalError> {
    let terms: Vec<String> = REWARD_TERMS.iter().map(|t| format!("episode_{t}")).collect();
    let mut names = vec!["episode_skill_reward", "episode_length"];
    names.extend(terms.iter().map(String::as_str));
    let rows = read_log_columns(log, &names)?;
    let tail = &rows[rows.len().saturating_sub(window)..];
    let mean = |f: &dyn Fn(&[Option<f64>]) -> Option<f64>| {
        let values: Vec<f64> = tail.iter().filter_map(|r| f(r)).collect();
        values.iter().sum::<f64>() / values.len().max(1) as f64
    };
    Ok(RewardBalance {
        skill: mean(&|r| r[0]),
        episode_length: mean(&|r| r[1]),
        regularization: mean(&|r| r[2..].iter().copied().sum()),
    })
}

/// Coverage (and transfer) as mean ± std over each variant's seeds, when some variant has more
/// than one; then each other variant's difference to the first with Welch's interval, resolved
/// where the interval excludes 0.
fn over_seeds_markdown(runs: &[ComparedRun], others: &[OtherPhysics], bounds: &Bounds, eval: &EvalConfig) -> String {
    let groups = by_variant(runs, |r| &r.dir);
    if groups.iter().all(|(_, members)| members.len() < 2) {
        return String::new();
    }
    // Each row: its name, its decimals, and per group the values of its runs (coverage in %).
    let mut rows: Vec<(String, usize, Vec<Vec<f64>>)> = Vec::new();
    let coverage: Vec<Vec<CoverageRow>> = groups
        .iter()
        .map(|(_, members)| members.iter().map(|r| r.skills.coverage(bounds, eval)).collect())
        .collect();
    let fields = CoverageRow::default().fields(eval);
    for (m, field) in fields.iter().enumerate() {
        let values = coverage
            .iter()
            .map(|rows| rows.iter().map(|row| row.fields(eval)[m].shown()).collect())
            .collect();
        rows.push((field.name.clone(), field.decimals(), values));
    }
    for (o, other) in others.iter().enumerate() {
        for row in TRANSFER_ROWS {
            let values = groups
                .iter()
                .map(|(_, members)| members.iter().filter_map(|r| (row.value)(&r.transfer[o])).collect())
                .collect();
            rows.push((format!("→ {}: {}", other.label(), row.name), 2, values));
        }
    }
    let cell = |values: &[f64], decimals: usize| match values.len() {
        0 => "–".to_string(),
        _ => SeedStats::of(values).cell(decimals),
    };
    let mut md = String::from("\n### Over seeds (runs grouped by folder name without `-seed<N>`)\n\n");
    let names: Vec<&str> = groups.iter().map(|(v, _)| v.as_str()).collect();
    md.push_str(&seed_table_header(&names));
    for (name, decimals, values) in &rows {
        let cells: Vec<String> = values.iter().map(|v| cell(v, *decimals)).collect();
        let _ = writeln!(md, "| {name} | {} |", cells.join(" | "));
    }
    if groups.len() < 2 {
        return md;
    }
    let _ = writeln!(
        md,
        "\n### Difference to {} (mean of the other − mean of {}, Welch's 95 % interval; resolved where it excludes 0)\n",
        names[0], names[0]
    );
    let _ = writeln!(md, "| | {} |", names[1..].join(" | "));
    let _ = writeln!(
        md,
        "|---|{}|",
        names[1..].iter().map(|_| "---:").collect::<Vec<_>>().join("|")
    );
    for (name, decimals, values) in &rows {
        let d = *decimals;
        let cells: Vec<String> = values[1..]
            .iter()
            .map(|theirs| match difference(theirs, &values[0]) {
                (_, _) if theirs.is_empty() || values[0].is_empty() => "–".to_string(),
                (diff, Some((lo, hi))) => {
                    let verdict = match (lo, hi) {
                        (0.0, 0.0) => "no difference",
                        _ if lo > 0.0 || hi < 0.0 => "resolved",
                        _ => "inconclusive",
                    };
                    format!("{diff:+.d$} [{lo:+.d$}, {hi:+.d$}] {verdict}")
                }
                (diff, None) => format!("{diff:+.d$} (one seed)"),
            })
            .collect();
        let _ = writeln!(md, "| {name} | {} |", cells.join(" | "));
    }
    md
}

/// The runs' reward curves (episode return above, episode skill reward below), one curve per
/// variant: the mean over its seeds with their range as a band. Written to `stem`.png and .svg.
pub fn plot_reward_curves(dirs: &[PathBuf], stem: &Path) -> Result<(), EvalError> {
    let groups = by_variant(dirs, |d| d.as_path());
    let mut logs = Vec::new();
    for (variant, members) in &groups {
        let mut seeds = Vec::new();
        for dir in members {
            let rows = read_log_columns(
                &RunDir::new(dir).log(),
                &["iteration", "episode_return", "episode_skill_reward"],
            )?;
            seeds.push(rows);
        }
        logs.push((variant.clone(), seeds));
    }
    let curves = |column: usize| -> Vec<Curve> {
        logs.iter()
            .map(|(variant, seeds)| {
                let series: Vec<Vec<(f64, f64)>> = seeds
                    .iter()
                    .map(|rows| rows.iter().filter_map(|r| Some((r[0]?, r[column]?))).collect())
                    .collect();
                Curve::over_seeds(variant, &series)
            })
            .collect()
    };
    let panels = [
        Panel {
            title: "Full episode reward".into(),
            x_label: "training iteration".into(),
            y_label: "episode return (sum of r per episode)".into(),
            curves: curves(1),
        },
        Panel {
            title: "Skill reward".into(),
            x_label: "training iteration".into(),
            y_label: "episode sum of ω^S r^S".into(),
            curves: curves(2),
        },
    ];
    plot_panels(stem, &panels, (900, 900)).map_err(EvalError::Usage)
}

/// A run given twice (under any spelling of its path) would count as two seeds of one variant.
fn refuse_repeated_runs(dirs: &[PathBuf]) -> Result<(), EvalError> {
    let mut seen: Vec<(PathBuf, &PathBuf)> = Vec::new();
    for dir in dirs {
        let canonical = dir.canonicalize().map_err(|source| EvalError::Io {
            path: dir.clone(),
            source,
        })?;
        if let Some((_, first)) = seen.iter().find(|(c, _)| *c == canonical) {
            return Err(EvalError::Usage(format!(
                "--run {} and --run {} are the same run: give each run once",
                first.display(),
                dir.display()
            )));
        }
        seen.push((canonical, dir));
    }
    Ok(())
}

/// One run of a comparison.
pub struct ComparedRun {
    pub label: String,
    pub dir: PathBuf,
    pub iterations: usize,
    /// Whether this is the run's own evaluation: every skill (not only the first `eval.skills`),
    /// under the run's own [eval] settings. Only then are its skills.md and audit.csv rewritten.
    pub own_evaluation: bool,
    pub skills: EvaluatedSkills,
    pub balance: RewardBalance,
    /// Its transfer to each of the comparison's other physics, in their order.
    pub transfer: Vec<TransferSummary>,
}

/// A comparison of runs, measured.
pub struct ComparedRuns {
    pub markdown: String,
    /// Coverage over training under the comparison's bounds, each variant's seeds as one curve;
    /// none when no run kept snapshots.
    pub coverage_panels: Option<[Panel; 2]>,
    /// For each other physics and variant, its skills' outcomes there (mean over its seeds).
    pub transfer_bars: Vec<OutcomeBar>,
}

/// `modskill compare`: compares `runs` under `eval`, writes the table to `out` and its figures beside
/// it (`<out>-rewards.png`, and `<out>-coverage.png` where the runs kept snapshots), and returns
/// what to print.
pub fn compare_into(
    runs: &[PathBuf],
    others: &[OtherPhysics],
    out: &Path,
    eval: &EvalConfig,
    command: &str,
) -> Result<String, EvalError> {
    let name = out
        .file_stem()
        .map_or("comparison".into(), |s| s.to_string_lossy().into_owned());
    // Named by the whole output path, so that comparisons (and the ablations' own tables) keep
    // apart caches in the run folders they share.
    let table = std::iter::once("compare".to_string())
        .chain(out.with_extension("").components().filter_map(|c| match c {
            std::path::Component::Normal(part) => Some(part.to_string_lossy().into_owned()),
            _ => None,
        }))
        .collect::<Vec<_>>()
        .join("-");
    let comparison = compare_runs(runs, others, eval, command, &table)?;
    let mut text = comparison.markdown.clone();
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| EvalError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    write_file(out, &comparison.markdown)?;
    let rewards = out.with_file_name(format!("{name}-rewards"));
    plot_reward_curves(runs, &rewards)?;
    text.push_str(&format!(
        "\nwritten to {} and {}.png\n",
        out.display(),
        rewards.display()
    ));
    if !others.is_empty() {
        let stem = out.with_file_name(format!("{name}-transfer"));
        plot_transfer_outcomes(
            &stem,
            "What became of the skills in other physics",
            &comparison.transfer_bars,
        )
        .map_err(EvalError::Usage)?;
        text.push_str(&format!("transfer: {}.png\n", stem.display()));
    }
    if let Some(panels) = comparison.coverage_panels {
        let coverage = out.with_file_name(format!("{name}-coverage"));
        plot_panels(&coverage, &panels, (900, 900)).map_err(EvalError::Usage)?;
        text.push_str(&format!("coverage over training: {}.png\n", coverage.display()));
    }
    Ok(text)
}

/// Evaluates every run in `dirs` (finished or not: the policy of its last iteration) and its
/// snapshots, with coverage bounds shared by all of them, and each in the `others` physics (its
/// transfer, written into the run's sim2sim folders). `table` names the comparison in each run's
/// cache of its coverage over training.
pub fn compare_runs(
    dirs: &[PathBuf],
    others: &[OtherPhysics],
    eval: &EvalConfig,
    command: &str,
    table: &str,
) -> Result<ComparedRuns, EvalError> {
    if dirs.is_empty() {
        return Err(EvalError::Usage("compare needs at least one --run".into()));
    }
    refuse_repeated_runs(dirs)?;
    let mut runs = Vec::new();
    for dir in dirs {
        let policy = TrainedPolicy::load(dir)?;
        let skills = EvaluatedSkills::new(&policy, &policy.config.env, eval)?;
        let label = dir.display().to_string();
        let own_evaluation = skills.audits.len() == policy.config.skills.count
            && EvalConfig {
                skills: eval.skills,
                ..policy.config.eval.clone()
            } == *eval;
        if !others.is_empty() && !own_evaluation {
            return Err(EvalError::Usage(format!(
                "--transfer evaluates each run as its own config says, every skill: {} is compared with other \
                 [eval] settings or only its first skills",
                dir.display()
            )));
        }
        let transfer = others
            .iter()
            .map(|other| Ok(evaluate_elsewhere(dir, &policy, &skills, other, eval, None, command)?.summary))
            .collect::<Result<_, EvalError>>()?;
        runs.push(ComparedRun {
            label,
            dir: dir.clone(),
            iterations: policy.iteration,
            own_evaluation,
            balance: reward_balance(&RunDir::new(dir).log(), 10)?,
            skills,
            transfer,
        });
    }
    let bounds = EvaluatedSkills::shared_bounds(eval, runs.iter().map(|r| &r.skills));
    let mut md = String::new();
    let _ = writeln!(md, "- command: `{command}`");
    let _ = writeln!(md, "- normalization: {}; {} bins", bounds_description(eval), eval.bins);
    let _ = writeln!(
        md,
        "- rollouts: {} mean action for {} s {}, randomization off",
        eval.which_skills(),
        eval.seconds,
        eval.start()
    );
    let _ = writeln!(
        md,
        "- reward balance: means over each run's last 10 logged iterations, per episode, in the units the policy was \
         trained on\n"
    );
    let header: Vec<String> = runs
        .iter()
        .map(|r| format!("{} ({} it.)", r.label, r.iterations))
        .collect();
    let _ = writeln!(md, "| | {} |", header.join(" | "));
    let _ = writeln!(
        md,
        "|---|{}|",
        runs.iter().map(|_| "---:").collect::<Vec<_>>().join("|")
    );
    let mut line = |name: &str, cell: &dyn Fn(&ComparedRun) -> String| {
        let cells: Vec<String> = runs.iter().map(cell).collect();
        let _ = writeln!(md, "| {name} | {} |", cells.join(" | "));
    };
    for (m, field) in CoverageRow::default().fields(eval).iter().enumerate() {
        let unit = if field_scale(field.column) == 100.0 { " (%)" } else { "" };
        line(&format!("{}{unit}", field.name), &|r| {
            let shown = r.skills.coverage(&bounds, eval).fields(eval)[m].shown();
            format!("{shown:.*}", field.decimals())
        });
    }
    let max_of = |r: &ComparedRun, f: fn(&SkillAudit) -> f64| r.skills.audits.iter().map(f).fold(0.0, f64::max);
    let mean_of = |r: &ComparedRun, f: fn(&SkillAudit) -> f64| {
        r.skills.audits.iter().map(f).sum::<f64>() / r.skills.audits.len().max(1) as f64
    };
    line("highest skill p95 joint speed (rad/s)", &|r| {
        format!("{:.1}", max_of(r, |a| a.physics.joint_speed_p95))
    });
    line("mean airborne time, all feet (%)", &|r| {
        format!("{:.1}", 100.0 * mean_of(r, |a| a.physics.airborne_fraction))
    });
    line("highest airborne time of a skill (%)", &|r| {
        format!("{:.1}", 100.0 * max_of(r, |a| a.physics.airborne_fraction))
    });
    line(
        &format!("mean steps/s per foot (after a swing of ≥ {} ms)", MIN_SWING_S * 1e3),
        &|r| {
            format!(
                "{:.1}",
                mean_of(r, |a| a.physics.step_frequency.iter().sum::<f64>()
                    / a.physics.step_frequency.len() as f64)
            )
        },
    );
    line("mean contact changes/s per foot", &|r| {
        format!(
            "{:.1}",
            mean_of(r, |a| a.physics.contact_changes.iter().sum::<f64>()
                / a.physics.contact_changes.len() as f64)
        )
    });
    line("fastest net world speed (m/s)", &|r| {
        format!("{:.2}", max_of(r, |a| a.net_speed))
    });
    line("fastest mean world speed (m/s)", &|r| {
        format!("{:.2}", max_of(r, |a| a.mean_speed))
    });
    line("mean time at the torque limit (%)", &|r| {
        format!("{:.1}", 100.0 * mean_of(r, |a| a.physics.saturated_fraction))
    });
    line("episode skill reward ω^S r^S", &|r| format!("{:.1}", r.balance.skill));
    line("episode regularization ω^R r^R", &|r| {
        format!("{:.1}", r.balance.regularization)
    });
    line("−ω^R r^R / ω^S r^S", &|r| {
        format!(
            "{:.2}",
            r.balance.regularization.abs() / r.balance.skill.abs().max(1e-12)
        )
    });
    line("episode length (steps)", &|r| {
        format!("{:.0}", r.balance.episode_length)
    });
    for (o, other) in others.iter().enumerate() {
        for row in TRANSFER_ROWS {
            line(&format!("→ {}: {}", other.label(), row.name), &|r| {
                (row.value)(&r.transfer[o]).map_or("–".into(), |v| format!("{v:.2}"))
            });
        }
    }
    md.push_str(&over_seeds_markdown(&runs, others, &bounds, eval));
    // A run's audit files hold every skill: one of only the first K is not written over them.
    let note = if runs.iter().all(|r| r.own_evaluation) {
        "written by this command"
    } else {
        "not written by this command where its evaluation is not the run's own: only the first skills \
         (eval.skills), or other [eval] settings"
    };
    let _ = writeln!(
        md,
        "\nEach run's per-skill audit: <run>/skills.md and audit.csv ({note})."
    );
    for r in runs.iter().filter(|r| r.own_evaluation) {
        r.skills.write(&r.dir, &r.label, eval)?;
    }
    let curves: Vec<Vec<CoveragePoint>> = runs
        .iter()
        .map(|r| coverage_over_training(&r.dir, table, eval, &bounds))
        .collect::<Result<_, _>>()?;
    let coverage_panels = curves.iter().any(|c| !c.is_empty()).then(|| {
        let measured: Vec<(&ComparedRun, &[CoveragePoint])> =
            runs.iter().zip(&curves).map(|(r, c)| (r, c.as_slice())).collect();
        let groups: Vec<(String, Vec<&[CoveragePoint]>)> = by_variant(&measured, |(r, _)| &r.dir)
            .into_iter()
            .map(|(name, members)| (name, members.iter().map(|(_, c)| *c).collect()))
            .collect();
        coverage_panels(&groups, eval)
    });
    let transfer_bars = transfer_bars(&runs, others);
    Ok(ComparedRuns {
        markdown: md,
        coverage_panels,
        transfer_bars,
    })
}

/// One bar per other physics and variant: the mean over its seeds of each outcome's share.
fn transfer_bars(runs: &[ComparedRun], others: &[OtherPhysics]) -> Vec<OutcomeBar> {
    let groups = by_variant(runs, |r| &r.dir);
    let mut bars = Vec::new();
    for (o, other) in others.iter().enumerate() {
        for (variant, members) in &groups {
            let mut shares = [0.0; 6];
            for run in members {
                for (sum, share) in shares.iter_mut().zip(run.transfer[o].outcome_shares()) {
                    *sum += share / members.len() as f64;
                }
            }
            bars.push(OutcomeBar {
                label: format!("{} → {}", variant_label(variant), other.label()),
                shares,
            });
        }
    }
    bars
}
