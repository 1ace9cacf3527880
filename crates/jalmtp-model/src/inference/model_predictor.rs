//! Prediction with a trained network: [`ModelPredictor`] loads a run folder or checkpoint
//! (weights + the `config.json` beside them, from disk or from bytes) of JAL-MTP or LaneGCN
//! (the config's `model.network` says which) and implements jalmtp-eval's `Predictor`:
//! features (of the network's protocol, `featurize.rs`) -> forward -> top-6 -> back to the map
//! frame (`frame.rs`). Its score temperature's fit is in `temperature.rs`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use burn::module::Module;
use burn::tensor::Device;
use jalmtp_data::features::{self, ActorMapFeatures, ScenarioFeatures};
use jalmtp_data::{Protocol, Scenario};
use jalmtp_eval::{EvalError, Prediction, Predictor};
use rayon::prelude::*;

use super::config::InferenceConfig;
use super::featurize::{featurize, featurize_actor_map};
use super::selection::Selection;
use crate::lanegcn::{LaneGcn, LaneGcnInputs};
use crate::network::{Inputs, JalMtp};
use crate::run_config::{JalMtpRunConfig, LaneGcnRunConfig};
use crate::run_folder::{
    CHECKPOINT_CONFIG, CHECKPOINT_MODEL, Network, Result, RunDir, TrainError, load_model_weights,
    load_model_weights_from_bytes, read_json, tensor_values,
};

/// Scenarios per forward pass in batched prediction.
pub(super) const PREDICT_BATCH: usize = 32;

/// A trained JAL-MTP or LaneGCN ready to forecast.
#[derive(Clone)]
pub struct ModelPredictor {
    name: String,
    pub(super) net: Net,
    weights: PathBuf,
    pub(super) k: usize,
}

/// The network (boxed: the two differ in size by kilobytes) and the run config it was
/// trained with.
#[derive(Clone)]
pub(super) enum Net {
    JalMtp {
        model: Box<JalMtp>,
        config: JalMtpRunConfig,
        /// The feature extraction the network reads (derived from `config` once).
        features: Box<features::FeatureConfig>,
    },
    LaneGcn {
        model: Box<LaneGcn>,
        config: LaneGcnRunConfig,
    },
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

/// The run config at `path` (written by jalmtp: keys it lacks predate them), checked.
pub(super) fn read_config(path: &Path) -> Result<RunConfigOf> {
    parse_config(read_json(path)?, path)
}

/// A checkpoint's run config of either network (`model.network`; absent: JAL-MTP, as every
/// config written before LaneGCN and the pretrained weights' are) from its JSON, read from
/// `path` (named in errors), checked.
fn parse_config(value: serde_json::Value, path: &Path) -> Result<RunConfigOf> {
    let cfg = match Network::of_config(&value, path)? {
        Network::JalMtp => RunConfigOf::JalMtp(JalMtpRunConfig::from_saved_json(value, path)?),
        Network::LaneGcn => RunConfigOf::LaneGcn(LaneGcnRunConfig::from_saved_json(value, path)?),
    };
    let checked = match &cfg {
        RunConfigOf::JalMtp(c) => c.validate(),
        RunConfigOf::LaneGcn(c) => c.check(),
    };
    checked.map_err(|e| TrainError::CheckpointConfig {
        path: path.to_path_buf(),
        source: Box::new(e),
    })?;
    Ok(cfg)
}

/// Where a checkpoint's weights come from: a file, or bytes in memory (named by a path in
/// errors).
enum WeightsFrom<'a> {
    File(&'a Path),
    Bytes(&'a [u8], &'a Path),
}

impl WeightsFrom<'_> {
    /// `model` with these weights (every parameter present, of the model's shape).
    fn load<M: Module>(&self, model: M) -> Result<M> {
        match self {
            WeightsFrom::File(path) => load_model_weights(model, path),
            WeightsFrom::Bytes(bytes, path) => {
                load_model_weights_from_bytes(model, bytes.to_vec(), path)
            }
        }
    }
}

