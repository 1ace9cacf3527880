//! JAL-MTP as a training [`Task`]: the run config, scenario loading and featurisation as an
//! [`ItemSource`], batching, loss (eqs. 9-12 + L_wp, helper F's `loss`) and top-6 prediction.

use std::path::Path;

use burn::module::Module;
use burn::tensor::Device;
use jalmtp_data::features::{self, FeatureBatch, FeatureConfig, ScenarioFeatures};
use jalmtp_data::map::LaneGraph;
use jalmtp_data::{Dataset, Scenario};

use super::config::RunConfig;
use super::error::{Result, TrainError};
use super::loader::{ItemError, ItemSource};
use super::trainer::{LossParts, StepGrads, Task};
use super::val::ValPredictions;
use crate::config::JalMtpConfig;
use crate::predictor::{Inputs, JalMtp};

/// The run config of a JAL-MTP training run (`RUN_DIR/config.json`).
pub type JalMtpRunConfig = RunConfig<JalMtpConfig>;

impl JalMtpRunConfig {
    /// Checks each part and that the model's sizes match the features it will be fed
    /// (`T_p`, `T_f`, `M`, `N`, `H`, relation radius) and the proposals' horizon the future's
    /// length, naming the fields that disagree.
    pub fn validate(&self) -> Result<()> {
        self.model.validate()?;
        self.training.validate()?;
        let f = &self.features;
        let m = &self.model;
        let pairs = [
            ("obs_len", m.obs_len, f.obs_len),
            ("fut_len", m.fut_len, f.fut_len),
            ("max_agents", m.max_agents, f.max_agents),
            (
                "max_lanes / proposals.max_proposals",
                m.max_lanes,
                f.proposals.max_proposals,
            ),
            (
                "lane_nodes / proposals.nodes",
                m.lane_nodes,
                f.proposals.nodes,
            ),
        ];
        let mut bad: Vec<String> = pairs
            .iter()
            .filter(|(_, a, b)| a != b)
            .map(|(n, a, b)| format!("{n}: model {a} vs features {b}"))
            .collect();
        let horizon_s = jalmtp_data::time::seconds(f.fut_len);
        if (f.proposals.horizon_s - horizon_s).abs() > 1e-9 {
            bad.push(format!(
                "proposals.horizon_s: {} s, but fut_len {} steps is {horizon_s} s",
                f.proposals.horizon_s, f.fut_len
            ));
        }
        if (f64::from(m.relation_radius) - f.relation_radius).abs() > 1e-6 {
            bad.push(format!(
                "relation_radius: model {} vs features {}",
                m.relation_radius, f.relation_radius
            ));
        }
        if !bad.is_empty() {
            return Err(TrainError::ConfigMismatch { fields: bad });
        }
        Ok(())
    }

    /// A run config whose feature sizes and proposal horizon follow `model` (other feature
    /// settings default).
    pub fn for_model(model: JalMtpConfig, training: super::TrainConfig) -> Self {
        let mut features = FeatureConfig {
            obs_len: model.obs_len,
            fut_len: model.fut_len,
            max_agents: model.max_agents,
            relation_radius: f64::from(model.relation_radius),
            ..FeatureConfig::default()
        };
        features.proposals.max_proposals = model.max_lanes;
        features.proposals.nodes = model.lane_nodes;
        features.proposals.horizon_s = jalmtp_data::time::seconds(model.fut_len);
        RunConfig {
            model,
            features,
            training,
        }
    }

    /// Reads a run config that jalmtp saved (a run folder's or a checkpoint's `config.json`):
    /// model keys it lacks predate them and take the values of the network it describes
    /// ([`crate::config::fill_saved_defaults`]).
    pub fn read_saved(path: &Path) -> Result<Self> {
        Self::from_saved_json(read_json(path)?, path)
    }

