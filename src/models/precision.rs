//! Where the networks' matrix products are computed: in f32, or mixed precision as large-model
//! training does it — f32 master weights, optimizer state, element-wise work and losses, and
//! each linear layer's three products (forward X W, backward ∂Y Wᵀ and Xᵀ ∂Y) on bf16 operands
//! with f32 accumulation (`bf16_gemm`).
//!
//! On the Flex backend (and its autodiff wrapper) a linear layer's product is one backend op with
//! its own backward, in either precision: bf16 where the CPU has AVX-512-BF16 (everywhere else
//! `Precision::Bf16` computes what `Precision::F32` does), f32 on the kernel flex itself uses
//! (`f32_gemm`: the same sums, without flex's two serial passes over each output).

use burn::backend::autodiff::checkpoint::{base::Checkpointer, strategy::CheckpointStrategy};
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Autodiff, Backend, Dispatch, Flex, TensorMetadata};
use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::module::linear;
use burn::tensor::{DType, Shape};

use super::bf16_gemm::{self, Operand};
use super::f32_gemm;
use super::fused::contiguous_f32;

/// The narrowest product output that runs in bf16.
const MIN_BF16_COLUMNS: usize = 32;

/// The precision of the matrix products (`[train] precision`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// Everything in f32.
    #[default]
    F32,
    /// bf16 operands, f32 accumulation, for every linear layer's products.
    Bf16,
}

impl Precision {
    /// Whether this precision's products run as asked on this CPU (bf16 needs AVX-512-BF16).
    pub fn runs_here(&self) -> bool {
        match self {
            Precision::F32 => true,
            Precision::Bf16 => bf16_gemm::available(),
        }
    }

    /// Whether x W runs in bf16: asked for, on flex, in f32, and wide enough (N ≥ 32, one
    /// register tile) that the kernel's 32-column tiles are not mostly padding — the narrow heads
    /// (actions, values, skill logits) cost little and stay f32.
    fn bf16_for<const D: usize, const DW: usize>(&self, x: &Tensor<D>, w: &Tensor<DW>) -> bool {
        let (xd, wd) = (x.dims(), w.dims());
        // A per-group W needs x with as many groups (burn's broadcasting of one group stays f32).
        let groups_match = DW == 2 || xd[0] == wd[0];
        *self == Precision::Bf16
            && x.device() == Device::flex()
            && x.dtype() == DType::F32
            && w.dtype() == DType::F32
            && wd[DW - 1] >= MIN_BF16_COLUMNS
            && wd[DW - 2] > 0
            && groups_match
            && bf16_gemm::available()
    }

    /// Whether x W runs as modskill's f32 op: on flex, in f32.
    fn f32_op_for<const D: usize, const DW: usize>(x: &Tensor<D>, w: &Tensor<DW>) -> bool {
        x.device() == Device::flex() && x.dtype() == DType::F32 && w.dtype() == DType::F32
    }

    /// x W for x [.., M, K] and W [K, N].
    pub fn product<const D: usize>(&self, x: Tensor<D>, w: Tensor<2>) -> Tensor<D> {
        let op = |x: Tensor<D>, w: Tensor<2>, precision| {
            Tensor::from_dispatch(<Dispatch as ProductOps>::product(
                x.into_dispatch(),
                w.into_dispatch(),
                precision,
            ))
        };
        if self.bf16_for(&x, &w) {
            op(x, w, Precision::Bf16)
        } else if Self::f32_op_for(&x, &w) {
            op(x, w, Precision::F32)
        } else {
            linear(x, w, None)
        }
    }

    /// x_g W_g for every g: x [G, M, K], W [G, K, N] (the experts of one layer, side by side).
    pub fn batched_product(&self, x: Tensor<3>, w: Tensor<3>) -> Tensor<3> {
        if self.bf16_for(&x, &w) {
            Tensor::from_dispatch(<Dispatch as ProductOps>::product(
                x.into_dispatch(),
                w.into_dispatch(),
                Precision::Bf16,
            ))
        } else {
            x.matmul(w)
        }
    }

