//! Adam as burn computes it, in one parallel pass over each parameter on flex.
//!
//! burn's `Adam` (β₁ = 0.9, β₂ = 0.999, no weight decay, no AMSGrad) updates a parameter θ with
//! gradient g at step t through a dozen element-wise tensor ops, each a serial pass that
//! allocates its output:
//!
//!   m ← β₁ m + (1 − β₁) g,   v ← β₂ v + (1 − β₂) g²   (at t = 1: m = (1 − β₁) g, v = (1 − β₂) g²)
//!   θ ← θ − lr · (m · √(1 − β₂ᵗ) / (1 − β₁ᵗ)) / (√v + ε √(1 − β₂ᵗ))
//!
//! Here the same f32 operations, in the same order, run in one pass over (θ, g, m, v) in place,
//! on both threads: every value is burn's to the bit. The state is burn's `AdamState`, so an
//! optimizer record (a checkpoint's Adam moments) is burn's, read and written as before. Off
//! flex, burn's `Adam` itself runs.

use burn::backend::flex::FlexTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Backend, Dispatch, Flex, TensorMetadata};
use burn::optim::{Adam, AdamConfig, AdamState, AdaptiveMomentumState, LearningRate, ModuleOptimizer, Optimizer};
use burn::prelude::*;
use burn::tensor::DType;
use rayon::prelude::*;

use crate::models::{contiguous_f32, owned_f32, with_simd};

const BETA_1: f32 = 0.9;
const BETA_2: f32 = 0.999;

/// Elements per parallel task.
const CHUNK: usize = 8_192;

/// Adam with burn's defaults and `epsilon`, computed by `FusedAdam`.
pub fn adam(epsilon: f32) -> ModuleOptimizer {
    ModuleOptimizer::from(FusedAdam::new(epsilon))
}

/// burn's Adam, one fused parallel pass per parameter on flex.
#[derive(Clone)]
pub struct FusedAdam {
    epsilon: f32,
    /// What runs off flex.
    burns: Adam,
}

impl FusedAdam {
    pub fn new(epsilon: f32) -> Self {
        let config = AdamConfig::new()
            .with_beta_1(BETA_1)
            .with_beta_2(BETA_2)
            .with_epsilon(epsilon);
        Self {
            epsilon,
            burns: config.build(),
        }
    }

    /// The scalars of step `time` (1 for the first), as burn computes them.
    fn step_scalars(&self, time: usize, lr: LearningRate) -> AdamStep {
        let t = time as i32;
        let bias_correction_2_sqrt = (1.0 - BETA_2.powi(t)).sqrt();
        AdamStep {
            moment_1_factor: bias_correction_2_sqrt / (1.0 - BETA_1.powi(t)),
            denominator_epsilon: self.epsilon * bias_correction_2_sqrt,
            learning_rate: lr as f32,
        }
    }
}

impl Optimizer for FusedAdam {
    type State<const D: usize> = AdamState<D>;

    fn step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<AdamState<D>>,
    ) -> (Tensor<D>, Option<AdamState<D>>) {
        let flex_f32 = [&tensor, &grad]
            .iter()
            .all(|t| t.device() == Device::flex() && t.dtype() == DType::F32);
        let moments = state.map(|s| s.momentum);
        if !flex_f32 || moments.as_ref().is_some_and(|m| m.max_moment_2.is_some()) {
            return self.burns.step(lr, tensor, grad, moments.map(AdamState::new));
        }
        let time = moments.as_ref().map_or(1, |m| m.time + 1);
        let scalars = self.step_scalars(time, lr);
        let (param, grad) = (tensor.into_dispatch(), grad.into_dispatch());
        let (param, moment_1, moment_2) = match moments {
            None => <Dispatch as AdamOps>::adam_first_step(param, grad, scalars),
            Some(m) => <Dispatch as AdamOps>::adam_step(
                param,
                grad,
                m.moment_1.into_dispatch(),
                m.moment_2.into_dispatch(),
                scalars,
            ),
        };
        let moments =
            AdaptiveMomentumState::new(time, Tensor::from_dispatch(moment_1), Tensor::from_dispatch(moment_2));
        (Tensor::from_dispatch(param), Some(AdamState::new(moments)))
    }

    fn to_device<const D: usize>(state: AdamState<D>, device: &Device) -> AdamState<D> {
        <Adam as Optimizer>::to_device(state, device)
    }
}

/// The scalars of one step.
#[derive(Debug, Clone, Copy)]
pub struct AdamStep {
    /// √(1 − β₂ᵗ) / (1 − β₁ᵗ).
    moment_1_factor: f32,
    /// ε √(1 − β₂ᵗ).
    denominator_epsilon: f32,
    /// lr, rounded to f32 as burn's scalar ops do.
    learning_rate: f32,
}

