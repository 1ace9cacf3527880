//! The pipeline the callers share: a baseline built from its name, every scenario of a dataset
//! in memory, a predictor run over a set of scenarios, and the standard score. `jalmtp predict`,
//! `jalmtp demo`, the experiment runner ([`crate::experiment`]) and [`crate::Forecaster`] all
//! go through these functions, so a baseline is configured, a training set indexed and a
//! prediction set scored in one way.
//!
//! The learned model's batched path is not here: it featurises and forwards in batches
//! ([`ModelPredictor`](jalmtp_model::inference::ModelPredictor)), and each caller's batch split
//! is part of what it reproduces.

use std::path::{Path, PathBuf};

use jalmtp_data::{DataError, Dataset, Protocol, Scenario};
use jalmtp_eval::baselines::{
    Baseline, ConstantVelocity, CvConfig, LaneCv, LaneCvConfig, NearestNeighbor, NnConfig,
};
use jalmtp_eval::{EvalConfig, EvalError, GroundTruth, MetricsReport, Prediction, Predictor};
use rayon::prelude::*;

/// Errors of the pipeline; each names the scenario, file or model concerned and keeps its cause
/// as `source`.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A scenario of a dataset could not be read.
    #[error("{path}: loading the scenario")]
    Read {
        /// The scenario file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: DataError,
    },
    /// A scenario has no usable ground truth (no focal future).
    #[error("scenario {scenario}: ground truth")]
    GroundTruth {
        /// The scenario id.
        scenario: String,
        /// The cause.
        #[source]
        source: EvalError,
    },
    /// A baseline cannot keep this many trajectories.
    #[error("{baseline}: k = {k}: {reason}")]
    BaselineK {
        /// The baseline.
        baseline: Baseline,
        /// The k asked for.
        k: usize,
        /// The allowed values.
        reason: String,
    },
    /// A dataset holds no scenario (nothing to score against).
    #[error("the dataset has no scenario")]
    NoScenario,
    /// The nearest-neighbour baseline was asked for without a training set.
    #[error("the nearest-neighbour baseline needs a training set")]
    NoTrainingSet,
    /// The nearest-neighbour index could not be built from the training set.
    #[error("indexing the nearest-neighbour training set")]
    Index(#[source] EvalError),
    /// A predictor could not forecast a scenario.
    #[error("scenario {scenario}: predicting with {model}")]
    Predict {
        /// The scenario id.
        scenario: String,
        /// The predictor's name (`cv`, `lane-cv`, `nn`, a weights path).
        model: String,
        /// The cause.
        #[source]
        source: EvalError,
    },
    /// A prediction set could not be scored (a missing, unknown or malformed prediction).
    #[error("scoring {path}")]
    Score {
        /// Where the predictions came from (named in the evaluator's messages too).
        path: PathBuf,
        /// The cause.
        #[source]
        source: EvalError,
    },
}

/// Result alias of this module.
pub type Result<T, E = PipelineError> = std::result::Result<T, E>;

/// Called once per scenario done, from any thread (a progress bar's `inc(1)`; `&|| {}` for none).
pub type Progress<'a> = &'a (dyn Fn() + Sync);

/// Loads every scenario of `ds` in parallel, in order; the first unreadable one is the error.
pub fn load_all(ds: &Dataset, progress: Progress) -> Result<Vec<Scenario>> {
    read_each(ds, |_, s| Ok(s), progress)
}

/// Reads every scenario of `ds` in parallel and keeps what `keep` makes of it (given the
/// scenario's file, for its messages), in order; a scenario is dropped once `keep` returns, so
/// the set is never in memory at once unless `keep` returns it. `progress` once per scenario
/// kept; the first unreadable scenario ([`PipelineError::Read`]) or failing `keep` is the
/// error.
pub fn read_each<T, E>(
    ds: &Dataset,
    keep: impl Fn(&Path, Scenario) -> std::result::Result<T, E> + Sync,
    progress: Progress,
) -> std::result::Result<Vec<T>, E>
where
    T: Send,
    E: From<PipelineError> + Send,
{
    (0..ds.len())
        .into_par_iter()
        .map(|i| {
            let path = &ds.entries[i].scenario_path;
            let s = ds.load(i).map_err(|source| PipelineError::Read {
                path: path.clone(),
                source,
            })?;
            let t = keep(path, s)?;
            progress();
            Ok(t)
        })
        .collect()
}

