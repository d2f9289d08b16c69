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
    #[error("a PyTorch reference script printed no `train B=  4096` line")]
    Output,
}

/// The PyTorch scripts, each timing the same MLP training step: in f32 (the shared reference)
/// and under bf16 autocast (this project's).
const SCRIPTS: [(&str, &str); 2] = [
    ("f32", "../shared/reference/torch_mlp_step.py"),
    ("bf16 autocast", "scripts/torch_mlp_step_autocast.py"),
];

/// Runs one script at B = 4096: its output and the train step's milliseconds.
fn run_script(python: &Path, script: &Path) -> Result<(String, f64), TorchError> {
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
    let ms = text
        .lines()
        .find(|l| l.starts_with("train B=  4096"))
        .and_then(|l| l.split_whitespace().nth(3))
        .and_then(|v| v.parse().ok())
        .ok_or(TorchError::Output)?;
    Ok((text, ms))
}

/// Runs the PyTorch side of the MLP training step, in f32 and with bf16 autocast, and states the
/// ratio of each of ours to each, as markdown.
pub fn torch_reference(python: &Path, networks: &[NetworkRow]) -> Result<String, TorchError> {
    let mut md = String::from("\n## PyTorch reference, same run\n\n");
    let mut timings = Vec::new();
    for (label, script) in SCRIPTS {
        let (text, ms) = run_script(python, Path::new(script))?;
        md.push_str(&format!("`{} {script} 4096`:\n\n```\n{text}```\n\n", python.display()));
        timings.push((label, ms));
    }
    for n in networks {
        let ratios: Vec<String> = timings
            .iter()
            .map(|(label, ms)| format!("{:.2}× PyTorch {label}'s {ms:.1} ms", n.mlp_step_elu_ms / ms))
            .collect();
        md.push_str(&format!(
            "- {}: MLP train step at B = 4096 {:.1} ms → {}\n",
            n.label(),
            n.mlp_step_elu_ms,
            ratios.join(", ")
        ));
    }
    Ok(md)
}
