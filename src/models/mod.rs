//! burn modules, written once for every backend: MLP, MoE / OMoE (Gram–Schmidt), the
//! actor-critic, and discriminator sets over named observation slices.

mod activation;
mod actor_critic;
pub mod bf16_gemm;
mod biased;
mod categorical;
mod discriminator;
mod discriminator_spec;
pub mod f32_gemm;
mod fused;
mod gaussian;
mod gram_schmidt;
mod mlp;
mod moe;
mod onnx;
mod params;
mod precision;

pub use activation::Activation;
pub use actor_critic::{ActorCritic, ActorCriticConfig, PolicyArch, PolicyTrunk};
pub use categorical::{categorical_entropy, categorical_kl, categorical_log_prob, sample_categorical};
pub use discriminator::{Discriminator, DiscriminatorSet, DiscriminatorSetConfig, Verdict};
pub use discriminator_spec::{DiscriminatorSpec, PRESETS};
pub use fused::BiasActivationOps;
pub(crate) use fused::{contiguous_f32, owned_f32, with_simd};
pub use gaussian::{gaussian_entropy, gaussian_kl, gaussian_log_prob, gaussian_log_prob_cpu, sample_gaussian};
pub use gram_schmidt::{gram_schmidt, GRAM_SCHMIDT_EPS};
pub use mlp::{Mlp, MlpConfig};
pub use moe::{ExpertLayer, ExpertWeighting, Moe, MoeConfig, MoeFeatures};
pub use onnx::{Attribute as OnnxAttribute, OnnxGraph, OPSET as ONNX_OPSET};
pub use params::{params_markdown, policy_params, PolicyParams};
pub use precision::{Precision, ProductOps};
