//! The Python-free half of the bindings: configs from JSON (overlaid on the defaults), the
//! featurisation of dataset items and in-memory scenarios, ground truth, and evaluation. Every
//! step calls the library crates; this module only picks which function runs on what, and
//! turns the errors into [`Error`]. Kept free of PyO3 so the workspace tests and the
//! reference example build without Python.

use std::path::Path;

use jalmtp::pipeline;
use jalmtp_data::features::{self, FeatureBatch, FeatureConfig, ScenarioFeatures};
use jalmtp_data::{Dataset, Scenario};
use jalmtp_eval::{EvalConfig, GroundTruth, MetricsAccumulator, MetricsReport, Prediction};
use jalmtp_model::inference::featurize;
use jalmtp_sim::SimConfig;
use rayon::prelude::*;

/// What the bindings report; the Python side raises it with this message.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Reading or checking data failed (file and field named by the data layer).
    #[error(transparent)]
    Data(#[from] jalmtp_data::DataError),
    /// Scoring or reading predictions failed.
    #[error(transparent)]
    Eval(#[from] jalmtp_eval::EvalError),
    /// Loading or running a trained model failed.
    #[error(transparent)]
    Model(#[from] jalmtp_model::training::TrainError),
    /// Reading ground truth or scoring failed (the scenario or file named).
    #[error(transparent)]
    Pipeline(#[from] jalmtp::pipeline::PipelineError),
    /// The simulator failed or its config is invalid.
    #[error(transparent)]
    Sim(#[from] jalmtp_sim::SimError),
    /// A figure could not be drawn or written.
    #[error(transparent)]
    Plot(#[from] jalmtp_plot::PlotError),
    /// A config given as JSON does not fit the Rust type.
    #[error("{what}: {source}")]
    Config {
        /// Which config (`feature config`, `simulator config`).
        what: &'static str,
        /// What serde said, with the field.
        #[source]
        source: serde_json::Error,
    },
    /// One item of a batch failed; `message` names the scenario.
    #[error("item {index}: {message}")]
    Item {
        /// Position of the item in the request.
        index: usize,
        /// The loader's message (`scenario <id>: <cause>`).
        message: String,
    },
    /// An argument is out of range (index, k, shapes of arrays).
    #[error("{0}")]
    Invalid(String),
}

/// Result alias of the bindings.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// `default` with the fields of the JSON object `json` replaced; unknown fields are kept, so
/// the type's own deserializer names them where it rejects unknown fields.
fn overlay<T>(default: &T, json: Option<&str>, what: &'static str) -> Result<T>
where
    T: serde::Serialize + serde::de::DeserializeOwned,
{
    let config = |source| Error::Config { what, source };
    let mut value = serde_json::to_value(default).map_err(config)?;
    if let Some(text) = json {
        let o: serde_json::Value = serde_json::from_str(text).map_err(config)?;
        if !o.is_object() {
            return Err(Error::Invalid(format!(
                "{what}: expected a dict of fields, got {o}"
            )));
        }
        jalmtp_data::overlay::overlay(&mut value, &o);
    }
    serde_json::from_value(value).map_err(config)
}

/// The feature config: [`FeatureConfig::default`] with the fields given in `json` (a JSON
/// object, nested for `proposals`).
pub fn feature_config(json: Option<&str>) -> Result<FeatureConfig> {
    overlay(&FeatureConfig::default(), json, "feature config")
}

/// The simulator config: the preset (`None` or `"default"`: [`SimConfig::default`],
/// `"argoverse2"`: [`SimConfig::argoverse2`]) with the fields given in `json`, validated.
pub fn sim_config(preset: Option<&str>, json: Option<&str>) -> Result<SimConfig> {
    let base = match preset {
        None | Some("default") => SimConfig::default(),
        Some("argoverse2") => SimConfig::argoverse2(),
        Some(other) => {
            return Err(Error::Invalid(format!(
                "unknown simulator preset `{other}` (use \"default\" or \"argoverse2\")"
            )));
        }
    };
    let cfg = overlay(&base, json, "simulator config")?;
    cfg.validate()?;
    Ok(cfg)
}

/// Dataset item `index` loaded and featurised as the model's training loader does
/// (`ScenarioFeatureSource::get`: `Dataset::load`, then `featurize`), with its messages.
pub fn featurize_item(
    ds: &Dataset,
    index: usize,
    cfg: &FeatureConfig,
) -> std::result::Result<ScenarioFeatures, String> {
    let id = ds.entries.get(index).map_or("?", |e| e.id.as_str());
    let scenario = ds.load(index).map_err(|e| format!("scenario {id}: {e}"))?;
    featurize(&scenario, cfg).map_err(|e| format!("scenario {id}: {e}"))
}

/// Dataset items at `indices`, featurised in parallel (rayon), in the order given.
pub fn featurize_dataset(
    ds: &Dataset,
    indices: &[usize],
    cfg: &FeatureConfig,
) -> Vec<std::result::Result<ScenarioFeatures, String>> {
    indices
        .par_iter()
        .map(|&i| featurize_item(ds, i, cfg))
        .collect()
}

/// In-memory scenarios featurised in parallel, in order; messages name the scenario.
pub fn featurize_scenarios(
    scenarios: &[&Scenario],
    cfg: &FeatureConfig,
) -> Vec<std::result::Result<ScenarioFeatures, String>> {
    scenarios
        .par_iter()
        .map(|s| featurize(s, cfg).map_err(|e| format!("scenario {}: {e}", s.id)))
        .collect()
}

/// A request's features as one batch, with what the batch does not hold.
#[derive(Debug)]
pub struct Stacked {
    /// The stacked features of the items that succeeded, in request order.
    pub batch: FeatureBatch,
    /// Per batch row: whether its only lane proposal is virtual.
    pub lanes_virtual: Vec<bool>,
    /// Items left out: (position in the request, message).
    pub skipped: Vec<(usize, String)>,
}

/// Features of a request stacked into one batch ([`features::stack`], as the loader's
/// collation does). With `skip_errors`, failed items are left out and returned with their
/// position and message; without, the first failure is the error.
pub fn stack_features(
    items: Vec<std::result::Result<ScenarioFeatures, String>>,
    cfg: &FeatureConfig,
    skip_errors: bool,
) -> Result<Stacked> {
    let mut ok = Vec::with_capacity(items.len());
    let mut skipped = Vec::new();
    for (index, r) in items.into_iter().enumerate() {
        match r {
            Ok(f) => ok.push(f),
            Err(message) if skip_errors => skipped.push((index, message)),
            Err(message) => return Err(Error::Item { index, message }),
        }
    }
    let lanes_virtual = ok.iter().map(|f| f.lanes_virtual).collect();
    let batch = features::stack(&ok, cfg)?;
    Ok(Stacked {
        batch,
        lanes_virtual,
        skipped,
    })
}

/// Focal futures of every scenario of `ds`, read in parallel, as `jalmtp eval` reads them
/// ([`jalmtp::pipeline::read_ground_truths`]); errors name the scenario file.
pub fn load_ground_truth(ds: &Dataset) -> Result<Vec<GroundTruth>> {
    Ok(pipeline::read_ground_truths(ds, &|| {})?)
}

/// The evaluation config of `jalmtp eval --k K` (rows for K = 1 and K).
pub fn eval_config(
    k: usize,
    miss_threshold: f64,
    horizon: Option<usize>,
    horizon_step: usize,
) -> Result<EvalConfig> {
    if k == 0 {
        return Err(Error::Invalid("k must be at least 1".into()));
    }
    let mut ks = vec![1, k];
    ks.dedup();
    Ok(EvalConfig {
        ks,
        max_k: k,
        exact_k: None,
        horizon,
        horizon_step,
        miss_threshold,
    })
}

/// Scores `predictions` against the ground truth of `ds` as `jalmtp eval` does
/// ([`jalmtp::pipeline::score_with`]); `source` names the predictions in messages.
pub fn evaluate(
    ds: &Dataset,
    predictions: impl IntoIterator<Item = jalmtp_eval::Result<Prediction>>,
    cfg: &EvalConfig,
    source: &Path,
) -> Result<MetricsReport> {
    let gts = load_ground_truth(ds)?;
    Ok(pipeline::score_with(&gts, predictions, cfg, source)?)
}

/// Metrics of plain arrays: `forecasts` `[N, K, T, 2]`, `probabilities` `[N, K]`,
/// `ground_truth` `[N, T, 2]` (row-major), rows for K = 1 and K over `horizon` steps (default
/// T) plus per-horizon rows every `horizon_step` steps.
pub fn array_metrics(
    forecasts: &[f64],
    probabilities: &[f64],
    ground_truth: &[f64],
    (n, k, t): (usize, usize, usize),
    miss_threshold: f64,
    horizon: Option<usize>,
    horizon_step: usize,
) -> Result<MetricsReport> {
    if n == 0 || k == 0 || t == 0 {
        return Err(Error::Invalid(format!(
            "empty input: N = {n}, K = {k}, T = {t}"
        )));
    }
    if forecasts.len() != n * k * t * 2
        || probabilities.len() != n * k
        || ground_truth.len() != n * t * 2
    {
        return Err(Error::Invalid(
            "shapes must be forecasts [N, K, T, 2], probabilities [N, K], ground_truth [N, T, 2]"
                .into(),
        ));
    }
    let horizon = horizon.unwrap_or(t);
    if horizon == 0 || horizon > t {
        return Err(Error::Invalid(format!(
            "horizon {horizon} must be within 1..={t}"
        )));
    }
    let mut ks = vec![1, k];
    ks.dedup();
    let specs = MetricsAccumulator::standard_specs(&ks, horizon, horizon_step, miss_threshold);
    let points = |s: &[f64]| -> Vec<[f64; 2]> { s.chunks_exact(2).map(|c| [c[0], c[1]]).collect() };
    // Sequential, in row order: the sums then equal `jalmtp eval`'s on a file of the same
    // predictions in the same order, to the last bit.
    let mut acc = MetricsAccumulator::new(specs)?;
    let rules = jalmtp_eval::PredictionRules {
        max_k: k,
        exact_k: None,
        horizon: Some(t),
    };
    for i in 0..n {
        let p = Prediction {
            scenario_id: format!("row {i}"),
            track_id: String::new(),
            trajectories: (0..k)
                .map(|m| points(&forecasts[(i * k + m) * t * 2..(i * k + m + 1) * t * 2]))
                .collect(),
            probabilities: probabilities[i * k..(i + 1) * k].to_vec(),
        };
        p.validate(&rules)?;
        let gt = points(&ground_truth[i * t * 2..(i + 1) * t * 2]);
        acc.update(&p.trajectories, &p.probabilities, &gt)?;
    }
    Ok(acc.finish()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stubs_list_every_selection_rule() {
        // `Forecaster.load`'s docstring is generated from the rules' table; the stub is
        // written by hand, so it is held to the same list here.
        let stub = include_str!("../python/jalmtp/_jalmtp.pyi");
        let listed = jalmtp_model::selection_spellings!();
        assert!(
            stub.contains(listed),
            "_jalmtp.pyi's Forecaster.load should list the selection rules as {listed:?}"
        );
    }

    #[test]
    fn configs_overlay_the_defaults_and_name_bad_fields() {
        let cfg = feature_config(Some(r#"{"max_agents": 4, "proposals": {"nodes": 7}}"#)).unwrap();
        assert_eq!(cfg.max_agents, 4);
        assert_eq!(cfg.proposals.nodes, 7);
        let d = FeatureConfig::default();
        assert_eq!(cfg.obs_len, d.obs_len);
        assert_eq!(cfg.proposals.max_proposals, d.proposals.max_proposals);
        let e = feature_config(Some(r#"{"max_agents": "many"}"#))
            .unwrap_err()
            .to_string();
        assert!(e.contains("feature config") && e.contains("string"), "{e}");
        assert!(feature_config(Some("[1]")).is_err());
        assert!(sim_config(Some("argoverse2"), None).unwrap().num_future == 60);
        let e = sim_config(Some("nope"), None).unwrap_err().to_string();
        assert!(e.contains("nope"), "{e}");
        let e = sim_config(None, Some(r#"{"num_future": 0}"#))
            .unwrap_err()
            .to_string();
        assert!(e.contains("num_future"), "{e}");
    }

    #[test]
    fn array_metrics_score_and_check_shapes() {
        // One scenario, two guesses: the second ends 1 m from the truth.
        let t = 3;
        let gt: Vec<f64> = (0..t).flat_map(|i| [i as f64, 0.0]).collect();
        let far: Vec<f64> = (0..t).flat_map(|i| [i as f64, 5.0]).collect();
        let near: Vec<f64> = (0..t).flat_map(|i| [i as f64, 1.0]).collect();
        let f = [far, near].concat();
        let r = array_metrics(&f, &[0.75, 0.25], &gt, (1, 2, t), 2.0, None, 0).unwrap();
        let k2 = r.row(2, t).unwrap();
        assert_eq!((k2.min_fde, k2.mr), (1.0, 0.0));
        let k1 = r.row(1, t).unwrap();
        assert_eq!((k1.min_fde, k1.mr), (5.0, 1.0));
        assert!(array_metrics(&f, &[1.0], &gt, (1, 2, t), 2.0, None, 0).is_err());
        let e = array_metrics(&f, &[0.5, 0.25], &gt, (1, 2, t), 2.0, None, 0).unwrap_err();
        assert!(e.to_string().contains("row 0"), "{e}");
    }

    #[test]
    fn skipped_items_keep_their_position_or_fail_the_request() {
        let cfg = FeatureConfig::default();
        let items = || vec![Err("scenario a: broken".to_string())];
        let e = stack_features(items(), &cfg, false)
            .unwrap_err()
            .to_string();
        assert_eq!(e, "item 0: scenario a: broken");
        let s = stack_features(items(), &cfg, true).unwrap();
        assert_eq!((s.batch.batch_size, s.lanes_virtual.len()), (0, 0));
        assert_eq!(s.skipped, vec![(0, "scenario a: broken".to_string())]);
    }
}
