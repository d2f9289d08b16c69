//! Experiments: the paper's ablation grid (its cells, their run folders and locks, training,
//! evaluation and report), comparisons of runs under shared bounds, and coverage over training
//! from the runs' snapshots.

mod ablation;
mod compare;
mod coverage_curves;

pub use ablation::{report, train_cells, Ablation, AblationPlan};
pub use compare::{compare_runs, plot_reward_curves, reward_balance, variant_of, ComparedRuns, RewardBalance};
