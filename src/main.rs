//! The `modskill` command line.

mod cli;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};

use modskill::algo::{DeviceKind, RunDir};
use modskill::bench;
use modskill::config::Config;
use modskill::envs::EnvConfig;
use modskill::envs::FrictionCone;
use modskill::eval::{
    rollout_skills, write_qpos_csv, write_trajectory_csv, EvalConfig, EvaluatedSkills, OtherPhysics, TrainedPolicy,
};
use modskill::experiments::{compare_into, evaluate_run, report, train_cells, with_settle, Ablation, AblationPlan};
use modskill::models::{params_markdown, ActorCriticConfig, PolicyArch, Precision};
use modskill::robot_training::{default_run_dir, train_robot};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

#[derive(Parser)]
#[command(
    name = "modskill",
    version,
    about = "MOD-Skill: diverse locomotion skills for the Unitree A1, discovered without rewards"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Options every command that builds the robot env shares.
#[derive(clap::Args, Clone)]
struct EnvArgs {
    /// TOML run config (defaults: the paper's settings).
    #[arg(long)]
    config: Option<PathBuf>,
    /// The robot: a built-in one (a1, go2) or a robot file (as `--set env.robot=…`; its figures
    /// fill in what the config leaves out).
    #[arg(long)]
    robot: Option<String>,
    /// MJCF model to use instead of the robot file's (with the bodies, joints and feet the robot
    /// file names, e.g. MuJoCo Menagerie's).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Overrides a config field, as if written in the file: `--set skills.clip_total_at_zero=false`
    /// (repeatable; TOML values, bare words taken as strings).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    overrides: Vec<String>,
}

impl EnvArgs {
    fn load(&self) -> Result<Config> {
        let robot = self
            .robot
            .iter()
            .map(|r| format!("env.robot={}", toml::Value::String(r.clone())));
        let overrides: Vec<String> = robot.chain(self.overrides.iter().cloned()).collect();
        let mut config = Config::with_overrides(self.config.as_deref(), &overrides)?;
        if let Some(model) = &self.model {
            config.env.model = Some(model.clone());
        }
        Ok(config)
    }
}

