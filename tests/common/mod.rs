//! What several test files share: a smoke-config A1 policy trained two iterations into a folder,
//! and a robot's env with the reset noise off.
#![allow(dead_code)] // each test file uses its own part

use modskill::algo::RunDir;
use modskill::config::Config;
use modskill::envs::{EnvConfig, ResetConfig};
use modskill::models::PolicyArch;
use modskill::robot_training::robot_trainer;
use modskill::scratch::ScratchDir;
use std::path::Path;

/// A scratch run folder named after `name` holding the policy.bin of the smoke config's `arch`
/// policy after two iterations, so that its observation normalizer is not the identity.
pub fn smoke_policy_run(name: &str, arch: PolicyArch) -> ScratchDir {
    let smoke = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/smoke.toml");
    let mut config = Config::from_file(&smoke).unwrap();
    config.policy.arch = arch;
    let dir = ScratchDir::new(&format!("{name}-{}", arch.name())).unwrap();
    let mut trainer = robot_trainer(&config).unwrap_or_else(|e| panic!("{e}"));
    for _ in 0..2 {
        trainer.train_iteration().unwrap();
    }
    trainer.policy_snapshot().save(&RunDir::new(&dir).policy()).unwrap();
    dir
}

/// `robot`'s env config with `num_envs` envs on 2 threads and no reset noise: every env starts
/// in the nominal pose.
pub fn quiet_robot(robot: &str, num_envs: usize) -> EnvConfig {
    let config = EnvConfig::for_robot(robot).unwrap();
    EnvConfig {
        num_envs,
        num_threads: 2,
        reset: ResetConfig {
            joint_angle_noise: 0.0,
            base_lin_vel_noise: 0.0,
            base_ang_vel_noise: 0.0,
            ..config.reset.clone()
        },
        ..config
    }
}
