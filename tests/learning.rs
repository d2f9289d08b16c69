//! The learning components learn: PPO solves the point-mass goal task; with no extrinsic
//! reward, DIAYN's discriminator separates 4 skills and the skills end in different places;
//! a run interrupted and resumed continues exactly.

use modskill::algo::{
    train_resumably, Checkpoint, CheckpointError, IterationStats, NamedValues, RunDir, SkillObjective, SkillReward,
    TrainError, Trainer, Transitions,
};
use modskill::config::Config;
use modskill::envs::{PointMassConfig, PointMassVecEnv, RobotVecEnv, VecEnv};
use modskill::models::{DiscriminatorSpec, Precision};
use modskill::scratch::ScratchDir;
use std::sync::atomic::{AtomicBool, Ordering};

/// Small networks and a point mass: an iteration takes a few milliseconds.
fn point_mass_config(goal_reward: bool, skills: usize) -> Config {
    let mut c = Config {
        seed: 3,
        ..Config::default()
    };
    c.point_mass = PointMassConfig {
        num_envs: 32,
        goal_reward,
        ..Default::default()
    };
    c.train.steps_per_env = 50;
    c.policy.actor_hidden = vec![64, 64];
    c.policy.critic_hidden = vec![64, 64];
    c.policy.init_std = 0.5;
    c.skills.count = skills;
    // Eq. 3 as plain sums: the goal reward −|p − goal| is negative everywhere, so the A1's
    // remedy for termination bias (the total clipped at zero) would leave nothing to learn.
    c.skills.scale_by_dt = false;
    c.skills.clip_total_at_zero = false;
    c.discriminator = DiscriminatorSpec {
        preset: "custom".into(),
        groups: vec![vec!["position".into()]],
        hidden: vec![64, 64],
        epochs: 2,
        ..DiscriminatorSpec::default()
    };
    c
}

fn train(config: &Config, iterations: usize) -> (Trainer<PointMassVecEnv>, Vec<IterationStats>) {
    let env = PointMassVecEnv::new(&config.point_mass, config.seed).unwrap();
    let weights = vec![1.0; env.reward_terms().len()];
    let mut trainer = Trainer::new(config, env, weights).unwrap();
    let stats = (0..iterations).map(|_| trainer.train_iteration().unwrap()).collect();
    (trainer, stats)
}

/// Mean episode return of uniformly random forces on the goal task.
fn random_policy_return(config: &PointMassConfig) -> f64 {
    use rand::{Rng, SeedableRng};
    let mut env = PointMassVecEnv::new(config, 99).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let steps = 4 * config.episode_steps;
    let mut total = 0.0;
    for _ in 0..steps {
        let actions: Vec<f32> = (0..2 * config.num_envs).map(|_| rng.random_range(-1.0..1.0)).collect();
        total += env
            .step(&actions)
            .unwrap()
            .reward_terms
            .iter()
            .map(|&r| r as f64)
            .sum::<f64>();
    }
    total / (4 * config.num_envs) as f64
}

#[test]
fn ppo_solves_the_point_mass_goal_task() {
    ppo_solves_the_point_mass_goal_task_in(Precision::F32);
}

#[test]
fn ppo_solves_the_point_mass_goal_task_with_bf16_products() {
    if !modskill::models::bf16_gemm::available_or_skip() {
        return;
    }
    ppo_solves_the_point_mass_goal_task_in(Precision::Bf16);
}

fn ppo_solves_the_point_mass_goal_task_in(precision: Precision) {
    let mut config = point_mass_config(true, 1);
    config.skills.skill_weight = 0.0;
    config.train.precision = precision;
    let random = random_policy_return(&config.point_mass);
    let (_, stats) = train(&config, 60);
    let final_return = stats.last().unwrap().episode.as_ref().unwrap().0[0];
    println!("random policy {random:.1}, PPO after 60 iterations {final_return:.1}");
    assert!(random < -40.0, "the task is not trivial: random return {random}");
    assert!(
        final_return > -25.0,
        "PPO reached only {final_return} (random {random})"
    );
}

#[test]
fn four_skills_become_distinguishable_and_end_apart() {
    four_skills_become_distinguishable_and_end_apart_in(Precision::F32);
}

#[test]
fn four_skills_become_distinguishable_and_end_apart_with_bf16_products() {
    if !modskill::models::bf16_gemm::available_or_skip() {
        return;
    }
    four_skills_become_distinguishable_and_end_apart_in(Precision::Bf16);
}

