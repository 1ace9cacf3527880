//! Training machinery around a network: configuration, learning-rate schedule, global-norm
//! gradient clipping, one optimiser step on JAL-MTP ([`Trainer`], `step.rs`), a streaming data
//! loader, the run directory (config, metrics log, checkpoints written atomically), the loop
//! with exact resume ([`TrainLoop`], `train_loop.rs`) and the one entry per network
//! (`entry.rs`).
//!
//! The loop is generic over a [`Task`] (model init, loss, top-K prediction), so it is tested on
//! a tiny network of its own and drives JAL-MTP and LaneGCN through their tasks the same way;
//! [`Network`] says which network a run config describes, [`NetworkRunConfig`] is what the
//! commands need of either.

mod checkpoint;
mod clip;
mod config;
mod entry;
mod error;
mod loader;
mod metrics;
mod options;
mod run;
mod schedule;
mod sha256;
mod sources;
mod step;
mod train_loop;
mod val;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_jalmtp;
#[cfg(test)]
mod tests_lanegcn;

pub use checkpoint::{
    CHECKPOINT_CONFIG, CHECKPOINT_MANIFEST, CHECKPOINT_MODEL, CHECKPOINT_OPTIMIZER,
    CHECKPOINT_PAUSE_ENV, CHECKPOINT_STATE, Checkpoint, FileHash, Manifest, TrainState,
    check_finite_weights, interpolate_weights, load_checkpoint_state, load_model_weights,
    load_model_weights_from_bytes, model_to_safetensors, save_checkpoint, stable_param_ids,
    verify_manifest, write_atomic,
};
pub use clip::clip_global_norm;
pub use config::{NoInference, RunConfig, TrainConfig, TrainConfigError};
pub use entry::{FINETUNED_WEIGHTS, INIT_WEIGHTS, init_from, train_jalmtp, train_lanegcn};
pub use error::{Result, TrainError};
pub use loader::{BatchLoader, ItemError, ItemSource, LoadedBatch, Mix, epoch_permutation};
pub use metrics::{EpochRecord, MetricsLog};
pub use options::{TrainOptions, TrainReport};
pub use run::RunDir;
pub use schedule::LrSchedule;
pub use step::{DEFAULT_PARTS, StepLoss, Trainer, gradients, gradients_in_parts};
pub use train_loop::{
    LossParts, StepGrads, StepInfo, Task, TrainLoop, TrainObserver, TrainOutcome,
};
pub use val::{ValAccumulator, ValMetrics, ValPredictions};

mod jalmtp;
mod lanegcn;
mod network;

pub use jalmtp::{JalMtpRunConfig, JalMtpTask, ScenarioFeatureSource, collate_features};
pub use lanegcn::{
    ActorMapSource, InMemoryActorMapSource, LaneGcnRunConfig, LaneGcnTask, collate_actor_maps,
};
pub use network::{Network, NetworkRunConfig};
pub use sources::{DatasetSource, Featurizer, InMemorySource};

pub(crate) use checkpoint::rewrite_checkpoint_file;
pub(crate) use jalmtp::tensor_values;
pub(crate) use network::read_json;
