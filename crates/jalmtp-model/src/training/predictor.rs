//! Prediction with a trained JAL-MTP: [`ModelPredictor`] loads a run folder or checkpoint
//! (weights + the `config.json` beside them) and implements jalmtp-eval's `Predictor`:
//! features -> forward -> top-6 -> back to the map frame.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use burn::module::Module;
use burn::tensor::Device;
use jalmtp_data::Scenario;
use jalmtp_data::features::{self, ScenarioFeatures};
use jalmtp_eval::{EvalError, Prediction, Predictor};
use rayon::prelude::*;

use super::checkpoint::{
    CHECKPOINT_CONFIG, CHECKPOINT_MODEL, load_model_weights, load_model_weights_from_bytes,
};
use super::error::{Result, TrainError};
use super::jalmtp::{JalMtpRunConfig, featurize, tensor_values};
use super::run::RunDir;
use crate::predictor::{Inputs, JalMtp};

/// Scenarios per forward pass in batched prediction.
const PREDICT_BATCH: usize = 32;

/// A trained JAL-MTP ready to forecast.
pub struct ModelPredictor {
    name: String,
    model: JalMtp,
    config: JalMtpRunConfig,
    /// The feature extraction the network reads (derived from `config` once).
    features: features::FeatureConfig,
    weights: PathBuf,
    k: usize,
}

/// Where the weights and the config of `path` are. There is one checkpoint layout, the one
/// training writes: a folder holding `model.safetensors` and the run's `config.json`. `path`
/// may name that folder, the weights file in it, or a run folder (its `best/`, else `last/`).
fn resolve(path: &Path) -> Result<(PathBuf, PathBuf)> {
    if path.is_file() {
        let dir = path.parent().unwrap_or(Path::new("."));
        return Ok((path.to_path_buf(), config_beside(dir, path)?));
    }
    if path.is_dir() {
        let weights = path.join(CHECKPOINT_MODEL);
        if weights.is_file() {
            let config = config_beside(path, &weights)?;
            return Ok((weights, config));
        }
        let run = RunDir::new(path);
        if let Some(ck) = run.best().resolve().or_else(|| run.last().resolve()) {
            return resolve(&ck.dir);
        }
        return Err(TrainError::Missing {
            path: weights,
            hint: "not a checkpoint (no model.safetensors) nor a run folder (no best/ or last/)"
                .into(),
        });
    }
    Err(TrainError::Missing {
        path: path.to_path_buf(),
        hint: "expected a run folder, a checkpoint folder or a .safetensors file".into(),
    })
}

/// The run config in the checkpoint folder `dir` of `weights`.
fn config_beside(dir: &Path, weights: &Path) -> Result<PathBuf> {
    let config = dir.join(CHECKPOINT_CONFIG);
    if config.is_file() {
        return Ok(config);
    }
    Err(TrainError::Missing {
        path: config,
        hint: format!(
            "the run config that made {} must lie beside it (config.json)",
            weights.display()
        ),
    })
}

fn read_config(path: &Path) -> Result<JalMtpRunConfig> {
    // A checkpoint's config is written by jalmtp: keys it lacks predate them.
    let value = super::jalmtp::read_json(path)?;
    let cfg = JalMtpRunConfig::from_saved_json(value, path)?;
    validate_checkpoint_config(&cfg, path)?;
    Ok(cfg)
}

/// `cfg`'s own checks, failing as the checkpoint config at `path`.
fn validate_checkpoint_config(cfg: &JalMtpRunConfig, path: &Path) -> Result<()> {
    cfg.validate().map_err(|e| TrainError::CheckpointConfig {
        path: path.to_path_buf(),
        source: Box::new(e),
    })
}

impl ModelPredictor {
    /// Loads a run folder (its `best/` checkpoint, else `last/`), a checkpoint folder, or a
    /// `.safetensors` file, with the config beside it, on the flex CPU device.
    pub fn load(path: &Path) -> Result<Self> {
        Self::load_on(path, &Device::flex())
    }

