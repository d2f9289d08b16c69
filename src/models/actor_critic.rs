//! The actor-critic: a Gaussian policy over the 12 joint offsets whose mean comes from the
//! chosen trunk (MLP, MoE or OMoE), a learnable state-independent log-std, and an MLP critic.
//! Both see [o^p, one_hot(k)].

use burn::module::Param;
use burn::prelude::*;

use super::activation::Activation;
use super::gaussian::{gaussian_entropy, gaussian_log_prob};
use super::mlp::{Mlp, MlpConfig};
use super::moe::{ExpertWeighting, Moe, MoeConfig};
use super::onnx::OnnxGraph;
use super::precision::Precision;

/// The policy architecture of the paper's second ablation (Section V-B), spelled `mlp`, `moe`
/// or `omoe` in configs and on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum PolicyArch {
    Mlp,
    Moe,
    Omoe,
}

impl PolicyArch {
    pub fn name(&self) -> &'static str {
        match self {
            PolicyArch::Mlp => "mlp",
            PolicyArch::Moe => "moe",
            PolicyArch::Omoe => "omoe",
        }
    }

    pub fn all() -> [PolicyArch; 3] {
        [PolicyArch::Mlp, PolicyArch::Moe, PolicyArch::Omoe]
    }
}

#[derive(Module, Debug)]
#[allow(clippy::large_enum_variant)] // one trunk per model: the size difference costs nothing
pub enum PolicyTrunk {
    Mlp(Mlp),
    Moe(Moe),
}

impl PolicyTrunk {
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        match self {
            PolicyTrunk::Mlp(m) => m.forward(x),
            PolicyTrunk::Moe(m) => m.forward(x),
        }
    }
}

#[derive(Config, Debug)]
pub struct ActorCriticConfig {
    /// Width of o^p (45 on the A1).
    pub d_obs: usize,
    /// N_k: the skill one-hot appended to o^p.
    pub n_skills: usize,
    /// Actions (12 on the A1).
    pub d_action: usize,
    #[config(default = "PolicyArch::Mlp")]
    pub arch: PolicyArch,
    /// Hidden sizes of the MLP actor (paper: [256, 256, 128]).
    #[config(default = "vec![256, 256, 128]")]
    pub actor_hidden: Vec<usize>,
    /// Hidden sizes of the critic, whatever the actor (paper: [256, 256, 128]).
    #[config(default = "vec![256, 256, 128]")]
    pub critic_hidden: Vec<usize>,
    /// Outputs of the critic: 1, or one value per reward factor (a balanced objective's).
    #[config(default = 1)]
    pub value_heads: usize,
    /// MoE / OMoE: N_e experts (paper: 6).
    #[config(default = 6)]
    pub n_experts: usize,
    /// MoE / OMoE: hidden sizes of each expert (paper: [64, 64]).
    #[config(default = "vec![64, 64]")]
    pub expert_hidden: Vec<usize>,
    /// MoE / OMoE: width of each expert's output (paper: 64).
    #[config(default = 64)]
    pub d_feature: usize,
    #[config(default = "ExpertWeighting::Softmax")]
    pub weighting: ExpertWeighting,
    #[config(default = false)]
    pub tanh_mixture: bool,
    #[config(default = false)]
    pub normalize_features: bool,
    /// Initial action std (rsl_rl: 1.0).
    #[config(default = 1.0)]
    pub init_std: f64,
    #[config(default = "Activation::Elu")]
    pub activation: Activation,
    /// Of the matrix products, in training and in rollouts.
    #[config(default = "Precision::F32")]
    pub precision: Precision,
}

#[derive(Module, Debug)]
pub struct ActorCritic {
    pub actor: PolicyTrunk,
    pub critic: Mlp,
    pub log_std: Param<Tensor<1>>,
}

impl ActorCriticConfig {
    /// Width of the networks' input [o^p, one_hot(k)].
    pub fn d_input(&self) -> usize {
        self.d_obs + self.n_skills
    }