    /// [`Self::read_saved`] of JSON already parsed from `path` (named in errors).
    pub(crate) fn from_saved_json(mut value: serde_json::Value, path: &Path) -> Result<Self> {
        ensure_jalmtp(&value, path)?;
        if let Some(m) = value.get_mut("model") {
            crate::config::fill_saved_defaults(m);
        }
        serde_json::from_value(value).map_err(|source| TrainError::Json {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads a run config JSON file (a hand-written `--config`: what it leaves out takes
    /// today's defaults).
    pub fn read(path: &Path) -> Result<Self> {
        Self::read_value(read_json(path)?, path)
    }

    /// [`Self::read`] of JSON already parsed from `path` (named in errors).
    pub fn read_value(value: serde_json::Value, path: &Path) -> Result<Self> {
        ensure_jalmtp(&value, path)?;
        if let Some(m) = value.get("model") {
            crate::config::refuse_moved_keys(m).map_err(|source| TrainError::MovedKey {
                path: path.to_path_buf(),
                source,
            })?;
        }
        serde_json::from_value(value).map_err(|source| TrainError::Json {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// Errors unless the run config JSON read from `path` is JAL-MTP's (no `model.network`, or
/// `"jalmtp"`): JAL-MTP's model config ignores keys it does not know, so a LaneGCN config would
/// otherwise read as a default JAL-MTP.
fn ensure_jalmtp(value: &serde_json::Value, path: &Path) -> Result<()> {
    let network = super::network::Network::of_config(value, path)?;
    if network != super::network::Network::JalMtp {
        return Err(TrainError::WrongNetwork {
            what: "a JAL-MTP run config",
            needed: "jalmtp",
            found: network.name(),
        });
    }
    Ok(())
}

/// The JSON in the file at `path`.
pub(crate) fn read_json(path: &Path) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
    serde_json::from_str(&text).map_err(|source| TrainError::Json {
        path: path.to_path_buf(),
        source,
    })
}

/// Features of `scenario`'s focal agent (lane graph built on its map).
pub fn featurize(
    scenario: &Scenario,
    cfg: &FeatureConfig,
) -> jalmtp_data::Result<ScenarioFeatures> {
    let graph = LaneGraph::new(scenario.map.clone());
    features::extract(scenario, &graph, cfg)
}

/// Scenarios of a [`Dataset`] on disk, loaded and featurised one at a time.
pub struct ScenarioFeatureSource {
    dataset: Dataset,
    features: FeatureConfig,
}

impl ScenarioFeatureSource {
    /// A source over `dataset` with feature config `features`.
    pub fn new(dataset: Dataset, features: FeatureConfig) -> Self {
        ScenarioFeatureSource { dataset, features }
    }
}

impl ItemSource for ScenarioFeatureSource {
    type Item = ScenarioFeatures;
    fn len(&self) -> usize {
        self.dataset.len()
    }
    fn get(&self, index: usize) -> std::result::Result<ScenarioFeatures, ItemError> {
        let id = self
            .dataset
            .entries
            .get(index)
            .map_or("?", |e| e.id.as_str());
        let scenario_error = |source| ItemError::Scenario {
            id: id.to_string(),
            source,
        };
        let scenario = self.dataset.load(index).map_err(scenario_error)?;
        featurize(&scenario, &self.features).map_err(scenario_error)
    }
    fn id(&self, index: usize) -> String {
        self.dataset
            .entries
            .get(index)
            .map_or_else(|| format!("#{index}"), |e| e.id.clone())
    }
}

/// In-memory scenarios (e.g. generated by the simulator), featurised on demand.
pub struct InMemorySource {
    scenarios: Vec<Scenario>,
    features: FeatureConfig,
}

impl InMemorySource {
    /// A source over `scenarios`.
    pub fn new(scenarios: Vec<Scenario>, features: FeatureConfig) -> Self {
        InMemorySource {
            scenarios,
            features,
        }
    }
}

impl ItemSource for InMemorySource {
    type Item = ScenarioFeatures;
    fn len(&self) -> usize {
        self.scenarios.len()
    }
    fn get(&self, index: usize) -> std::result::Result<ScenarioFeatures, ItemError> {
        let s = self.scenarios.get(index).ok_or(ItemError::OutOfRange {
            index,
            len: self.scenarios.len(),
        })?;
        featurize(s, &self.features).map_err(|source| ItemError::Scenario {
            id: s.id.clone(),
            source,
        })
    }
    fn id(&self, index: usize) -> String {
        self.scenarios
            .get(index)
            .map_or_else(|| format!("#{index}"), |s| s.id.clone())
    }
}

/// Batch collation for [`super::BatchLoader`]: `features::stack`.
pub fn collate_features(
    cfg: FeatureConfig,
) -> impl Fn(Vec<ScenarioFeatures>) -> std::result::Result<FeatureBatch, String> + Send + Sync + 'static
{
    move |items| features::stack(&items, &cfg).map_err(|e| e.to_string())
}

/// JAL-MTP trained with the loss of MODEL.md "Training".
pub struct JalMtpTask {
    /// Network config.
    pub config: JalMtpConfig,
    /// Modes reported for validation (Argoverse K = 6).
    pub k: usize,
}

impl JalMtpTask {
    /// The task for `config`, validated on the top 6.
    pub fn new(config: JalMtpConfig) -> Self {
        let k = 6.min(config.max_lanes * config.modes);
        JalMtpTask { config, k }
    }
}

/// The values of an output tensor (`what`: which one, for the error) as `f32`.
pub(super) fn tensor_values(
    data: burn::tensor::TensorData,
    what: &'static str,
) -> Result<Vec<f32>> {
    data.try_to_vec::<f32>()
        .map_err(|e| TrainError::TensorRead {
            what,
            message: format!("{e:?}"),
        })
}

fn model_device(model: &JalMtp) -> Result<Device> {
    model
        .devices()
        .into_iter()
        .next()
        .ok_or(TrainError::NoParameters)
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
        let l = crate::loss::loss(&out, &x, &self.config)?;
        Ok(LossParts {
            total: l.total,
            reg: values(l.reg),
            lane: values(l.lane_cls),
            traj: values(l.traj_cls),
            wp: values(l.waypoint),
        })
    }

    fn gradients(&self, model: &JalMtp, batch: &FeatureBatch, parts: usize) -> Result<StepGrads> {
        let device = model_device(model)?;
        let x = Inputs::from_batch(batch, &self.config, &device)?;
        let (l, grads) = crate::train::gradients_in_parts(model, &x, parts)?;
        Ok(StepGrads {
            grads,
            loss: l.total as f64,
            reg: Some(l.reg as f64),
            lane: Some(l.lane_cls as f64),
            traj: Some(l.traj_cls as f64),
            wp: Some(l.waypoint as f64),
        })
    }

    fn predict(&self, model: &JalMtp, batch: &FeatureBatch) -> Result<ValPredictions> {
        let device = model_device(model)?;
        let x = Inputs::from_batch(batch, &self.config, &device)?;
        let out = model.forward(&x);
        let top = model.top_k(&out, self.k)?;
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
