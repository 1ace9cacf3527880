//! The JAL-MTP and LaneGCN networks in burn (`docs/SPEC.md`), how a trained one forecasts, and
//! how one is trained. The folders say which is which:
//!
//! - [`network`]: JAL-MTP itself: [`JalMtpConfig`] (serde, `docs/SPEC.md` defaults, ablation
//!   switches), [`Inputs`] (a `jalmtp_data::features::FeatureBatch` as tensors), [`JalMtp`]
//!   read top down (`network/model.rs`), its blocks (`network/modules/`) and layers
//!   (`network/layers/`), the training targets and the [`loss`](mod@network::loss) module.
//! - [`lanegcn`]: LaneGCN, the second network, in one folder of its own.
//! - [`inference`]: forecasting with a trained network: featurisation, the trained forecaster
//!   [`inference::ModelPredictor`] (implements `jalmtp_eval::Predictor`), the [`Selection`]
//!   rules and the run's [`InferenceConfig`], the score temperature and the conversion back to the map frame.
//! - [`run_folder`]: the run folder and checkpoint format both of the next two use: paths,
//!   `config.json`'s network, weights (de)serialisation, manifests, the metrics log and the
//!   error type; it imports neither.
//! - [`training`]: one optimiser step ([`Trainer`]), the loop (`training::TrainLoop`) with
//!   its loader, and the one training entry per network; it writes run folders through
//!   [`run_folder`] and validates through [`inference`].
//! - [`parity`]: test support, the PyTorch twin's fixture format (weights + config alone; runs
//!   write `run_folder::Checkpoint` folders, which prediction loads).
//!
//! The public API, in the order a trainer uses it: [`JalMtpConfig`] -> [`JalMtp::new`] ->
//! [`Inputs::from_batch`] -> [`JalMtp::forward`] -> [`loss()`] / [`InferenceConfig::select`];
//! [`Trainer::step`] for one Adam step. Parity with the PyTorch twin in `scripts/torch_twin/`
//! is tested in `tests/parity.rs`.
//!
//! ```no_run
//! use burn::prelude::*;
//! use jalmtp_model::{JalMtp, JalMtpConfig};
//! let device = Device::flex();
//! let model = JalMtp::new(&JalMtpConfig::default(), &device).unwrap();
//! # let _ = model;
//! ```
#![warn(missing_docs)]

pub mod bench;
pub mod device;
pub mod error;
pub mod inference;
pub mod lanegcn;
pub mod network;
mod parallel;
pub mod parity;
pub mod pretrained;
pub mod run_config;
pub mod run_folder;
pub mod training;

pub use burn;
pub use device::DeviceSpec;
pub use error::{ModelError, Result};
pub use inference::{InferenceConfig, SELECTION_SPELLINGS, Selected, Selection};
pub use lanegcn::{LaneGcn, LaneGcnConfig};
pub use network::loss;
pub use network::{
    Inputs, JalMtp, JalMtpConfig, LaneAttention, LossConfig, LossOutput, LossTerms, Output, Social,
};
pub use training::{NoInference, StepLoss, Trainer};

/// Number of trainable scalars of `model`.
pub fn num_params(model: &JalMtp) -> usize {
    use burn::module::Module;
    model.num_params()
}

/// Serialises the tests that draw from burn's random generator. Its state is one per process
/// (`Device::seed` resets it, every random init draws from it), so a test seeding and building
/// a model while another test draws numbers got other weights: the bit-for-bit resume tests
/// failed about 1 run in 4 (first blamed on the shared rayon pool).
#[cfg(test)]
pub(crate) fn rng_lock() -> std::sync::MutexGuard<'static, ()> {
    static RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());
    RNG.lock().unwrap_or_else(|e| e.into_inner())
}
