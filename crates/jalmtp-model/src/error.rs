//! Typed errors of the model crate.

/// Everything that can go wrong in the model crate.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The configuration is unusable.
    #[error("invalid model config: {0}")]
    Config(String),
    /// An input array has the wrong length for the configured shape.
    #[error("input `{field}`: expected {expected} values for shape {shape}, got {got}")]
    Shape {
        /// Field of the feature batch.
        field: &'static str,
        /// Shape the config asks for.
        shape: String,
        /// Expected number of values.
        expected: usize,
        /// Actual number of values.
        got: usize,
    },
    /// An input holds NaN or infinity.
    #[error("input `{0}` holds a non-finite value")]
    NonFinite(&'static str),
    /// The loss needs at least one scenario with ground truth.
    #[error("no scenario in the batch has a ground-truth future")]
    NoGroundTruth,
    /// Reading or writing a checkpoint failed.
    #[error("checkpoint {path}: {msg}")]
    Checkpoint {
        /// File involved.
        path: String,
        /// What went wrong.
        msg: String,
    },
}

/// Result with [`ModelError`].
pub type Result<T> = std::result::Result<T, ModelError>;