/// The focal agent's future of every scenario, in order.
pub fn ground_truths(scenarios: &[Scenario]) -> Result<Vec<GroundTruth>> {
    scenarios.iter().map(ground_truth_of).collect()
}

/// The focal agent's future of every scenario of `ds`, read in parallel and in order without
/// keeping the scenarios (what scoring a prediction file needs); errors name the scenario
/// file, or the scenario whose focal agent has no future. An empty dataset is an error too:
/// there would be nothing to score against.
pub fn read_ground_truths(ds: &Dataset, progress: Progress) -> Result<Vec<GroundTruth>> {
    if ds.is_empty() {
        return Err(PipelineError::NoScenario);
    }
    read_each(ds, |_, s| ground_truth_of(&s), progress)
}

fn ground_truth_of(s: &Scenario) -> Result<GroundTruth> {
    jalmtp_eval::ground_truth(s).map_err(|source| PipelineError::GroundTruth {
        scenario: s.id.clone(),
        source,
    })
}

/// How the baselines are configured; what a baseline does not use it ignores.
#[derive(Debug, Clone, PartialEq)]
pub struct BaselineOptions {
    /// Trajectories per scenario (lane-cv, nn; cv forecasts one).
    pub k: usize,
    /// Steps to forecast; `None`: each scenario's own future
    /// ([`jalmtp_eval::predictor::prediction_horizon`]).
    pub horizon: Option<usize>,
    /// nn: observed steps compared; `None`: [`NnConfig`]'s default.
    pub obs_steps: Option<usize>,
    /// nn: never use a training scenario of the query's focal track id (sets cut from one log
    /// into overlapping windows); off for separate simulations, where a shared id is chance.
    pub exclude_same_track: bool,
}

impl Default for BaselineOptions {
    /// The baselines' own defaults: K = 6, each scenario's future, nn's default history.
    fn default() -> Self {
        BaselineOptions {
            k: LaneCvConfig::default().k,
            horizon: None,
            obs_steps: None,
            exclude_same_track: false,
        }
    }
}

impl BaselineOptions {
    /// At `protocol`'s lengths: its future is the horizon and its observed steps nn's history
    /// (none: [`BaselineOptions::default`]).
    pub fn at(protocol: Option<Protocol>) -> Self {
        BaselineOptions {
            horizon: protocol.map(Protocol::fut_len),
            obs_steps: protocol.map(Protocol::obs_len),
            ..BaselineOptions::default()
        }
    }

    /// nn's config with these options over its defaults.
    pub fn nn_config(&self) -> NnConfig {
        let d = NnConfig::default();
        NnConfig {
            k: self.k,
            horizon: self.horizon,
            obs_steps: self.obs_steps.unwrap_or(d.obs_steps),
            exclude_same_track: self.exclude_same_track,
            ..d
        }
    }
}

/// The most trajectories lane-cv and nn keep per scenario.
pub const MAX_BASELINE_K: usize = 1000;

/// A baseline built from its name ([`Baseline`]), ready to forecast.
#[derive(Debug, Clone)]
pub enum BaselinePredictor {
    /// Constant velocity (one trajectory).
    Cv(ConstantVelocity),
    /// Lane-following constant velocity.
    LaneCv(LaneCv),
    /// Nearest neighbour on a training set.
    Nn {
        /// The fitted baseline (its `index` holds the training futures).
        model: Box<NearestNeighbor>,
        /// Training scenarios too short to index.
        skipped: usize,
    },
}

