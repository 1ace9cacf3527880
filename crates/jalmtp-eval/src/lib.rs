//! Argoverse motion-forecasting metrics, prediction files and non-learned baselines.
//!
//! The pipeline's last stage: a [`Predictor`] turns a scenario into a [`Prediction`]
//! (K trajectories + probabilities in the map frame); [`io`] writes and reads them as JSON lines
//! or the official AV2 submission parquet; [`evaluate()`] checks a file against a dataset's
//! [`ground_truth()`] and streams it through the [`metrics`] accumulators.
#![warn(missing_docs)]

pub mod baselines;
pub mod error;
pub mod evaluate;
pub mod ground_truth;
pub mod groups;
pub mod io;
pub mod metrics;
pub mod prediction;
pub mod predictor;
pub mod stats;

pub use error::{EvalError, Result};
pub use evaluate::{EvalConfig, Evaluator, evaluate};
pub use ground_truth::{GroundTruth, ground_truth};
pub use groups::{GroupBy, GroupReport, evaluate_groups, group_of};
pub use metrics::{
    CalibrationReport, MetricSpec, MetricsAccumulator, MetricsReport, MetricsRow, ScenarioMetrics,
};
pub use prediction::{Prediction, PredictionRules};
pub use predictor::Predictor;
