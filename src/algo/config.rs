//! Settings of the learning side: `[train]`, `[ppo]`, `[policy]` and `[skills]`. Defaults are
//! the paper's (Sections III–V) and rsl_rl's PPO values.

use serde::{Deserialize, Serialize};

pub use super::device::DeviceKind;
use crate::models::{Activation, ActorCriticConfig, ExpertWeighting, PolicyArch, Precision};
use crate::validate::{check, ConfigError};

/// `[train] algorithm`: the on-policy algorithm (built in `registry.rs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AlgorithmKind {
    /// PPO as rsl_rl runs it (`[ppo]`).
    #[default]
    Ppo,
}

/// `[skills] objective`: the skill-discovery objective that gives r^S (built in `registry.rs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObjectiveKind {
    /// DIAYN with the discriminator set of `[discriminator]`: the paper's SD1–SD3 and MD (Eq. 6).
    #[default]
    Diayn,
    /// METRA's distance objective on `[metra] input` (Park et al., ICLR 2024).
    Metra,
    /// D3's factorized layout: METRA on `[metra] input` (the planar position) beside DIAYN's
    /// discriminators of `[discriminator]` (the bounded factors: gravity, joints), each a factor.
    Factorized,
    /// No intrinsic reward (r^S = 0): a task's policy, trained on the env's reward alone.
    None,
}

/// `[skills] prior`: how skills are drawn and given to the policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SkillPrior {
    /// k ~ uniform{0 … N_k − 1}, given to the policy as one_hot(k) (the paper's and DIAYN's).
    #[default]
    Discrete,
    /// z uniform on the unit sphere of `dims` dimensions (METRA's).
    UnitSphere,
    /// z ~ N(0, I) of `dims` dimensions (LSD's).
    Gaussian,
}

/// The outer loop (`[train]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Training iterations (paper: 10 000).
    pub iterations: usize,
    /// Policy steps per env per iteration, T (rsl_rl's `num_steps_per_env`: 24).
    pub steps_per_env: usize,
    /// Write the resumable checkpoint every this many iterations (and at the end). 1 means an
    /// interruption of any kind loses at most the iteration in progress.
    pub checkpoint_every: usize,
    /// Keep a snapshot of the policy (and its normalizer) every this many iterations, and of the
    /// untrained one, in the run's snapshots/: the ablation report evaluates each for coverage
    /// over training. 0: none.
    pub eval_every: usize,
    /// The on-policy algorithm: `ppo` (rsl_rl's PPO, configured in `[ppo]`).
    pub algorithm: AlgorithmKind,
    /// The burn backend.
    pub device: DeviceKind,
    /// Of the networks' matrix products: `f32`, or `bf16` (operands rounded to bf16, f32
    /// accumulation; master weights, optimizer and everything element-wise stay f32). bf16 runs
    /// on flex where the CPU has AVX-512-BF16 and falls back to f32 elsewhere, with a note.
    pub precision: Precision,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            iterations: 10_000,
            steps_per_env: 24,
            checkpoint_every: 1,
            eval_every: 0,
            algorithm: AlgorithmKind::Ppo,
            device: DeviceKind::Flex,
            precision: Precision::F32,
        }
    }
}

impl TrainConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(self.iterations > 0, "train.iterations", "must be at least 1")?;
        check(self.steps_per_env > 0, "train.steps_per_env", "must be at least 1")?;
        check(
            self.checkpoint_every > 0,
            "train.checkpoint_every",
            "must be at least 1",
        )?;
        check(
            self.device.compiled_in(),
            "train.device",
            &format!(
                "is {}, which this binary was built without: {}",
                self.device.name(),
                self.device.how_to_build()
            ),
        )
    }
}

/// PPO as rsl_rl runs it (`[ppo]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Discount γ.
    pub gamma: f64,
    /// GAE λ.
    pub lambda: f64,
    /// Surrogate clip ε.
    pub clip: f64,
    /// Clip the value loss around the old values (rsl_rl: on).
    pub clip_value_loss: bool,
    pub value_coef: f64,
    pub entropy_coef: f64,
    /// Global gradient-norm clip.
    pub max_grad_norm: f64,
    pub epochs: usize,
    pub minibatches: usize,
    /// Initial Adam learning rate.
    pub learning_rate: f64,
    /// Adapt the learning rate to keep the KL near `desired_kl` (rsl_rl's "adaptive").
    pub adaptive_lr: bool,
    pub desired_kl: f64,
    pub min_lr: f64,
    pub max_lr: f64,
    /// Adam's ε (PyTorch's default; burn's own default is 1e-5).
    pub adam_epsilon: f64,
    /// Normalize the advantages over the batch.
    pub normalize_advantages: bool,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            lambda: 0.95,
            clip: 0.2,
            clip_value_loss: true,
            value_coef: 1.0,
            entropy_coef: 0.01,
            max_grad_norm: 1.0,
            epochs: 5,
            minibatches: 4,
            learning_rate: 1e-3,
            adaptive_lr: true,
            desired_kl: 0.01,
            min_lr: 1e-5,
            max_lr: 1e-2,
            adam_epsilon: 1e-8,
            normalize_advantages: true,
        }
    }
}

