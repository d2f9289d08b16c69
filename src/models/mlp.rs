//! The multilayer perceptron: policy, value and every discriminator in the paper use
//! hidden sizes [256, 256, 128] (Section V-A).

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation;

/// The hidden-layer nonlinearity.
#[derive(Config, Debug, Copy, PartialEq, Eq)]
pub enum Activation {
    /// ELU (α = 1), rsl_rl's default for legged locomotion.
    Elu,
    Relu,
    Tanh,
}

/// ELU(x) = x for x > 0, eˣ − 1 otherwise (α = 1).
///
/// burn composes it from a comparison, exp and `mask_where`; on flex (the default backend) the
/// same function as relu(x) + (e^{min(x, 0)} − 1) takes about half the time, on ndarray about
/// twice (`modskill bench`, "ELU fwd+bwd"). So each backend gets its faster form; values and
/// gradients are tested equal.
pub fn elu<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    #[allow(deprecated)]
    let ndarray = x.device() == Device::ndarray();
    if ndarray {
        activation::elu(x, 1.0)
    } else {
        activation::relu(x.clone()) + x.clamp_max(0.0).exp().sub_scalar(1.0)
    }
}

impl Activation {
    pub fn apply<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        match self {
            Activation::Elu => elu(x),
            Activation::Relu => activation::relu(x),
            Activation::Tanh => activation::tanh(x),
        }
    }
}

#[derive(Config, Debug)]
pub struct MlpConfig {
    pub d_input: usize,
    pub d_output: usize,
    #[config(default = "vec![256, 256, 128]")]
    pub hidden: Vec<usize>,
    #[config(default = "Activation::Elu")]
    pub activation: Activation,
}

/// y = W_L σ(… σ(W_1 x + b_1) …) + b_L: the activation after every layer but the last.
#[derive(Module, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
    #[module(skip)]
    activation: Activation,
}

impl MlpConfig {
    pub fn init(&self, device: &Device) -> Mlp {
        let widths: Vec<usize> = std::iter::once(self.d_input)
            .chain(self.hidden.iter().copied())
            .chain([self.d_output])
            .collect();
        let layers = widths
            .windows(2)
            .map(|w| LinearConfig::new(w[0], w[1]).init(device))
            .collect();
        Mlp {
            layers,
            activation: self.activation,
        }
    }
}

impl Mlp {
    pub fn forward<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        let last = self.layers.len() - 1;
        self.layers.iter().enumerate().fold(x, |h, (i, layer)| {
            let h = layer.forward(h);
            if i < last {
                self.activation.apply(h)
            } else {
                h
            }
        })
    }
}

#[cfg(test)]
#[allow(deprecated)]
mod tests {
    use super::*;

    #[test]
    fn our_elu_equals_burns_in_values_and_gradients() {
        let device = Device::flex().autodiff();
        assert_ne!(device, Device::ndarray().autodiff(), "flex takes the relu form");
        let values: Vec<f32> = (-40..=40).map(|i| i as f32 * 0.1).collect();
        let n = values.len();
        let x = Tensor::<1>::from_data(TensorData::new(values, [n]), &device).require_grad();
        let weights = Tensor::<1>::from_data(
            TensorData::new((0..n).map(|i| 1.0 + i as f32 * 0.01).collect::<Vec<_>>(), [n]),
            &device,
        );
        let ours = elu(x.clone());
        let theirs = activation::elu(x.clone(), 1.0);
        let diff = (ours.clone() - theirs.clone()).abs().max().into_scalar::<f32>();
        assert!(diff < 1e-6, "values differ by {diff}");
        let g_ours = x.grad(&(ours * weights.clone()).sum().backward()).unwrap();
        let g_theirs = x.grad(&(theirs * weights).sum().backward()).unwrap();
        let diff = (g_ours - g_theirs).abs().max().into_scalar::<f32>();
        assert!(diff < 1e-6, "gradients differ by {diff}");
    }

    #[test]
    fn shapes_and_parameter_count() {
        let device = Device::flex();
        let mlp = MlpConfig::new(145, 12).init(&device);
        let y = mlp.forward(Tensor::<2>::zeros([7, 145], &device));
        assert_eq!(y.dims(), [7, 12]);
        let expected = 145 * 256 + 256 + 256 * 256 + 256 + 256 * 128 + 128 + 128 * 12 + 12;
        assert_eq!(mlp.num_params(), expected);
    }
}
