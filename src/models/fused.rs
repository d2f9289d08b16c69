//! The hidden layer h = ELU(x W + b) with the bias and the activation as one backend op.
//!
//! burn's CPU backends compose ELU from five element-wise tensor ops (and `exp` is a scalar loop),
//! and add the bias as a sixth: in an MLP training step these cost as much as the matrix
//! products. Here the product x W stays burn's `linear` op, and `bias_elu` is a burn backend
//! extension op with its own backward:
//!
//! - forward, one parallel pass in place over z = x W: y = ELU(z + b);
//! - backward, one pass: ∂z = ∂y ⊙ ELU'(z + b), where ELU'(z + b) = min(y, 0) + 1 is read
//!   from the saved output y; ∂b = Σ_rows ∂z.
//!
//! The op runs on the Flex backend (and its autodiff wrapper). Every other device takes burn's
//! composition, which is also the reference the tests compare values and gradients with.

use burn::backend::autodiff::checkpoint::{base::Checkpointer, strategy::CheckpointStrategy};
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Autodiff, Backend, Dispatch, Flex, TensorMetadata};
use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::module::linear;
use burn::tensor::{activation, DType, Shape};
use rayon::prelude::*;

/// Elements per parallel task: large enough that rayon's overhead is noise.
const CHUNK: usize = 16_384;

/// ELU(z + b) with the bias broadcast over the rows of z: z is [.., R, C] and b is [C], or b is
/// [G.., 1, C] with one bias row per leading index of z (the experts of `moe::ExpertLayer`).
pub fn bias_elu<const D: usize, const DB: usize>(z: Tensor<D>, bias: Tensor<DB>) -> Tensor<D> {
    if z.device() == Device::flex() && z.dtype() == DType::F32 && bias.dtype() == DType::F32 {
        Tensor::from_dispatch(<Dispatch as BiasEluOps>::bias_elu(z.into_dispatch(), bias.into_dispatch()))
    } else {
        activation::elu(z + bias.unsqueeze::<D>(), 1.0)
    }
}

/// ELU(x W + b) of one `Linear` layer.
pub fn linear_elu<const D: usize>(layer: &Linear, x: Tensor<D>) -> Tensor<D> {
    match &layer.bias {
        Some(bias) => bias_elu(linear(x, layer.weight.val(), None), bias.val()),
        None => activation::elu(layer.forward(x), 1.0),
    }
}

/// ELU(z + b), b broadcast over the rows of z as in [`bias_elu`].
#[backend_extension(Flex, Autodiff)]
pub trait BiasEluOps: Backend {
    fn bias_elu(z: FloatTensor<Self>, bias: FloatTensor<Self>) -> FloatTensor<Self>;
}

/// ∂z = ∂y ⊙ (min(y, 0) + 1): ELU's derivative from its output y.
pub trait EluBackward: Backend {
    fn elu_backward(y: FloatTensor<Self>, grad_y: FloatTensor<Self>) -> FloatTensor<Self>;
}

/// eˣ for x ≤ 0, to about 1 ulp: x = n ln 2 + r with |r| ≤ ln 2 / 2, eʳ by its Taylor polynomial
/// to degree 7, 2ⁿ from the exponent bits. Branch-free and without float-to-int conversions
/// (those do not vectorize), so the loops over it run 8 lanes wide.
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

#[inline(always)]
fn elu(x: f32) -> f32 {
    let negative = exp_nonpositive(x.min(0.0)) - 1.0;
    if x > 0.0 {
        x
    } else {
        negative
    }
}

/// rows ← ELU(rows + b), for each row of `rows`.
#[inline(always)]
fn bias_elu_rows(rows: &mut [f32], bias: &[f32]) {
    for row in rows.chunks_exact_mut(bias.len()) {
        for (v, &b) in row.iter_mut().zip(bias) {
            *v = elu(*v + b);
        }
    }
}

/// ∂y ← ∂y ⊙ (min(y, 0) + 1).
#[inline(always)]
fn elu_backward_values(grad: &mut [f32], y: &[f32]) {
    for (g, &y) in grad.iter_mut().zip(y) {
        *g *= y.min(0.0) + 1.0;
    }
}

/// `kernel(a, b)`, compiled for AVX2 + FMA when the CPU has them (the default x86-64 target
/// vectorizes for SSE2 only: 4 lanes instead of 8).
#[inline(always)]
fn with_avx2<A, B>(kernel: impl Fn(A, B), a: A, b: B) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        #[target_feature(enable = "avx2,fma")]
        fn avx2<A, B>(kernel: impl Fn(A, B), a: A, b: B) {
            kernel(a, b)
        }
        // SAFETY: the CPU was just found to have both features.
        return unsafe { avx2(kernel, a, b) };
    }
    kernel(a, b)
}

