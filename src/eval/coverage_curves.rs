//! Coverage over training: the policy snapshots a run kept (`train.eval_every`), each rolled out
//! and measured like the final policy, under the table's bounds.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::config::EvalConfig;
use super::coverage::Bounds;
use super::plots::{Curve, Panel};
use super::report::{read_log_columns, CoverageRow, COVERAGE_FIELDS};
use super::rollout::{EvalError, TrainedPolicy};
use super::skills::{write_file, EvaluatedSkills};
use crate::algo::RunDir;

/// One snapshot of a run, measured.
#[derive(Debug, Clone)]
pub struct CoveragePoint {
    pub iteration: usize,
    pub env_steps: f64,
    pub row: CoverageRow,
}

/// Where a run's coverage over training, measured under the bounds of the table `table`, is kept:
/// the snapshots themselves stay out of results/ (about 1 MB each), their evaluation goes in. A
/// run shared by two tables has one file per table.
pub fn cache_path(dir: &Path, table: &str) -> PathBuf {
    dir.join(format!("coverage_over_training-{table}.csv"))
}

/// Every snapshot of the run in `dir`, rolled out and measured under `bounds`, the bounds of the
/// table `table` (samples outside them count in the edge bins), written to its cache. A run whose
/// snapshots are gone (a clone of results/) is read from the cache instead, as measured when the
/// table was last built from them. Empty for a run without either.
pub fn coverage_over_training(
    dir: &Path,
    table: &str,
    eval: &EvalConfig,
    bounds: &Bounds,
) -> Result<Vec<CoveragePoint>, EvalError> {
    let snapshots = RunDir::new(dir).list_snapshots();
    if snapshots.is_empty() {
        return read_cache(&cache_path(dir, table));
    }
    let mut points = Vec::new();
    for (iteration, path) in snapshots {
        let policy = TrainedPolicy::from_snapshot(&path)?;
        let skills = EvaluatedSkills::new(&policy, &policy.config.env, eval)?;
        let per_iteration = (policy.config.env.num_envs * policy.config.train.steps_per_env) as f64;
        points.push(CoveragePoint {
            iteration,
            env_steps: iteration as f64 * per_iteration,
            row: skills.coverage(bounds, eval),
        });
    }
    write_cache(&cache_path(dir, table), &points, eval)?;
    Ok(points)
}

/// Coverage over training as two panels: the paper's metric on top, upright coverage below, each
/// group's seed mean and band against env steps. `groups`: a name and its runs' curves (a run
/// without snapshots has an empty one and is left out).
pub fn coverage_panels(groups: &[(String, Vec<&[CoveragePoint]>)], eval: &EvalConfig) -> [Panel; 2] {
    let curves = |pick: fn(&CoverageRow) -> f64| -> Vec<Curve> {
        groups
            .iter()
            .map(|(name, runs)| {
                let seeds: Vec<Vec<(f64, f64)>> = runs
                    .iter()
                    .filter(|c| !c.is_empty())
                    .map(|c| c.iter().map(|p| (p.env_steps / 1e6, 100.0 * pick(&p.row))).collect())
                    .collect();
                Curve::over_seeds(name, &seeds)
            })
            .collect()
    };
    [
        Panel {
            title: "Coverage over training (paper's metric; seed mean, min–max band)".into(),
            x_label: "env steps (millions)".into(),
            y_label: "coverage (%)".into(),
            curves: curves(|r| r.marginal),
        },
        Panel {
            title: format!(
                "Upright skills' coverage after {} s (seed mean, min–max band)",
                eval.transient_s
            ),
            x_label: "env steps (millions)".into(),
            y_label: "upright coverage (%)".into(),
            curves: curves(|r| r.upright_marginal),
        },
    ]
}

fn write_cache(path: &Path, points: &[CoveragePoint], eval: &EvalConfig) -> Result<(), EvalError> {
    let columns: Vec<&str> = CoverageRow::default().fields(eval).map(|f| f.column).to_vec();
    let mut csv = format!("iteration,env_steps,{}\n", columns.join(","));
    for p in points {
        let values: Vec<String> = p.row.fields(eval).iter().map(|f| format!("{:.6}", f.value)).collect();
        let _ = writeln!(csv, "{},{},{}", p.iteration, p.env_steps, values.join(","));
    }
    write_file(path, &csv)
}

fn read_cache(path: &Path) -> Result<Vec<CoveragePoint>, EvalError> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let eval = EvalConfig::default();
    let mut names = vec!["iteration", "env_steps"];
    names.extend(CoverageRow::default().fields(&eval).map(|f| f.column));
    read_log_columns(path, &names)?
        .into_iter()
        .map(|row| {
            let value = |i: usize| {
                row[i].ok_or_else(|| EvalError::Usage(format!("{}: a row lacks {}", path.display(), names[i])))
            };
            let mut values = [0.0; COVERAGE_FIELDS];
            for (i, v) in values.iter_mut().enumerate() {
                *v = value(i + 2)?;
            }
            Ok(CoveragePoint {
                iteration: value(0)? as usize,
                env_steps: value(1)?,
                row: CoverageRow::from_values(values),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cache_reads_back_what_was_written() {
        let eval = EvalConfig::default();
        let row = CoverageRow::from_values(std::array::from_fn(|i| 0.05 * i as f64 + 0.01));
        let values: Vec<f64> = row.fields(&eval).iter().map(|f| f.value).collect();
        assert_eq!(
            values,
            (0..COVERAGE_FIELDS).map(|i| 0.05 * i as f64 + 0.01).collect::<Vec<_>>()
        );
        let points = vec![
            CoveragePoint {
                iteration: 0,
                env_steps: 0.0,
                row: CoverageRow::default(),
            },
            CoveragePoint {
                iteration: 50,
                env_steps: 307_200.0,
                row,
            },
        ];
        let path = std::env::temp_dir().join(format!("modskill-curve-{}.csv", std::process::id()));
        write_cache(&path, &points, &eval).unwrap();
        let back = read_cache(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!((back[1].iteration, back[1].env_steps), (50, 307_200.0));
        let again: Vec<f64> = back[1].row.fields(&eval).iter().map(|f| f.value).collect();
        assert!(again.iter().zip(&values).all(|(a, b)| (a - b).abs() < 1e-6));
    }
}
