//! Calibration of the top-1 probability and mode collapse, per scenario and streamed.
//!
//! For one metric variant ([`MetricSpec`]: `k` kept, `horizon` steps scored) each scenario gives:
//! - `p1`: the renormalised probability of the top-ranked trajectory, exactly as the Argoverse
//!   metrics see it ([`top_k`]: sort by descending probability, stable; keep `k`; divide by the
//!   kept sum);
//! - the event "the top-ranked trajectory is the best one": among the kept trajectories, the one
//!   with the smallest FDE at step `horizon` (the trajectory minFDE picks, first in rank order on
//!   ties) is the top-ranked one;
//! - the endpoint spread: the largest distance between two kept trajectories' positions at step
//!   `horizon` (0 with a single trajectory).
//!
//! Over a data set ([`CalibrationAccumulator`]):
//! - ECE, 10 equal-width bins on [0, 1] (bin `i` holds `i/10 <= p1 < (i+1)/10`, the last one
//!   also `p1 = 1`): `sum_bins n_bin / n * |mean p1 in bin - share of events in bin|`;
//! - top-1 Brier score: `mean (p1 - 1[event])^2`;
//! - collapse share: the share of scenarios whose endpoint spread is at most 5 m (all kept
//!   endpoints within 5 m of each other; a single-trajectory forecast counts as collapsed).
//!
//! With K = 6 renormalised probabilities `p1 >= 1/6`, so the lowest bin stays empty.

use crate::error::{EvalError, Result};
use crate::metrics::{MetricSpec, best_by_fde, check_inputs, top_k};

/// Number of equal-width ECE bins on [0, 1].
pub const CALIBRATION_BINS: usize = 10;

/// Endpoint spread at or below which a forecast counts as collapsed, metres.
pub const COLLAPSE_RADIUS: f64 = 5.0;

/// The calibration quantities of one scenario (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TopOneOutcome {
    /// Renormalised probability of the top-ranked kept trajectory.
    pub p1: f64,
    /// Whether the top-ranked trajectory is the min-FDE one.
    pub hit: bool,
    /// Largest distance between two kept endpoints at the scored horizon, metres.
    pub endpoint_spread: f64,
}

/// Largest pairwise distance between `points` (0 for fewer than two).
pub fn max_pairwise_distance(points: &[[f64; 2]]) -> f64 {
    let mut best = 0.0f64;
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            best = best.max((a[0] - b[0]).hypot(a[1] - b[1]));
        }
    }
    best
}

/// Bin of `p` among [`CALIBRATION_BINS`] equal-width bins on [0, 1] (values outside clamp to
/// the end bins; validated predictions never have them).
pub fn calibration_bin(p: f64) -> usize {
    let b = (p * CALIBRATION_BINS as f64).floor();
    if b.is_nan() || b < 0.0 {
        0
    } else {
        (b as usize).min(CALIBRATION_BINS - 1)
    }
}

/// Scores one scenario: `trajectories` `[K, T, 2]`, `probabilities` `[K]`, `gt` `[T_gt, 2]`,
/// each with at least `spec.horizon` steps (the same checks as
/// [`scenario_metrics`](crate::metrics::scenario_metrics)).
pub fn top_one_outcome(
    trajectories: &[Vec<[f64; 2]>],
    probabilities: &[f64],
    gt: &[[f64; 2]],
    spec: &MetricSpec,
) -> Result<TopOneOutcome> {
    let h = spec.horizon;
    check_inputs(trajectories, probabilities, gt, h)?;
    let (kept, probs) = top_k(probabilities, spec.k)?;
    // Same rule as minFDE: ties go to the first in rank order.
    let (best, _) = best_by_fde(trajectories, &kept, &gt[..h]);
    let endpoints: Vec<[f64; 2]> = kept.iter().map(|&i| trajectories[i][h - 1]).collect();
    Ok(TopOneOutcome {
        p1: probs[0],
        hit: best == 0,
        endpoint_spread: max_pairwise_distance(&endpoints),
    })
}

/// Running sums of one bin.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct BinSums {
    n: usize,
    sum_p: f64,
    hits: usize,
}

/// One reliability bin of a [`CalibrationReport`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CalibrationBin {
    /// Lower edge (inclusive).
    pub lo: f64,
    /// Upper edge (exclusive, inclusive for the last bin).
    pub hi: f64,
    /// Scenarios whose `p1` falls in the bin.
    pub count: usize,
    /// Mean `p1` of those scenarios; `None` for an empty bin.
    pub mean_p: Option<f64>,
    /// Share of them whose top-ranked trajectory is the best one; `None` for an empty bin.
    pub observed: Option<f64>,
}

