//! JAL-MTP's run config ([`JalMtpRunConfig`], `RUN_DIR/config.json`): its defaults, checks,
//! feature config and the reading of a saved one. Reading a hand-written `--config` over a base
//! (`read_over`) is training's (`training/jalmtp.rs`), which re-exports these names.

use std::path::Path;

use jalmtp_data::Scenario;
use jalmtp_data::features::FeatureConfig;

use super::config::RunConfig;
use super::get_path;
use crate::network::config::JalMtpConfig;
use crate::run_folder::{Network, Result, TrainError, read_json};

/// The run config of a JAL-MTP training run (`RUN_DIR/config.json`).
pub type JalMtpRunConfig = RunConfig<JalMtpConfig>;

/// Keys a hand-written run config may not set, with where their value comes from: the lengths
/// are the protocol's, the features' sizes the model's, the proposals' horizon the future's.
/// Configs saved before the features derived from the model hold the `features.` ones; they
/// are checked against the model and dropped on load ([`JalMtpRunConfig::read_saved`]).
pub const DERIVED_KEYS: [(&str, &str); 9] = [
    ("model.obs_len", "protocol (--protocol av1|av2)"),
    ("model.fut_len", "protocol (--protocol av1|av2)"),
    ("features.obs_len", "protocol (--protocol av1|av2)"),
    ("features.fut_len", "protocol (--protocol av1|av2)"),
    ("features.max_agents", "model.max_agents"),
    ("features.relation_radius", "model.relation_radius"),
    ("features.proposals.max_proposals", "model.max_lanes"),
    ("features.proposals.nodes", "model.lane_nodes"),
    (
        "features.proposals.horizon_s",
        "protocol (the future's length at 10 Hz)",
    ),
];

impl Default for JalMtpRunConfig {
    fn default() -> Self {
        Self::for_protocol(jalmtp_data::Protocol::default())
    }
}

impl JalMtpRunConfig {
    /// Checks each part, and that the network's lengths are its protocol's (naming both).
    pub fn validate(&self) -> Result<()> {
        self.model.validate()?;
        self.inference.validate()?;
        self.training.validate()?;
        self.check_protocol_lengths((self.model.obs_len, self.model.fut_len))
    }

    /// Today's defaults at `protocol`: the default network (docs/SPEC.md) at the protocol's
    /// lengths, the default feature settings and training.
    pub fn for_protocol(protocol: jalmtp_data::Protocol) -> Self {
        RunConfig {
            protocol: Some(protocol),
            model: JalMtpConfig::default().with_protocol(protocol),
            features: Default::default(),
            training: Default::default(),
            inference: Default::default(),
        }
    }

    /// A run config of `model` (its protocol the one of its lengths, if any) with the default
    /// feature settings and inference (k-medians, temperature 1).
    pub fn for_model(model: JalMtpConfig, training: super::TrainConfig) -> Self {
        RunConfig {
            protocol: model.protocol(),
            model,
            features: Default::default(),
            training,
            inference: Default::default(),
        }
    }

    /// This config at `protocol`: the network's lengths set from it.
    pub fn with_protocol(self, protocol: jalmtp_data::Protocol) -> Self {
        RunConfig {
            protocol: Some(protocol),
            model: self.model.with_protocol(protocol),
            ..self
        }
    }

    /// The feature extraction the network reads: its sizes from the model (the proposals'
    /// horizon from `fut_len`), the rest from the `features` settings.
    pub fn feature_config(&self) -> FeatureConfig {
        FeatureConfig::new(&self.model.feature_sizes(), &self.features)
    }

    /// Errors unless `scenario` is of this run's protocol, naming both (a run of no protocol
    /// passes: its lengths are checked where the features are read).
    pub fn check_protocol(&self, scenario: &Scenario) -> Result<()> {
        match self.protocol {
            Some(p) => Ok(p.check_scenario(scenario)?),
            None => Ok(()),
        }
    }

    /// Reads a run config that jalmtp saved (a run folder's or a checkpoint's `config.json`):
    /// model keys it lacks predate them and take the values of the network it describes
    /// ([`crate::network::config::fill_saved_defaults`]); a `features` section of the old layout (with
    /// the sizes and the proposals' horizon) must agree with the model and is then dropped;
    /// a config without `protocol` gets the one of its lengths.
    pub fn read_saved(path: &Path) -> Result<Self> {
        Self::from_saved_json(read_json(path)?, path)
    }

    /// [`Self::read_saved`] of JSON already parsed from `path` (named in errors).
    pub(crate) fn from_saved_json(mut value: serde_json::Value, path: &Path) -> Result<Self> {
        ensure_jalmtp(&value, path)?;
        if let Some(m) = value.get_mut("model") {
            crate::network::config::fill_saved_defaults(m);
        }
        let old_features = value.as_object_mut().and_then(|o| o.remove("features"));
        let mut cfg: Self = serde_json::from_value(value).map_err(TrainError::json(path))?;
        if let Some(mut f) = old_features {
            cfg.features = cfg.settings_of_saved_features(&mut f, path)?;
        }
        if cfg.protocol.is_none() {
            cfg.protocol = cfg.model.protocol();
        }
        Ok(cfg)
    }

    /// The settings of a saved `features` section; the old layout's sizes are checked
    /// against the model (they were kept equal by a check then) and dropped.
    fn settings_of_saved_features(
        &self,
        features: &mut serde_json::Value,
        path: &Path,
    ) -> Result<jalmtp_data::features::FeatureSettings> {
        let derived =
            serde_json::to_value(self.feature_config()).map_err(TrainError::json(path))?;
        let mut bad = Vec::new();
        for (key, from) in DERIVED_KEYS {
            let Some(rel) = key.strip_prefix("features.") else {
                continue;
            };
            let (Some(saved), Some(want)) = (get_path(features, rel), get_path(&derived, rel))
            else {
                continue;
            };
            let same = match (saved.as_f64(), want.as_f64()) {
                (Some(a), Some(b)) => (a - b).abs() <= 1e-6 * b.abs().max(1.0),
                _ => saved == want,
            };
            if !same {
                bad.push(format!("{key}: saved {saved} vs {from} {want}"));
            }
            remove_path(features, rel);
        }
        if !bad.is_empty() {
            return Err(TrainError::CheckpointConfig {
                path: path.to_path_buf(),
                source: Box::new(TrainError::ConfigMismatch { fields: bad }),
            });
        }
        serde_json::from_value(std::mem::take(features)).map_err(TrainError::json(path))
    }
}

/// Removes the value at a dotted `key` of a JSON object (nothing when absent).
fn remove_path(value: &mut serde_json::Value, key: &str) {
    let (parent, last) = match key.rsplit_once('.') {
        Some((p, l)) => (p.split('.').try_fold(&mut *value, |v, k| v.get_mut(k)), l),
        None => (Some(value), key),
    };
    if let Some(o) = parent.and_then(|p| p.as_object_mut()) {
        o.remove(last);
    }
}

/// Errors unless the run config JSON read from `path` is JAL-MTP's (no `model.network`, or
/// `"jalmtp"`): JAL-MTP's model config ignores keys it does not know, so a LaneGCN config would
/// otherwise read as a default JAL-MTP.
pub(crate) fn ensure_jalmtp(value: &serde_json::Value, path: &Path) -> Result<()> {
    let network = Network::of_config(value, path)?;
    if network != Network::JalMtp {
        return Err(TrainError::WrongNetwork {
            what: "a JAL-MTP run config",
            needed: "jalmtp",
            found: network.name(),
        });
    }
    Ok(())
}
