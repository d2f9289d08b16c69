//! What several test files share: a smoke-config A1 policy trained two iterations into a folder.

use modskill::algo::RunDir;
use modskill::config::Config;
use modskill::models::PolicyArch;
use modskill::robot_training::robot_trainer;
use std::path::{Path, PathBuf};

/// A run folder named `name` (under the temp dir) holding the policy.bin of the smoke config's
/// `arch` policy after two iterations, so that its observation normalizer is not the identity.
pub fn smoke_policy_run(name: &str, arch: PolicyArch) -> PathBuf {
    let smoke = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/smoke.toml");
    let mut config = Config::from_file(&smoke).unwrap();
    config.policy.arch = arch;
    let dir = std::env::temp_dir().join(format!("modskill-{name}-{}-{}", arch.name(), std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut trainer = robot_trainer(&config).unwrap_or_else(|e| panic!("{e}"));
    for _ in 0..2 {
        trainer.train_iteration().unwrap();
    }
    trainer.policy_snapshot().save(&RunDir::new(&dir).policy()).unwrap();
    dir
}
