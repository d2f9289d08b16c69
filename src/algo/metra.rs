//! METRA's distance objective (Park et al., ICLR 2024): a representation φ in which every
//! transition moves at most one unit, and skills z that move as far along themselves as they can:
//!
//! ```text
//! r^S = (φ(s′) − φ(s))ᵀ z                                     the reward of a transition
//! max_φ E[(φ(s′) − φ(s))ᵀ z + λ · min(ε, 1 − ‖φ(s′) − φ(s)‖²)]  φ's update (λ held)
//! min_{log λ} log λ · E[min(ε, 1 − ‖φ(s′) − φ(s)‖²)]            λ grows while the constraint is broken
//! ```
//!
//! s is `[metra] input`: the trunk's planar position (D3's choice, privileged) or o^m slices.
//! z is the continuous unit-length skill, or for discrete skills k the direction 2πk/N_k on the
//! circle (so that each of N_k skills is asked to go its own way, as D3's layout needs).

use burn::module::{Module, Param};
use burn::optim::ModuleOptimizer;
use burn::prelude::*;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::path::Path;

use super::adam::adam;
use super::checkpoint::{load_module, load_optimizer, module_bytes, optimizer_bytes, CheckpointError};
use super::config::{MetraConfig, SkillPrior, PLANAR_POSITION};
use super::log::NamedValues;
use super::minibatches::Minibatches;
use super::objective::{SkillObjective, SkillReward, Transitions};
use super::phases::{timed_apart, Phase};
use super::row_blocks::{gradients_over_blocks, score_in_blocks, BLOCK_ROWS};
use super::tensors::{first_non_finite, gather_rows, tensor2, to_vec};
use crate::config::{Config, ConfigError};
use crate::envs::ObsLayout;
use crate::models::{Mlp, MlpConfig};

/// φ and the dual variable, trained together by one Adam (element-wise: two Adams in one).
#[derive(Module, Debug)]
pub struct MetraNets {
    phi: Mlp,
    log_lambda: Param<Tensor<1>>,
}

/// What φ reads of a transition.
#[derive(Debug, Clone, PartialEq)]
enum Input {
    /// The privileged planar position (x, y).
    Planar,
    /// These columns of o^m.
    Motion(Vec<usize>),
}

impl Input {
    /// The width of φ's input.
    fn width(&self) -> usize {
        match self {
            Input::Planar => 2,
            Input::Motion(columns) => columns.len(),
        }
    }
}

/// How a transition's skill becomes the direction z.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Direction {
    /// z is the skill code (continuous, unit length).
    Code,
    /// Discrete skill k of `count`: z = (cos 2πk/count, sin 2πk/count).
    Circle { count: usize },
}

pub struct Metra {
    config: MetraConfig,
    nets: MetraNets,
    nets_config: MlpConfig,
    optimizer: ModuleOptimizer,
    adam_epsilon: f64,
    input: Input,
    direction: Direction,
    /// The width of φ's output: z's dimension.
    dims: usize,
    /// The last scored rollout's φ inputs (before, after) and directions, for `train`.
    scored: (Vec<f32>, Vec<f32>, Vec<f32>),
    device: Device,
}

#[derive(Serialize, Deserialize)]
struct MetraState {
    #[serde(with = "serde_bytes")]
    nets: Vec<u8>,
    #[serde(with = "serde_bytes")]
    optimizer: Vec<u8>,
}

