//! σ(z + b) as one burn backend op with its own backward, for the hidden layers h = σ(x W + b).
//!
//! burn's CPU backends add the bias as one element-wise tensor op and compose ELU from five more
//! (with `exp` a scalar loop): in an MLP training step these cost as much as the matrix products.
//! Here the product x W stays burn's `linear` op, and `bias_activation` is a backend extension
//! op:
//!
//! - forward, one parallel pass in place over z = x W: y = σ(z + b);
//! - backward, one pass: ∂z = ∂y ⊙ σ'(z + b), with σ' read from the saved output y
//!   (ELU: min(y, 0) + 1; ReLU: [y > 0]; tanh: 1 − y²); ∂b = Σ_rows ∂z.
//!
//! It runs on the Flex backend and its autodiff wrapper; `Activation::biased` gives every other
//! device burn's composition, which is also what the tests compare values and gradients with.

use burn::backend::autodiff::checkpoint::{base::Checkpointer, strategy::CheckpointStrategy};
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Autodiff, Backend, Flex, TensorMetadata};
use burn::tensor::{DType, Shape, TensorData};
use rayon::prelude::*;

use super::activation::Activation;

/// Elements per parallel task: large enough that rayon's overhead is noise.
const CHUNK: usize = 16_384;

/// σ(z + b) with the bias broadcast over the rows of z: z is [.., R, C] and b is [C], or b is
/// [G, 1, C] with one bias row per leading index of z (the experts of `moe::ExpertLayer`).
#[backend_extension(Flex, Autodiff)]
pub trait BiasActivationOps: Backend {
    fn bias_activation(z: FloatTensor<Self>, bias: FloatTensor<Self>, activation: Activation) -> FloatTensor<Self>;
}

/// ∂z = ∂y ⊙ σ'(z + b), σ' computed from the output y = σ(z + b).
pub trait ActivationBackward: Backend {
    fn activation_backward(
        y: FloatTensor<Self>,
        grad_y: FloatTensor<Self>,
        activation: Activation,
    ) -> FloatTensor<Self>;

    /// ∂z as `activation_backward`, and in the same pass ∂b: for a bias of `groups` rows (z's
    /// rows split evenly among them), the sum of ∂z over each group's rows: groups · C values, a
    /// group's after the one before.
    fn activation_and_bias_backward(
        y: FloatTensor<Self>,
        grad_y: FloatTensor<Self>,
        activation: Activation,
        groups: usize,
    ) -> (FloatTensor<Self>, FloatTensor<Self>);
}

/// eˣ for x ≤ 0, to about 1 ulp: x = n ln 2 + r with |r| ≤ ln 2 / 2, eʳ by its Taylor polynomial
/// to degree 7, 2ⁿ from the exponent bits. Branch-free and without float-to-int conversions
/// (those do not vectorize), so the loops over it run in full vector lanes.
#[inline(always)]
fn exp_nonpositive(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    // 1.5 · 2²³: t = x log₂e + ROUND rounds to an integer n = t − ROUND, whose value is also the
    // difference of the bit patterns of t and ROUND (one binade, unit spacing).
    const ROUND: f32 = 12_582_912.0;
    let x = x.max(-87.0);
    let t = x * LOG2E + ROUND;
    let n = t - ROUND;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    let two_to_n = f32::from_bits(t.to_bits().wrapping_sub(ROUND.to_bits()).wrapping_add(127) << 23);
    p * two_to_n
}

/// ELU (α = 1): x for x > 0, eˣ − 1 otherwise.
#[inline(always)]
fn elu(x: f32) -> f32 {
    let negative = exp_nonpositive(x.min(0.0)) - 1.0;
    if x > 0.0 {
        x
    } else {
        negative
    }
}

/// tanh x = sign(x) (1 − e^(−2|x|)) / (1 + e^(−2|x|)).
#[inline(always)]
fn tanh(x: f32) -> f32 {
    let e = exp_nonpositive(-2.0 * x.abs());
    ((1.0 - e) / (1.0 + e)).copysign(x)
}

#[inline(always)]
fn relu(x: f32) -> f32 {
    x.max(0.0)
}

