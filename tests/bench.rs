//! The bench's row of the whole training loop says where an iteration goes: every phase timed,
//! with the cores it kept busy, what writing the checkpoint costs, the iteration's ceiling, and its
//! products by shape and by phase.

use std::path::Path;

use modskill::algo::{DeviceKind, Phase};
use modskill::bench::phase_products::phase_products_markdown;
use modskill::bench::products::products_markdown;
use modskill::bench::{phases_markdown, training_loop, LOOP_ITERATIONS};
use modskill::config::Config;
use modskill::models::Precision;

#[test]
fn the_loop_bench_times_every_phase_of_an_iteration() {
    let config = Config::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/smoke.toml")).unwrap();
    let row = training_loop(&config, DeviceKind::Flex, Precision::F32, 8).unwrap();
    for phase in Phase::ALL {
        assert!(row.phases.wall(phase) > 0.0, "{phase:?} untimed: {:?}", row.phases);
        assert!(row.phases.cores(phase) >= 0.0, "{phase:?}: {:?}", row.phases);
    }
    // The phases tile the iteration: their sum is its wall time, but for the statistics after
    // the last phase (and, on a loaded machine, the preemptions there).
    let iteration = (row.num_envs * config.train.steps_per_env) as f64 / row.total;
    let phases = row.phases.total_wall();
    assert!(
        phases <= iteration * 1.001 && phases > 0.8 * iteration,
        "phases {phases} s of an iteration of {iteration} s"
    );
    assert!(row.saving.taken_s > 0.0 && row.saving.written_s > 0.0);
    // The CPU stolen during the iteration, on Linux, where the kernel counts it.
    if cfg!(target_os = "linux") {
        let stolen = row.stolen.expect("/proc/stat's steal time");
        assert!((0.0..=1.0).contains(&stolen), "{stolen}");
    }
    // The iteration's ceiling: its own physics phase plus its network FLOPs at the product rate
    // timed after it, so more than the physics alone and less than free networks would allow.
    let samples = (row.num_envs * config.train.steps_per_env) as f64;
    let physics = row.phases.wall(Phase::Physics);
    let networks = samples * row.flops_per_env_step / (row.ceiling.matmul_gflops * 1e9);
    let ceiling_s = samples / row.ceiling.steps_per_s;
    assert!(row.ceiling.matmul_gflops > 0.0 && networks > 0.0, "{:?}", row.ceiling);
    assert!(
        (ceiling_s - (physics + networks)).abs() <= 1e-9 * ceiling_s,
        "ceiling {ceiling_s} s, physics {physics} s + networks {networks} s"
    );
    // The same bound at the median of those products' rates: never above the fastest's.
    let typical = row.typical_ceiling;
    assert!(typical.matmul_gflops > 0.0 && typical.matmul_gflops <= row.ceiling.matmul_gflops);
    assert!(
        typical.steps_per_s <= row.ceiling.steps_per_s && typical.steps_per_s > samples / (physics + 1e3 * networks)
    );
    // Every measured iteration's ratio, lowest first, the row's (the median iteration's) among them.
    assert_eq!(row.ratios.len(), LOOP_ITERATIONS);
    assert!(row.ratios.windows(2).all(|w| w[0] <= w[1]), "{:?}", row.ratios);
    assert!(
        row.ratios.contains(&(row.total / row.ceiling.steps_per_s)),
        "{:?}",
        row.ratios
    );
    // One more iteration's products by shape: all of the networks' multiply-adds but the first
    // layers' input gradients, which are never formed (the FLOP count includes them).
    let products = row.products.as_ref().expect("f32 on flex records its products");
    let recorded: f64 = products.shapes.iter().map(|p| p.calls as f64 * p.shape.flops()).sum();
    let counted = samples * row.flops_per_env_step;
    assert!(
        recorded <= counted && recorded > 0.5 * counted,
        "the products ran {recorded} FLOPs, the count is {counted}"
    );
    assert!(products
        .shapes
        .iter()
        .all(|p| p.calls > 0 && p.alone_gflops > 0.0 && p.unsplit_gflops > 0.0 && p.loop_s > 0.0));
    assert!(products.reference_gflops > 0.0);
    // The same products by the phase they started in: the rollout's acting, the skill rewards and
    // the update each run some, and the phases' spans hold the iteration's products.
    for phase in [Phase::Acting, Phase::Rewards, Phase::Updates] {
        let p = products.by_phase.iter().find(|p| p.phase == phase).unwrap();
        assert!(p.gflop > 0.0 && p.wall_s > 0.0, "{p:?}");
    }
    let in_phases: f64 = products.by_phase.iter().map(|p| 1e9 * p.gflop).sum();
    assert!(
        in_phases <= recorded * (1.0 + 1e-9) && in_phases >= 0.99 * recorded,
        "{in_phases} FLOPs in the phases of the {recorded} recorded"
    );
    let by_phase = phase_products_markdown(std::slice::from_ref(&row));
    assert!(
        by_phase.contains("phases against their products") && by_phase.contains("| **these phases** | "),
        "{by_phase}"
    );
    let table = products_markdown(std::slice::from_ref(&row));
    assert!(
        table.contains("products by shape") && table.contains("| **all** | "),
        "{table}"
    );
    let md = phases_markdown(&[row]);
    assert!(
        md.contains("objective training beside PPO epochs (without Adam)")
            && md.contains("Adam (both optimizers)")
            && md.contains("| flex, f32 | 8 |"),
        "{md}"
    );
}

#[test]
fn the_blocks_bench_times_a_large_minibatch_whole_and_in_blocks() {
    let mut config = Config::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/smoke.toml")).unwrap();
    config.ppo.minibatches = 1;
    config.ppo.epochs = 1;
    let envs = (2 * modskill::algo::BLOCK_ROWS).div_ceil(config.train.steps_per_env) + 1;
    let row = modskill::bench::blocks::ppo_update_in_blocks(&config, envs, 1).unwrap();
    assert_eq!(row.minibatch_rows, envs * config.train.steps_per_env);
    assert!(row.minibatch_rows > 2 * row.block_rows, "{row:?}");
    assert!(row.whole_s > 0.0 && row.in_blocks_s > 0.0, "{row:?}");
    let md = modskill::bench::blocks::blocks_markdown(&row);
    assert!(md.contains(&format!("{:.0} |", 1e3 * row.whole_s)), "{md}");
}

#[test]
fn the_blocks_bench_takes_a_critic_of_several_heads() {
    let mut config = Config::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/smoke.toml")).unwrap();
    config.skills.balance = true;
    config.skills.clip_total_at_zero = false;
    config.ppo.minibatches = 1;
    config.ppo.epochs = 1;
    let envs = (2 * modskill::algo::BLOCK_ROWS).div_ceil(config.train.steps_per_env) + 1;
    let row = modskill::bench::blocks::ppo_update_in_blocks(&config, envs, 1).unwrap();
    assert!(row.whole_s > 0.0 && row.in_blocks_s > 0.0, "{row:?}");
}
