//! The run folder: `config.json`, `metrics.csv`, `metrics.jsonl`, `last/` and `best/`
//! checkpoints.

use std::path::{Path, PathBuf};

use super::checkpoint::{CHECKPOINT_CONFIG, Checkpoint};
use super::metrics::MetricsLog;

/// Paths of a training run folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir {
    /// The folder.
    pub root: PathBuf,
}

impl RunDir {
    /// The run at `root` (nothing is created).
    pub fn new(root: impl Into<PathBuf>) -> Self {
        RunDir { root: root.into() }
    }

    /// `config.json`.
    pub fn config_path(&self) -> PathBuf {
        self.root.join(CHECKPOINT_CONFIG)
    }

    /// The checkpoint of the latest step saved.
    pub fn last(&self) -> Checkpoint {
        Checkpoint::new(self.root.join("last"))
    }

    /// The checkpoint with the best validation minFDE6.
    pub fn best(&self) -> Checkpoint {
        Checkpoint::new(self.root.join("best"))
    }

    /// The metrics log.
    pub fn metrics(&self) -> MetricsLog {
        MetricsLog::new(&self.root)
    }

    /// Whether `path` looks like a run folder (has a `last/` or `best/` checkpoint).
    pub fn is_run(path: &Path) -> bool {
        let r = RunDir::new(path);
        r.last().resolve().is_some() || r.best().resolve().is_some()
    }
}
