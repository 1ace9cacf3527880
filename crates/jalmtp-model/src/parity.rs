//! Test support: the PyTorch twin's parity fixtures' format (`tests/fixtures/`, written by
//! `examples/parity_weights.rs`, read by `tests/parity.rs`): weights as safetensors
//! (burn-store, tensor names = module paths, e.g. `rla.gru.layers.0.input.weight`) and the
//! config as JSON beside them (`<path>.json`, same stem), so the weights are always loaded with
//! the config that made them.
//!
//! This is the network alone, not a training checkpoint. A training
//! run's checkpoints are folders (`run_folder::Checkpoint`: `model.safetensors` beside the
//! run's `config.json`, plus the optimizer and loop state); that is the one layout
//! `ModelPredictor`, `jalmtp predict` and `jalmtp::Forecaster` load.

use std::path::{Path, PathBuf};

use burn::prelude::*;
use burn::store::{ModuleSnapshot, SafetensorsStore};

use crate::error::{ModelError, Result};
use crate::network::JalMtp;
use crate::network::config::JalMtpConfig;

/// The config file that belongs to weights at `weights`: same path, extension `json`.
pub fn config_path(weights: &Path) -> PathBuf {
    weights.with_extension("json")
}

fn err(path: &Path, msg: impl std::fmt::Display) -> ModelError {
    ModelError::Checkpoint {
        path: path.display().to_string(),
        msg: msg.to_string(),
    }
}

/// Writes `model`'s weights to `weights` (overwriting) and its config to
/// [`config_path`]`(weights)`.
pub fn save(model: &JalMtp, weights: &Path) -> Result<()> {
    let cfg_path = config_path(weights);
    let json = serde_json::to_string_pretty(model.config()).map_err(|e| err(&cfg_path, e))?;
    std::fs::write(&cfg_path, json).map_err(|e| err(&cfg_path, e))?;
    let mut store = SafetensorsStore::from_file(weights).overwrite(true);
    model.save_into(&mut store).map_err(|e| err(weights, e))
}

/// Reads the config beside `weights`, builds the network on `device` and loads every weight.
/// Missing, extra, mis-shaped or unreadable tensors are errors.
pub fn load(weights: &Path, device: &Device) -> Result<JalMtp> {
    let cfg_path = config_path(weights);
    let text = std::fs::read_to_string(&cfg_path).map_err(|e| err(&cfg_path, e))?;
    let mut value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| err(&cfg_path, format!("bad config: {e}")))?;
    crate::network::config::fill_saved_defaults(&mut value);
    let cfg: JalMtpConfig =
        serde_json::from_value(value).map_err(|e| err(&cfg_path, format!("bad config: {e}")))?;
    let mut model = JalMtp::new(&cfg, device)?;
    load_weights(&mut model, weights)?;
    Ok(model)
}

/// Loads weights from `weights` into an existing `model` (same config).
pub fn load_weights(model: &mut JalMtp, weights: &Path) -> Result<()> {
    if !weights.is_file() {
        return Err(err(weights, "no such file"));
    }
    let bytes = std::fs::read(weights).map_err(|e| err(weights, e))?;
    crate::run_folder::check_finite_weights(&bytes, weights).map_err(|e| err(weights, e))?;
    let mut store = SafetensorsStore::from_file(weights).validate(true);
    let res = model.load_from(&mut store).map_err(|e| err(weights, e))?;
    if !res.errors.is_empty() {
        return Err(err(weights, format!("{:?}", res.errors)));
    }
    if !res.missing.is_empty() {
        let names: Vec<_> = res.missing.iter().map(|(p, _)| p.as_str()).collect();
        return Err(err(
            weights,
            format!("missing tensors: {}", names.join(", ")),
        ));
    }
    if !res.unused.is_empty() {
        return Err(err(
            weights,
            format!("tensors not in this model: {}", res.unused.join(", ")),
        ));
    }
    Ok(())
}
