//! Experiments: a run evaluated (in its physics or beside other physics), the paper's ablation grid (its cells, their run folders and locks, training,
//! evaluation and report), comparisons of runs under shared bounds, and coverage over training
//! from the runs' snapshots.

mod ablation;
mod compare;
mod coverage_curves;
mod downstream;
mod downstream_gallery;
mod evaluate;
mod objectives;
mod variants;

pub use ablation::{report, train_cells, Ablation, AblationPlan};
pub use compare::{compare_into, compare_runs, plot_reward_curves, reward_balance, ComparedRuns, RewardBalance};
pub use downstream::{headline, kind_name, select_ways, DownstreamPlan, SkillSource, Way, SKILL_SOURCES};
pub use evaluate::{coverage_text, evaluate_run, evaluation_folder, transfer, with_settle, write_transfer};
pub use variants::variant_of;
