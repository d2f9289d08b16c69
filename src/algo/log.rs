//! The per-iteration metrics log: one CSV row per iteration, appended as training goes.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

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
        let dir = std::env::temp_dir().join("modskill-log-test");
        std::fs::create_dir_all(&dir).unwrap();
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
