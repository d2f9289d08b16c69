//! The MuJoCo robot environment (the A1 unless a test says otherwise): it stands, it falls, it
//! observes what the paper says, it is deterministic, and bad numbers never leave it.

mod common;

use common::quiet_robot;
use modskill::envs::{
    built_in_mjcf, EnvConfig, MotorConfig, MotorKind, ResetConfig, RobotEnvSnapshot, RobotVecEnv, VecEnv, REWARD_TERMS,
};
use modskill::scratch::ScratchDir;

const MOTION_OBS: usize = 33;
const POLICY_OBS: usize = 45;

fn quiet_config(num_envs: usize) -> EnvConfig {
    quiet_robot("a1", num_envs)
}

fn a1_mjcf() -> &'static str {
    built_in_mjcf("a1").unwrap()
}

fn steps_for(env: &RobotVecEnv, seconds: f64) -> usize {
    (seconds / env.step_dt()).round() as usize
}

fn assert_stands_for_5s(env: &mut RobotVecEnv) {
    let zeros = vec![0.0; env.num_envs() * env.action_size()];
    for t in 0..steps_for(env, 5.0) {
        let step = env.step(&zeros).unwrap();
        assert!(!step.terminated.iter().any(|&d| d), "fell at step {t}");
        for i in 0..env.num_envs() {
            let base = env.env(i).base_state(&env.context().model);
            assert!(
                base.position[2] > 0.2,
                "env {i} trunk at {:.3} m at step {t}",
                base.position[2]
            );
            assert!(
                base.gravity[2] < -0.9,
                "env {i} tilted, g_z = {:.3} at step {t}",
                base.gravity[2]
            );
        }
    }
}

#[test]
fn zero_action_stands_for_five_seconds() {
    for robot in ["a1", "go2"] {
        let mut env = RobotVecEnv::new(&quiet_robot(robot, 2), 1).unwrap();
        assert_stands_for_5s(&mut env);
        let base = env.env(0).base_state(&env.context().model);
        assert!(
            base.position[2] > 0.22 && base.position[2] < 0.34,
            "{robot}: standing height {:.3} m",
            base.position[2]
        );
    }
}

#[test]
fn the_go2_observes_and_acts_with_its_own_figures() {
    let mut env = RobotVecEnv::new(&quiet_robot("go2", 1), 1).unwrap();
    assert_eq!(
        (env.motion_obs_size(), env.policy_obs_size(), env.action_size()),
        (33, 45, 12)
    );
    let robot = &env.context().robot;
    assert_eq!(robot.trunk, "base");
    assert_eq!(robot.motors[2].effort_limit, 45.43, "a calf");
    assert_eq!(robot.motors[0].velocity_limit, 30.1, "a hip");
    assert_eq!(robot.motors[11].velocity_limit, 15.7, "a calf");
    // A calf swinging at 16 rad/s has no forward torque left (DC motor, v_max 15.7); a hip has.
    let calf = robot.motors[2].torque_range(16.0, 1.0);
    let hip = robot.motors[0].torque_range(16.0, 1.0);
    assert_eq!(calf[1], 0.0);
    assert!(hip[1] > 10.0, "{hip:?}");
    for _ in 0..steps_for(&env, 1.0) {
        assert!(!env.step(&[0.0; 12]).unwrap().terminated[0]);
    }
    let contacts = env.env(0).ground_contacts(&env.context().model);
    assert_eq!(contacts.feet, 0b1111, "all four feet down a second after the drop");
    assert_eq!(contacts.collisions(), 0, "on its feet, nothing else touches the ground");
}

#[test]
fn zero_torque_collapses_and_terminates() {
    let config = EnvConfig {
        kp: Some(0.0),
        kd: Some(0.0),
        ..quiet_config(1)
    };
    let mut env = RobotVecEnv::new(&config, 1).unwrap();
    let zeros = vec![0.0; 12];
    let fell_at = (0..steps_for(&env, 5.0)).find(|_| env.step(&zeros).unwrap().terminated[0]);
    assert!(fell_at.is_some(), "a limp robot must end on its trunk");
    assert!(
        !env.step(&zeros).unwrap().terminated[0],
        "the env restarted after the fall"
    );
}

