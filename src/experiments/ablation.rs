//! The paper's two ablations (Section V): the discriminator sets SD1, SD2, SD3, MD with an MLP
//! policy, and the policies MLP, MoE, OMoE with the MD discriminators. Every (variant, seed)
//! is its own resumable run folder, so the grid can be spread over machines and rebuilt into
//! tables and figures from whatever runs exist.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use super::coverage_curves::{coverage_over_training, coverage_panels, CoveragePoint};
use super::objectives::{objective_variant, OBJECTIVE_VARIANTS};
use crate::algo::{RunDir, TrainingLock};
use crate::bench::{machine_description, today};
use crate::config::{Config, NOT_TRAINING};
use crate::eval::write_file;
use crate::eval::Bounds;
use crate::eval::EvalConfig;
use crate::eval::EvaluatedSkills;
use crate::eval::SeedStats;
use crate::eval::{bounds_description, read_log_columns, CoverageRow};
use crate::eval::{read_transfer_summaries, TransferSummary, TRANSFER_ROWS};
use crate::eval::{EvalError, TrainedPolicy};
use crate::models::{params_markdown, PolicyArch, PRESETS};
use crate::publish::{claims_markdown, claims_path, seed_table_header};
use crate::publish::{plot_coverage, plot_panels, variant_label, Curve, Panel};
use crate::render::{self, RenderError};
use crate::robot_training::{train_robot, RobotTrainError};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Ablation {
    /// SD1, SD2, SD3 and MD discriminators, MLP policy (paper Section V-A, Table II).
    Discriminator,
    /// MLP, MoE and OMoE policies, MD discriminators (paper Section V-B, Fig. 5).
    Policy,
    /// Skill objectives, MLP policy: the paper's SD1 and MD, MD balanced, METRA on the planar
    /// position, and D3's factorized layout (`objectives.rs`).
    Objective,
}

impl Ablation {
    pub fn name(&self) -> &'static str {
        match self {
            Ablation::Discriminator => "discriminator",
            Ablation::Policy => "policy",
            Ablation::Objective => "objective",
        }
    }

    /// The ablation beside this one, whose runs of the same config this one's cells reuse.
    pub fn other(&self) -> Ablation {
        match self {
            Ablation::Discriminator => Ablation::Policy,
            Ablation::Policy | Ablation::Objective => Ablation::Discriminator,
        }
    }

    pub fn variants(&self) -> &'static [&'static str] {
        match self {
            Ablation::Discriminator => &PRESETS,
            Ablation::Policy => &["mlp", "moe", "omoe"],
            Ablation::Objective => &OBJECTIVE_VARIANTS,
        }
    }

    /// The paper's Table II coverage (%) of a variant, for reference beside ours.
    pub fn paper_coverage(&self, variant: &str) -> Option<f64> {
        const TABLE_II: [(&str, f64); 4] = [("sd1", 42.9), ("sd2", 49.6), ("sd3", 22.2), ("md", 58.7)];
        match self {
            Ablation::Discriminator => TABLE_II.iter().find(|(v, _)| *v == variant).map(|(_, c)| *c),
            Ablation::Policy | Ablation::Objective => None,
        }
    }

    /// The base config with this variant's discriminator set or policy, and seed.
    pub fn configure(&self, base: &Config, variant: &str, seed_index: usize) -> Result<Config, EvalError> {
        let mut config = base.clone();
        config.seed = base.seed + seed_index as u64;
        let preset = |name: &str| base.discriminator.with_preset(name);
        match self {
            Ablation::Discriminator => {
                config.discriminator = preset(variant)?;
                config.policy.arch = PolicyArch::Mlp;
            }
            Ablation::Policy => {
                config.discriminator = preset("md")?;
                if let Some(arch) = PolicyArch::all().into_iter().find(|a| a.name() == variant) {
                    config.policy.arch = arch;
                }
            }
            Ablation::Objective => {
                config.policy.arch = PolicyArch::Mlp;
                objective_variant(&mut config, base, variant)?;
            }
        }
        if !self.variants().contains(&variant) {
            return Err(EvalError::Usage(format!(
                "unknown {} variant `{variant}` (one of {})",
                self.name(),
                self.variants().join(", ")
            )));
        }
        Ok(config)
    }
}