impl PpoConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check((0.0..=1.0).contains(&self.gamma), "ppo.gamma", "must lie in [0, 1]")?;
        check((0.0..=1.0).contains(&self.lambda), "ppo.lambda", "must lie in [0, 1]")?;
        check(self.clip > 0.0, "ppo.clip", "must be positive")?;
        check(self.value_coef >= 0.0, "ppo.value_coef", "must be non-negative")?;
        check(self.entropy_coef >= 0.0, "ppo.entropy_coef", "must be non-negative")?;
        check(self.max_grad_norm > 0.0, "ppo.max_grad_norm", "must be positive")?;
        check(self.epochs > 0, "ppo.epochs", "must be at least 1")?;
        check(self.minibatches > 0, "ppo.minibatches", "must be at least 1")?;
        check(
            self.min_lr > 0.0 && self.min_lr <= self.max_lr,
            "ppo.min_lr / ppo.max_lr",
            "need 0 < min_lr <= max_lr",
        )?;
        check(
            (self.min_lr..=self.max_lr).contains(&self.learning_rate),
            "ppo.learning_rate",
            "must lie in [min_lr, max_lr]",
        )?;
        check(self.desired_kl > 0.0, "ppo.desired_kl", "must be positive")?;
        check(self.adam_epsilon > 0.0, "ppo.adam_epsilon", "must be positive")
    }
}

/// The actor-critic (`[policy]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PolicyConfig {
    /// `mlp`, `moe` or `omoe` (the paper's MOD-Skill uses OMoE; its discriminator ablation MLP).
    pub arch: PolicyArch,
    /// MLP actor hidden sizes (paper: [256, 256, 128]).
    pub actor_hidden: Vec<usize>,
    /// Critic hidden sizes (paper: [256, 256, 128]).
    pub critic_hidden: Vec<usize>,
    /// MoE/OMoE experts N_e (paper: 6).
    pub experts: usize,
    /// Hidden sizes of each expert (paper: [64, 64]).
    pub expert_hidden: Vec<usize>,
    /// Output width of each expert (paper: 64). With these widths the MoE/OMoE actor has 0.78×
    /// the MLP actor's parameters (`modskill info models`); experts of [80, 80] would give 1.03×.
    pub expert_features: usize,
    /// `softmax`: the paper's reading of Eq. 9, α = softmax(W[o^p, k] + b), a state- and
    /// skill-dependent convex combination (default: the paper is the spec). `skill_linear`:
    /// MOORE's code, α = W one_hot(k), bias-free, no softmax.
    pub weighting: ExpertWeighting,
    /// tanh on the mixture Σ α_i v_i before the head (MOORE's code). Off: the paper's Eq. 10
    /// maps the mixture straight to the actions.
    pub tanh_mixture: bool,
    /// Unit-normalize the orthogonal features (MOORE does; Eq. 8 does not).
    pub normalize_features: bool,
    /// Initial action std.
    pub init_std: f64,
    pub activation: Activation,
    /// Feed the networks normalize(o^p), o^p by its running mean and std (rsl_rl's empirical
    /// normalization); the normalizer travels with the policy (`policy.bin`, the ONNX export).
    /// Before this field moved here it was `[ppo] normalize_observations`, which is still read.
    pub normalize_observations: bool,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        Self {
            arch: PolicyArch::Mlp,
            actor_hidden: vec![256, 256, 128],
            critic_hidden: vec![256, 256, 128],
            experts: 6,
            expert_hidden: vec![64, 64],
            expert_features: 64,
            weighting: ExpertWeighting::Softmax,
            tanh_mixture: false,
            normalize_features: false,
            init_std: 1.0,
            activation: Activation::Elu,
            normalize_observations: true,
        }
    }
}

