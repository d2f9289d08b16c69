//! The downstream study: a task solved every way, at the same env steps (steps of the robot):
//! flat PPO from scratch, a high-level PPO over each skill source's frozen skills, and the
//! zero-shot library of each source; seed s of a cell uses seed s of its skill runs. Each trained
//! cell is measured from its snapshots over training and at its end (deterministic actions,
//! `task.eval_episodes` whole episodes), into results/downstream/<task>/.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use crate::algo::RunDir;
use crate::config::Config;
use crate::eval::{range_text, SeedStats, TaskAudit, TaskSummary, TRAVEL_SECTORS};
use crate::publish::{plot_episode_paths, plot_panels, Curve, EpisodePath, Panel, PathPanel};
use crate::robot_training::RobotTrainError;
use crate::task_training::{evaluate_task, train_task};
use crate::tasks::{SkillsFrom, TaskKind, TaskMethod};

/// Where a cell's skills come from: a skill run of the results (by its folder, without the seed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkillSource {
    pub name: &'static str,
    /// The run folders, relative to the results folder: `<runs>-seed<S>`.
    pub runs: &'static str,
    pub from: SkillsFrom,
}

/// SD1 (the paper's best single discriminator), MD (the paper's), METRA (the objectives study's
/// mover), and SD1's networks untrained: the control.
pub const SKILL_SOURCES: [SkillSource; 4] = [
    SkillSource {
        name: "sd1",
        runs: "discriminator/runs/sd1",
        from: SkillsFrom::Trained,
    },
    SkillSource {
        name: "md",
        runs: "discriminator/runs/md",
        from: SkillsFrom::Trained,
    },
    SkillSource {
        name: "metra",
        runs: "objective/runs/metra",
        from: SkillsFrom::Trained,
    },
    SkillSource {
        name: "untrained",
        runs: "discriminator/runs/sd1",
        from: SkillsFrom::Untrained,
    },
];

/// One way of solving the task: a method, over a skill source unless flat.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Way {
    pub method: TaskMethod,
    pub source: Option<SkillSource>,
}

impl Way {
    pub fn name(&self) -> String {
        match (self.method, self.source) {
            (_, None) => "flat".into(),
            (TaskMethod::Hierarchical, Some(s)) => format!("hierarchical-{}", s.name),
            (_, Some(s)) => format!("library-{}", s.name),
        }
    }

    pub fn trains(&self) -> bool {
        self.method != TaskMethod::Library
    }

    /// Flat, then the high level over each source, then each source's library.
    pub fn all() -> Vec<Way> {
        let over = |method| {
            SKILL_SOURCES.map(|s| Way {
                method,
                source: Some(s),
            })
        };
        std::iter::once(Way {
            method: TaskMethod::Flat,
            source: None,
        })
        .chain(over(TaskMethod::Hierarchical))
        .chain(over(TaskMethod::Library))
        .collect()
    }

    pub fn parse(name: &str) -> Option<Way> {
        Way::all().into_iter().find(|w| w.name() == name)
    }
}

pub struct DownstreamPlan {
    /// The task config (configs/task-quick.toml): the flat cell's settings.
    pub base: Config,
    pub kind: TaskKind,
    pub results: PathBuf,
    pub seeds: usize,
}

/// What a cell measured: at the end, and over training (env steps, the task's headline measure).
pub struct CellMeasure {
    pub summary: TaskSummary,
    pub curve: Vec<(f64, f64)>,
}

impl DownstreamPlan {
    pub fn dir(&self) -> PathBuf {
        self.results.join("downstream").join(kind_name(self.kind))
    }

    pub fn run_dir(&self, way: &Way, seed_index: usize) -> PathBuf {
        self.dir()
            .join("runs")
            .join(format!("{}-seed{}", way.name(), self.base.seed + seed_index as u64))
    }