#[test]
fn observation_slices_hold_what_they_claim() {
    let mut env = RobotVecEnv::new(&quiet_config(1), 1).unwrap();
    assert_eq!(env.motion_obs_size(), 33);
    assert_eq!(env.policy_obs_size(), 45);
    let layout = env.motion_layout().clone();

    // Yawed by +90° (world x is body −y), moving along world x, spinning about body axes.
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let (e, ctx) = env.env_mut(0);
    e.set_base(
        &ctx.model,
        [0.0, 0.0, 0.4],
        [h, 0.0, 0.0, h],
        [1.5, 0.0, 0.0],
        [0.1, -0.2, 0.3],
    );
    let obs = env.refresh_obs().obs_motion.clone();
    let slice = |name: &str| obs[layout.range(name).unwrap()].to_vec();
    let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5);
    assert!(
        close(&slice("lin_vel"), &[0.0, -1.5, 0.0]),
        "lin_vel {:?}",
        slice("lin_vel")
    );
    assert!(
        close(&slice("ang_vel"), &[0.1, -0.2, 0.3]),
        "ang_vel {:?}",
        slice("ang_vel")
    );
    assert!(
        close(&slice("gravity"), &[0.0, 0.0, -1.0]),
        "gravity {:?}",
        slice("gravity")
    );
    assert!(
        close(&slice("joint_pos"), &[0.0; 12]),
        "joint_pos at the reference pose {:?}",
        slice("joint_pos")
    );

    // Pitched nose-down by 30°: gravity tips toward the body's +x.
    let (s, c) = (15f64.to_radians().sin(), 15f64.to_radians().cos());
    let (e, ctx) = env.env_mut(0);
    e.set_base(&ctx.model, [0.0, 0.0, 0.4], [c, 0.0, s, 0.0], [0.0; 3], [0.0; 3]);
    let obs = env.refresh_obs().obs_motion.clone();
    let g = &obs[layout.range("gravity").unwrap()];
    assert!(
        (g[0] - 0.5).abs() < 1e-5 && (g[2] + 0.866_025).abs() < 1e-5,
        "gravity {g:?}"
    );

    // After one step: joints move, the velocity slice is the finite-difference-free q̇, and the
    // last 12 policy values are the action just taken.
    env.reset();
    let action: Vec<f32> = (0..12).map(|j| 0.1 * j as f32 - 0.5).collect();
    let step = env.step(&action).unwrap().clone();
    assert_eq!(&step.obs_policy[MOTION_OBS..POLICY_OBS], &action[..]);
    assert_eq!(&step.obs_policy[..MOTION_OBS], &step.obs_motion[..]);
    let q = env.env(0).joint_pos(&env.context().model);
    let qd = env.env(0).joint_vel(&env.context().model);
    let defaults = env.context().robot.default_joint_angles.clone();
    for j in 0..12 {
        assert!((step.obs_motion[9 + j] as f64 - (q[j] - defaults[j])).abs() < 1e-5);
        assert!((step.obs_motion[21 + j] as f64 - qd[j]).abs() < 1e-4);
    }
}

#[test]
fn reward_terms_follow_the_observation_on_a_real_step() {
    let mut env = RobotVecEnv::new(&quiet_config(1), 3).unwrap();
    let action = vec![0.3f32; 12];
    let step = env.step(&action).unwrap();
    let (r, o) = (&step.reward_terms, &step.final_obs_motion);
    let column = |name: &str| r[REWARD_TERMS.iter().position(|n| *n == name).unwrap()];
    assert!((column("lin_vel_z") - o[2] * o[2]).abs() < 1e-6);
    assert!((column("ang_vel_xy") - (o[3] * o[3] + o[4] * o[4])).abs() < 1e-5);
    // The first action of an episode against a zero previous action: Σ 0.3² over 12 joints.
    assert!((column("action_rate") - 12.0 * 0.09).abs() < 1e-5);
    assert_eq!(
        column("collision"),
        0.0,
        "standing, nothing but feet touches the ground"
    );
    assert!(column("torque") > 0.0 && column("joint_acc") > 0.0);
}

#[test]
fn a_robot_on_its_back_collides_and_terminates() {
    let mut env = RobotVecEnv::new(&quiet_config(1), 1).unwrap();
    let (e, ctx) = env.env_mut(0);
    // Upside down (180° about x), trunk resting on the floor.
    e.set_base(&ctx.model, [0.0, 0.0, 0.05], [0.0, 1.0, 0.0, 0.0], [0.0; 3], [0.0; 3]);
    let contacts = env.env(0).ground_contacts(&env.context().model);
    assert!(contacts.trunk(), "the trunk touches the floor");
    assert!(contacts.collisions() >= 1);
    assert_eq!(contacts.feet, 0, "feet point at the sky");
    let step = env.step(&[0.0; 12]).unwrap();
    assert!(step.terminated[0] && !step.truncated[0]);
    let collision = step.reward_terms[REWARD_TERMS.iter().position(|n| *n == "collision").unwrap()];
    assert!(collision >= 1.0, "collision term {collision}");
}

