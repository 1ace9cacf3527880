//! LaneGCN as a training [`Task`]: reading a hand-written run config over a base (the run config,
//! `model` = [`LaneGcnConfig`], `features` = `ActorMapSettings`, the inputs' [`ActorMapConfig`]
//! derived from both, is `crate::run_config`'s, re-exported here), scenario loading and featurisation as an
//! [`ItemSource`](super::ItemSource) ([`super::DatasetSource`]), batching, the loss and the
//! focal agent's top-K for validation. Its one training entry, [`super::train_lanegcn`] (the
//! generic [`TrainLoop`](super::TrainLoop), as JAL-MTP's), and its
//! [`NetworkRunConfig`](super::NetworkRunConfig) are in `entry.rs`, beside JAL-MTP's.

use std::path::Path;

use burn::tensor::Device;
use jalmtp_data::features::{ActorMapBatch, ActorMapConfig, ActorMapFeatures, stack_actor_maps};
use jalmtp_data::{Protocol, Scenario};

use super::sources::{DatasetSource, Featurizer, InMemorySource};
use super::train_loop::{LossParts, Task, model_device};
use super::val::ValPredictions;
use crate::inference::featurize_actor_map;
use crate::lanegcn::{LaneGcn, LaneGcnConfig, LaneGcnInputs, lanegcn_loss};
use crate::network::LossTerms;
pub use crate::run_config::{LANEGCN_DERIVED_KEYS, LaneGcnRunConfig};
use crate::run_folder::Result;

impl LaneGcnRunConfig {
    /// A hand-written LaneGCN run config's JSON `value` (read from `path`) over `base`
    /// ([`NetworkRunConfig::read_over_value`](super::NetworkRunConfig::read_over_value)).
    pub(super) fn overlay_json(
        value: serde_json::Value,
        path: &Path,
        base: &Self,
        protocol: Option<Protocol>,
    ) -> Result<Self> {
        super::network::merge_over(
            value,
            path,
            base,
            protocol,
            &LANEGCN_DERIVED_KEYS,
            |value| {
                // `jalmtp train --model lanegcn --config ft.json` with a config that only sets
                // the training part: the model part is LaneGCN's (a JAL-MTP one is refused).
                if value.get("model").and_then(|m| m.get("network")).is_some() {
                    Self::ensure_lanegcn(value, path)?;
                }
                Ok(())
            },
        )
    }
}

impl Featurizer for ActorMapConfig {
    type Features = ActorMapFeatures;
    fn featurize(&self, scenario: &Scenario) -> jalmtp_data::Result<ActorMapFeatures> {
        featurize_actor_map(scenario, self)
    }
}

/// LaneGCN's inputs of a [`Dataset`](jalmtp_data::Dataset) on disk, loaded and featurised one at a time.
pub type ActorMapSource = DatasetSource<ActorMapConfig>;

/// LaneGCN's inputs of in-memory scenarios, featurised on demand.
pub type InMemoryActorMapSource = InMemorySource<ActorMapConfig>;

/// Batch collation for [`super::BatchLoader`]: [`stack_actor_maps`].
pub fn collate_actor_maps(
    cfg: ActorMapConfig,
) -> impl Fn(Vec<ActorMapFeatures>) -> std::result::Result<ActorMapBatch, String> + Send + Sync + 'static
{
    move |items| stack_actor_maps(&items, &cfg).map_err(|e| e.to_string())
}

/// LaneGCN trained with its max-margin and smooth-L1 loss on every actor with a future,
/// validated on the focal agents' top K.
pub struct LaneGcnTask {
    /// Network config.
    pub config: LaneGcnConfig,
    /// Forecasts validated per focal agent (Argoverse K = 6, or fewer modes).
    pub k: usize,
}

impl LaneGcnTask {
    /// The task for `config`, validated on the top 6 (or all modes when fewer).
    pub fn new(config: LaneGcnConfig) -> Self {
        let k = 6.min(config.modes);
        LaneGcnTask { config, k }
    }
}

impl Task for LaneGcnTask {
    type Model = LaneGcn;
    type Batch = ActorMapBatch;

    fn init_model(&self, device: &Device) -> Result<LaneGcn> {
        Ok(LaneGcn::new(&self.config, device)?)
    }

    fn loss(&self, model: &LaneGcn, batch: &ActorMapBatch) -> Result<LossParts> {
        let device = model_device(model)?;
        let x = LaneGcnInputs::from_batch(batch, &self.config, &device)?;
        let out = model.forward(&x);
        let l = lanegcn_loss(&out.reg, &out.cls, &x, &self.config)?;
        Ok(LossParts {
            total: l.total,
            terms: LossTerms {
                reg: Some(l.reg),
                lane: None,
                traj: Some(l.cls),
                wp: None,
            },
        })
    }

    fn predict(&self, model: &LaneGcn, batch: &ActorMapBatch) -> Result<ValPredictions> {
        let device = model_device(model)?;
        let x = LaneGcnInputs::from_batch(batch, &self.config, &device)?;
        let out = model.forward(&x);
        let top = model.focal_top_k(&out, &x, self.k)?;
        let (future, future_mask) = batch.focal_future(self.config.fut_len);
        Ok(ValPredictions {
            batch_size: batch.batch_size,
            k: self.k,
            horizon: self.config.fut_len,
            trajectories: top.trajectories,
            probabilities: top.probabilities,
            future,
            future_mask,
        })
    }
}
