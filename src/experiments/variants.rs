//! Runs grouped into variants: the seeds of one variant are run folders whose names differ only
//! in a trailing `-seed<N>`; what `compare`'s tables and figures take as one column or curve.

use std::path::{Path, PathBuf};

/// The variant a run folder belongs to: its name without a trailing `-seed<N>`.
pub fn variant_of(dir: &Path) -> String {
    let name = dir
        .file_name()
        .map_or(String::new(), |n| n.to_string_lossy().to_string());
    match name.rsplit_once("-seed") {
        Some((variant, seed)) if !seed.is_empty() && seed.chars().all(|c| c.is_ascii_digit()) => variant.to_string(),
        _ => name,
    }
}

/// The runs grouped by variant: runs in one folder whose names differ only in `-seed<N>`, in the
/// order each group first appears. A group is named by its variant, or, where one variant's runs
/// sit in several folders (another config in each), by folder/variant, the folder as the fewest
/// trailing components that tell it from the others (`long/discriminator/runs/md` beside
/// `results/discriminator/runs/md`).
pub(super) fn by_variant<T>(items: &[T], dir: impl Fn(&T) -> &Path) -> Vec<(String, Vec<&T>)> {
    let mut groups: Vec<((PathBuf, String), Vec<&T>)> = Vec::new();
    for item in items {
        let path = dir(item);
        let key = (
            path.parent().map(Path::to_path_buf).unwrap_or_default(),
            variant_of(path),
        );
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, members)) => members.push(item),
            None => groups.push((key, vec![item])),
        }
    }
    let other_folders = |folder: &Path, variant: &str| -> Vec<PathBuf> {
        groups
            .iter()
            .filter(|((f, v), _)| v == variant && f != folder)
            .map(|((f, _), _)| f.clone())
            .collect()
    };
    groups
        .iter()
        .map(|((folder, variant), members)| {
            let others = other_folders(folder, variant);
            let name = if others.is_empty() {
                variant.clone()
            } else {
                format!("{}/{variant}", distinguishing_suffix(folder, &others).display())
            };
            (name, members.clone())
        })
        .collect()
}

/// The fewest trailing components of `folder` that none of `others` ends with.
fn distinguishing_suffix(folder: &Path, others: &[PathBuf]) -> PathBuf {
    if folder.as_os_str().is_empty() {
        return PathBuf::from(".");
    }
    let components: Vec<_> = folder.components().collect();
    (1..=components.len())
        .map(|k| components[components.len() - k..].iter().collect::<PathBuf>())
        .find(|suffix| others.iter().all(|o| !o.ends_with(suffix)))
        .unwrap_or_else(|| folder.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_of_one_variant_group_together() {
        assert_eq!(variant_of(Path::new("results/precision/bf16-seed12")), "bf16");
        assert_eq!(variant_of(Path::new("runs/md-seed1/")), "md");
        assert_eq!(variant_of(Path::new("runs/my-seedless-run")), "my-seedless-run");
        assert_eq!(variant_of(Path::new("runs/x-seed")), "x-seed");
        let dirs: Vec<PathBuf> = ["a/f32-seed1", "a/bf16-seed1", "a/f32-seed2"]
            .map(PathBuf::from)
            .to_vec();
        let groups = by_variant(&dirs, |d| d.as_path());
        let sizes: Vec<(&str, usize)> = groups.iter().map(|(v, m)| (v.as_str(), m.len())).collect();
        assert_eq!(sizes, [("f32", 2), ("bf16", 1)]);
        // One variant under two configs (folders) is two groups, not two seeds of one.
        let dirs: Vec<PathBuf> = ["as-printed/sd1-seed1", "runs/sd1-seed1", "runs/md-seed1"]
            .map(PathBuf::from)
            .to_vec();
        let groups = by_variant(&dirs, |d| d.as_path());
        let sizes: Vec<(&str, usize)> = groups.iter().map(|(v, m)| (v.as_str(), m.len())).collect();
        assert_eq!(sizes, [("as-printed/sd1", 1), ("runs/sd1", 1), ("md", 1)]);
        // Folders with the same name: as many components as tell them apart.
        let dirs: Vec<PathBuf> = [
            "results/discriminator/runs/md-seed1",
            "results/long/discriminator/runs/md-seed1",
            "results/long/discriminator/runs/md-seed2",
        ]
        .map(PathBuf::from)
        .to_vec();
        let groups = by_variant(&dirs, |d| d.as_path());
        let sizes: Vec<(&str, usize)> = groups.iter().map(|(v, m)| (v.as_str(), m.len())).collect();
        assert_eq!(
            sizes,
            [("results/discriminator/runs/md", 1), ("long/discriminator/runs/md", 2)]
        );
    }
}
