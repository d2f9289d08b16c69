//! Network-side throughput for `modskill bench`: one MLP training step (the same step as
//! ../shared/reference/torch_mlp_step.py), policy inference, one PPO minibatch update and one
//! discriminator update, per backend.

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::tensor::Distribution;
use std::time::Instant;

use crate::algo::{adam, DeviceError, DeviceKind};
use crate::envs::Robot;
use crate::models::{
    Activation, ActorCriticConfig, DiscriminatorSet, DiscriminatorSetConfig, DiscriminatorSpec, Mlp, MlpConfig,
    Precision,
};
use burn::optim::ModuleOptimizer;

/// Median of `repeats` timings of `f` after `warmup` calls, in milliseconds.
pub fn median_ms(warmup: usize, repeats: usize, f: impl FnMut()) -> f64 {
    let mut times = timings_ms(warmup, repeats, f);
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// The fastest of `repeats` timings of `f` after `warmup` calls, in milliseconds: what the
/// machine can do when nothing else takes its cores (a rate to bound others by).
pub fn fastest_ms(warmup: usize, repeats: usize, f: impl FnMut()) -> f64 {
    timings_ms(warmup, repeats, f).into_iter().fold(f64::INFINITY, f64::min)
}

/// The milliseconds of each of `repeats` calls of `f` after `warmup` calls.
pub fn timings_ms(warmup: usize, repeats: usize, mut f: impl FnMut()) -> Vec<f64> {
    for _ in 0..warmup {
        f();
    }
    (0..repeats)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect()
}

/// The reference MLP's input and output widths (../shared/reference/torch_mlp_step.py: the A1's
/// o^p and actions).
pub(super) const REFERENCE_IN: usize = 45;
pub(super) const REFERENCE_OUT: usize = 12;

/// The reference MLP 45 → 256 → 256 → 128 → 12 with Adam, on a batch of inputs and MSE targets.
pub(super) struct ReferenceStep {
    mlp: Mlp,
    optim: ModuleOptimizer,
    x: Tensor<2>,
    y: Tensor<2>,
}

impl ReferenceStep {
    pub(super) fn new(plain: &Device, activation: Activation, batch: usize, precision: Precision) -> Self {
        let device = plain.clone().autodiff();
        device.seed(0);
        let mlp = MlpConfig::new(REFERENCE_IN, REFERENCE_OUT)
            .with_activation(activation)
            .with_precision(precision)
            .init(&device);
        let x = Tensor::<2>::random([batch, REFERENCE_IN], Distribution::Uniform(-1.0, 1.0), &device);
        let y = Tensor::<2>::random([batch, REFERENCE_OUT], Distribution::Uniform(-1.0, 1.0), &device);
        Self {
            mlp,
            optim: adam(1e-8),
            x,
            y,
        }
    }

    /// One training step (MSE, Adam).
    pub(super) fn step(&mut self) {
        let loss = (self.mlp.forward(self.x.clone()) - self.y.clone()).square().mean();
        let grads = GradientsParams::from_grads(loss.backward(), &self.mlp);
        self.mlp = self.optim.step(1e-3, self.mlp.clone(), grads);
        let _ = loss.into_scalar::<f32>();
    }
}

/// One training step of the reference MLP 45 → 256 → 256 → 128 → 12 (MSE, Adam) at `batch`.
pub fn mlp_train_step_ms(plain: &Device, activation: Activation, batch: usize, precision: Precision) -> f64 {
    let mut reference = ReferenceStep::new(plain, activation, batch, precision);
    median_ms(5, 25, || reference.step())
}

/// Forward + backward of σ(z + b) over 4096 × 256 values, in ms: burn's ELU composition,
/// modskill's fused bias + ELU op (`Activation::biased`), and ReLU. Each call gets a fresh
/// z = z₀ · 1, as a layer gets a fresh product to activate.
pub fn activation_ms(plain: &Device) -> [f64; 3] {
    let device = plain.clone().autodiff();
    device.seed(0);
    let z = Tensor::<2>::random([4096, 256], Distribution::Normal(0.0, 1.0), &device).require_grad();
    let b = Tensor::<1>::random([256], Distribution::Normal(0.0, 1.0), &device).require_grad();
    let time = |f: &dyn Fn(Tensor<2>, Tensor<1>) -> Tensor<2>| {
        median_ms(3, 15, || {
            let _ = f(z.clone() * 1.0, b.clone()).sum().backward();
        })
    };
    [
        time(&|z, b| burn::tensor::activation::elu(z + b.unsqueeze(), 1.0)),
        time(&|z, b| Activation::Elu.biased(z, b)),
        time(&|z, b| burn::tensor::activation::relu(z + b.unsqueeze())),
    ]
}

/// Products timed for the matrix-product rate, after as many warm-ups as a tenth of them.
pub const MATMUL_SAMPLES: usize = 100;

/// GFLOP/s of a [4096, 256] × [256, 256] product, the MLP's largest: the fastest of `samples`,
/// so that a neighbour's load on a shared machine does not lower the bound.
pub fn matmul_gflops(device: &Device, precision: Precision, samples: usize) -> f64 {
    matmul_rates(device, precision, samples).into_iter().fold(0.0, f64::max)
}

/// GFLOP/s of each of `samples` [4096, 256] × [256, 256] products, after as many warm-ups as a
/// tenth of them.
pub fn matmul_rates(device: &Device, precision: Precision, samples: usize) -> Vec<f64> {
    device.seed(0);
    let a = Tensor::<2>::random([4096, 256], Distribution::Normal(0.0, 1.0), device);
    let b = Tensor::<2>::random([256, 256], Distribution::Normal(0.0, 1.0), device);
    let times = timings_ms(samples.div_ceil(10), samples, || {
        std::hint::black_box(precision.product(a.clone(), b.clone()).into_data());
    });
    times
        .into_iter()
        .map(|ms| 2.0 * 4096.0 * 256.0 * 256.0 / (ms * 1e-3) / 1e9)
        .collect()
}

/// The network measurements of one backend.
#[derive(Debug, Clone)]
pub struct NetworkRow {
    pub backend: DeviceKind,
    pub precision: Precision,
    /// GFLOP/s of one [4096, 256] × [256, 256] matrix product.
    pub matmul_gflops: f64,
    /// ms per MLP training step at B = 4096 with ELU (the paper's activation).
    pub mlp_step_elu_ms: f64,
    /// The same with ReLU, for reference (the activation's share of the step).
    pub mlp_step_relu_ms: f64,
    /// ms of one ELU forward + backward over 4096 × 256: burn's composition, modskill's, ReLU's.
    pub activation_ms: [f64; 3],
    /// Policy inference (actor mean + critic value) samples/s at B = envs.
    pub inference: f64,
    /// One PPO minibatch step (forward, backward, Adam) samples/s.
    pub ppo_update: f64,
    /// One MD discriminator-set step samples/s.
    pub discriminator_update: f64,
}

impl NetworkRow {
    /// "flex, bf16": the backend and the precision of the products.
    pub fn label(&self) -> String {
        variant_label(self.backend, self.precision)
    }
}

/// How bench tables name a backend with a precision.
pub fn variant_label(backend: DeviceKind, precision: Precision) -> String {
    let precision = match precision {
        Precision::F32 => "f32",
        Precision::Bf16 => "bf16",
    };
    format!("{}, {precision}", backend.name())
}

/// Measures the network side at `envs` parallel envs and `minibatch` samples per update, with
/// the paper's networks, N_k skills and the MLP policy, sized for `robot`.
pub fn networks(
    kind: DeviceKind,
    precision: Precision,
    envs: usize,
    minibatch: usize,
    n_skills: usize,
    robot: &Robot,
) -> Result<NetworkRow, DeviceError> {
    let (policy_obs, joints, motion_layout) = (robot.policy_obs_size(), robot.num_joints(), robot.motion_layout());
    let d_in = policy_obs + n_skills;
    let config = ActorCriticConfig::new(policy_obs, n_skills, joints).with_precision(precision);
    let plain = kind.open()?;
    let train_device = plain.clone().autodiff();
    train_device.seed(0);
    let mut model = config.init(&train_device);

    let policy = model.valid();
    let obs = Tensor::<2>::random([envs, d_in], Distribution::Normal(0.0, 1.0), &plain);
    let inference_ms = median_ms(3, 15, || {
        let mean = policy.action_mean(obs.clone()).into_data();
        let value = policy.value(obs.clone()).into_data();
        std::hint::black_box((mean, value));
    });

    let mut optim = adam(1e-8);
    let x = Tensor::<2>::random([minibatch, d_in], Distribution::Normal(0.0, 1.0), &train_device);
    let a = Tensor::<2>::random([minibatch, joints], Distribution::Normal(0.0, 1.0), &train_device);
    let target = Tensor::<1>::random([minibatch], Distribution::Normal(0.0, 1.0), &train_device);
    let ppo_ms = median_ms(3, 10, || {
        // The PPO loss's shape of work: log-prob of the actions, the value, the entropy.
        let mean = model.action_mean(x.clone());
        let loss = model.log_prob(mean, a.clone()).mean().neg()
            + (model.value(x.clone()) - target.clone()).square().mean()
            - model.entropy().mul_scalar(0.01);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(1e-3, model.clone(), grads);
    });

    let columns = DiscriminatorSpec::preset("md")
        .and_then(|s| s.resolve(&motion_layout))
        .expect("md resolves");
    let mut set = DiscriminatorSetConfig::new(columns, n_skills)
        .with_precision(precision)
        .init(&train_device);
    let mut disc_optim = adam(1e-8);
    let motion = Tensor::<2>::random(
        [minibatch, motion_layout.len()],
        Distribution::Normal(0.0, 1.0),
        &train_device,
    );
    let ids: Vec<i64> = (0..minibatch).map(|i| (i % n_skills) as i64).collect();
    let skills = Tensor::<1, Int>::from_data(TensorData::new(ids, [minibatch]), &train_device);
    let disc_ms = median_ms(3, 10, || {
        let loss = DiscriminatorSet::cross_entropy(&set.judge(motion.clone(), &skills));
        let grads = GradientsParams::from_grads(loss.backward(), &set);
        set = disc_optim.step(1e-3, set.clone(), grads);
    });

    Ok(NetworkRow {
        backend: kind,
        precision,
        matmul_gflops: matmul_gflops(&plain, precision, MATMUL_SAMPLES),
        mlp_step_elu_ms: mlp_train_step_ms(&plain, Activation::Elu, 4096, precision),
        mlp_step_relu_ms: mlp_train_step_ms(&plain, Activation::Relu, 4096, precision),
        activation_ms: activation_ms(&plain),
        inference: envs as f64 / (inference_ms * 1e-3),
        ppo_update: minibatch as f64 / (ppo_ms * 1e-3),
        discriminator_update: minibatch as f64 / (disc_ms * 1e-3),
    })
}
