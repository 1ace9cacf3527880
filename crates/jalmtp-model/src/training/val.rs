//! Validation metrics during training, computed on top-K predictions in the agent frame
//! (distances are invariant under the rigid map <-> agent transform, so they equal the
//! map-frame metrics) by `jalmtp_eval::metrics`, so training and `jalmtp eval` share one
//! definition (argoverse-api `eval_forecasting.py`):
//!
//! - minFDE_K: the smallest endpoint error over the first K modes (modes sorted by probability);
//!   minADE_K: the average displacement of THAT mode (not the smallest ADE);
//! - K = 1 is the most probable mode;
//! - MR_K: share of scenarios whose minFDE_K exceeds the miss threshold (2.0 m);
//! - brier-minFDE_K: minFDE_K + (1 - p)^2, p the renormalised probability of the min-FDE mode.
//!
//! Scenarios whose ground truth is not valid at the last step are not scored (counted in
//! `unscored`).

use jalmtp_eval::metrics::{DEFAULT_MISS_THRESHOLD, MetricSpec, scenario_metrics_where};

/// Top-K predictions of a batch with their ground truth, agent frame: what a training task
/// hands the validation (the network's own top K, as tensors, is `network::Selected`).
#[derive(Debug, Clone, PartialEq)]
pub struct ValPredictions {
    /// Scenarios `B`.
    pub batch_size: usize,
    /// Modes `K`.
    pub k: usize,
    /// Steps `T_f`.
    pub horizon: usize,
    /// `[B, K, T_f, 2]`.
    pub trajectories: Vec<f32>,
    /// `[B, K]`, each row sums to 1.
    pub probabilities: Vec<f32>,
    /// Ground truth `[B, T_f, 2]`.
    pub future: Vec<f32>,
    /// Ground-truth validity `[B, T_f]`.
    pub future_mask: Vec<f32>,
}

/// Averaged validation metrics.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ValMetrics {
    /// minADE at K = 1, metres.
    pub min_ade1: f64,
    /// minFDE at K = 1, metres.
    pub min_fde1: f64,
    /// minADE at K = 6, metres.
    pub min_ade6: f64,
    /// minFDE at K = 6, metres.
    pub min_fde6: f64,
    /// Miss rate at K = 6.
    pub mr6: f64,
    /// brier-minFDE at K = 6, metres.
    pub brier_min_fde6: f64,
    /// Scenarios scored.
    pub scored: usize,
    /// Scenarios without a valid final ground-truth step (not scored).
    pub unscored: usize,
}

/// Streaming accumulator of [`ValMetrics`].
#[derive(Debug, Clone, Default)]
pub struct ValAccumulator {
    sums: [f64; 6],
    scored: usize,
    unscored: usize,
    miss_threshold: f64,
}

impl ValAccumulator {
    /// An empty accumulator with the Argoverse miss threshold of 2.0 m.
    pub fn new() -> Self {
        ValAccumulator {
            miss_threshold: DEFAULT_MISS_THRESHOLD,
            ..Default::default()
        }
    }

