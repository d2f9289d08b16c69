//! `modskill export`: a trained policy in the form robot deployment code loads — an ONNX graph
//! from [o^p, one_hot(k)] to the action mean, with the observation normalizer as explicit nodes,
//! and a JSON file with everything the robot side needs to build that input and use the output.

use serde_json::json;
use std::path::{Path, PathBuf};

use crate::algo::SkillPrior;
use crate::eval::{EvalError, TrainedPolicy};
use crate::models::{OnnxGraph, ONNX_OPSET};

/// The graph's input and output names.
pub const INPUT: &str = "policy_input";
pub const OUTPUT: &str = "action_mean";

/// The ONNX model of `policy`: [B, |o^p| + N_k] raw observations and skill one-hot in, the
/// action mean [B, joints] out (before clipping and scaling: the robot side does both, see the JSON).
pub fn policy_onnx(policy: &TrainedPolicy) -> Vec<u8> {
    let input = &policy.input;
    let (d_obs, width) = (input.obs_dims(), input.width());
    let mut g = OnnxGraph::default();
    let x = if input.normalize {
        // (o^p − mean) / (std + ε) on the observation columns; the one-hot passes through.
        let padded = |values: Vec<f64>, pad: f32| -> Vec<f32> {
            let mut out: Vec<f32> = values.iter().map(|&v| v as f32).collect();
            out.resize(width, pad);
            out
        };
        let mean = padded(input.obs_norm.mean().to_vec(), 0.0);
        let divisor = padded(input.obs_norm.divisor(), 1.0);
        let (mean, divisor) = (
            g.constant("obs_mean", &[width], &mean),
            g.constant("obs_divisor", &[width], &divisor),
        );
        let centered = g.node("Sub", &[INPUT, &mean], &[]);
        g.node("Div", &[&centered, &divisor], &[])
    } else {
        INPUT.to_string()
    };
    let mean = policy.model.action_mean_onnx(&mut g, &x);
    let code = match policy.config.skills.prior {
        SkillPrior::Discrete => "one_hot(k)",
        SkillPrior::UnitSphere | SkillPrior::Gaussian => "z",
    };
    let doc = format!(
        "modskill policy ({}, iteration {}): input [o^p ({d_obs}), {code} ({})], output the action mean",
        policy.config.policy.arch.name(),
        policy.iteration,
        input.skill_width
    );
    g.finish(
        (INPUT, &[None, Some(width)]),
        (&mean, OUTPUT, &[None, Some(policy.robot.num_joints())]),
        &doc,
    )
}

/// What the robot side needs besides the graph: how to build its input, what its output means,
/// and the controller and motors it was trained behind.
pub fn deployment_spec(policy: &TrainedPolicy) -> serde_json::Value {
    let (env, robot) = (&policy.config.env, &policy.robot);
    let units = |name: &str| match name {
        "lin_vel" => "m/s, base frame",
        "ang_vel" => "rad/s, base frame",
        "gravity" => "unit vector of gravity in the base frame",
        "joint_pos" => "rad, q − default_joint_angles",
        "joint_vel" => "rad/s",
        _ => "",
    };
    let motion = robot.motion_layout();
    let mut observation: Vec<serde_json::Value> = motion
        .slices()
        .iter()
        .map(|s| json!({"name": s.name, "columns": [s.range.start, s.range.end], "unit": units(s.name)}))
        .collect();
    observation.push(json!({
        "name": "last_action",
        "columns": [motion.len(), motion.len() + robot.num_joints()],
        "unit": "the previous policy output after clipping to ±action_clip (not scaled)",
    }));
    let width = policy.input.width();
    observation.push(match policy.config.skills.prior {
        SkillPrior::Discrete => json!({
            "name": "skill_one_hot",
            "columns": [policy.input.obs_dims(), width],
            "unit": "1 at the chosen skill k, 0 elsewhere",
        }),
        SkillPrior::UnitSphere | SkillPrior::Gaussian => json!({
            "name": "skill_vector",
            "columns": [policy.input.obs_dims(), width],
            "unit": format!("the continuous skill z ({:?} prior)", policy.config.skills.prior).to_lowercase(),
        }),
    });
    let motor = |pick: fn(&crate::envs::Motor) -> f64| {
        let values: Vec<f64> = robot.motors.iter().map(pick).collect();
        match values.first() {
            Some(&first) if values.iter().all(|&v| v == first) => json!(first),
            _ => json!(values),
        }
    };
    json!({
        "format": "modskill policy export 1",
        "onnx": {"file": "policy.onnx", "opset": ONNX_OPSET, "input": INPUT, "output": OUTPUT, "input_width": width},
        "trained": {"arch": policy.config.policy.arch.name(), "iteration": policy.iteration, "seed": policy.config.seed},
        "skills": policy.config.skills.count,
        "observation": observation,
        "observation_normalization": if policy.input.normalize {
            "inside the graph: feed raw observations"
        } else {
            "none: the policy was trained on raw observations"
        },
        "robot": robot.name,
        "joint_order": robot.joints,
        "action": {
            "meaning": "q* = default_joint_angles + action_scale · clip(action_mean, ±action_clip), \
                        the PD target of each joint",
            "action_scale": robot.action_scale,
            "action_clip": env.action_clip,
            "default_joint_angles": robot.default_joint_angles,
        },
        "controller": {
            "law": "τ = Kp (q* − q) − Kd q̇, every physics step, behind the motor model",
            "kp": robot.kp,
            "kd": robot.kd,
            "policy_rate_hz": 1.0 / env.policy_dt(),
            "pd_rate_hz": 1.0 / env.sim_dt,
        },
        "motor": {
            "kind": format!("{:?}", env.motor.kind).to_lowercase(),
            "effort_limit_nm": motor(|m| m.effort_limit),
            "saturation_effort_nm": motor(|m| m.saturation_effort),
            "velocity_limit_rad_s": motor(|m| m.velocity_limit),
        },
    })
}

/// Writes `policy.onnx` and `policy.json` of the run in `run` into `out`; returns their paths.
pub fn export(run: &Path, out: &Path) -> Result<[PathBuf; 2], EvalError> {
    let policy = TrainedPolicy::load(run)?;
    std::fs::create_dir_all(out).map_err(|source| EvalError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let (onnx, spec) = (out.join("policy.onnx"), out.join("policy.json"));
    let write = |path: &Path, bytes: &[u8]| {
        std::fs::write(path, bytes).map_err(|source| EvalError::Io {
            path: path.to_path_buf(),
            source,
        })
    };
    write(&onnx, &policy_onnx(&policy))?;
    let text = serde_json::to_string_pretty(&deployment_spec(&policy)).expect("the spec serializes");
    write(&spec, format!("{text}\n").as_bytes())?;
    Ok([onnx, spec])
}