/// One Adam step in place: (θ, m, v) from (θ, g, m, v).
#[backend_extension(Flex)]
pub trait AdamOps: Backend {
    fn adam_step(
        param: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        moment_1: FloatTensor<Self>,
        moment_2: FloatTensor<Self>,
        step: AdamStep,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>);

    /// The first step, without moments yet.
    fn adam_first_step(
        param: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        step: AdamStep,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>);
}

impl AdamOps for Flex {
    fn adam_step(
        param: FlexTensor,
        grad: FlexTensor,
        moment_1: FlexTensor,
        moment_2: FlexTensor,
        step: AdamStep,
    ) -> (FlexTensor, FlexTensor, FlexTensor) {
        step_in_place(param, grad, moment_1, moment_2, step, false)
    }

    fn adam_first_step(param: FlexTensor, grad: FlexTensor, step: AdamStep) -> (FlexTensor, FlexTensor, FlexTensor) {
        let zeros = || {
            FlexTensor::from_data(burn::tensor::TensorData::new(
                vec![0f32; grad.shape().num_elements()],
                grad.shape(),
            ))
        };
        let (m, v) = (zeros(), zeros());
        step_in_place(param, grad, m, v, step, true)
    }
}

/// (θ, m, v) updated in place from g, on all threads; `first`: the moments start from g alone.
fn step_in_place(
    param: FlexTensor,
    grad: FlexTensor,
    moment_1: FlexTensor,
    moment_2: FlexTensor,
    step: AdamStep,
    first: bool,
) -> (FlexTensor, FlexTensor, FlexTensor) {
    let (mut param, mut m, mut v) = (owned_f32(param), owned_f32(moment_1), owned_f32(moment_2));
    let grad = contiguous_f32(grad);
    let g = grad.as_slice::<f32>().expect("an f32 gradient");
    let (p, m_values, v_values) = (
        param.try_storage_mut::<f32>().expect("owned"),
        m.try_storage_mut::<f32>().expect("owned"),
        v.try_storage_mut::<f32>().expect("owned"),
    );
    assert!(
        [m_values.len(), v_values.len(), g.len()].iter().all(|&n| n == p.len()),
        "adam_step: the parameter, its gradient and its moments have one shape"
    );
    p.par_chunks_mut(CHUNK)
        .zip(m_values.par_chunks_mut(CHUNK))
        .zip(v_values.par_chunks_mut(CHUNK))
        .zip(g.par_chunks(CHUNK))
        .for_each(|(((p, m), v), g)| with_simd(|(p, m, v), g| update(p, m, v, g, step, first), (p, m, v), g));
    (param, m, v)
}

