//! The PyTorch reference of the MLP training step (`../shared/reference/torch_mlp_step.py`), run in
//! the same bench run for the ratio.

use std::path::{Path, PathBuf};

use super::networks::NetworkRow;

#[derive(Debug, thiserror::Error)]
pub enum TorchError {
    #[error("--torch: the reference script {0} is not there (run from the project root)")]
    Script(PathBuf),
    #[error("cannot run {python}: {message}")]
    Start { python: PathBuf, message: String },
    #[error("{python} {script} failed: {stderr}")]
    Failed {
        python: PathBuf,
        script: PathBuf,
        stderr: String,
    },
    #[error("the reference script printed no `train B=  4096` line")]
    Output,
}

/// Runs the PyTorch side of the MLP training step and states the ratio to ours, as markdown.
pub fn torch_reference(python: &Path, networks: &[NetworkRow]) -> Result<String, TorchError> {
    let script = Path::new("../shared/reference/torch_mlp_step.py");
    if !script.exists() {
        return Err(TorchError::Script(script.to_path_buf()));
    }
    let output = std::process::Command::new(python)
        .arg(script)
        .arg("4096")
        .output()
        .map_err(|e| TorchError::Start {
            python: python.to_path_buf(),
            message: e.to_string(),
        })?;
    if !output.status.success() {
        return Err(TorchError::Failed {
            python: python.to_path_buf(),
            script: script.to_path_buf(),
            stderr: String::from_utf8_lossy(&output.stderr).to_string(),
        });
    }
    let text = String::from_utf8_lossy(&output.stdout).to_string();
    let torch_ms: f64 = text
        .lines()
        .find(|l| l.starts_with("train B=  4096"))
        .and_then(|l| l.split_whitespace().nth(3))
        .and_then(|v| v.parse().ok())
        .ok_or(TorchError::Output)?;
    let mut md = format!(
        "\n## PyTorch reference, same run (`{} {} 4096`)\n\n```\n{}```\n\n",
        python.display(),
        script.display(),
        text
    );
    for n in networks {
        md.push_str(&format!(
            "- {}: MLP train step at B = 4096 {:.1} ms vs PyTorch {:.1} ms → {:.2}× PyTorch's time\n",
            n.label(),
            n.mlp_step_elu_ms,
            torch_ms,
            n.mlp_step_elu_ms / torch_ms
        ));
    }
    Ok(md)
}
