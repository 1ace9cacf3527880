//! JAL-MTP as a training [`Task`]: reading a hand-written run config over a base (the run
//! config itself is `crate::run_config`'s, re-exported here), scenario loading and featurisation as an
//! [`ItemSource`](super::ItemSource) ([`super::DatasetSource`]), batching, loss (eqs. 9-12 +
//! L_wp, [`crate::network::loss()`], docs/SPEC.md#loss) and top-6 prediction.

use std::path::Path;

use burn::tensor::Device;
use jalmtp_data::Scenario;
use jalmtp_data::features::{self, FeatureBatch, FeatureConfig, ScenarioFeatures};

use super::sources::{DatasetSource, Featurizer};
use super::train_loop::{LossParts, StepGrads, Task, model_device};
use super::val::ValPredictions;
use crate::inference::{InferenceConfig, featurize};
use crate::network::config::JalMtpConfig;
use crate::network::{Inputs, JalMtp};
use crate::run_config::ensure_jalmtp;
pub use crate::run_config::{DERIVED_KEYS, JalMtpRunConfig};
use crate::run_folder::{Result, TrainError, read_json, tensor_values};

impl JalMtpRunConfig {
    /// Reads a hand-written run config file (`--config`) over `base`: every section merges
    /// field by field over `base`'s (what the file leaves out keeps `base`'s value). The
    /// protocol is `protocol` (the command's flag), else the file's `protocol`, else
    /// `base`'s, and sets the lengths; a flag and a file that disagree are refused, and so
    /// are keys that follow from another setting ([`crate::run_config::DERIVED_KEYS`]) and
    /// moved model keys.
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
            terms: l.terms.map(values),
        })
    }

    fn gradients(&self, model: &JalMtp, batch: &FeatureBatch, parts: usize) -> Result<StepGrads> {
        let device = model_device(model)?;
        let x = Inputs::from_batch(batch, &self.config, &device)?;
        let (l, grads) = super::step::gradients_in_parts(model, &x, parts)?;
        Ok(StepGrads {
            grads,
            loss: l.total as f64,
            terms: l.terms.map(|v| Some(v as f64)),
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
