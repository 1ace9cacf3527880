//! LaneGCN's run config ([`LaneGcnRunConfig`], `RUN_DIR/config.json` with `model.network` =
//! `"lanegcn"`): its presets, checks, inputs' config and the reading of a saved one. Reading a
//! hand-written `--config` over a base is training's (`training/lanegcn.rs`), which re-exports
//! these names.

use std::path::Path;

use jalmtp_data::Protocol;
use jalmtp_data::features::{ActorMapConfig, ActorMapSettings};

use super::config::{NoInference, RunConfig, TrainConfig};
use crate::lanegcn::LaneGcnConfig;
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

    pub(crate) fn check(&self) -> Result<()> {
        self.model.validate()?;
        self.feature_config().validate()?;
        self.training.validate()?;
        self.check_protocol_lengths((self.model.obs_len, self.model.fut_len))
    }

    /// Errors unless `value` (read from `path`) is a LaneGCN run config.
    pub(crate) fn ensure_lanegcn(value: &serde_json::Value, path: &Path) -> Result<()> {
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
        let [obs, fut, scales] = saved_sizes(&mut value);
        let mut cfg: Self = serde_json::from_value(value).map_err(TrainError::json(path))?;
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
