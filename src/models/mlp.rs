//! The multilayer perceptron: policy, value and every discriminator in the paper use
//! hidden sizes [256, 256, 128] (Section V-A).

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;

use super::activation::Activation;
use super::onnx::OnnxGraph;
use super::precision::Precision;

#[derive(Config, Debug)]
pub struct MlpConfig {
    pub d_input: usize,
    pub d_output: usize,
    #[config(default = "vec![256, 256, 128]")]
    pub hidden: Vec<usize>,
    #[config(default = "Activation::Elu")]
    pub activation: Activation,
    #[config(default = "Precision::F32")]
    pub precision: Precision,
}

/// y = W_L σ(… σ(W_1 x + b_1) …) + b_L: the activation after every layer but the last.
#[derive(Module, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
    #[module(skip)]
    activation: Activation,
    #[module(skip)]
    precision: Precision,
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
            precision: self.precision,
        }
    }
}

impl Mlp {
    pub fn forward<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        let last = self.layers.len() - 1;
        self.layers.iter().enumerate().fold(x, |h, (i, layer)| {
            if i < last {
                self.activation.linear(layer, h, self.precision)
            } else {
                self.precision.linear(layer, h)
            }
        })
    }
}

impl Mlp {
    /// The same computation as ONNX nodes from the value `x`; returns the output's name.
    pub fn to_onnx(&self, g: &mut OnnxGraph, x: &str) -> String {
        let last = self.layers.len() - 1;
        self.layers.iter().enumerate().fold(x.to_string(), |h, (i, layer)| {
            let z = g.linear(layer, &h);
            if i < last {
                g.activation(self.activation, &z)
            } else {
                z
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