    /// As [`ModelPredictor::load`], on `device`.
    pub fn load_on(path: &Path, device: &Device) -> Result<Self> {
        let (weights, config_path) = resolve(path)?;
        let config = read_config(&config_path)?;
        let model =
            JalMtp::new(&config.model, device).map_err(|e| TrainError::CheckpointConfig {
                path: config_path.clone(),
                source: Box::new(TrainError::Model(e)),
            })?;
        let model = load_model_weights(model, &weights)?;
        Ok(Self::from_parts(model, config, weights))
    }

    /// A checkpoint held in memory (its `config.json` and `model.safetensors` bytes, e.g.
    /// compiled into the binary), on `device`, with the checks [`ModelPredictor::load_on`]
    /// makes; `origin` names it in errors and stands for its folder.
    pub fn from_bytes(
        config_json: &[u8],
        weights: &[u8],
        origin: &Path,
        device: &Device,
    ) -> Result<Self> {
        let config_path = origin.join(CHECKPOINT_CONFIG);
        let value = serde_json::from_slice(config_json).map_err(|source| TrainError::Json {
            path: config_path.clone(),
            source,
        })?;
        let config = JalMtpRunConfig::from_saved_json(value, &config_path)?;
        validate_checkpoint_config(&config, &config_path)?;
        let model =
            JalMtp::new(&config.model, device).map_err(|e| TrainError::CheckpointConfig {
                path: config_path.clone(),
                source: Box::new(TrainError::Model(e)),
            })?;
        let weights_path = origin.join(CHECKPOINT_MODEL);
        let model = load_model_weights_from_bytes(model, weights.to_vec(), &weights_path)?;
        Ok(Self::from_parts(model, config, weights_path))
    }

    /// Wraps an already built model (`weights`: where it came from, for messages).
    pub fn from_parts(model: JalMtp, config: JalMtpRunConfig, weights: PathBuf) -> Self {
        let k = 6.min(config.model.max_lanes * config.model.modes);
        ModelPredictor {
            name: weights.display().to_string(),
            model,
            features: config.feature_config(),
            config,
            weights,
            k,
        }
    }

    /// Keeps `k` forecasts per scenario (default 6, or `N x K` when smaller). Errors unless
    /// `1 <= k <= N x K`.
    pub fn with_k(mut self, k: usize) -> Result<Self> {
        let most = self.config.model.max_lanes * self.config.model.modes;
        if k == 0 || k > most {
            return Err(TrainError::InvalidOption {
                option: "k",
                message: format!("must be in 1..={most} (N x K candidates of this model), got {k}"),
            });
        }
        self.k = k;
        Ok(self)
    }

    /// Chooses the final forecasts with `rule` instead of the config's.
    pub fn with_selection(mut self, rule: crate::selection::Selection) -> Result<Self> {
        rule.validate()
            .map_err(|message| TrainError::InvalidOption {
                option: "selection",
                message,
            })?;
        self.config.model.selection = rule;
        self.model = self
            .model
            .with_selection(rule, self.config.model.score_temperature);
        Ok(self)
    }

    /// Uses `temperature` for the final probabilities instead of the config's.
    pub fn with_temperature(mut self, temperature: f32) -> Result<Self> {
        if !(temperature.is_finite() && temperature > 0.0) {
            return Err(TrainError::InvalidOption {
                option: "temperature",
                message: format!("must be finite and > 0, got {temperature}"),
            });
        }
        self.config.model.score_temperature = temperature;
        self.model = self
            .model
            .with_selection(self.config.model.selection, temperature);
        Ok(self)
    }

    /// Forecasts kept per scenario.
    pub fn k(&self) -> usize {
        self.k
    }

    /// The network.
    pub fn model(&self) -> &JalMtp {
        &self.model
    }

    /// The run config the model was trained with.
    pub fn config(&self) -> &JalMtpRunConfig {
        &self.config
    }

    /// The weights file.
    pub fn weights(&self) -> &Path {
        &self.weights
    }

    /// The feature extraction the network reads ([`JalMtpRunConfig::feature_config`]).
    pub fn feature_config(&self) -> &features::FeatureConfig {
        &self.features
    }

