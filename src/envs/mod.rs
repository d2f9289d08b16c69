//! Environments: the `VecEnv` interface, the MuJoCo A1 (and its MJCF model), and a 2-D point
//! mass for fast algorithm tests.

mod a1_env;
mod a1_model;
mod a1_vec;
mod check;
mod config;
mod layout;
mod motor;
mod point_mass;
mod randomization;
mod vec_env;

pub use a1_env::{
    regularization_terms, rotate_into_body, A1Context, A1Env, A1EnvSnapshot, BaseState, GroundContacts, PhysicsSample,
    RegularizationInputs, MOTION_OBS, NUM_JOINTS, POLICY_OBS, REWARD_TERMS,
};
pub use a1_model::{joint_names, A1Model, GeomRole, ModelError, A1_MJCF, LEGS};
pub use a1_vec::{A1EnvError, A1VecEnv};
pub use check::{check_env, CheckReport};
pub use config::{
    A1Config, ContactConfig, FrictionCone, PointMassConfig, PushConfig, RandomizationConfig, Randomized,
    RegularizationConfig, ResetConfig,
};
pub use layout::{ObsLayout, ObsSlice};
pub use motor::{MotorConfig, MotorKind, MotorOutput};
pub use point_mass::PointMassVecEnv;
pub use randomization::{EpisodeParams, MAX_ACTION_DELAY};
pub use vec_env::{EnvError, StepBuffers, StepRow, VecEnv};
