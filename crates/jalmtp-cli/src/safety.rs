//! Guards every subcommand shares: outputs never overwrite inputs, folders that hold something
//! else are not written into without `--force`, and dataset members that cannot be read are
//! reported by name instead of dropped without a word.

use std::path::{Path, PathBuf};

use anyhow::bail;
use jalmtp_data::Dataset;
use jalmtp_data::limits;

/// `path` made absolute with symlinks resolved; for a file that does not exist yet, its folder
/// is resolved and the name appended (so `X/./a.parquet` and `X/a.parquet` compare equal).
fn resolved(path: &Path) -> Option<PathBuf> {
    if let Ok(p) = path.canonicalize() {
        return Some(p);
    }
    let name = path.file_name()?;
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    Some(parent.canonicalize().ok()?.join(name))
}

/// Errors if `out` is one of `inputs` (the same file after resolving `.`, `..` and symlinks):
/// writing the output would replace an input.
pub fn refuse_input_as_output<'a>(
    out: &Path,
    flag: &str,
    inputs: impl IntoIterator<Item = &'a Path>,
) -> anyhow::Result<()> {
    let Some(o) = resolved(out) else {
        return Ok(());
    };
    for input in inputs {
        if resolved(input).as_ref() == Some(&o) {
            bail!(
                "{flag} {}: is an input of this command ({}); refusing to overwrite it",
                out.display(),
                input.display()
            );
        }
    }
    Ok(())
}

/// Errors if `out` is one of the dataset's scenario or map files.
pub fn refuse_dataset_file_as_output(out: &Path, flag: &str, ds: &Dataset) -> anyhow::Result<()> {
    refuse_input_as_output(
        out,
        flag,
        ds.entries
            .iter()
            .flat_map(|e| [e.scenario_path.as_path(), e.map_path.as_path()]),
    )
}

/// Reports the members of `ds` that hold no scenario: an error naming them under `strict`,
/// else a warning with their count and names. Returns the dataset for chaining.
pub fn check_members(ds: Dataset, root: &Path, strict: bool) -> anyhow::Result<Dataset> {
    if ds.skipped.is_empty() {
        return Ok(ds);
    }
    if strict {
        bail!(
            "{}: {} (--strict: every member must be a readable scenario folder)",
            root.display(),
            ds.summary()
        );
    }
    tracing::warn!(
        skipped = ds.skipped.len(),
        "{}: {} (pass --strict to make this an error)",
        root.display(),
        ds.summary()
    );
    Ok(ds)
}

/// Errors unless `dir` is absent or an empty folder, or `force` is set.
pub fn refuse_non_empty_dir(dir: &Path, flag: &str, force: bool) -> anyhow::Result<()> {
    if force || !dir.exists() {
        return Ok(());
    }
    if !dir.is_dir() {
        bail!("{flag} {}: exists and is not a folder", dir.display());
    }
    let mut entries = std::fs::read_dir(dir)
        .map_err(|e| anyhow::anyhow!("{flag} {}: cannot list: {e}", dir.display()))?;
    if entries.next().is_some() {
        bail!(
            "{flag} {}: folder is not empty; pass --force to write into it anyway",
            dir.display()
        );
    }
    Ok(())
}

/// Errors unless `--scenarios n` is within 1..=[`limits::MAX_SCENARIOS`].
pub fn check_scenario_count(n: u64) -> anyhow::Result<()> {
    if n == 0 {
        bail!("--scenarios must be at least 1");
    }
    if n > limits::MAX_SCENARIOS {
        bail!(
            "--scenarios {n} exceeds the limit of {}",
            limits::MAX_SCENARIOS
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_input_is_refused_as_output_through_any_spelling() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("in.parquet");
        std::fs::write(&input, "x").unwrap();
        let sneaky = dir.path().join(".").join("in.parquet");
        let e = refuse_input_as_output(&sneaky, "--out", [input.as_path()]).unwrap_err();
        assert!(e.to_string().contains("refusing to overwrite"), "{e}");
        let other = dir.path().join("out.parquet");
        refuse_input_as_output(&other, "--out", [input.as_path()]).unwrap();
    }

    #[test]
    fn non_empty_folders_need_force() {
        let dir = tempfile::tempdir().unwrap();
        refuse_non_empty_dir(dir.path(), "--out", false).unwrap();
        refuse_non_empty_dir(&dir.path().join("new"), "--out", false).unwrap();
        std::fs::write(dir.path().join("x"), "x").unwrap();
        let e = refuse_non_empty_dir(dir.path(), "--out", false).unwrap_err();
        assert!(e.to_string().contains("--force"), "{e}");
        refuse_non_empty_dir(dir.path(), "--out", true).unwrap();
    }
}
