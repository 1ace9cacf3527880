//! The experiment runner's typed errors: every variant names the file or setting concerned.

use std::path::PathBuf;

/// What can go wrong while running the paper's experiments.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// A setting given to the runner is unusable.
    #[error("{0}")]
    Config(String),
    /// The output folder holds something the runner did not write, or another experiment.
    #[error("{path}: {message}")]
    Folder {
        /// The folder.
        path: PathBuf,
        /// Why it cannot be used.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A JSON file of the experiment could not be read or written.
    #[error("{path}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: serde_json::Error,
    },
    /// A dataset could not be opened or one of its scenarios read.
    #[error("{what}: {source}")]
    Data {
        /// Which dataset or scenario.
        what: String,
        /// The underlying error.
        #[source]
        source: jalmtp_data::DataError,
    },
    /// The simulator failed.
    #[error("simulating {path}: {source}")]
    Sim {
        /// The dataset folder being written.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: jalmtp_sim::SimError,
    },
    /// Training a configuration failed.
    #[error("{what}: {source}")]
    Train {
        /// Which configuration and seed (and run folder).
        what: String,
        /// The underlying error.
        #[source]
        source: jalmtp_model::training::TrainError,
    },
    /// Predicting or scoring failed.
    #[error("{what}: {source}")]
    Eval {
        /// Which model and dataset.
        what: String,
        /// The underlying error.
        #[source]
        source: jalmtp_eval::EvalError,
    },
    /// A shared pipeline stage failed (reading a set, a baseline, predicting, scoring).
    #[error("{what}: {source}")]
    Pipeline {
        /// Which set or model.
        what: String,
        /// The underlying error (boxed: it is the largest, and every result carries the size).
        #[source]
        source: Box<crate::pipeline::PipelineError>,
    },
    /// A figure could not be drawn.
    #[error("{path}: {source}")]
    Plot {
        /// The image file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: jalmtp_plot::PlotError,
    },
}

/// Result of the experiment runner.
pub type Result<T> = std::result::Result<T, ExperimentError>;

impl ExperimentError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        ExperimentError::Io {
            path: path.into(),
            source,
        }
    }

    /// A JSON error on `path`.
    pub fn json(path: impl Into<PathBuf>, source: serde_json::Error) -> Self {
        ExperimentError::Json {
            path: path.into(),
            source,
        }
    }
}