/// The tensor's f32 values in a buffer that this tensor alone owns, copied if shared or strided.
fn owned_f32(mut tensor: FlexTensor) -> FlexTensor {
    assert_eq!(tensor.dtype(), DType::F32, "the fused ELU takes f32 (bias_elu checks)");
    let n = tensor.shape().num_elements();
    let whole = tensor.layout().contiguous_offsets() == Some((0, n));
    if whole && tensor.try_storage_mut::<f32>().is_some_and(|s| s.len() == n) {
        tensor
    } else {
        FlexTensor::from_data(tensor.into_data())
    }
}

/// The values of a tensor as one contiguous f32 slice (a copy only when strided).
fn contiguous_f32(tensor: FlexTensor) -> FlexTensor {
    if tensor.as_slice::<f32>().is_some() {
        tensor
    } else {
        tensor.to_contiguous()
    }
}

impl BiasEluOps for Flex {
    fn bias_elu(z: FlexTensor, bias: FlexTensor) -> FlexTensor {
        let cols = *z.shape().last().expect("z has a last dimension");
        let bias = contiguous_f32(bias);
        let bias = bias.as_slice::<f32>().expect("f32");
        let mut z = owned_f32(z);
        let values = z.try_storage_mut::<f32>().expect("owned");
        let groups = bias.len() / cols;
        assert!(
            groups > 0 && bias.len().is_multiple_of(cols) && values.len().is_multiple_of(groups * cols),
            "bias_elu: a bias of {} values does not broadcast over z's rows of {cols}",
            bias.len()
        );
        let rows_per_task = (CHUNK / cols).max(1);
        let group_len = values.len() / groups;
        for (group, bias) in values.chunks_exact_mut(group_len).zip(bias.chunks_exact(cols)) {
            group
                .par_chunks_mut(rows_per_task * cols)
                .for_each(|rows| with_avx2(bias_elu_rows, rows, bias));
        }
        z
    }
}

impl EluBackward for Flex {
    fn elu_backward(y: FlexTensor, grad_y: FlexTensor) -> FlexTensor {
        let y = contiguous_f32(y);
        let y = y.as_slice::<f32>().expect("y is f32");
        let mut grad = owned_f32(grad_y);
        let values = grad.try_storage_mut::<f32>().expect("owned");
        assert_eq!(values.len(), y.len(), "ELU backward: ∂y and y have one shape");
        values
            .par_chunks_mut(CHUNK)
            .zip(y.par_chunks(CHUNK))
            .for_each(|(g, y)| with_avx2(elu_backward_values, g, y));
        grad
    }
}

#[derive(Debug)]
struct BiasElu;

impl<B: Backend + EluBackward> Backward<B, 2> for BiasElu {
    /// The output y and the bias's shape.
    type State = (B::FloatTensorPrimitive, Shape);

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [z_node, bias_node] = ops.parents;
        let (y, bias_shape) = ops.state;
        let grad_z = B::elu_backward(y, grads.consume::<B>(&ops.node));
        if let Some(node) = bias_node {
            // ∂b = Σ over the rows that each bias row was added to.
            let (cols, bias_len) = (*grad_z.shape().last().unwrap(), bias_shape.num_elements());
            let groups = bias_len / cols;
            let rows = grad_z.shape().num_elements() / bias_len;
            let grouped = B::float_reshape(grad_z.clone(), Shape::new([groups, rows, cols]));
            grads.register::<B>(node.id, B::float_reshape(B::float_sum_dim(grouped, 1), bias_shape));
        }
        if let Some(node) = z_node {
            grads.register::<B>(node.id, grad_z);
        }
    }
}

impl<B: Backend + BiasEluOps + EluBackward, C: CheckpointStrategy> BiasEluOps for Autodiff<B, C> {
    fn bias_elu(z: FloatTensor<Self>, bias: FloatTensor<Self>) -> FloatTensor<Self> {
        // Taking z apart leaves its buffer to this op alone, so the forward runs in place.
        let ((z, z_node), (bias, bias_node)) = (z.into_parts(), bias.into_parts());
        let bias_shape = bias.shape();
        let y = B::bias_elu(z, bias);
        match BiasElu
            .prepare::<C>([z_node, bias_node])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => prep.finish((y.clone(), bias_shape), y),
            OpsKind::UnTracked(prep) => prep.finish(y),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::LinearConfig;
    use burn::tensor::Distribution;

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

    fn max_abs_diff<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
        (a - b).abs().max().into_scalar::<f32>()
    }

