//! Every shipped config parses and validates.

use modskill::config::Config;
use modskill::scratch::ScratchDir;
use std::path::Path;

#[test]
fn shipped_configs_load() {
    for name in ["smoke", "quick", "paper", "long", "go2-quick"] {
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
    let go2 = Config::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/go2-quick.toml")).unwrap();
    let quick = Config::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/quick.toml")).unwrap();
    // The Go2 at the A1's quick budget, with its own motors and gains filled in from its robot file.
    let differences = quick.changed_fields(&go2);
    assert!(
        differences
            .iter()
            .all(|d| d.starts_with("env.robot") || d.starts_with("env.motor.") || d.starts_with("env.kp")),
        "{differences:?}"
    );
    assert_eq!(go2.env.robot().unwrap().motors[2].effort_limit, 45.43);
}

#[test]
fn a_run_config_from_before_robot_files_reads_as_the_same_a1_config() {
    // What every committed A1 run folder holds: the A1's figures written out, no `robot`.
    let old = "[env]\nnum_envs = 256\nkp = 20.0\nkd = 0.5\naction_scale = 0.25\n\
               default_joint_angles = [-0.1, 0.8, -1.5, 0.1, 0.8, -1.5, -0.1, 1.0, -1.5, 0.1, 1.0, -1.5]\n\
               [env.motor]\neffort_limit = 33.5\nsaturation_effort = 33.5\nvelocity_limit = 21.0\n\
               [env.reset]\nbase_height = 0.42\n";
    let old = Config::from_toml(old, Path::new("old.toml")).unwrap();
    let new = Config::from_toml("[env]\nnum_envs = 256\n", Path::new("new.toml")).unwrap();
    assert_eq!(old, new);
    assert!(old.changed_fields(&new).is_empty());
    // A figure the robot file has per joint is refused at the wrong length, by field.
    let err = Config::from_toml("[env.motor]\nvelocity_limit = [21.0, 21.0]\n", Path::new("bad.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("env.motor.velocity_limit") && err.contains("12"), "{err}");
    let err = Config::from_toml("[env]\nrobot = \"spot\"\n", Path::new("bad.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("env.robot") && err.contains("spot"), "{err}");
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
    let empty = ScratchDir::new("not-a-run").unwrap();
    let err = modskill(&["train", "--resume", empty.to_str().unwrap()]);
    assert!(
        err.contains("is not a run folder") && err.contains("config.toml"),
        "{err}"
    );
}