    /// The cell's config. A high level over skills held K steps runs a quarter of the flat
    /// envs for 4/K times its iterations, snapshots as often in env steps: the same robot steps.
    pub fn configure(&self, way: &Way, seed_index: usize) -> Config {
        let mut c = self.base.clone();
        c.seed = self.base.seed + seed_index as u64;
        c.task.kind = self.kind;
        c.task.method = way.method;
        if let Some(source) = way.source {
            c.task.skills = Some(self.results.join(format!("{}-seed{}", source.runs, c.seed)));
            c.task.skills_from = source.from;
        }
        if way.method == TaskMethod::Hierarchical {
            let envs = (c.env.num_envs / 4).max(1);
            let scale = |n: usize| n * c.env.num_envs / (envs * c.task.hold_steps);
            c.train.iterations = scale(c.train.iterations).max(1);
            c.train.eval_every = match c.train.eval_every {
                0 => 0,
                every => scale(every).max(1),
            };
            c.env.num_envs = envs;
        }
        c
    }

    /// Trains every cell of `ways` × seeds that trains and is not trained yet.
    pub fn train(&self, ways: &[Way], seeds: &[usize], stop: &AtomicBool) -> Result<(), RobotTrainError> {
        for way in ways.iter().filter(|w| w.trains()) {
            for &s in seeds {
                let config = self.configure(way, s);
                let dir = self.run_dir(way, s);
                if RunDir::new(&dir).finished(config.train.iterations) {
                    continue;
                }
                train_task(&config, &dir, stop, &format!("{} seed {}", way.name(), config.seed))?;
                if stop.load(std::sync::atomic::Ordering::SeqCst) {
                    return Ok(());
                }
            }
        }
        Ok(())
    }

    /// The cell measured (and the measurement kept in its folder, measure.csv and task.md, so
    /// that a report reads it again without rolling out).
    pub fn measure(&self, way: &Way, seed_index: usize) -> Result<CellMeasure, RobotTrainError> {
        let config = self.configure(way, seed_index);
        let dir = self.run_dir(way, seed_index);
        let cache = dir.join("measure.csv");
        let episodes = config.task.eval_episodes;
        let run = RunDir::new(&dir);
        let mut curve = Vec::new();
        if way.trains() {
            if !run.finished(config.train.iterations) {
                return Err(RobotTrainError::Other(format!(
                    "{} is not trained: run the study without --report first",
                    dir.display()
                )));
            }
            if let Ok(text) = std::fs::read_to_string(&cache) {
                curve = text
                    .lines()
                    .skip(1)
                    .filter_map(|l| {
                        let (x, y) = l.split_once(',')?;
                        Some((x.parse().ok()?, y.parse().ok()?))
                    })
                    .collect();
            }
            if curve.is_empty() {
                let steps_per_iteration = (config.train.steps_per_env * config.env.num_envs) as f64
                    * if way.method == TaskMethod::Hierarchical {
                        config.task.hold_steps as f64
                    } else {
                        1.0
                    };
                for (iteration, snapshot) in run.list_snapshots() {
                    let summary = evaluate_task(&config, Some(&snapshot), episodes, 0, false)?;
                    curve.push((iteration as f64 * steps_per_iteration, headline(&summary)));
                }
            }
        }
        let summary = evaluate_task(
            &config,
            way.trains().then(|| run.policy()).as_deref(),
            episodes,
            GALLERY_EPISODES,
            true,
        )?;
        std::fs::create_dir_all(&dir).map_err(|e| RobotTrainError::Other(format!("{}: {e}", dir.display())))?;
        let mut text = String::from("env_steps,measure\n");
        for (x, y) in &curve {
            let _ = writeln!(text, "{x},{y}");
        }
        let write = |path: PathBuf, text: &str| {
            std::fs::write(&path, text).map_err(|e| RobotTrainError::Other(format!("{}: {e}", path.display())))
        };
        write(cache, &text)?;
        write(
            dir.join("task.md"),
            &summary.markdown(&format!("{}, {}", kind_name(self.kind), dir.display())),
        )?;
        Ok(CellMeasure { summary, curve })
    }

