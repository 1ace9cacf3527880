//! The run folder and checkpoint format, what training writes and prediction reads: the
//! folder's paths ([`RunDir`]: `config.json`, `metrics.csv` / `metrics.jsonl`, `last/` and
//! `best/`), a checkpoint's files ([`Checkpoint`]: weights as safetensors, the optimizer
//! record, `state.json`, the SHA-256 manifest) written atomically, weight (de)serialisation
//! ([`model_to_safetensors`], [`load_model_weights`]), the metrics log, which network a
//! `config.json` describes ([`Network`]) and the one error type of all of it ([`TrainError`]).
//!
//! It imports none of `run_config`, `inference` and `training`: `run_config` reads a saved
//! `config.json` through it, `inference` loads run folders through it, and `training` writes
//! them through it (and validates through `inference`), so no module imports back. `training`
//! re-exports every public name under its old path.

mod checkpoint;
mod config;
mod error;
mod metrics;
mod run;
mod sha256;

pub use checkpoint::{
    CHECKPOINT_CONFIG, CHECKPOINT_MANIFEST, CHECKPOINT_MODEL, CHECKPOINT_OPTIMIZER,
    CHECKPOINT_PAUSE_ENV, CHECKPOINT_STATE, Checkpoint, FileHash, Manifest, TrainState,
    check_finite_weights, interpolate_weights, load_checkpoint_state, load_model_weights,
    load_model_weights_from_bytes, model_to_safetensors, save_checkpoint, stable_param_ids,
    verify_manifest, write_atomic,
};
pub use config::Network;
pub use error::{Result, TrainConfigError, TrainError};
pub use metrics::{EpochRecord, MetricsLog};
pub use run::RunDir;

pub(crate) use checkpoint::{rewrite_checkpoint_file, rewrite_checkpoint_files};
pub(crate) use config::read_json;
pub(crate) use error::tensor_values;
