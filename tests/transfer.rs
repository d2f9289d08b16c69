//! The transfer measurement: per skill what became of it in another simulator, and skill
//! identity from the run's own discriminators, restored from its checkpoint.

use modskill::algo::RunDir;
use modskill::config::Config;
use modskill::envs::FrictionCone;
use modskill::eval::{EvaluatedSkills, OtherPhysics, Outcome, TrainedPolicy};
use modskill::experiments::{evaluate_run, transfer};
use modskill::robot_training::robot_trainer;
use modskill::scratch::ScratchDir;
use std::path::Path;

/// A smoke run trained `iterations` iterations, its policy.bin and checkpoint.bin written at
/// `policy_at` and `checkpoint_at`.
fn run(name: &str, policy_at: usize, checkpoint_at: usize) -> ScratchDir {
    let smoke = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/smoke.toml");
    let mut config = Config::from_file(&smoke).unwrap();
    config.discriminator.preset = "md".into();
    let dir = ScratchDir::new(&format!("transfer-{name}")).unwrap();
    let mut trainer = robot_trainer(&config).unwrap_or_else(|e| panic!("{e}"));
    let run_dir = RunDir::new(&dir);
    for it in 1..=policy_at.max(checkpoint_at) {
        trainer.train_iteration().unwrap();
        if it == policy_at {
            trainer.policy_snapshot().save(&run_dir.policy()).unwrap();
        }
        if it == checkpoint_at {
            trainer.checkpoint().save(&run_dir.checkpoint()).unwrap();
        }
    }
    dir
}

/// The run's policy, and its skills evaluated at home.
fn at_home(dir: &Path) -> (TrainedPolicy, EvaluatedSkills) {
    let policy = TrainedPolicy::load(dir).unwrap();
    let home = EvaluatedSkills::new(&policy, &policy.config.env, &policy.config.eval).unwrap();
    (policy, home)
}

#[test]
fn the_same_physics_keeps_every_skill_and_its_identity() {
    let dir = run("same", 3, 3);
    let (policy, home) = at_home(&dir);
    // The built-in A1 already has the pyramidal cone: the same physics, named otherwise.
    let same = OtherPhysics {
        cone: Some(FrictionCone::Pyramidal),
        ..OtherPhysics::default()
    };
    let there = EvaluatedSkills::new(&policy, &same.env(&policy.config.env), &policy.config.eval).unwrap();
    let (transfers, summary) = transfer(&dir, &policy, &home, &there).unwrap();
    assert_eq!(transfers.len(), 4);
    for t in &transfers {
        assert!(
            matches!(t.outcome, Outcome::Kept | Outcome::NotAMover | Outcome::Fell),
            "{t:?}"
        );
        assert_eq!(t.height_change, 0.0);
    }
    assert_eq!(summary.kept, summary.moving_home);
    assert_eq!(summary.fell, summary.fell_home);
    let (h, t) = (summary.identity_home.unwrap(), summary.identity_there.unwrap());
    assert!((0.0..=1.0).contains(&h), "identity {h}");
    assert_eq!(h, t, "the same rollouts are told apart alike");
}

#[test]
fn eval_on_other_physics_writes_the_transfer_files() {
    let dir = run("files", 2, 2);
    let other = OtherPhysics {
        cone: Some(FrictionCone::Elliptic),
        ..OtherPhysics::default()
    };
    let text = evaluate_run(&dir, &other, None, "test").unwrap();
    let folder = dir.join("sim2sim-elliptic");
    let per_skill = std::fs::read_to_string(folder.join("transfer.csv")).unwrap();
    assert_eq!(per_skill.lines().count(), 1 + 4, "{per_skill}");
    let summary = std::fs::read_to_string(folder.join("transfer_summary.csv")).unwrap();
    let rows: Vec<&str> = summary.lines().collect();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0].split(',').count(), rows[1].split(',').count());
    let comparison = std::fs::read_to_string(folder.join("comparison.md")).unwrap();
    assert!(
        comparison.contains("## Transfer") && comparison.contains("discriminators tell"),
        "{comparison}"
    );
    assert!(text.contains("## Transfer"));
}

#[test]
fn a_checkpoint_of_another_iteration_is_refused_for_identity() {
    let dir = run("stale", 2, 3);
    let (policy, home) = at_home(&dir);
    let err = transfer(&dir, &policy, &home, &home).expect_err("refused").to_string();
    assert!(err.contains("iteration 3") && err.contains("policy.bin at 2"), "{err}");
}

#[test]
fn a_checkpoint_of_an_older_format_leaves_identity_unmeasured() {
    let dir = run("older", 2, 2);
    let path = RunDir::new(&dir).checkpoint();
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[11] = 2; // the format byte of the magic: an older modskill's checkpoint
    std::fs::write(&path, bytes).unwrap();
    let (policy, home) = at_home(&dir);
    let (_, summary) = transfer(&dir, &policy, &home, &home).unwrap();
    assert_eq!((summary.identity_home, summary.identity_there), (None, None));
    assert!(
        summary.sentence().contains("skill identity: none"),
        "{}",
        summary.sentence()
    );
}
