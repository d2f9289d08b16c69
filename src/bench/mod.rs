//! `modskill bench`: throughput measured on this machine, in one run, as ratios: physics and
//! the training loop here, the networks in `networks`, the PyTorch reference in `torch`.

pub mod blocks;
pub mod ceiling;
pub mod networks;
pub mod phase_products;
pub mod products;
pub mod report;
pub mod saving;
pub mod step_apart;
pub mod stolen;
pub mod torch;

pub use ceiling::{network_flops_per_env_step, IterationCeiling, MATMUL_SAMPLES_PER_ITERATION};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt::Write as _;
use std::time::Instant;

use crate::algo::{Phase, PhaseTimes};
use crate::envs::{ContactConfig, EnvConfig, FrictionCone, RobotContext, RobotEnv, RobotEnvError, RobotVecEnv, VecEnv};
use crate::models::Precision;

/// One row of the physics table.
#[derive(Debug, Clone)]
pub struct PhysicsRow {
    pub num_envs: usize,
    /// Physics alone (PD law + mj_step × decimation) on one thread, policy-steps/s.
    pub physics_1_thread: f64,
    /// Physics alone on every thread.
    pub physics_all_threads: f64,
    /// The whole vectorized env (physics, observations, rewards, contacts, resets) on every
    /// thread, with random actions.
    pub vec_env: f64,
    pub threads: usize,
}

impl PhysicsRow {
    pub fn vec_env_over_physics(&self) -> f64 {
        self.vec_env / self.physics_all_threads
    }
}

/// Random actions in [−1, 1] for `num_envs` envs of `joints` joints, the same sequence for
/// every measurement.
fn random_actions(num_envs: usize, joints: usize, steps: usize, seed: u64) -> Vec<Vec<f32>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..steps)
        .map(|_| (0..num_envs * joints).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect()
}

fn physics_only(env: &mut RobotVecEnv, actions: &[Vec<f32>], parallel: bool) -> f64 {
    env.reset();
    let start = Instant::now();
    for step_actions in actions {
        let simulate = |i: usize, e: &mut RobotEnv, ctx: &RobotContext| {
            let n = ctx.num_joints();
            e.simulate(ctx, &step_actions[i * n..(i + 1) * n]);
        };
        if parallel {
            env.par_for_each_env(simulate);
        } else {
            env.for_each_env(simulate);
        }
    }
    (env.num_envs() * actions.len()) as f64 / start.elapsed().as_secs_f64()
}

fn vec_env_steps(env: &mut RobotVecEnv, actions: &[Vec<f32>]) -> f64 {
    env.reset();
    let start = Instant::now();
    for step_actions in actions {
        env.step(step_actions).expect("actions have the env's shape");
    }
    (env.num_envs() * actions.len()) as f64 / start.elapsed().as_secs_f64()
}

/// Measures physics alone (1 thread, all threads) and the vectorized env for each env count.
pub fn physics(config: &EnvConfig, env_counts: &[usize], steps: usize) -> Result<Vec<PhysicsRow>, RobotEnvError> {
    let warmup = (steps / 10).max(5);
    env_counts
        .iter()
        .map(|&num_envs| {
            let config = EnvConfig {
                num_envs,
                ..config.clone()
            };
            let mut env = RobotVecEnv::new(&config, 0)?;
            let actions = random_actions(num_envs, env.action_size(), steps, 1);
            vec_env_steps(&mut env, &actions[..warmup]);
            let physics_1_thread = physics_only(&mut env, &actions, false);
            let physics_all_threads = physics_only(&mut env, &actions, true);
            let vec_env = vec_env_steps(&mut env, &actions);
            Ok(PhysicsRow {
                num_envs,
                physics_1_thread,
                physics_all_threads,
                vec_env,
                threads: env.threads(),
            })
        })
        .collect()
}

/// Physics under each friction cone MuJoCo offers, at one env count: what the choice costs.
pub fn contact_settings(
    config: &EnvConfig,
    num_envs: usize,
    steps: usize,
) -> Result<Vec<(&'static str, PhysicsRow)>, RobotEnvError> {
    let settings = [
        (
            "pyramidal cone, impratio 1 (the built-in model)",
            FrictionCone::Pyramidal,
            1.0,
        ),
        ("elliptic cone, impratio 1", FrictionCone::Elliptic, 1.0),
        (
            "elliptic cone, impratio 100 (Menagerie's A1)",
            FrictionCone::Elliptic,
            100.0,
        ),
    ];
    settings
        .into_iter()
        .map(|(label, cone, impratio)| {
            let contact = ContactConfig {
                cone: Some(cone),
                impratio: Some(impratio),
            };
            let row = physics(
                &EnvConfig {
                    contact,
                    ..config.clone()
                },
                &[num_envs],
                steps,
            )?
            .remove(0);
            Ok((label, row))
        })
        .collect()
}