#[test]
fn a_robot_on_its_side_has_fallen() {
    let mut env = RobotVecEnv::new(&quiet_config(1), 1).unwrap();
    let (e, ctx) = env.env_mut(0);
    // Rolled 90° about x, resting on its left hips: the narrow trunk box stays in the air.
    let h = std::f64::consts::FRAC_1_SQRT_2;
    e.set_base(&ctx.model, [0.0, 0.0, 0.1], [h, h, 0.0, 0.0], [0.0; 3], [0.0; 3]);
    let step = env.step(&[0.0; 12]).unwrap();
    assert!(step.terminated[0], "lying on its side ends the episode");
}

#[test]
fn episodes_truncate_at_the_time_limit() {
    let config = EnvConfig {
        episode_length_s: 0.5,
        ..quiet_config(1)
    };
    let mut env = RobotVecEnv::new(&config, 1).unwrap();
    for t in 1..=25 {
        let step = env.step(&[0.0; 12]).unwrap();
        assert_eq!(step.truncated[0], t == 25, "step {t}");
        assert!(!step.terminated[0]);
        if t == 25 {
            assert_ne!(
                step.final_obs_motion, step.obs_motion,
                "the final observation is kept apart from the reset one"
            );
        }
    }
}

fn trajectory(config: &EnvConfig, seed: u64, steps: usize) -> Vec<f32> {
    let mut env = RobotVecEnv::new(config, seed).unwrap();
    let mut out = Vec::new();
    for t in 0..steps {
        let actions: Vec<f32> = (0..env.num_envs() * 12)
            .map(|k| ((k * 7 + t * 13) % 11) as f32 / 5.0 - 1.0)
            .collect();
        let step = env.step(&actions).unwrap();
        out.extend_from_slice(&step.obs_policy);
        out.extend_from_slice(&step.reward_terms);
    }
    out
}

#[test]
fn same_seed_same_trajectory_whatever_the_thread_count() {
    let mut config = EnvConfig {
        num_envs: 6,
        ..Default::default()
    };
    config.randomization.friction.enabled = true;
    config.randomization.motor_strength.enabled = true;
    config.num_threads = 1;
    let one_thread = trajectory(&config, 5, 40);
    config.num_threads = 2;
    let two_threads = trajectory(&config, 5, 40);
    assert_eq!(one_thread, two_threads);
    assert_eq!(trajectory(&config, 5, 40), two_threads, "same seed again");
    assert_ne!(trajectory(&config, 6, 40), two_threads, "another seed differs");
}

#[test]
fn a_nan_action_resets_only_that_env() {
    let mut env = RobotVecEnv::new(&quiet_config(3), 1).unwrap();
    for _ in 0..10 {
        env.step(&[0.2; 36]).unwrap();
    }
    let before = env.env(2).base_state(&env.context().model);
    let mut actions = vec![0.2f32; 36];
    actions[12 + 4] = f32::NAN;
    let step = env.step(&actions).unwrap();
    assert_eq!(step.diverged, vec![false, true, false]);
    assert_eq!(step.terminated, vec![false, true, false]);
    assert!(step.obs_policy.iter().chain(&step.reward_terms).all(|v| v.is_finite()));
    assert!(step.reward_terms[6..12].iter().all(|&r| r == 0.0));
    assert_eq!(env.divergence_resets(), 1);
    let after = env.env(2).base_state(&env.context().model);
    assert_ne!(before.position, after.position, "env 2 kept simulating");
    assert_stands_for_5s(&mut env);
}

#[test]
fn exploding_physics_is_reset_and_counted() {
    let mut env = RobotVecEnv::new(&quiet_config(2), 1).unwrap();
    let (e, ctx) = env.env_mut(1);
    e.set_base(
        &ctx.model,
        [0.0, 0.0, 0.4],
        [1.0, 0.0, 0.0, 0.0],
        [1e12, 0.0, 0.0],
        [0.0; 3],
    );
    let step = env.step(&[0.0; 24]).unwrap();
    assert_eq!(step.diverged, vec![false, true]);
    assert!(step.obs_motion.iter().all(|v| v.is_finite() && v.abs() < 100.0));
    assert_eq!(env.divergence_resets(), 1);
}