/// ELU's σ' from its output y: min(y, 0) + 1.
#[inline(always)]
fn elu_prime(y: f32) -> f32 {
    y.min(0.0) + 1.0
}

/// ReLU's σ' from its output y: [y > 0].
#[inline(always)]
fn relu_prime(y: f32) -> f32 {
    if y > 0.0 {
        1.0
    } else {
        0.0
    }
}

/// tanh's σ' from its output y: 1 − y².
#[inline(always)]
fn tanh_prime(y: f32) -> f32 {
    1.0 - y * y
}

/// rows ← σ(rows + b), for each row of `rows`.
#[inline(always)]
fn bias_activation_rows(rows: &mut [f32], bias: &[f32], sigma: impl Fn(f32) -> f32) {
    for row in rows.chunks_exact_mut(bias.len()) {
        for (v, &b) in row.iter_mut().zip(bias) {
            *v = sigma(*v + b);
        }
    }
}

/// ∂y ← ∂y ⊙ σ'(y), σ' as a function of the output.
#[inline(always)]
fn backward_values(grad: &mut [f32], y: &[f32], derivative: impl Fn(f32) -> f32) {
    for (g, &y) in grad.iter_mut().zip(y) {
        *g *= derivative(y);
    }
}

/// ∂y ← ∂y ⊙ σ'(y) row by row, each row then added to `sums` (one per column): from the first
/// row on, the order of burn's sum over the rows.
#[inline(always)]
fn backward_and_sum_rows(grad: &mut [f32], y: &[f32], sums: &mut [f32], derivative: impl Fn(f32) -> f32) {
    for (grad, y) in grad.chunks_exact_mut(sums.len()).zip(y.chunks_exact(sums.len())) {
        for ((g, &y), sum) in grad.iter_mut().zip(y).zip(sums.iter_mut()) {
            *g *= derivative(y);
            *sum += *g;
        }
    }
}

/// `kernel(a, b)`, compiled for AVX-512 or AVX2 + FMA when the CPU has them (the default
/// x86-64 target vectorizes for SSE2 only: 4 lanes instead of 16 or 8).
#[inline(always)]
pub(crate) fn with_simd<A, B>(kernel: impl Fn(A, B), a: A, b: B) {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx512f")]
        fn avx512<A, B>(kernel: impl Fn(A, B), a: A, b: B) {
            kernel(a, b)
        }
        #[target_feature(enable = "avx2,fma")]
        fn avx2<A, B>(kernel: impl Fn(A, B), a: A, b: B) {
            kernel(a, b)
        }
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU was just found to have the feature.
            return unsafe { avx512(kernel, a, b) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: as above.
            return unsafe { avx2(kernel, a, b) };
        }
    }
    kernel(a, b)
}

/// The tensor's f32 values in a buffer that this tensor alone owns, copied if shared or strided.
pub(crate) fn owned_f32(mut tensor: FlexTensor) -> FlexTensor {
    assert_eq!(
        tensor.dtype(),
        DType::F32,
        "the fused ops take f32 (their callers check)"
    );
    let n = tensor.shape().num_elements();
    let whole = tensor.layout().contiguous_offsets() == Some((0, n));
    if whole && tensor.try_storage_mut::<f32>().is_some_and(|s| s.len() == n) {
        tensor
    } else {
        FlexTensor::from_data(tensor.into_data())
    }
}

/// The values of a tensor as one contiguous f32 slice (a copy only when strided).
pub(crate) fn contiguous_f32(tensor: FlexTensor) -> FlexTensor {
    if tensor.as_slice::<f32>().is_some() {
        tensor
    } else {
        tensor.to_contiguous()
    }
}

