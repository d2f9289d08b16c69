//! modskill: MOD-Skill (multi-discriminator DIAYN + Orthogonal Mixture-of-Experts policy,
//! trained with PPO) for the Unitree A1 in MuJoCo.

pub mod algo;
pub mod allocator;
pub mod bench;
pub mod config;
pub mod envs;
pub mod eval;
pub mod experiments;
pub mod export;
pub mod models;
pub mod publish;
pub mod render;
pub mod robot_training;
pub mod scratch;
pub mod task_training;
pub mod tasks;
pub mod trained;
pub mod validate;
