//! Output files written next to their target and renamed into place, so an interrupted or
//! failed write never leaves a truncated file where a good one was (or where an input was).

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// A file being written at a temporary path in the target's folder; [`AtomicFile::commit`]
/// renames it over the target. Dropped without a commit (an error on the way), the temporary
/// file is removed and the target is untouched.
#[derive(Debug)]
pub struct AtomicFile {
    file: Option<File>,
    tmp: PathBuf,
    target: PathBuf,
}

/// The temporary path used for `target`: a hidden name in the same folder (so the rename
/// stays on one file system), unique per process.
pub fn temp_path(target: &Path) -> PathBuf {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    // The name keeps its extension last: writers that pick a format by extension (image
    // backends) write the temporary file in the target's format.
    target.with_file_name(format!(".tmp-{}.{name}", std::process::id()))
}

impl AtomicFile {
    /// Creates the temporary file for `target` (the target itself is not touched yet).
    pub fn create(target: &Path) -> io::Result<Self> {
        let tmp = temp_path(target);
        let file = File::create(&tmp)?;
        Ok(AtomicFile {
            file: Some(file),
            tmp,
            target: target.to_path_buf(),
        })
    }

    /// The path the file will have after [`AtomicFile::commit`].
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Flushes the data to disk and renames the temporary file over the target.
    pub fn commit(mut self) -> io::Result<()> {
        if let Some(f) = self.file.take() {
            f.sync_all()?;
        }
        std::fs::rename(&self.tmp, &self.target)
    }

    /// [`AtomicFile::commit`], then an fsync of the target's folder, so that the rename
    /// itself survives a power loss (checkpoints, whose folder swaps rely on it).
    pub fn commit_durable(self) -> io::Result<()> {
        let dir = parent_dir(&self.target);
        self.commit()?;
        sync_dir(&dir)
    }

    fn file(&mut self) -> io::Result<&mut File> {
        self.file
            .as_mut()
            .ok_or_else(|| io::Error::other("atomic file already committed"))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file()?.write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file()?.flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            // Not committed: the partial output must not stay behind. Nothing to report to if
            // the removal fails (we are already on an error path).
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `bytes` to `path` through an [`AtomicFile`].
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)?;
    f.commit()
}

/// Writes `bytes` to `path` through an [`AtomicFile`] committed with
/// [`AtomicFile::commit_durable`].
pub fn write_atomic_durable(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)?;
    f.commit_durable()
}

/// The folder `path` is in (`.` for a bare file name).
fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Fsyncs the folder `dir`, so that renames into it are durable. Only opening it is an error:
/// some file systems refuse a folder's fsync, which is harmless.
pub fn sync_dir(dir: &Path) -> io::Result<()> {
    let f = File::open(dir)?;
    let _ = f.sync_all();
    Ok(())
}

/// Runs a third-party decoder on `path`, turning a panic inside it (corrupt input reaching an
/// unchecked path of the library) into [`crate::DataError::Malformed`] with the panic's message.
pub fn catch_decoder_panic<T>(
    path: &Path,
    format: &'static str,
    f: impl FnOnce() -> crate::Result<T>,
) -> crate::Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|payload| {
        Err(crate::DataError::Malformed {
            path: path.to_path_buf(),
            format,
            message: format!(
                "the decoder failed on corrupt data: {}",
                panic_text(&*payload)
            ),
        })
    })
}

/// The message of a panic payload (`panic!` with a literal or a formatted string).
pub fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_is_replaced_only_on_commit() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        std::fs::write(&p, "old").unwrap();
        {
            let mut f = AtomicFile::create(&p).unwrap();
            f.write_all(b"partial").unwrap();
            // Dropped without commit: an error path.
        }
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "temp file left behind"
        );
        write_atomic(&p, b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    // Replacing and leaving no temporary file: the checkpoint writer's test
    // (`jalmtp_model::run_folder`'s checkpoints, through this function).
    #[test]
    fn durable_write_fsyncs_the_right_folder_and_fails_on_a_missing_one() {
        let dir = tempfile::tempdir().unwrap();
        // A bare file name is in the current folder, whose fsync is fine.
        assert_eq!(parent_dir(Path::new("x.bin")), PathBuf::from("."));
        assert!(sync_dir(Path::new(".")).is_ok());
        let missing = dir.path().join("no-such-folder").join("w.bin");
        assert!(write_atomic_durable(&missing, b"x").is_err());
    }
}
