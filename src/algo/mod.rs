//! The learning side: PPO, rollout storage and GAE, the skill objectives (the paper's DIAYN
//! discriminators) and the skill prior, and the trainer that ties them to a `VecEnv` (the
//! paper's Algorithm 1).

mod adam;
mod algorithm;
mod balance;
mod checkpoint;
mod checkpoint_writer;
mod config;
mod device;
mod diayn;
mod episodes;
mod factorized;
mod grad_clip;
mod log;
mod metra;
mod minibatches;
mod no_objective;
mod normalizer;
mod objective;
mod phases;
mod policy_input;
mod ppo;
mod ppo_loss;
mod registry;
mod row_blocks;
mod run;
mod run_dir;
mod skills;
mod storage;
mod tensors;
mod trainer;

pub use adam::adam;
pub use algorithm::OnPolicyAlgorithm;
pub use balance::HeadBalance;
pub use checkpoint::{check_resumable, module_bytes, Checkpoint, CheckpointError, PolicySnapshot};
pub use checkpoint_writer::CheckpointWriter;
pub use config::{
    unit_vector, AlgorithmKind, DeviceKind, MetraConfig, ObjectiveKind, PolicyConfig, PpoConfig, SkillPrior,
    SkillsConfig, TrainConfig, PLANAR_POSITION,
};
pub use device::DeviceError;
pub use diayn::{discriminator_rewards, judge_batch, skill_reward, Diayn, DiscriminatorStats, DiscriminatorTrainer};
pub use episodes::EpisodeTracker;
pub use factorized::Factorized;
pub use grad_clip::clip_global_grad_norm;
pub use log::{log_columns, log_fields, IterationStats, LogError, MetricsLog, NamedValues};
pub use metra::Metra;
pub use minibatches::Minibatches;
pub use normalizer::RunningNorm;
pub use objective::{SkillObjective, SkillReward, Transitions};
pub use phases::{
    add_apart, collect_apart, process_cpu_seconds, timed_apart, Phase, PhaseClock, PhaseSpan, PhaseTimes,
};
pub use policy_input::PolicyInput;
pub use ppo::{Ppo, PpoStats};
pub use registry::value_heads;
pub use row_blocks::BLOCK_ROWS;
pub use run::train_resumably;
pub use run_dir::{RunDir, TrainingLock};
pub use skills::{RewardMix, Skills};
pub use storage::{gae, GaeInputs, Rollout};
pub use tensors::{first_non_finite, gather_rows, skill_tensor, tensor1, tensor2};
pub use trainer::{draw_parameters, TrainError, Trainer};