fn four_skills_become_distinguishable_and_end_apart_in(precision: Precision) {
    let mut config = point_mass_config(false, 4);
    config.train.precision = precision;
    let (trainer, stats) = train(&config, 60);
    let accuracy = stats.last().unwrap().value("disc0_accuracy").unwrap();
    assert!(accuracy > 0.8, "discriminator accuracy {accuracy}");

    // Roll each skill out deterministically from the start and compare where they end.
    let ends = final_positions(&trainer, &config, 4);
    let mut min_gap = f64::INFINITY;
    let mut max_spread: f64 = 0.0;
    for a in 0..4 {
        max_spread = max_spread.max(ends[a].1);
        for b in 0..a {
            let d = ((ends[a].0[0] - ends[b].0[0]).powi(2) + (ends[a].0[1] - ends[b].0[1]).powi(2)).sqrt();
            min_gap = min_gap.min(d);
        }
    }
    println!("skill end points {ends:?}: closest pair {min_gap:.2} m, largest spread {max_spread:.2} m");
    assert!(
        min_gap > 3.0 * max_spread && min_gap > 0.5,
        "skills overlap: gap {min_gap}, spread {max_spread}"
    );
}

/// Mean and spread (RMS distance to the mean) of each skill's final position over 8 rollouts
/// of its deterministic policy.
fn final_positions(trainer: &Trainer<PointMassVecEnv>, config: &Config, skills: usize) -> Vec<([f64; 2], f64)> {
    use burn::prelude::*;
    let policy = trainer.model().valid();
    let device = Device::flex();
    let per_skill = 8;
    let pm = PointMassConfig {
        num_envs: skills * per_skill,
        ..config.point_mass.clone()
    };
    let mut env = PointMassVecEnv::new(&pm, 1234).unwrap();
    let mut obs = env.reset().obs_policy.clone();
    let input = trainer.policy_input();
    let codes: Vec<Vec<f32>> = (0..skills).map(|k| config.skills.code(k)).collect();
    for _ in 0..pm.episode_steps - 1 {
        let rows = input.rows(&obs, (0..pm.num_envs).map(|i| (i, codes[i / per_skill].as_slice())));
        let x = Tensor::<2>::from_data(TensorData::new(rows, [pm.num_envs, input.width()]), &device);
        let actions = policy.action_mean(x).into_data().try_into_vec::<f32>().unwrap();
        obs = env.step(&actions).unwrap().obs_policy.clone();
    }
    let positions = env.positions();
    (0..skills)
        .map(|k| {
            let ps = &positions[k * per_skill..(k + 1) * per_skill];
            let mean = [0, 1].map(|a| ps.iter().map(|p| p[a]).sum::<f64>() / per_skill as f64);
            let spread = (ps
                .iter()
                .map(|p| (p[0] - mean[0]).powi(2) + (p[1] - mean[1]).powi(2))
                .sum::<f64>()
                / per_skill as f64)
                .sqrt();
            (mean, spread)
        })
        .collect()
}

/// The columns of a log row that must repeat exactly (all but the clocks).
fn deterministic_part(header: &str, row: &str) -> Vec<(String, String)> {
    header
        .split(',')
        .zip(row.split(','))
        .filter(|(name, _)| *name != "wall_time_s" && !name.ends_with("_per_s"))
        .map(|(n, v)| (n.to_string(), v.to_string()))
        .collect()
}

fn a1_config() -> Config {
    let mut c = Config::default();
    c.env.num_envs = 8;
    c.env.randomization.friction.enabled = true;
    c.env.randomization.action_delay_steps.enabled = true;
    c.env.randomization.push.enabled = true;
    c.env.randomization.push.interval_s = 0.3;
    c.env.randomization.joint_damping.enabled = true;
    c.env.randomization.kp_factor.enabled = true;
    c.env.randomization.observation_noise.enabled = true;
    c.train.steps_per_env = 16;
    c.train.iterations = 3;
    c.skills.count = 4;
    c.policy.arch = modskill::models::PolicyArch::Omoe;
    c.policy.critic_hidden = vec![32];
    c.discriminator.hidden = vec![32];
    c
}

fn a1_run(config: &Config, dir: &std::path::Path, stop_after: Option<usize>) {
    let env = RobotVecEnv::new(&config.env, config.seed).unwrap();
    let mut trainer = Trainer::new(config, env, modskill::robot_training::term_weights(config)).unwrap();
    let stop = AtomicBool::new(false);
    train_resumably(&mut trainer, &RunDir::new(dir), &stop, |s| {
        if Some(s.iteration) == stop_after {
            stop.store(true, Ordering::SeqCst);
        }
    })
    .unwrap();
}

#[test]
fn an_interrupted_and_resumed_run_repeats_the_uninterrupted_one() {
    let root = ScratchDir::new("resume").unwrap();
    let (straight, interrupted) = (root.join("straight"), root.join("interrupted"));
    let config = a1_config();
    a1_run(&config, &straight, None);
    a1_run(&config, &interrupted, Some(2)); // stops after iteration 2, as SIGINT would
    let partial = std::fs::read_to_string(RunDir::new(&interrupted).log()).unwrap();
    assert_eq!(
        partial.lines().count(),
        1 + 2,
        "the interrupted run logged iterations 1–2"
    );
    a1_run(&config, &interrupted, None); // resumes from its checkpoint

    let a = std::fs::read_to_string(RunDir::new(&straight).log()).unwrap();
    let b = std::fs::read_to_string(RunDir::new(&interrupted).log()).unwrap();
    let (a, b): (Vec<&str>, Vec<&str>) = (a.lines().collect(), b.lines().collect());
    assert_eq!(b.len(), 1 + 3, "iterations 1, 2, 3, none duplicated or missing");
    for it in 1..=3 {
        assert_eq!(
            deterministic_part(a[0], a[it]),
            deterministic_part(b[0], b[it]),
            "iteration {it} differs"
        );
    }
}

