//! The frozen skill policy as a component: wrapped as a `VecEnv` whose action is a skill held for
//! a number of steps, it steps the policy exactly as evaluation does (the same actions, so the
//! same states, for the same skill, also under a task that extends o^p), sums the inner rewards
//! over the hold, and refuses a policy of another env's shape.

mod common;

use modskill::envs::{RobotVecEnv, VecEnv};
use modskill::eval::{evaluation_env, rollout_skills, EvalConfig};
use modskill::trained::{SkillVecEnv, TrainedPolicy};

#[test]
fn a_held_skill_steps_the_frozen_policy_as_evaluation_does() {
    let run = common::smoke_policy_run("skill-env", modskill::models::PolicyArch::Mlp);
    let policy = TrainedPolicy::load(&run).unwrap();
    let skills: Vec<usize> = (0..policy.skills()).collect();
    let eval = EvalConfig {
        seconds: 0.6,
        settle_s: 0.0,
        ..policy.config.eval.clone()
    };
    let evaluated = rollout_skills(&policy, &skills, &eval).unwrap();

    let env_config = evaluation_env(&policy.config.env, skills.len(), &eval);
    let inner = RobotVecEnv::new(&env_config, policy.config.seed).unwrap();
    let hold = 3;
    let mut env = SkillVecEnv::new(inner, TrainedPolicy::load(&run).unwrap(), hold).unwrap();
    assert_eq!(
        (env.action_size(), env.num_envs()),
        (1, skills.len()),
        "one skill index per env"
    );
    assert!((env.step_dt() - 3.0 * 0.02).abs() < 1e-12);
    let actions: Vec<f32> = skills.iter().map(|&k| k as f32).collect();
    let d_m = env.motion_obs_size();
    for held in 1..=(evaluated[0].motion.len() / hold) {
        let step = env.step(&actions).unwrap().clone();
        for (i, trajectory) in evaluated.iter().enumerate() {
            if trajectory.fell_at.is_some() {
                continue;
            }
            let t = held * hold - 1;
            let ours: Vec<f64> = step.final_obs_motion[i * d_m..i * d_m + 9]
                .iter()
                .map(|&v| v as f64)
                .collect();
            assert_eq!(
                ours,
                trajectory.motion[t].to_vec(),
                "skill {i}, held step {held} (step {t})"
            );
        }
    }

    // With a task between them, the skill policy reads its own part of o^p (the task's goal
    // follows it, for the high level): the same states again.
    let inner = RobotVecEnv::new(&env_config, policy.config.seed).unwrap();
    let goal = modskill::tasks::GoalTask::new(&Default::default());
    let with_task = modskill::tasks::TaskVecEnv::new(inner, goal, 1).unwrap();
    assert_eq!(with_task.policy_obs_size(), 45 + 2);
    let mut env = SkillVecEnv::new(with_task, TrainedPolicy::load(&run).unwrap(), hold).unwrap();
    let step = env.step(&actions).unwrap();
    for (i, trajectory) in evaluated.iter().enumerate() {
        let ours: Vec<f64> = step.final_obs_motion[i * d_m..i * d_m + 9]
            .iter()
            .map(|&v| v as f64)
            .collect();
        assert_eq!(ours, trajectory.motion[hold - 1].to_vec(), "skill {i} under a task");
    }

    // The reward terms are the inner env's, summed over the hold: against three single steps.
    let inner = RobotVecEnv::new(&env_config, policy.config.seed).unwrap();
    let mut held = SkillVecEnv::new(inner, TrainedPolicy::load(&run).unwrap(), 3).unwrap();
    let inner = RobotVecEnv::new(&env_config, policy.config.seed).unwrap();
    let mut single = SkillVecEnv::new(inner, TrainedPolicy::load(&run).unwrap(), 1).unwrap();
    let summed = held.step(&actions).unwrap().reward_terms.clone();
    let mut by_hand = vec![0.0f32; summed.len()];
    for _ in 0..3 {
        let step = single.step(&actions).unwrap();
        assert!(!step.terminated.iter().any(|&t| t), "no fall in the first steps");
        by_hand.iter_mut().zip(&step.reward_terms).for_each(|(s, x)| *s += x);
    }
    assert_eq!(summed, by_hand);
    // An out-of-range or non-finite skill index is the nearest skill, not a panic.
    let wild = vec![99.0, -3.0, f32::NAN, 1.4];
    assert!(held.step(&wild).is_ok());

    // A policy of another shape than the env's is refused by what differs.
    let go2 = modskill::envs::EnvConfig {
        num_envs: 2,
        ..modskill::envs::EnvConfig::for_robot("go2").unwrap()
    };
    let go2 = RobotVecEnv::new(&go2, 1).unwrap();
    assert_eq!(go2.policy_obs_size(), 45, "same sizes: the wrap itself is allowed");
    let point_mass = modskill::envs::PointMassVecEnv::new(&Default::default(), 1).unwrap();
    let err = SkillVecEnv::new(point_mass, TrainedPolicy::load(&run).unwrap(), 3)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("45") && err.contains("observation"), "{err}");
    let err = SkillVecEnv::new(go2, TrainedPolicy::load(&run).unwrap(), 0)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("hold"), "{err}");
}