impl Metra {
    /// φ drawn on `draw` (seeded by the caller), moved to `device`.
    pub fn new(config: &Config, motion: &ObsLayout, draw: &Device, device: &Device) -> Result<Self, ConfigError> {
        let metra = &config.metra;
        let input = resolve_input(metra, motion)?;
        let d_input = input.width();
        let (direction, dims) = match config.skills.prior {
            SkillPrior::Discrete => (
                Direction::Circle {
                    count: config.skills.count,
                },
                2,
            ),
            SkillPrior::UnitSphere => (Direction::Code, config.skills.dims),
            SkillPrior::Gaussian => {
                return Err(ConfigError::Invalid {
                    field: "skills.prior".into(),
                    problem: "must be \"unit_sphere\" (METRA's unit-length z) or \"discrete\" with a METRA objective"
                        .into(),
                })
            }
        };
        let nets_config = MlpConfig::new(d_input, dims)
            .with_hidden(metra.hidden.clone())
            .with_activation(config.policy.activation)
            .with_precision(config.train.precision);
        let nets = MetraNets {
            phi: nets_config.init(draw),
            log_lambda: Param::from_tensor(Tensor::<1>::full([1], metra.dual_init.ln(), draw)),
        };
        let _ = nets.clone().into_record(); // draw the parameters now, in the caller's order
        Ok(Self {
            nets: nets.fork(device),
            nets_config,
            optimizer: adam(config.ppo.adam_epsilon as f32),
            adam_epsilon: config.ppo.adam_epsilon,
            config: metra.clone(),
            input,
            direction,
            dims,
            scored: Default::default(),
            device: device.clone(),
        })
    }

    /// φ's inputs before and after every transition.
    fn phi_inputs(&self, t: &Transitions) -> (Vec<f32>, Vec<f32>) {
        match &self.input {
            Input::Planar => (t.planar_before.to_vec(), t.planar_after.to_vec()),
            Input::Motion(columns) => {
                let pick = |rows: &[f32]| {
                    rows.chunks(t.d_motion)
                        .flat_map(|row| columns.iter().map(|&c| row[c]))
                        .collect()
                };
                (pick(t.before), pick(t.after))
            }
        }
    }

    /// Every transition's z, n × `dims`.
    fn directions(&self, t: &Transitions) -> Vec<f32> {
        match self.direction {
            Direction::Code => t.codes.to_vec(),
            Direction::Circle { count } => t
                .skills
                .iter()
                .flat_map(|&k| {
                    let angle = std::f64::consts::TAU * k as f64 / count as f64;
                    [angle.cos() as f32, angle.sin() as f32]
                })
                .collect(),
        }
    }

    fn d_input(&self) -> usize {
        self.input.width()
    }

    /// φ(s′) − φ(s) of every transition, in blocks of rows, without gradients.
    fn displacements(&self, before: &[f32], after: &[f32], device: &Device) -> Vec<f32> {
        let (d, n) = (self.d_input(), before.len() / self.d_input());
        let phi = self.nets.valid().phi;
        let rows = |data: &[f32], rows: &Range<usize>| {
            tensor2(data[rows.start * d..rows.end * d].to_vec(), rows.len(), d, device)
        };
        // φ(s′) and φ(s) of each block side by side too.
        let blocks: Vec<Vec<f32>> = score_in_blocks(n, |block| {
            let (phi_after, phi_before) = rayon::join(
                || phi.forward(rows(after, &block)),
                || phi.forward(rows(before, &block)),
            );
            to_vec(phi_after - phi_before)
        });
        blocks.concat()
    }

    pub fn dual_variable(&self) -> f64 {
        self.nets.log_lambda.val().exp().into_scalar::<f32>() as f64
    }
}

/// `[metra] input` against the env's o^m layout.
fn resolve_input(metra: &MetraConfig, motion: &ObsLayout) -> Result<Input, ConfigError> {
    if metra.input.iter().any(|i| i == PLANAR_POSITION) {
        return Ok(Input::Planar);
    }
    let mut columns = Vec::new();
    for name in &metra.input {
        let range = motion.range(name).ok_or_else(|| ConfigError::Invalid {
            field: "metra.input".into(),
            problem: format!(
                "names `{name}`, which is neither `{PLANAR_POSITION}` nor a slice of o^m (it has: {})",
                motion.names().collect::<Vec<_>>().join(", ")
            ),
        })?;
        columns.extend(range);
    }
    Ok(Input::Motion(columns))
}

