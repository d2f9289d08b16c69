//! The hidden nonlinearity applied with its layer's bias: σ(z + b) and σ(x W + b), one fused op on
//! flex (`fused.rs`), burn's composition elsewhere.

use burn::backend::Dispatch;
use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::DType;

use super::activation::Activation;
use super::fused::BiasActivationOps;
use super::precision::Precision;

impl Activation {
    /// σ(z + b), the bias broadcast over the rows of z: b is [C] for z [.., R, C], or [G, 1, C]
    /// for z [G, R, C]. One fused op on flex (`fused`), burn's composition elsewhere.
    pub fn biased<const D: usize, const DB: usize>(&self, z: Tensor<D>, bias: Tensor<DB>) -> Tensor<D> {
        let fused = z.device() == Device::flex() && z.dtype() == DType::F32 && bias.dtype() == DType::F32;
        if fused {
            let y = <Dispatch as BiasActivationOps>::bias_activation(z.into_dispatch(), bias.into_dispatch(), *self);
            Tensor::from_dispatch(y)
        } else {
            self.composed(z + bias.unsqueeze::<D>())
        }
    }

    /// σ(x W + b) of one linear layer, x W computed in `precision`.
    pub fn linear<const D: usize>(&self, layer: &Linear, x: Tensor<D>, precision: Precision) -> Tensor<D> {
        let z = precision.product(x, layer.weight.val());
        match &layer.bias {
            Some(bias) => self.biased(z, bias.val()),
            None => self.composed(z),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::LinearConfig;
    use burn::tensor::Distribution;

    const ALL: [Activation; 3] = [Activation::Elu, Activation::Relu, Activation::Tanh];

    fn max_abs_diff<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
        (a - b).abs().max().into_scalar::<f32>()
    }

    /// The fused layer's values and the gradients of x, W and b equal burn's composition
    /// σ(layer.forward(x)), with x tracked and constant, and in 3-D.
    #[test]
    fn fused_layer_equals_burns_composition() {
        let device = Device::flex().autodiff();
        for sigma in ALL {
            device.seed(3);
            let layer = LinearConfig::new(40, 70).init(&device);
            for x in [
                Tensor::<2>::random([33, 40], Distribution::Normal(0.0, 2.0), &device).require_grad(),
                Tensor::<2>::random([5000, 40], Distribution::Normal(0.0, 2.0), &device),
            ] {
                let w = Tensor::<2>::random([x.dims()[0], 70], Distribution::Normal(0.0, 1.0), &device);
                let ours = sigma.linear(&layer, x.clone(), Precision::F32);
                let theirs = sigma.composed(layer.forward(x.clone()));
                assert!(max_abs_diff(ours.clone(), theirs.clone()) < 1e-5, "{sigma:?} values");
                let g_ours = (ours * w.clone()).sum().backward();
                let g_theirs = (theirs * w).sum().backward();
                let weight = layer.weight.val();
                let bias = layer.bias.as_ref().unwrap().val();
                let dw = max_abs_diff(weight.grad(&g_ours).unwrap(), weight.grad(&g_theirs).unwrap());
                let db = max_abs_diff(bias.grad(&g_ours).unwrap(), bias.grad(&g_theirs).unwrap());
                assert!(dw < 1e-3 && db < 1e-3, "{sigma:?}: ∂W differs by {dw}, ∂b by {db}");
                if x.is_require_grad() {
                    let dx = max_abs_diff(x.grad(&g_ours).unwrap(), x.grad(&g_theirs).unwrap());
                    assert!(dx < 1e-4, "{sigma:?}: ∂x differs by {dx}");
                }
            }
            let x3 = Tensor::<3>::random([4, 9, 40], Distribution::Normal(0.0, 2.0), &device);
            let diff = max_abs_diff(
                sigma.linear(&layer, x3.clone(), Precision::F32),
                sigma.composed(layer.forward(x3)),
            );
            assert!(diff < 1e-5, "{sigma:?}: 3-D values differ by {diff}");
        }
    }

    /// One bias row per expert: z [E, B, C] with b [E, 1, C], as `moe::ExpertLayer` uses it.
    #[test]
    fn per_expert_bias_equals_burns_composition() {
        let device = Device::flex().autodiff();
        for sigma in ALL {
            device.seed(5);
            let z = Tensor::<3>::random([3, 50, 64], Distribution::Normal(0.0, 2.0), &device).require_grad();
            let b = Tensor::<3>::random([3, 1, 64], Distribution::Normal(0.0, 1.0), &device).require_grad();
            let w = Tensor::<3>::random([3, 50, 64], Distribution::Normal(0.0, 1.0), &device);
            let ours = sigma.biased(z.clone() * 1.0, b.clone());
            let theirs = sigma.composed(z.clone() + b.clone());
            assert!(max_abs_diff(ours.clone(), theirs.clone()) < 1e-5, "{sigma:?} values");
            let (g_ours, g_theirs) = ((ours * w.clone()).sum().backward(), (theirs * w).sum().backward());
            let dz = max_abs_diff(z.grad(&g_ours).unwrap(), z.grad(&g_theirs).unwrap());
            let db = max_abs_diff(b.grad(&g_ours).unwrap(), b.grad(&g_theirs).unwrap());
            assert!(dz < 1e-5 && db < 1e-4, "{sigma:?}: ∂z differs by {dz}, ∂b by {db}");
        }
    }

    #[test]
    fn plain_devices_and_other_backends_give_the_same_values() {
        #[cfg_attr(not(feature = "ndarray"), allow(unused_mut))]
        let mut devices = vec![Device::flex(), Device::flex().autodiff()];
        #[cfg(feature = "ndarray")]
        #[allow(deprecated)]
        devices.extend([Device::ndarray(), Device::ndarray().autodiff()]);
        for device in devices {
            for sigma in ALL {
                device.seed(4);
                let layer = LinearConfig::new(6, 5).init(&device);
                let x = Tensor::<2>::random([7, 6], Distribution::Normal(0.0, 2.0), &device);
                let diff = max_abs_diff(
                    sigma.linear(&layer, x.clone(), Precision::F32),
                    sigma.composed(layer.forward(x)),
                );
                assert!(diff < 1e-6, "{device:?} {sigma:?}: values differ by {diff}");
            }
        }
    }

    /// The op works in place on z only when nothing else holds z.
    #[test]
    fn a_shared_input_is_left_alone() {
        let device = Device::flex();
        let z = Tensor::<2>::from_floats([[-1.0, 2.0]], &device);
        let bias = Tensor::<1>::from_floats([0.5, -3.0], &device);
        let y = Activation::Elu
            .biased(z.clone(), bias)
            .into_data()
            .try_into_vec::<f32>()
            .unwrap();
        assert!((y[0] - ((-0.5f32).exp() - 1.0)).abs() < 1e-6 && (y[1] - ((-1f32).exp() - 1.0)).abs() < 1e-6);
        assert_eq!(z.into_data().try_into_vec::<f32>().unwrap(), vec![-1.0, 2.0]);
    }
}