/// Top-1 calibration and collapse over all scenarios of one metric variant.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CalibrationReport {
    /// Trajectories kept (top-k by probability).
    pub k: usize,
    /// Steps scored (the endpoints and FDEs are taken at this step).
    pub horizon_steps: usize,
    /// Steps scored, in seconds at 10 Hz.
    pub horizon_s: f64,
    /// Scenarios scored.
    pub count: usize,
    /// Expected calibration error of `p1`, 10 equal-width bins.
    pub ece: f64,
    /// Mean `(p1 - 1[top-ranked is best])^2`.
    pub top1_brier: f64,
    /// Share of scenarios whose top-ranked trajectory is the best one.
    pub top1_accuracy: f64,
    /// Mean `p1`.
    pub mean_top1_probability: f64,
    /// Collapse radius, metres.
    pub collapse_radius_m: f64,
    /// Share of scenarios whose kept endpoints all lie within the collapse radius.
    pub collapse_share: f64,
    /// The reliability table, [`CALIBRATION_BINS`] bins from 0 to 1.
    pub bins: Vec<CalibrationBin>,
}

/// Streaming, mergeable accumulator of [`TopOneOutcome`]s for one metric variant.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationAccumulator {
    spec: MetricSpec,
    bins: [BinSums; CALIBRATION_BINS],
    n: usize,
    brier: f64,
    collapsed: usize,
}

impl CalibrationAccumulator {
    /// An empty accumulator scoring `spec` (its miss threshold is not used).
    pub fn new(spec: MetricSpec) -> Result<Self> {
        if spec.k == 0 || spec.horizon == 0 {
            return Err(EvalError::Config(format!(
                "k = {} and horizon = {} must both be at least 1",
                spec.k, spec.horizon
            )));
        }
        Ok(CalibrationAccumulator {
            spec,
            bins: [BinSums::default(); CALIBRATION_BINS],
            n: 0,
            brier: 0.0,
            collapsed: 0,
        })
    }

    /// The variant scored.
    pub fn spec(&self) -> &MetricSpec {
        &self.spec
    }

    /// Number of scenarios added.
    pub fn count(&self) -> usize {
        self.n
    }

    /// Scores one scenario (see [`top_one_outcome`]) and adds it; on error nothing is added.
    pub fn update(
        &mut self,
        trajectories: &[Vec<[f64; 2]>],
        probabilities: &[f64],
        gt: &[[f64; 2]],
    ) -> Result<()> {
        let o = top_one_outcome(trajectories, probabilities, gt, &self.spec)?;
        self.add(&o);
        Ok(())
    }

    /// Adds one already scored scenario.
    pub fn add(&mut self, o: &TopOneOutcome) {
        let b = &mut self.bins[calibration_bin(o.p1)];
        b.n += 1;
        b.sum_p += o.p1;
        let y = if o.hit { 1.0 } else { 0.0 };
        if o.hit {
            b.hits += 1;
        }
        self.n += 1;
        self.brier += (o.p1 - y) * (o.p1 - y);
        if o.endpoint_spread <= COLLAPSE_RADIUS {
            self.collapsed += 1;
        }
    }

    /// Adds the sums of another accumulator of the same variant.
    pub fn merge(&mut self, other: &CalibrationAccumulator) -> Result<()> {
        if (self.spec.k, self.spec.horizon) != (other.spec.k, other.spec.horizon) {
            return Err(EvalError::Config(
                "cannot merge calibration accumulators of different variants".into(),
            ));
        }
        for (a, b) in self.bins.iter_mut().zip(&other.bins) {
            a.n += b.n;
            a.sum_p += b.sum_p;
            a.hits += b.hits;
        }
        self.n += other.n;
        self.brier += other.brier;
        self.collapsed += other.collapsed;
        Ok(())
    }