#[derive(Subcommand)]
enum Command {
    /// Loads the model and checks the env: the robot stands under zero action, and random
    /// actions run whole episodes without divergence.
    Check {
        #[command(flatten)]
        env: EnvArgs,
        /// Parallel envs to check with.
        #[arg(long, default_value_t = 16)]
        envs: usize,
    },
    /// Trains a skill-conditioned policy (paper Algorithm 1) and writes the resolved config,
    /// the metrics log and checkpoints to the run folder.
    Train(TrainArgs),
    /// Runs one of the paper's ablations (train every variant × seed, evaluate, write
    /// results/<ablation>/: coverage table, reward curves, coverage figure).
    Ablation(AblationArgs),
    /// Evaluates a trained run: its coverage row, a per-skill summary and physics audit
    /// (<run>/skills.md, audit.csv). With --model, --cone or --impratio: sim-to-sim, the same in
    /// other physics beside the training physics (<run>/sim2sim-<label>/).
    Eval {
        /// The run folder (holding policy.bin and config.toml).
        #[arg(long)]
        run: PathBuf,
        /// Another MJCF with the names the run's robot file gives (e.g. MuJoCo Menagerie's
        /// unitree_a1/scene.xml or unitree_go2/scene.xml), simulated with its own damping,
        /// friction and contact settings.
        #[arg(long)]
        model: Option<PathBuf>,
        /// Friction cone to evaluate with instead of the model's.
        #[arg(long, value_enum)]
        cone: Option<FrictionCone>,
        /// MuJoCo impratio to evaluate with instead of the model's.
        #[arg(long)]
        impratio: Option<f64>,
        /// Seconds of zero action before each rollout instead of the run's eval.settle_s; 0 starts
        /// the policy at the drop onto the ground, as training episodes start. Writes into
        /// <run>/settle-<S>s/ (or the sim-to-sim folder with that suffix).
        #[arg(long)]
        settle: Option<f64>,
    },
    /// Evaluates several runs side by side (coverage under shared bounds, physics audit, reward
    /// balance) and writes the table to --out.
    Compare {
        /// A run folder; repeat for each run.
        #[arg(long = "run", required = true)]
        runs: Vec<PathBuf>,
        /// Where the markdown table goes.
        #[arg(long)]
        out: PathBuf,
        /// A config whose [eval] settings to use (default: the first run's).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Evaluate only each run's first K skills (eval.skills): runs of different N_k at the
        /// same number of skills.
        #[arg(long)]
        skills: Option<usize>,
        /// Seconds of zero action before each rollout instead of the settings' eval.settle_s (0:
        /// from the drop onto the ground, as training episodes start).
        #[arg(long)]
        settle: Option<f64>,
        /// Other physics to measure each run's transfer to, as `model=FILE,cone=elliptic,impratio=100`
        /// (any of the keys; repeatable): rows of the tables, and each run's sim2sim folder.
        #[arg(long = "transfer")]
        transfers: Vec<String>,
    },
    /// Rolls out one skill of a trained run and writes its trajectory as CSV.
    Play {
        #[arg(long)]
        run: PathBuf,
        #[arg(long)]
        skill: usize,
        /// Rollout length in seconds (default: the config's eval.seconds).
        #[arg(long)]
        seconds: Option<f64>,
        /// Output CSV (default: <run>/skill<K>.csv).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Renders a trained run's skills with MuJoCo (headless, through EGL), from the evaluation
    /// rollout: <out>/skill<K>.gif for each skill (and skill<K>.mp4 when ffmpeg is on the PATH),
    /// and, unless --skill is given, gallery.gif (every skill side by side, labelled with its
    /// speed and audit flags) and gallery-strip.png.
    Render {
        #[arg(long)]
        run: PathBuf,
        /// One skill only (default: every skill, and the gallery).
        #[arg(long)]
        skill: Option<usize>,
        /// Rollout length in seconds (default: the config's eval.seconds).
        #[arg(long)]
        seconds: Option<f64>,
        /// Output folder (default: <run>/render).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Writes a trained policy for deployment: DIR2/policy.onnx ([o^p, one_hot(k)] → action
    /// mean, normalizer inside) and DIR2/policy.json (observation layout, action scale, default
    /// pose, PD gains, motor limits, rates, skill count).
    Export {
        #[arg(long)]
        run: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Puts skills to use: trains a task policy (velocity commands or goal reaching; flat, or a
    /// high-level policy over a run's frozen skills) or measures one, or a zero-shot skill library.
    Task {
        #[command(subcommand)]
        what: cli::TaskCommand,
    },
    /// The downstream study of a task: flat PPO, a high-level policy over each skill source
    /// (SD1, MD, METRA, untrained), each source's zero-shot library, at the same env steps;
    /// trains what is missing, measures, writes results/downstream/<task>/.
    Downstream(cli::DownstreamArgs),
    /// Prints facts about the project's pieces.
    Info {
        #[command(subcommand)]
        what: InfoWhat,
    },
    /// Measures throughput (physics, networks, the whole training loop, per backend) in one
    /// run and writes the tables to results/bench.md.
    Bench(BenchArgs),
}

#[derive(clap::Args)]
struct TrainArgs {
    #[command(flatten)]
    env: EnvArgs,
    /// Discriminator preset (overrides the config's set, keeps its training settings).
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(modskill::models::PRESETS))]
    discriminator: Option<String>,
    /// Policy architecture (overrides the config).
    #[arg(long, value_enum)]
    policy: Option<PolicyArch>,
    /// Seed of the networks, the envs and the skill draws (overrides the config)
    #[arg(long)]
    seed: Option<u64>,
    /// Training iterations (overrides the config).
    #[arg(long)]
    iterations: Option<usize>,
    /// burn backend (overrides the config).
    #[arg(long, value_enum)]
    device: Option<DeviceKind>,
    /// Run folder (default: runs/<policy>-<discriminator>-seed<seed>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the run in this folder from its checkpoint, with its config.
    #[arg(long, conflicts_with = "out")]
    resume: Option<PathBuf>,
    /// With --resume: continue although the folder's config.toml differs from the config the
    /// checkpoint was trained with (the new values apply from the next iteration on).
    #[arg(long, requires = "resume")]
    accept_config_changes: bool,
}

#[derive(clap::Args)]
struct AblationArgs {
    #[arg(value_enum)]
    which: Ablation,
    /// Base config (default: configs/quick.toml).
    #[arg(long, default_value = "configs/quick.toml")]
    config: PathBuf,
    /// The robot (a1, go2 or a robot file) instead of the config's, its figures filled in from its
    /// robot file.
    #[arg(long)]
    robot: Option<String>,
    /// Seeds per variant: every table cell is their mean ± std with a 95 % interval.
    #[arg(long, default_value_t = 3)]
    seeds: usize,
    /// Only this variant (with --seed: only that cell), e.g. for one job of a Slurm array.
    #[arg(long)]
    only: Option<String>,
    /// With --only: the seed index in 0..seeds (the run uses the config's seed + this).
    #[arg(long, requires = "only")]
    seed: Option<usize>,
    /// Skip training: rebuild the tables and figures from the runs that exist.
    #[arg(long)]
    report: bool,
    /// Where the ablation folders go.
    #[arg(long, default_value = "results")]
    results: PathBuf,
    /// Delete the selected cells' run folders and train them again from scratch (by default,
    /// cells already trained in --results are skipped and only the tables are rebuilt).
    #[arg(long, conflicts_with = "report")]
    retrain: bool,
    /// Print the grid's cells, one "variant seed-index" per line, and stop: what a cluster
    /// array indexes (scripts/slurm/).
    #[arg(long, conflicts_with_all = ["report", "retrain"])]
    cells: bool,
}

#[derive(clap::Args)]
struct BenchArgs {
    #[arg(value_enum, default_value = "all")]
    what: BenchWhat,
    /// Config whose training settings the loop measurement uses.
    #[arg(long, default_value = "configs/quick.toml")]
    config: PathBuf,
    /// Env counts of the physics measurement, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [64, 256])]
    envs: Vec<usize>,
    /// Env counts of the training-loop measurement, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [64, 256, 1024])]
    loop_envs: Vec<usize>,
    /// Policy steps per physics measurement.
    #[arg(long, default_value_t = 1000)]
    steps: usize,
    /// Backends of the network and loop measurements (ndarray and wgpu need their cargo features).
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [DeviceKind::Flex])]
    backends: Vec<DeviceKind>,
    /// Precisions of the networks' products, each measured beside the others (bf16 on flex only,
    /// where the CPU has AVX-512-BF16).
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [Precision::F32, Precision::Bf16])]
    precisions: Vec<Precision>,
    /// Where to write the markdown tables.
    #[arg(long, default_value = "results/bench.md")]
    out: PathBuf,
    /// A Python with PyTorch: also run the reference training step in f32
    /// (../shared/reference/torch_mlp_step.py) and with bf16 autocast
    /// (scripts/torch_mlp_step_autocast.py), B = 4096, in this run, for the ratios.
    #[arg(long)]
    torch: Option<PathBuf>,
}

