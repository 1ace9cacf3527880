//! The JAL-MTP network in burn (`MODEL.md`): config with ablation switches, layers, modules,
//! the predictor, its loss, one training step, and safetensors checkpoints.
//!
//! ```no_run
//! use burn::prelude::*;
//! use jalmtp_model::{JalMtp, JalMtpConfig};
//! let device = Device::flex();
//! let model = JalMtp::new(&JalMtpConfig::default(), &device).unwrap();
//! # let _ = model;
//! ```
#![warn(missing_docs)]

pub mod checkpoint;
pub mod config;
pub mod error;
pub mod layers;
pub mod loss;
pub mod modules;
pub mod predictor;
pub mod train;
pub mod training;

pub use burn;
pub use config::{JalMtpConfig, LaneAttention, Social};
pub use error::{ModelError, Result};
pub use loss::{LossOutput, loss};
pub use predictor::{Inputs, JalMtp, Output, TopK};
pub use train::{StepLoss, Trainer};

/// Number of trainable scalars of `model`.
pub fn num_params(model: &JalMtp) -> usize {
    use burn::module::Module;
    model.num_params()
}