    /// The kernel of this precision's products.
    fn kernel(&self) -> fn(Operand, Operand) -> Vec<f32> {
        match self {
            Precision::F32 => f32_gemm::gemm,
            Precision::Bf16 => bf16_gemm::gemm,
        }
    }

    /// x W + b of one linear layer.
    pub fn linear<const D: usize>(&self, layer: &Linear, x: Tensor<D>) -> Tensor<D> {
        let y = self.product(x, layer.weight.val());
        match &layer.bias {
            Some(bias) => y + bias.val().unsqueeze::<D>(),
            None => y,
        }
    }
}

/// lhs · rhs in `precision` (bf16: bf16 operands and f32 accumulation): lhs [.., M, K] with rhs
/// [K, N] (shared by every leading index), or lhs [G, M, K] with rhs [G, K, N] (one per group).
#[backend_extension(Flex, Autodiff)]
pub trait ProductOps: Backend {
    fn product(lhs: FloatTensor<Self>, rhs: FloatTensor<Self>, precision: Precision) -> FloatTensor<Self>;
}

/// The gradients of `product` that are `wanted` (lhs, rhs): ∂lhs = ∂out · rhsᵀ and
/// ∂rhs = lhsᵀ · ∂out, both in the product's precision.
pub trait ProductBackward: Backend {
    fn product_backward(
        lhs: FloatTensor<Self>,
        rhs: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        wanted: (bool, bool),
        precision: Precision,
    ) -> (Option<FloatTensor<Self>>, Option<FloatTensor<Self>>);
}

/// The sizes of one `product`: groups G, rows M per group, K, N.
struct ProductShape {
    groups: usize,
    m: usize,
    k: usize,
    n: usize,
}

impl ProductShape {
    fn of(lhs: &Shape, rhs: &Shape) -> Self {
        let (r, l) = (rhs.as_slice(), lhs.as_slice());
        assert!(
            matches!(r.len(), 2 | 3) && l.len() >= 2 && l[l.len() - 1] == r[r.len() - 2],
            "bf16_matmul: lhs {l:?} and rhs {r:?} do not chain"
        );
        let (k, n) = (r[r.len() - 2], r[r.len() - 1]);
        let groups = if r.len() == 3 { r[0] } else { 1 };
        assert!(
            r.len() == 2 || (l.len() == 3 && l[0] == groups),
            "bf16_matmul: a per-group rhs {r:?} needs lhs [G, M, K], got {l:?}"
        );
        let m = lhs.num_elements() / (groups * k).max(1);
        Self { groups, m, k, n }
    }
}

fn f32_values(tensor: FlexTensor) -> (FlexTensor, Shape) {
    let shape = tensor.shape();
    (contiguous_f32(tensor), shape)
}

fn flex_tensor(values: Vec<f32>, shape: Shape) -> FlexTensor {
    FlexTensor::from_data(burn::tensor::TensorData::new(values, shape))
}

impl ProductOps for Flex {
    fn product(lhs: FlexTensor, rhs: FlexTensor, precision: Precision) -> FlexTensor {
        let ((lhs, lhs_shape), (rhs, rhs_shape)) = (f32_values(lhs), f32_values(rhs));
        let (s, gemm) = (ProductShape::of(&lhs_shape, &rhs_shape), precision.kernel());
        let (a, b) = (lhs.as_slice::<f32>().expect("f32"), rhs.as_slice::<f32>().expect("f32"));
        let out = by_group(s.groups, |g| {
            let x = Operand::new(&a[g * s.m * s.k..(g + 1) * s.m * s.k], s.m, s.k);
            let w = Operand::new(&b[g * s.k * s.n..(g + 1) * s.k * s.n], s.k, s.n);
            gemm(x, w)
        });
        let mut dims = lhs_shape.as_slice().to_vec();
        *dims.last_mut().expect("lhs has rows and columns") = s.n;
        flex_tensor(out, Shape::from(dims))
    }
}

