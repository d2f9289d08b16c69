//! Mixture-of-Experts policy trunk (paper Section III-C), with the experts' outputs made
//! orthogonal by Gram–Schmidt (OMoE) or not (MoE): the same module with one switch.
//!
//! u_i = E_i(o^p, k)  (Eq. 7);  v = GS(u) (Eq. 8, OMoE only);  α = T(o^p, k) (Eq. 9);
//! a = f(Σ_i α_i v_i)  (Eq. 10).

use burn::module::Param;
use burn::nn::{Initializer, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation;

use super::activation::Activation;
use super::gram_schmidt::{gram_schmidt, gram_schmidt_onnx};
use super::onnx::{Attribute, OnnxGraph};
use super::precision::Precision;

/// How the task encoder T weighs the experts, spelled `softmax` or `skill_linear` in configs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExpertWeighting {
    /// The paper's reading of Eq. 9: α = softmax(W [o^p, one_hot(k)] + b), a convex
    /// combination that depends on the state and the skill.
    Softmax,
    /// MOORE's public code (the source of OMoE): α = W one_hot(k), a bias-free linear map of the
    /// skill alone, no softmax.
    SkillLinear,
}

#[derive(Config, Debug)]
pub struct MoeConfig {
    /// Width of the input [o^p, one_hot(k)].
    pub d_input: usize,
    /// Actions.
    pub d_output: usize,
    /// Width of the skill one-hot at the end of the input (read by `SkillLinear`).
    pub n_skills: usize,
    /// N_e (paper: 6).
    #[config(default = 6)]
    pub n_experts: usize,
    /// Hidden sizes of each expert (paper: [64, 64]).
    #[config(default = "vec![64, 64]")]
    pub expert_hidden: Vec<usize>,
    /// Width of each expert's output feature u_i (paper: 64).
    #[config(default = 64)]
    pub d_feature: usize,
    /// Gram–Schmidt across the experts: OMoE when on, MoE when off.
    #[config(default = true)]
    pub orthogonal: bool,
    /// Scale each v_i to unit length after Gram–Schmidt (MOORE does; the paper's Eq. 8 does not).
    #[config(default = false)]
    pub normalize_features: bool,
    /// Default: the paper's reading (softmax over a map of o^p and k).
    #[config(default = "ExpertWeighting::Softmax")]
    pub weighting: ExpertWeighting,
    /// tanh on Σ α_i v_i before the head (MOORE); the paper's Eq. 10 has none.
    #[config(default = false)]
    pub tanh_mixture: bool,
    #[config(default = "Activation::Elu")]
    pub activation: Activation,
    #[config(default = "Precision::F32")]
    pub precision: Precision,
}

/// N_e linear layers applied side by side: x [E, B, in] → [E, B, out], one batched product.
#[derive(Module, Debug)]
pub struct ExpertLayer {
    weight: Param<Tensor<3>>,
    bias: Param<Tensor<3>>,
}

impl ExpertLayer {
    /// PyTorch's (and burn's `Linear`'s) initialization: U(±1/√fan_in) for weights and biases.
    fn new(experts: usize, d_in: usize, d_out: usize, device: &Device) -> Self {
        let init = Initializer::KaimingUniform {
            gain: 1.0 / 3f64.sqrt(),
            fan_out_only: false,
        };
        Self {
            weight: init.init_with([experts, d_in, d_out], Some(d_in), Some(d_out), device),
            bias: init.init_with([experts, 1, d_out], Some(d_in), Some(d_out), device),
        }
    }

    fn forward(&self, x: Tensor<3>, precision: Precision) -> Tensor<3> {
        precision.batched_product(x, self.weight.val()) + self.bias.val()
    }

    /// σ(x W + b), the activation fused with the bias where it can be.
    fn forward_activated(&self, x: Tensor<3>, activation: Activation, precision: Precision) -> Tensor<3> {
        activation.biased(precision.batched_product(x, self.weight.val()), self.bias.val())
    }
}

#[derive(Module, Debug)]
pub struct Moe {
    /// The first layer of every expert at once (they share the input): in → E·h₀.
    expert_input: Linear,
    expert_layers: Vec<ExpertLayer>,
    task_encoder: Linear,
    head: Linear,
    n_experts: usize,
    n_skills: usize,
    orthogonal: bool,
    normalize_features: bool,
    tanh_mixture: bool,
    #[module(skip)]
    weighting: ExpertWeighting,
    #[module(skip)]
    activation: Activation,
    #[module(skip)]
    precision: Precision,
}

impl MoeConfig {
    pub fn init(&self, device: &Device) -> Moe {
        let e = self.n_experts;
        let widths: Vec<usize> = self.expert_hidden.iter().copied().chain([self.d_feature]).collect();
        let expert_layers = widths
            .windows(2)
            .map(|w| ExpertLayer::new(e, w[0], w[1], device))
            .collect();
        let task_encoder = match self.weighting {
            ExpertWeighting::Softmax => LinearConfig::new(self.d_input, e).init(device),
            ExpertWeighting::SkillLinear => LinearConfig::new(self.n_skills, e).with_bias(false).init(device),
        };
        Moe {
            expert_input: LinearConfig::new(self.d_input, e * widths[0]).init(device),
            expert_layers,
            task_encoder,
            head: LinearConfig::new(self.d_feature, self.d_output).init(device),
            n_experts: e,
            n_skills: self.n_skills,
            orthogonal: self.orthogonal,
            normalize_features: self.normalize_features,
            tanh_mixture: self.tanh_mixture,
            weighting: self.weighting,
            activation: self.activation,
            precision: self.precision,
        }
    }
}