#[derive(Subcommand)]
enum InfoWhat {
    /// Parameter counts of the MLP, MoE and OMoE policies and of the discriminator sets.
    Models {
        /// N_k, the number of skills (paper: 100).
        #[arg(long, default_value_t = 100)]
        skills: usize,
        /// The robot whose observation and action sizes the networks take: a built-in one (a1,
        /// go2) or a robot file.
        #[arg(long, default_value = "a1")]
        robot: String,
    },
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum BenchWhat {
    /// Everything below, in one run.
    All,
    /// Physics alone (1 thread, all threads) vs the vectorized env with random actions.
    Physics,
    /// The networks and the whole training loop, per backend.
    Training,
}

/// The exit status of a training stopped by a signal (128 + SIGINT, as a shell reports it), so a
/// script's `cell a && cell b` does not go on to the next cell.
const EXIT_INTERRUPTED: i32 = 130;

fn main() {
    modskill::allocator::keep_freed_memory();
    if let Err(err) = dispatch(Cli::parse()) {
        eprintln!("error: {err:#}");
        std::process::exit(1);
    }
}

fn dispatch(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Check { env, envs } => check(&env.load()?, envs),
        Command::Train(args) => train(args),
        Command::Ablation(args) => ablation(args),
        Command::Eval {
            run,
            model,
            cone,
            impratio,
            settle,
        } => evaluate(&run, &OtherPhysics { model, cone, impratio }, settle),
        Command::Compare {
            runs,
            out,
            config,
            skills,
            settle,
            transfers,
        } => compare(&runs, &transfers, &out, config.as_deref(), skills, settle),
        Command::Play {
            run,
            skill,
            seconds,
            out,
        } => play(&run, skill, seconds, out),
        Command::Render {
            run,
            skill,
            seconds,
            out,
        } => render(&run, skill, seconds, out),
        Command::Export { run, out } => {
            let [onnx, spec] = modskill::export::export(&run, &out)?;
            println!("written {} and {}", onnx.display(), spec.display());
            Ok(())
        }
        Command::Task { what } => cli::task(what),
        Command::Downstream(args) => cli::downstream(args),
        Command::Info {
            what: InfoWhat::Models { skills, robot },
        } => info_models(skills, &robot),
        Command::Bench(args) => bench_all(&args),
    }
}

fn check(config: &Config, num_envs: usize) -> Result<()> {
    if num_envs == 0 {
        bail!("--envs must be at least 1");
    }
    let report = modskill::envs::check_env(&config.env, config.seed, num_envs)?;
    print!("{}", report.text);
    if !report.stands {
        bail!("the robot does not stand under zero action: check the model and the PD gains");
    }
    Ok(())
}

