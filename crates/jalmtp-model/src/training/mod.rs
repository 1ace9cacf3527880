//! Training machinery around a network: configuration, learning-rate schedule, global-norm
//! gradient clipping, a streaming data loader, the run directory (config, metrics log,
//! checkpoints written atomically) and the loop with exact resume.
//!
//! The loop is generic over a [`Task`] (model init, loss, top-K prediction), so it is tested on
//! a tiny network of its own and drives JAL-MTP through the JAL-MTP task the same way.

mod checkpoint;
mod clip;
mod config;
mod error;
mod loader;
mod metrics;
mod run;
mod schedule;
mod trainer;
mod val;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_jalmtp;

pub use checkpoint::{
    CHECKPOINT_CONFIG, CHECKPOINT_MODEL, CHECKPOINT_OPTIMIZER, CHECKPOINT_STATE, Checkpoint,
    TrainState, load_checkpoint_state, load_model_weights, model_to_safetensors, save_checkpoint,
    stable_param_ids, write_atomic,
};
pub use clip::clip_global_norm;
pub use config::{RunConfig, TrainConfig};
pub use error::{Result, TrainError};
pub use loader::{BatchLoader, ItemSource, LoadedBatch, epoch_permutation};
pub use metrics::{EpochRecord, METRICS_CSV_HEADER, MetricsLog};
pub use run::RunDir;
pub use schedule::LrSchedule;
pub use trainer::{LossParts, StepGrads, StepInfo, Task, TrainObserver, TrainOutcome, Trainer};
pub use val::{TopK, ValAccumulator, ValMetrics};

mod jalmtp;
mod predictor;

pub use jalmtp::{
    InMemorySource, JalMtpRunConfig, JalMtpTask, ScenarioFeatureSource, collate_features, featurize,
};
pub use predictor::{ModelPredictor, store_temperature};
