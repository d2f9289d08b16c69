//! ELU (α = 1) as one fused pass with its own derivative.
//!
//! burn composes ELU from five element-wise tensor ops, and on the CPU backends `exp` is a
//! scalar loop: the activation costs about as much as the matrix products of an MLP step. Here
//! y = ELU(x) and y' = ELU'(x) are computed together in one parallel pass over x, and put into
//! the graph as y + (x − stop_grad(x)) ⊙ y': the value is y and the gradient is y' ⊙ upstream,
//! exactly ELU's. Values and gradients are tested against burn's `activation::elu`.

use burn::prelude::*;
use rayon::prelude::*;

const CHUNK: usize = 16_384;

/// eˣ for x ≤ 0, to about 1 ulp: x = n ln 2 + r with |r| ≤ ln 2 / 2, eʳ by its Taylor polynomial
/// to degree 7, 2ⁿ from the exponent bits. Branch-free, so the loop vectorizes.
#[inline(always)]
fn exp_nonpositive(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    const ROUND: f32 = 12_582_912.0; // 1.5 · 2²³: adding and subtracting it rounds to an integer
    let x = x.max(-87.0);
    let n = (x * LOG2E + ROUND) - ROUND;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    p * f32::from_bits(((n as i32 + 127) as u32) << 23)
}

/// ELU and its derivative of every value: y = x, y' = 1 for x > 0; y = eˣ − 1, y' = eˣ otherwise.
fn elu_with_derivative(x: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let mut y = vec![0.0f32; x.len()];
    let mut dy = vec![0.0f32; x.len()];
    x.par_chunks(CHUNK)
        .zip(y.par_chunks_mut(CHUNK))
        .zip(dy.par_chunks_mut(CHUNK))
        .for_each(|((x, y), dy)| {
            for ((&x, y), dy) in x.iter().zip(y.iter_mut()).zip(dy.iter_mut()) {
                let e = exp_nonpositive(x.min(0.0));
                let positive = x > 0.0;
                *y = if positive { x } else { e - 1.0 };
                *dy = if positive { 1.0 } else { e };
            }
        });
    (y, dy)
}

/// ELU(x) = x for x > 0, eˣ − 1 otherwise, differentiable through autodiff.
///
/// On ndarray, reading a tensor out and back costs more than burn's own composition saves
/// (`modskill bench`, "ELU fwd+bwd"), so there it is burn's `activation::elu`.
pub fn elu<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    #[allow(deprecated)]
    if x.device() == Device::ndarray() {
        return burn::tensor::activation::elu(x, 1.0);
    }
    let (device, shape) = (x.device(), x.shape());
    let values = x
        .clone()
        .into_data()
        .try_into_vec_as::<f32>()
        .expect("float tensors convert to f32");
    let (y, dy) = elu_with_derivative(&values);
    let y = Tensor::<D>::from_data(TensorData::new(y, shape.clone()), &device);
    if !x.is_tracked() {
        return y;
    }
    let dy = Tensor::<D>::from_data(TensorData::new(dy, shape), &device);
    y + (x.clone() - x.detach()) * dy
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::activation;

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
    fn values_and_gradients_equal_burns_elu() {
        for device in [Device::flex().autodiff(), {
            #[allow(deprecated)]
            Device::ndarray().autodiff()
        }] {
            device.seed(1);
            let x =
                Tensor::<2>::random([64, 300], burn::tensor::Distribution::Normal(0.0, 3.0), &device).require_grad();
            let w = Tensor::<2>::random([64, 300], burn::tensor::Distribution::Normal(0.0, 1.0), &device);
            let (ours, theirs) = (elu(x.clone()), activation::elu(x.clone(), 1.0));
            let diff = (ours.clone() - theirs.clone()).abs().max().into_scalar::<f32>();
            assert!(diff < 1e-6, "values differ by {diff}");
            let g_ours = x.grad(&(ours * w.clone()).sum().backward()).unwrap();
            let g_theirs = x.grad(&(theirs * w).sum().backward()).unwrap();
            let diff = (g_ours - g_theirs).abs().max().into_scalar::<f32>();
            assert!(diff < 1e-5, "gradients differ by {diff}");
        }
        // Without autodiff, the plain values.
        let plain = Device::flex();
        let x = Tensor::<1>::from_floats([-2.0, 0.0, 3.0], &plain);
        let y = elu(x).into_data().try_into_vec::<f32>().unwrap();
        assert!((y[0] - ((-2f32).exp() - 1.0)).abs() < 1e-6 && y[1] == 0.0 && y[2] == 3.0);
    }

    #[test]
    fn second_order_use_is_not_needed_but_repeated_use_is_fine() {
        let device = Device::flex().autodiff();
        let x = Tensor::<1>::from_floats([-1.0, 0.5], &device).require_grad();
        let y = elu(elu(x.clone()));
        let g = x
            .grad(&y.sum().backward())
            .unwrap()
            .into_data()
            .try_into_vec::<f32>()
            .unwrap();
        // d/dx ELU(ELU(x)) = ELU'(ELU(x)) · ELU'(x).
        let e = (-1f32).exp();
        let expected0 = (e - 1.0).exp() * e;
        assert!((g[0] - expected0).abs() < 1e-5 && (g[1] - 1.0).abs() < 1e-6, "{g:?}");
    }
}