/// One ablation grid: which runs, where.
#[derive(Debug, Clone)]
pub struct AblationPlan {
    pub ablation: Ablation,
    pub base: Config,
    /// How the base config was given (a path, or "defaults"), for the tables' headers.
    pub config_label: String,
    pub seeds: usize,
    /// results/ (the ablation writes results/<ablation>/).
    pub results: PathBuf,
    /// Only this variant (and, if given, only this seed index).
    pub only: Option<(String, Option<usize>)>,
    /// Train the cells again from scratch, deleting their run folders first.
    pub retrain: bool,
}

impl AblationPlan {
    /// The command that trains and reports this grid (and so reproduces its tables).
    pub fn command(&self) -> String {
        let mut command = format!(
            "modskill ablation {} --config {} --seeds {}",
            self.ablation.name(),
            self.config_label,
            self.seeds
        );
        if self.results != Path::new("results") {
            command.push_str(&format!(" --results {}", self.results.display()));
        }
        command
    }

    pub fn dir(&self) -> PathBuf {
        self.results.join(self.ablation.name())
    }

    pub fn run_dir(&self, variant: &str, seed_index: usize) -> PathBuf {
        self.dir()
            .join("runs")
            .join(format!("{variant}-seed{}", self.base.seed + seed_index as u64))
    }

    /// Where the cell trains: its own run folder, or the other ablation's run of the same
    /// resolved config (the policy ablation's MLP is the discriminator ablation's MD) when that
    /// one exists, so no cell is trained twice.
    pub fn cell_dir(&self, variant: &str, seed_index: usize, config: &Config) -> PathBuf {
        let own = self.run_dir(variant, seed_index);
        if own.exists() {
            return own;
        }
        let same_config =
            |dir: &PathBuf| saved_config(dir).is_some_and(|saved| training_differences(&saved, config).is_empty());
        let other = AblationPlan {
            ablation: self.ablation.other(),
            base: self.base.clone(),
            config_label: self.config_label.clone(),
            seeds: self.seeds,
            results: self.results.clone(),
            only: None,
            retrain: false,
        };
        other
            .ablation
            .variants()
            .iter()
            .map(|v| other.run_dir(v, seed_index))
            .find(same_config)
            .unwrap_or(own)
    }

    pub fn cells(&self) -> Vec<(&'static str, usize)> {
        let mut cells = Vec::new();
        for &variant in self.ablation.variants() {
            for seed in 0..self.seeds {
                let wanted = self
                    .only
                    .as_ref()
                    .is_none_or(|(v, s)| v == variant && s.is_none_or(|s| s == seed));
                if wanted {
                    cells.push((variant, seed));
                }
            }
        }
        cells
    }
}

/// Where a run trained with `saved` differs from the cell `wanted`: every changed field but those
/// of `NOT_TRAINING`. Empty when it is that cell. Its budget, precision and device count too: a
/// longer, bf16 or GPU run is another cell, and resuming it to this cell's budget would change it.
pub(super) fn training_differences(saved: &Config, wanted: &Config) -> Vec<String> {
    saved
        .changed_fields(wanted)
        .into_iter()
        .filter(|field| !NOT_TRAINING.iter().any(|free| field.starts_with(free)))
        .collect()
}

/// The config a run folder was trained with, if it has a readable one.
fn saved_config(dir: &Path) -> Option<Config> {
    let path = RunDir::new(dir).config();
    let text = std::fs::read_to_string(&path).ok()?;
    Config::from_toml(&text, &path).ok()
}

