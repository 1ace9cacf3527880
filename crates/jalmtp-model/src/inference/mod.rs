//! Forecasting with a trained network: a scenario's inputs ([`featurize()`]), the trained
//! forecaster [`ModelPredictor`] (a run folder or checkpoint of JAL-MTP or LaneGCN, implementing
//! `jalmtp_eval::Predictor`), the rules that keep the final `K` forecasts among the `N x K`
//! candidates ([`selection`]), the score temperature that turns their scores into probabilities
//! ([`temperature`]), and the conversion back to the map frame (`frame.rs`).

pub mod featurize;
mod frame;
mod model_predictor;
pub mod selection;
pub mod temperature;

pub use featurize::{featurize, featurize_actor_map};
pub use model_predictor::ModelPredictor;
pub use selection::{ParseSelectionError, SELECTION_SPELLINGS, Selection, SelectionSpelling};
pub use temperature::{
    FittedTemperature, TemperatureSample, fit_temperature, probabilities, store_temperature,
};
