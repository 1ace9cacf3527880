//! Typed errors of run folders, training and prediction with a learned model: [`TrainError`]
//! (one enum for all three, since a run folder is written by training and read by prediction)
//! and [`TrainConfigError`], a `training` value out of range.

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
    TrainConfig(#[from] TrainConfigError),
    /// Sizes of a run config disagree: the model's lengths and its protocol's, or (in a
    /// config saved before the features derived from the model) the features' sizes and the
    /// model's. Each entry names the field and both values (`max_lanes: model 6 vs
    /// features 4`).
    #[error("the run config's sizes disagree: {}", fields.join("; "))]
    ConfigMismatch {
        /// One entry per field that differs.
        fields: Vec<String>,
    },
    /// A hand-written run config sets a key that follows from another setting (a length the
    /// protocol sets, a feature size the model sets).
    #[error("{}: {key} is not set by hand: it follows from {from}", path.display())]
    DerivedKey {
        /// The config file.
        path: PathBuf,
        /// The key, with its section (`features.obs_len`).
        key: &'static str,
        /// Where its value comes from.
        from: &'static str,
    },
    /// The command's `--protocol` and the config file's `protocol` differ.
    #[error(
        "--protocol {flag}, but {} sets \"protocol\": \"{file}\": give one of them",
        path.display()
    )]
    ProtocolConflict {
        /// The config file.
        path: PathBuf,
        /// The flag's protocol.
        flag: jalmtp_data::Protocol,
        /// The file's protocol.
        file: jalmtp_data::Protocol,
    },
    /// Data of one protocol given to a model of the other (names both).
    #[error(transparent)]
    ProtocolMismatch(#[from] jalmtp_data::protocol::ProtocolMismatch),
    /// A run config file sets a key that has moved; the source names where it lives now.
    #[error("{}: {source}", path.display())]
    MovedKey {
        /// The config file.
        path: PathBuf,
        /// The model config's refusal (names the key and its new place).
        source: crate::error::ModelError,
    },
    /// The output folder already holds a training run and resuming was not asked for.
    #[error(
        "{} already holds a training run: pass --resume to continue it, or choose another --out",
        path.display()
    )]
    RunExists {
        /// The run folder.
        path: PathBuf,
    },
    /// A prediction or training option is out of range.
    #[error("{option}: {message}")]
    InvalidOption {
        /// `k`, `selection`, `temperature` or `data_shares`.
        option: &'static str,
        /// The allowed range and the value given.
        message: String,
    },
    /// The training set is too small for one batch.
    #[error(
        "the training set yields no batch ({scenarios} scenarios, batch size {batch_size}, drop_last {drop_last})"
    )]
    NoBatch {
        /// Scenarios in the training set.
        scenarios: usize,
        /// The configured batch size.
        batch_size: usize,
        /// Whether a last partial batch is dropped.
        drop_last: bool,
    },
    /// Loading a batch panicked: a bug in a reader or the features, not bad data (bad
    /// scenarios are skipped and logged, not fatal).
    #[error("{role} data: {message}")]
    LoaderFailed {
        /// `training` or `validation`.
        role: &'static str,
        /// The loader's report (the batch and the panic message).
        message: String,
    },
    /// The loader ended an epoch before its last batch without reporting a failure (a bug:
    /// checked so a short epoch cannot pass for a full one).
    #[error("the data loader ended epoch {epoch} after {done} of {expected} batches")]
    EpochCutShort {
        /// Epoch (1-based).
        epoch: usize,
        /// Batches it yielded.
        done: usize,
        /// Batches an epoch has.
        expected: usize,
    },
    /// A tensor could not be read back from the device as `f32`.
    #[error("reading {what} back from the device: {message}")]
    TensorRead {
        /// Which output (`trajectories`, `probabilities`, ...).
        what: &'static str,
        /// burn's report.
        message: String,
    },
    /// A checkpoint's config does not describe a usable network; the source names the field.
    #[error("checkpoint {}: {source}", path.display())]
    CheckpointConfig {
        /// The config file.
        path: PathBuf,
        /// Why it was refused ([`TrainError::ConfigMismatch`], [`TrainError::Model`], ...).
        source: Box<TrainError>,
    },
    /// Forecasting one scenario failed.
    #[error("scenario {scenario}: {source}")]
    ScenarioPrediction {
        /// Its id.
        scenario: String,
        /// What failed (shared: one failed forward pass fails every scenario of its batch).
        source: std::sync::Arc<TrainError>,
    },
    /// A run config names a network jalmtp does not have.
    #[error(
        "{}: model.network is {value}; jalmtp knows \"jalmtp\" (the default) and \"lanegcn\"",
        path.display()
    )]
    UnknownNetwork {
        /// The config file.
        path: std::path::PathBuf,
        /// The value found.
        value: String,
    },
    /// An operation of one network asked of the other (e.g. JAL-MTP's lane-proposal features
    /// given to LaneGCN).
    #[error("{what} is for {needed}, but the model is {found}")]
    WrongNetwork {
        /// What was asked.
        what: &'static str,
        /// The network it needs.
        needed: &'static str,
        /// The network loaded.
        found: &'static str,
    },
    /// The forward pass returned fewer forecasts than it was given scenarios (a bug).
    #[error("the network returned no forecast for this scenario")]
    PredictionMissing,
    /// The model has no parameters, so there is no device to run it on.
    #[error("the model has no parameters")]
    NoParameters,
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
        /// Ids of the batch's items (the training loader's `ItemSource::id`: scenario ids for JAL-MTP).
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

    /// What turns a serde error about the JSON file `path` into [`TrainError::Json`], for
    /// `map_err` (by reference where one file has several fallible steps).
    pub fn json(path: impl Into<PathBuf>) -> impl Fn(serde_json::Error) -> Self {
        let path = path.into();
        move |source| TrainError::Json {
            path: path.clone(),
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

/// A training config value out of range; `field` is the `training` key to fix.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid training config: {message}")]
pub struct TrainConfigError {
    /// The offending field (`batch_size`, `lr`, ...).
    pub field: &'static str,
    /// What is wrong, naming the field and the value.
    pub message: String,
}

/// The values of an output tensor (`what`: which one, for the error) as `f32`.
pub(crate) fn tensor_values(
    data: burn::tensor::TensorData,
    what: &'static str,
) -> Result<Vec<f32>> {
    data.try_to_vec::<f32>()
        .map_err(|e| TrainError::TensorRead {
            what,
            message: format!("{e:?}"),
        })
}