/// Trains every cell of the plan that is not finished (resuming interrupted ones).
pub fn train_cells(plan: &AblationPlan, stop: &AtomicBool) -> Result<(), RobotTrainError> {
    for (variant, seed) in plan.cells() {
        let config = plan
            .ablation
            .configure(&plan.base, variant, seed)
            .map_err(|e| RobotTrainError::Other(e.to_string()))?;
        // --retrain trains the cell in its own folder, never deleting the other ablation's run.
        let dir = if plan.retrain {
            plan.run_dir(variant, seed)
        } else {
            plan.cell_dir(variant, seed, &config)
        };
        if dir != plan.run_dir(variant, seed) {
            println!(
                "{variant} seed {}: the same config as {}, which it shares",
                config.seed,
                dir.display()
            );
        }
        if plan.retrain && dir.exists() {
            // Not from under a process still training there.
            let lock = TrainingLock::acquire(&RunDir::new(&dir)).map_err(RobotTrainError::Other)?;
            std::fs::remove_dir_all(&dir)
                .map_err(|e| RobotTrainError::Other(format!("cannot delete {}: {e}", dir.display())))?;
            drop(lock);
        }
        if let Some(saved) = saved_config(&dir) {
            let differences = training_differences(&saved, &config);
            if !differences.is_empty() {
                return Err(RobotTrainError::Other(format!(
                    "{} holds a run of another config than this cell's ({}): train this config into another \
                     folder (--results DIR), or replace that run (--retrain)",
                    dir.display(),
                    differences.join("; ")
                )));
            }
        }
        if RunDir::new(&dir).finished(config.train.iterations) {
            println!(
                "{}: trained before, skipped (--retrain trains it again from scratch)",
                dir.display()
            );
            continue;
        }
        train_robot(
            &config,
            &dir,
            stop,
            &format!("{} {variant} seed {}", plan.ablation.name(), config.seed),
            false,
        )?;
        if stop.load(Ordering::SeqCst) {
            break;
        }
    }
    Ok(())
}

/// A finished run found by the report.
struct EvaluatedRun {
    variant: &'static str,
    seed: u64,
    dir: PathBuf,
    skills: EvaluatedSkills,
    log: Vec<LogRow>,
    iterations: usize,
    /// Its transfer to other physics, where its folder keeps any (`sim2sim-<label>/`), by label.
    transfer: Vec<(String, TransferSummary)>,
}

#[derive(Debug, Clone, Copy)]
struct LogRow {
    iteration: f64,
    env_steps: f64,
    wall_time_s: f64,
    episode_return: Option<f64>,
    episode_skill_reward: Option<f64>,
}

fn read_log(path: &Path) -> Result<Vec<LogRow>, EvalError> {
    let columns = [
        "iteration",
        "env_steps",
        "wall_time_s",
        "episode_return",
        "episode_skill_reward",
    ];
    Ok(read_log_columns(path, &columns)?
        .into_iter()
        .map(|v| LogRow {
            iteration: v[0].unwrap_or(0.0),
            env_steps: v[1].unwrap_or(0.0),
            wall_time_s: v[2].unwrap_or(0.0),
            episode_return: v[3],
            episode_skill_reward: v[4],
        })
        .collect())
}

/// Rebuilds the tables and figures of the plan's ablation from every finished run there is.
/// Returns the markdown of the coverage table.
pub fn report(plan: &AblationPlan) -> Result<String, EvalError> {
    let runs = evaluate_finished_runs(plan)?;
    let out = plan.dir();
    std::fs::create_dir_all(&out).map_err(|source| EvalError::Io {
        path: out.clone(),
        source,
    })?;
    let mut report = AblationReport::new(plan, &runs);
    report.curves = runs
        .iter()
        .map(|r| coverage_over_training(&r.dir, plan.ablation.name(), &plan.base.eval, &report.bounds))
        .collect::<Result<_, _>>()?;
    write_file(&out.join("coverage.csv"), &report.coverage_csv())?;
    let note = "- rebuilt by `modskill ablation discriminator --report` and `modskill ablation policy --report` from \
                discriminator/coverage.csv, policy/coverage.csv and their runs' log.csv\n";
    write_file(&claims_path(&plan.results), &claims_markdown(&plan.results, note)?)?;
    let mut md = report.coverage_markdown();
    md.push_str(&write_galleries(&runs, &plan.base.eval, &out.join("gallery"))?);
    write_file(&out.join("coverage.md"), &md)?;
    plot_panels(&out.join("reward_curves"), &report.reward_panels(), (900, 900)).map_err(EvalError::Usage)?;
    plot_coverage(&out.join("coverage"), &report.normalized_samples()).map_err(EvalError::Usage)?;
    if report.curves.iter().any(|c| !c.is_empty()) {
        plot_panels(&out.join("coverage_curves"), &report.coverage_panels(), (900, 900)).map_err(EvalError::Usage)?;
    }
    if plan.ablation == Ablation::Policy {
        write_file(&out.join("params.md"), &report.parameter_counts())?;
    }
    Ok(md)
}