impl BaselinePredictor {
    /// Builds `baseline` with `opts`; nn indexes every scenario of `train` (read in parallel,
    /// `progress` once per scenario read; scenarios too short to index are skipped and counted).
    pub fn build(
        baseline: Baseline,
        opts: &BaselineOptions,
        train: Option<&Dataset>,
        progress: Progress,
    ) -> Result<Self> {
        Ok(match baseline {
            Baseline::Cv => BaselinePredictor::Cv(ConstantVelocity {
                config: CvConfig {
                    horizon: opts.horizon,
                    ..CvConfig::default()
                },
            }),
            Baseline::LaneCv => BaselinePredictor::LaneCv(LaneCv {
                config: LaneCvConfig {
                    k: opts.k,
                    horizon: opts.horizon,
                    ..LaneCvConfig::default()
                },
            }),
            Baseline::Nn => {
                let train = train.ok_or(PipelineError::NoTrainingSet)?;
                let scenarios = load_all(train, progress)?;
                let (model, skipped) = NearestNeighbor::fit(&scenarios, opts.nn_config())
                    .map_err(PipelineError::Index)?;
                BaselinePredictor::Nn {
                    model: Box::new(model),
                    skipped,
                }
            }
        })
    }

    /// Trajectories per scenario.
    pub fn k(&self) -> usize {
        match self {
            BaselinePredictor::Cv(_) => 1,
            BaselinePredictor::LaneCv(l) => l.config.k,
            BaselinePredictor::Nn { model, .. } => model.config.k,
        }
    }

    /// Which baseline this is.
    pub fn baseline(&self) -> Baseline {
        match self {
            BaselinePredictor::Cv(_) => Baseline::Cv,
            BaselinePredictor::LaneCv(_) => Baseline::LaneCv,
            BaselinePredictor::Nn { .. } => Baseline::Nn,
        }
    }

    /// The most trajectories per scenario it can be asked for ([`Self::with_k`]): 1 for
    /// constant velocity, [`MAX_BASELINE_K`] for lane-cv and nn.
    pub fn max_k(&self) -> usize {
        match self {
            BaselinePredictor::Cv(_) => 1,
            BaselinePredictor::LaneCv(_) | BaselinePredictor::Nn { .. } => MAX_BASELINE_K,
        }
    }

    /// The same baseline keeping `k` trajectories per scenario, `1..=`[`Self::max_k`] (nn
    /// keeps its index: no training scenario is read again).
    pub fn with_k(mut self, k: usize) -> Result<Self> {
        if k == 0 || k > self.max_k() {
            let reason = match &self {
                BaselinePredictor::Cv(_) => "constant velocity forecasts one trajectory".into(),
                _ => format!("it keeps 1 to {MAX_BASELINE_K} trajectories"),
            };
            return Err(PipelineError::BaselineK {
                baseline: self.baseline(),
                k,
                reason,
            });
        }
        match &mut self {
            BaselinePredictor::Cv(_) => {}
            BaselinePredictor::LaneCv(l) => l.config.k = k,
            BaselinePredictor::Nn { model, .. } => model.config.k = k,
        }
        Ok(self)
    }

    /// Steps forecast; `None`: each scenario's own future.
    pub fn horizon(&self) -> Option<usize> {
        match self {
            BaselinePredictor::Cv(c) => c.config.horizon,
            BaselinePredictor::LaneCv(l) => l.config.horizon,
            BaselinePredictor::Nn { model, .. } => model.config.horizon,
        }
    }

    /// The baseline as jalmtp-eval's [`Predictor`].
    pub fn predictor(&self) -> &dyn Predictor {
        match self {
            BaselinePredictor::Cv(c) => c,
            BaselinePredictor::LaneCv(l) => l,
            BaselinePredictor::Nn { model, .. } => model.as_ref(),
        }
    }
}

impl Predictor for BaselinePredictor {
    fn name(&self) -> &str {
        self.predictor().name()
    }