pub fn contact_markdown(rows: &[(&str, PhysicsRow)]) -> String {
    let mut md = String::new();
    let base = rows[0].1.physics_all_threads;
    let _ = writeln!(
        md,
        "\n## Contact settings (policy steps/s at {} envs, {} threads, same run)\n",
        rows[0].1.num_envs, rows[0].1.threads
    );
    let _ = writeln!(
        md,
        "| contact | physics | vec env | physics relative to the first row |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|");
    for (label, r) in rows {
        let _ = writeln!(
            md,
            "| {label} | {:.0} | {:.0} | {:.2}× |",
            r.physics_all_threads,
            r.vec_env,
            r.physics_all_threads / base
        );
    }
    md
}

/// This process's command line, as `modskill …` whatever path started it.
pub fn command_line() -> String {
    std::iter::once("modskill".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The machine a measurement ran on: core count and CPU model.
pub fn machine_description() -> String {
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|info| {
            info.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    format!("{cores} cores, {cpu}")
}

/// Today's date (UTC) as YYYY-MM-DD.
pub fn today() -> String {
    let days = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() / 86_400) as i64;
    // Civil-from-days (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}")
}

/// The physics table in markdown, with the machine, date and command.
pub fn physics_markdown(rows: &[PhysicsRow], command: &str, steps: usize) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "## Physics throughput (policy steps/s; 1 policy step = 4 MuJoCo steps + PD)\n"
    );
    let _ = writeln!(md, "- command: `{command}`");
    let _ = writeln!(md, "- machine: {}; date: {}", machine_description(), today());
    let _ = writeln!(
        md,
        "- {steps} policy steps per measurement, random actions in [-1, 1], all measurements in this one run\n"
    );
    let _ = writeln!(
        md,
        "| envs | physics, 1 thread | physics, {} threads | vec env, {} threads | vec env / physics |",
        rows[0].threads, rows[0].threads
    );
    let _ = writeln!(md, "|---:|---:|---:|---:|---:|");
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {:.0} | {:.0} | {:.0} | {:.1}% |",
            r.num_envs,
            r.physics_1_thread,
            r.physics_all_threads,
            r.vec_env,
            100.0 * r.vec_env_over_physics()
        );
    }
    md
}

/// The whole training loop of one backend at one env count.
#[derive(Debug, Clone)]
pub struct LoopRow {
    pub backend: crate::algo::DeviceKind,
    pub precision: Precision,
    pub num_envs: usize,
    pub rollout: f64,
    pub update: f64,
    pub total: f64,
    /// Floating-point operations of the networks per env step: inference, the discriminators'
    /// reward and update, PPO's epochs (see `network_flops_per_env_step`).
    pub flops_per_env_step: f64,
    /// The measured iteration's phases (run beside the write of the checkpoint before it, as in
    /// `train`), and what one checkpoint costs in each of its parts.
    pub phases: PhaseTimes,
    pub saving: saving::Saving,
    /// The bound on `total` at the moment of the measured iteration (`IterationCeiling`).
    pub ceiling: IterationCeiling,
    /// The same at the median rate of those products: what a shared machine's typical moment
    /// allows, where the ceiling takes its best.
    pub typical_ceiling: IterationCeiling,
    /// Env steps per iteration.
    pub samples: usize,
    /// total / the iteration's ceiling of every measured iteration, lowest first: how far a shared
    /// machine's moments spread the row's ratio.
    pub ratios: Vec<f64>,
    /// The products of one more iteration by shape and by phase, where they run on modskill's f32
    /// op (flex).
    pub products: Option<products::Products>,
    /// The share of the CPU the hypervisor took during the measured iteration (`stolen`).
    pub stolen: Option<f64>,
}

/// Iterations measured per loop row, after one warm-up; the row is the one of the median total
/// env-steps/s.
pub const LOOP_ITERATIONS: usize = 5;