/// One gallery per variant, of its first finished seed, in `dir`; returns the markdown that links
/// them. A build or machine that cannot render gets a note in their place, and the report goes on.
fn write_galleries(runs: &[EvaluatedRun], eval: &EvalConfig, dir: &Path) -> Result<String, EvalError> {
    let mut links = Vec::new();
    let mut seen = Vec::new();
    for run in runs {
        if seen.contains(&run.variant) {
            continue;
        }
        seen.push(run.variant);
        let name = run.variant.to_lowercase();
        match render::write_gallery(&run.skills, eval.transient_s, dir, &name) {
            Ok(gallery) => {
                let total = run.skills.trajectories.len();
                let which = if gallery.skills.len() < total {
                    format!(
                        ", skills {:?} of {total}, spread over their mean world speeds",
                        gallery.skills
                    )
                } else {
                    String::new()
                };
                links.push(format!(
                    "[{variant}, seed {seed}](gallery/{name}.gif) ([still](gallery/{name}-strip.png){which})",
                    variant = variant_label(run.variant),
                    seed = run.seed
                ))
            }
            Err(e @ (RenderError::NotBuilt | RenderError::NoOpenGl(_))) => {
                eprintln!("warning: no skill gallery: {e}");
                return Ok(format!("\n- skill galleries not drawn: {e}\n"));
            }
            Err(e) => return Err(EvalError::Usage(format!("skill gallery of {}: {e}", run.variant))),
        }
    }
    Ok(format!(
        "\n- skill galleries (MuJoCo renders of the evaluation rollouts; label: skill, mean world speed, \
         travels / moves but ends near its start / pose / falls, audit flags): {}\n",
        links.join(", ")
    ))
}

/// Every finished run of the plan, its skills rolled out and evaluated (each run's own files
/// rewritten on the way); runs still training are left out.
fn evaluate_finished_runs(plan: &AblationPlan) -> Result<Vec<EvaluatedRun>, EvalError> {
    let eval = &plan.base.eval;
    let mut runs = Vec::new();
    let cells = plan
        .ablation
        .variants()
        .iter()
        .flat_map(|&v| (0..plan.seeds).map(move |seed| (v, seed)));
    for (variant, seed) in cells {
        let config = plan.ablation.configure(&plan.base, variant, seed)?;
        let dir = plan.cell_dir(variant, seed, &config);
        if !RunDir::new(&dir).finished(config.train.iterations) {
            continue; // not trained, or still training: no half-trained run in the table
        }
        let policy = TrainedPolicy::load(&dir)?;
        let skills = EvaluatedSkills::new(&policy, &policy.config.env, eval)?;
        // A run shared with the other ablation keeps the files that ablation wrote.
        if dir == plan.run_dir(variant, seed) {
            skills.write(&dir, &format!("{variant}, seed {}", policy.config.seed), eval)?;
        }
        runs.push(EvaluatedRun {
            variant,
            seed: policy.config.seed,
            dir: dir.clone(),
            skills,
            log: read_log(&RunDir::new(&dir).log())?,
            iterations: policy.iteration,
            transfer: read_transfer_summaries(&dir),
        });
    }
    if runs.is_empty() {
        return Err(EvalError::Usage(format!(
            "no finished run under {}: train them first (without --report)",
            plan.dir().join("runs").display()
        )));
    }
    Ok(runs)
}

/// The finished runs of one ablation, measured against shared normalization bounds.
struct AblationReport<'a> {
    plan: &'a AblationPlan,
    eval: &'a EvalConfig,
    runs: &'a [EvaluatedRun],
    /// The variants that have at least one finished run, in the ablation's order.
    variants: Vec<&'static str>,
    bounds: Bounds,
    /// Each run's coverage row, in the order of `runs`.
    coverage: Vec<CoverageRow>,
    /// Each run's snapshots, measured under `bounds` (empty where it kept none).
    curves: Vec<Vec<CoveragePoint>>,
}

