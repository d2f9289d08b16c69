//! The per-iteration metrics log: what one iteration measured, its columns, and the CSV file they
//! are appended to as training goes.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use super::phases::{PhaseSpan, PhaseTimes};

/// Statistics of one iteration by name, in the order of their log columns.
pub type NamedValues = Vec<(String, f64)>;

/// What one iteration measured.
#[derive(Debug, Clone, PartialEq)]
pub struct IterationStats {
    pub iteration: usize,
    pub env_steps: u64,
    pub wall_time_s: f64,
    /// Means over recent finished episodes: total return, skill-reward sum, each weighted
    /// regularization term's sum, length in steps. None until an episode has finished.
    pub episode: Option<(Vec<f64>, f64)>,
    /// Mean r^S per step of this rollout.
    pub skill_reward: f64,
    /// The skill objective's statistics (a discriminator's accuracy and loss, …).
    pub objective: NamedValues,
    /// The algorithm's statistics (PPO's losses, KL, learning rate, action std, …).
    pub algorithm: NamedValues,
    pub falls: usize,
    pub timeouts: usize,
    pub divergence_resets: u64,
    pub rollout_steps_per_s: f64,
    pub update_steps_per_s: f64,
    pub total_steps_per_s: f64,
    /// Where the iteration's time went (not logged: the bench reports it).
    pub phases: PhaseTimes,
    /// When each of its phases ran, in order (the bench's products by phase).
    pub phase_spans: Vec<PhaseSpan>,
}

impl IterationStats {
    /// The objective's or the algorithm's statistic `name`.
    pub fn value(&self, name: &str) -> Option<f64> {
        self.objective
            .iter()
            .chain(&self.algorithm)
            .find(|(n, _)| n == name)
            .map(|(_, v)| *v)
    }

    /// The first quantity of this iteration that is NaN or infinite, by its column's name.
    pub fn first_non_finite(&self) -> Option<String> {
        let skill = ("skill_reward_per_step".to_string(), self.skill_reward);
        self.algorithm
            .iter()
            .chain(std::iter::once(&skill))
            .chain(&self.objective)
            .find(|(_, v)| !v.is_finite())
            .map(|(name, v)| format!("{name} ({v})"))
    }
}

/// One log row: every column's name beside its value (None where there is none yet, e.g. the
/// episode means before the first episode has ended).
pub fn log_fields(s: &IterationStats, reward_terms: &[&str]) -> Vec<(String, Option<f64>)> {
    let mut fields: Vec<(String, Option<f64>)> = vec![
        ("iteration".into(), Some(s.iteration as f64)),
        ("env_steps".into(), Some(s.env_steps as f64)),
        ("wall_time_s".into(), Some(s.wall_time_s)),
    ];
    let episode = |i: usize| s.episode.as_ref().map(|(means, _)| means[i]);
    fields.push(("episode_return".into(), episode(0)));
    fields.push(("episode_skill_reward".into(), episode(1)));
    for (t, term) in reward_terms.iter().enumerate() {
        fields.push((format!("episode_{term}"), episode(2 + t)));
    }
    fields.push(("episode_length".into(), s.episode.as_ref().map(|(_, length)| *length)));
    fields.push(("skill_reward_per_step".into(), Some(s.skill_reward)));
    for (name, value) in s.objective.iter().chain(&s.algorithm) {
        fields.push((name.clone(), Some(*value)));
    }
    for (name, value) in [
        ("falls", s.falls as f64),
        ("timeouts", s.timeouts as f64),
        ("divergence_resets", s.divergence_resets as f64),
        ("rollout_steps_per_s", s.rollout_steps_per_s),
        ("update_steps_per_s", s.update_steps_per_s),
        ("total_steps_per_s", s.total_steps_per_s),
    ] {
        fields.push((name.into(), Some(value)));
    }
    fields
}

/// The names of the log's columns for an env with these reward terms, an objective and an
/// algorithm with these statistics: those of `log_fields`.
pub fn log_columns(reward_terms: &[&str], objective: &[String], algorithm: &[String]) -> Vec<String> {
    let zeros = |names: &[String]| names.iter().map(|n| (n.clone(), 0.0)).collect();
    let template = IterationStats {
        iteration: 0,
        env_steps: 0,
        wall_time_s: 0.0,
        episode: None,
        skill_reward: 0.0,
        objective: zeros(objective),
        algorithm: zeros(algorithm),
        falls: 0,
        timeouts: 0,
        divergence_resets: 0,
        rollout_steps_per_s: 0.0,
        update_steps_per_s: 0.0,
        total_steps_per_s: 0.0,
        phases: PhaseTimes::default(),
        phase_spans: Vec::new(),
    };
    log_fields(&template, reward_terms)
        .into_iter()
        .map(|(name, _)| name)
        .collect()
}

#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("metrics log {path}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("metrics log {path} has the columns `{found}`, expected `{expected}`")]
    Columns {
        path: PathBuf,
        found: String,
        expected: String,
    },
}

pub struct MetricsLog {
    path: PathBuf,
    file: File,
    columns: usize,
}