    /// The features of `scenario` for this network; a scenario of the other protocol is
    /// refused, naming both.
    pub fn featurize(&self, scenario: &Scenario) -> Result<ScenarioFeatures> {
        self.config.check_protocol(scenario)?;
        Ok(featurize(scenario, &self.features)?)
    }

    /// One forward pass of `model` on `chunk` and its top `k`: the stacked batch, the
    /// trajectories `[B, k, T_f, 2]` (agent frame) and the probabilities `[B, k]`.
    fn forward_top_k(
        model: &JalMtp,
        config: &JalMtpRunConfig,
        features: &features::FeatureConfig,
        k: usize,
        chunk: &[ScenarioFeatures],
    ) -> Result<(features::FeatureBatch, Vec<f32>, Vec<f32>)> {
        let device = model
            .devices()
            .into_iter()
            .next()
            .unwrap_or_else(Device::flex);
        let batch = features::stack(chunk, features)?;
        let x = Inputs::from_batch(&batch, &config.model, &device)?;
        let o = model.forward(&x);
        let top = model.top_k(&o, k)?;
        let tr = tensor_values(top.trajectories.into_data(), "trajectories")?;
        let pr = tensor_values(top.probabilities.into_data(), "probabilities")?;
        Ok((batch, tr, pr))
    }

    /// Forecasts for already extracted features, one forward pass per [`PREDICT_BATCH`]
    /// scenarios; trajectories in the map frame.
    pub fn predict_features(&self, feats: &[ScenarioFeatures]) -> Result<Vec<Prediction>> {
        let mut out = Vec::with_capacity(feats.len());
        for chunk in feats.chunks(PREDICT_BATCH) {
            let (_, tr, pr) =
                Self::forward_top_k(&self.model, &self.config, &self.features, self.k, chunk)?;
            let (k, t) = (self.k, self.config.model.fut_len);
            for (b, f) in chunk.iter().enumerate() {
                let trajectories = (0..k)
                    .map(|m| {
                        (0..t)
                            .map(|s| {
                                let i = ((b * k + m) * t + s) * 2;
                                f.frame.to_global([f64::from(tr[i]), f64::from(tr[i + 1])])
                            })
                            .collect()
                    })
                    .collect();
                let probs: Vec<f64> = pr[b * k..(b + 1) * k]
                    .iter()
                    .map(|&p| f64::from(p))
                    .collect();
                // top_k renormalises in f32; renormalise in f64 so the sum is 1 to 1e-12.
                let sum: f64 = probs.iter().sum();
                let probabilities = probs.iter().map(|p| p / sum.max(1e-12)).collect();
                out.push(Prediction {
                    scenario_id: f.scenario_id.clone(),
                    track_id: f.track_id.clone(),
                    trajectories,
                    probabilities,
                });
            }
        }
        Ok(out)
    }

    /// The score temperature that makes this model's final probabilities best calibrated on
    /// `feats` (validation scenarios with ground truth at the last step; the others are
    /// skipped): the minimiser of the mean negative log-likelihood of the kept forecast
    /// closest to the ground truth at the last step ([`crate::selection::fit_temperature`]),
    /// with the model's selection rule. 1 when no scenario has ground truth.
    pub fn fit_temperature(&self, feats: &[ScenarioFeatures]) -> Result<f32> {
        let samples = self.temperature_samples(feats)?;
        Ok(crate::selection::fit_temperature(&samples))
    }