    fn predict(&self, scenario: &Scenario) -> jalmtp_eval::Result<Prediction> {
        self.predictor().predict(scenario)
    }
}

/// Forecasts every scenario with `predictor`, one scenario per task, in order (`progress` once
/// per scenario); the first that fails is the error.
pub fn predict_all(
    predictor: &dyn Predictor,
    scenarios: &[Scenario],
    progress: Progress,
) -> Result<Vec<Prediction>> {
    scenarios
        .par_iter()
        .map(|s| {
            let p = predictor
                .predict(s)
                .map_err(|source| PipelineError::Predict {
                    scenario: s.id.clone(),
                    model: predictor.name().to_string(),
                    source,
                });
            progress();
            p
        })
        .collect()
}

/// Scores `predictions` against `ground_truth` with the standard evaluation
/// ([`EvalConfig::default`]: K = 1 and 6, a row every second, the 2 m miss threshold), through
/// [`jalmtp_eval::evaluate()`]; `source` names where the predictions came from.
pub fn score(
    ground_truth: &[GroundTruth],
    predictions: impl IntoIterator<Item = jalmtp_eval::Result<Prediction>>,
    source: &Path,
) -> Result<MetricsReport> {
    score_with(ground_truth, predictions, &EvalConfig::default(), source)
}