/// The config a run trains with: a resumed folder's own config.toml (unless --config names
/// another), or the one --config and --set give.
fn run_config(resume: Option<&std::path::Path>, env: &EnvArgs) -> Result<Config> {
    if resume.is_some() && !env.overrides.is_empty() {
        bail!("--set cannot change a run being resumed: it continues with its own config.toml");
    }
    Ok(match (resume, &env.config) {
        (Some(dir), None) => Config::from_file(&RunDir::new(dir).config())?,
        _ => env.load()?,
    })
}

fn train(args: TrainArgs) -> Result<()> {
    if let Some(dir) = &args.resume {
        let run = RunDir::new(dir);
        if !run.config().exists() || !(run.checkpoint().exists() || run.previous_checkpoint().exists()) {
            bail!(
                "{} is not a run folder to resume: it has no {} (a run folder holds config.toml, log.csv, \
                 checkpoint.bin and policy.bin)",
                dir.display(),
                if run.config().exists() {
                    "checkpoint.bin"
                } else {
                    "config.toml"
                }
            );
        }
    }
    let mut config = run_config(args.resume.as_deref(), &args.env)?;
    if let Some(model) = &args.env.model {
        config.env.model = Some(model.clone());
    }
    if let Some(preset) = &args.discriminator {
        // The preset's set, the config's training settings for it ([discriminator] epochs, …).
        config.discriminator = config.discriminator.with_preset(preset)?;
    }
    if let Some(arch) = args.policy {
        config.policy.arch = arch;
    }
    if let Some(seed) = args.seed {
        config.seed = seed;
    }
    if let Some(iterations) = args.iterations {
        config.train.iterations = iterations;
    }
    if let Some(device) = args.device {
        config.train.device = device;
    }
    config.validate()?;
    let dir = args.resume.or(args.out).unwrap_or_else(|| default_run_dir(&config));
    let stop = stop_on_signal()?;
    train_robot(
        &config,
        &dir,
        &stop,
        &dir.display().to_string(),
        args.accept_config_changes,
    )?;
    if stop.load(Ordering::SeqCst) {
        println!(
            "interrupted: checkpoint written; continue with `modskill train --resume {}`",
            dir.display()
        );
        std::process::exit(EXIT_INTERRUPTED);
    }
    println!("done: {}", dir.display());
    Ok(())
}

fn ablation(args: AblationArgs) -> Result<()> {
    let AblationArgs {
        which,
        config: config_path,
        robot,
        seeds,
        only,
        seed,
        report: report_only,
        results,
        retrain,
        cells,
    } = args;
    if seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let overrides: Vec<String> = robot
        .iter()
        .map(|r| format!("env.robot={}", toml::Value::String(r.clone())))
        .collect();
    let base = Config::with_overrides(Some(&config_path), &overrides)?;
    if let Some(variant) = &only {
        which.configure(&base, variant, 0)?;
    }
    if let Some(s) = seed.filter(|&s| s >= seeds) {
        bail!(
            "--seed {s} is out of range: seed indices run from 0 to --seeds − 1 = {}",
            seeds - 1
        );
    }
    let plan = AblationPlan {
        ablation: which,
        base,
        config_label: match &robot {
            Some(r) => format!("{} --robot {r}", config_path.display()),
            None => config_path.display().to_string(),
        },
        seeds,
        results,
        only: only.map(|variant| (variant, seed)),
        retrain,
    };
    if cells {
        for (variant, seed) in plan.cells() {
            println!("{variant} {seed}");
        }
        return Ok(());
    }
    if !report_only {
        let stop = stop_on_signal()?;
        train_cells(&plan, &stop)?;
        if stop.load(Ordering::SeqCst) {
            println!("interrupted: rerun the same command to resume");
            std::process::exit(EXIT_INTERRUPTED);
        }
    }
    if plan.only.is_some() && !report_only {
        println!("cell trained; build the tables with --report once every cell has finished");
        return Ok(());
    }
    let table = report(&plan)?;
    println!("{table}\nwritten to {}", plan.dir().display());
    Ok(())
}

/// `settle`: seconds of zero action before each rollout, instead of the settings' own; its
/// results go into their own folder, so that the run's skills.md and audit.csv stay as they are.
fn evaluate(run: &Path, other: &OtherPhysics, settle: Option<f64>) -> Result<()> {
    print!("{}", evaluate_run(run, other, settle, &bench::command_line())?);
    Ok(())
}