impl MetricsLog {
    fn io(path: &Path) -> impl Fn(std::io::Error) -> LogError + '_ {
        move |source| LogError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// A new log with this header (replacing any file there).
    pub fn create(path: &Path, header: &[String]) -> Result<Self, LogError> {
        let mut file = File::create(path).map_err(Self::io(path))?;
        writeln!(file, "{}", header.join(",")).map_err(Self::io(path))?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
            columns: header.len(),
        })
    }

    /// Reopens a log to continue after `completed` iterations, repairing what can be repaired
    /// exactly: rows of later iterations (written after the checkpoint being resumed) and a
    /// partial last row (the write an interruption cut short) are dropped, so none is
    /// duplicated. What cannot be repaired (iterations missing from the log) is returned as a
    /// note for the user, with the repairs made.
    pub fn resume(path: &Path, header: &[String], completed: usize) -> Result<(Self, Vec<String>), LogError> {
        let reader = BufReader::new(File::open(path).map_err(Self::io(path))?);
        let mut lines = reader.lines();
        let found = lines.next().transpose().map_err(Self::io(path))?.unwrap_or_default();
        let expected = header.join(",");
        if found != expected {
            return Err(LogError::Columns {
                path: path.to_path_buf(),
                found,
                expected,
            });
        }
        let mut notes = Vec::new();
        let (mut kept, mut iterations) = (vec![found], Vec::new());
        let (mut later, mut malformed) = (0, 0);
        for line in lines {
            let line = line.map_err(Self::io(path))?;
            let iteration: Option<usize> = line.split(',').next().and_then(|v| v.parse().ok());
            match iteration {
                _ if line.split(',').count() != header.len() => malformed += 1,
                Some(it) if it <= completed => {
                    iterations.push(it);
                    kept.push(line);
                }
                Some(_) => later += 1,
                None => malformed += 1,
            }
        }
        if later > 0 {
            notes.push(format!(
                "{}: dropped {later} row(s) logged after the checkpoint's iteration {completed}",
                path.display()
            ));
        }
        if malformed > 0 {
            notes.push(format!(
                "{}: dropped {malformed} partial or malformed row(s) (an interrupted write)",
                path.display()
            ));
        }
        let missing: Vec<usize> = (1..=completed).filter(|it| !iterations.contains(it)).collect();
        if let (Some(first), Some(last)) = (missing.first(), missing.last()) {
            notes.push(format!(
                "{}: {} of the checkpoint's {completed} iterations have no row (first {first}, last {last}); \
                 training goes on, but the log cannot be repaired: those rows are lost",
                path.display(),
                missing.len()
            ));
        }
        let tmp = path.with_extension("csv.tmp");
        std::fs::write(&tmp, kept.join("\n") + "\n").map_err(Self::io(&tmp))?;
        std::fs::rename(&tmp, path).map_err(Self::io(path))?;
        let file = OpenOptions::new().append(true).open(path).map_err(Self::io(path))?;
        Ok((
            Self {
                path: path.to_path_buf(),
                file,
                columns: header.len(),
            },
            notes,
        ))
    }

    /// Appends one row (empty fields where a value is missing) and flushes it to disk.
    pub fn append(&mut self, row: &[Option<f64>]) -> Result<(), LogError> {
        debug_assert_eq!(row.len(), self.columns);
        let fields: Vec<String> = row
            .iter()
            .map(|v| v.map_or(String::new(), |x| format!("{x}")))
            .collect();
        writeln!(self.file, "{}", fields.join(",")).map_err(Self::io(&self.path))?;
        self.file.flush().map_err(Self::io(&self.path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resume_drops_rows_past_the_checkpoint() {
        let dir = crate::scratch::ScratchDir::new("log-test").unwrap();
        let path = dir.join("log.csv");
        let header = vec!["iteration".to_string(), "x".to_string()];
        let mut log = MetricsLog::create(&path, &header).unwrap();
        for it in 1..=5 {
            log.append(&[Some(it as f64), if it == 2 { None } else { Some(0.5) }])
                .unwrap();
        }
        let (mut log, notes) = MetricsLog::resume(&path, &header, 3).unwrap();
        assert_eq!(notes.len(), 1, "{notes:?}");
        assert!(notes[0].contains("dropped 2 row(s)"), "{notes:?}");
        log.append(&[Some(4.0), Some(9.0)]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, "iteration,x\n1,0.5\n2,\n3,0.5\n4,9\n");
        // A row cut mid-write is dropped; iterations missing from the log are reported.
        std::fs::write(&path, "iteration,x\n1,0.5\n4,0.5\n5").unwrap();
        let (_, notes) = MetricsLog::resume(&path, &header, 5).unwrap();
        let all = notes.join("\n");
        assert!(all.contains("1 partial or malformed"), "{all}");
        assert!(
            all.contains("3 of the checkpoint's 5 iterations have no row (first 2, last 5)"),
            "{all}"
        );
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "iteration,x\n1,0.5\n4,0.5\n");
        let err = MetricsLog::resume(&path, &["iteration".to_string()], 3)
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("log.csv") && err.contains("expected"), "{err}");
    }
}
