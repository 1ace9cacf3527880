//! Motion-forecasting metrics exactly as the official Argoverse evaluators define them.
//!
//! Shapes: a trajectory is `[T, 2]` (`&[[f64; 2]]`, map frame, metres, one row per 10 Hz step);
//! a prediction is `K` trajectories plus `K` probabilities; the ground truth is `[T, 2]`.
//!
//! The per-scenario function [`scenario_metrics`] follows argoverse-api's
//! `eval_forecasting.get_displacement_errors_and_miss_rate` (the AV1 leaderboard):
//! 1. sort the K predictions by descending probability (stable, ties keep file order), keep the
//!    top `k`, renormalise their probabilities to sum to 1;
//! 2. truncate trajectories and ground truth to the first `horizon` steps;
//! 3. pick the kept trajectory with the smallest final displacement (first one on ties);
//!    minFDE is its FDE and minADE is *its* ADE (not the minimum ADE over trajectories);
//! 4. with `p` the renormalised probability of that trajectory:
//!    - MR: minFDE > miss threshold (1 or 0);
//!    - p-minADE / p-minFDE: `min(-ln p, -ln 0.05)` + minADE / minFDE;
//!    - p-MR: 1 on a miss, else `1 - p`;
//!    - brier-minADE / brier-minFDE: `(1 - p)^2` + minADE / minFDE.
//!
//! Differences with the Argoverse 2 evaluator (`av2.datasets.motion_forecasting.eval.metrics`):
//! AV2's brier-minFDE is also `(1 - p)^2` added to the FDE of the min-FDE trajectory, but AV2
//! always scores exactly the submitted K = 6 (no top-k pruning, its checker requires
//! probabilities summing to 1, normalisation is optional) and has no p-minADE / p-MR.
//! On a valid AV2 submission scored with `k = 6` the numbers coincide; with `k = 1` both take
//! the most probable trajectory.
//!
//! Beyond the leaderboards, [`calibration`] scores how well the top-1 probability is calibrated
//! (ECE, Brier of "the top-ranked trajectory is the best one") and how often the kept forecasts
//! collapse (all endpoints within 5 m), with the same ranking and renormalisation.

pub mod accumulator;
pub mod calibration;

pub use accumulator::{MetricsAccumulator, MetricsReport, MetricsRow};
pub use calibration::{
    CalibrationAccumulator, CalibrationBin, CalibrationReport, TopOneOutcome, top_one_outcome,
};

use crate::error::{EvalError, Result};

/// Probability floor of p-minADE / p-minFDE (`LOW_PROB_THRESHOLD_FOR_METRICS` in
/// argoverse-api): `-ln p` is capped at `-ln 0.05`.
pub const LOW_PROB_THRESHOLD: f64 = 0.05;

/// Default miss threshold of MR, metres (both Argoverse leaderboards: the protocols' own,
/// [`jalmtp_data::Protocol::miss_threshold_m`]).
pub const DEFAULT_MISS_THRESHOLD: f64 = jalmtp_data::Protocol::Av1.miss_threshold_m();

/// Average displacement error `1/T * sum_t ||pred_t - gt_t||` over the common length `T` of
/// the two `[T, 2]` trajectories (0 for empty input).
pub fn ade(pred: &[[f64; 2]], gt: &[[f64; 2]]) -> f64 {
    let n = pred.len().min(gt.len());
    if n == 0 {
        return 0.0;
    }
    pred.iter()
        .zip(gt)
        .map(|(p, g)| (p[0] - g[0]).hypot(p[1] - g[1]))
        .sum::<f64>()
        / n as f64
}

/// Final displacement error `||pred_{T-1} - gt_{T-1}||` at the last common step of two
/// `[T, 2]` trajectories (0 for empty input).
pub fn fde(pred: &[[f64; 2]], gt: &[[f64; 2]]) -> f64 {
    let n = pred.len().min(gt.len());
    if n == 0 {
        return 0.0;
    }
    let (p, g) = (pred[n - 1], gt[n - 1]);
    (p[0] - g[0]).hypot(p[1] - g[1])
}