#[test]
fn a_checkpoint_of_another_architecture_is_refused_by_name() {
    let root = ScratchDir::new("mismatch").unwrap();
    let mut config = a1_config();
    config.train.iterations = 1;
    a1_run(&config, &root, None);
    config.policy.arch = modskill::models::PolicyArch::Mlp;
    config.train.iterations = 2;
    let env = RobotVecEnv::new(&config.env, config.seed).unwrap();
    let mut trainer = Trainer::new(&config, env, modskill::robot_training::term_weights(&config)).unwrap();
    let err = train_resumably(&mut trainer, &RunDir::new(&root), &AtomicBool::new(false), |_| {})
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("Omoe") && err.contains("Mlp") && err.contains("checkpoint"),
        "{err}"
    );
}

#[test]
fn bad_configs_name_the_field() {
    let cases = [
        ("[env]\nnum_envs = -2\n", "num_envs"),
        ("[skills]\ncount = 0\n", "skills.count"),
        ("[ppo]\nminibatchs = 4\n", "minibatchs"),
        ("[discriminator]\npreset = \"sd7\"\n", "discriminator.preset"),
        ("[train]\niterations = 0\n", "train.iterations"),
        ("[skills]\nbalance = true\n", "skills.clip_total_at_zero"),
        ("[skills]\nfactor_weights = [1.0]\n", "skills.factor_weights"),
        ("[metra]\ndual_init = 0.0\n", "metra.dual_init"),
        ("[metra]\ninput = [\"planar_position\", \"lin_vel\"]\n", "metra.input"),
    ];
    for (text, field) in cases {
        let err = Config::from_toml(text, std::path::Path::new("bad.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains(field), "{text:?}: {err}");
    }
    // A discriminator group the env does not have is refused when the trainer is built.
    let mut config = point_mass_config(false, 4);
    config.discriminator.groups = vec![vec!["lin_vel".into()]];
    let env = PointMassVecEnv::new(&config.point_mass, 1).unwrap();
    let err = Trainer::new(&config, env, vec![]).err().unwrap().to_string();
    assert!(
        err.contains("discriminator.groups[0]") && err.contains("lin_vel"),
        "{err}"
    );
    // So is a METRA input that is neither the planar position nor a slice of o^m.
    let mut config = metra_config();
    config.metra.input = vec!["feet".into()];
    let env = PointMassVecEnv::new(&config.point_mass, 1).unwrap();
    let err = Trainer::new(&config, env, vec![]).err().unwrap().to_string();
    assert!(
        err.contains("metra.input") && err.contains("feet") && err.contains("velocity"),
        "{err}"
    );
    // A balanced run of a custom objective whose factors the critic was not sized for.
    let mut config = point_mass_config(false, 4);
    config.skills.balance = true;
    let env = PointMassVecEnv::new(&config.point_mass, 1).unwrap();
    let err = Trainer::with_objective(&config, env, vec![], |_, _, _| Ok(Box::new(TwoFactors)))
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("2 reward factors") && err.contains("critic head"), "{err}");
    // Weights for the balanced heads, one too few.
    let mut config = point_mass_config(false, 4);
    config.skills.balance = true;
    config.skills.factor_weights = vec![1.0];
    let env = PointMassVecEnv::new(&config.point_mass, 1).unwrap();
    let err = Trainer::new(&config, env, vec![]).err().unwrap().to_string();
    assert!(
        err.contains("skills.factor_weights") && err.contains("2 heads"),
        "{err}"
    );
}

/// An objective of two factors, both zero.
struct TwoFactors;

impl SkillObjective for TwoFactors {
    fn reward(&mut self, t: &Transitions, _: &burn::prelude::Device) -> (SkillReward, NamedValues) {
        let zeros = vec![0.0; t.skills.len()];
        let reward = SkillReward {
            total: zeros.clone(),
            factors: vec![zeros.clone(), zeros],
        };
        (reward, Vec::new())
    }
    fn factor_names(&self) -> Vec<String> {
        vec!["a".into(), "b".into()]
    }
    fn stat_names(&self) -> Vec<String> {
        Vec::new()
    }
}

/// An empty temporary run folder for test `name`.
fn fresh_run_dir(name: &str) -> ScratchDir {
    ScratchDir::new(name).unwrap()
}

/// Trains a point-mass run in `dir`, or resumes it there, to `config.train.iterations`.
fn train_point_mass_in(dir: &std::path::Path, config: &Config) -> Result<(), TrainError> {
    train_resumably(
        &mut point_mass_trainer(config),
        &RunDir::new(dir),
        &AtomicBool::new(false),
        |_| {},
    )
}

/// A point-mass trainer for `config` with the goal reward weighted 1.
fn point_mass_trainer(config: &Config) -> Trainer<PointMassVecEnv> {
    let env = PointMassVecEnv::new(&config.point_mass, config.seed).unwrap();
    Trainer::new(config, env, vec![1.0]).unwrap()
}

/// The point mass, whose rewards turn to NaN from step `poison_at` on: a run that diverges.
struct PoisonedAfter {
    inner: PointMassVecEnv,
    steps: usize,
    poison_at: usize,
    buffers: modskill::envs::StepBuffers,
}

impl VecEnv for PoisonedAfter {
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }
    fn motion_layout(&self) -> &modskill::envs::ObsLayout {
        self.inner.motion_layout()
    }
    fn policy_obs_size(&self) -> usize {
        self.inner.policy_obs_size()
    }
    fn action_size(&self) -> usize {
        self.inner.action_size()
    }
    fn reward_terms(&self) -> &[&'static str] {
        self.inner.reward_terms()
    }
    fn step_dt(&self) -> f64 {
        self.inner.step_dt()
    }
    fn reset(&mut self) -> &modskill::envs::StepBuffers {
        self.inner.reset()
    }
    fn step(&mut self, actions: &[f32]) -> Result<&modskill::envs::StepBuffers, modskill::envs::EnvError> {
        self.buffers = self.inner.step(actions)?.clone();
        self.steps += 1;
        if self.steps >= self.poison_at {
            self.buffers.reward_terms.fill(f32::NAN);
        }
        Ok(&self.buffers)
    }
    fn divergence_resets(&self) -> u64 {
        self.inner.divergence_resets()
    }
    fn snapshot(&self) -> Vec<u8> {
        self.inner.snapshot()
    }
    fn restore(&mut self, snapshot: &[u8]) -> Result<&modskill::envs::StepBuffers, modskill::envs::EnvError> {
        self.inner.restore(snapshot)
    }
}