impl PolicyConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            self.actor_hidden.iter().all(|&w| w > 0),
            "policy.actor_hidden",
            "widths must be positive",
        )?;
        check(
            self.critic_hidden.iter().all(|&w| w > 0),
            "policy.critic_hidden",
            "widths must be positive",
        )?;
        check(self.experts > 0, "policy.experts", "must be at least 1")?;
        check(
            !self.expert_hidden.is_empty() && self.expert_hidden.iter().all(|&w| w > 0),
            "policy.expert_hidden",
            "needs at least one positive width",
        )?;
        check(self.expert_features > 0, "policy.expert_features", "must be positive")?;
        check(self.init_std > 0.0, "policy.init_std", "must be positive")
    }

    /// The model config for an env with `d_obs` policy observations and `d_action` actions.
    pub fn model(&self, d_obs: usize, n_skills: usize, d_action: usize) -> ActorCriticConfig {
        ActorCriticConfig::new(d_obs, n_skills, d_action)
            .with_arch(self.arch)
            .with_actor_hidden(self.actor_hidden.clone())
            .with_critic_hidden(self.critic_hidden.clone())
            .with_n_experts(self.experts)
            .with_expert_hidden(self.expert_hidden.clone())
            .with_d_feature(self.expert_features)
            .with_weighting(self.weighting)
            .with_tanh_mixture(self.tanh_mixture)
            .with_normalize_features(self.normalize_features)
            .with_init_std(self.init_std)
            .with_activation(self.activation)
    }
}

/// The skill prior and the reward mix (`[skills]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SkillsConfig {
    /// The objective whose reward r^S the skills are discovered by: `diayn` (the paper's).
    pub objective: ObjectiveKind,
    /// How skills are drawn and given to the policy: `discrete` (one_hot(k), the paper's), or a
    /// continuous vector z of `dims` dimensions, `unit_sphere` or `gaussian`.
    pub prior: SkillPrior,
    /// N_k, the number of discrete skills (paper: 100); for continuous skills, the number that
    /// evaluation rolls out (`code`).
    pub count: usize,
    /// The dimension of a continuous skill z (METRA: 2 for locomotion).
    pub dims: usize,
    /// Draw a new skill every this many policy steps as well as at each episode start
    /// (0: only at episode starts, the paper's Algorithm 1).
    pub resample_every: usize,
    /// ω^S, weight of the skill reward r^S (paper Eq. 3: 1).
    pub skill_weight: f64,
    /// ω^R, weight of the regularization reward r^R (paper Eq. 3: 1).
    pub regularization_weight: f64,
    /// Multiply r^S by the policy dt (0.02 s) as `[env.rewards] scale_by_dt` does Table I's
    /// weights: with both on, every term of Eq. 3 is scaled as legged_gym and Isaac Lab scale
    /// their task and penalty terms alike, so r^R weighs against r^S as Table I prints it.
    /// Off: r^S per step against Table I × dt, 50× weaker penalties.
    pub scale_by_dt: bool,
    /// Clip the total reward of each step at zero (legged_gym's `only_positive_rewards`): a
    /// step whose penalties outweigh its skill reward gives 0, not a negative reward that
    /// ending the episode early would avoid (termination bias).
    pub clip_total_at_zero: bool,
    /// Added to the reward of a step that ends in a fall (after the clip, as legged_gym adds
    /// its termination term), in the units of the per-step reward; 0: none.
    pub termination_penalty: f64,
    /// Balance r^S's factors as ETH's D3: each factor's reward divided by the running std of
    /// its discounted return, one critic head per factor and one for the regularization, the
    /// advantages normalized per head and summed with `factor_weights`. Off: the paper's single
    /// reward and critic.
    pub balance: bool,
    /// With `balance`: the weight of each factor's advantage, in `factor_names` order, then the
    /// regularization's; empty: all 1.
    pub factor_weights: Vec<f64>,
}

impl Default for SkillsConfig {
    fn default() -> Self {
        Self {
            objective: ObjectiveKind::Diayn,
            prior: SkillPrior::Discrete,
            count: 100,
            dims: 2,
            resample_every: 0,
            skill_weight: 1.0,
            regularization_weight: 1.0,
            scale_by_dt: true,
            clip_total_at_zero: true,
            termination_penalty: 0.0,
            balance: false,
            factor_weights: Vec::new(),
        }
    }
}

impl SkillsConfig {
    /// The width of a skill's code in the policy input: N_k (one-hot) or `dims`.
    pub fn code_width(&self) -> usize {
        match self.prior {
            SkillPrior::Discrete => self.count,
            SkillPrior::UnitSphere | SkillPrior::Gaussian => self.dims,
        }
    }