impl<'a> AblationReport<'a> {
    fn new(plan: &'a AblationPlan, runs: &'a [EvaluatedRun]) -> Self {
        let eval = &plan.base.eval;
        let bounds = EvaluatedSkills::shared_bounds(eval, runs.iter().map(|r| &r.skills));
        let coverage = runs.iter().map(|r| r.skills.coverage(&bounds, eval)).collect();
        let variants = plan
            .ablation
            .variants()
            .iter()
            .copied()
            .filter(|v| runs.iter().any(|r| r.variant == *v))
            .collect();
        Self {
            plan,
            eval,
            runs,
            variants,
            bounds,
            coverage,
            curves: Vec::new(),
        }
    }

    /// The untrained policies' columns, one per policy architecture of the table: the first
    /// snapshot (iteration 0) of each run of the first variant with that architecture, the same
    /// evaluation as the trained ones under the same bounds. A seed's initial networks depend on
    /// the architecture alone, so variants that share it would repeat the same rows.
    fn untrained(&self) -> Vec<(String, Vec<CoverageRow>)> {
        let mut columns: Vec<(PolicyArch, Vec<CoverageRow>)> = Vec::new();
        for &variant in &self.variants {
            let Ok(config) = self.plan.ablation.configure(&self.plan.base, variant, 0) else {
                continue;
            };
            if columns.iter().any(|(arch, _)| *arch == config.policy.arch) {
                continue;
            }
            let rows: Vec<CoverageRow> = self
                .runs
                .iter()
                .zip(&self.curves)
                .filter(|(r, _)| r.variant == variant)
                .filter_map(|(_, curve)| curve.first().filter(|p| p.iteration == 0).map(|p| p.row))
                .collect();
            if !rows.is_empty() {
                columns.push((config.policy.arch, rows));
            }
        }
        columns
            .into_iter()
            .map(|(arch, rows)| (format!("untrained {}", variant_label(arch.name())), rows))
            .collect()
    }

    /// Coverage over training, each variant's seeds as one curve.
    fn coverage_panels(&self) -> [Panel; 2] {
        let groups: Vec<(String, Vec<&[CoveragePoint]>)> = self
            .variants
            .iter()
            .map(|v| {
                let curves = self
                    .runs
                    .iter()
                    .zip(&self.curves)
                    .filter(|(r, _)| r.variant == *v)
                    .map(|(_, c)| c.as_slice())
                    .collect();
                (v.to_string(), curves)
            })
            .collect();
        coverage_panels(&groups, self.eval)
    }

    /// The runs of `variant`, each with its coverage row.
    fn of<'s>(&'s self, variant: &'s str) -> impl Iterator<Item = (&'s EvaluatedRun, &'s CoverageRow)> + 's {
        self.runs
            .iter()
            .zip(&self.coverage)
            .filter(move |(r, _)| r.variant == variant)
    }

