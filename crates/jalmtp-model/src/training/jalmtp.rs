//! JAL-MTP as a training [`Task`]: the run config, scenario loading and featurisation as an
//! [`ItemSource`](super::ItemSource) ([`super::DatasetSource`]), batching, loss (eqs. 9-12 +
//! L_wp, [`crate::network::loss()`], docs/SPEC.md#loss) and top-6 prediction.

use std::path::Path;

use burn::tensor::Device;
use jalmtp_data::Scenario;
use jalmtp_data::features::{self, FeatureBatch, FeatureConfig, ScenarioFeatures};

use super::config::RunConfig;
use super::network::get_path;
use super::sources::{DatasetSource, Featurizer};
use super::train_loop::{LossParts, StepGrads, Task, model_device};
use super::val::ValPredictions;
use crate::inference::{InferenceConfig, featurize};
use crate::network::config::JalMtpConfig;
use crate::network::{Inputs, JalMtp};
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
        let json_error = |source| TrainError::Json {
            path: path.to_path_buf(),
            source,
        };
        if let Some(m) = value.get_mut("model") {
            crate::network::config::fill_saved_defaults(m);
        }
        let old_features = value.as_object_mut().and_then(|o| o.remove("features"));
        let mut cfg: Self = serde_json::from_value(value).map_err(json_error)?;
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
            serde_json::to_value(self.feature_config()).map_err(|source| TrainError::Json {
                path: path.to_path_buf(),
                source,
            })?;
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
        serde_json::from_value(std::mem::take(features)).map_err(|source| TrainError::Json {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads a hand-written run config file (`--config`) over `base`: every section merges
    /// field by field over `base`'s (what the file leaves out keeps `base`'s value). The
    /// protocol is `protocol` (the command's flag), else the file's `protocol`, else
    /// `base`'s, and sets the lengths; a flag and a file that disagree are refused, and so
    /// are keys that follow from another setting ([`DERIVED_KEYS`]) and moved model keys.
    pub fn read_over(
        path: &Path,
        base: &Self,
        protocol: Option<jalmtp_data::Protocol>,
    ) -> Result<Self> {
        Self::overlay_json(read_json(path)?, path, base, protocol)
    }

    /// [`Self::read_over`] of JSON already parsed from `path` (named in errors).
    pub fn overlay_json(
        value: serde_json::Value,
        path: &Path,
        base: &Self,
        protocol: Option<jalmtp_data::Protocol>,
    ) -> Result<Self> {
        super::network::merge_over(value, path, base, protocol, &DERIVED_KEYS, |value| {
            ensure_jalmtp(value, path)?;
            match value.get("model") {
                Some(m) => crate::network::config::refuse_moved_keys(m).map_err(|source| {
                    TrainError::MovedKey {
                        path: path.to_path_buf(),
                        source,
                    }
                }),
                None => Ok(()),
            }
        })
    }

    /// Reads a hand-written run config file over today's defaults at `protocol` (the flag),
    /// else at the file's `protocol`, else at Argoverse 1 ([`Self::read_over`]).
    pub fn read(path: &Path, protocol: Option<jalmtp_data::Protocol>) -> Result<Self> {
        let base = Self::for_protocol(protocol.unwrap_or_default());
        // The file's own protocol is resolved in `read_over`; the default's lengths are then
        // replaced by it.
        Self::read_over(path, &base, protocol)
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
fn ensure_jalmtp(value: &serde_json::Value, path: &Path) -> Result<()> {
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

impl Featurizer for FeatureConfig {
    type Features = ScenarioFeatures;
    fn featurize(&self, scenario: &Scenario) -> jalmtp_data::Result<ScenarioFeatures> {
        featurize(scenario, self)
    }
}

/// JAL-MTP's inputs of a [`Dataset`](jalmtp_data::Dataset) on disk, loaded and featurised one at a time.
pub type ScenarioFeatureSource = DatasetSource<FeatureConfig>;

/// Batch collation for [`super::BatchLoader`]: `features::stack`.
pub fn collate_features(
    cfg: FeatureConfig,
) -> impl Fn(Vec<ScenarioFeatures>) -> std::result::Result<FeatureBatch, String> + Send + Sync + 'static
{
    move |items| features::stack(&items, &cfg).map_err(|e| e.to_string())
}

/// JAL-MTP trained with the loss of docs/SPEC.md#loss.
pub struct JalMtpTask {
    /// Network config.
    pub config: JalMtpConfig,
    /// How validation chooses the final forecasts (the run's rule and temperature).
    pub inference: InferenceConfig,
    /// Modes reported for validation (Argoverse K = 6).
    pub k: usize,
}

impl JalMtpTask {
    /// The task for `config`, validated on the 6 forecasts `inference` keeps.
    pub fn new(config: JalMtpConfig, inference: InferenceConfig) -> Self {
        let k = 6.min(config.max_lanes * config.modes);
        JalMtpTask {
            config,
            inference,
            k,
        }
    }
}

/// The values of an output tensor (`what`: which one, for the error) as `f32`.
pub(crate) fn tensor_values(
    data: burn::tensor::TensorData,
    what: &'static str,
) -> Result<Vec<f32>> {
    data.try_to_vec::<f32>()
        .map_err(|e| TrainError::TensorRead {
            what,
            message: format!("{e:?}"),
        })
}

fn values(t: burn::tensor::Tensor<1>) -> Option<f64> {
    t.into_scalar::<f64>().into()
}

impl Task for JalMtpTask {
    type Model = JalMtp;
    type Batch = FeatureBatch;

    fn init_model(&self, device: &Device) -> Result<JalMtp> {
        Ok(JalMtp::new(&self.config, device)?)
    }

    fn loss(&self, model: &JalMtp, batch: &FeatureBatch) -> Result<LossParts> {
        let device = model_device(model)?;
        let x = Inputs::from_batch(batch, &self.config, &device)?;
        let out = model.forward_train(&x);
        let l = crate::network::loss::loss(&out, &x, &self.config)?;
        Ok(LossParts {
            total: l.total,
            reg: values(l.reg),
            lane: values(l.lane),
            traj: values(l.traj),
            wp: values(l.wp),
        })
    }

    fn gradients(&self, model: &JalMtp, batch: &FeatureBatch, parts: usize) -> Result<StepGrads> {
        let device = model_device(model)?;
        let x = Inputs::from_batch(batch, &self.config, &device)?;
        let (l, grads) = super::step::gradients_in_parts(model, &x, parts)?;
        Ok(StepGrads {
            grads,
            loss: l.total as f64,
            reg: Some(l.reg as f64),
            lane: Some(l.lane as f64),
            traj: Some(l.traj as f64),
            wp: Some(l.wp as f64),
        })
    }

    fn predict(&self, model: &JalMtp, batch: &FeatureBatch) -> Result<ValPredictions> {
        let device = model_device(model)?;
        let x = Inputs::from_batch(batch, &self.config, &device)?;
        let out = model.forward(&x);
        let top = self.inference.select(&out, self.k)?;
        Ok(ValPredictions {
            batch_size: batch.batch_size,
            k: self.k,
            horizon: self.config.fut_len,
            trajectories: tensor_values(top.trajectories.into_data(), "trajectories")?,
            probabilities: tensor_values(top.probabilities.into_data(), "probabilities")?,
            future: batch.future.clone(),
            future_mask: batch.future_mask.clone(),
        })
    }
}
