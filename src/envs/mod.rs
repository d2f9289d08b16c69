//! Environments: the `VecEnv` interface, a legged robot in MuJoCo (any robot of a robot file and
//! its MJCF: the built-in A1 and Go2), and a 2-D point mass for fast algorithm tests.

mod check;
mod config;
mod layout;
mod motor;
mod per_joint;
mod point_mass;
mod randomization;
mod randomization_config;
mod recording;
mod robot;
mod robot_env;
mod robot_model;
mod robot_vec;
mod vec_env;

pub use check::{check_env, CheckReport};
pub use config::{ContactConfig, EnvConfig, FrictionCone, PointMassConfig, RegularizationConfig, ResetConfig};
pub use layout::{ObsLayout, ObsSlice};
pub use motor::{Motor, MotorConfig, MotorKind, MotorOutput};
pub use per_joint::PerJoint;
pub use point_mass::PointMassVecEnv;
pub use randomization::{EpisodeParams, MAX_ACTION_DELAY};
pub use randomization_config::{ObservationNoise, PushConfig, RandomizationConfig, Randomized};
pub use recording::{PhysicsSample, Recording};
pub use robot::{built_in_mjcf, built_in_robots, Leg, Mjcf, Robot, RobotFile, RobotSource};
pub use robot_env::{
    heading_of, regularization_terms, rotate_into_body, BaseState, GroundContacts, RegularizationInputs, RobotContext,
    RobotEnv, RobotEnvSnapshot, REWARD_TERMS,
};
pub use robot_model::{GeomRole, ModelError, RobotModel};
pub use robot_vec::{RobotEnvError, RobotVecEnv};
pub use vec_env::{ActionSpace, EnvError, StepBuffers, StepRow, VecEnv};
