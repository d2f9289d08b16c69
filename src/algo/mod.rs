//! The learning side: PPO, rollout storage and GAE, the skill prior and intrinsic reward,
//! and the trainer that ties them to a `VecEnv` (the paper's Algorithm 1).

mod algorithm;
mod checkpoint;
mod config;
mod device;
mod episodes;
mod grad_clip;
mod log;
mod normalizer;
mod policy_input;
mod ppo;
mod run_dir;
mod skills;
mod storage;
mod trainer;

pub use algorithm::{AlgorithmKind, AlgorithmState, OnPolicyAlgorithm};
pub use checkpoint::{check_resumable, Checkpoint, CheckpointError, PolicySnapshot};
pub use config::{DeviceKind, PolicyConfig, PpoConfig, SkillsConfig, TrainConfig};
pub use device::DeviceError;
pub use episodes::EpisodeTracker;
pub use grad_clip::clip_global_grad_norm;
pub use log::{LogError, MetricsLog};
pub use normalizer::RunningNorm;
pub use policy_input::PolicyInput;
pub use ppo::{Ppo, PpoStats};
pub use run_dir::{RunDir, TrainingLock};
pub use skills::{judge_batch, skill_reward, DiscriminatorStats, DiscriminatorTrainer, RewardMix, Skills};
pub use storage::{gae, GaeInputs, Rollout};
pub use trainer::{log_columns, log_fields, train_resumably, IterationStats, TrainError, Trainer};