    /// Every cell measured, the tables (summary.md) and the curves (curves.png/svg).
    pub fn report(&self, ways: &[Way]) -> Result<String, RobotTrainError> {
        if self.seeds == 0 {
            return Err(RobotTrainError::Other(
                "a downstream report needs at least one seed".into(),
            ));
        }
        let mut measured: Vec<(Way, Vec<CellMeasure>)> = Vec::new();
        let mut missing = Vec::new();
        for way in ways {
            let untrained: Vec<String> = (0..self.seeds)
                .filter(|&s| {
                    way.trains()
                        && !RunDir::new(&self.run_dir(way, s)).finished(self.configure(way, s).train.iterations)
                })
                .map(|s| (self.base.seed + s as u64).to_string())
                .collect();
            if !untrained.is_empty() {
                missing.push(format!("{} (seed {})", way.name(), untrained.join(", ")));
                continue;
            }
            let cells = (0..self.seeds)
                .map(|s| self.measure(way, s))
                .collect::<Result<Vec<_>, _>>()?;
            measured.push((*way, cells));
        }
        if measured.is_empty() {
            return Err(RobotTrainError::Other(format!(
                "nothing of {} is trained yet: run the study without --report first",
                self.dir().display()
            )));
        }
        let mut text = self.summary_markdown(&measured);
        if !missing.is_empty() {
            let _ = writeln!(
                text,
                "\nNot reported, not trained yet: {}; `modskill downstream {} --only <way>` trains them.",
                missing.join(", "),
                kind_name(self.kind)
            );
        }
        std::fs::create_dir_all(self.dir()).map_err(|e| RobotTrainError::Other(e.to_string()))?;
        self.plot(&measured).map_err(RobotTrainError::Other)?;
        if self.kind == TaskKind::Goal {
            self.plot_paths(&measured).map_err(RobotTrainError::Other)?;
        }
        let text = text + &self.write_gallery(&measured)?;
        std::fs::write(self.dir().join("summary.md"), &text).map_err(|e| RobotTrainError::Other(e.to_string()))?;
        Ok(text)
    }

