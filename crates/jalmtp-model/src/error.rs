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
    /// A device that cannot be used: an unknown name, a backend this build lacks, an adapter
    /// or card that is not there.
    #[error("device `{spec}`: {message}")]
    Device {
        /// The device as named (`wgpu:3`).
        spec: String,
        /// Why it cannot be used, and what to do.
        message: String,
    },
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