/// A checkpoint's run config, of either network.
pub(super) enum RunConfigOf {
    JalMtp(JalMtpRunConfig),
    LaneGcn(LaneGcnRunConfig),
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
        let net = Self::build(config, device, &config_path, WeightsFrom::File(&weights))?;
        Ok(Self::with_net(net, weights))
    }

    /// A checkpoint held in memory (its `config.json` and `model.safetensors` bytes, e.g.
    /// compiled into the binary), of either network, on `device`, with the checks
    /// [`ModelPredictor::load_on`] makes; `origin` names it in errors and stands for its
    /// folder.
    pub fn from_bytes(
        config_json: &[u8],
        weights: &[u8],
        origin: &Path,
        device: &Device,
    ) -> Result<Self> {
        let config_path = origin.join(CHECKPOINT_CONFIG);
        let value = serde_json::from_slice(config_json).map_err(TrainError::json(&config_path))?;
        let config = parse_config(value, &config_path)?;
        let weights_path = origin.join(CHECKPOINT_MODEL);
        let from = WeightsFrom::Bytes(weights, &weights_path);
        let net = Self::build(config, device, &config_path, from)?;
        Ok(Self::with_net(net, weights_path))
    }

    /// The network of `config` on `device` with the weights of `from`; a config the network
    /// refuses fails as the checkpoint config at `config_path`.
    fn build(
        config: RunConfigOf,
        device: &Device,
        config_path: &Path,
        from: WeightsFrom<'_>,
    ) -> Result<Net> {
        let bad_config = |e: crate::error::ModelError| TrainError::CheckpointConfig {
            path: config_path.to_path_buf(),
            source: Box::new(TrainError::Model(e)),
        };
        Ok(match config {
            RunConfigOf::JalMtp(config) => Net::JalMtp {
                model: Box::new(
                    from.load(JalMtp::new(&config.model, device).map_err(bad_config)?)?,
                ),
                features: Box::new(config.feature_config()),
                config,
            },
            RunConfigOf::LaneGcn(config) => Net::LaneGcn {
                model: Box::new(
                    from.load(LaneGcn::new(&config.model, device).map_err(bad_config)?)?,
                ),
                config,
            },
        })
    }

    fn with_net(net: Net, weights: PathBuf) -> Self {
        let mut p = ModelPredictor {
            name: weights.display().to_string(),
            net,
            weights,
            k: 0,
        };
        p.k = 6.min(p.max_k());
        p
    }

    /// Wraps an already built JAL-MTP (`weights`: where it came from, for messages).
    pub fn from_parts(model: JalMtp, config: JalMtpRunConfig, weights: PathBuf) -> Self {
        let model = Box::new(model);
        let features = Box::new(config.feature_config());
        Self::with_net(
            Net::JalMtp {
                model,
                config,
                features,
            },
            weights,
        )
    }

    /// Wraps an already built LaneGCN (`weights`: where it came from, for messages).
    pub fn from_lanegcn(model: LaneGcn, config: LaneGcnRunConfig, weights: PathBuf) -> Self {
        let model = Box::new(model);
        Self::with_net(Net::LaneGcn { model, config }, weights)
    }

    /// The network.
    pub fn network(&self) -> Network {
        match &self.net {
            Net::JalMtp { .. } => Network::JalMtp,
            Net::LaneGcn { .. } => Network::LaneGcn,
        }
    }

    /// Most forecasts per scenario: JAL-MTP's `N x K` candidates, LaneGCN's `K` modes.
    pub fn max_k(&self) -> usize {
        match &self.net {
            Net::JalMtp { config, .. } => config.model.max_lanes * config.model.modes,
            Net::LaneGcn { config, .. } => config.model.modes,
        }
    }

    /// Keeps `k` forecasts per scenario (default 6, or [`Self::max_k`] when smaller). Errors
    /// unless `1 <= k <= max_k`.
    pub fn with_k(mut self, k: usize) -> Result<Self> {
        let most = self.max_k();
        if k == 0 || k > most {
            let what = match self.network() {
                Network::JalMtp => "N x K candidates",
                Network::LaneGcn => "K modes",
            };
            return Err(TrainError::InvalidOption {
                option: "k",
                message: format!("must be in 1..={most} ({what} of this model), got {k}"),
            });
        }
        self.k = k;
        Ok(self)
    }

    /// Chooses JAL-MTP's final forecasts with `rule` instead of the config's. LaneGCN's K
    /// forecasts are its K modes, ranked by score: `top-k` is what it does (accepted), any other
    /// rule is an error.
    pub fn with_selection(mut self, rule: Selection) -> Result<Self> {
        rule.validate()
            .map_err(|message| TrainError::InvalidOption {
                option: "selection",
                message,
            })?;
        match &mut self.net {
            Net::JalMtp { config, .. } => config.inference.selection = rule,
            Net::LaneGcn { .. } if rule == Selection::TopK => {}
            Net::LaneGcn { .. } => {
                return Err(TrainError::InvalidOption {
                    option: "selection",
                    message: format!(
                        "LaneGCN ranks its K modes by score (top-k); {rule:?} is a JAL-MTP rule"
                    ),
                });
            }
        }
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
        match &mut self.net {
            Net::JalMtp { config, .. } => config.inference.score_temperature = temperature,
            Net::LaneGcn { model, config } => {
                config.model.score_temperature = temperature;
                **model = (**model).clone().with_temperature(temperature);
            }
        }
        Ok(self)
    }

    /// The JAL-MTP network, when this is one.
    pub fn jalmtp_model(&self) -> Option<&JalMtp> {
        match &self.net {
            Net::JalMtp { model, .. } => Some(model),
            Net::LaneGcn { .. } => None,
        }
    }

    /// The run config, when this is a JAL-MTP.
    pub fn jalmtp_config(&self) -> Option<&JalMtpRunConfig> {
        match &self.net {
            Net::JalMtp { config, .. } => Some(config),
            Net::LaneGcn { .. } => None,
        }
    }

    /// The run config, when this is a LaneGCN.
    pub fn lanegcn_config(&self) -> Option<&LaneGcnRunConfig> {
        match &self.net {
            Net::LaneGcn { config, .. } => Some(config),
            Net::JalMtp { .. } => None,
        }
    }

    /// Observed steps the model reads.
    pub fn obs_len(&self) -> usize {
        match &self.net {
            Net::JalMtp { config, .. } => config.model.obs_len,
            Net::LaneGcn { config, .. } => config.model.obs_len,
        }
    }

    /// Steps it forecasts.
    pub fn fut_len(&self) -> usize {
        match &self.net {
            Net::JalMtp { config, .. } => config.model.fut_len,
            Net::LaneGcn { config, .. } => config.model.fut_len,
        }
    }

    /// The benchmark protocol the network was trained at (`None`: lengths of no protocol).
    pub fn protocol(&self) -> Option<Protocol> {
        match &self.net {
            Net::JalMtp { config, .. } => config.protocol,
            Net::LaneGcn { config, .. } => config.protocol,
        }
    }

    /// Errors unless `scenario` is of this network's protocol, naming both (a network of no
    /// protocol passes: its lengths are checked where the features are read).
    pub fn check_protocol(&self, scenario: &Scenario) -> Result<()> {
        match self.protocol() {
            Some(p) => Ok(p.check_scenario(scenario)?),
            None => Ok(()),
        }
    }

    /// The lane-proposal feature extraction a JAL-MTP reads
    /// ([`JalMtpRunConfig::feature_config`]); `None` for a LaneGCN.
    pub fn feature_config(&self) -> Option<&features::FeatureConfig> {
        match &self.net {
            Net::JalMtp { features, .. } => Some(features),
            Net::LaneGcn { .. } => None,
        }
    }

    /// The JAL-MTP features of `scenario`; a scenario of the other protocol is refused,
    /// naming both, and a LaneGCN ([`Self::featurize_actor_map`]) is
    /// [`TrainError::WrongNetwork`].
    pub fn featurize(&self, scenario: &Scenario) -> Result<ScenarioFeatures> {
        let (_, _, features) = self.jalmtp("lane-proposal features")?;
        self.check_protocol(scenario)?;
        Ok(featurize(scenario, features)?)
    }

    /// The LaneGCN inputs of `scenario`; a scenario of the other protocol is refused, naming
    /// both, and a JAL-MTP ([`Self::featurize`]) is [`TrainError::WrongNetwork`].
    pub fn featurize_actor_map(&self, scenario: &Scenario) -> Result<ActorMapFeatures> {
        let (_, config) = self.lanegcn("actor and lane-node inputs")?;
        self.check_protocol(scenario)?;
        Ok(featurize_actor_map(scenario, &config.feature_config())?)
    }

    /// The run config as JSON (either network), e.g. for Python's `Forecaster.config`.
    pub fn config_json(&self) -> serde_json::Value {
        let v = match &self.net {
            Net::JalMtp { config, .. } => serde_json::to_value(config),
            Net::LaneGcn { config, .. } => serde_json::to_value(config),
        };
        v.unwrap_or(serde_json::Value::Null)
    }

    /// Forecasts kept per scenario.
    pub fn k(&self) -> usize {
        self.k
    }

    /// The weights file.
    pub fn weights(&self) -> &Path {
        &self.weights
    }

    /// The JAL-MTP network, run config and feature extraction, or the
    /// [`TrainError::WrongNetwork`] for `what`.
    pub(super) fn jalmtp(
        &self,
        what: &'static str,
    ) -> Result<(&JalMtp, &JalMtpRunConfig, &features::FeatureConfig)> {
        match &self.net {
            Net::JalMtp {
                model,
                config,
                features,
            } => Ok((model, config, features)),
            Net::LaneGcn { .. } => Err(TrainError::WrongNetwork {
                what,
                needed: Network::JalMtp.name(),
                found: Network::LaneGcn.name(),
            }),
        }
    }

    /// The LaneGCN network and run config, or the [`TrainError::WrongNetwork`] for `what`.
    fn lanegcn(&self, what: &'static str) -> Result<(&LaneGcn, &LaneGcnRunConfig)> {
        match &self.net {
            Net::LaneGcn { model, config } => Ok((model, config)),
            Net::JalMtp { .. } => Err(TrainError::WrongNetwork {
                what,
                needed: Network::LaneGcn.name(),
                found: Network::JalMtp.name(),
            }),
        }
    }

    /// One forward pass of `model` on `chunk` and the `k` forecasts `inference` keeps: the
    /// stacked batch, the trajectories `[B, k, T_f, 2]` (agent frame) and the probabilities
    /// `[B, k]`.
    pub(super) fn forward_top_k(
        model: &JalMtp,
        config: &JalMtpRunConfig,
        inference: &InferenceConfig,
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
        let top = inference.select(&o, k)?;
        let tr = tensor_values(top.trajectories.into_data(), "trajectories")?;
        let pr = tensor_values(top.probabilities.into_data(), "probabilities")?;
        Ok((batch, tr, pr))
    }

    /// LaneGCN's forward pass on `chunk` and its focal agents' top `k`: the focal futures
    /// `[B, T_f, 2]` and validity `[B, T_f]`, the trajectories `[B, k, T_f, 2]` (agent
    /// frame) and the probabilities `[B, k]`.
    pub(super) fn lanegcn_top_k(
        model: &LaneGcn,
        config: &LaneGcnRunConfig,
        k: usize,
        chunk: &[ActorMapFeatures],
    ) -> Result<LaneGcnForecasts> {
        let device = model
            .devices()
            .into_iter()
            .next()
            .unwrap_or_else(Device::flex);
        let batch = features::stack_actor_maps(chunk, &config.feature_config())?;
        let x = LaneGcnInputs::from_batch(&batch, &config.model, &device)?;
        let out = model.forward(&x);
        let top = model.focal_top_k(&out, &x, k)?;
        let (future, future_mask) = batch.focal_future(config.model.fut_len);
        Ok(LaneGcnForecasts {
            future,
            future_mask,
            trajectories: top.trajectories,
            probabilities: top.probabilities,
        })
    }

    /// Forecasts for already extracted JAL-MTP features, one forward pass per
    /// `PREDICT_BATCH` (32) scenarios; trajectories in the map frame. A LaneGCN reads other
    /// features ([`Self::predict_actor_maps`]): [`TrainError::WrongNetwork`].
    pub fn predict_features(&self, feats: &[ScenarioFeatures]) -> Result<Vec<Prediction>> {
        let (model, config, features) = self.jalmtp("predicting from lane-proposal features")?;
        let mut out = Vec::with_capacity(feats.len());
        for chunk in feats.chunks(PREDICT_BATCH) {
            let (_, tr, pr) =
                Self::forward_top_k(model, config, &config.inference, features, self.k, chunk)?;
            for (b, f) in chunk.iter().enumerate() {
                let ids = (f.scenario_id.as_str(), f.track_id.as_str());
                out.push(self.prediction(ids, &f.frame, &tr, &pr, b));
            }
        }
        Ok(out)
    }

    /// Forecasts for already extracted LaneGCN inputs, one forward pass per
    /// `PREDICT_BATCH` (32) scenarios; trajectories in the map frame. A JAL-MTP:
    /// [`TrainError::WrongNetwork`].
    pub fn predict_actor_maps(&self, feats: &[ActorMapFeatures]) -> Result<Vec<Prediction>> {
        let (model, config) = self.lanegcn("predicting from actor and lane-node inputs")?;
        let mut out = Vec::with_capacity(feats.len());
        for chunk in feats.chunks(PREDICT_BATCH) {
            let f = Self::lanegcn_top_k(model, config, self.k, chunk)?;
            for (b, item) in chunk.iter().enumerate() {
                let ids = (item.scenario_id.as_str(), item.track_id.as_str());
                out.push(self.prediction(ids, &item.frame, &f.trajectories, &f.probabilities, b));
            }
        }
        Ok(out)
    }

    /// Forecasts many scenarios: features in parallel, batched forward passes. A scenario
    /// whose features fail gets its own error; the others are still predicted.
    pub fn predict_many(&self, scenarios: &[Scenario]) -> Vec<jalmtp_eval::Result<Prediction>> {
        match &self.net {
            Net::JalMtp { .. } => self.predict_featurised(
                scenarios,
                |s| self.featurize(s),
                |ok| self.predict_features(ok),
            ),
            Net::LaneGcn { .. } => self.predict_featurised(
                scenarios,
                |s| self.featurize_actor_map(s),
                |ok| self.predict_actor_maps(ok),
            ),
        }
    }

    fn predict_featurised<F: Clone + Send + Sync>(
        &self,
        scenarios: &[Scenario],
        featurise: impl Fn(&Scenario) -> Result<F> + Sync + Send,
        predict: impl Fn(&[F]) -> Result<Vec<Prediction>>,
    ) -> Vec<jalmtp_eval::Result<Prediction>> {
        let feats: Vec<Result<F>> = scenarios.par_iter().map(featurise).collect();
        let ok: Vec<F> = feats
            .iter()
            .filter_map(|f| f.as_ref().ok().cloned())
            .collect();
        let mut preds = match predict(&ok) {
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

/// LaneGCN's focal forecasts of one batch, plain values.
pub(super) struct LaneGcnForecasts {
    pub(super) future: Vec<f32>,
    pub(super) future_mask: Vec<f32>,
    pub(super) trajectories: Vec<f32>,
    pub(super) probabilities: Vec<f32>,
}

impl Predictor for ModelPredictor {
    fn name(&self) -> &str {
        &self.name
    }

    fn predict(&self, scenario: &Scenario) -> jalmtp_eval::Result<Prediction> {
        let mut p = self.predict_many(std::slice::from_ref(scenario));
        p.pop().unwrap_or_else(|| {
            Err(self.error(&scenario.id, Arc::new(TrainError::PredictionMissing)))
        })
    }
}
