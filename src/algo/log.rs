//! The per-iteration metrics log: one CSV row per iteration, appended as training goes.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("metrics log {path}: {source}")]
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

    /// Reopens a log to continue after `completed` iterations: rows of later iterations (written
    /// after the checkpoint that is being resumed) are dropped, so none is duplicated or missing.
    pub fn resume(path: &Path, header: &[String], completed: usize) -> Result<Self, LogError> {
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
        let mut kept = vec![found];
        for line in lines {
            let line = line.map_err(Self::io(path))?;
            let iteration: Option<usize> = line.split(',').next().and_then(|v| v.parse().ok());
            if iteration.is_some_and(|it| it <= completed) {
                kept.push(line);
            }
        }
        let tmp = path.with_extension("csv.tmp");
        std::fs::write(&tmp, kept.join("\n") + "\n").map_err(Self::io(&tmp))?;
        std::fs::rename(&tmp, path).map_err(Self::io(path))?;
        let file = OpenOptions::new().append(true).open(path).map_err(Self::io(path))?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
            columns: header.len(),
        })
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
        let mut log = MetricsLog::resume(&path, &header, 3).unwrap();
        log.append(&[Some(4.0), Some(9.0)]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, "iteration,x\n1,0.5\n2,\n3,0.5\n4,9\n");
        let err = MetricsLog::resume(&path, &["iteration".to_string()], 3)
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("log.csv") && err.contains("expected"), "{err}");
    }
}
