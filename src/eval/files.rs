//! Writing a result file, its error naming the file.

use std::path::Path;

use super::rollout::EvalError;

pub fn write_file(path: &Path, text: &str) -> Result<(), EvalError> {
    std::fs::write(path, text).map_err(|source| EvalError::Io {
        path: path.to_path_buf(),
        source,
    })
}