/// θ, m, v ← one Adam step from g, element by element in burn's order of operations.
#[inline(always)]
fn update(param: &mut [f32], moment_1: &mut [f32], moment_2: &mut [f32], grad: &[f32], s: AdamStep, first: bool) {
    let (factor_1, factor_2) = (1.0 - BETA_1, 1.0 - BETA_2);
    for (((p, m), v), &g) in param
        .iter_mut()
        .zip(moment_1.iter_mut())
        .zip(moment_2.iter_mut())
        .zip(grad)
    {
        let (new_m, new_v) = if first {
            (g * factor_1, (g * g) * factor_2)
        } else {
            (*m * BETA_1 + g * factor_1, *v * BETA_2 + (g * g) * factor_2)
        };
        *m = new_m;
        *v = new_v;
        let delta = ((new_m * s.moment_1_factor) / (new_v.sqrt() + s.denominator_epsilon)) * s.learning_rate;
        *p -= delta;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Distribution, TensorData};

    fn bits<const D: usize>(t: &Tensor<D>) -> Vec<u32> {
        t.to_data()
            .try_to_vec::<f32>()
            .unwrap()
            .iter()
            .map(|v| v.to_bits())
            .collect()
    }

    fn flex_bits(t: &FlexTensor) -> Vec<u32> {
        t.clone()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap()
            .iter()
            .map(|v| v.to_bits())
            .collect()
    }

    /// Random gradients with zeros of both signs (where m's sign of zero can differ) and tiny
    /// values (where ε matters) among them, at places that move from step to step.
    fn gradient<const D: usize>(shape: [usize; D], step: usize, device: &Device) -> Tensor<D> {
        let g: Tensor<D> = Tensor::random(shape, Distribution::Normal(0.0, 1.0), device);
        let mut values = g.to_data().try_to_vec::<f32>().unwrap();
        for (i, v) in values.iter_mut().enumerate() {
            match (i + step) % 7 {
                0 => *v = if i % 2 == 0 { 0.0 } else { -0.0 },
                1 => *v *= 1e-6,
                _ => {}
            }
        }
        Tensor::from_data(TensorData::new(values, shape), device)
    }

    /// Five steps of burn's Adam against `FusedAdam::step` and against the flex kernel called
    /// directly (so a fall-back to burn's Adam cannot pass for it). From θ = 0 the parameter after
    /// the first step is −δ itself, so every bit of the update is compared.
    fn steps_match<const D: usize>(shape: [usize; D], epsilon: f32, from_zero: bool) {
        let device = Device::flex();
        device.seed(5);
        let (fused, burns) = (FusedAdam::new(epsilon), AdamConfig::new().with_epsilon(epsilon).build());
        let start: Tensor<D> = match from_zero {
            true => Tensor::zeros(shape, &device),
            false => Tensor::random(shape, Distribution::Uniform(-1.0, 1.0), &device),
        };
        let flex = |t: &Tensor<D>| FlexTensor::from_data(t.to_data());
        let mut kernel = (flex(&start), None::<(FlexTensor, FlexTensor)>);
        let (mut a, mut b) = (start.clone(), start);
        let (mut sa, mut sb) = (None, None);
        let lr = 3e-4;
        for step in 0..5 {
            let g = gradient(shape, step, &device);
            let scalars = fused.step_scalars(step + 1, lr);
            let (p, m, v) = match kernel.1.take() {
                None => Flex::adam_first_step(kernel.0, flex(&g), scalars),
                Some((m, v)) => Flex::adam_step(kernel.0, flex(&g), m, v, scalars),
            };
            (a, sa) = fused.step(lr, a, g.clone(), sa);
            (b, sb) = burns.step(lr, b, g, sb);
            let (ma, mb) = (&sa.as_ref().unwrap().momentum, &sb.as_ref().unwrap().momentum);
            let at = format!("{shape:?}, ε = {epsilon}, step {step}");
            assert_eq!(bits(&a), bits(&b), "{at}: parameters");
            assert_eq!(ma.time, mb.time);
            assert_eq!(bits(&ma.moment_1), bits(&mb.moment_1), "{at}: first moment");
            assert_eq!(bits(&ma.moment_2), bits(&mb.moment_2), "{at}: second moment");
            assert_eq!(flex_bits(&p), bits(&b), "{at}: the kernel's parameters");
            assert_eq!(flex_bits(&m), bits(&mb.moment_1), "{at}: the kernel's first moment");
            assert_eq!(flex_bits(&v), bits(&mb.moment_2), "{at}: the kernel's second moment");
            kernel = (p, Some((m, v)));
        }
    }

    #[test]
    fn every_step_is_burns_adam_to_the_bit() {
        // A bias, a weight of several parallel chunks, and the experts' rank-3 weights; PPO's ε
        // and one large enough to matter.
        for (epsilon, from_zero) in [(1e-8, false), (1e-8, true), (1e-2, true)] {
            steps_match([129], epsilon, from_zero);
            steps_match([300, 100], epsilon, from_zero);
            steps_match([3, 17, 5], epsilon, from_zero);
        }
    }

    #[test]
    fn its_optimizer_records_are_burns() {
        #[derive(burn::module::Module, Debug)]
        struct Net {
            layer: burn::nn::Linear,
        }
        let device = Device::flex().autodiff();
        device.seed(3);
        let net = Net {
            layer: burn::nn::LinearConfig::new(40, 30).init(&device),
        };
        let x: Tensor<2> = Tensor::random([8, 40], Distribution::Uniform(-1.0, 1.0), &device);
        let step = |optimizer: &mut ModuleOptimizer, net: Net| {
            let grads = burn::optim::GradientsParams::from_grads(
                net.layer.forward(x.clone()).powi_scalar(2).sum().backward(),
                &net,
            );
            optimizer.step(1e-3, net, grads)
        };
        let (mut fused, mut burns) = (adam(1e-8), AdamConfig::new().with_epsilon(1e-8).init());
        let (mut a, mut b) = (net.clone(), net);
        for _ in 0..3 {
            a = step(&mut fused, a);
            b = step(&mut burns, b);
        }
        // Each continues from the other's record as the other does from its own: step 4, not a
        // first step over again (which a record read as nothing would give).
        let mut fused_from_burns = adam(1e-8).from_bytes(burns.into_bytes().unwrap()).unwrap();
        let mut burns_from_fused = AdamConfig::new()
            .with_epsilon(1e-8)
            .init()
            .from_bytes(fused.into_bytes().unwrap())
            .unwrap();
        let weight = |net: &Net| bits(&net.layer.weight.val());
        assert_eq!(weight(&a), weight(&b));
        let (continued_fused, continued_burns) = (step(&mut fused, a.clone()), step(&mut burns, b.clone()));
        let (crossed_fused, crossed_burns) = (step(&mut fused_from_burns, a.clone()), step(&mut burns_from_fused, b));
        assert_eq!(weight(&crossed_fused), weight(&continued_burns));
        assert_eq!(weight(&crossed_burns), weight(&continued_fused));
        let restarted = step(&mut adam(1e-8), a);
        assert_ne!(weight(&restarted), weight(&continued_fused));
    }
}