#[test]
fn a_diverging_run_stops_and_keeps_its_last_finite_checkpoint() {
    let dir = fresh_run_dir("diverge");
    let mut config = point_mass_config(true, 1);
    config.train.iterations = 4;
    let inner = PointMassVecEnv::new(&config.point_mass, config.seed).unwrap();
    let buffers = modskill::envs::StepBuffers::new(
        inner.num_envs(),
        inner.policy_obs_size(),
        inner.motion_obs_size(),
        inner.reward_terms().len(),
    );
    let env = PoisonedAfter {
        inner,
        steps: 0,
        // NaN rewards from the first step of iteration 3 on.
        poison_at: 2 * config.train.steps_per_env + 1,
        buffers,
    };
    let weights = vec![1.0; env.reward_terms().len()];
    let mut trainer = Trainer::new(&config, env, weights).unwrap();
    let err = train_resumably(&mut trainer, &RunDir::new(&dir), &AtomicBool::new(false), |_| {}).unwrap_err();
    let message = err.to_string();
    assert!(
        matches!(
            err,
            modskill::algo::TrainError::Diverged {
                iteration: 3,
                last_good: 2,
                ..
            }
        ),
        "{message}"
    );
    assert!(
        message.contains("iteration 3") && message.contains("not finite"),
        "{message}"
    );
    let checkpoint = modskill::algo::Checkpoint::load(&RunDir::new(&dir).checkpoint()).unwrap();
    assert_eq!(checkpoint.iteration, 2, "the last finite checkpoint stays");
    let log = std::fs::read_to_string(RunDir::new(&dir).log()).unwrap();
    assert_eq!(log.lines().count(), 1 + 2, "no row for the diverged iteration: {log}");
    // Resuming from it, on a healthy env, trains on.
    train_resumably(
        &mut point_mass_trainer(&config),
        &RunDir::new(&dir),
        &AtomicBool::new(false),
        |_| {},
    )
    .unwrap();
    assert_eq!(
        modskill::algo::Checkpoint::load(&RunDir::new(&dir).checkpoint())
            .unwrap()
            .iteration,
        4
    );
}

#[test]
fn a_resumed_run_refuses_a_changed_config_by_field_unless_asked() {
    let dir = fresh_run_dir("changed-config");
    let resume = |trainer: &mut Trainer<PointMassVecEnv>| {
        train_resumably(trainer, &RunDir::new(&dir), &AtomicBool::new(false), |_| {})
    };
    let mut config = point_mass_config(true, 1);
    config.train.iterations = 1;
    resume(&mut point_mass_trainer(&config)).unwrap();
    // More iterations: a run may be extended.
    config.train.iterations = 2;
    resume(&mut point_mass_trainer(&config)).unwrap();
    // Another learning rate: refused, naming the field and both values.
    config.train.iterations = 3;
    config.ppo.learning_rate = 0.005;
    let err = resume(&mut point_mass_trainer(&config)).unwrap_err().to_string();
    assert!(err.contains("ppo.learning_rate: 0.001 → 0.005"), "{err}");
    assert!(err.contains("--accept-config-changes"), "{err}");
    let mut trainer = point_mass_trainer(&config);
    trainer.accept_config_changes();
    resume(&mut trainer).unwrap();
    let log = std::fs::read_to_string(RunDir::new(&dir).log()).unwrap();
    assert_eq!(log.lines().count(), 1 + 3);
}

