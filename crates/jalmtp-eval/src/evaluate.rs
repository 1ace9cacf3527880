//! Scoring a stream of predictions against a dataset's ground truth, with the file-level checks
//! of the official submission checker (unknown, duplicated and missing scenarios).

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use crate::error::{EvalError, Result};
use crate::ground_truth::GroundTruth;
use crate::metrics::{DEFAULT_MISS_THRESHOLD, MetricsAccumulator, MetricsReport};
use crate::prediction::{Prediction, PredictionRules};

/// Knobs of an evaluation.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EvalConfig {
    /// K values scored (each keeps the top-K by probability).
    pub ks: Vec<usize>,
    /// Predictions may hold at most this many trajectories.
    pub max_k: usize,
    /// Predictions must hold exactly this many trajectories, when set.
    pub exact_k: Option<usize>,
    /// Steps scored in the main rows; `None`: the whole future.
    pub horizon: Option<usize>,
    /// Per-horizon rows every this many steps (10 = every second); 0: none.
    pub horizon_step: usize,
    /// Miss threshold, metres.
    pub miss_threshold: f64,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            ks: vec![1, 6],
            max_k: 6,
            exact_k: None,
            horizon: None,
            horizon_step: jalmtp_data::time::STEPS_PER_SECOND,
            miss_threshold: DEFAULT_MISS_THRESHOLD,
        }
    }
}

/// Streaming evaluator: holds only the ground truth (`[T_f, 2]` per scenario) and running sums.
#[derive(Debug)]
pub struct Evaluator {
    source: PathBuf,
    gt: HashMap<String, GroundTruth>,
    seen: HashSet<String>,
    rules: PredictionRules,
    acc: MetricsAccumulator,
}

impl Evaluator {
    /// An evaluator over `ground_truth` (one per scenario, all of the same length) for the
    /// predictions in `source` (named in error messages).
    pub fn new(
        ground_truth: impl IntoIterator<Item = GroundTruth>,
        cfg: &EvalConfig,
        source: &Path,
    ) -> Result<Self> {
        let mut gt = HashMap::new();
        let mut len: Option<usize> = None;
        for g in ground_truth {
            match len {
                None => len = Some(g.future.len()),
                Some(l) if l != g.future.len() => {
                    return Err(EvalError::scenario(
                        &g.scenario_id,
                        format!(
                            "future of {} steps, other scenarios have {l}; score datasets of one horizon",
                            g.future.len()
                        ),
                    ));
                }
                Some(_) => {}
            }
            let id = g.scenario_id.clone();
            if gt.insert(id.clone(), g).is_some() {
                return Err(EvalError::scenario(
                    id,
                    "scenario id appears twice in the dataset",
                ));
            }
        }
        let full = len.ok_or_else(|| EvalError::Config("the dataset has no scenario".into()))?;
        let horizon = cfg.horizon.unwrap_or(full);
        if horizon == 0 || horizon > full {
            return Err(EvalError::Config(format!(
                "horizon {horizon} must be within 1..={full} (the dataset's future length)"
            )));
        }
        if let Some(&k) = cfg.ks.iter().find(|&&k| k == 0 || k > cfg.max_k) {
            return Err(EvalError::Config(format!(
                "k = {k} must be within 1..={}",
                cfg.max_k
            )));
        }
        let specs = MetricsAccumulator::standard_specs(
            &cfg.ks,
            horizon,
            cfg.horizon_step,
            cfg.miss_threshold,
        );
        Ok(Evaluator {
            source: source.to_path_buf(),
            gt,
            seen: HashSet::new(),
            rules: PredictionRules {
                max_k: cfg.max_k,
                exact_k: cfg.exact_k,
                horizon: Some(full),
            },
            acc: MetricsAccumulator::new(specs)?,
        })
    }

    /// Checks and scores one prediction.
    pub fn add(&mut self, p: &Prediction) -> Result<()> {
        let mismatch = |m: String| EvalError::Mismatch {
            path: self.source.clone(),
            message: m,
        };
        let gt = self.gt.get(&p.scenario_id).ok_or_else(|| {
            mismatch(format!(
                "unknown scenario id `{}` (not in the dataset)",
                p.scenario_id
            ))
        })?;
        if p.track_id != gt.track_id {
            return Err(mismatch(format!(
                "scenario {}: prediction for track `{}`, but the focal track is `{}`",
                p.scenario_id, p.track_id, gt.track_id
            )));
        }
        if self.seen.contains(&p.scenario_id) {
            return Err(mismatch(format!(
                "scenario {} is predicted more than once",
                p.scenario_id
            )));
        }
        p.validate(&self.rules)?;
        self.acc
            .update(&p.trajectories, &p.probabilities, &gt.future)?;
        self.seen.insert(p.scenario_id.clone());
        Ok(())
    }

