//! Errors of the plotting crate.

use std::path::{Path, PathBuf};

/// What went wrong while preparing or drawing a plot.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The input cannot be plotted as given (mismatched lengths, non-finite values, ...).
    #[error("{0}")]
    Invalid(String),
    /// A metrics log could not be read or parsed.
    #[error("{path}: {message}")]
    Log {
        /// The log file.
        path: PathBuf,
        /// What is wrong, naming the line or the column.
        message: String,
    },
    /// plotters failed while drawing.
    #[error("drawing failed: {0}")]
    Draw(String),
    /// The image could not be written.
    #[error("{path}: cannot write image: {message}")]
    Write {
        /// The image file.
        path: PathBuf,
        /// The backend's message.
        message: String,
    },
    /// The embedded font could not be registered (a build problem, not a user one).
    #[error("embedded font could not be loaded")]
    Font,
}

impl PlotError {
    pub(crate) fn invalid(msg: impl Into<String>) -> Self {
        PlotError::Invalid(msg.into())
    }

    pub(crate) fn draw(e: impl std::fmt::Display) -> Self {
        PlotError::Draw(e.to_string())
    }

    pub(crate) fn write(path: &Path, e: impl std::fmt::Display) -> Self {
        PlotError::Write {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }

    pub(crate) fn log(path: &Path, msg: impl Into<String>) -> Self {
        PlotError::Log {
            path: path.to_path_buf(),
            message: msg.into(),
        }
    }
}

/// Result with [`PlotError`].
pub type Result<T> = std::result::Result<T, PlotError>;