/// The training loop with `base`'s settings at `num_envs` envs on `backend` in `precision`: its
/// env-steps/s, phases and ceiling in `LOOP_ITERATIONS` iterations after one warm-up, then one more
/// iteration's products by shape and by phase.
pub fn training_loop(
    base: &crate::config::Config,
    backend: crate::algo::DeviceKind,
    precision: Precision,
    num_envs: usize,
) -> Result<LoopRow, crate::robot_training::RobotTrainError> {
    let mut config = base.clone();
    config.env.num_envs = num_envs;
    config.train.device = backend;
    config.train.precision = precision;
    let mut trainer = crate::robot_training::robot_trainer(&config)?;
    let device = backend
        .open()
        .map_err(|e| crate::robot_training::RobotTrainError::Other(e.to_string()))?;
    let policy_weights = burn::module::Module::num_params(trainer.model()) as f64;
    let disc_weights = trainer.objective().num_params() as f64;
    let flops_per_env_step = network_flops_per_env_step(&config, policy_weights, disc_weights);
    let samples = (config.env.num_envs * config.train.steps_per_env) as f64;
    trainer.train_iteration()?; // warm-up: allocations, first-touch of buffers
    let mut checkpoints = saving::CheckpointsBeside::new()?;
    let mut measured = (0..LOOP_ITERATIONS)
        .map(|_| {
            let mut rates = networks::matmul_rates(&device, precision, MATMUL_SAMPLES_PER_ITERATION);
            checkpoints.write(&trainer)?;
            let (stats, stolen) = stolen::stolen_during(|| trainer.train_iteration());
            let stats = stats?;
            checkpoints.finish()?;
            rates.extend(networks::matmul_rates(&device, precision, MATMUL_SAMPLES_PER_ITERATION));
            rates.sort_by(f64::total_cmp);
            let at = |rate| IterationCeiling::of(&stats.phases, samples, flops_per_env_step, rate);
            let ceilings = [at(rates[rates.len() - 1]), at(rates[rates.len() / 2])];
            Ok((ceilings, stats, stolen))
        })
        .collect::<Result<Vec<_>, crate::robot_training::RobotTrainError>>()?;
    measured.sort_by(|(_, a, _), (_, b, _)| a.total_steps_per_s.total_cmp(&b.total_steps_per_s));
    let mut ratios: Vec<f64> = measured
        .iter()
        .map(|([ceiling, _], s, _)| s.total_steps_per_s / ceiling.steps_per_s)
        .collect();
    ratios.sort_by(f64::total_cmp);
    let ([ceiling, typical_ceiling], s, stolen) = &measured[LOOP_ITERATIONS / 2];
    let saving = saving::time_saving(&trainer)?;
    let products = match (backend, precision) {
        (crate::algo::DeviceKind::Flex, Precision::F32) => {
            let (stats, recorded) = crate::models::f32_gemm::record_products(|| trainer.train_iteration());
            Some(products::Products::of(&recorded, &stats?.phase_spans))
        }
        _ => None,
    };
    Ok(LoopRow {
        backend,
        precision,
        num_envs,
        rollout: s.rollout_steps_per_s,
        update: s.update_steps_per_s,
        total: s.total_steps_per_s,
        flops_per_env_step,
        phases: s.phases,
        saving,
        ceiling: *ceiling,
        typical_ceiling: *typical_ceiling,
        samples: samples as usize,
        ratios,
        products,
        stolen: *stolen,
    })
}