impl ProductBackward for Flex {
    fn product_backward(
        lhs: FlexTensor,
        rhs: FlexTensor,
        grad: FlexTensor,
        (want_lhs, want_rhs): (bool, bool),
        precision: Precision,
    ) -> (Option<FlexTensor>, Option<FlexTensor>) {
        let ((lhs, lhs_shape), (rhs, rhs_shape)) = (f32_values(lhs), f32_values(rhs));
        let (s, gemm) = (ProductShape::of(&lhs_shape, &rhs_shape), precision.kernel());
        let (grad, _) = f32_values(grad);
        let (x, w, dy) = (
            lhs.as_slice::<f32>().expect("f32"),
            rhs.as_slice::<f32>().expect("f32"),
            grad.as_slice::<f32>().expect("f32"),
        );
        let x_of = |g: usize| &x[g * s.m * s.k..(g + 1) * s.m * s.k];
        let w_of = |g: usize| &w[g * s.k * s.n..(g + 1) * s.k * s.n];
        let dy_of = |g: usize| &dy[g * s.m * s.n..(g + 1) * s.m * s.n];
        // ∂X = ∂Y Wᵀ (M × N · N × K) and ∂W = Xᵀ ∂Y (K × M · M × N).
        let grad_lhs = want_lhs.then(|| {
            by_group(s.groups, |g| {
                gemm(
                    Operand::new(dy_of(g), s.m, s.n),
                    Operand::transpose_of(w_of(g), s.k, s.n),
                )
            })
        });
        let grad_rhs = want_rhs.then(|| {
            by_group(s.groups, |g| {
                gemm(
                    Operand::transpose_of(x_of(g), s.m, s.k),
                    Operand::new(dy_of(g), s.m, s.n),
                )
            })
        });
        (
            grad_lhs.map(|values| flex_tensor(values, lhs_shape)),
            grad_rhs.map(|values| flex_tensor(values, rhs_shape)),
        )
    }
}

/// The products of every group, one after the other; one group's is returned as it is, uncopied.
fn by_group(groups: usize, product: impl Fn(usize) -> Vec<f32>) -> Vec<f32> {
    match groups {
        1 => product(0),
        _ => (0..groups).map(product).collect::<Vec<_>>().concat(),
    }
}

#[derive(Debug)]
struct Product(Precision);

impl<B: Backend + ProductBackward> Backward<B, 2> for Product {
    /// The operands.
    type State = (B::FloatTensorPrimitive, B::FloatTensorPrimitive);

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [lhs_node, rhs_node] = ops.parents;
        let (lhs, rhs) = ops.state;
        let wanted = (lhs_node.is_some(), rhs_node.is_some());
        let grad = grads.consume::<B>(&ops.node);
        let (grad_lhs, grad_rhs) = B::product_backward(lhs, rhs, grad, wanted, self.0);
        if let (Some(node), Some(g)) = (lhs_node, grad_lhs) {
            grads.register::<B>(node.id, g);
        }
        if let (Some(node), Some(g)) = (rhs_node, grad_rhs) {
            grads.register::<B>(node.id, g);
        }
    }
}