/// Whether a trajectory misses: its FDE is strictly above `miss_threshold` metres.
pub fn is_miss(pred: &[[f64; 2]], gt: &[[f64; 2]], miss_threshold: f64) -> bool {
    fde(pred, gt) > miss_threshold
}

/// Brier score of one trajectory assumed to be the true one: `(1 - p)^2`.
pub fn brier_score(p: f64) -> f64 {
    (1.0 - p) * (1.0 - p)
}

/// The probability penalty of p-minADE / p-minFDE: `min(-ln p, -ln 0.05)`.
pub fn prob_penalty(p: f64) -> f64 {
    (-p.ln()).min(-LOW_PROB_THRESHOLD.ln())
}

/// Every metric of one scenario (see the module docs for the definitions).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ScenarioMetrics {
    /// ADE of the min-FDE trajectory, metres.
    pub min_ade: f64,
    /// Smallest FDE among the kept trajectories, metres.
    pub min_fde: f64,
    /// 1 when minFDE is above the miss threshold, else 0.
    pub miss: f64,
    /// `min(-ln p, -ln 0.05) + minADE`.
    pub p_min_ade: f64,
    /// `min(-ln p, -ln 0.05) + minFDE`.
    pub p_min_fde: f64,
    /// 1 on a miss, else `1 - p`.
    pub p_miss: f64,
    /// `(1 - p)^2 + minADE`.
    pub brier_min_ade: f64,
    /// `(1 - p)^2 + minFDE`.
    pub brier_min_fde: f64,
    /// Index (into the caller's trajectory list) of the min-FDE trajectory.
    pub best_index: usize,
    /// Renormalised probability `p` of the min-FDE trajectory.
    pub best_probability: f64,
}

/// Which metric variant: how many guesses, up to which step, with which miss threshold.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MetricSpec {
    /// Number of guesses `k` kept (top-k by probability), at least 1.
    pub k: usize,
    /// Number of future steps scored, at least 1.
    pub horizon: usize,
    /// Miss threshold, metres.
    pub miss_threshold: f64,
}

/// Indices of the top `k` trajectories by descending probability (stable: ties keep input
/// order, as `np.argsort(-p, kind="stable")`), and their probabilities renormalised to sum
/// to 1. Errors if `k = 0`, on an empty list, or when the kept probabilities sum to 0 or are
/// not finite.
pub fn top_k(probabilities: &[f64], k: usize) -> Result<(Vec<usize>, Vec<f64>)> {
    if k == 0 {
        return Err(EvalError::Config("k must be at least 1".into()));
    }
    if probabilities.is_empty() {
        return Err(EvalError::Config("no trajectories to score".into()));
    }
    let mut idx: Vec<usize> = (0..probabilities.len()).collect();
    // total_cmp gives a total order; NaN never gets here after validation, but must not panic.
    idx.sort_by(|&a, &b| probabilities[b].total_cmp(&probabilities[a]));
    idx.truncate(k);
    let sum: f64 = idx.iter().map(|&i| probabilities[i]).sum();
    if !(sum.is_finite() && sum > 0.0) {
        return Err(EvalError::Config(format!(
            "top-{k} probabilities sum to {sum}, cannot renormalise"
        )));
    }
    let probs = idx.iter().map(|&i| probabilities[i] / sum).collect();
    Ok((idx, probs))
}

