//! What a training run takes besides its config and what it gives back: the types every
//! network's entry ([`super::train_jalmtp`], [`super::train_lanegcn`]) and
//! [`super::NetworkRunConfig::train`] share.

use std::path::PathBuf;

use super::train_loop::TrainOutcome;
use crate::device::DeviceSpec;
use crate::inference::FittedTemperature;

/// How a run starts and ends besides its config (all off by default: a fresh run).
#[derive(Debug, Clone, Default)]
pub struct TrainOptions {
    /// Continue the run in the output folder exactly where its last checkpoint stopped.
    pub resume: bool,
    /// Start from these weights (a `model.safetensors` of the same network, see
    /// [`super::init_from`]) instead of the seed's initialisation; ignored with `resume`.
    pub init_weights: Option<PathBuf>,
    /// At the end, fit the score temperature of the best checkpoint on the validation set
    /// into `best/config.json` (what `jalmtp train` does).
    pub fit_temperature: bool,
    /// The device the network trains (and validates, and fits the temperature) on; the CPU by
    /// default. Checkpoints do not depend on it: one trained here loads on any other.
    pub device: DeviceSpec,
}

/// What [`super::train_jalmtp`] (or [`super::train_lanegcn`]) did.
#[derive(Debug, Clone)]
pub struct TrainReport {
    /// The loop's outcome (final state, records of this session, whether the budget ended it).
    pub outcome: TrainOutcome,
    /// The fitted temperature, when asked for and the model has selectors to calibrate.
    pub temperature: Option<FittedTemperature>,
    /// `training.init_interpolation`'s weight, when the best checkpoint was interpolated in
    /// this call (not when an earlier call already did).
    pub interpolated: Option<f64>,
}
