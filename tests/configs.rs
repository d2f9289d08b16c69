//! Every shipped config parses and validates.

use modskill::config::Config;
use std::path::Path;

#[test]
fn shipped_configs_load() {
    for name in ["smoke", "quick", "paper"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("configs")
            .join(format!("{name}.toml"));
        let config = Config::from_file(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(config.env.num_envs > 0);
    }
    let paper = Config::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper.toml")).unwrap();
    assert_eq!(paper.env.num_envs, 4096);
    assert_eq!(
        (paper.train.iterations, paper.train.steps_per_env, paper.skills.count),
        (10_000, 24, 100)
    );
    assert_eq!(
        (paper.policy.arch, paper.policy.experts),
        (modskill::models::PolicyArch::Omoe, 6)
    );
    assert_eq!(
        paper
            .discriminator
            .resolve(&modskill::envs::ObsLayout::a1_motion())
            .unwrap()
            .len(),
        3
    );
    assert!(paper.env.randomization.push.enabled);
}

#[test]
fn a_missing_config_file_is_named() {
    let err = Config::from_file(Path::new("configs/nope.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("configs/nope.toml"), "{err}");
}

#[test]
fn command_line_errors_say_their_cause_once() {
    let modskill = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_modskill"))
            .args(args)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?} should fail");
        String::from_utf8_lossy(&out.stderr).to_string()
    };
    let err = modskill(&["train", "--config", "configs/nope.toml"]);
    assert!(err.contains("configs/nope.toml"), "{err}");
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    let empty = std::env::temp_dir().join(format!("modskill-not-a-run-{}", std::process::id()));
    std::fs::create_dir_all(&empty).unwrap();
    let err = modskill(&["train", "--resume", empty.to_str().unwrap()]);
    assert!(
        err.contains("is not a run folder") && err.contains("config.toml"),
        "{err}"
    );
}
