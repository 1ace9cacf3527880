//! LaneGCN as a training [`Task`]: its run config (`model` = [`LaneGcnConfig`], `features` =
//! [`ActorMapConfig`]), scenario loading and featurisation as an
//! [`ItemSource`](super::ItemSource) ([`super::DatasetSource`]), batching, the loss and the
//! focal agent's top-K for validation. Its one training entry, [`super::train_lanegcn`] (the
//! generic [`TrainLoop`](super::TrainLoop), as JAL-MTP's), and its
//! [`NetworkRunConfig`](super::NetworkRunConfig) are in `entry.rs`, beside JAL-MTP's.

use std::path::Path;

use burn::tensor::Device;
use jalmtp_data::features::{ActorMapBatch, ActorMapConfig, ActorMapFeatures, stack_actor_maps};
use jalmtp_data::{Protocol, Scenario};

use super::config::{NoInference, RunConfig, TrainConfig};
use super::error::{Result, TrainError};
use super::network::Network;
use super::sources::{DatasetSource, Featurizer, InMemorySource};
use super::train_loop::{LossParts, Task, model_device};
use super::val::ValPredictions;
use crate::inference::featurize_actor_map;
use crate::lanegcn::{LaneGcn, LaneGcnConfig, LaneGcnInputs, lanegcn_loss};

/// The run config of a LaneGCN training run (`RUN_DIR/config.json`, `model.network` =
/// `"lanegcn"`).
pub type LaneGcnRunConfig = RunConfig<LaneGcnConfig, ActorMapConfig, NoInference>;

/// Keys a hand-written LaneGCN run config may not set, with where their value comes from: the
/// lengths are the protocol's, the features' dilations the model's. Saved configs hold the
/// `features.` ones (kept equal to the model's, [`LaneGcnRunConfig::validate`]).
pub const LANEGCN_DERIVED_KEYS: [(&str, &str); 5] = [
    ("model.obs_len", "protocol (--protocol av1|av2)"),
    ("model.fut_len", "protocol (--protocol av1|av2)"),
    ("features.obs_len", "protocol (--protocol av1|av2)"),
    ("features.fut_len", "protocol (--protocol av1|av2)"),
    ("features.num_scales", "model.num_scales"),
];

impl LaneGcnRunConfig {
    /// A run config whose feature sizes (`T_p`, `T_f`, dilations) follow `model`, the other
    /// feature settings LaneGCN's (100 m boxes, 6 m left / right relations); its protocol the
    /// one of the model's lengths, if any.
    pub fn for_model(model: LaneGcnConfig, training: TrainConfig) -> Self {
        let features = ActorMapConfig {
            obs_len: model.obs_len,
            fut_len: model.fut_len,
            num_scales: model.num_scales,
            ..ActorMapConfig::default()
        };
        RunConfig {
            protocol: Protocol::of_lengths(model.obs_len, model.fut_len),
            model,
            features,
            training,
            inference: NoInference {},
        }
    }

    /// The paper's network and inputs at `protocol`'s lengths, the default training.
    pub fn for_protocol(protocol: Protocol) -> Self {
        Self::for_model(LaneGcnConfig::default(), TrainConfig::default()).with_protocol(protocol)
    }

    /// This config at `protocol`: the network's and the features' lengths set from it.
    pub fn with_protocol(mut self, protocol: Protocol) -> Self {
        self.protocol = Some(protocol);
        self.model.obs_len = protocol.obs_len();
        self.model.fut_len = protocol.fut_len();
        self.features.obs_len = protocol.obs_len();
        self.features.fut_len = protocol.fut_len();
        self
    }

    /// The CPU preset ([`LaneGcnConfig::cpu`]) with its inputs: lanes within a 50 m box
    /// instead of 100 m (at most 1,024 nodes) and the 32 actors nearest the focal agent
    /// (within 100 m), which is where a 3 s forecast's map and neighbours are; about a quarter
    /// of the paper-sized inputs' nodes on Argoverse 2 logs and the simulator's maps.
    pub fn cpu(training: TrainConfig) -> Self {
        let mut c = Self::for_model(LaneGcnConfig::cpu(), training);
        c.features.map_range = 50.0;
        c.features.max_nodes = 1024;
        c.features.max_actors = 32;
        c
    }

    pub(super) fn check(&self) -> Result<()> {
        self.model.validate()?;
        self.features.validate()?;
        self.training.validate()?;
        let (m, f) = (&self.model, &self.features);
        let mut bad: Vec<String> = [
            ("obs_len", m.obs_len, f.obs_len),
            ("fut_len", m.fut_len, f.fut_len),
            ("num_scales", m.num_scales, f.num_scales),
        ]
        .iter()
        .filter(|(_, a, b)| a != b)
        .map(|(n, a, b)| format!("{n}: model {a} vs features {b}"))
        .collect();
        if let Some(p) = self.protocol {
            bad.extend(
                [
                    ("model.obs_len", m.obs_len, p.obs_len()),
                    ("model.fut_len", m.fut_len, p.fut_len()),
                ]
                .iter()
                .filter(|(_, a, b)| a != b)
                .map(|(n, a, b)| format!("{n} {a}, but protocol {p} has {b}")),
            );
        }
        if !bad.is_empty() {
            return Err(TrainError::ConfigMismatch { fields: bad });
        }
        Ok(())
    }

    /// Errors unless `value` (read from `path`) is a LaneGCN run config.
    pub(super) fn ensure_lanegcn(value: &serde_json::Value, path: &Path) -> Result<()> {
        let network = Network::of_config(value, path)?;
        if network != Network::LaneGcn {
            return Err(TrainError::WrongNetwork {
                what: "a LaneGCN run config",
                needed: Network::LaneGcn.name(),
                found: network.name(),
            });
        }
        Ok(())
    }

    /// A saved LaneGCN run config (one without `protocol`, written before the field existed,
    /// gets the protocol of its lengths).
    pub(crate) fn from_saved_json(value: serde_json::Value, path: &Path) -> Result<Self> {
        Self::ensure_lanegcn(&value, path)?;
        let mut cfg: Self = serde_json::from_value(value).map_err(|source| TrainError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        if cfg.protocol.is_none() {
            cfg.protocol = Protocol::of_lengths(cfg.model.obs_len, cfg.model.fut_len);
        }
        Ok(cfg)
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
            reg: Some(l.reg),
            lane: None,
            traj: Some(l.cls),
            wp: None,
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
