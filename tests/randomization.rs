//! Domain randomization's actuator-gap terms (passive joint damping, friction loss, armature, the
//! PD's gain factors) and sensor noise: each reaches what it claims to change and nothing else,
//! and every term on at its default range keeps both robots standing.

mod common;

use common::quiet_robot;
use modskill::envs::{check_env, EnvConfig, RandomizationConfig, Randomized, RobotVecEnv, VecEnv};

fn point(value: f64) -> Randomized {
    Randomized {
        enabled: true,
        range: [value, value],
    }
}

/// Every term on at its default range (pushes included).
fn everything_on() -> RandomizationConfig {
    let mut r = RandomizationConfig::default();
    for term in [
        &mut r.friction,
        &mut r.restitution,
        &mut r.added_base_mass,
        &mut r.link_mass_scale,
        &mut r.action_delay_steps,
        &mut r.motor_strength,
        &mut r.joint_damping,
        &mut r.joint_frictionloss,
        &mut r.joint_armature,
        &mut r.kp_factor,
        &mut r.kd_factor,
    ] {
        term.enabled = true;
    }
    r.push.enabled = true;
    r.observation_noise.enabled = true;
    r
}

#[test]
fn passive_joint_terms_are_drawn_per_env_into_its_own_model() {
    let mut config = quiet_robot("a1", 8);
    config.randomization = everything_on();
    let env = RobotVecEnv::new(&config, 3).unwrap();
    let nominal = &env.context().model;
    let defaults = RandomizationConfig::default();
    let mut dampings = Vec::new();
    for i in 0..8 {
        let model = env.env(i).data().model();
        let leg = |values: &[f64]| nominal.joint_dof_adr.iter().map(|&d| values[d]).collect::<Vec<_>>();
        for (name, values, [lo, hi]) in [
            ("damping", leg(model.dof_damping()), defaults.joint_damping.range),
            (
                "frictionloss",
                leg(model.dof_frictionloss()),
                defaults.joint_frictionloss.range,
            ),
            ("armature", leg(model.dof_armature()), defaults.joint_armature.range),
        ] {
            assert!(
                values.iter().all(|v| (lo..=hi).contains(v)),
                "env {i} {name} {values:?}"
            );
            assert!(
                values.windows(2).all(|w| w[0] == w[1]),
                "one {name} for every leg joint"
            );
        }
        dampings.push(model.dof_damping()[nominal.joint_dof_adr[0]]);
        // The free joint is not a motor's: left as the file says.
        let free = nominal.free_dof_adr;
        assert!((free..free + 6).all(|d| model.dof_damping()[d] == nominal.model.dof_damping()[d]));
        let params = env.env(i).episode_params();
        let ([kp_lo, kp_hi], [kd_lo, kd_hi]) = (defaults.kp_factor.range, defaults.kd_factor.range);
        assert!((kp_lo..=kp_hi).contains(&params.kp_factor) && (kd_lo..=kd_hi).contains(&params.kd_factor));
    }
    dampings.dedup();
    assert_eq!(dampings.len(), 8, "each env draws its own damping");
    assert!(
        nominal
            .joint_dof_adr
            .iter()
            .all(|&d| nominal.model.dof_damping()[d] == 0.0),
        "the shared nominal model is not written"
    );
}

/// The trunk heights of one env over `steps` steps of a fixed non-zero action.
fn heights(config: &EnvConfig, steps: usize) -> Vec<f64> {
    let mut env = RobotVecEnv::new(config, 5).unwrap();
    let action = vec![0.3f32; env.action_size()];
    (0..steps)
        .map(|_| {
            env.step(&action).unwrap();
            env.env(0).base_state(&env.context().model).position[2]
        })
        .collect()
}

#[test]
fn gain_factors_act_as_the_pd_gains_they_scale() {
    let nominal = quiet_robot("a1", 1);
    let mut scaled = nominal.clone();
    scaled.randomization.kp_factor = point(2.0);
    scaled.randomization.kd_factor = point(0.5);
    let mut by_hand = nominal.clone();
    by_hand.kp = Some(nominal.kp.unwrap() * 2.0);
    by_hand.kd = Some(nominal.kd.unwrap() * 0.5);
    let steps = 50;
    assert_eq!(heights(&scaled, steps), heights(&by_hand, steps));
    assert_ne!(heights(&scaled, steps), heights(&nominal, steps));
}

#[test]
fn passive_damping_drawn_is_the_damping_simulated() {
    let mut drawn = quiet_robot("a1", 1);
    drawn.randomization.joint_damping = point(1.5);
    drawn.randomization.joint_frictionloss = point(0.2);
    let mut fixed = quiet_robot("a1", 1);
    fixed.motor.joint_damping = Some(1.5);
    fixed.motor.joint_frictionloss = Some(0.2);
    assert_eq!(heights(&drawn, 50), heights(&fixed, 50));
    assert_ne!(heights(&drawn, 50), heights(&quiet_robot("a1", 1), 50));
}

#[test]
fn observation_noise_reaches_the_policy_and_not_the_discriminators() {
    let clean = quiet_robot("a1", 4);
    let mut noisy = clean.clone();
    noisy.randomization.observation_noise.enabled = true;
    let scales = noisy.randomization.observation_noise.motion_scales(12);
    let (mut a, mut b) = (
        RobotVecEnv::new(&clean, 2).unwrap(),
        RobotVecEnv::new(&noisy, 2).unwrap(),
    );
    let (nm, np) = (a.motion_obs_size(), a.policy_obs_size());
    let actions = vec![0.2f32; 4 * 12];
    let mut largest = vec![0.0f32; nm];
    for _ in 0..30 {
        let (x, y) = (a.step(&actions).unwrap(), b.step(&actions).unwrap());
        assert_eq!(
            x.obs_motion, y.obs_motion,
            "o^m, which the discriminators see, stays clean"
        );
        for env in 0..4 {
            let (motion, policy) = (&y.obs_motion[env * nm..][..nm], &y.obs_policy[env * np..][..np]);
            for k in 0..nm {
                let noise = (policy[k] - motion[k]).abs();
                assert!(
                    noise <= scales[k] * 1.0001 + 1e-6,
                    "value {k}: noise {noise} over {}",
                    scales[k]
                );
                largest[k] = largest[k].max(noise);
            }
            assert_eq!(
                &policy[nm..],
                &x.obs_policy[env * np + nm..][..np - nm],
                "the previous action has none"
            );
        }
    }
    for k in 0..nm {
        assert!(
            largest[k] > 0.5 * scales[k],
            "value {k}: noise up to {} of {}",
            largest[k],
            scales[k]
        );
    }
}

#[test]
fn both_robots_stand_with_every_term_on_at_its_default_range() {
    for robot in ["a1", "go2"] {
        let mut config = EnvConfig::for_robot(robot).unwrap();
        config.num_threads = 2;
        config.randomization = everything_on();
        let report = check_env(&config, 4, 16).unwrap();
        assert!(report.stands, "{robot}:\n{}", report.text);
        assert!(report.text.contains("0 divergence resets"), "{robot}:\n{}", report.text);
    }
}
