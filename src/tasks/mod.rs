//! Tasks that use a robot: velocity commands and goal reaching, each a `Task` (its observation,
//! reward terms and per-env state) put on any `VecEnv` by `TaskVecEnv`. A new task is one file
//! and a variant of `[task] kind`.

mod config;
mod goal;
mod task;
mod task_env;
mod velocity;

pub use config::{GoalTaskConfig, SkillsFrom, TaskConfig, TaskKind, TaskMethod, VelocityTaskConfig};
pub use goal::{GoalState, GoalTask};
pub use task::{into_heading_frame, Pose, PoseReader, Task};
pub use task_env::TaskVecEnv;
pub use velocity::{VelocityState, VelocityTask};
