//! Evaluation: skill rollouts, the coverage metric, the figures, and the two ablations.

mod ablation;
mod audit;
mod claims;
mod compare;
mod config;
mod coverage;
mod coverage_curves;
mod files;
mod plots;
mod report;
mod rollout;
mod skills;
mod stats;

pub use ablation::{report, train_cells, Ablation, AblationPlan};
pub use audit::{audit_csv, audit_limits, audit_markdown, audit_skill, AuditFlag, AuditLimits, SkillAudit};
pub use claims::{claims_markdown, claims_path};
pub use compare::{compare_runs, plot_reward_curves, reward_balance, variant_of, ComparedRuns, RewardBalance};
pub use config::{CoverageBounds, EvalConfig};
pub use coverage::{coverage, joint_coverage, marginal_coverage, Bounds, DIMENSIONS, JOINT_PAIRS};
pub use files::write_file;
pub use plots::{plot_coverage, plot_panels, register_font, variant_color, variant_label, Curve, Panel};
pub use report::{
    all_samples, bounds_description, coverage_row, read_log_columns, skill_summary, table_bounds, upright_samples,
    write_qpos_csv, write_trajectory_csv, CoverageField, CoverageRow,
};
pub use rollout::{evaluation_env, rollout_skills, rollout_skills_in, EvalError, SkillTrajectory, TrainedPolicy};
pub use skills::{comparison_markdown, EvaluatedSkills, OtherPhysics};
pub use stats::{difference, t_975, SeedStats};