    /// The code of skill `k` (0 ≤ k < count) as evaluation rolls it out: one_hot(k) for discrete
    /// skills; for continuous ones a unit vector, spread evenly on the circle for 2 dimensions
    /// (angle 2πk/count), the k-th of a fixed seeded draw on the sphere otherwise.
    pub fn code(&self, k: usize) -> Vec<f32> {
        match (self.prior, self.dims) {
            (SkillPrior::Discrete, _) => (0..self.count).map(|j| (j == k) as u8 as f32).collect(),
            (_, 2) => {
                let angle = std::f64::consts::TAU * k as f64 / self.count as f64;
                vec![angle.cos() as f32, angle.sin() as f32]
            }
            _ => {
                use rand::SeedableRng;
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(k as u64);
                unit_vector(self.dims, &mut rng)
            }
        }
    }
}

/// A direction drawn uniformly on the unit sphere of `dims` dimensions (a normalized N(0, I) draw).
pub fn unit_vector(dims: usize, rng: &mut impl rand::Rng) -> Vec<f32> {
    let z: Vec<f64> = (0..dims)
        .map(|_| rng.sample::<f64, _>(rand_distr::StandardNormal))
        .collect();
    let norm = z.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
    z.iter().map(|x| (x / norm) as f32).collect()
}

impl SkillsConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(self.count > 0, "skills.count", "must be at least 1 (N_k)")?;
        check(self.dims > 0, "skills.dims", "must be at least 1")?;
        check(self.skill_weight.is_finite(), "skills.skill_weight", "must be a number")?;
        check(
            self.regularization_weight.is_finite(),
            "skills.regularization_weight",
            "must be a number",
        )?;
        check(
            self.termination_penalty.is_finite() && self.termination_penalty <= 0.0,
            "skills.termination_penalty",
            "must be zero or a negative number (a penalty)",
        )?;
        check(
            !(self.balance && self.clip_total_at_zero),
            "skills.clip_total_at_zero",
            "clips the sum of the reward's parts, which `balance` keeps apart (one critic head each): set it \
             false and use termination_penalty against falls",
        )?;
        check(
            self.factor_weights.iter().all(|w| w.is_finite() && *w >= 0.0),
            "skills.factor_weights",
            "must be non-negative numbers",
        )?;
        check(
            self.balance || self.factor_weights.is_empty(),
            "skills.factor_weights",
            "is only read with balance = true",
        )
    }
}

/// METRA's distance objective (`[metra]`): maximize (φ(s′) − φ(s))ᵀ z subject to
/// ‖φ(s′) − φ(s)‖ ≤ 1 for every transition, by dual gradient descent (Park et al., ICLR 2024).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MetraConfig {
    /// What φ sees: `["planar_position"]`, the trunk's (x, y) in the world frame (D3's choice;
    /// privileged, no policy observes it), or o^m slice names such as `["lin_vel"]`.
    pub input: Vec<String>,
    /// Hidden sizes of φ.
    pub hidden: Vec<usize>,
    /// Adam's learning rate for φ and for the dual variable (METRA: 1e-4).
    pub learning_rate: f64,
    /// The dual variable λ's initial value (METRA: 30).
    pub dual_init: f64,
    /// The slack ε of the constraint term min(ε, 1 − ‖φ(s′) − φ(s)‖²) (METRA: 1e-3).
    pub dual_slack: f64,
    /// Passes over each rollout's transitions per iteration.
    pub epochs: usize,
    /// Minibatches per pass.
    pub minibatches: usize,
}

impl Default for MetraConfig {
    fn default() -> Self {
        Self {
            input: vec![PLANAR_POSITION.to_string()],
            hidden: vec![256, 256],
            learning_rate: 1e-4,
            dual_init: 30.0,
            dual_slack: 1e-3,
            epochs: 1,
            minibatches: 4,
        }
    }
}

/// The name of the privileged planar-position input of `[metra] input`.
pub const PLANAR_POSITION: &str = "planar_position";

impl MetraConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(!self.input.is_empty(), "metra.input", "must name at least one input")?;
        check(
            !self.input.iter().any(|i| i == PLANAR_POSITION) || self.input.len() == 1,
            "metra.input",
            "`planar_position` is an input of its own and cannot be mixed with o^m slices",
        )?;
        check(
            self.hidden.iter().all(|&w| w > 0),
            "metra.hidden",
            "widths must be positive",
        )?;
        check(self.learning_rate > 0.0, "metra.learning_rate", "must be positive")?;
        check(
            self.dual_init > 0.0,
            "metra.dual_init",
            "must be positive (λ = exp(log λ))",
        )?;
        check(self.dual_slack >= 0.0, "metra.dual_slack", "must be zero or positive")?;
        check(self.epochs > 0, "metra.epochs", "must be at least 1")?;
        check(self.minibatches > 0, "metra.minibatches", "must be at least 1")
    }
}