/// ADE over the steps where `valid` is true (all steps when `None`): the mean displacement of
/// the observed ground truth, for training data whose future has gaps (0 when none is valid).
pub fn ade_where(pred: &[[f64; 2]], gt: &[[f64; 2]], valid: Option<&[bool]>) -> f64 {
    let Some(valid) = valid else {
        return ade(pred, gt);
    };
    let (mut sum, mut n) = (0.0, 0usize);
    for ((p, g), _) in pred.iter().zip(gt).zip(valid).filter(|(_, v)| **v) {
        sum += (p[0] - g[0]).hypot(p[1] - g[1]);
        n += 1;
    }
    if n == 0 { 0.0 } else { sum / n as f64 }
}

/// Scores one scenario: `trajectories` is `[K, T, 2]`, `probabilities` `[K]`, `gt` `[T_gt, 2]`.
/// Every trajectory and the ground truth must have at least `spec.horizon` steps (error
/// otherwise: a short prediction is never silently scored on fewer steps).
pub fn scenario_metrics(
    trajectories: &[Vec<[f64; 2]>],
    probabilities: &[f64],
    gt: &[[f64; 2]],
    spec: &MetricSpec,
) -> Result<ScenarioMetrics> {
    scenario_metrics_where(trajectories, probabilities, gt, None, spec)
}

/// [`scenario_metrics`] with a ground truth observed only where `valid` is true (`[T_gt]`):
/// the ADEs average the valid steps, the final step must be valid (training validation, whose
/// futures have gaps). `None` is [`scenario_metrics`].
pub fn scenario_metrics_where(
    trajectories: &[Vec<[f64; 2]>],
    probabilities: &[f64],
    gt: &[[f64; 2]],
    valid: Option<&[bool]>,
    spec: &MetricSpec,
) -> Result<ScenarioMetrics> {
    if let Some(v) = valid
        && spec.horizon > 0
        && (v.len() < spec.horizon || !v[spec.horizon - 1])
    {
        return Err(EvalError::Config(
            "the ground truth's final step is not valid".into(),
        ));
    }
    check_inputs(trajectories, probabilities, gt, spec.horizon)?;
    let (kept, probs) = top_k(probabilities, spec.k)?;
    let h = spec.horizon;
    let gt = &gt[..h];
    // All FDEs NaN cannot happen on validated input; the first is kept so nothing panics.
    let (best, min_fde) = best_by_fde(trajectories, &kept, gt);
    let best_index = kept[best];
    let min_ade = ade_where(&trajectories[best_index][..h], gt, valid.map(|v| &v[..h]));
    let p = probs[best];
    let missed = min_fde > spec.miss_threshold;
    Ok(ScenarioMetrics {
        min_ade,
        min_fde,
        miss: if missed { 1.0 } else { 0.0 },
        p_min_ade: prob_penalty(p) + min_ade,
        p_min_fde: prob_penalty(p) + min_fde,
        p_miss: if missed { 1.0 } else { 1.0 - p },
        brier_min_ade: brier_score(p) + min_ade,
        brier_min_fde: brier_score(p) + min_fde,
        best_index,
        best_probability: p,
    })
}

/// The checks every per-scenario score makes before indexing: a horizon of at least one step,
/// one probability per trajectory, and the ground truth and every trajectory at least
/// `horizon` steps long.
pub(crate) fn check_inputs(
    trajectories: &[Vec<[f64; 2]>],
    probabilities: &[f64],
    gt: &[[f64; 2]],
    horizon: usize,
) -> Result<()> {
    if horizon == 0 {
        return Err(EvalError::Config("horizon must be at least 1 step".into()));
    }
    if trajectories.len() != probabilities.len() {
        return Err(EvalError::Config(format!(
            "{} trajectories but {} probabilities",
            trajectories.len(),
            probabilities.len()
        )));
    }
    if gt.len() < horizon {
        return Err(EvalError::Config(format!(
            "ground truth has {} steps, horizon is {horizon}",
            gt.len()
        )));
    }
    if let Some(t) = trajectories.iter().find(|t| t.len() < horizon) {
        return Err(EvalError::Config(format!(
            "a trajectory has {} steps, horizon is {horizon}",
            t.len()
        )));
    }
    Ok(())
}

