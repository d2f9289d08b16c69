//! The config's error type and its validators: the bottom of the crate, importing nothing of
//! it, so that every section's config can use them while the aggregate `Config` sits on top.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("config file {path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("config field `{field}` {problem}")]
    Invalid { field: String, problem: String },
}

/// `Ok` when `ok`, else an error naming `field` and what it must be.
pub fn check(ok: bool, field: &str, problem: &str) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            field: field.to_string(),
            problem: problem.to_string(),
        })
    }
}
