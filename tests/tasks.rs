//! Skills put to use: a high-level PPO policy over hand-made point-mass skills learns to reach
//! goals (against a random choice of the same skills); on the A1 the flat, hierarchical and
//! library ways of solving a task train, resume exactly and are measured over whole episodes.

mod common;

use modskill::algo::{train_resumably, RunDir};
use modskill::config::Config;
use modskill::envs::{ActionSpace, PointMassConfig, PointMassVecEnv, VecEnv};
use modskill::eval::{run_task_episodes, Controller, PolicyController, TaskSummary};
use modskill::scratch::ScratchDir;
use modskill::task_training::{evaluate_task, task_policy_config, task_trainer, train_task};
use modskill::tasks::{GoalTask, GoalTaskConfig, Task, TaskKind, TaskMethod, TaskVecEnv};
use modskill::trained::{discrete_choice, SkillPolicy, SkillVecEnv, TrainedPolicy};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

/// Eight hand-made point-mass skills: full force in direction 2πk/8.
struct Compass;

const DIRECTIONS: usize = 8;

impl SkillPolicy for Compass {
    fn obs_dims(&self) -> usize {
        4
    }
    fn skill_space(&self) -> ActionSpace {
        ActionSpace::Discrete(DIRECTIONS)
    }
    fn code_of(&self, choice: &[f32]) -> Vec<f32> {
        let k = discrete_choice(choice[0], DIRECTIONS);
        (0..DIRECTIONS).map(|j| f32::from(j == k)).collect()
    }
    fn act_with_codes(&self, _obs: &[f32], codes: &[f32]) -> Vec<f32> {
        codes
            .chunks(DIRECTIONS)
            .flat_map(|code| {
                let k = code.iter().position(|&c| c == 1.0).unwrap();
                let angle = std::f32::consts::TAU * k as f32 / DIRECTIONS as f32;
                [angle.cos(), angle.sin()]
            })
            .collect()
    }
}

fn goals() -> GoalTaskConfig {
    GoalTaskConfig {
        radius: 1.5,
        min_distance: 0.6,
        success_radius: 0.25,
        ..Default::default()
    }
}

/// The point mass with a goal, driven by the compass skills each held 2 steps (0.2 s).
fn compass_env(envs: usize, seed: u64) -> SkillVecEnv<TaskVecEnv<PointMassVecEnv, GoalTask>, Compass> {
    let point_mass = PointMassConfig {
        num_envs: envs,
        ..Default::default()
    };
    let inner = PointMassVecEnv::new(&point_mass, seed).unwrap();
    let task = TaskVecEnv::new(inner, GoalTask::new(&goals()), seed).unwrap();
    SkillVecEnv::new(task, Compass, 2).unwrap()
}

struct RandomChoice(rand_chacha::ChaCha8Rng);

impl Controller for RandomChoice {
    fn act(&mut self, _obs: &[f32], envs: usize, _space: ActionSpace) -> Vec<f32> {
        use rand::Rng;
        (0..envs).map(|_| self.0.random_range(0..DIRECTIONS) as f32).collect()
    }
}

fn fresh_dir(name: &str) -> ScratchDir {
    ScratchDir::new(&format!("task-{name}")).unwrap()
}