    fn summary_markdown(&self, measured: &[(Way, Vec<CellMeasure>)]) -> String {
        let kind = kind_name(self.kind);
        let mut out = format!(
            "# Downstream: {kind}, {} seed{}\n\nEach way at the same env steps (steps of the robot); \
             measured over {} whole episodes with deterministic actions. `modskill downstream {kind} \
             --config <task config> --seeds {} --report`.\n\n",
            self.seeds,
            if self.seeds == 1 { "" } else { "s" },
            self.base.task.eval_episodes,
            self.seeds
        );
        let stat = |values: Vec<f64>, scale: f64, decimals: usize| {
            let s = SeedStats::of(&values);
            let ci = s.ci95.map_or(String::new(), |h| {
                format!(
                    " [{:.*}, {:.*}]",
                    decimals,
                    scale * (s.mean - h),
                    decimals,
                    scale * (s.mean + h)
                )
            });
            format!("{:.*} ± {:.*}{ci}", decimals, scale * s.mean, decimals, scale * s.std)
        };
        let flat_final = measured
            .iter()
            .find(|(w, _)| w.method == TaskMethod::Flat)
            .map(|(_, cells)| SeedStats::of(&cells.iter().map(|c| headline(&c.summary)).collect::<Vec<_>>()).mean);
        match self.kind {
            TaskKind::Goal => {
                out.push_str(
                    "| way | goals reached % | falls % | env steps to flat's final success (mean curve) |\n|---|---|---|---:|\n",
                );
            }
            TaskKind::Velocity => {
                out.push_str("| way | planar speed error (m/s) | within tolerance % | yaw-rate error (rad/s) | falls % | error on commands in the skills' range (m/s; share of steps %) | env steps to flat's final error (mean curve) |\n|---|---|---|---|---|---|---:|\n");
            }
        }
        for (way, cells) in measured {
            let of = |f: fn(&TaskSummary) -> f64| cells.iter().map(|c| f(&c.summary)).collect::<Vec<f64>>();
            let reach = match (flat_final, way.trains()) {
                (Some(target), true) => {
                    let curve =
                        Curve::over_seeds(&way.name(), &cells.iter().map(|c| c.curve.clone()).collect::<Vec<_>>());
                    let better = |y: f64| match self.kind {
                        TaskKind::Goal => y >= target,
                        TaskKind::Velocity => y <= target,
                    };
                    curve
                        .x
                        .iter()
                        .zip(&curve.mean)
                        .find(|(_, &y)| better(y))
                        .map_or("not reached".into(), |(x, _)| format!("{:.2} M", x / 1e6))
                }
                _ => "–".into(),
            };
            let name = way.name();
            match self.kind {
                TaskKind::Goal => {
                    let _ = writeln!(
                        out,
                        "| {name} | {} | {} | {reach} |",
                        stat(of(|s| s.success), 100.0, 1),
                        stat(of(|s| s.fell), 100.0, 1)
                    );
                }
                TaskKind::Velocity => {
                    let in_range = if cells.iter().all(|c| c.summary.in_range.is_some()) {
                        let range = |c: &CellMeasure| c.summary.in_range.unwrap_or((f64::NAN, 0.0));
                        let errors: Vec<f64> = cells.iter().map(|c| range(c).0).filter(|e| e.is_finite()).collect();
                        let error = match errors.len() {
                            0 => "no command inside".to_string(),
                            1 if cells.len() > 1 => {
                                format!("{} (the one seed with commands inside)", stat(errors, 1.0, 3))
                            }
                            n if n < cells.len() => {
                                format!("{} (the {n} seeds with commands inside)", stat(errors, 1.0, 3))
                            }
                            _ => stat(errors, 1.0, 3),
                        };
                        format!(
                            "{error}; {}",
                            stat(cells.iter().map(|c| range(c).1).collect(), 100.0, 1)
                        )
                    } else {
                        "–".into()
                    };
                    let _ = writeln!(
                        out,
                        "| {name} | {} | {} | {} | {} | {in_range} | {reach} |",
                        stat(of(|s| s.lin_vel_error), 1.0, 3),
                        stat(of(|s| s.within_tolerance), 100.0, 1),
                        stat(of(|s| s.yaw_rate_error), 1.0, 3),
                        stat(of(|s| s.fell), 100.0, 1)
                    );
                }
            }
        }
        match self.kind {
            TaskKind::Goal => {
                out.push_str("\nGoals reached by the goal's direction at the start (robot frame; 0° ahead, 90° left), all seeds:\n\n| way |");
                for s in 0..TRAVEL_SECTORS {
                    let _ = write!(out, " {:.0}° |", s as f64 * 360.0 / TRAVEL_SECTORS as f64);
                }
                out.push_str(&format!("\n|---|{}\n", "---:|".repeat(TRAVEL_SECTORS)));
                for (way, cells) in measured {
                    let _ = write!(out, "| {} |", way.name());
                    for s in 0..TRAVEL_SECTORS {
                        let (n, reached) = cells
                            .iter()
                            .map(|c| c.summary.by_direction[s])
                            .fold((0, 0), |(a, b), (n, r)| (a + n, b + r));
                        let _ = write!(out, " {reached}/{n} |");
                    }
                    out.push('\n');
                }
            }
            TaskKind::Velocity => {
                out.push_str("\nWhat each library's skills span (their mean body-frame velocities), by seed:\n\n");
                for (way, cells) in measured.iter().filter(|(w, _)| !w.trains()) {
                    let ranges: Vec<String> = cells
                        .iter()
                        .filter_map(|c| c.summary.skill_range.as_ref().map(range_text))
                        .collect();
                    let _ = writeln!(out, "- {}: {}", way.name(), ranges.join("; "));
                }
                out.push_str("\nPlanar speed error (m/s) by commanded v_x, the first seed's bins:\n\n");
                for (way, cells) in measured {
                    let bins: Vec<String> = cells[0]
                        .summary
                        .by_forward_command
                        .iter()
                        .map(|(center, _, error)| format!("{center:+.2}: {error:.2}"))
                        .collect();
                    let _ = writeln!(out, "- {}: {}", way.name(), bins.join(", "));
                }
            }
        }
        out.push_str(&format!(
            "\nPhysics audit of the measured episodes (MuJoCo's state at every physics step, mean ± std over the seeds): \
             over-speed when the 95th percentile of |q̇| / v_max exceeds 1, torque-bound when the joints are at the \
             torque limit more than {:.0} % of the time.\n\n\
             | way | over-speed episodes % | p95 of abs(q̇) / v_max | torque-bound episodes % | at the torque limit % | mechanical power (W) | all feet off the ground % | steps/s per foot |\n\
             |---|---|---|---|---|---|---|---|\n",
            100.0 * self.base.eval.saturated_fraction
        ));
        for (way, cells) in measured {
            let audited = |f: fn(&TaskAudit) -> f64| -> Vec<f64> {
                cells.iter().filter_map(|c| c.summary.audit.as_ref().map(f)).collect()
            };
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                way.name(),
                stat(audited(|a| a.over_speed), 100.0, 1),
                stat(audited(|a| a.speed_over_limit_p95), 1.0, 2),
                stat(audited(|a| a.torque_bound), 100.0, 1),
                stat(audited(|a| a.saturated_fraction), 100.0, 1),
                stat(audited(|a| a.mean_power), 1.0, 0),
                stat(audited(|a| a.airborne_fraction), 100.0, 1),
                stat(audited(|a| a.step_frequency), 1.0, 2),
            );
        }
        out
    }

    fn plot(&self, measured: &[(Way, Vec<CellMeasure>)]) -> Result<(), String> {
        let mut curves: Vec<Curve> = measured
            .iter()
            .filter(|(w, _)| w.trains())
            .map(|(w, cells)| Curve::over_seeds(&w.name(), &cells.iter().map(|c| c.curve.clone()).collect::<Vec<_>>()))
            .collect();
        let end = curves.iter().flat_map(|c| c.x.last().copied()).fold(0.0, f64::max);
        // A library does not train: its measure is a level line over the whole budget.
        for (way, cells) in measured.iter().filter(|(w, _)| !w.trains()) {
            let level = |c: &CellMeasure| {
                let y = headline(&c.summary);
                vec![(0.0, y), (end.max(1.0), y)]
            };
            curves.push(Curve::over_seeds(
                &way.name(),
                &cells.iter().map(level).collect::<Vec<_>>(),
            ));
        }
        let (title, y_label) = match self.kind {
            TaskKind::Goal => ("Goal reaching", "goals reached (share of episodes)"),
            TaskKind::Velocity => ("Velocity commands", "planar speed error (m/s)"),
        };
        for curve in &mut curves {
            curve.x.iter_mut().for_each(|x| *x /= 1e6);
        }
        let panel = Panel {
            title: title.into(),
            x_label: "env steps (millions of steps of the robot)".into(),
            y_label: y_label.into(),
            curves,
        };
        plot_panels(&self.dir().join("curves"), &[panel], (900, 560))
    }
}