    /// The means; errors when any scenario of the dataset was not predicted.
    pub fn finish(self) -> Result<MetricsReport> {
        let mut missing: Vec<&String> = self
            .gt
            .keys()
            .filter(|id| !self.seen.contains(*id))
            .collect();
        if !missing.is_empty() {
            missing.sort();
            let n = missing.len();
            let shown: Vec<&str> = missing.iter().take(5).map(|s| s.as_str()).collect();
            return Err(EvalError::Mismatch {
                path: self.source,
                message: format!(
                    "{n} scenario(s) of the dataset have no prediction, e.g. {}",
                    shown.join(", ")
                ),
            });
        }
        self.acc.finish()
    }
}

/// Scores every prediction of `predictions` (read from `source`) against `ground_truth`.
pub fn evaluate(
    ground_truth: impl IntoIterator<Item = GroundTruth>,
    predictions: impl IntoIterator<Item = Result<Prediction>>,
    cfg: &EvalConfig,
    source: &Path,
) -> Result<MetricsReport> {
    let mut ev = Evaluator::new(ground_truth, cfg, source)?;
    for p in predictions {
        ev.add(&p?)?;
    }
    ev.finish()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A focal track driving 1 m a step along x for 30 steps (shared with `groups`' tests).
    pub(crate) fn gt(id: &str) -> GroundTruth {
        GroundTruth {
            scenario_id: id.into(),
            track_id: "focal".into(),
            future: (0..30).map(|i| [i as f64, 0.0]).collect(),
        }
    }

    /// One forecast of that track, offset `dy` m sideways.
    pub(crate) fn pred(id: &str, dy: f64) -> Prediction {
        Prediction {
            scenario_id: id.into(),
            track_id: "focal".into(),
            trajectories: vec![(0..30).map(|i| [i as f64, dy]).collect()],
            probabilities: vec![1.0],
        }
    }

    fn run(ps: Vec<Prediction>) -> Result<MetricsReport> {
        evaluate(
            vec![gt("a"), gt("b")],
            ps.into_iter().map(Ok),
            &EvalConfig::default(),
            Path::new("p.jsonl"),
        )
    }

    #[test]
    fn scores_and_reports_every_row() {
        let r = run(vec![pred("a", 1.0), pred("b", 3.0)]).unwrap();
        assert_eq!(r.num_scenarios, 2);
        // K = 1 and 6 at 30 steps, then 10 and 20 steps for each.
        assert_eq!(r.rows.len(), 6);
        let row = r.row(6, 30).unwrap();
        assert_eq!((row.min_ade, row.min_fde, row.mr), (2.0, 2.0, 0.5));
        assert!(r.row(1, 10).is_some() && r.row(6, 20).is_some());
    }

    #[test]
    fn file_level_problems_are_named() {
        let e = run(vec![pred("a", 0.0)]).unwrap_err().to_string();
        assert!(e.contains("1 scenario(s)") && e.contains(" b"), "{e}");
        let e = run(vec![pred("a", 0.0), pred("a", 0.0)])
            .unwrap_err()
            .to_string();
        assert!(e.contains("more than once"), "{e}");
        let e = run(vec![pred("zzz", 0.0)]).unwrap_err().to_string();
        assert!(e.contains("unknown scenario id `zzz`"), "{e}");
        let mut p = pred("a", 0.0);
        p.track_id = "other".into();
        let e = run(vec![p]).unwrap_err().to_string();
        assert!(e.contains("focal track is `focal`"), "{e}");
        let mut p = pred("a", 0.0);
        p.trajectories[0].pop();
        let e = run(vec![p]).unwrap_err().to_string();
        assert!(e.contains("29 steps, expected 30"), "{e}");
        let mut p = pred("a", 0.0);
        p.trajectories = vec![p.trajectories[0].clone(); 7];
        p.probabilities = vec![1.0 / 7.0; 7];
        let e = run(vec![p]).unwrap_err().to_string();
        assert!(e.contains("at most k = 6"), "{e}");
    }

    #[test]
    fn bad_configs_are_errors() {
        let cfg = EvalConfig {
            horizon: Some(31),
            ..EvalConfig::default()
        };
        assert!(Evaluator::new(vec![gt("a")], &cfg, Path::new("p")).is_err());
        let cfg = EvalConfig {
            ks: vec![7],
            ..EvalConfig::default()
        };
        assert!(Evaluator::new(vec![gt("a")], &cfg, Path::new("p")).is_err());
        assert!(Evaluator::new(vec![], &EvalConfig::default(), Path::new("p")).is_err());
        assert!(
            Evaluator::new(
                vec![gt("a"), gt("a")],
                &EvalConfig::default(),
                Path::new("p")
            )
            .is_err()
        );
        let mut short = gt("b");
        short.future.pop();
        assert!(
            Evaluator::new(vec![gt("a"), short], &EvalConfig::default(), Path::new("p")).is_err()
        );
    }
}
