//! Forecasting with a trained network: a scenario's inputs ([`featurize()`]), the trained
//! forecaster [`ModelPredictor`] (a run folder or checkpoint of JAL-MTP or LaneGCN, implementing
//! `jalmtp_eval::Predictor`), the rules that keep the final `K` forecasts among the `N x K`
//! candidates and how their scores become probabilities ([`selection`], [`select()`]), with
//! the rule and the score temperature of a run ([`InferenceConfig`]), the temperature's fit
//! ([`temperature`]), and the conversion back to the map frame (`frame.rs`).
//!
//! The run configs it loads, [`InferenceConfig`] and the rules' [`Selection`] with their
//! spellings are `crate::run_config`'s (re-exported here under their old paths), so it imports
//! `run_config` and `run_folder` but never `training`, which imports it.

pub mod config;
pub mod featurize;
mod frame;
mod model_predictor;
pub mod selection;
pub mod temperature;

pub use config::InferenceConfig;
pub use featurize::{featurize, featurize_actor_map};
pub use model_predictor::ModelPredictor;
pub use selection::{
    ParseSelectionError, SELECTION_SPELLINGS, Selected, Selection, SelectionSpelling,
    probabilities, select,
};
pub use temperature::{FittedTemperature, TemperatureSample, fit_temperature, store_temperature};