#[test]
fn a_high_level_policy_over_hand_made_skills_reaches_goals() {
    let mut config = Config {
        seed: 4,
        ..Config::default()
    };
    config.train.steps_per_env = 25;
    config.train.iterations = 60;
    config.policy.actor_hidden = vec![64, 64];
    config.policy.critic_hidden = vec![64, 64];
    config.skills.clip_total_at_zero = false;
    config.task.goal = goals();
    let config = task_policy_config(&config);
    let mut env = compass_env(32, config.seed);
    let refused = env.record_states(1).unwrap_err().to_string();
    assert!(refused.contains("no simulator state"), "{refused}");
    assert_eq!(env.action_space(), ActionSpace::Discrete(DIRECTIONS));
    assert_eq!(env.inner_steps(), 2);
    let weights = GoalTask::new(&goals()).weights(0.1, false);
    let mut trainer = modskill::algo::Trainer::new(&config, env, weights).unwrap();
    let dir = fresh_dir("compass");
    train_resumably(&mut trainer, &RunDir::new(&dir), &AtomicBool::new(false), |_| {}).unwrap();
    let log = std::fs::read_to_string(RunDir::new(&dir).log()).unwrap();
    let last = log.lines().last().unwrap().split(',').collect::<Vec<_>>();
    assert_eq!(
        last[1],
        (60 * 25 * 32 * 2).to_string(),
        "env steps count the held steps"
    );

    let measure = |controller: &mut dyn Controller| -> TaskSummary {
        let mut env = compass_env(64, 11);
        let (episodes, samples) = run_task_episodes(&mut env, controller, TaskKind::Goal, 0).unwrap();
        assert_eq!(episodes.len(), 64);
        assert!(
            episodes.iter().all(|e| e.steps == 50.0),
            "whole episodes of the point mass"
        );
        TaskSummary::new(TaskKind::Goal, &episodes, &samples)
    };
    let policy = TrainedPolicy::load_for(&dir, DIRECTIONS).unwrap();
    let trained = measure(&mut PolicyController(policy));
    use rand::SeedableRng;
    let random = measure(&mut RandomChoice(rand_chacha::ChaCha8Rng::seed_from_u64(1)));
    eprintln!("reached: trained {:.3}, random {:.3}", trained.success, random.success);
    assert!(
        trained.success > 0.8 && trained.success > random.success + 0.3,
        "reached: trained {:.2}, random {:.2}",
        trained.success,
        random.success
    );
}

fn smoke_task(method: TaskMethod, kind: TaskKind, skills: Option<&Path>) -> Config {
    let smoke = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/smoke.toml");
    let mut config = Config::from_file(&smoke).unwrap();
    config.train.iterations = 3;
    config.task.method = method;
    config.task.kind = kind;
    config.task.skills = skills.map(Path::to_path_buf);
    config.task.hold_steps = 3;
    config.skills.clip_total_at_zero = false;
    config
}

