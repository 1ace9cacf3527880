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
    /// The network refused its config or its inputs (shapes, a batch without ground truth).
    #[error(transparent)]
    Model(#[from] crate::error::ModelError),
    /// Features could not be built or stacked into a batch.
    #[error(transparent)]
    Features(#[from] jalmtp_data::DataError),
    /// A training config value is out of range (the error names the field).
    #[error(transparent)]
    TrainConfig(#[from] super::config::TrainConfigError),
    /// The training configuration is inconsistent.
    #[error("invalid training config: {0}")]
    Config(String),
    /// The data could not be loaded or featurised.
    #[error("data: {0}")]
    Data(String),
    /// The loss became NaN or infinite; the run stops before the optimizer step, so its
    /// last checkpoint is the last good one.
    #[error(
        "loss is not finite ({value}) at step {step} (epoch {epoch}) on the batch of scenarios {}; stopped, the last checkpoint is kept (resume from it with a lower learning rate or without those scenarios)",
        scenarios.join(", ")
    )]
    NonFiniteLoss {
        /// Global step (the number of optimizer steps taken before this batch).
        step: u64,
        /// Epoch (1-based).
        epoch: usize,
        /// The value.
        value: f64,
        /// Ids of the batch's items ([`super::ItemSource::id`]: scenario ids for JAL-MTP).
        scenarios: Vec<String>,
    },
    /// A dataset to train or validate on holds no scenario.
    #[error("the {role} dataset holds no scenario")]
    EmptyDataset {
        /// `training` or `validation`.
        role: &'static str,
    },
    /// A scenario could not be read (the source names the file and the field).
    #[error("reading {path} to check that the data fits the run config")]
    Scenario {
        /// Its file.
        path: PathBuf,
        /// The reader's error (names the field).
        #[source]
        source: jalmtp_data::DataError,
    },
    /// The data has fewer observed or future steps than the run config's network needs.
    #[error("{path}: {have} {what} steps, but the run config's {field} is {need}")]
    DataTooShort {
        /// The scenario file checked (the dataset's first).
        path: PathBuf,
        /// `observed` or `future`.
        what: &'static str,
        /// The config field (`model.obs_len`, `model.fut_len`).
        field: &'static str,
        /// Steps in the data.
        have: usize,
        /// Steps the config needs.
        need: usize,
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