    /// What [`Self::fit_temperature`] fits, per scenario of `feats` with ground truth at the
    /// last step: the kept forecasts' raw scores (temperature 1) and which of them ends
    /// closest to the ground truth. A few numbers a scenario, so a large validation set can be
    /// featurised and reduced chunk by chunk, the samples collected, and fitted once.
    pub fn temperature_samples(
        &self,
        feats: &[ScenarioFeatures],
    ) -> Result<Vec<(Vec<f32>, usize)>> {
        let (k, t) = (self.k, self.config.model.fut_len);
        let model = self
            .model
            .clone()
            .with_selection(self.config.model.selection, 1.0);
        let mut samples = Vec::new();
        for chunk in feats.chunks(PREDICT_BATCH) {
            let (batch, tr, pr) =
                Self::forward_top_k(&model, &self.config, &self.features, k, chunk)?;
            for b in 0..batch.batch_size {
                if batch.future_mask[b * t + t - 1] <= 0.0 {
                    continue;
                }
                let g = &batch.future[(b * t + t - 1) * 2..(b * t + t) * 2];
                let fde = |m: usize| {
                    let i = ((b * k + m) * t + t - 1) * 2;
                    (tr[i] - g[0]).hypot(tr[i + 1] - g[1])
                };
                let best = (0..k)
                    .min_by(|&x, &y| fde(x).total_cmp(&fde(y)))
                    .unwrap_or(0);
                samples.push((pr[b * k..(b + 1) * k].to_vec(), best));
            }
        }
        Ok(samples)
    }

    /// Forecasts many scenarios: features in parallel, batched forward passes. A scenario
    /// whose features fail gets its own error; the others are still predicted.
    pub fn predict_many(&self, scenarios: &[Scenario]) -> Vec<jalmtp_eval::Result<Prediction>> {
        let feats: Vec<Result<ScenarioFeatures>> =
            scenarios.par_iter().map(|s| self.featurize(s)).collect();
        let ok: Vec<ScenarioFeatures> = feats
            .iter()
            .filter_map(|f| f.as_ref().ok().cloned())
            .collect();
        let mut preds = match self.predict_features(&ok) {
            Ok(p) => p.into_iter().map(Ok).collect::<Vec<_>>(),
            Err(e) => {
                let e = Arc::new(e);
                ok.iter().map(|_| Err(Arc::clone(&e))).collect()
            }
        }
        .into_iter();
        feats
            .into_iter()
            .zip(scenarios)
            .map(|(f, s)| match f {
                Err(TrainError::Features(e)) => Err(EvalError::from(e)),
                Err(e) => Err(self.error(&s.id, Arc::new(e))),
                Ok(_) => match preds.next() {
                    Some(Ok(p)) => Ok(p),
                    Some(Err(e)) => Err(self.error(&s.id, e)),
                    None => Err(self.error(&s.id, Arc::new(TrainError::PredictionMissing))),
                },
            })
            .collect()
    }

    /// `source` as the evaluator's error for one scenario, the typed chain kept.
    fn error(&self, scenario_id: &str, source: Arc<TrainError>) -> EvalError {
        EvalError::Predictor {
            predictor: self.name.clone(),
            source: Box::new(TrainError::ScenarioPrediction {
                scenario: scenario_id.to_string(),
                source,
            }),
        }
    }
}

/// Stores `temperature` as the score temperature in the config of the checkpoint folder
/// `checkpoint` (its `config.json`, rewritten atomically; the run's own `config.json`, which
/// `--resume` compares against, is left alone).
pub fn store_temperature(checkpoint: &Path, temperature: f32) -> Result<()> {
    let path = checkpoint.join(CHECKPOINT_CONFIG);
    let mut cfg = read_config(&path)?;
    cfg.model.score_temperature = temperature;
    validate_checkpoint_config(&cfg, &path)?;
    let json = serde_json::to_string_pretty(&cfg).map_err(|source| TrainError::Json {
        path: path.clone(),
        source,
    })?;
    super::checkpoint::rewrite_checkpoint_file(checkpoint, CHECKPOINT_CONFIG, json.as_bytes())
}

impl Predictor for ModelPredictor {
    fn name(&self) -> &str {
        &self.name
    }

    fn predict(&self, scenario: &Scenario) -> jalmtp_eval::Result<Prediction> {
        let f = match self.featurize(scenario) {
            Ok(f) => f,
            Err(TrainError::Features(e)) => return Err(e.into()),
            Err(e) => return Err(self.error(&scenario.id, Arc::new(e))),
        };
        let mut p = self
            .predict_features(std::slice::from_ref(&f))
            .map_err(|e| self.error(&scenario.id, Arc::new(e)))?;
        p.pop()
            .ok_or_else(|| self.error(&scenario.id, Arc::new(TrainError::PredictionMissing)))
    }
}
