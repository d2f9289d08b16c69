//! The bench's row of the whole training loop says where an iteration goes: every phase timed,
//! with the cores it kept busy, and what writing the checkpoint costs.

use std::path::Path;

use modskill::algo::{DeviceKind, Phase};
use modskill::bench::{phases_markdown, training_loop};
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
    assert!(row.saving_s > 0.0);
    let md = phases_markdown(&[row]);
    assert!(
        md.contains("objective training beside PPO epochs (without Adam)")
            && md.contains("Adam (both optimizers)")
            && md.contains("| flex, f32 | 8 |"),
        "{md}"
    );
}