impl BiasActivationOps for Flex {
    fn bias_activation(z: FlexTensor, bias: FlexTensor, activation: Activation) -> FlexTensor {
        let cols = *z.shape().last().expect("z has a last dimension");
        let bias = contiguous_f32(bias);
        let bias = bias.as_slice::<f32>().expect("f32");
        let mut z = owned_f32(z);
        let values = z.try_storage_mut::<f32>().expect("owned");
        let groups = bias.len() / cols;
        assert!(
            groups > 0 && bias.len().is_multiple_of(cols) && values.len().is_multiple_of(groups * cols),
            "bias_activation: a bias of {} values does not broadcast over z's rows of {cols}",
            bias.len()
        );
        let rows_per_task = (CHUNK / cols).max(1);
        let group_len = values.len() / groups;
        for (group, bias) in values.chunks_exact_mut(group_len).zip(bias.chunks_exact(cols)) {
            group
                .par_chunks_mut(rows_per_task * cols)
                .for_each(|rows| match activation {
                    Activation::Elu => with_simd(|r, b| bias_activation_rows(r, b, elu), rows, bias),
                    Activation::Relu => with_simd(|r, b| bias_activation_rows(r, b, relu), rows, bias),
                    Activation::Tanh => with_simd(|r, b| bias_activation_rows(r, b, tanh), rows, bias),
                });
        }
        z
    }
}

impl ActivationBackward for Flex {
    fn activation_backward(y: FlexTensor, grad_y: FlexTensor, activation: Activation) -> FlexTensor {
        let y = contiguous_f32(y);
        let y = y.as_slice::<f32>().expect("y is f32");
        let mut grad = owned_f32(grad_y);
        let values = grad.try_storage_mut::<f32>().expect("owned");
        assert_eq!(values.len(), y.len(), "activation backward: ∂y and y have one shape");
        values
            .par_chunks_mut(CHUNK)
            .zip(y.par_chunks(CHUNK))
            .for_each(|(g, y)| match activation {
                Activation::Elu => with_simd(|g, y| backward_values(g, y, elu_prime), g, y),
                Activation::Relu => with_simd(|g, y| backward_values(g, y, relu_prime), g, y),
                Activation::Tanh => with_simd(|g, y| backward_values(g, y, tanh_prime), g, y),
            });
        grad
    }

    fn activation_and_bias_backward(
        y: FlexTensor,
        grad_y: FlexTensor,
        activation: Activation,
        groups: usize,
    ) -> (FlexTensor, FlexTensor) {
        let cols = *grad_y.shape().last().expect("∂y has a last dimension");
        let y = contiguous_f32(y);
        let y = y.as_slice::<f32>().expect("y is f32");
        let mut grad = owned_f32(grad_y);
        let values = grad.try_storage_mut::<f32>().expect("owned");
        assert!(
            values.len() == y.len() && groups > 0 && values.len().is_multiple_of(groups * cols),
            "activation and bias backward: ∂y ({}) and y ({}) in {groups} groups of rows of {cols}",
            values.len(),
            y.len()
        );
        let group_len = values.len() / groups;
        let mut grad_bias = vec![0.0f32; groups * cols];
        // One task per group, through its rows in order. The pass is bound by memory: split into
        // halves of the columns on two threads it ran slower, at 1 536 rows and at 24 576.
        // (A chunk of at least one value: an empty batch has no rows to sum, and ∂b stays 0.)
        values
            .par_chunks_exact_mut(group_len.max(1))
            .zip(grad_bias.par_chunks_exact_mut(cols.max(1)))
            .zip(y.par_chunks_exact(group_len.max(1)))
            .for_each(|((grad, sums), y)| match activation {
                Activation::Elu => with_simd(|(g, s), y| backward_and_sum_rows(g, y, s, elu_prime), (grad, sums), y),
                Activation::Relu => with_simd(|(g, s), y| backward_and_sum_rows(g, y, s, relu_prime), (grad, sums), y),
                Activation::Tanh => with_simd(|(g, s), y| backward_and_sum_rows(g, y, s, tanh_prime), (grad, sums), y),
            });
        let grad_bias = FlexTensor::from_data(TensorData::new(grad_bias, [groups * cols]));
        (grad, grad_bias)
    }
}

#[derive(Debug)]
struct BiasActivation;