    pub fn actor_config(&self) -> Option<MoeConfig> {
        let orthogonal = match self.arch {
            PolicyArch::Mlp => return None,
            PolicyArch::Moe => false,
            PolicyArch::Omoe => true,
        };
        Some(
            MoeConfig::new(self.d_input(), self.d_action, self.n_skills)
                .with_n_experts(self.n_experts)
                .with_expert_hidden(self.expert_hidden.clone())
                .with_d_feature(self.d_feature)
                .with_orthogonal(orthogonal)
                .with_normalize_features(self.normalize_features)
                .with_weighting(self.weighting)
                .with_tanh_mixture(self.tanh_mixture)
                .with_activation(self.activation)
                .with_precision(self.precision),
        )
    }

    pub fn init(&self, device: &Device) -> ActorCritic {
        let actor = match self.actor_config() {
            None => PolicyTrunk::Mlp(
                MlpConfig::new(self.d_input(), self.d_action)
                    .with_hidden(self.actor_hidden.clone())
                    .with_activation(self.activation)
                    .with_precision(self.precision)
                    .init(device),
            ),
            Some(moe) => PolicyTrunk::Moe(moe.init(device)),
        };
        let critic = MlpConfig::new(self.d_input(), self.value_heads)
            .with_hidden(self.critic_hidden.clone())
            .with_activation(self.activation)
            .with_precision(self.precision)
            .init(device);
        let log_std = Tensor::<1>::full([self.d_action], self.init_std.ln(), device);
        ActorCritic {
            actor,
            critic,
            log_std: Param::from_tensor(log_std),
        }
    }
}

impl ActorCritic {
    /// μ(o^p, k): [B, d_input] → [B, A]; the deterministic action used in evaluation.
    pub fn action_mean(&self, input: Tensor<2>) -> Tensor<2> {
        self.actor.forward(input)
    }

    /// The action mean as ONNX nodes from the value `input` ([B, d_input]).
    pub fn action_mean_onnx(&self, g: &mut OnnxGraph, input: &str) -> String {
        match &self.actor {
            PolicyTrunk::Mlp(m) => m.to_onnx(g, input),
            PolicyTrunk::Moe(m) => m.to_onnx(g, input),
        }
    }

    /// V(o^p, k): [B, d_input] → [B] (the first head's, the only one unless balanced).
    pub fn value(&self, input: Tensor<2>) -> Tensor<1> {
        let [batch, _] = input.dims();
        let values = self.values(input);
        let heads = values.dims()[1];
        match heads {
            1 => values.reshape([batch]),
            _ => values.slice([0..batch, 0..1]).reshape([batch]),
        }
    }

    /// Every head's value: [B, d_input] → [B, heads].
    pub fn values(&self, input: Tensor<2>) -> Tensor<2> {
        self.critic.forward(input)
    }

    pub fn std(&self) -> Tensor<1> {
        self.log_std.val().exp()
    }

    pub fn log_prob(&self, mean: Tensor<2>, actions: Tensor<2>) -> Tensor<1> {
        gaussian_log_prob(mean, self.log_std.val(), actions)
    }

    pub fn entropy(&self) -> Tensor<1> {
        gaussian_entropy(self.log_std.val())
    }