#[test]
fn randomization_draws_stay_in_range_and_differ_across_envs() {
    let mut config = quiet_config(8);
    let r = &mut config.randomization;
    r.friction.enabled = true;
    r.added_base_mass.enabled = true;
    r.link_mass_scale.enabled = true;
    r.motor_strength.enabled = true;
    r.action_delay_steps = modskill::envs::Randomized {
        enabled: true,
        range: [0.0, 1.0],
    };
    let env = RobotVecEnv::new(&config, 9).unwrap();
    let nominal = &env.context().model.model;
    let trunk = env.context().model.trunk_body;
    let mut trunk_masses = Vec::new();
    let mut delays = std::collections::BTreeSet::new();
    for i in 0..8 {
        let model = env.env(i).data().model();
        let mu = model.geom_friction()[0][0];
        assert!((0.5..=1.25).contains(&mu), "friction {mu}");
        let added = model.body_mass()[trunk] - nominal.body_mass()[trunk];
        assert!((-1.0..=1.0).contains(&added), "added mass {added}");
        trunk_masses.push(model.body_mass()[trunk]);
        let params = env.env(i).episode_params();
        assert!(params.motor_strength.iter().all(|s| (0.9..=1.1).contains(s)));
        delays.insert(params.action_delay);
    }
    trunk_masses.dedup();
    assert_eq!(trunk_masses.len(), 8, "each env draws its own mass");
    assert_eq!(delays, [0, 1].into(), "both delays drawn among 8 envs");
}

#[test]
fn a_one_step_action_delay_applies_the_previous_action() {
    let mut delayed = quiet_config(1);
    delayed.randomization.action_delay_steps = modskill::envs::Randomized {
        enabled: true,
        range: [1.0, 1.0],
    };
    let mut env = RobotVecEnv::new(&delayed, 1).unwrap();
    let mut reference = RobotVecEnv::new(&quiet_config(1), 1).unwrap();
    let a = [0.5f32; 12];
    let first = env.step(&a).unwrap().obs_motion.clone();
    let zero_first = reference.step(&[0.0; 12]).unwrap().obs_motion.clone();
    assert_eq!(first, zero_first, "the first step runs the queued zero action");
    let second = env.step(&[0.0; 12]).unwrap().obs_motion.clone();
    let a_second = reference.step(&a).unwrap().obs_motion.clone();
    assert_eq!(second, a_second, "the second step runs the first action");
}

#[test]
fn a_position_servo_model_with_the_same_names_is_driven_by_our_pd() {
    let dir = ScratchDir::new("servo-model").unwrap();
    let path = dir.join("a1_position_servos.xml");
    std::fs::write(&path, a1_mjcf().replace("<motor ", "<position kp=\"100\" ")).unwrap();
    let config = EnvConfig {
        model: Some(path),
        ..quiet_config(1)
    };
    let mut env = RobotVecEnv::new(&config, 1).unwrap();
    assert_stands_for_5s(&mut env);
}

/// The built-in model floating without gravity, 1 m up, written into `dir`: the legs swing freely.
fn floating_model(dir: &ScratchDir) -> std::path::PathBuf {
    let path = dir.join("a1_floating.xml");
    let xml = a1_mjcf()
        .replace("integrator=\"Euler\"", "integrator=\"Euler\" gravity=\"0 0 0\"")
        .replace(
            "<body name=\"trunk\" pos=\"0 0 0.42\">",
            "<body name=\"trunk\" pos=\"0 0 1.5\">",
        );
    std::fs::write(&path, xml).unwrap();
    path
}

/// The FR thigh: its 5.2 rad range gives the longest free swing.
const SWUNG: usize = 1;

/// Peak |q̇| of the FR thigh over every physics step while its target flips between the ends
/// of its range (action ±100 → q* = q_default ± 25 rad, so the PD law always saturates) and
/// every other joint holds its default angle. (With all twelve swinging at once the joints
/// drive each other through the floating trunk past v_max even at zero motor torque: the DC
/// model, like Isaac Lab's, gives no torque forward at v_max but does not brake there.)
fn peak_joint_speed_swinging(motor: MotorConfig) -> f64 {
    let dir = ScratchDir::new("swing-test").unwrap();
    let config = EnvConfig {
        model: Some(floating_model(&dir)),
        motor,
        reset: ResetConfig {
            base_height: Some(1.5),
            ..quiet_config(1).reset
        },
        ..quiet_config(1)
    };
    let mut env = RobotVecEnv::new(&config, 1).unwrap();
    env.env_mut(0).0.record_physics(true);
    let mut peak: f64 = 0.0;
    for t in 0..100 {
        let mut action = [0.0; 12];
        action[SWUNG] = if (t / 10) % 2 == 0 { 100.0 } else { -100.0 };
        env.step(&action).unwrap();
        for sample in env.env_mut(0).0.take_physics_samples() {
            peak = peak.max(sample.joint_vel[SWUNG].abs());
        }
    }
    peak
}