    /// coverage.csv: one row per run.
    fn coverage_csv(&self) -> String {
        let columns: Vec<&str> = self.coverage[0].fields(self.eval).map(|f| f.column).to_vec();
        let mut csv = format!("variant,seed,run,iterations,env_steps,{}\n", columns.join(","));
        for (r, row) in self.runs.iter().zip(&self.coverage) {
            let run = match r.dir.strip_prefix(self.plan.dir()) {
                Ok(inside) => inside.to_path_buf(),
                Err(_) => Path::new("..").join(r.dir.strip_prefix(&self.plan.results).unwrap_or(&r.dir)),
            };
            let steps = r.log.last().map_or(0.0, |l| l.env_steps);
            let values: Vec<String> = row
                .fields(self.eval)
                .iter()
                .map(|f| format!("{:.4}", f.value))
                .collect();
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{}",
                r.variant,
                r.seed,
                run.display(),
                r.iterations,
                steps,
                values.join(",")
            );
        }
        csv
    }

    /// coverage.md: how the runs were made and measured, then the paper's Table II layout, one
    /// column per variant.
    fn coverage_markdown(&self) -> String {
        let mut md = String::new();
        let _ = writeln!(md, "# {} ablation: state-space coverage\n", self.plan.ablation.name());
        md.push_str(&self.provenance());
        let untrained = self.untrained();
        let headers: Vec<String> = self
            .variants
            .iter()
            .map(|v| variant_label(v))
            .chain(untrained.iter().map(|(label, _)| label.clone()))
            .collect();
        md.push_str(&seed_table_header(&headers));
        let fields = CoverageRow::default().fields(self.eval);
        for (m, field) in fields.iter().enumerate() {
            let (name, decimals) = (&field.name, field.decimals());
            let value = |row: &CoverageRow| row.fields(self.eval)[m].shown();
            // A figure some rows lack (read from a file older than it) is left out of its cell.
            let cell = |values: Vec<f64>| {
                let known: Vec<f64> = values.into_iter().filter(|v| v.is_finite()).collect();
                match known.is_empty() {
                    true => "–".to_string(),
                    false => SeedStats::of(&known).cell(decimals),
                }
            };
            let mut cells: Vec<String> = self
                .variants
                .iter()
                .map(|v| cell(self.of(v).map(|(_, row)| value(row)).collect()))
                .collect();
            for (_, rows) in &untrained {
                cells.push(cell(rows.iter().map(value).collect()));
            }
            let _ = writeln!(md, "| {name} | {} |", cells.join(" | "));
        }
        let paper: Vec<Option<f64>> = self
            .variants
            .iter()
            .map(|v| self.plan.ablation.paper_coverage(v))
            .collect();
        if paper.iter().all(Option::is_some) {
            let mut cells: Vec<String> = paper.iter().flatten().map(|p| format!("{p:.1}")).collect();
            cells.extend(untrained.iter().map(|_| "–".to_string()));
            let _ = writeln!(
                md,
                "| paper, Table II (4096 envs × 10 000 iterations, Isaac Sim) | {} |",
                cells.join(" | ")
            );
        }
        md.push_str(&self.transfer_rows(untrained.len()));
        md
    }

    /// The coverage table's transfer rows: for each other physics some run was evaluated in
    /// (`sim2sim-<label>/transfer_summary.csv`), each transfer measure over the seeds that have it.
    fn transfer_rows(&self, untrained_columns: usize) -> String {
        let mut labels: Vec<&str> = self
            .runs
            .iter()
            .flat_map(|r| r.transfer.iter().map(|(label, _)| label.as_str()))
            .collect();
        labels.sort();
        labels.dedup();
        let mut md = String::new();
        for label in labels {
            for row in TRANSFER_ROWS {
                let mut cells: Vec<String> = self
                    .variants
                    .iter()
                    .map(|v| {
                        let values: Vec<f64> = self
                            .of(v)
                            .filter_map(|(r, _)| r.transfer.iter().find(|(l, _)| l == label))
                            .filter_map(|(_, summary)| (row.value)(summary))
                            .collect();
                        match values.len() {
                            0 => "–".to_string(),
                            _ => SeedStats::of(&values).cell(2),
                        }
                    })
                    .collect();
                cells.extend((0..untrained_columns).map(|_| "–".to_string()));
                let _ = writeln!(md, "| → {label}: {} | {} |", row.name, cells.join(" | "));
            }
        }
        md
    }

    /// The bullet list above the table: command, config, machine, budget, how skills were rolled
    /// out and measured.
    fn provenance(&self) -> String {
        let (plan, eval, runs) = (self.plan, self.eval, self.runs);
        let wall: f64 = runs.iter().filter_map(|r| r.log.last()).map(|l| l.wall_time_s).sum();
        let mut md = String::new();
        let _ = writeln!(md, "- command: `{}`", plan.command());
        let _ = writeln!(
            md,
            "- config: {} (each run's resolved config is in runs/<variant>-seed<seed>/config.toml)",
            plan.config_label
        );
        let _ = writeln!(md, "- machine: {}; report date: {}", machine_description(), today());
        let _ = writeln!(
            md,
            "- runs: {} ({} seed(s) per variant), {} iterations and {:.2} M env steps each, {:.1} min of training in all",
            runs.len(),
            plan.seeds,
            runs[0].iterations,
            runs[0].log.last().map_or(0.0, |l| l.env_steps) / 1e6,
            wall / 60.0
        );
        let settling = if eval.settle_s > 0.0 {
            format!(
                " ({} s of zero action first, so the drop onto the ground is not counted)",
                eval.settle_s
            )
        } else {
            String::new()
        };
        let _ = writeln!(
            md,
            "- rollouts: {} mean action for {} s with randomization off, starting {}{settling}",
            eval.which_skills(),
            eval.seconds,
            eval.start()
        );
        let _ = writeln!(
            md,
            "- normalization: {}; {} bins per dimension",
            bounds_description(eval),
            eval.bins
        );
        let _ = writeln!(
            md,
            "- \"upright\" rows use only the skills that never fell, after their first {} s: falls and transients do \
             not pass for diversity there",
            eval.transient_s
        );
        let _ = writeln!(
            md,
            "- physics audit (runs/<variant>-seed<seed>/skills.md, audit.csv): a skill is flagged when the 95th \
             percentile of its joint speeds exceeds the motors' velocity limit or its joints are at the torque limit in \
             more than {:.0} % of physics steps\n",
            100.0 * eval.saturated_fraction
        );
        md
    }

    /// The paper's Figs. 2 and 5: full episode reward on top, skill reward below, each variant's
    /// mean (and band) over its seeds.
    fn reward_panels(&self) -> [Panel; 2] {
        let curves = |pick: fn(&LogRow) -> Option<f64>| -> Vec<Curve> {
            self.variants
                .iter()
                .map(|v| {
                    let seeds: Vec<Vec<(f64, f64)>> = self
                        .of(v)
                        .map(|(r, _)| r.log.iter().filter_map(|l| pick(l).map(|y| (l.iteration, y))).collect())
                        .collect();
                    Curve::over_seeds(v, &seeds)
                })
                .collect()
        };
        [
            Panel {
                title: "Full episode reward".into(),
                x_label: "training iteration".into(),
                y_label: "episode return (sum of r per episode)".into(),
                curves: curves(|l| l.episode_return),
            },
            Panel {
                title: "Skill reward".into(),
                x_label: "training iteration".into(),
                y_label: "episode sum of ω^S r^S".into(),
                curves: curves(|l| l.episode_skill_reward),
            },
        ]
    }

    /// The paper's Fig. 3: every variant's samples of (v, ω, g), normalized by the shared bounds,
    /// over all its seeds.
    fn normalized_samples(&self) -> Vec<(String, Vec<[f64; 9]>)> {
        self.variants
            .iter()
            .map(|v| {
                let samples = self
                    .of(v)
                    .flat_map(|(r, _)| r.skills.trajectories.iter().flat_map(|t| t.motion.iter()))
                    .map(|s| std::array::from_fn(|d| self.bounds.normalize(d, s[d])))
                    .collect();
                (v.to_string(), samples)
            })
            .collect()
    }

    /// params.md of the policy ablation: MLP, MoE and OMoE side by side.
    fn parameter_counts(&self) -> String {
        let base = &self.plan.base;
        let robot = base.env.robot().expect("the plan's config was validated");
        let model = base
            .policy
            .model(robot.policy_obs_size(), base.skills.code_width(), robot.num_joints());
        let mut params = format!(
            "# Parameter counts (policy ablation)\n\n- command: `{}`\n- config: {}\n\n",
            self.plan.command(),
            self.plan.config_label
        );
        params.push_str(&params_markdown(
            &model,
            &robot.motion_layout(),
            &base.discriminator.hidden,
        ));
        params
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cell_is_its_training_config_not_its_snapshots_or_evaluation() {
        let base = Config::default();
        let mut same = base.clone();
        same.train.eval_every = 50;
        same.train.checkpoint_every = 7;
        same.eval.bins += 1;
        assert!(training_differences(&base, &same).is_empty());
        let mut longer = base.clone();
        longer.train.iterations *= 10;
        let differences = training_differences(&base, &longer);
        assert_eq!(differences.len(), 1, "{differences:?}");
        assert!(differences[0].starts_with("train.iterations:"), "{differences:?}");
        let mut other_skills = base.clone();
        other_skills.skills.count += 1;
        assert!(!training_differences(&base, &other_skills).is_empty());
    }
}
