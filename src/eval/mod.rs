//! Evaluation, the metrics layer: skill rollouts and what is measured of them (the coverage
//! metric, the physics audit, seed statistics). Experiments (`crate::experiments`) run on it, and
//! publishing (`crate::publish`, `crate::render`) draws what it measured.

mod audit;
mod config;
mod coverage;
mod files;
mod identity;
mod locomotion;
mod report;
mod rollout;
mod skills;
mod stats;
mod task;
mod task_audit;
mod transfer;

pub use audit::{
    audit_csv, audit_limits, audit_markdown, audit_physics, audit_skill, AuditFlag, AuditLimits, PhysicsAudit,
    SkillAudit, MIN_SWING_S,
};
pub use config::{CoverageBounds, EvalConfig};
pub use coverage::{coverage, joint_coverage, marginal_coverage, Bounds, DIMENSIONS, JOINT_PAIRS};
pub use files::write_file;
pub use identity::{mean_accuracy, RunObjective};
pub use locomotion::{moving_height_range, planar_cells, sector, travel_directions, PLANAR_CELL_M, TRAVEL_SECTORS};
pub use report::{
    all_samples, bounds_description, coverage_row, field_scale, read_log_columns, skill_summary, table_bounds,
    upright_samples, write_qpos_csv, write_trajectory_csv, CoverageField, CoverageRow, COVERAGE_FIELDS,
    PAPER_COVERAGE_FIELDS,
};
pub use rollout::{evaluation_env, rollout_skills, rollout_skills_in, EvalError, SkillTrajectory, TrainedPolicy};
pub use skills::{comparison_markdown, EvaluatedSkills, OtherPhysics};
pub use stats::{difference, median, t_975, SeedStats};
pub use task::{
    range_text, run_task_episodes, CommandSample, Controller, LibrarySkill, PolicyController, SkillLibrary,
    TaskEpisode, TaskSummary, VelocityRange,
};
pub use task_audit::TaskAudit;
pub use transfer::{
    identity_pair, read_transfer_summaries, skill_transfers, transfer_csv, transfer_markdown, velocity_kept, Outcome,
    SkillTransfer, TransferRow, TransferSummary, KEPT_ABSOLUTE, KEPT_RELATIVE, TRANSFER_ROWS,
};