#[test]
fn dc_motors_keep_a_free_swinging_leg_at_the_velocity_limit() {
    let dc = peak_joint_speed_swinging(MotorConfig::default());
    // At v_max the motor gives no more forward torque, but (as in Isaac Lab's model and
    // a1-spec.md) it does not brake either: the knee's PD torque and the floating trunk still
    // push the thigh a little past it (22.5 rad/s here, measured; an ideal motor: over 30).
    assert!(
        dc <= 21.0 * 1.1,
        "DC motors: peak joint speed {dc:.2} rad/s, over 10 % above 21 rad/s"
    );
    assert!(
        dc > 15.0,
        "the saturating targets should drive the joints near the limit: {dc:.2} rad/s"
    );
    let ideal = peak_joint_speed_swinging(MotorConfig {
        kind: MotorKind::Ideal,
        ..MotorConfig::default()
    });
    assert!(
        ideal > 30.0,
        "an ideal ±33.5 N·m source should swing past 30 rad/s: {ideal:.2}"
    );
}

#[test]
fn motor_and_contact_overrides_reach_mujoco() {
    use modskill::envs::{ContactConfig, FrictionCone, RobotModel};
    let config = EnvConfig {
        motor: MotorConfig {
            joint_damping: Some(1.5),
            joint_frictionloss: Some(0.2),
            ..MotorConfig::default()
        },
        contact: ContactConfig {
            cone: Some(FrictionCone::Elliptic),
            impratio: Some(100.0),
        },
        ..quiet_config(1)
    };
    let a1 = RobotModel::for_config(&config.robot().unwrap(), &config).unwrap();
    for &d in &a1.joint_dof_adr {
        assert_eq!(a1.model.dof_damping()[d], 1.5);
        assert_eq!(a1.model.dof_frictionloss()[d], 0.2);
    }
    // The free joint's six dofs are left alone.
    assert!((0..6).all(|i| a1.model.dof_damping()[a1.free_dof_adr + i] == 0.0));
    assert_eq!(a1.model.opt().cone, 1, "elliptic");
    assert_eq!(a1.model.opt().impratio, 100.0);
    // Unset: the model file's own values (built-in: none, pyramidal).
    let quiet = quiet_config(1);
    let a1 = RobotModel::for_config(&quiet.robot().unwrap(), &quiet).unwrap();
    assert!(a1.joint_dof_adr.iter().all(|&d| a1.model.dof_damping()[d] == 0.0));
    assert_eq!(a1.model.opt().cone, 0, "pyramidal");
    // The damped, elliptic A1 still stands.
    let mut env = RobotVecEnv::new(&config, 1).unwrap();
    assert_stands_for_5s(&mut env);
}

/// The vec env's snapshot (its envs encoded side by side) is the bincode encoding of the envs'
/// snapshots as one `Vec`, the format checkpoints have always had, and a vec env of another seed
/// restored from it steps as the original does.
#[test]
fn the_snapshot_is_the_envs_snapshots_as_one_vec_and_restores_them() {
    let config = EnvConfig {
        num_envs: 5,
        num_threads: 2,
        ..EnvConfig::for_robot("a1").unwrap()
    };
    let mut env = RobotVecEnv::new(&config, 3).unwrap();
    let actions: Vec<f32> = (0..env.num_envs() * env.action_size())
        .map(|i| (i as f32 * 0.7).sin())
        .collect();
    for _ in 0..30 {
        env.step(&actions).unwrap();
    }
    let one_by_one: Vec<RobotEnvSnapshot> = (0..env.num_envs()).map(|i| env.env(i).snapshot()).collect();
    let bytes = env.snapshot();
    assert!(
        bytes == bincode::serialize(&one_by_one).unwrap(),
        "the snapshot's bytes"
    );

    let mut other = RobotVecEnv::new(&config, 99).unwrap();
    other.restore(&bytes).unwrap();
    for _ in 0..10 {
        let theirs = other.step(&actions).unwrap().obs_policy.clone();
        assert_eq!(env.step(&actions).unwrap().obs_policy, theirs);
    }
}