impl<B: Backend + ActivationBackward> Backward<B, 2> for BiasActivation {
    /// The output y, the bias's shape, σ.
    type State = (B::FloatTensorPrimitive, Shape, Activation);

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [z_node, bias_node] = ops.parents;
        let (y, bias_shape, activation) = ops.state;
        let grad_y = grads.consume::<B>(&ops.node);
        let grad_z = match bias_node {
            Some(node) => {
                // ∂b = Σ over the rows that each bias row was added to.
                let groups = bias_shape.num_elements() / *grad_y.shape().last().expect("∂y has columns");
                let (grad_z, grad_bias) = B::activation_and_bias_backward(y, grad_y, activation, groups);
                grads.register::<B>(node.id, B::float_reshape(grad_bias, bias_shape));
                grad_z
            }
            None => B::activation_backward(y, grad_y, activation),
        };
        if let Some(node) = z_node {
            grads.register::<B>(node.id, grad_z);
        }
    }
}

impl<B: Backend + BiasActivationOps + ActivationBackward, C: CheckpointStrategy> BiasActivationOps for Autodiff<B, C> {
    fn bias_activation(z: FloatTensor<Self>, bias: FloatTensor<Self>, activation: Activation) -> FloatTensor<Self> {
        // Taking z apart leaves its buffer to this op alone, so the forward runs in place.
        let ((z, z_node), (bias, bias_node)) = (z.into_parts(), bias.into_parts());
        let bias_shape = bias.shape();
        let y = B::bias_activation(z, bias, activation);
        match BiasActivation
            .prepare::<C>([z_node, bias_node])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => prep.finish((y.clone(), bias_shape, activation), y),
            OpsKind::UnTracked(prep) => prep.finish(y),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∂z and ∂b from the one pass equal, to the bit, `activation_backward` followed by burn's sum
    /// over each group's rows: a hidden layer of PPO's blocks, a width that is no multiple of 16
    /// (the vector loops' remainders), one bias row per expert (a group of rows each), one bias
    /// row over a 3-D z's rows, a tiny layer, an empty batch.
    #[test]
    fn the_bias_gradient_from_the_backward_pass_is_burns_sum_to_the_bit() {
        use burn::backend::ops::FloatTensorOps;
        use burn::prelude::{Device, Tensor};
        use burn::tensor::Distribution;
        let device = Device::flex();
        device.seed(11);
        let flex = |dims: &[usize], std: f64| {
            let x = Tensor::<3>::random([dims[0], dims[1], dims[2]], Distribution::Normal(0.0, std), &device);
            FlexTensor::from_data(x.into_data())
        };
        let values = |t: FlexTensor| t.into_data().try_into_vec::<f32>().unwrap();
        for sigma in [Activation::Elu, Activation::Relu, Activation::Tanh] {
            for (dims, groups) in [
                ([1, 2048, 256], 1),
                ([1, 1500, 70], 1),
                ([3, 700, 64], 3),
                ([4, 300, 48], 1),
                ([1, 9, 5], 1),
                ([1, 0, 16], 1),
            ] {
                let (y, grad_y) = (flex(&dims, 1.0), flex(&dims, 0.1));
                let (grad_z, grad_b) = Flex::activation_and_bias_backward(y.clone(), grad_y.clone(), sigma, groups);
                let want_z = Flex::activation_backward(y, grad_y, sigma);
                let rows_per_group = dims[0] * dims[1] / groups;
                let grouped = Flex::float_reshape(want_z.clone(), Shape::new([groups, rows_per_group, dims[2]]));
                let want_b = Flex::float_sum_dim(grouped, 1);
                assert_eq!(values(grad_z), values(want_z), "{sigma:?} {dims:?}: ∂z");
                assert_eq!(values(grad_b), values(want_b), "{sigma:?} {dims:?}: ∂b");
            }
        }
    }

    #[test]
    fn exp_is_accurate_over_the_negative_range() {
        let mut worst: f64 = 0.0;
        for i in 0..=200_000 {
            let x = -87.0 * i as f32 / 200_000.0;
            let (got, want) = (exp_nonpositive(x) as f64, (x as f64).exp());
            worst = worst.max(((got - want) / want).abs());
        }
        assert!(worst < 5e-7, "worst relative error {worst}");
    }

    #[test]
    fn tanh_is_accurate() {
        let worst = (-20_000..=20_000)
            .map(|i| i as f32 / 1000.0)
            .map(|x| (tanh(x) as f64 - (x as f64).tanh()).abs())
            .fold(0.0, f64::max);
        assert!(worst < 2e-7, "worst absolute error {worst}");
    }
}