    /// The report. Errors when no scenario was added.
    pub fn finish(&self) -> Result<CalibrationReport> {
        if self.n == 0 {
            return Err(EvalError::Config("no scenario was scored".into()));
        }
        let n = self.n as f64;
        let mut ece = 0.0;
        let mut sum_p = 0.0;
        let mut hits = 0usize;
        let bins = self
            .bins
            .iter()
            .enumerate()
            .map(|(i, b)| {
                sum_p += b.sum_p;
                hits += b.hits;
                let (mean_p, observed) = if b.n == 0 {
                    (None, None)
                } else {
                    let m = b.sum_p / b.n as f64;
                    let o = b.hits as f64 / b.n as f64;
                    ece += b.n as f64 / n * (m - o).abs();
                    (Some(m), Some(o))
                };
                CalibrationBin {
                    lo: i as f64 / CALIBRATION_BINS as f64,
                    hi: (i + 1) as f64 / CALIBRATION_BINS as f64,
                    count: b.n,
                    mean_p,
                    observed,
                }
            })
            .collect();
        Ok(CalibrationReport {
            k: self.spec.k,
            horizon_steps: self.spec.horizon,
            horizon_s: jalmtp_data::time::seconds(self.spec.horizon),
            count: self.n,
            ece,
            top1_brier: self.brier / n,
            top1_accuracy: hits as f64 / n,
            mean_top1_probability: sum_p / n,
            collapse_radius_m: COLLAPSE_RADIUS,
            collapse_share: self.collapsed as f64 / n,
            bins,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(k: usize, horizon: usize) -> MetricSpec {
        MetricSpec {
            k,
            horizon,
            miss_threshold: 2.0,
        }
    }

    fn outcome(p1: f64, hit: bool) -> TopOneOutcome {
        TopOneOutcome {
            p1,
            hit,
            endpoint_spread: 10.0,
        }
    }

    fn acc() -> CalibrationAccumulator {
        CalibrationAccumulator::new(spec(6, 3)).unwrap()
    }

    #[test]
    fn perfectly_calibrated_set_has_zero_ece() {
        // Bin [0.2, 0.3): p1 = 0.25, one hit in four. Bin [0.7, 0.8): p1 = 0.75, three in four.
        let mut a = acc();
        for i in 0..4 {
            a.add(&outcome(0.25, i == 0));
            a.add(&outcome(0.75, i != 0));
        }
        let r = a.finish().unwrap();
        assert!(r.ece.abs() < 1e-12, "{}", r.ece);
        assert_eq!(r.count, 8);
        assert_eq!(r.bins.len(), CALIBRATION_BINS);
        assert_eq!((r.bins[2].count, r.bins[7].count), (4, 4));
        assert_eq!(r.bins[2].observed, Some(0.25));
        assert_eq!(r.bins[7].mean_p, Some(0.75));
        assert_eq!(r.bins[0].mean_p, None);
        assert_eq!(r.bins[0].count, 0);
        assert!((r.bins[3].lo - 0.3).abs() < 1e-12 && (r.bins[3].hi - 0.4).abs() < 1e-12);
        // Brier: 0.25 -> 1 * 0.75^2 + 3 * 0.25^2, the same for 0.75; over 8: 0.1875.
        assert!((r.top1_brier - 0.1875).abs() < 1e-12, "{}", r.top1_brier);
        assert_eq!(r.top1_accuracy, 0.5);
        assert_eq!(r.mean_top1_probability, 0.5);
    }

    #[test]
    fn over_confident_set_by_hand() {
        // Six scenarios at p1 = 0.9 with three hits (gap 0.4), four at p1 = 0.5 with one hit
        // (gap 0.25): ECE = 0.6 * 0.4 + 0.4 * 0.25 = 0.34.
        let mut a = acc();
        for i in 0..6 {
            a.add(&outcome(0.9, i < 3));
        }
        for i in 0..4 {
            a.add(&outcome(0.5, i < 1));
        }
        let r = a.finish().unwrap();
        assert!((r.ece - 0.34).abs() < 1e-12, "{}", r.ece);
        // Brier: 3 * 0.01 + 3 * 0.81 + 1 * 0.25 + 3 * 0.25 = 3.46, over 10.
        assert!((r.top1_brier - 0.346).abs() < 1e-12, "{}", r.top1_brier);
        assert_eq!(r.bins[9].count, 6);
        assert_eq!(r.bins[5].count, 4);
        assert_eq!(r.bins[5].observed, Some(0.25));
    }

    #[test]
    fn bin_edges() {
        assert_eq!(calibration_bin(0.0), 0);
        assert_eq!(calibration_bin(0.099), 0);
        assert_eq!(calibration_bin(0.1), 1);
        assert_eq!(calibration_bin(1.0 / 6.0), 1);
        assert_eq!(calibration_bin(0.95), 9);
        assert_eq!(calibration_bin(1.0), 9, "p1 = 1 is in the last bin");
        assert_eq!(calibration_bin(f64::NAN), 0);
    }

    /// Six two-step trajectories: five end within 4 cm of the origin, the sixth at `(last_x, 0)`.
    fn fan(last_x: f64) -> Vec<Vec<[f64; 2]>> {
        let mut t: Vec<Vec<[f64; 2]>> = (0..5)
            .map(|i| vec![[0.0, 0.0], [0.0, i as f64 * 0.01]])
            .collect();
        t.push(vec![[0.0, 0.0], [last_x, 0.0]]);
        t
    }

    #[test]
    fn collapse_at_the_five_metre_radius() {
        let gt = vec![[0.0, 0.0], [0.0, 0.0]];
        let probs = [0.3, 0.2, 0.2, 0.1, 0.1, 0.1];
        let mut a = CalibrationAccumulator::new(spec(6, 2)).unwrap();
        // Spread = hypot(4.9, 0.04) = 4.9002: within 5 m; hypot(5.1, 0.04): beyond.
        let o = top_one_outcome(&fan(4.9), &probs, &gt, &spec(6, 2)).unwrap();
        assert!((o.endpoint_spread - 4.9f64.hypot(0.04)).abs() < 1e-12);
        assert!(o.endpoint_spread <= COLLAPSE_RADIUS);
        let o = top_one_outcome(&fan(5.1), &probs, &gt, &spec(6, 2)).unwrap();
        assert!(o.endpoint_spread > COLLAPSE_RADIUS);
        a.update(&fan(4.9), &probs, &gt).unwrap();
        a.update(&fan(5.1), &probs, &gt).unwrap();
        let r = a.finish().unwrap();
        assert_eq!(r.collapse_share, 0.5);
        assert_eq!(r.collapse_radius_m, 5.0);
        // A single trajectory has no spread: collapsed.
        assert_eq!(max_pairwise_distance(&[[1.0, 2.0]]), 0.0);
        assert_eq!(
            max_pairwise_distance(&[[0.0, 0.0], [3.0, 4.0], [1.0, 0.0]]),
            5.0
        );
    }

    #[test]
    fn event_and_probability_follow_the_argoverse_ranking() {
        let gt = vec![[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]];
        let at = |x: f64| vec![[0.0, 0.0], [x / 2.0, 0.0], [x, 0.0]];
        // File order: the exact one (index 1) has the highest probability 0.4 -> p1 = 0.4 / 0.8
        // after keeping k = 6 of 3 (sum 0.8): renormalised to 0.5. It is the best: a hit.
        let trajs = vec![at(18.0), at(20.0), at(25.0)];
        let o = top_one_outcome(&trajs, &[0.3, 0.4, 0.1], &gt, &spec(6, 3)).unwrap();
        assert!((o.p1 - 0.5).abs() < 1e-12);
        assert!(o.hit);
        assert_eq!(o.endpoint_spread, 7.0);
        // The best one ranked second: a miss of the event.
        let o = top_one_outcome(&trajs, &[0.5, 0.4, 0.1], &gt, &spec(6, 3)).unwrap();
        assert!(!o.hit);
        // Horizon 2 scores the middle step: 9, 10, 12.5 -> still index 1 best; the spread is
        // taken there too (3.5 m: collapsed at that horizon).
        let o = top_one_outcome(&trajs, &[0.5, 0.4, 0.1], &gt, &spec(6, 2)).unwrap();
        assert!(!o.hit);
        assert_eq!(o.endpoint_spread, 3.5);
        // k = 2 keeps indices 0 and 1 (renormalised 0.5 / 0.9), the best is still ranked second.
        let o = top_one_outcome(&trajs, &[0.5, 0.4, 0.1], &gt, &spec(2, 3)).unwrap();
        assert!((o.p1 - 0.5 / 0.9).abs() < 1e-12 && !o.hit);
        assert_eq!(o.endpoint_spread, 2.0);
        // k = 1: the only one kept is the best by definition.
        let o = top_one_outcome(&trajs, &[0.5, 0.4, 0.1], &gt, &spec(1, 3)).unwrap();
        assert_eq!((o.p1, o.hit, o.endpoint_spread), (1.0, true, 0.0));
        // Ties in FDE go to the first in rank order: two identical trajectories, the top one
        // wins.
        let twins = vec![at(20.0), at(20.0)];
        let o = top_one_outcome(&twins, &[0.4, 0.6], &gt, &spec(6, 3)).unwrap();
        assert!(o.hit);
    }

    #[test]
    fn merge_equals_one_pass_and_bad_input_is_an_error() {
        let outs = [
            outcome(0.9, true),
            outcome(0.4, false),
            outcome(0.2, true),
            TopOneOutcome {
                p1: 0.6,
                hit: false,
                endpoint_spread: 1.0,
            },
        ];
        let mut all = acc();
        let (mut a, mut b) = (acc(), acc());
        for (i, o) in outs.iter().enumerate() {
            all.add(o);
            if i % 2 == 0 { a.add(o) } else { b.add(o) }
        }
        a.merge(&b).unwrap();
        assert_eq!(a.finish().unwrap(), all.finish().unwrap());
        assert_eq!(all.finish().unwrap().collapse_share, 0.25);
        let other = CalibrationAccumulator::new(spec(1, 3)).unwrap();
        assert!(a.merge(&other).is_err());
        assert!(acc().finish().is_err());
        assert!(CalibrationAccumulator::new(spec(0, 3)).is_err());
        // A failing update adds nothing.
        let mut c = acc();
        let short = vec![vec![[0.0, 0.0]]];
        assert!(c.update(&short, &[1.0], &[[0.0, 0.0]; 3]).is_err());
        assert!(c.update(&short, &[1.0, 0.0], &[[0.0, 0.0]]).is_err());
        assert!(c.update(&[], &[], &[[0.0, 0.0]]).is_err());
        assert_eq!(c.count(), 0);
    }
}
