//! LaneGCN as a training [`Task`]: its run config (`model` = [`LaneGcnConfig`], `features` =
//! [`ActorMapSettings`]; the inputs' [`ActorMapConfig`] derives from both), scenario loading and featurisation as an
//! [`ItemSource`](super::ItemSource) ([`super::DatasetSource`]), batching, the loss and the
//! focal agent's top-K for validation. Its one training entry, [`super::train_lanegcn`] (the
//! generic [`TrainLoop`](super::TrainLoop), as JAL-MTP's), and its
//! [`NetworkRunConfig`](super::NetworkRunConfig) are in `entry.rs`, beside JAL-MTP's.

use std::path::Path;

use burn::tensor::Device;
use jalmtp_data::features::{
    ActorMapBatch, ActorMapConfig, ActorMapFeatures, ActorMapSettings, stack_actor_maps,
};
use jalmtp_data::{Protocol, Scenario};

use super::config::{NoInference, RunConfig, TrainConfig};
use super::sources::{DatasetSource, Featurizer, InMemorySource};
use super::train_loop::{LossParts, Task, model_device};
use super::val::ValPredictions;
use crate::inference::featurize_actor_map;
use crate::lanegcn::{LaneGcn, LaneGcnConfig, LaneGcnInputs, lanegcn_loss};
use crate::run_folder::{Network, Result, TrainError};

/// The run config of a LaneGCN training run (`RUN_DIR/config.json`, `model.network` =
/// `"lanegcn"`).
pub type LaneGcnRunConfig = RunConfig<LaneGcnConfig, ActorMapSettings, NoInference>;

/// Keys a hand-written LaneGCN run config may not set, with where their value comes from: the
/// lengths are the protocol's, the features' dilations the model's. Configs saved before the
/// inputs derived from the model hold the `features.` ones; they are checked against the model
/// and dropped on load.
pub const LANEGCN_DERIVED_KEYS: [(&str, &str); 5] = [
    ("model.obs_len", "protocol (--protocol av1|av2)"),
    ("model.fut_len", "protocol (--protocol av1|av2)"),
    ("features.obs_len", "protocol (--protocol av1|av2)"),
    ("features.fut_len", "protocol (--protocol av1|av2)"),
    ("features.num_scales", "model.num_scales"),
];

impl LaneGcnRunConfig {
    /// A run config of `model` with LaneGCN's feature settings (100 m boxes, 6 m left / right
    /// relations); its protocol the one of the model's lengths, if any.
    pub fn for_model(model: LaneGcnConfig, training: TrainConfig) -> Self {
        RunConfig {
            protocol: Protocol::of_lengths(model.obs_len, model.fut_len),
            model,
            features: ActorMapSettings::default(),
            training,
            inference: NoInference {},
        }
    }

    /// The inputs the network reads: its lengths and dilations from the model, the rest from
    /// the `features` settings.
    pub fn feature_config(&self) -> ActorMapConfig {
        ActorMapConfig::new(&self.model.actor_map_sizes(), &self.features)
    }

    /// The paper's network and inputs at `protocol`'s lengths, the default training.
    pub fn for_protocol(protocol: Protocol) -> Self {
        Self::for_model(LaneGcnConfig::default(), TrainConfig::default()).with_protocol(protocol)
    }

    /// This config at `protocol`: the network's lengths (and so the inputs') set from it.
    pub fn with_protocol(mut self, protocol: Protocol) -> Self {
        self.protocol = Some(protocol);
        self.model.obs_len = protocol.obs_len();
        self.model.fut_len = protocol.fut_len();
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
        self.feature_config().validate()?;
        self.training.validate()?;
        self.check_protocol_lengths((self.model.obs_len, self.model.fut_len))
    }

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
    /// gets the protocol of its lengths; a `features` section with the sizes, written before
    /// they derived from the model, must agree with the model and they are dropped).
    pub(crate) fn from_saved_json(mut value: serde_json::Value, path: &Path) -> Result<Self> {
        Self::ensure_lanegcn(&value, path)?;
        let json_error = |source| TrainError::Json {
            path: path.to_path_buf(),
            source,
        };
        let [obs, fut, scales] = saved_sizes(&mut value);
        let mut cfg: Self = serde_json::from_value(value).map_err(json_error)?;
        let derived = cfg.model.actor_map_sizes();
        let bad: Vec<String> = [
            ("features.obs_len", obs, derived.obs_len, "model.obs_len"),
            ("features.fut_len", fut, derived.fut_len, "model.fut_len"),
            (
                "features.num_scales",
                scales,
                derived.num_scales,
                "model.num_scales",
            ),
        ]
        .into_iter()
        .filter_map(|(key, saved, want, from)| match saved {
            Some(v) if v != serde_json::json!(want) => {
                Some(format!("{key}: saved {v} vs {from} {want}"))
            }
            _ => None,
        })
        .collect();
        if !bad.is_empty() {
            return Err(TrainError::CheckpointConfig {
                path: path.to_path_buf(),
                source: Box::new(TrainError::ConfigMismatch { fields: bad }),
            });
        }
        if cfg.protocol.is_none() {
            cfg.protocol = Protocol::of_lengths(cfg.model.obs_len, cfg.model.fut_len);
        }
        Ok(cfg)
    }
}

/// Takes the sizes a `features` section saved before they derived from the model holds
/// (`obs_len`, `fut_len`, `num_scales`, in that order) out of a LaneGCN run config's JSON.
fn saved_sizes(value: &mut serde_json::Value) -> [Option<serde_json::Value>; 3] {
    let mut features = value.get_mut("features").and_then(|f| f.as_object_mut());
    ["obs_len", "fut_len", "num_scales"].map(|k| features.as_mut().and_then(|f| f.remove(k)))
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
