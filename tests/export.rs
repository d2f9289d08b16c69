//! The exported ONNX policy computes modskill's own action means: MLP, MoE and OMoE, each
//! trained two smoke iterations (so that the observation normalizer is not the identity), run
//! by tract (a pure-Rust ONNX runtime) on a few hundred observations and skills. tract runs its
//! typed model, the ONNX operators as written: its optimizer (0.21.10) panics on the MoE graph.

mod common;

use modskill::eval::TrainedPolicy;
use modskill::export::{deployment_spec, export, policy_onnx};
use modskill::models::PolicyArch;
use modskill::scratch::ScratchDir;
use rand::{Rng, SeedableRng};
use tract_onnx::prelude::{tract_ndarray, tvec, Framework, InferenceModelExt, Tensor as TractTensor};

const ROWS: usize = 300;

fn trained_run(arch: PolicyArch) -> ScratchDir {
    common::smoke_policy_run("export", arch)
}

/// Raw observations around the normalizer's mean (a few of its std away) and random skills.
fn inputs(policy: &TrainedPolicy) -> (Vec<f32>, Vec<usize>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let norm = &policy.input.obs_norm;
    let std = norm.std();
    let obs: Vec<f32> = (0..ROWS)
        .flat_map(|_| {
            (0..norm.dims())
                .map(|j| (norm.mean()[j] + rng.random_range(-3.0..3.0) * (std[j] + 0.1)) as f32)
                .collect::<Vec<_>>()
        })
        .collect();
    let skills = (0..ROWS)
        .map(|_| rng.random_range(0..policy.config.skills.count))
        .collect();
    (obs, skills)
}

fn onnx_actions(model_bytes: &[u8], raw_inputs: Vec<f32>, width: usize) -> Vec<f32> {
    let model = tract_onnx::onnx()
        .model_for_read(&mut std::io::Cursor::new(model_bytes))
        .expect("tract reads the exported graph")
        .into_typed()
        .expect("tract types it")
        .into_runnable()
        .expect("tract runs it");
    let input: TractTensor = tract_ndarray::Array2::from_shape_vec((ROWS, width), raw_inputs)
        .unwrap()
        .into();
    let outputs = model.run(tvec!(input.into())).expect("the graph runs");
    outputs[0].to_array_view::<f32>().unwrap().iter().copied().collect()
}

fn exported_graph_matches(arch: PolicyArch) {
    let dir = trained_run(arch);
    let policy = TrainedPolicy::load(&dir).unwrap();
    assert!(policy.input.normalize, "the smoke config normalizes observations");
    let (obs, skills) = inputs(&policy);
    let d_obs = policy.input.obs_dims();
    let width = policy.input.width();

    // modskill's own: the normalized input rows through the burn model.
    let ours = policy.act(&obs, &skills);

    // The export's: raw [o^p, one_hot(k)].
    let mut raw = Vec::with_capacity(ROWS * width);
    for (i, &k) in skills.iter().enumerate() {
        raw.extend_from_slice(&obs[i * d_obs..(i + 1) * d_obs]);
        raw.extend((0..policy.input.skill_width).map(|j| if j == k { 1.0 } else { 0.0 }));
    }
    let theirs = onnx_actions(&policy_onnx(&policy), raw, width);

    assert_eq!(theirs.len(), ours.len());
    let scale = ours.iter().map(|v| v.abs()).fold(0.0f32, f32::max).max(1.0);
    let worst = ours
        .iter()
        .zip(&theirs)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(
        worst <= 1e-5 * scale,
        "{}: exported actions differ by up to {worst} (largest action {scale})",
        arch.name()
    );

    // `export` writes both files, and the spec names what the robot must feed.
    let out = dir.join("export");
    let [onnx, spec] = export(&dir, &out).unwrap();
    assert_eq!(std::fs::read(onnx).unwrap(), policy_onnx(&policy));
    let spec: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(spec).unwrap()).unwrap();
    assert_eq!(spec, deployment_spec(&policy));
    assert_eq!(spec["onnx"]["input_width"], width);
    assert_eq!(spec["skills"], policy.config.skills.count);
    let names: Vec<&str> = spec["observation"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "lin_vel",
            "ang_vel",
            "gravity",
            "joint_pos",
            "joint_vel",
            "last_action",
            "skill_one_hot"
        ]
    );
    assert_eq!(spec["observation"][6]["columns"][1], width);
}

#[test]
fn the_exported_mlp_policy_computes_modskills_actions() {
    exported_graph_matches(PolicyArch::Mlp);
}

#[test]
fn the_exported_moe_policy_computes_modskills_actions() {
    exported_graph_matches(PolicyArch::Moe);
}

#[test]
fn the_exported_omoe_policy_computes_modskills_actions() {
    exported_graph_matches(PolicyArch::Omoe);
}
