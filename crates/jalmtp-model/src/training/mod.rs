//! Training machinery around a network: configuration, learning-rate schedule, global-norm
//! gradient clipping, one optimiser step on JAL-MTP ([`Trainer`], `step.rs`), a streaming data
//! loader, the loop with exact resume ([`TrainLoop`], `train_loop.rs`) and the one entry per
//! network (`entry.rs`). The run folder it writes (config, metrics log, checkpoints written
//! atomically, the error type) is `crate::run_folder`'s format, and the run config saved in it
//! (`RunConfig`, `TrainConfig`, the schedule, each network's run config with its checks) is
//! `crate::run_config`'s, both re-exported here under the names they always had; validation and
//! the temperature fit go through `crate::inference`.
//!
//! The loop is generic over a [`Task`] (model init, loss, top-K prediction), so it is tested on
//! a tiny network of its own and drives JAL-MTP and LaneGCN through their tasks the same way;
//! [`Network`] says which network a run config describes, [`NetworkRunConfig`] is what the
//! commands need of either.

mod clip;
mod entry;
mod loader;
mod options;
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

pub use crate::run_config::{LrSchedule, NoInference, RunConfig, TrainConfig};
pub use crate::run_folder::{
    CHECKPOINT_CONFIG, CHECKPOINT_MANIFEST, CHECKPOINT_MODEL, CHECKPOINT_OPTIMIZER,
    CHECKPOINT_PAUSE_ENV, CHECKPOINT_STATE, Checkpoint, EpochRecord, FileHash, Manifest,
    MetricsLog, Network, Result, RunDir, TrainConfigError, TrainError, TrainState,
    check_finite_weights, interpolate_weights, load_checkpoint_state, load_model_weights,
    load_model_weights_from_bytes, model_to_safetensors, save_checkpoint, stable_param_ids,
    verify_manifest, write_atomic,
};
pub use clip::clip_global_norm;
pub use entry::{FINETUNED_WEIGHTS, INIT_WEIGHTS, init_from, train_jalmtp, train_lanegcn};
pub use loader::{BatchLoader, ItemError, ItemSource, LoadedBatch, Mix, epoch_permutation};
pub use options::{TrainOptions, TrainReport};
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
pub use network::NetworkRunConfig;
pub use sources::{DatasetSource, Featurizer, InMemorySource};