/// The rank `j` within `kept` of the forecast with the smallest final displacement over
/// `gt`'s length, and that displacement. Strictly smaller wins, so ties go to the first in
/// rank order (argoverse-api's `np.argmin`); with every FDE NaN it is rank 0 and infinity.
pub(crate) fn best_by_fde(
    trajectories: &[Vec<[f64; 2]>],
    kept: &[usize],
    gt: &[[f64; 2]],
) -> (usize, f64) {
    let h = gt.len();
    let mut best = 0;
    let mut min_fde = f64::INFINITY;
    for (j, &i) in kept.iter().enumerate() {
        let f = fde(&trajectories[i][..h], gt);
        if f < min_fde {
            min_fde = f;
            best = j;
        }
    }
    (best, min_fde)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: usize, f: impl Fn(usize) -> [f64; 2]) -> Vec<[f64; 2]> {
        (0..n).map(f).collect()
    }

    fn spec(k: usize, horizon: usize) -> MetricSpec {
        MetricSpec {
            k,
            horizon,
            miss_threshold: 2.0,
        }
    }

    #[test]
    fn ade_fde_by_hand() {
        let gt = line(4, |i| [i as f64, 0.0]);
        // Offset by (3, 4): every step is 5 m off.
        let p = line(4, |i| [i as f64 + 3.0, 4.0]);
        assert_eq!(ade(&p, &gt), 5.0);
        assert_eq!(fde(&p, &gt), 5.0);
        // Errors 0, 1, 2, 3 along y: ADE 1.5, FDE 3.
        let q = line(4, |i| [i as f64, i as f64]);
        assert_eq!(ade(&q, &gt), 1.5);
        assert_eq!(fde(&q, &gt), 3.0);
        assert!(is_miss(&q, &gt, 2.0));
        assert!(
            !is_miss(&q, &gt, 3.0),
            "a miss is strictly above the threshold"
        );
    }

    #[test]
    fn min_ade_belongs_to_the_min_fde_trajectory() {
        // A: perfect until the end, final error 3 (ADE 0.75). B: 2.5 m off everywhere (ADE 2.5,
        // FDE 2.5). minFDE picks B, so minADE is 2.5 even though A has the smaller ADE.
        let gt = line(4, |i| [i as f64, 0.0]);
        let mut a = gt.clone();
        a[3] = [3.0, 3.0];
        let b = line(4, |i| [i as f64, 2.5]);
        let m = scenario_metrics(&[a, b], &[0.5, 0.5], &gt, &spec(6, 4)).unwrap();
        assert_eq!(m.best_index, 1);
        assert_eq!(m.min_fde, 2.5);
        assert_eq!(m.min_ade, 2.5);
        assert_eq!(m.miss, 1.0);
        assert_eq!(m.p_miss, 1.0);
        assert!((m.p_min_fde - (2.5 + 2f64.ln())).abs() < 1e-12);
        assert!((m.brier_min_fde - 2.75).abs() < 1e-12);
    }

    #[test]
    fn top_k_sorts_prunes_and_renormalises() {
        // Probabilities out of order; top-2 keeps indices 2 (0.4) and 0 (0.3), renormalised to
        // 4/7 and 3/7. The best trajectory by FDE (index 1, p 0.2) is pruned away.
        let gt = line(3, |_| [0.0, 0.0]);
        let trajs = vec![
            line(3, |_| [1.0, 0.0]),
            line(3, |_| [0.0, 0.0]),
            line(3, |_| [1.5, 0.0]),
            line(3, |_| [9.0, 0.0]),
        ];
        let probs = [0.3, 0.2, 0.4, 0.1];
        let m = scenario_metrics(&trajs, &probs, &gt, &spec(2, 3)).unwrap();
        assert_eq!(m.best_index, 0);
        assert_eq!(m.min_fde, 1.0);
        assert!((m.best_probability - 3.0 / 7.0).abs() < 1e-12);
        assert!((m.p_miss - 4.0 / 7.0).abs() < 1e-12);
        assert!((m.brier_min_ade - (1.0 + (4.0f64 / 7.0).powi(2))).abs() < 1e-12);
        // k = 1 keeps only the most probable one.
        let m1 = scenario_metrics(&trajs, &probs, &gt, &spec(1, 3)).unwrap();
        assert_eq!(m1.best_index, 2);
        assert_eq!(m1.best_probability, 1.0);
        assert_eq!(m1.p_min_ade, 1.5, "p = 1 adds nothing");
        // k = 6 with 4 trajectories keeps all of them and finds index 1.
        let m6 = scenario_metrics(&trajs, &probs, &gt, &spec(6, 3)).unwrap();
        assert_eq!(m6.best_index, 1);
        assert_eq!(m6.min_fde, 0.0);
        // Ties keep file order (stable sort).
        let (idx, p) = top_k(&[0.25, 0.25, 0.5], 2).unwrap();
        assert_eq!(idx, vec![2, 0]);
        assert!((p[0] - 2.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn low_probability_penalty_is_capped() {
        let gt = line(2, |_| [0.0, 0.0]);
        let trajs = vec![line(2, |_| [0.0, 0.0]), line(2, |_| [5.0, 0.0])];
        // The hit has p = 0.01: -ln 0.01 = 4.6 is capped at -ln 0.05 = 2.996.
        let m = scenario_metrics(&trajs, &[0.01, 0.99], &gt, &spec(6, 2)).unwrap();
        assert_eq!(m.best_index, 0);
        assert!((m.p_min_fde - (-(0.05f64).ln())).abs() < 1e-12);
        assert!((m.p_miss - 0.99).abs() < 1e-12);
        assert!((m.brier_min_fde - 0.99f64 * 0.99).abs() < 1e-12);
        // p = 0 exactly is capped too, not infinite.
        let m0 = scenario_metrics(&trajs, &[0.0, 1.0], &gt, &spec(6, 2)).unwrap();
        assert!(m0.p_min_fde.is_finite());
    }

    #[test]
    fn horizon_truncates_both_sides() {
        // Error grows 1 m per step; at horizon 2 the FDE is 1 (steps 0, 1), ADE 0.5.
        let gt = line(5, |_| [0.0, 0.0]);
        let p = line(5, |i| [i as f64, 0.0]);
        let m = scenario_metrics(std::slice::from_ref(&p), &[1.0], &gt, &spec(1, 2)).unwrap();
        assert_eq!((m.min_ade, m.min_fde, m.miss), (0.5, 1.0, 0.0));
        let full = scenario_metrics(&[p], &[1.0], &gt, &spec(1, 5)).unwrap();
        assert_eq!((full.min_ade, full.min_fde, full.miss), (2.0, 4.0, 1.0));
    }

    #[test]
    fn bad_arguments_are_errors() {
        let gt = line(3, |_| [0.0, 0.0]);
        let t = vec![line(3, |_| [0.0, 0.0])];
        assert!(scenario_metrics(&t, &[1.0], &gt, &spec(0, 3)).is_err());
        assert!(scenario_metrics(&t, &[1.0], &gt, &spec(1, 0)).is_err());
        assert!(scenario_metrics(&t, &[1.0], &gt, &spec(1, 4)).is_err());
        assert!(scenario_metrics(&t, &[0.5, 0.5], &gt, &spec(1, 3)).is_err());
        assert!(scenario_metrics(&t, &[0.0], &gt, &spec(1, 3)).is_err());
        assert!(scenario_metrics(&[], &[], &gt, &spec(1, 3)).is_err());
        let short = vec![line(2, |_| [0.0, 0.0])];
        assert!(scenario_metrics(&short, &[1.0], &gt, &spec(1, 3)).is_err());
    }
}
