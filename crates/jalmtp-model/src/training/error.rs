//! Typed errors of the training machinery.

use std::path::PathBuf;

/// Errors of training, checkpoints and prediction with a learned model.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A file or folder could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A JSON file (config, state, metrics) is malformed or misses a field.
    #[error("{path}: invalid JSON: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The parse error (names the field and line).
        source: serde_json::Error,
    },
    /// A checkpoint file is truncated, corrupt, or does not fit the model's config.
    #[error("checkpoint {path}: {message}")]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A required file of a run or checkpoint is missing.
    #[error("{path} not found: {hint}")]
    Missing {
        /// The path that was looked for.
        path: PathBuf,
        /// Why it is needed / what to do.
        hint: String,
    },
    /// The training configuration is inconsistent.
    #[error("invalid training config: {0}")]
    Config(String),
    /// The data could not be loaded or featurised.
    #[error("data: {0}")]
    Data(String),
    /// The loss became NaN or infinite.
    #[error("loss is not finite at step {step} (epoch {epoch}): {value}")]
    NonFiniteLoss {
        /// Global step.
        step: u64,
        /// Epoch (1-based).
        epoch: usize,
        /// The value.
        value: f64,
    },
    /// The metrics log could not be written.
    #[error("{path}: {message}")]
    Metrics {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

impl TrainError {
    /// Wraps an I/O error with its path.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        TrainError::Io {
            path: path.into(),
            source,
        }
    }

    /// A checkpoint error for `path`.
    pub fn checkpoint(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        TrainError::Checkpoint {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// Result alias of this module.
pub type Result<T> = std::result::Result<T, TrainError>;