impl<B: Backend + ProductOps + ProductBackward, C: CheckpointStrategy> ProductOps for Autodiff<B, C> {
    fn product(lhs: FloatTensor<Self>, rhs: FloatTensor<Self>, precision: Precision) -> FloatTensor<Self> {
        let ((lhs, lhs_node), (rhs, rhs_node)) = (lhs.into_parts(), rhs.into_parts());
        let out = B::product(lhs.clone(), rhs.clone(), precision);
        match Product(precision)
            .prepare::<C>([lhs_node, rhs_node])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => prep.finish((lhs, rhs), out),
            OpsKind::UnTracked(prep) => prep.finish(out),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::{ActorCriticConfig, PolicyArch};
    use burn::tensor::Distribution;

    fn values<const D: usize>(x: Tensor<D>) -> Vec<f32> {
        x.into_data().try_into_vec::<f32>().unwrap()
    }

    /// max |a − b| / max |b|.
    fn relative_error(a: &[f32], b: &[f32]) -> f64 {
        let scale = b.iter().map(|v| v.abs() as f64).fold(0.0, f64::max);
        let worst = a.iter().zip(b).map(|(x, y)| (x - y).abs() as f64).fold(0.0, f64::max);
        worst / scale
    }

    /// How an operand enters the product.
    #[derive(Clone, Copy, PartialEq)]
    enum Lhs {
        /// Tracked, contiguous.
        Tracked,
        /// Not tracked (the network's input): only ∂W is computed.
        Input,
        /// Tracked and stored transposed ([M, G, K] seen as [G, M, K], as the experts' input is).
        Strided,
    }

    /// Forward values and the gradients of the operands, in f32 and in bf16, through a loss that
    /// weighs every output differently. ∂x is empty for an untracked input.
    fn both_precisions(lhs: [usize; 3], rhs: &[usize], how: Lhs) -> [(Vec<f32>, Vec<f32>, Vec<f32>); 2] {
        let device = Device::flex().autodiff();
        device.seed(11);
        let [g, m, k] = lhs;
        let stored = Tensor::<3>::random([m, g, k], Distribution::Uniform(-1.0, 1.0), &device);
        let per_group = rhs.len() == 3;
        let w0: Tensor<3> = Tensor::random(
            [if per_group { g } else { 1 }, k, *rhs.last().unwrap()],
            Distribution::Uniform(-1.0, 1.0),
            &device,
        );
        let weights = Tensor::<3>::random([g, m, *rhs.last().unwrap()], Distribution::Default, &device);
        [Precision::F32, Precision::Bf16].map(|p| {
            // The strided case differentiates through the transposed view of a tracked leaf; the
            // others get a contiguous copy of the same values as their own leaf.
            let x_leaf = match how {
                Lhs::Strided => stored.clone().detach().require_grad(),
                _ => Tensor::<3>::from_data(stored.clone().swap_dims(0, 1).into_data(), &device),
            };
            let x_leaf = if how == Lhs::Tracked {
                x_leaf.require_grad()
            } else {
                x_leaf
            };
            let x = match how {
                Lhs::Strided => x_leaf.clone().swap_dims(0, 1),
                _ => x_leaf.clone(),
            };
            let w = w0.clone().detach().require_grad();
            let y = if per_group {
                p.batched_product(x.clone(), w.clone())
            } else {
                p.product(x.clone(), w.clone().squeeze_dim::<2>(0))
            };
            let grads = (y.clone() * weights.clone()).sum().backward();
            let gx = match how {
                Lhs::Input => vec![],
                Lhs::Strided => values(x_leaf.grad(&grads).expect("x has a gradient").swap_dims(0, 1)),
                Lhs::Tracked => values(x.grad(&grads).expect("x has a gradient")),
            };
            let gw = values(w.grad(&grads).expect("w has a gradient"));
            (values(y.inner()), gx, gw)
        })
    }

    #[test]
    fn bf16_products_and_gradients_agree_with_f32_within_bf16_precision() {
        if !bf16_gemm::available_or_skip() {
            return;
        }
        // A shared weight over a batch of rows (a linear layer), one weight per group (experts,
        // odd k), the network's untracked input, and the experts' strided input.
        let cases: [([usize; 3], &[usize], Lhs); 4] = [
            ([2, 300, 61], &[61, 96], Lhs::Tracked),
            ([6, 200, 63], &[6, 63, 40], Lhs::Tracked),
            ([1, 257, 45], &[45, 64], Lhs::Input),
            ([6, 130, 64], &[6, 64, 64], Lhs::Strided),
        ];
        for (lhs, rhs, how) in cases {
            let [(y32, gx32, gw32), (y16, gx16, gw16)] = both_precisions(lhs, rhs, how);
            assert_eq!(gx16.is_empty(), how == Lhs::Input);
            for (what, got, want) in [("y", &y16, &y32), ("∂x", &gx16, &gx32), ("∂w", &gw16, &gw32)] {
                if got.is_empty() {
                    continue;
                }
                let error = relative_error(got, want);
                // Operands rounded to 8 significant bits: 2⁻⁸ relative error each, far less on
                // sums of many terms of random sign. Zero error would mean bf16 was not used.
                assert!(
                    error < 2f64.powi(-8),
                    "{what} of {lhs:?} · {rhs:?}: relative error {error}"
                );
                assert!(
                    error > 1e-6,
                    "{what} of {lhs:?} · {rhs:?}: no bf16 rounding seen ({error})"
                );
            }
        }
    }

    #[test]
    fn the_f32_op_computes_burns_products_bit_for_bit() {
        let device = Device::flex().autodiff();
        device.seed(5);
        // Above and below flex's threading threshold, and a narrow head.
        for (m, k, n) in [(1024, 256, 256), (40, 30, 20), (1536, 128, 12)] {
            let x0 = Tensor::<2>::random([m, k], Distribution::Uniform(-1.0, 1.0), &device);
            let w0 = Tensor::<2>::random([k, n], Distribution::Uniform(-1.0, 1.0), &device);
            let weights = Tensor::<2>::random([m, n], Distribution::Default, &device);
            let run = |ours: bool| {
                let (x, w) = (x0.clone().detach().require_grad(), w0.clone().detach().require_grad());
                let y = if ours {
                    Precision::F32.product(x.clone(), w.clone())
                } else {
                    linear(x.clone(), w.clone(), None)
                };
                let grads = (y.clone() * weights.clone()).sum().backward();
                [
                    values(y.inner()),
                    values(x.grad(&grads).expect("x has a gradient")),
                    values(w.grad(&grads).expect("w has a gradient")),
                ]
            };
            assert_eq!(run(true), run(false), "[{m}, {k}] × [{k}, {n}]");
        }
    }

    #[test]
    fn narrow_heads_stay_f32() {
        let device = Device::flex();
        let x = Tensor::<2>::random([64, 128], Distribution::Default, &device);
        let w = Tensor::<2>::random([128, 12], Distribution::Default, &device);
        assert_eq!(
            values(Precision::Bf16.product(x.clone(), w.clone())),
            values(Precision::F32.product(x, w))
        );
    }

    #[test]
    fn an_omoe_policy_in_bf16_acts_like_its_f32_twin() {
        if !bf16_gemm::available_or_skip() {
            return;
        }
        let device = Device::flex();
        let config = ActorCriticConfig::new(45, 16, 12).with_arch(PolicyArch::Omoe);
        device.seed(5);
        let f32_policy = config.init(&device);
        let bf16_policy = config
            .clone()
            .with_precision(Precision::Bf16)
            .init(&device)
            .load_record(f32_policy.clone().into_record());
        let x = Tensor::<2>::random([256, 61], Distribution::Uniform(-1.0, 1.0), &device);
        let (a32, a16) = (
            values(f32_policy.action_mean(x.clone())),
            values(bf16_policy.action_mean(x.clone())),
        );
        let error = relative_error(&a16, &a32);
        assert!(
            error < 2f64.powi(-6) && error > 1e-6,
            "OMoE action means: relative error {error}"
        );
        let (v32, v16) = (values(f32_policy.value(x.clone())), values(bf16_policy.value(x)));
        let error = relative_error(&v16, &v32);
        assert!(error < 2f64.powi(-6) && error > 1e-6, "values: relative error {error}");
    }
}