fn compare(
    runs: &[PathBuf],
    transfers: &[String],
    out: &Path,
    config: Option<&Path>,
    skills: Option<usize>,
    settle: Option<f64>,
) -> Result<()> {
    let settings = match config {
        Some(path) => Config::from_file(path)?.eval,
        None => TrainedPolicy::load(&runs[0])?.config.eval,
    };
    let mut eval = with_settle(settings, settle)?;
    if let Some(k) = skills {
        eval.skills = k;
    }
    let others: Vec<OtherPhysics> = transfers
        .iter()
        .map(|spec| OtherPhysics::parse(spec))
        .collect::<Result<_, _>>()?;
    print!("{}", compare_into(runs, &others, out, &eval, &bench::command_line())?);
    Ok(())
}

/// The run's evaluation settings, with the rollout `seconds` long where given.
fn eval_for(policy: &TrainedPolicy, seconds: Option<f64>) -> EvalConfig {
    let mut eval = policy.config.eval.clone();
    if let Some(s) = seconds {
        eval.seconds = s;
        eval.transient_s = eval.transient_s.min(s / 2.0);
    }
    eval
}

fn render(run: &Path, skill: Option<usize>, seconds: Option<f64>, out: Option<PathBuf>) -> Result<()> {
    let policy = TrainedPolicy::load(run)?;
    let eval = eval_for(&policy, seconds);
    let skills = EvaluatedSkills::new(&policy, &policy.config.env, &eval)?;
    let out = out.unwrap_or_else(|| run.join("render"));
    let which: Vec<usize> = match skill {
        Some(k) => vec![k],
        None => (0..policy.config.skills.count).collect(),
    };
    if let Some(&bad) = which.iter().find(|&&k| k >= policy.config.skills.count) {
        bail!(
            "--skill {bad} does not exist: the run has {} skills",
            policy.config.skills.count
        );
    }
    let mut written = modskill::render::render_skills(&skills, &which, &out)?;
    if skill.is_none() {
        let gallery = modskill::render::write_gallery(&skills, eval.transient_s, &out, "gallery")?;
        written.extend([gallery.animation, gallery.strip]);
    }
    for path in &written {
        println!("{}", path.display());
    }
    if !written.iter().any(|p| p.extension().is_some_and(|e| e == "mp4")) {
        println!("(no MP4: ffmpeg is not on the PATH)");
    }
    Ok(())
}

fn play(run: &Path, skill: usize, seconds: Option<f64>, out: Option<PathBuf>) -> Result<()> {
    let policy = TrainedPolicy::load(run)?;
    let eval = eval_for(&policy, seconds);
    let trajectory = rollout_skills(&policy, &[skill], &eval)?.remove(0);
    let out = out.unwrap_or_else(|| run.join(format!("skill{skill}.csv")));
    write_trajectory_csv(&trajectory, &policy.robot, &out)?;
    let qpos = out.with_extension("qpos.csv");
    write_qpos_csv(&trajectory, &qpos)?;
    let steps = trajectory.motion.len();
    match trajectory.fell_at {
        Some(t) => print!("skill {skill} fell after {t:.2} s; "),
        None => print!("skill {skill}: "),
    }
    println!(
        "{steps} steps written to {} (MuJoCo qpos: {})",
        out.display(),
        qpos.display()
    );
    Ok(())
}

/// SIGINT / SIGTERM finish the current iteration, write a checkpoint and exit 0; a second
/// signal exits at once.
fn stop_on_signal() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("\nstopping after this iteration (signal again to quit at once)");
    })
    .context("cannot install the SIGINT/SIGTERM handler")?;
    Ok(stop)
}

fn info_models(n_skills: usize, robot: &str) -> Result<()> {
    if n_skills == 0 {
        bail!("--skills must be at least 1");
    }
    let robot = EnvConfig::for_robot(robot)?.robot()?;
    let policy = ActorCriticConfig::new(robot.policy_obs_size(), n_skills, robot.num_joints());
    print!("{}", params_markdown(&policy, &robot.motion_layout(), &[256, 256, 128]));
    Ok(())
}

fn bench_all(args: &BenchArgs) -> Result<()> {
    let out = &args.out;
    let md = bench::report::report(&bench::report::BenchSettings {
        config: &args.config,
        physics_only: args.what == BenchWhat::Physics,
        envs: &args.envs,
        loop_envs: &args.loop_envs,
        steps: args.steps,
        backends: &args.backends,
        precisions: &args.precisions,
        torch: args.torch.as_deref(),
        command: &bench::command_line(),
    })?;
    print!("{md}");
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    std::fs::write(out, md).with_context(|| format!("cannot write {}", out.display()))?;
    println!("\nwritten to {}", out.display());
    Ok(())
}