#[test]
fn a_damaged_checkpoint_is_refused_and_the_previous_one_offered() {
    let dir = fresh_run_dir("damaged");
    let mut config = point_mass_config(true, 1);
    config.train.iterations = 2;
    let train = |config: &Config| train_point_mass_in(&dir, config);
    train(&config).unwrap();
    let run_dir = RunDir::new(&dir);
    let mut bytes = std::fs::read(run_dir.checkpoint()).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle..middle + 8].fill(0xFF);
    std::fs::write(run_dir.checkpoint(), &bytes).unwrap();
    config.train.iterations = 3;
    let err = train(&config).unwrap_err().to_string();
    assert!(err.contains("checkpoint.bin") && err.contains("damaged"), "{err}");
    assert!(
        err.contains("checkpoint.prev.bin") && err.contains("iteration 1"),
        "{err}"
    );
    // Taking the offer resumes from iteration 1 (the log is cut back to it).
    std::fs::rename(run_dir.previous_checkpoint(), run_dir.checkpoint()).unwrap();
    train(&config).unwrap();
    let log = std::fs::read_to_string(run_dir.log()).unwrap();
    assert_eq!(log.lines().count(), 1 + 3, "{log}");
}

#[test]
fn a_lost_checkpoint_is_resumed_from_the_previous_one_skipped_when_finished_or_refused() {
    let dir = fresh_run_dir("orphaned-log");
    let mut config = point_mass_config(true, 1);
    config.train.iterations = 2;
    let train = |config: &Config| train_point_mass_in(&dir, config);
    train(&config).unwrap();
    let run_dir = RunDir::new(&dir);
    let checkpoint_iteration = |path: &std::path::Path| Checkpoint::load(path).unwrap().iteration;
    assert_eq!(checkpoint_iteration(&run_dir.checkpoint()), 2);
    assert_eq!(checkpoint_iteration(&run_dir.previous_checkpoint()), 1);
    // Without checkpoint.bin, the previous one (iteration 1) is resumed, the log cut back to it.
    std::fs::remove_file(run_dir.checkpoint()).unwrap();
    config.train.iterations = 3;
    train(&config).unwrap();
    let log = std::fs::read_to_string(run_dir.log()).unwrap();
    assert_eq!(log.lines().count(), 1 + 3, "{log}");
    // With neither checkpoint, a finished run is left as it is ...
    std::fs::remove_file(run_dir.checkpoint()).unwrap();
    std::fs::remove_file(run_dir.previous_checkpoint()).unwrap();
    train(&config).unwrap();
    assert_eq!(std::fs::read_to_string(run_dir.log()).unwrap(), log);
    // ... and an unfinished one is refused rather than started again over its log.
    config.train.iterations = 4;
    let err = train(&config).unwrap_err().to_string();
    assert!(
        err.contains("logs 3 trained iterations") && err.contains("checkpoint.bin"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(run_dir.log()).unwrap(), log);
}

#[test]
fn a_resumed_run_rewrites_a_policy_left_behind_its_checkpoint() {
    let dir = fresh_run_dir("policy-behind");
    let mut config = point_mass_config(true, 1);
    config.train.iterations = 2;
    train_point_mass_in(&dir, &config).unwrap();
    let run_dir = RunDir::new(&dir);
    // Stopped after the last checkpoint but before policy.bin: the run never counted as finished.
    std::fs::remove_file(run_dir.policy()).unwrap();
    assert!(!run_dir.finished(2));
    train_point_mass_in(&dir, &config).unwrap();
    assert_eq!(run_dir.policy_iteration(), Some(2));
}

/// An objective of one's own, outside the crate's registry: r^S = (p_{t+1} − p_t) · u_k, the
/// progress along skill k's direction u_k = (cos 2πk/K, sin 2πk/K). It has no networks; it
/// counts its `train` calls as its state.
struct Directional {
    skills: usize,
    trained: u64,
}

impl SkillObjective for Directional {
    fn reward(&mut self, t: &Transitions, _device: &burn::prelude::Device) -> (SkillReward, NamedValues) {
        let d = t.d_motion;
        let r: Vec<f32> = (0..t.skills.len())
            .map(|i| {
                let angle = std::f32::consts::TAU * t.skills[i] as f32 / self.skills as f32;
                let (before, after) = (&t.before[i * d..i * d + 2], &t.after[i * d..i * d + 2]);
                (after[0] - before[0]) * angle.cos() + (after[1] - before[1]) * angle.sin()
            })
            .collect();
        let progress = r.iter().map(|&x| x as f64).sum::<f64>() / r.len() as f64;
        (SkillReward::single(r), vec![("progress".into(), progress)])
    }

    fn train(&mut self, _: &Transitions, _: &burn::prelude::Device, _: &[modskill::algo::Minibatches]) {
        self.trained += 1;
    }

    fn stat_names(&self) -> Vec<String> {
        vec!["progress".into()]
    }

    fn state(&self) -> Vec<u8> {
        self.trained.to_le_bytes().to_vec()
    }

    fn restore(&mut self, state: &[u8], origin: &std::path::Path) -> Result<(), CheckpointError> {
        let bytes: [u8; 8] = state.try_into().map_err(|_| CheckpointError::Format {
            path: origin.to_path_buf(),
            message: "Directional's state is 8 bytes".into(),
        })?;
        self.trained = u64::from_le_bytes(bytes);
        Ok(())
    }
}

#[test]
fn an_objective_of_ones_own_plugs_into_the_trainer_and_its_skills_follow_it() {
    let config = point_mass_config(false, 4);
    let env = PointMassVecEnv::new(&config.point_mass, config.seed).unwrap();
    let weights = vec![1.0; env.reward_terms().len()];
    let mut trainer = Trainer::with_objective(&config, env, weights, |_, _, _| {
        Ok(Box::new(Directional { skills: 4, trained: 0 }))
    })
    .unwrap();
    let stats: Vec<IterationStats> = (0..40).map(|_| trainer.train_iteration().unwrap()).collect();
    // Its statistic is a log column, and the policy learned to make progress along each skill's
    // direction: from ~0 for the untrained policy to most of the 2 m / 50 steps = 0.04 m per step
    // that the arena's walls leave an episode.
    let (first, last) = (
        stats[0].value("progress").unwrap(),
        stats[39].value("progress").unwrap(),
    );
    assert!(first.abs() < 0.01 && last > 0.025, "progress per step {first} → {last}");
    // No more than the walls allow: the transitions' o^m_t is the step's start, not a stale or
    // zeroed row (which would count the whole position as progress).
    assert!(
        last < 0.045,
        "progress per step {last} exceeds what 2 m in 50 steps allows"
    );
    assert!(
        (last - stats[39].skill_reward).abs() < 1e-9,
        "r^S is the objective's reward"
    );
    let ends = final_positions(&trainer, &config, 4);
    for (k, (end, _)) in ends.iter().enumerate() {
        let angle = std::f64::consts::TAU * k as f64 / 4.0;
        let along = end[0] * angle.cos() + end[1] * angle.sin();
        assert!(
            along > 0.5,
            "skill {k} ends at {end:?}, {along:.2} m along its direction"
        );
    }
    // Its state goes through a checkpoint: the 40 training calls come back.
    let checkpoint = trainer.checkpoint();
    assert_eq!(checkpoint.objective, 40u64.to_le_bytes().to_vec());
}

/// r^S = (p_{t+1} − p_t) · z: progress along the continuous skill z itself.
struct AlongZ;

impl SkillObjective for AlongZ {
    fn reward(&mut self, t: &Transitions, _device: &burn::prelude::Device) -> (SkillReward, NamedValues) {
        let (d, w) = (t.d_motion, t.code_width);
        let r: Vec<f32> = (0..t.skills.len())
            .map(|i| {
                let z = &t.codes[i * w..(i + 1) * w];
                (0..2).map(|a| (t.after[i * d + a] - t.before[i * d + a]) * z[a]).sum()
            })
            .collect();
        let progress = r.iter().map(|&x| x as f64).sum::<f64>() / r.len() as f64;
        (SkillReward::single(r), vec![("progress".into(), progress)])
    }
    fn stat_names(&self) -> Vec<String> {
        vec!["progress".into()]
    }
}

#[test]
fn continuous_skills_reach_the_policy_as_vectors_and_it_follows_them() {
    let mut config = point_mass_config(false, 4);
    config.skills.prior = modskill::algo::SkillPrior::UnitSphere;
    config.skills.dims = 2;
    // DIAYN classifies discrete skills: its objective refuses a continuous prior by name.
    let env = PointMassVecEnv::new(&config.point_mass, config.seed).unwrap();
    let weights = vec![1.0; env.reward_terms().len()];
    let refused = Trainer::new(&config, env, weights.clone()).err().unwrap().to_string();
    assert!(
        refused.contains("skills.prior") && refused.contains("discrete"),
        "{refused}"
    );
    let env = PointMassVecEnv::new(&config.point_mass, config.seed).unwrap();
    let mut trainer = Trainer::with_objective(&config, env, weights, |_, _, _| Ok(Box::new(AlongZ))).unwrap();
    assert_eq!(trainer.policy_input().skill_width, 2, "z, not a one-hot");
    let stats: Vec<IterationStats> = (0..40).map(|_| trainer.train_iteration().unwrap()).collect();
    let last = stats[39].value("progress").unwrap();
    assert!(last > 0.02, "progress along z per step {last}");
    // Evaluated at 4 directions spread on the circle (SkillsConfig::code), none of them a
    // training draw: each ends along its own z.
    for (k, (end, _)) in final_positions(&trainer, &config, 4).iter().enumerate() {
        let z = config.skills.code(k);
        let along = end[0] * z[0] as f64 + end[1] * z[1] as f64;
        assert!(along > 0.5, "z_{k} = {z:?}: ends at {end:?}, {along:.2} m along z");
    }
}

/// A choice task for a categorical policy: each step shows a target among 4 (one-hot) and pays 1
/// for choosing it; episodes last 10 steps.
struct ChoiceEnv {
    buffers: modskill::envs::StepBuffers,
    layout: modskill::envs::ObsLayout,
    targets: Vec<usize>,
    steps: usize,
    rng: rand_chacha::ChaCha8Rng,
}

impl ChoiceEnv {
    const CHOICES: usize = 4;

    fn new(envs: usize) -> Self {
        use rand::SeedableRng;
        let mut env = Self {
            buffers: modskill::envs::StepBuffers::new(envs, Self::CHOICES, Self::CHOICES, 1),
            layout: modskill::envs::ObsLayout::from_lengths(&[("target", Self::CHOICES)]),
            targets: vec![0; envs],
            steps: 0,
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(5),
        };
        env.draw_targets();
        env
    }

    fn draw_targets(&mut self) {
        use rand::Rng;
        let b = &mut self.buffers;
        for (i, target) in self.targets.iter_mut().enumerate() {
            *target = self.rng.random_range(0..Self::CHOICES);
            for obs in [&mut b.obs_policy, &mut b.obs_motion] {
                let row = &mut obs[i * Self::CHOICES..(i + 1) * Self::CHOICES];
                row.fill(0.0);
                row[*target] = 1.0;
            }
        }
    }
}

impl VecEnv for ChoiceEnv {
    fn num_envs(&self) -> usize {
        self.targets.len()
    }
    fn motion_layout(&self) -> &modskill::envs::ObsLayout {
        &self.layout
    }
    fn policy_obs_size(&self) -> usize {
        Self::CHOICES
    }
    fn action_size(&self) -> usize {
        1
    }
    fn action_space(&self) -> modskill::envs::ActionSpace {
        modskill::envs::ActionSpace::Discrete(Self::CHOICES)
    }
    fn reward_terms(&self) -> &[&'static str] {
        &["correct"]
    }
    fn step_dt(&self) -> f64 {
        1.0
    }
    fn reset(&mut self) -> &modskill::envs::StepBuffers {
        self.draw_targets();
        &self.buffers
    }
    fn step(&mut self, actions: &[f32]) -> Result<&modskill::envs::StepBuffers, modskill::envs::EnvError> {
        self.check_actions(actions)?;
        assert!(
            actions.iter().all(|a| a.fract() == 0.0 && (0.0..4.0).contains(a)),
            "an index: {actions:?}"
        );
        self.steps += 1;
        let b = &mut self.buffers;
        for (i, &a) in actions.iter().enumerate() {
            b.reward_terms[i] = (a as usize == self.targets[i]) as u8 as f32;
        }
        b.final_obs_policy.copy_from_slice(&b.obs_policy);
        b.final_obs_motion.copy_from_slice(&b.obs_motion);
        b.truncated.fill(self.steps.is_multiple_of(10));
        self.draw_targets();
        Ok(&self.buffers)
    }
    fn divergence_resets(&self) -> u64 {
        0
    }
    fn snapshot(&self) -> Vec<u8> {
        Vec::new()
    }
    fn restore(&mut self, _: &[u8]) -> Result<&modskill::envs::StepBuffers, modskill::envs::EnvError> {
        Ok(&self.buffers)
    }
}

/// No intrinsic reward: the task's alone.
struct NoObjective;

impl SkillObjective for NoObjective {
    fn reward(&mut self, t: &Transitions, _: &burn::prelude::Device) -> (SkillReward, NamedValues) {
        (SkillReward::single(vec![0.0; t.skills.len()]), Vec::new())
    }
    fn stat_names(&self) -> Vec<String> {
        Vec::new()
    }
}

#[test]
fn ppo_with_a_categorical_head_learns_a_discrete_choice() {
    let mut config = point_mass_config(false, 1);
    config.train.steps_per_env = 20;
    let env = ChoiceEnv::new(64);
    let mut trainer = Trainer::with_objective(&config, env, vec![1.0], |_, _, _| Ok(Box::new(NoObjective))).unwrap();
    let stats: Vec<IterationStats> = (0..30).map(|_| trainer.train_iteration().unwrap()).collect();
    let episode_return = |s: &IterationStats| s.episode.as_ref().unwrap().0[0];
    // Chance is 10 steps × 1/4; a policy that reads the target gets nearly all 10.
    let (first, last) = (episode_return(&stats[0]), episode_return(&stats[29]));
    assert!(first < 4.0 && last > 8.5, "episode return {first} → {last}");
    assert!(
        stats[29].value("action_std").is_none(),
        "a categorical policy has no action std"
    );
    let entropy = stats[29].value("entropy").unwrap();
    assert!(
        entropy < 4f64.ln() - 0.3,
        "the choice sharpened: entropy {entropy} (uniform: ln 4)"
    );
}

/// METRA on the point mass: continuous unit-length skills, φ on the privileged position.
fn metra_config() -> Config {
    let mut config = point_mass_config(false, 8);
    config.skills.objective = modskill::algo::ObjectiveKind::Metra;
    config.skills.prior = modskill::algo::SkillPrior::UnitSphere;
    config.skills.dims = 2;
    config.metra.hidden = vec![64, 64];
    config.metra.learning_rate = 1e-3;
    config
}

/// How far the skills' mean end points lie from the start, averaged over the skills.
fn mean_reach(ends: &[([f64; 2], f64)]) -> f64 {
    ends.iter().map(|(end, _)| end[0].hypot(end[1])).sum::<f64>() / ends.len() as f64
}

#[test]
fn a_distance_objective_spreads_its_skills_over_the_plane_more_than_diayn() {
    const ITERATIONS: usize = 100;
    // Walls far enough (the mass covers at most ~9 m in an episode) that reach is the skills' own.
    let open = |mut config: Config| {
        config.point_mass.arena = 20.0;
        config
    };
    let metra = open(metra_config());
    let (trainer, stats) = train(&metra, ITERATIONS);
    let reward = |i: usize| stats[i].value("metra_reward").unwrap();
    assert!(
        reward(ITERATIONS - 1) > reward(0) + 0.05,
        "Δφᵀz per step {} → {}",
        reward(0),
        reward(ITERATIONS - 1)
    );
    let metra_ends = final_positions(&trainer, &metra, 8);
    let diayn = open(point_mass_config(false, 8));
    let (trainer, _) = train(&diayn, ITERATIONS);
    let diayn_ends = final_positions(&trainer, &diayn, 8);
    let (far, near) = (mean_reach(&metra_ends), mean_reach(&diayn_ends));
    println!("mean reach over 8 skills after {ITERATIONS} iterations: METRA {far:.2} m, DIAYN {near:.2} m");
    assert!(far > 5.0 && far > 1.5 * near, "METRA {far:.2} m, DIAYN {near:.2} m");
    // φ may rotate or mirror the plane, so z_k need not point where skill k goes. At this budget
    // φ is still close to one-dimensional (the skills leave along the diagonal, the fastest way
    // under a per-axis force limit, in both senses); both senses are used.
    let sectors: std::collections::HashSet<usize> = metra_ends
        .iter()
        .map(|(end, _)| modskill::eval::sector(end[0], end[1]))
        .collect();
    assert!(
        sectors.len() >= 2,
        "METRA's 8 skills end in {} of 8 directions: {metra_ends:?}",
        sectors.len()
    );
}

#[test]
fn balanced_discriminators_each_get_a_critic_head_and_still_separate_the_skills() {
    let mut config = point_mass_config(false, 4);
    config.skills.balance = true;
    config.discriminator.groups = vec![vec!["position".into()], vec!["velocity".into()]];
    let (trainer, stats) = train(&config, 60);
    let last = stats.last().unwrap();
    assert!(last.value("return_std_disc0").unwrap() > 0.0 && last.value("return_std_disc1").unwrap() > 0.0);
    let accuracy = last.value("disc0_accuracy").unwrap();
    assert!(accuracy > 0.8, "position discriminator accuracy {accuracy}");
    let width = trainer.policy_input().width();
    let x = burn::prelude::Tensor::<2>::zeros([1, width], &burn::prelude::Device::flex());
    let heads = burn::module::Module::valid(trainer.model()).values(x).dims()[1];
    assert_eq!(heads, 3, "two factors and the regularization");
}

#[test]
fn balanced_and_distance_runs_resume_exactly() {
    let mut factorized = metra_config();
    factorized.skills.objective = modskill::algo::ObjectiveKind::Factorized;
    factorized.skills.prior = modskill::algo::SkillPrior::Discrete;
    factorized.skills.balance = true;
    factorized.discriminator.groups = vec![vec!["velocity".into()]];
    for config in [metra_config(), factorized] {
        let (straight, expected) = train(&config, 4);
        let (halfway, _) = train(&config, 2);
        let env = PointMassVecEnv::new(&config.point_mass, config.seed).unwrap();
        let mut resumed = Trainer::new(&config, env, Vec::new()).unwrap();
        resumed
            .restore(halfway.checkpoint(), std::path::Path::new("in-memory"))
            .unwrap();
        for want in &expected[2..] {
            let got = resumed.train_iteration().unwrap();
            for name in straight.log_columns() {
                if name != "wall_time_s" && !name.ends_with("_per_s") {
                    assert_eq!(
                        got.value(&name),
                        want.value(&name),
                        "{:?}: {name}",
                        config.skills.objective
                    );
                }
            }
        }
    }
}
