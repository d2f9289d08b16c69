//! Coverage over training: the policy snapshots a run kept (`train.eval_every`), each rolled out
//! and measured like the final policy, under the table's bounds.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::algo::RunDir;
use crate::eval::write_file;
use crate::eval::Bounds;
use crate::eval::EvalConfig;
use crate::eval::EvaluatedSkills;
use crate::eval::{read_log_columns, CoverageRow, COVERAGE_FIELDS, PAPER_COVERAGE_FIELDS};
use crate::eval::{EvalError, TrainedPolicy};
use crate::publish::{Curve, Panel};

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
/// table `table` (samples outside them count in the edge bins), written to its cache with those
/// bounds. A run whose snapshots are gone (a clone of results/) is read from the cache instead, as
/// measured when the table was last built from them; a cache measured under other bounds is an
/// error, since it cannot be measured again. Empty for a run without either.
pub fn coverage_over_training(
    dir: &Path,
    table: &str,
    eval: &EvalConfig,
    bounds: &Bounds,
) -> Result<Vec<CoveragePoint>, EvalError> {
    let snapshots = RunDir::new(dir).list_snapshots();
    if snapshots.is_empty() {
        return read_cache(&cache_path(dir, table), bounds);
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
    write_cache(&cache_path(dir, table), &points, eval, bounds)?;
    Ok(points)
}

/// Coverage over training as two panels: the paper's metric on top, upright coverage below, each
/// group's seed mean and band against env steps. `groups`: a name and its runs' curves (a run
/// without snapshots has an empty one and is left out).
pub fn coverage_panels(groups: &[(String, Vec<&[CoveragePoint]>)], eval: &EvalConfig) -> [Panel; 2] {
    let curves = |pick: fn(&CoverageRow) -> f64| -> Vec<Curve> {
        groups
            .iter()
            .filter(|(_, runs)| runs.iter().any(|c| !c.is_empty()))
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

/// The cache's columns that hold the bounds its coverage was measured under.
fn bounds_columns() -> Vec<String> {
    ["lo", "hi"]
        .iter()
        .flat_map(|side| (0..9).map(move |d| format!("bounds_{side}_{d}")))
        .collect()
}

fn write_cache(path: &Path, points: &[CoveragePoint], eval: &EvalConfig, bounds: &Bounds) -> Result<(), EvalError> {
    let columns: Vec<&str> = CoverageRow::default().fields(eval).map(|f| f.column).to_vec();
    let mut csv = format!(
        "iteration,env_steps,{},{}\n",
        columns.join(","),
        bounds_columns().join(",")
    );
    // Shortest round-trip formatting: the bounds read back as written.
    let bounds: Vec<String> = bounds.lo.iter().chain(&bounds.hi).map(|b| b.to_string()).collect();
    for p in points {
        let values: Vec<String> = p.row.fields(eval).iter().map(|f| format!("{:.6}", f.value)).collect();
        let _ = writeln!(
            csv,
            "{},{},{},{}",
            p.iteration,
            p.env_steps,
            values.join(","),
            bounds.join(",")
        );
    }
    write_file(path, &csv)
}

/// A cache written before it kept its bounds is read unchecked.
fn read_cache(path: &Path, bounds: &Bounds) -> Result<Vec<CoveragePoint>, EvalError> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let eval = EvalConfig::default();
    let mut names = vec!["iteration", "env_steps"];
    let columns = CoverageRow::default().fields(&eval).map(|f| f.column);
    // A cache written before the locomotion metrics lacks their columns: they read as NaN.
    let has_locomotion = read_log_columns(path, &columns[PAPER_COVERAGE_FIELDS..]).is_ok();
    let present = if has_locomotion {
        COVERAGE_FIELDS
    } else {
        PAPER_COVERAGE_FIELDS
    };
    names.extend(&columns[..present]);
    let bound_names = bounds_columns();
    let has_bounds = read_log_columns(path, &[bound_names[0].as_str()]).is_ok();
    if has_bounds {
        names.extend(bound_names.iter().map(String::as_str));
    }
    let rows = read_log_columns(path, &names)?;
    let expected: Vec<f64> = bounds.lo.iter().chain(&bounds.hi).copied().collect();
    let measured_under = 2 + present;
    // Within float noise: another CPU's kernels may round the rollouts, and so the bounds, apart.
    let near = |b: Option<f64>, e: f64| b.is_some_and(|b| (b - e).abs() <= 1e-6 * (1.0 + e.abs()));
    let same_bounds = |row: &[Option<f64>]| row[measured_under..].iter().zip(&expected).all(|(b, e)| near(*b, *e));
    if has_bounds && !rows.iter().all(|r| same_bounds(r)) {
        return Err(EvalError::Usage(format!(
            "{} was measured under other coverage bounds than this table's (another set of runs, or other [eval] \
             settings), and the run's snapshots are gone, so it cannot be measured again: build the table from the \
             same runs, or restore the snapshots",
            path.display()
        )));
    }
    rows.into_iter()
        .map(|row| {
            let value = |i: usize| {
                row[i].ok_or_else(|| EvalError::Usage(format!("{}: a row lacks {}", path.display(), names[i])))
            };
            let mut values = [f64::NAN; COVERAGE_FIELDS];
            for (i, v) in values.iter_mut().take(present).enumerate() {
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
        let dir = crate::scratch::ScratchDir::new("curve-test").unwrap();
        let path = dir.join("curve.csv");
        let bounds = Bounds {
            lo: std::array::from_fn(|d| -1.0 / (d as f64 + 3.0)),
            hi: std::array::from_fn(|d| 0.1 * d as f64 + 1.0 / 7.0),
        };
        write_cache(&path, &points, &eval, &bounds).unwrap();
        let back = read_cache(&path, &bounds).unwrap();
        let mut noisy = bounds;
        noisy.lo[2] += 1e-12;
        assert_eq!(
            read_cache(&path, &noisy).unwrap().len(),
            2,
            "float noise is the same bounds"
        );
        let mut other = bounds;
        other.hi[4] += 1e-3;
        let refused = read_cache(&path, &other).unwrap_err().to_string();
        assert!(refused.contains("other coverage bounds"), "{refused}");
        assert_eq!(back.len(), 2);
        assert_eq!((back[1].iteration, back[1].env_steps), (50, 307_200.0));
        let again: Vec<f64> = back[1].row.fields(&eval).iter().map(|f| f.value).collect();
        assert!(again.iter().zip(&values).all(|(a, b)| (a - b).abs() < 1e-6));
    }
}
