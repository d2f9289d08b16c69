//! The commands that put skills to use: `modskill task` (one task run, trained or measured) and
//! `modskill downstream` (the study of every way of solving a task).

use std::path::PathBuf;
use std::sync::atomic::Ordering;

use anyhow::{bail, Result};
use clap::Subcommand;

use modskill::algo::RunDir;
use modskill::config::Config;
use modskill::tasks::TaskKind;

use crate::{run_config, stop_on_signal, EnvArgs, EXIT_INTERRUPTED};

#[derive(Subcommand)]
pub enum TaskCommand {
    /// Trains the task policy of a config's [task] (method flat or hierarchical) into a run
    /// folder, resumably, as `train` does.
    Train {
        #[command(flatten)]
        env: EnvArgs,
        #[arg(long)]
        seed: Option<u64>,
        #[arg(long)]
        iterations: Option<usize>,
        /// Run folder (default: runs/task-<kind>-<method>-seed<seed>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Continue the task run in this folder from its checkpoint, with its config.
        #[arg(long, conflicts_with = "out")]
        resume: Option<PathBuf>,
    },
    /// Measures a task over whole episodes: a trained task run (--run), or the zero-shot skill
    /// library of a config whose [task] method is "library". Writes task.md to the run folder
    /// (or --out) and prints it.
    Eval {
        /// A trained task run.
        #[arg(long, conflicts_with = "config")]
        run: Option<PathBuf>,
        #[command(flatten)]
        env: EnvArgs,
        /// Episodes, one env each.
        #[arg(long, default_value_t = 64)]
        episodes: usize,
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(clap::Args)]
pub struct DownstreamArgs {
    #[arg(value_enum)]
    task: TaskKind,
    /// The task config: the flat cell's settings (each cell sets its method and skills).
    #[arg(long, default_value = "configs/task-quick.toml")]
    config: PathBuf,
    #[arg(long, default_value_t = 3)]
    seeds: usize,
    /// Only this way (flat, hierarchical-<source>, library-<source>): its cells are trained
    /// and measured (measure.csv, task.md), not reported; a job of its own.
    #[arg(long)]
    only: Option<String>,
    /// With --only: only this seed index.
    #[arg(long, requires = "only")]
    seed: Option<usize>,
    /// Skip training: measure and report the cells that exist.
    #[arg(long)]
    report: bool,
    /// Where the skill runs are and the study goes.
    #[arg(long, default_value = "results")]
    results: PathBuf,
}

pub fn downstream(args: DownstreamArgs) -> Result<()> {
    use modskill::experiments::{select_ways, DownstreamPlan};
    if args.seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let plan = DownstreamPlan {
        base: Config::from_file(&args.config)?,
        kind: args.task,
        results: args.results,
        seeds: args.seeds,
    };
    let ways = select_ways(args.only.as_deref()).map_err(anyhow::Error::msg)?;
    if !args.report {
        let seeds: Vec<usize> = match args.seed {
            Some(s) if s >= args.seeds => bail!("--seed {s} is not below --seeds {}", args.seeds),
            Some(s) => vec![s],
            None => (0..args.seeds).collect(),
        };
        let stop = stop_on_signal()?;
        plan.train(&ways, &seeds, &stop)?;
        if stop.load(Ordering::SeqCst) {
            println!("interrupted: rerun the same command to resume");
            std::process::exit(EXIT_INTERRUPTED);
        }
        if args.only.is_some() {
            // One way's cells, measured where they train: the report reads their measure.csv.
            for way in &ways {
                for &s in &seeds {
                    plan.measure(way, s)?;
                }
            }
            return Ok(());
        }
    }
    let text = plan.report(&ways)?;
    print!("{text}");
    println!("written {}", plan.dir().display());
    Ok(())
}

pub fn task(what: TaskCommand) -> Result<()> {
    use modskill::task_training::{default_task_dir, evaluate_task, train_task};
    match what {
        TaskCommand::Train {
            env,
            seed,
            iterations,
            out,
            resume,
        } => {
            let mut config = run_config(resume.as_deref(), &env)?;
            if let Some(seed) = seed {
                config.seed = seed;
            }
            if let Some(iterations) = iterations {
                config.train.iterations = iterations;
            }
            config.validate()?;
            let dir = resume.or(out).unwrap_or_else(|| default_task_dir(&config));
            let stop = stop_on_signal()?;
            train_task(&config, &dir, &stop, &dir.display().to_string())?;
            if stop.load(Ordering::SeqCst) {
                println!(
                    "interrupted: checkpoint written; continue with `modskill task train --resume {}`",
                    dir.display()
                );
                std::process::exit(EXIT_INTERRUPTED);
            }
            println!("done: {}", dir.display());
            Ok(())
        }
        TaskCommand::Eval {
            run,
            env,
            episodes,
            out,
        } => {
            if episodes == 0 {
                bail!("--episodes must be at least 1");
            }
            let config = match &run {
                Some(dir) => Config::from_file(&RunDir::new(dir).config())?,
                None => env.load()?,
            };
            let policy = run.as_ref().map(|dir| RunDir::new(dir).policy());
            let summary = evaluate_task(&config, policy.as_deref(), episodes, 0, true)?;
            let title = match &run {
                Some(dir) => format!("{:?} task, {}", config.task.kind, dir.display()),
                None => format!(
                    "{:?} task, the skill library of {:?}",
                    config.task.kind, config.task.skills
                ),
            };
            let text = summary.markdown(&title);
            let dir = out
                .or(run)
                .ok_or_else(|| anyhow::anyhow!("--out is needed for a library's measurement"))?;
            std::fs::create_dir_all(&dir)?;
            std::fs::write(dir.join("task.md"), &text)?;
            print!("{text}");
            Ok(())
        }
    }
}
