//! The multilayer perceptron: policy, value and every discriminator in the paper use
//! hidden sizes [256, 256, 128] (Section V-A).

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation;

use super::fused;

/// The hidden-layer nonlinearity.
#[derive(Config, Debug, Copy, PartialEq, Eq)]
pub enum Activation {
    /// ELU (α = 1), rsl_rl's default for legged locomotion (with the bias, one fused op: `fused`).
    Elu,
    Relu,
    Tanh,
}

impl Activation {
    /// σ(z + b), the bias broadcast over the rows of z ([C], or [G.., 1, C]: see `fused::bias_elu`).
    pub fn biased<const D: usize, const DB: usize>(&self, z: Tensor<D>, bias: Tensor<DB>) -> Tensor<D> {
        match self {
            Activation::Elu => fused::bias_elu(z, bias),
            Activation::Relu => activation::relu(z + bias.unsqueeze::<D>()),
            Activation::Tanh => activation::tanh(z + bias.unsqueeze::<D>()),
        }
    }

    /// σ(x W + b) of one linear layer.
    pub fn linear<const D: usize>(&self, layer: &Linear, x: Tensor<D>) -> Tensor<D> {
        match (self, &layer.bias) {
            (Activation::Elu, _) => fused::linear_elu(layer, x),
            (_, Some(bias)) => self.biased(burn::tensor::module::linear(x, layer.weight.val(), None), bias.val()),
            (Activation::Relu, None) => activation::relu(layer.forward(x)),
            (Activation::Tanh, None) => activation::tanh(layer.forward(x)),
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
            if i < last {
                self.activation.linear(layer, h)
            } else {
                layer.forward(h)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
