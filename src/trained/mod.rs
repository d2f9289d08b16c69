//! Trained skills as a component: the frozen skill policy of a run folder (its policy.bin with
//! the observation normalizer), and a `VecEnv` whose action is a skill held for a number of
//! steps of that policy, for whatever consumes skills (evaluation, export, a high-level task).

mod policy;
mod skill_env;
mod skill_policy;

pub use policy::{TrainedPolicy, TrainedPolicyError};
pub use skill_env::SkillVecEnv;
pub use skill_policy::{discrete_choice, SkillPolicy};
