//! Typed errors of the evaluation layer. Each variant names the file, scenario or field at
//! fault, the way the official submission checker's messages do.

use std::path::PathBuf;

use jalmtp_data::DataError;

/// Result alias of the evaluation layer.
pub type Result<T, E = EvalError> = std::result::Result<T, E>;

/// What went wrong while scoring, reading or writing predictions, or predicting.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A required column is absent.
    #[error("{path}: missing column `{column}`")]
    MissingColumn {
        /// File at fault.
        path: PathBuf,
        /// Column name.
        column: String,
    },
    /// A prediction breaks a rule of the submission format (wrong K, wrong length, NaN,
    /// probabilities that are negative or do not sum to 1, ...).
    #[error("scenario {scenario_id}: invalid prediction: {message}")]
    InvalidPrediction {
        /// Scenario the prediction belongs to.
        scenario_id: String,
        /// What is wrong with it.
        message: String,
    },
    /// The prediction file as a whole does not match the dataset (unknown, duplicated or
    /// missing scenarios).
    #[error("{path}: {message}")]
    Mismatch {
        /// Prediction file at fault.
        path: PathBuf,
        /// What does not match.
        message: String,
    },
    /// A scenario cannot be scored or predicted (e.g. its focal future is incomplete).
    #[error("scenario {scenario_id}: {message}")]
    Scenario {
        /// Scenario at fault.
        scenario_id: String,
        /// What is wrong.
        message: String,
    },
    /// A metric was asked for with unusable arguments (K = 0, horizon 0 or beyond the data).
    #[error("invalid metric arguments: {0}")]
    Config(String),
    /// A file could not be read or written, is not valid in its container format (JSON lines,
    /// parquet), or the dataset could not be processed. File errors share the data layer's
    /// variants ([`DataError::Io`], [`DataError::Malformed`]) so that both crates report them
    /// with one message shape.
    #[error(transparent)]
    Data(#[from] DataError),
    /// A predictor (e.g. a learned model from another crate) failed.
    #[error("predictor `{predictor}` failed: {source}")]
    Predictor {
        /// Name of the predictor.
        predictor: String,
        /// Underlying error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl EvalError {
    /// Shorthand for [`EvalError::InvalidPrediction`].
    pub fn invalid(scenario_id: impl Into<String>, message: impl Into<String>) -> Self {
        EvalError::InvalidPrediction {
            scenario_id: scenario_id.into(),
            message: message.into(),
        }
    }

    /// Shorthand for [`EvalError::Scenario`].
    pub fn scenario(scenario_id: impl Into<String>, message: impl Into<String>) -> Self {
        EvalError::Scenario {
            scenario_id: scenario_id.into(),
            message: message.into(),
        }
    }

    /// A file that could not be opened, read or written ([`DataError::Io`]).
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        EvalError::Data(DataError::io(path, source))
    }

    /// A file that is not valid in its container format ([`DataError::Malformed`]); the
    /// message says what the parser said, with the line or row where known.
    pub fn malformed(
        path: impl Into<PathBuf>,
        format: &'static str,
        message: impl Into<String>,
    ) -> Self {
        EvalError::Data(DataError::malformed(path, format, message))
    }
}
