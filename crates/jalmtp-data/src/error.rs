//! Typed errors of the data layer. Every variant names the file (when there is one) and the
//! field or record at fault, so a user can find the problem without a debugger.

use std::path::PathBuf;

/// Result alias of the data layer.
pub type Result<T, E = DataError> = std::result::Result<T, E>;

/// What went wrong while reading, writing or processing scenario and map data.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// File at fault.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The file is not valid in its container format (parquet, JSON, CSV, XML).
    #[error("{path}: malformed {format}: {message}")]
    Malformed {
        /// File at fault.
        path: PathBuf,
        /// Container format, e.g. "parquet".
        format: &'static str,
        /// What the parser said.
        message: String,
    },
    /// A required column, key or attribute is absent.
    #[error("{path}: missing field `{field}`")]
    MissingField {
        /// File at fault.
        path: PathBuf,
        /// Field name as the format spells it.
        field: String,
    },
    /// A field is present but its value is unusable (wrong type, NaN, out of range, ...).
    #[error("{path}: field `{field}`: {message}")]
    InvalidField {
        /// File at fault (empty when the data came from memory).
        path: PathBuf,
        /// Field name as the format spells it.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// The data is well-formed but cannot describe a usable scenario or map.
    #[error("{context}: {message}")]
    Invalid {
        /// Scenario id, lane id or file the problem belongs to.
        context: String,
        /// What is wrong.
        message: String,
    },
}

impl DataError {
    /// Shorthand for [`DataError::InvalidField`].
    pub fn invalid_field(
        path: impl Into<PathBuf>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        DataError::InvalidField {
            path: path.into(),
            field: field.into(),
            message: message.into(),
        }
    }

    /// Shorthand for [`DataError::Invalid`].
    pub fn invalid(context: impl Into<String>, message: impl Into<String>) -> Self {
        DataError::Invalid {
            context: context.into(),
            message: message.into(),
        }
    }

    /// Shorthand for [`DataError::Malformed`].
    pub fn malformed(
        path: impl Into<PathBuf>,
        format: &'static str,
        message: impl Into<String>,
    ) -> Self {
        DataError::Malformed {
            path: path.into(),
            format,
            message: message.into(),
        }
    }

    /// Shorthand for [`DataError::Io`].
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        DataError::Io {
            path: path.into(),
            source,
        }
    }
}