/// The networks and training-loop tables in markdown.
pub fn networks_markdown(
    networks: &[networks::NetworkRow],
    step_apart: Option<&step_apart::StepApart>,
    loops: &[LoopRow],
    physics: &[PhysicsRow],
    minibatch: usize,
    envs: usize,
    config_label: &str,
) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "\n## Networks (paper sizes: MLP [256, 256, 128], ELU; MD discriminators)\n"
    );
    let _ = writeln!(
        md,
        "| backend | matmul [4096, 256] × [256, 256], the fastest of {} (GFLOP/s) | MLP train step, B = 4096 (ms) | same with ReLU (ms) | ELU fwd+bwd 4096×256: burn's / modskill's fused / ReLU (ms) | inference, B = {envs} (samples/s) | PPO minibatch step, B = {minibatch} (samples/s) | discriminator step, B = {minibatch} (samples/s) |",
        networks::MATMUL_SAMPLES
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|---:|---:|");
    for n in networks {
        let _ = writeln!(
            md,
            "| {} | {:.0} | {:.1} | {:.1} | {:.1} / {:.1} / {:.1} | {:.0} | {:.0} | {:.0} |",
            n.label(),
            n.matmul_gflops,
            n.mlp_step_elu_ms,
            n.mlp_step_relu_ms,
            n.activation_ms[0],
            n.activation_ms[1],
            n.activation_ms[2],
            n.inference,
            n.ppo_update,
            n.discriminator_update
        );
    }
    if let Some(s) = step_apart {
        md.push_str(&step_apart::step_apart_markdown(s));
    }
    let _ = writeln!(
        md,
        "\n## The whole training loop ({config_label}; env-steps/s, the median of {LOOP_ITERATIONS} iterations after one warm-up)\n"
    );
    let _ = writeln!(
        md,
        "| backend | envs | rollout | update | total | total / physics alone (all threads) | network GFLOP per 1000 env steps | ceiling from the physics and network tables | matmul rate around the iteration, the faster of before and after (GFLOP/s) | the iteration's ceiling | total / the iteration's ceiling | total / the iteration's ceiling in each measured iteration, lowest first | at the median rate of those products instead (GFLOP/s, ceiling, total / it) | CPU stolen by the hypervisor during the iteration |"
    );
    let _ = writeln!(
        md,
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|"
    );
    let physics_at = |n: usize| {
        physics
            .iter()
            .find(|p| p.num_envs == n)
            .or(physics.last())
            .map(|p| p.physics_all_threads)
    };
    for l in loops {
        let stolen = l
            .stolen
            .map_or("–".to_string(), |share| format!("{:.0}%", 100.0 * share));
        let spread = l
            .ratios
            .iter()
            .map(|r| format!("{:.1}%", 100.0 * r))
            .collect::<Vec<_>>()
            .join(", ");
        let physics = physics_at(l.num_envs);
        let ratio = physics.map_or("–".to_string(), |p| format!("{:.1}%", 100.0 * l.total / p));
        let matmul = networks
            .iter()
            .find(|n| n.backend == l.backend && n.precision == l.precision)
            .map(|n| n.matmul_gflops);
        let ceiling = match (physics, matmul) {
            (Some(p), Some(g)) => format!("{:.0}", 1.0 / (1.0 / p + l.flops_per_env_step / (g * 1e9))),
            _ => "–".to_string(),
        };
        let _ = writeln!(
            md,
            "| {} | {} | {:.0} | {:.0} | {:.0} | {ratio} | {:.1} | {ceiling} | {:.0} | {:.0} | {:.1}% | {spread} | {:.0}, {:.0}, {:.1}% | {stolen} |",
            networks::variant_label(l.backend, l.precision),
            l.num_envs,
            l.rollout,
            l.update,
            l.total,
            l.flops_per_env_step * 1e3 / 1e9,
            l.ceiling.matmul_gflops,
            l.ceiling.steps_per_s,
            100.0 * l.total / l.ceiling.steps_per_s,
            l.typical_ceiling.matmul_gflops,
            l.typical_ceiling.steps_per_s,
            100.0 * l.total / l.typical_ceiling.steps_per_s,
        );
    }
    let _ = writeln!(
        md,
        "\nA ceiling is what the loop would reach if it cost nothing but the physics and the networks' multiply-adds at the matrix-product rate: a bound on any implementation on this machine. The tables' ceiling takes the physics rate on all threads and the fastest of {} products from the tables above, measured minutes before the loop; the iteration's ceiling takes the iteration's own physics phase and the faster of the fastest of {MATMUL_SAMPLES_PER_ITERATION} products timed right before it and of {MATMUL_SAMPLES_PER_ITERATION} right after it, so that a shared machine's changing load moves the loop and its bound together. A row is the iteration of the median total of {LOOP_ITERATIONS}; the column after its ratio gives every iteration's ratio, lowest first: the spread of the machine's moments (the row's ratio need not be their median, each iteration having its own ceiling). The fastest of those products is the machine at its best; the column after the spread takes their median instead, the machine at a typical moment of the iteration's minute, as the loop itself is timed (on a quiet machine the two are close). A row with CPU stolen by the hypervisor (Linux's steal time) measured a machine shared with others: neither its loop nor its ceiling is this machine's.",
        networks::MATMUL_SAMPLES
    );
    md.push_str(&phases_markdown(loops));
    md.push_str(&products::products_markdown(loops));
    md.push_str(&phase_products::phase_products_markdown(loops));
    md
}

/// Where each loop row's iteration goes: each phase's milliseconds and the cores busy during it
/// (the process's CPU time over the phase's wall time; rayon's waiting threads spin and count).
pub fn phases_markdown(loops: &[LoopRow]) -> String {
    let mut md = format!(
        "\n## Where an iteration goes (ms per iteration, and in brackets the cores busy during the phase, of {})\n\n| backend | envs |",
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    for phase in Phase::ALL {
        let _ = write!(md, " {} |", phase.name());
    }
    md.push_str(" whole iteration | checkpoint: its state taken on the training thread (ms) | checkpoint and policy.bin written, beside the next iteration (ms) |\n|---|---:|");
    md.push_str(&"---:|".repeat(Phase::ALL.len() + 3));
    md.push('\n');
    for l in loops {
        let p = &l.phases;
        let _ = write!(
            md,
            "| {} | {} |",
            networks::variant_label(l.backend, l.precision),
            l.num_envs
        );
        for phase in Phase::ALL {
            let _ = write!(md, " {:.0} ({:.2}) |", 1e3 * p.wall(phase), p.cores(phase));
        }
        let _ = writeln!(
            md,
            " {:.0} ({:.2}) | {:.0} | {:.0} |",
            1e3 * p.total_wall(),
            p.total_cores(),
            1e3 * l.saving.taken_s,
            1e3 * l.saving.written_s
        );
    }
    md.push_str("\nEach measured iteration ran beside the write of the checkpoint before it, as `train` runs them; the checkpoint's two parts were then timed alone.\n");
    md
}
