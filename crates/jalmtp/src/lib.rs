//! jalmtp: multimodal motion forecasting of road agents with JAL-MTP.
//!
//! The three calls of the library: load a trained run (or pick a baseline), forecast a
//! scenario, read the K trajectories (map frame) and their probabilities:
//!
//! ```
//! # std::env::set_current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))?;
//! use jalmtp::{Forecaster, data::Dataset};
//!
//! let dev = Dataset::open(std::path::Path::new("../shared/data/av2-real-dev"))?;
//! let forecaster = Forecaster::lane_cv().with_k(3)?; // or Forecaster::load("run-dir")?
//! let forecast = forecaster.predict(&dev.load(0)?)?;
//! assert!(forecast.prediction.trajectories.len() <= 3);
//! assert!((forecast.prediction.probabilities.iter().sum::<f64>() - 1.0).abs() < 1e-9);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Training is one call too, [`model::training::train_jalmtp`]; the README's "Use as a
//! library" trains a tiny model and forecasts the real dev scenarios with it.
//!
//! The workspace's crates are re-exported so users depend on one name: [`data`] (formats,
//! scenario model, lane graph, proposals, features), [`sim`] (the traffic simulator),
//! [`eval`] (metrics, prediction files, baselines), [`model`] (the network and its training)
//! and [`plot`] (scene, horizon and training-curve figures). [`pipeline`] is the one home of
//! the stages every caller shares (the baselines by name, a dataset in memory, a predictor over
//! it, the standard score); [`experiment`] runs the paper's Tables I-III end to end
//! (`jalmtp experiment paper`). The `jalmtp` command line is the `jalmtp-cli` crate.
#![warn(missing_docs)]

mod forecast;

pub use forecast::{Forecast, ForecastError, Forecaster};
pub use jalmtp_data as data;
pub use jalmtp_eval as eval;
pub use jalmtp_model as model;
pub use jalmtp_model::pretrained;
pub use jalmtp_plot as plot;
pub use jalmtp_sim as sim;

pub mod experiment;
pub mod pipeline;

/// The README's Rust examples, compiled and run by `cargo test --doc`.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeDoctests;