/// [`score`] with another evaluation config (other K, horizon or miss threshold).
pub fn score_with(
    ground_truth: &[GroundTruth],
    predictions: impl IntoIterator<Item = jalmtp_eval::Result<Prediction>>,
    config: &EvalConfig,
    source: &Path,
) -> Result<MetricsReport> {
    jalmtp_eval::evaluate(ground_truth.iter().cloned(), predictions, config, source).map_err(|e| {
        PipelineError::Score {
            path: source.to_path_buf(),
            source: e,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dev() -> Dataset {
        let root = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../../shared/data/av2-real-dev"
        );
        Dataset::open(Path::new(root)).unwrap()
    }

    #[test]
    fn options_fill_the_baselines_defaults() {
        assert_eq!(BaselineOptions::default().nn_config(), NnConfig::default());
        let o = BaselineOptions::at(Some(Protocol::Av2));
        assert_eq!((o.k, o.horizon, o.obs_steps), (6, Some(60), Some(50)));
        assert_eq!(BaselineOptions::at(None), BaselineOptions::default());
    }

    /// Every baseline by name over the real dev set, scored: the pipeline end to end. nn on the
    /// dev set itself leaves each query's own scenario out, so it is no oracle.
    #[test]
    fn baselines_by_name_predict_and_score_the_dev_set() {
        let ds = dev();
        let scenarios = load_all(&ds, &|| {}).unwrap();
        assert_eq!(scenarios.len(), ds.len());
        let gts = ground_truths(&scenarios).unwrap();
        let opts = BaselineOptions {
            exclude_same_track: true,
            ..BaselineOptions::default()
        };
        for b in Baseline::ALL {
            let p = BaselinePredictor::build(b, &opts, Some(&ds), &|| {}).unwrap();
            assert_eq!(p.name(), b.name());
            let preds = predict_all(&p, &scenarios, &|| {}).unwrap();
            assert!(preds.iter().all(|x| x.trajectories.len() <= p.k()));
            let report = score(&gts, preds.into_iter().map(Ok), Path::new(b.name())).unwrap();
            let six = report.row(6, gts[0].future.len()).unwrap();
            assert!(six.min_fde.is_finite() && six.min_fde > 0.0, "{b}: {six:?}");
        }
        let e = BaselinePredictor::build(Baseline::Nn, &opts, None, &|| {});
        assert!(matches!(e, Err(PipelineError::NoTrainingSet)));
    }

    #[test]
    fn with_k_sets_each_baselines_k_or_names_the_range() {
        let ds = dev();
        let opts = BaselineOptions::default();
        let build = |b| BaselinePredictor::build(b, &opts, Some(&ds), &|| {}).unwrap();
        let s = ds.load(0).unwrap();
        for b in [Baseline::LaneCv, Baseline::Nn] {
            let three = build(b).with_k(3).unwrap();
            assert_eq!((three.baseline(), three.k()), (b, 3));
            assert!(three.predict(&s).unwrap().trajectories.len() <= 3);
            for bad in [0, MAX_BASELINE_K + 1] {
                let e = build(b).with_k(bad).unwrap_err().to_string();
                assert!(e.contains(b.name()) && e.contains("1 to 1000"), "{e}");
            }
        }
        assert_eq!(build(Baseline::Cv).with_k(1).unwrap().k(), 1);
        assert_eq!(build(Baseline::Cv).max_k(), 1);
        assert_eq!(build(Baseline::Nn).max_k(), MAX_BASELINE_K);
        assert_eq!(build(Baseline::LaneCv).horizon(), None);
        let av2 = BaselineOptions::at(Some(Protocol::Av2));
        for b in Baseline::ALL {
            let p = BaselinePredictor::build(b, &av2, Some(&ds), &|| {}).unwrap();
            assert_eq!(p.horizon(), Some(60), "{b}");
        }
        let e = build(Baseline::Cv).with_k(6).unwrap_err().to_string();
        assert!(e.contains("one trajectory"), "{e}");
    }

    #[test]
    fn a_missing_prediction_is_a_score_error_naming_the_source() {
        let scenarios = load_all(&dev(), &|| {}).unwrap();
        let gts = ground_truths(&scenarios).unwrap();
        let cv = BaselinePredictor::build(Baseline::Cv, &BaselineOptions::default(), None, &|| {})
            .unwrap();
        let mut preds = predict_all(&cv, &scenarios, &|| {}).unwrap();
        preds.pop();
        let e = score(&gts, preds.into_iter().map(Ok), Path::new("cv.jsonl")).unwrap_err();
        assert!(e.to_string().contains("cv.jsonl"), "{e}");
    }

    #[test]
    fn ground_truths_read_from_disk_match_those_of_loaded_scenarios() {
        let ds = dev();
        let loaded = ground_truths(&load_all(&ds, &|| {}).unwrap()).unwrap();
        let done = std::sync::atomic::AtomicUsize::new(0);
        let read = read_ground_truths(&ds, &|| {
            done.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })
        .unwrap();
        assert_eq!(read, loaded);
        assert_eq!(done.into_inner(), ds.len());
        // score_with another K scores rows for that K, and only those the config asks for.
        let cv = BaselinePredictor::build(Baseline::Cv, &BaselineOptions::default(), None, &|| {})
            .unwrap();
        let preds = predict_all(&cv, &load_all(&ds, &|| {}).unwrap(), &|| {}).unwrap();
        let one = EvalConfig {
            ks: vec![1],
            max_k: 1,
            ..EvalConfig::default()
        };
        let r = score_with(&read, preds.into_iter().map(Ok), &one, Path::new("cv")).unwrap();
        assert!(r.rows.iter().all(|row| row.k == 1) && !r.rows.is_empty());
    }

    #[test]
    fn an_unreadable_or_empty_dataset_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let src = dev();
        let first = &src.entries[0];
        let bad = dir.path().join(first.scenario_path.file_name().unwrap());
        std::fs::write(&bad, b"not parquet").unwrap();
        std::fs::copy(
            &first.map_path,
            dir.path().join(first.map_path.file_name().unwrap()),
        )
        .unwrap();
        let ds = Dataset::open(dir.path()).unwrap();
        match read_ground_truths(&ds, &|| {}) {
            Err(PipelineError::Read { path, .. }) => assert_eq!(path, bad),
            other => panic!(
                "expected a read error naming {}, got {other:?}",
                bad.display()
            ),
        }
        let mut empty = src.clone();
        empty.entries.clear();
        let e = read_ground_truths(&empty, &|| {}).unwrap_err();
        assert!(matches!(e, PipelineError::NoScenario), "{e}");
    }
}
