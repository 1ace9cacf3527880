//! [`Forecaster`]: the one way to forecast from Rust. A trained run folder or a baseline in,
//! scenarios in, [`Forecast`]s (map frame) out; no trait to import, no features to build.

use std::path::{Path, PathBuf};

use jalmtp_data::{DataError, Dataset, Scenario};
use jalmtp_eval::baselines::{Baseline, ConstantVelocity, LaneCv};
use jalmtp_eval::{Prediction, Predictor};
use jalmtp_model::DeviceSpec;
use jalmtp_model::inference::ModelPredictor;
use jalmtp_model::training::TrainError;
use rayon::prelude::*;

use crate::pipeline::{self, BaselineOptions, BaselinePredictor, PipelineError};

/// Errors of [`Forecaster`]; each names what it is about and keeps its cause as `source`.
#[derive(Debug, thiserror::Error)]
pub enum ForecastError {
    /// The run folder, checkpoint or weights file could not be loaded.
    #[error("{path}: loading the model")]
    Load {
        /// What was given to [`Forecaster::load`].
        path: PathBuf,
        /// Why (missing file, manifest mismatch, weights that do not fit the config, ...).
        #[source]
        source: TrainError,
    },
    /// An option is out of range.
    #[error("{option}: {message}")]
    Option {
        /// `k` or `threads`.
        option: &'static str,
        /// The allowed range and the value given.
        message: String,
    },
    /// A batch came back without the forecast of one of its scenarios (a bug).
    #[error("scenario {scenario}: no forecast came back")]
    Missing {
        /// The scenario's id.
        scenario: String,
    },
    /// A setting the learned model refuses (`k` beyond its N x K candidates, ...).
    #[error("{setting}: refused by the model")]
    Setting {
        /// The setting (`k`).
        setting: &'static str,
        /// Why.
        #[source]
        source: TrainError,
    },
    /// The thread pool of [`Forecaster::with_threads`] could not be built.
    #[error("building the forecaster's thread pool")]
    Threads(#[source] rayon::ThreadPoolBuildError),
    /// The model could not forecast a batch (features that do not stack, a forward error).
    #[error("forecasting with {model}")]
    Model {
        /// The model's name (its weights path).
        model: String,
        /// The cause.
        #[source]
        source: TrainError,
    },
    /// A scenario's features could not be built (no focal track at the last observed step,
    /// too few steps, ...).
    #[error("scenario {scenario}: building the model's input")]
    Features {
        /// The scenario id.
        scenario: String,
        /// The cause.
        #[source]
        source: DataError,
    },
    /// A baseline could not be built (an unreadable training scenario of the nearest
    /// neighbour, a training set it cannot index) or could not forecast a scenario.
    #[error(transparent)]
    Baseline(#[from] PipelineError),
}

/// Result alias of this module.
pub type Result<T, E = ForecastError> = std::result::Result<T, E>;

/// One scenario's forecast for its focal agent: the [`Prediction`] the writers and metrics
/// take, and the lanes the network was given.
#[derive(Debug, Clone, PartialEq)]
pub struct Forecast {
    /// The K trajectories (`[K, T, 2]`, 10 Hz after the last observed step, map frame,
    /// metres, most probable first for the learned model) and their probabilities (sum 1),
    /// with the scenario and focal track ids.
    pub prediction: Prediction,
    /// The lane proposals JAL-MTP was given (`[N][H]` points, map frame); empty for LaneGCN
    /// (it reads the whole local map) and the baselines.
    pub proposals: Vec<Vec<[f64; 2]>>,
}

impl Forecast {
    fn without_proposals(prediction: Prediction) -> Self {
        Forecast {
            prediction,
            proposals: Vec::new(),
        }
    }
}

/// What does the forecasting.
enum Engine {
    /// A trained JAL-MTP or LaneGCN.
    Model(Box<ModelPredictor>),
    /// cv, lane-cv or nn, as the pipeline builds them by name.
    Baseline(BaselinePredictor),
}

/// Forecasts the focal agent of scenarios with a trained JAL-MTP or LaneGCN, or a baseline.
///
/// ```no_run
/// let forecaster = jalmtp::Forecaster::load("demo-out/run")?.with_k(3)?;
/// let ds = jalmtp::data::Dataset::open(std::path::Path::new("../shared/data/av2-real-dev"))?;
/// let forecast = forecaster.predict(&ds.load(0)?)?;
/// assert!(forecast.prediction.trajectories.len() <= 3);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Forecaster {
    engine: Engine,
    pool: Option<rayon::ThreadPool>,
}

impl Forecaster {
    /// Loads a trained JAL-MTP or LaneGCN: a run folder of `jalmtp train` (its best
    /// checkpoint, else the last), a checkpoint folder, or a `model.safetensors` with the
    /// `config.json` beside it. K is 6, or fewer when the network has fewer candidates (JAL-MTP's
    /// N x K, LaneGCN's modes).
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        Self::load_on(path, DeviceSpec::Cpu)
    }