impl DownstreamPlan {
    /// Each way's episodes of its first seed seen from above (paths.png), each up to its
    /// arrival: where its repertoire goes and which goals it misses.
    fn plot_paths(&self, measured: &[(Way, Vec<CellMeasure>)]) -> Result<(), String> {
        const SHOWN: usize = 24;
        let panels: Vec<PathPanel> = measured
            .iter()
            .map(|(way, cells)| PathPanel {
                label: format!("{} (seed {})", way.name(), self.base.seed),
                episodes: cells[0]
                    .summary
                    .measured
                    .iter()
                    .take(SHOWN)
                    .map(|e| EpisodePath {
                        // Up to the arrival: what the robot did to get there.
                        path: e.path[..e.arrived_at.map_or(e.path.len(), |a| (a + 1).min(e.path.len()))]
                            .iter()
                            .map(|p| (p[0], p[1]))
                            .collect(),
                        goal: (e.goal[0], e.goal[1]),
                        reached: e.reached,
                        fell: e.fell,
                    })
                    .collect(),
            })
            .collect();
        let goal = &self.base.task.goal;
        plot_episode_paths(
            &self.dir().join("paths"),
            &panels,
            3,
            goal.radius + 1.0,
            goal.success_radius,
        )
    }
}

/// Each cell's first episodes are recorded (their states kept) for the gallery.
pub(super) const GALLERY_EPISODES: usize = 3;

/// The task's headline measure: the share of goals reached, or the mean planar speed error.
pub fn headline(summary: &TaskSummary) -> f64 {
    match summary.kind {
        TaskKind::Goal => summary.success,
        TaskKind::Velocity => summary.lin_vel_error,
    }
}

pub fn kind_name(kind: TaskKind) -> &'static str {
    match kind {
        TaskKind::Goal => "goal",
        TaskKind::Velocity => "velocity",
    }
}

/// The study's ways by name (`--only`), or all of them.
pub fn select_ways(only: Option<&str>) -> Result<Vec<Way>, String> {
    match only {
        None => Ok(Way::all()),
        Some(name) => Way::parse(name).map(|w| vec![w]).ok_or_else(|| {
            let names: Vec<String> = Way::all().iter().map(Way::name).collect();
            format!(
                "no way `{name}` in the downstream study (its ways: {})",
                names.join(", ")
            )
        }),
    }
}
