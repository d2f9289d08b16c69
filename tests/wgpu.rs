//! The wgpu backend trains through the same generic code as the CPU: one iteration at the smoke
//! config gives the losses of the flex backend, to float tolerance. Built with `--features wgpu`
//! (what `make test` does); on a machine without a GPU it runs on Mesa's lavapipe, which
//! `.ci/run` installs.
#![cfg(feature = "wgpu")]

use modskill::algo::{DeviceKind, IterationStats, Trainer};
use modskill::config::Config;
use modskill::envs::RobotVecEnv;

fn one_iteration(device: DeviceKind) -> IterationStats {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/smoke.toml");
    let mut config = Config::from_file(&path).unwrap();
    config.train.device = device;
    let env = RobotVecEnv::new(&config.env, config.seed).unwrap();
    let mut trainer =
        Trainer::new(&config, env, modskill::robot_training::term_weights(&config)).unwrap_or_else(|e| panic!("{e}"));
    trainer.train_iteration().unwrap()
}

fn assert_close(what: &str, cpu: f64, gpu: f64) {
    let tolerance = 1e-4 * cpu.abs().max(1.0);
    assert!(
        (cpu - gpu).abs() <= tolerance,
        "{what}: flex {cpu} vs wgpu {gpu} (tolerance {tolerance})"
    );
}

#[test]
fn one_smoke_iteration_on_wgpu_matches_flex() {
    let (cpu, gpu) = (one_iteration(DeviceKind::Flex), one_iteration(DeviceKind::Wgpu));
    assert_close("skill reward", cpu.skill_reward, gpu.skill_reward);
    for name in ["policy_loss", "value_loss", "entropy", "kl", "disc0_loss"] {
        let (c, g) = (cpu.value(name), gpu.value(name));
        assert!(c.is_some() && g.is_some(), "{name} is logged");
        assert_close(name, c.unwrap(), g.unwrap());
    }
    assert_eq!(cpu.falls, gpu.falls, "the same actions were taken");
}