    /// Adds the scenarios of one batch, scored by `jalmtp_eval::metrics` (the evaluator's
    /// definitions) at K = 1 and K = 6 over the whole horizon.
    pub fn update(&mut self, p: &ValPredictions) {
        let (k, t) = (p.k, p.horizon);
        let xy = |v: &[f32]| -> Vec<[f64; 2]> {
            v.chunks_exact(2)
                .map(|c| [f64::from(c[0]), f64::from(c[1])])
                .collect()
        };
        for b in 0..p.batch_size {
            let valid: Vec<bool> = p.future_mask[b * t..(b + 1) * t]
                .iter()
                .map(|m| *m > 0.0)
                .collect();
            if t == 0 || !valid[t - 1] {
                self.unscored += 1;
                continue;
            }
            let gt = xy(&p.future[b * t * 2..(b + 1) * t * 2]);
            let trajectories: Vec<Vec<[f64; 2]>> = (0..k)
                .map(|m| xy(&p.trajectories[(b * k + m) * t * 2..(b * k + m + 1) * t * 2]))
                .collect();
            let probs: Vec<f64> = p.probabilities[b * k..(b + 1) * k]
                .iter()
                .map(|&x| f64::from(x))
                .collect();
            let score = |kk: usize| {
                let spec = MetricSpec {
                    k: kk,
                    horizon: t,
                    miss_threshold: self.miss_threshold,
                };
                scenario_metrics_where(&trajectories, &probs, &gt, Some(&valid), &spec)
            };
            let (one, six) = match (score(1), score(6)) {
                (Ok(one), Ok(six)) => (one, six),
                (Err(e), _) | (_, Err(e)) => {
                    // Probabilities that do not renormalise (all 0 or NaN): not scorable.
                    tracing::warn!(error = %e, "validation scenario not scored");
                    self.unscored += 1;
                    continue;
                }
            };
            self.sums[0] += one.min_ade;
            self.sums[1] += one.min_fde;
            self.sums[2] += six.min_ade;
            self.sums[3] += six.min_fde;
            self.sums[4] += six.miss;
            self.sums[5] += six.brier_min_fde;
            self.scored += 1;
        }
    }

    /// The averages (`None` when no scenario was scored).
    pub fn finish(&self) -> Option<ValMetrics> {
        if self.scored == 0 {
            return None;
        }
        let n = self.scored as f64;
        Some(ValMetrics {
            min_ade1: self.sums[0] / n,
            min_fde1: self.sums[1] / n,
            min_ade6: self.sums[2] / n,
            min_fde6: self.sums[3] / n,
            mr6: self.sums[4] / n,
            brier_min_fde6: self.sums[5] / n,
            scored: self.scored,
            unscored: self.unscored,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One scenario, 2 modes, 2 steps; GT (1,0),(2,0).
    /// mode 0 (p 0.7): (1,1),(2,1): ADE 1, FDE 1. mode 1 (p 0.3): (1,0),(2,3): ADE 1.5, FDE 3.
    #[test]
    fn hand_computed_case() {
        let p = ValPredictions {
            batch_size: 1,
            k: 2,
            horizon: 2,
            trajectories: vec![1., 1., 2., 1., 1., 0., 2., 3.],
            probabilities: vec![0.7, 0.3],
            future: vec![1., 0., 2., 0.],
            future_mask: vec![1., 1.],
        };
        let mut acc = ValAccumulator::new();
        acc.update(&p);
        let m = acc.finish().unwrap();
        assert!((m.min_ade1 - 1.0).abs() < 1e-9);
        assert!((m.min_fde1 - 1.0).abs() < 1e-9);
        assert!((m.min_fde6 - 1.0).abs() < 1e-9);
        assert!((m.min_ade6 - 1.0).abs() < 1e-9);
        assert_eq!(m.mr6, 0.0);
        assert!((m.brier_min_fde6 - (1.0 + 0.09)).abs() < 1e-6);
        // minADE_K is the ADE of the min-FDE mode, not the smallest ADE: swap probabilities so
        // K = 1 is mode 1 (ADE 1.5, FDE 3: a miss at K = 1, not at K = 6).
        let mut q = p.clone();
        q.probabilities = vec![0.2, 0.8];
        let mut acc = ValAccumulator::new();
        acc.update(&q);
        let m = acc.finish().unwrap();
        assert!((m.min_ade1 - 1.5).abs() < 1e-9 && (m.min_fde1 - 3.0).abs() < 1e-9);
        assert!((m.min_fde6 - 1.0).abs() < 1e-9);
        assert!((m.brier_min_fde6 - (1.0 + 0.64)).abs() < 1e-6);
    }

    #[test]
    fn invalid_final_step_is_unscored() {
        let p = ValPredictions {
            batch_size: 1,
            k: 1,
            horizon: 2,
            trajectories: vec![0.; 4],
            probabilities: vec![1.0],
            future: vec![0.; 4],
            future_mask: vec![1., 0.],
        };
        let mut acc = ValAccumulator::new();
        acc.update(&p);
        assert!(acc.finish().is_none());
        assert_eq!(acc.unscored, 1);
    }
}
