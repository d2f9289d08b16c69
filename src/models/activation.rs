//! The hidden-layer nonlinearity σ (its application with a layer's bias, fused on flex, is in
//! `biased.rs`).

use burn::prelude::*;
use burn::tensor::activation;

/// The hidden nonlinearity, spelled `elu`, `relu` or `tanh` in configs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// ELU (α = 1), rsl_rl's default for legged locomotion.
    Elu,
    Relu,
    Tanh,
}

impl Activation {
    /// σ from burn's own tensor ops.
    pub fn composed<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        match self {
            Activation::Elu => activation::elu(x, 1.0),
            Activation::Relu => activation::relu(x),
            Activation::Tanh => activation::tanh(x),
        }
    }
}