impl SkillObjective for Metra {
    /// r^S = (φ(s′) − φ(s))ᵀ z.
    fn reward(&mut self, transitions: &Transitions, device: &Device) -> (SkillReward, NamedValues) {
        let (before, after) = self.phi_inputs(transitions);
        let z = self.directions(transitions);
        let delta = self.displacements(&before, &after, device);
        let (rewards, squared): (Vec<f32>, Vec<f64>) = delta
            .chunks(self.dims)
            .zip(z.chunks(self.dims))
            .map(|(d, z)| {
                let inner: f32 = d.iter().zip(z).map(|(a, b)| a * b).sum();
                (inner, d.iter().map(|&a| (a as f64).powi(2)).sum::<f64>())
            })
            .unzip();
        let n = rewards.len().max(1) as f64;
        let stats = vec![
            (
                "metra_reward".to_string(),
                rewards.iter().map(|&r| r as f64).sum::<f64>() / n,
            ),
            (
                "metra_step_length".to_string(),
                squared.iter().map(|s| s.sqrt()).sum::<f64>() / n,
            ),
            ("metra_lambda".to_string(), self.dual_variable()),
        ];
        self.scored = (before, after, z);
        (SkillReward::single(rewards), stats)
    }

    fn draw_training(&self, samples: usize, rng: &mut ChaCha8Rng) -> Vec<Minibatches> {
        vec![Minibatches::draw(
            samples,
            self.config.epochs,
            self.config.minibatches,
            rng,
        )]
    }

    /// Dual gradient steps on φ and log λ over the scored rollout's transitions.
    fn train(&mut self, _transitions: &Transitions, device: &Device, draws: &[Minibatches]) {
        let (before, after, z) = &self.scored;
        let (d, dims) = (self.d_input(), self.dims);
        let mut nets = self.nets.clone();
        for ids in draws[0].iter() {
            let grads = gradients_over_blocks(&nets, ids, BLOCK_ROWS, |block, _| {
                let b = block.len();
                let x = tensor2(gather_rows(before, d, block), b, d, device);
                let y = tensor2(gather_rows(after, d, block), b, d, device);
                let z = tensor2(gather_rows(z, dims, block), b, dims, device);
                let delta = nets.phi.forward(y) - nets.phi.forward(x);
                let inner = (delta.clone() * z).sum_dim(1).reshape([b]);
                let constraint = (delta.square().sum_dim(1).reshape([b]).neg() + 1.0).clamp_max(self.config.dual_slack);
                let log_lambda = nets.log_lambda.val();
                let lambda = log_lambda.clone().exp().detach();
                let phi_loss = (inner + constraint.clone() * lambda).mean().neg();
                let dual_loss = log_lambda * constraint.detach().mean();
                phi_loss + dual_loss
            });
            nets = timed_apart(Phase::Adam, || {
                self.optimizer.step(self.config.learning_rate, nets, grads)
            });
        }
        self.nets = nets;
    }

    fn stat_names(&self) -> Vec<String> {
        ["metra_reward", "metra_step_length", "metra_lambda"]
            .map(String::from)
            .to_vec()
    }

    fn factor_names(&self) -> Vec<String> {
        vec!["distance".to_string()]
    }

    fn state(&self) -> Vec<u8> {
        let state = MetraState {
            nets: module_bytes(&self.nets),
            optimizer: optimizer_bytes(&self.optimizer),
        };
        bincode::serialize(&state).expect("METRA's state serializes")
    }

    fn restore(&mut self, state: &[u8], origin: &Path) -> Result<(), CheckpointError> {
        let state: MetraState = bincode::deserialize(state).map_err(|e| CheckpointError::Format {
            path: origin.to_path_buf(),
            message: format!("METRA's state: {e}"),
        })?;
        let fresh = MetraNets {
            phi: self.nets_config.init(&self.device),
            log_lambda: Param::from_tensor(Tensor::<1>::zeros([1], &self.device)),
        };
        self.nets = load_module(fresh, state.nets, "METRA's φ", origin)?;
        self.optimizer = load_optimizer(state.optimizer, self.adam_epsilon, "METRA's optimizer", origin)?;
        Ok(())
    }

    fn non_finite_parameters(&self) -> Option<String> {
        first_non_finite(&self.nets).map(|p| format!("METRA's {p}"))
    }

    fn num_params(&self) -> usize {
        self.nets.num_params()
    }
}