/// The intermediate quantities of one forward pass.
pub struct MoeFeatures {
    /// Expert outputs u: [B, E, F].
    pub experts: Tensor<3>,
    /// After Gram–Schmidt (OMoE) or equal to `experts` (MoE): [B, E, F].
    pub features: Tensor<3>,
    /// Expert weights α: [B, E].
    pub weights: Tensor<2>,
}

impl Moe {
    /// Everything up to the mixture, for inspection and tests.
    pub fn features(&self, x: Tensor<2>) -> MoeFeatures {
        let [batch, d_input] = x.dims();
        let e = self.n_experts;
        // u_i = E_i(o^p, k): every expert's hidden layers as one batched product per depth.
        let h = self.activation.linear(&self.expert_input, x.clone(), self.precision);
        let width = h.dims()[1] / e;
        let mut h3 = h.reshape([batch, e, width]).swap_dims(0, 1); // [E, B, h₀]
        let last = self.expert_layers.len() - 1;
        for (i, layer) in self.expert_layers.iter().enumerate() {
            h3 = if i < last {
                layer.forward_activated(h3, self.activation, self.precision)
            } else {
                layer.forward(h3, self.precision)
            };
        }
        let experts = h3.swap_dims(0, 1); // [B, E, F]
        let features = if self.orthogonal {
            gram_schmidt(experts.clone(), self.normalize_features)
        } else {
            experts.clone()
        };
        // α = T(o^p, k)
        let weights = match self.weighting {
            ExpertWeighting::Softmax => activation::softmax(self.precision.linear(&self.task_encoder, x), 1),
            ExpertWeighting::SkillLinear => {
                let skill = x.slice(s![.., d_input - self.n_skills..d_input]);
                self.precision.linear(&self.task_encoder, skill)
            }
        };
        MoeFeatures {
            experts,
            features,
            weights,
        }
    }

    /// `forward` as ONNX nodes from the value `x` ([B, d_input]); returns the actions' name.
    pub fn to_onnx(&self, g: &mut OnnxGraph, x: &str) -> String {
        let (e, d_input) = (self.n_experts as i64, self.expert_input.weight.dims()[0] as i64);
        let h = g.linear(&self.expert_input, x);
        let h = g.activation(self.activation, &h);
        let h = g.reshape(&h, &[0, e, -1]);
        let mut h3 = g.node("Transpose", &[&h], &[Attribute::Ints("perm", vec![1, 0, 2])]); // [E, B, h₀]
        let last = self.expert_layers.len() - 1;
        for (i, layer) in self.expert_layers.iter().enumerate() {
            let w = g.tensor("expert_weight", layer.weight.val());
            let b = g.tensor("expert_bias", layer.bias.val());
            let z = g.node("MatMul", &[&h3, &w], &[]);
            let z = g.node("Add", &[&z, &b], &[]);
            h3 = if i < last { g.activation(self.activation, &z) } else { z };
        }
        let experts = g.node("Transpose", &[&h3], &[Attribute::Ints("perm", vec![1, 0, 2])]); // [B, E, F]
        let features = if self.orthogonal {
            gram_schmidt_onnx(g, &experts, self.n_experts, self.normalize_features)
        } else {
            experts
        };
        let weights = match self.weighting {
            ExpertWeighting::Softmax => {
                let logits = g.linear(&self.task_encoder, x);
                g.node("Softmax", &[&logits], &[Attribute::Int("axis", 1)])
            }
            ExpertWeighting::SkillLinear => {
                let skill = g.slice(x, 1, d_input - self.n_skills as i64, d_input);
                g.linear(&self.task_encoder, &skill)
            }
        };
        // Σ_i α_i v_i as one batched product: [B, 1, E] · [B, E, F] → [B, 1, F].
        let axis = g.ints("axes", &[1]);
        let weights = g.node("Unsqueeze", &[&weights, &axis], &[]);
        let mixture = g.node("MatMul", &[&weights, &features], &[]);
        let mixture = g.reshape(&mixture, &[0, -1]);
        let mixture = if self.tanh_mixture {
            g.node("Tanh", &[&mixture], &[])
        } else {
            mixture
        };
        g.linear(&self.head, &mixture)
    }

    /// a = f(Σ_i α_i v_i): [B, d_input] → [B, d_output].
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let MoeFeatures { features, weights, .. } = self.features(x);
        let [batch, _, d_feature] = features.dims();
        let mixture = (features * weights.unsqueeze_dim::<3>(2))
            .sum_dim(1)
            .reshape([batch, d_feature]);
        let mixture = if self.tanh_mixture {
            activation::tanh(mixture)
        } else {
            mixture
        };
        self.precision.linear(&self.head, mixture)
    }
}