    /// Values and the gradients of x, W and b equal burn's `elu(layer.forward(x))`, in 2-D and
    /// 3-D, with the input both tracked and constant.
    #[test]
    fn values_and_gradients_equal_burns_composition() {
        let device = Device::flex().autodiff();
        device.seed(3);
        let layer = LinearConfig::new(40, 70).init(&device);
        for x in [
            Tensor::<2>::random([33, 40], Distribution::Normal(0.0, 2.0), &device).require_grad(),
            Tensor::<2>::random([5000, 40], Distribution::Normal(0.0, 2.0), &device),
        ] {
            let w = Tensor::<2>::random([x.dims()[0], 70], Distribution::Normal(0.0, 1.0), &device);
            let ours = linear_elu(&layer, x.clone());
            let theirs = activation::elu(layer.forward(x.clone()), 1.0);
            assert!(max_abs_diff(ours.clone(), theirs.clone()) < 1e-5);
            let g_ours = (ours * w.clone()).sum().backward();
            let g_theirs = (theirs * w).sum().backward();
            let weight = layer.weight.val();
            let bias = layer.bias.as_ref().unwrap().val();
            assert!(max_abs_diff(weight.grad(&g_ours).unwrap(), weight.grad(&g_theirs).unwrap()) < 1e-3);
            assert!(max_abs_diff(bias.grad(&g_ours).unwrap(), bias.grad(&g_theirs).unwrap()) < 1e-3);
            if x.is_require_grad() {
                assert!(max_abs_diff(x.grad(&g_ours).unwrap(), x.grad(&g_theirs).unwrap()) < 1e-4);
            }
        }
        let x3 = Tensor::<3>::random([4, 9, 40], Distribution::Normal(0.0, 2.0), &device);
        let diff = max_abs_diff(linear_elu(&layer, x3.clone()), activation::elu(layer.forward(x3), 1.0));
        assert!(diff < 1e-5, "3-D values differ by {diff}");
    }

    /// One bias row per expert: z [E, B, C] with b [E, 1, C], as `moe::ExpertLayer` uses it.
    #[test]
    fn per_group_bias_values_and_gradients_equal_burns_composition() {
        let device = Device::flex().autodiff();
        device.seed(5);
        let z = Tensor::<3>::random([3, 50, 64], Distribution::Normal(0.0, 2.0), &device).require_grad();
        let b = Tensor::<3>::random([3, 1, 64], Distribution::Normal(0.0, 1.0), &device).require_grad();
        let w = Tensor::<3>::random([3, 50, 64], Distribution::Normal(0.0, 1.0), &device);
        let ours = bias_elu(z.clone() * 1.0, b.clone());
        let theirs = activation::elu(z.clone() + b.clone(), 1.0);
        assert!(max_abs_diff(ours.clone(), theirs.clone()) < 1e-5);
        let (g_ours, g_theirs) = ((ours * w.clone()).sum().backward(), (theirs * w).sum().backward());
        assert!(max_abs_diff(z.grad(&g_ours).unwrap(), z.grad(&g_theirs).unwrap()) < 1e-5);
        assert!(max_abs_diff(b.grad(&g_ours).unwrap(), b.grad(&g_theirs).unwrap()) < 1e-4);
    }

    #[test]
    fn plain_devices_and_other_backends_give_the_same_values() {
        #[allow(deprecated)]
        let devices = [Device::flex(), Device::ndarray(), Device::ndarray().autodiff()];
        for device in devices {
            device.seed(4);
            let layer = LinearConfig::new(6, 5).init(&device);
            let x = Tensor::<2>::random([7, 6], Distribution::Normal(0.0, 2.0), &device);
            let diff = max_abs_diff(linear_elu(&layer, x.clone()), activation::elu(layer.forward(x), 1.0));
            assert!(diff < 1e-6, "{device:?}: values differ by {diff}");
        }
    }

    /// The input tensor of the op must not be overwritten when something else still holds it.
    #[test]
    fn a_shared_input_is_left_alone() {
        let device = Device::flex();
        let z = Tensor::<2>::from_floats([[-1.0, 2.0]], &device);
        let bias = Tensor::<1>::from_floats([0.5, -3.0], &device);
        let y = Tensor::<2>::from_dispatch(<Dispatch as BiasEluOps>::bias_elu(
            z.clone().into_dispatch(),
            bias.into_dispatch(),
        ));
        let y = y.into_data().try_into_vec::<f32>().unwrap();
        assert!((y[0] - ((-0.5f32).exp() - 1.0)).abs() < 1e-6 && (y[1] - ((-1f32).exp() - 1.0)).abs() < 1e-6);
        assert_eq!(z.into_data().try_into_vec::<f32>().unwrap(), vec![-1.0, 2.0]);
    }
}