/// The log of a run without its clocks.
fn deterministic_log(dir: &Path) -> Vec<String> {
    let log = std::fs::read_to_string(RunDir::new(dir).log()).unwrap();
    let mut lines = log.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|row| {
            row.split(',')
                .zip(&header)
                .filter(|(_, name)| !name.contains("time") && !name.contains("per_s"))
                .map(|(v, _)| v.to_string())
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}

#[test]
fn a1_tasks_train_flat_and_over_skills_resume_exactly_and_are_measured() {
    let skills = common::smoke_policy_run("task-skills", modskill::models::PolicyArch::Mlp);
    for (method, kind) in [
        (TaskMethod::Hierarchical, TaskKind::Goal),
        (TaskMethod::Flat, TaskKind::Velocity),
    ] {
        let config = smoke_task(method, kind, Some(&skills));
        let whole = fresh_dir(&format!("{method:?}-whole"));
        train_task(&config, &whole, &AtomicBool::new(false), "whole").unwrap();
        if method == TaskMethod::Hierarchical {
            // Env steps count the robot's steps: an iteration is hold × steps_per_env × envs.
            let log = std::fs::read_to_string(RunDir::new(&whole).log()).unwrap();
            let first = log.lines().nth(1).unwrap().split(',').nth(1).unwrap().to_string();
            assert_eq!(first, (3 * 8 * 8).to_string());
        }
        // Interrupted after its first iteration, then resumed.
        let parts = fresh_dir(&format!("{method:?}-parts"));
        let stop = AtomicBool::new(false);
        let mut trainer = task_trainer(&config).unwrap();
        train_resumably(&mut trainer, &RunDir::new(&parts), &stop, |_| {
            stop.store(true, Ordering::SeqCst)
        })
        .unwrap();
        train_task(&config, &parts, &AtomicBool::new(false), "resumed").unwrap();
        assert_eq!(deterministic_log(&whole), deterministic_log(&parts), "{method:?}");

        let run = RunDir::new(&whole);
        let saved = Config::from_file(&run.config()).unwrap();
        let summary = evaluate_task(&saved, Some(&run.policy()), 4, 2, true).unwrap();
        assert_eq!(summary.episodes, 4);
        // The first two episodes keep their states, one qpos at the start of each step of the
        // robot: the trunk's positions there are the episode's path, point by point.
        let per_point = if method == TaskMethod::Flat {
            1
        } else {
            saved.task.hold_steps
        };
        for (i, e) in summary.measured.iter().enumerate() {
            if i >= 2 {
                assert!(
                    e.states.is_empty() && e.commands.is_empty(),
                    "episode {i} was not recorded"
                );
                continue;
            }
            assert_eq!(e.states.len(), e.steps as usize, "episode {i}");
            let start = [e.states[0][0], e.states[0][1]];
            for (k, point) in e.path.iter().enumerate().skip(1) {
                if let Some(q) = e.states.get(k * per_point) {
                    let recorded = [q[0] - start[0], q[1] - start[1]];
                    assert!(
                        (recorded[0] - point[0]).abs() < 1e-5 && (recorded[1] - point[1]).abs() < 1e-5,
                        "{method:?} episode {i} point {k}: {recorded:?} vs {point:?}"
                    );
                }
            }
            match kind {
                TaskKind::Velocity => assert_eq!(e.commands.len(), e.states.len()),
                TaskKind::Goal => assert!(e.commands.is_empty()),
            }
        }
        // Every episode is audited, each over all its physics steps.
        let audit = summary.audit.as_ref().expect("the episodes are audited");
        let (_, dt) = modskill::task_training::task_model(&saved).unwrap();
        let seconds: f64 = summary.measured.iter().map(|e| e.steps * dt).sum();
        assert_eq!(audit.episodes, 4);
        assert!((audit.seconds - seconds).abs() < 1e-6, "{} vs {seconds}", audit.seconds);
        assert!(audit.mean_power > 0.0 && (0.0..=1.0).contains(&audit.saturated_fraction));
        match kind {
            TaskKind::Goal => assert!((0.0..=1.0).contains(&summary.success)),
            TaskKind::Velocity => assert!(summary.lin_vel_error > 0.0 && summary.lin_vel_error.is_finite()),
        }
    }
    // The zero-shot library: nothing to train, measured directly.
    let library = smoke_task(TaskMethod::Library, TaskKind::Velocity, Some(&skills));
    let err = task_trainer(&library).err().unwrap().to_string();
    assert!(err.contains("library") && err.contains("nothing to train"), "{err}");
    let summary = evaluate_task(&library, None, 3, 0, false).unwrap();
    assert_eq!(summary.episodes, 3);
    assert!(summary.audit.is_none(), "not asked to audit");
    let (error, share) = summary.in_range.expect("a library measures its own range");
    assert!((0.0..=1.0).contains(&share) && (share == 0.0 || error.is_finite()));
    assert!(summary.within_tolerance >= 0.0 && summary.lin_vel_error.is_finite());

    // Untrained skills, the control, are the run's architecture at its initialization.
    let mut untrained = smoke_task(TaskMethod::Hierarchical, TaskKind::Goal, Some(&skills));
    untrained.task.skills_from = modskill::tasks::SkillsFrom::Untrained;
    assert!(task_trainer(&untrained).is_ok());
}

#[test]
fn task_configs_name_what_is_wrong() {
    let no_skills = smoke_task(TaskMethod::Hierarchical, TaskKind::Goal, None);
    let err = no_skills.validate().err().unwrap().to_string();
    assert!(err.contains("task.skills"), "{err}");
    let missing = smoke_task(
        TaskMethod::Hierarchical,
        TaskKind::Goal,
        Some(Path::new("/nonexistent/run")),
    );
    let err = task_trainer(&missing).err().unwrap().to_string();
    assert!(err.contains("task.skills") && err.contains("/nonexistent/run"), "{err}");
    let mut hold = smoke_task(TaskMethod::Flat, TaskKind::Goal, None);
    hold.task.hold_steps = 0;
    assert!(hold.validate().err().unwrap().to_string().contains("task.hold_steps"));
    let text = "[task]\nkind = \"goal\"\n[task.goal]\nradius = 0.5\nmin_distance = 1.0\n";
    let err = Config::from_toml(text, Path::new("bad.toml"))
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("task.goal.radius"), "{err}");
    let text = "[task]\nkind = \"dance\"\n";
    let err = Config::from_toml(text, Path::new("bad.toml"))
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("dance") && err.contains("bad.toml"), "{err}");
}

