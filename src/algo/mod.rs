//! The learning side: PPO, rollout storage and GAE, the skill objectives (the paper's DIAYN
//! discriminators) and the skill prior, and the trainer that ties them to a `VecEnv` (the
//! paper's Algorithm 1).

mod algorithm;
mod checkpoint;
mod config;
mod device;
mod diayn;
mod episodes;
mod grad_clip;
mod log;
mod normalizer;
mod objective;
mod policy_input;
mod ppo;
mod registry;
mod run;
mod run_dir;
mod skills;
mod storage;
mod tensors;
mod trainer;

pub use algorithm::OnPolicyAlgorithm;
pub use checkpoint::{check_resumable, Checkpoint, CheckpointError, PolicySnapshot};
pub use config::{
    unit_vector, AlgorithmKind, DeviceKind, ObjectiveKind, PolicyConfig, PpoConfig, SkillPrior, SkillsConfig,
    TrainConfig,
};
pub use device::DeviceError;
pub use diayn::{judge_batch, skill_reward, Diayn, DiscriminatorStats, DiscriminatorTrainer};
pub use episodes::EpisodeTracker;
pub use grad_clip::clip_global_grad_norm;
pub use log::{log_columns, log_fields, IterationStats, LogError, MetricsLog, NamedValues};
pub use normalizer::RunningNorm;
pub use objective::{SkillObjective, Transitions};
pub use policy_input::PolicyInput;
pub use ppo::{Ppo, PpoStats};
pub use run::train_resumably;
pub use run_dir::{RunDir, TrainingLock};
pub use skills::{RewardMix, Skills};
pub use storage::{gae, GaeInputs, Rollout};
pub use tensors::{first_non_finite, gather_rows, skill_tensor, tensor1, tensor2};
pub use trainer::{TrainError, Trainer};
