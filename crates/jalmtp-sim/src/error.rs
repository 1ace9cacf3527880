//! Typed errors of the simulator.

/// Result alias of the simulator.
pub type SimResult<T> = std::result::Result<T, SimError>;

/// What can go wrong while configuring, running or writing a simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A configuration field is out of range.
    #[error("simulator config: field `{field}`: {message}")]
    Config {
        /// Dotted field path, e.g. `map.lanes_per_direction`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The map cannot carry traffic (no lanes, no entry lanes, ...).
    #[error("map `{map}` cannot be simulated: {message}")]
    Map {
        /// Map name.
        map: String,
        /// What is wrong.
        message: String,
    },
    /// No vehicle was observed over the whole window, even after retries.
    #[error("scenario {index} (seed {seed}): {message}")]
    NoFocal {
        /// Dataset seed.
        seed: u64,
        /// Scenario index.
        index: u64,
        /// What happened.
        message: String,
    },
    /// Reading or writing files failed.
    #[error(transparent)]
    Data(#[from] jalmtp_data::DataError),
}

impl SimError {
    /// Shorthand for [`SimError::Config`].
    pub fn config(field: impl Into<String>, message: impl Into<String>) -> Self {
        SimError::Config {
            field: field.into(),
            message: message.into(),
        }
    }
}