    /// Parameters of the actor alone (trunk and log-std), what the policy ablation compares.
    pub fn actor_params(&self) -> usize {
        self.actor.num_params() + self.log_std.num_params()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::moe::MoeFeatures;

    fn input(device: &Device, batch: usize, d_obs: usize, skills: &[usize], n_skills: usize, seed: u64) -> Tensor<2> {
        device.seed(seed);
        let obs = Tensor::<2>::random([batch, d_obs], burn::tensor::Distribution::Normal(0.0, 1.0), device);
        let ids: Vec<i64> = skills.iter().map(|&k| k as i64).collect();
        let one_hot = Tensor::<1, Int>::from_data(TensorData::new(ids, [batch]), device)
            .one_hot::<2>(n_skills)
            .float();
        Tensor::cat(vec![obs, one_hot], 1)
    }

    #[test]
    fn every_architecture_has_the_right_shapes() {
        let device = Device::flex();
        for arch in PolicyArch::all() {
            let config = ActorCriticConfig::new(45, 8, 12).with_arch(arch);
            let model = config.init(&device);
            let x = input(&device, 5, 45, &[0, 1, 2, 3, 7], 8, 1);
            assert_eq!(model.action_mean(x.clone()).dims(), [5, 12], "{arch:?}");
            assert_eq!(model.value(x).dims(), [5], "{arch:?}");
            assert_eq!(model.std().dims(), [12]);
            let std = model.std().into_data().try_into_vec::<f32>().unwrap();
            assert!(std.iter().all(|s| (s - 1.0).abs() < 1e-6), "initial std 1.0");
        }
    }

    #[test]
    fn omoe_output_and_expert_weights_change_with_the_skill() {
        let device = Device::flex();
        let model = ActorCriticConfig::new(45, 8, 12)
            .with_arch(PolicyArch::Omoe)
            .init(&device);
        // The same observation twice, with skills 0 and 5.
        let obs = input(&device, 1, 45, &[0], 8, 2).slice(s![.., 0..45]);
        let with_skill = |k: i64| {
            let one_hot = Tensor::<1, Int>::from_data(TensorData::new(vec![k], [1]), &device)
                .one_hot::<2>(8)
                .float();
            Tensor::cat(vec![obs.clone(), one_hot], 1)
        };
        let (a0, a5) = (model.action_mean(with_skill(0)), model.action_mean(with_skill(5)));
        let diff = (a0 - a5).abs().max().into_scalar::<f32>();
        assert!(diff > 1e-4, "the action does not depend on the skill: {diff}");
        let PolicyTrunk::Moe(moe) = &model.actor else {
            panic!("OMoE is a Moe trunk")
        };
        let (MoeFeatures { weights: w0, .. }, MoeFeatures { weights: w5, .. }) =
            (moe.features(with_skill(0)), moe.features(with_skill(5)));
        let diff = (w0.clone() - w5).abs().max().into_scalar::<f32>();
        assert!(diff > 1e-4, "α does not depend on the skill: {diff}");
        let total = w0.sum().into_scalar::<f32>();
        assert!((total - 1.0).abs() < 1e-5, "softmax weights sum to 1, got {total}");
    }

    #[test]
    fn omoe_features_are_orthogonal_and_moe_features_are_not() {
        let device = Device::flex();
        let gram_offdiag = |arch: PolicyArch| {
            let model = ActorCriticConfig::new(45, 8, 12).with_arch(arch).init(&device);
            let PolicyTrunk::Moe(moe) = &model.actor else { panic!() };
            let v = moe.features(input(&device, 4, 45, &[1, 2, 3, 4], 8, 3)).features;
            let norms = v.clone().square().sum_dim(2).sqrt(); // [B, E, 1]
            let unit = v / norms;
            let gram = unit.clone().matmul(unit.swap_dims(1, 2)); // [B, E, E]
            let eye = Tensor::<2>::eye(6, &device).unsqueeze_dim::<3>(0);
            (gram - eye).abs().max().into_scalar::<f32>()
        };
        assert!(gram_offdiag(PolicyArch::Omoe) < 1e-4);
        assert!(gram_offdiag(PolicyArch::Moe) > 1e-2);
    }

    #[test]
    fn skill_linear_weighting_reads_only_the_skill() {
        let device = Device::flex();
        let model = ActorCriticConfig::new(45, 8, 12)
            .with_arch(PolicyArch::Omoe)
            .with_weighting(ExpertWeighting::SkillLinear)
            .with_tanh_mixture(true)
            .init(&device);
        let PolicyTrunk::Moe(moe) = &model.actor else { panic!() };
        let w = |seed| moe.features(input(&device, 2, 45, &[3, 3], 8, seed)).weights;
        let diff = (w(1) - w(2)).abs().max().into_scalar::<f32>();
        assert!(diff < 1e-6, "α = W one_hot(k) ignores o^p: {diff}");
        assert_eq!(model.action_mean(input(&device, 2, 45, &[3, 4], 8, 1)).dims(), [2, 12]);
    }
}