    /// As [`Forecaster::load`], with the network on `device` (`"wgpu".parse()?`, ...; a GPU
    /// backend needs its cargo feature). A checkpoint loads on any device, whichever it was
    /// trained on; a device this build or machine lacks is a [`ForecastError::Load`] naming it.
    pub fn load_on(path: impl AsRef<Path>, device: DeviceSpec) -> Result<Self> {
        let path = path.as_ref();
        let load = || -> std::result::Result<ModelPredictor, TrainError> {
            ModelPredictor::load_on(path, &device.device()?)
        };
        let model = load().map_err(|source| ForecastError::Load {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(Self::new(Engine::Model(Box::new(model))))
    }

    /// The pretrained weights compiled into the library, on the CPU: `"pretrained"` (or
    /// `"pretrained:av1"`, Argoverse 1's protocol; see [`crate::pretrained`] and
    /// docs/MODEL_CARD.md). No file is read; the weights are checked against their hash.
    pub fn pretrained(name: &str) -> Result<Self> {
        Self::pretrained_on(name, DeviceSpec::Cpu)
    }

    /// As [`Forecaster::pretrained`], with the network on `device`.
    pub fn pretrained_on(name: &str, device: DeviceSpec) -> Result<Self> {
        let model = jalmtp_model::pretrained::find(name)
            .and_then(|p| p.load_on(device))
            .map_err(|source| ForecastError::Load {
                path: PathBuf::from(name),
                source,
            })?;
        Ok(Self::new(Engine::Model(Box::new(model))))
    }

    /// The constant-velocity baseline (one trajectory, the scenario's future length).
    pub fn constant_velocity() -> Self {
        Self::new(Engine::Baseline(BaselinePredictor::Cv(
            ConstantVelocity::default(),
        )))
    }

    /// The lane-following constant-velocity baseline (K = 6 by default).
    pub fn lane_cv() -> Self {
        Self::new(Engine::Baseline(BaselinePredictor::LaneCv(
            LaneCv::default(),
        )))
    }

    /// The nearest-neighbour baseline over every scenario of `train` (K = 6 by default);
    /// scenarios too short to index are skipped, an unreadable one is an error.
    pub fn nearest_neighbor(train: &Dataset) -> Result<Self> {
        let opts = BaselineOptions::default();
        let nn = BaselinePredictor::build(Baseline::Nn, &opts, Some(train), &|| {})?;
        Ok(Self::new(Engine::Baseline(nn)))
    }

    fn new(engine: Engine) -> Self {
        Forecaster { engine, pool: None }
    }

    /// Keeps `k` forecasts per scenario. The learned model takes `1..=N x K` (its lane x mode
    /// candidates), lane-cv and nn `1..=`[`pipeline::MAX_BASELINE_K`]; constant velocity has
    /// only `k = 1`.
    pub fn with_k(mut self, k: usize) -> Result<Self> {
        if k == 0 {
            return Err(ForecastError::Option {
                option: "k",
                message: "must be at least 1".into(),
            });
        }
        self.engine = match self.engine {
            Engine::Model(m) => Engine::Model(Box::new(m.with_k(k).map_err(|source| {
                ForecastError::Setting {
                    setting: "k",
                    source,
                }
            })?)),
            Engine::Baseline(b) => Engine::Baseline(b.with_k(k).map_err(|e| match e {
                PipelineError::BaselineK { reason, .. } => ForecastError::Option {
                    option: "k",
                    message: format!("{k}: {reason}"),
                },
                other => ForecastError::Baseline(other),
            })?),
        };
        Ok(self)
    }

    /// Runs [`Forecaster::predict_batch`] on a pool of `threads` threads of its own instead of
    /// rayon's global pool (all cores). The learned model's results do not depend on it.
    pub fn with_threads(mut self, threads: usize) -> Result<Self> {
        if threads == 0 {
            return Err(ForecastError::Option {
                option: "threads",
                message: "must be at least 1".into(),
            });
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(ForecastError::Threads)?;
        self.pool = Some(pool);
        Ok(self)
    }

    /// Forecasts kept per scenario.
    pub fn k(&self) -> usize {
        match &self.engine {
            Engine::Model(m) => m.k(),
            Engine::Baseline(b) => b.k(),
        }
    }

    /// A short name: the weights path of a learned model, else `cv`, `lane-cv`, `nn`.
    pub fn name(&self) -> &str {
        self.predictor().name()
    }

    /// The learned model, when this is one (its config, selection, temperature fit).
    pub fn model(&self) -> Option<&ModelPredictor> {
        match &self.engine {
            Engine::Model(m) => Some(m.as_ref()),
            _ => None,
        }
    }

    /// The engine as jalmtp-eval's [`Predictor`] (what `jalmtp predict` and the evaluator
    /// drive).
    pub fn predictor(&self) -> &dyn Predictor {
        match &self.engine {
            Engine::Model(m) => m.as_ref(),
            Engine::Baseline(b) => b.predictor(),
        }
    }

    /// Forecasts the focal agent of `scenario`.
    pub fn predict(&self, scenario: &Scenario) -> Result<Forecast> {
        let mut out = self.predict_batch(std::slice::from_ref(scenario))?;
        out.pop().ok_or_else(|| ForecastError::Missing {
            scenario: scenario.id.clone(),
        })
    }

    /// Forecasts every scenario, in order: features in parallel and batched forward passes for
    /// the learned model, one scenario per task for the baselines. The first scenario that
    /// fails is the error.
    pub fn predict_batch(&self, scenarios: &[Scenario]) -> Result<Vec<Forecast>> {
        match &self.pool {
            Some(pool) => pool.install(|| self.predict_all(scenarios)),
            None => self.predict_all(scenarios),
        }
    }

    fn predict_all(&self, scenarios: &[Scenario]) -> Result<Vec<Forecast>> {
        let model = match &self.engine {
            Engine::Model(model) => model,
            Engine::Baseline(b) => {
                let preds = pipeline::predict_all(b, scenarios, &|| {})?;
                return Ok(preds.into_iter().map(Forecast::without_proposals).collect());
            }
        };
        let Some(cfg) = model.feature_config() else {
            return Self::predict_lanegcn(model, scenarios);
        };
        // A scenario of the other protocol is refused by the model, naming both.
        let (feats, preds) = featurize_and_predict(
            model,
            scenarios,
            ModelPredictor::featurize,
            ModelPredictor::predict_features,
        )?;
        let nodes = cfg.proposals.nodes;
        Ok(preds
            .into_iter()
            .zip(&feats)
            .map(|(p, f)| {
                let proposals = f
                    .lanes_mask
                    .iter()
                    .enumerate()
                    .filter(|(_, m)| **m > 0.0)
                    .filter_map(|(n, _)| f.lanes.get(n * nodes * 2..(n + 1) * nodes * 2))
                    .map(|lane| f.frame.trajectory_to_global(lane))
                    .collect();
                Forecast {
                    prediction: p,
                    proposals,
                }
            })
            .collect())
    }

    /// LaneGCN's forecasts (it reads the whole local map, so there are no proposals).
    fn predict_lanegcn(model: &ModelPredictor, scenarios: &[Scenario]) -> Result<Vec<Forecast>> {
        let (_, preds) = featurize_and_predict(
            model,
            scenarios,
            ModelPredictor::featurize_actor_map,
            ModelPredictor::predict_actor_maps,
        )?;
        Ok(preds.into_iter().map(Forecast::without_proposals).collect())
    }
}

/// The network's inputs of every scenario (`featurize`, in parallel) and `predict`'s forecasts
/// of them, in order: both networks' path, each with its own inputs. The first scenario that
/// fails is the error.
fn featurize_and_predict<F: Send>(
    model: &ModelPredictor,
    scenarios: &[Scenario],
    featurize: impl Fn(&ModelPredictor, &Scenario) -> std::result::Result<F, TrainError> + Sync,
    predict: impl Fn(&ModelPredictor, &[F]) -> std::result::Result<Vec<Prediction>, TrainError>,
) -> Result<(Vec<F>, Vec<Prediction>)> {
    let feats = scenarios
        .par_iter()
        .map(|s| featurize(model, s).map_err(|e| featurize_error(model, &s.id, e)))
        .collect::<Result<Vec<_>>>()?;
    let preds = predict(model, &feats).map_err(|source| model_error(model, source))?;
    Ok((feats, preds))
}

/// The error of featurising scenario `id` for `model`: the features' own (naming the file and
/// the field), or the model's (e.g. a scenario of the other protocol).
fn featurize_error(model: &ModelPredictor, id: &str, e: TrainError) -> ForecastError {
    match e {
        TrainError::Features(source) => ForecastError::Features {
            scenario: id.to_string(),
            source,
        },
        source => model_error(model, source),
    }
}

/// `source`, as an error of `model` (named by its weights file).
fn model_error(model: &ModelPredictor, source: TrainError) -> ForecastError {
    ForecastError::Model {
        model: model.weights().display().to_string(),
        source,
    }
}