#[test]
fn the_downstream_study_trains_measures_and_reports_each_way() {
    use modskill::experiments::{select_ways, DownstreamPlan};
    let results = fresh_dir("downstream");
    let skills = common::smoke_policy_run("downstream-skills", modskill::models::PolicyArch::Mlp);
    let sd1 = results.join("discriminator/runs/sd1-seed1");
    std::fs::create_dir_all(&sd1).unwrap();
    std::fs::copy(RunDir::new(&skills).policy(), RunDir::new(&sd1).policy()).unwrap();
    let mut base = smoke_task(TaskMethod::Flat, TaskKind::Goal, None);
    base.env.episode_length_s = 1.0;
    base.task.eval_episodes = 2;
    let plan = DownstreamPlan {
        base,
        kind: TaskKind::Goal,
        results: results.to_path_buf(),
        seeds: 1,
    };
    let ways: Vec<_> = ["flat", "hierarchical-sd1", "hierarchical-untrained", "library-sd1"]
        .iter()
        .map(|w| select_ways(Some(w)).unwrap()[0])
        .collect();
    let hierarchical = plan.configure(&ways[1], 0);
    assert_eq!(
        (hierarchical.env.num_envs, hierarchical.train.iterations),
        (2, 4),
        "a quarter of the envs, 3 × 8 / (2 × 3) iterations: the same robot steps, rounded down"
    );
    // Part of the study trained: the report shows what is, and names what is not.
    plan.train(&ways[..1], &[0], &AtomicBool::new(false)).unwrap();
    let text = plan.report(&ways).unwrap();
    assert!(text.contains("| flat |") && text.contains("| library-sd1 |"), "{text}");
    assert!(!text.contains("| hierarchical-sd1 |"), "{text}");
    assert!(
        text.contains("not trained yet: hierarchical-sd1 (seed 1), hierarchical-untrained (seed 1)"),
        "{text}"
    );
    plan.train(&ways, &[0], &AtomicBool::new(false)).unwrap();
    let text = plan.report(&ways).unwrap();
    for way in ["flat", "hierarchical-sd1", "hierarchical-untrained", "library-sd1"] {
        assert!(text.contains(&format!("| {way} |")), "{text}");
    }
    assert!(!text.contains("not trained yet"), "{text}");
    for figure in ["curves.png", "paths.png", "summary.md"] {
        assert!(plan.dir().join(figure).exists(), "{figure}");
    }
    // The gallery: flat, the best high level and the best library, their first episodes drawn.
    if text.contains("task gallery not drawn") {
        assert!(
            std::env::var_os("MODSKILL_REQUIRE_RENDER").is_none(),
            "MODSKILL_REQUIRE_RENDER is set but the report drew no gallery: {text}"
        );
    } else {
        assert!(
            text.contains("the first 2 measured episodes of flat, hierarchical-"),
            "{text}"
        );
        let gif = std::fs::read(plan.dir().join("gallery.gif")).unwrap();
        assert!(gif.starts_with(b"GIF89a") && gif.len() > 10_000);
        let png = std::fs::read(plan.dir().join("gallery-strip.png")).unwrap();
        assert!(png.starts_with(b"\x89PNG"));
    }
    let curve = std::fs::read_to_string(plan.run_dir(&ways[1], 0).join("measure.csv")).unwrap();
    assert_eq!(curve.lines().count(), 1 + 5, "snapshots at iterations 0 … 4:\n{curve}");
    assert!(select_ways(Some("hierarchical-dance"))
        .err()
        .unwrap()
        .contains("hierarchical-md"));
}

#[test]
fn the_go2_takes_the_same_tasks() {
    let mut config = smoke_task(TaskMethod::Flat, TaskKind::Velocity, None);
    config.env = modskill::envs::EnvConfig {
        num_envs: 4,
        episode_length_s: 0.5,
        ..modskill::envs::EnvConfig::for_robot("go2").unwrap()
    };
    config.train.iterations = 1;
    let dir = fresh_dir("go2");
    train_task(&config, &dir, &AtomicBool::new(false), "go2").unwrap();
    let run = RunDir::new(&dir);
    let saved = Config::from_file(&run.config()).unwrap();
    assert_eq!(saved.env.robot, config.env.robot);
    let summary = evaluate_task(&saved, Some(&run.policy()), 2, 0, true).unwrap();
    assert_eq!(summary.episodes, 2);
    assert!(summary.lin_vel_error.is_finite() && summary.measured.iter().all(|e| e.steps > 0.0));
}
