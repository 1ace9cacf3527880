//! The final choice of `k` forecasts among the `N x K` candidates (lane x mode) and their
//! probabilities.
//!
//! Every candidate has a score `P(lane) x P(mode | lane)`. The paper keeps the `k` highest
//! ([`Selection::TopK`]). With a trajectory selector that spreads its probability over the
//! modes of one lane, those are often all six modes of the most probable lane, and the six
//! forecasts then lie within a few metres of each other (94% of simulated and 84% of real
//! validation scenarios when measured: BENCHMARKS.md, "Selectors and selection"). The other rules
//! keep the forecasts apart:
//! - [`Selection::LaneFirst`]: the best mode of every lane (most probable lane first) before a
//!   second mode of any lane, then the rest by score;
//! - [`Selection::Nms`]: by score, skipping a candidate whose endpoint lies within `radius`
//!   metres of a kept one's (non-maximum suppression on endpoints, as MTR and DenseTNT do),
//!   then the skipped ones by score if fewer than `k` passed;
//! - [`Selection::NmsClusters`]: NMS's forecasts, each scored by the mass of its cluster
//!   ([`Candidates::cluster_masses`]) instead of its own score;
//! - [`Selection::KMedians`] (the default): the forecasts that minimise the expected endpoint
//!   error under the scores, chosen greedily, so the first is the weighted medoid (the best
//!   single forecast for FDE, where the scores are right), scored by cluster mass.
//!
//! Probabilities are the kept scores raised to `1 / temperature` and renormalised over the `k`
//! kept (temperature 1: the scores as they are; fitted on validation data, see
//! [`super::temperature`]).

use burn::prelude::*;
use burn::tensor::activation::softmax;

use crate::error::{ModelError, Result as ModelResult};
use crate::network::Output;
pub use crate::run_config::selection::{
    ParseSelectionError, SELECTION_SPELLINGS, Selection, SelectionSpelling,
};

/// The `K` forecasts the selection rule kept (whichever rule: top-k is one of them).
#[derive(Debug, Clone)]
pub struct Selected {
    /// `[B, K, T_f, 2]`, agent frame, best first.
    pub trajectories: Tensor<4>,
    /// `[B, K]`, each row sums to 1.
    pub probabilities: Tensor<2>,
    /// Index of the candidate in the `N x K` list (`lane * K + mode`) `[B, K]`.
    pub candidates: Tensor<2, Int>,
}

/// The final `k` forecasts of a JAL-MTP output: final score = P(lane) x P(mode | lane) over
/// the `N x K` candidates; keeps `k` of them by `rule` and turns their scores into
/// probabilities with `temperature` ([`probabilities`]), most probable first (ties keep the
/// candidate order). Needs every lane decoded (a `JalMtp::forward` output, not
/// `forward_train`'s). A run's rule and temperature: [`super::InferenceConfig::select`].
pub fn select(out: &Output, k: usize, rule: Selection, temperature: f32) -> ModelResult<Selected> {
    let [b, n, m, t, _] = out.trajectories.dims();
    if out.decoded_lane.is_some() {
        return Err(ModelError::Config(
            "top-k needs every lane decoded (forward, not forward_train)".into(),
        ));
    }
    if k == 0 || k > n * m {
        return Err(ModelError::Config(format!(
            "top-k needs 1 <= k <= N x K = {} (got {k})",
            n * m
        )));
    }
    let dev = out.trajectories.device();
    let p_lane = softmax(out.lane_logits.clone(), 1);
    let p_mode = softmax(out.traj_logits.clone(), 2);
    let score = (p_lane.clone().reshape([b, n, 1]) * p_mode).reshape([b, n * m]);
    let ends = out
        .trajectories
        .clone()
        .narrow(3, t - 1, 1)
        .reshape([b, n * m * 2]);
    let read = |x: Tensor<2>, what: &str| {
        x.into_data()
            .try_to_vec::<f32>()
            .map_err(|e| ModelError::Config(format!("reading {what}: {e:?}")))
    };
    let (lanes_v, scores_v, ends_v) = (
        read(p_lane, "lane probabilities")?,
        read(score, "scores")?,
        read(ends, "endpoints")?,
    );
    let mut idx = Vec::with_capacity(b * k);
    let mut probs = Vec::with_capacity(b * k);
    for i in 0..b {
        let c = Candidates {
            lanes: n,
            modes: m,
            lane_probs: &lanes_v[i * n..(i + 1) * n],
            scores: &scores_v[i * n * m..(i + 1) * n * m],
            endpoints: &ends_v[i * n * m * 2..(i + 1) * n * m * 2],
        };
        let kept = c.select(rule, k);
        let score = c.kept_scores(rule, &kept);
        // Most probable first; ties in candidate order.
        let mut order: Vec<usize> = (0..kept.len()).collect();
        order.sort_by(|&x, &y| score[y].total_cmp(&score[x]).then(kept[x].cmp(&kept[y])));
        let s: Vec<f32> = order.iter().map(|&o| score[o]).collect();
        probs.extend(probabilities(&s, temperature));
        idx.extend(order.iter().map(|&o| kept[o] as i64));
    }
    let idx = Tensor::<2, Int>::from_data(TensorData::new(idx, [b, k]), &dev);
    let probabilities = Tensor::<2>::from_data(TensorData::new(probs, [b, k]), &dev);
    let flat = out.trajectories.clone().reshape([b, n * m, t * 2]);
    let gather_idx = idx.clone().reshape([b, k, 1]).expand([b, k, t * 2]);
    let trajectories = flat.gather(1, gather_idx).reshape([b, k, t, 2]);
    Ok(Selected {
        trajectories,
        probabilities,
        candidates: idx,
    })
}

/// Probabilities of the kept scores: `s^(1 / temperature)`, renormalised (uniform when every
/// kept score is 0), computed in log space so that a small temperature does not underflow.
pub fn probabilities(scores: &[f32], temperature: f32) -> Vec<f32> {
    let t = f64::from(temperature.max(1e-6));
    let logs: Vec<f64> = scores
        .iter()
        .map(|&s| f64::from(s.max(1e-30)).ln() / t)
        .collect();
    let max = logs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let w: Vec<f64> = logs.iter().map(|l| (l - max).exp()).collect();
    let sum: f64 = w.iter().sum();
    if !(sum.is_finite() && sum > 0.0) {
        let n = scores.len().max(1);
        return vec![1.0 / n as f32; scores.len()];
    }
    w.iter().map(|v| (v / sum) as f32).collect()
}

/// The candidates of one scenario.
#[derive(Debug, Clone, Copy)]
pub struct Candidates<'a> {
    /// Lanes `N`.
    pub lanes: usize,
    /// Modes per lane `K`.
    pub modes: usize,
    /// `P(lane)` `[N]` (0 for padded lanes).
    pub lane_probs: &'a [f32],
    /// `P(lane) x P(mode | lane)` `[N * K]`, candidate `lane * K + mode`.
    pub scores: &'a [f32],
    /// Endpoints `[N * K, 2]`.
    pub endpoints: &'a [f32],
}

impl Candidates<'_> {
    fn order_by_score(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.lanes * self.modes).collect();
        // Stable sort: ties keep the candidate order.
        order.sort_by(|&a, &b| self.scores[b].total_cmp(&self.scores[a]));
        order
    }

    fn lanes_first(&self, min_lane_prob: f32, kept: &mut Vec<usize>, k: usize) {
        let mut lanes: Vec<usize> = (0..self.lanes)
            .filter(|&l| self.lane_probs[l] > 0.0 && self.lane_probs[l] >= min_lane_prob)
            .collect();
        lanes.sort_by(|&a, &b| self.lane_probs[b].total_cmp(&self.lane_probs[a]));
        for l in lanes {
            if kept.len() == k {
                break;
            }
            let m = self.modes;
            let best = (l * m..(l + 1) * m).max_by(|&a, &b| {
                // Highest score; the lowest index among equals.
                self.scores[a].total_cmp(&self.scores[b]).then(b.cmp(&a))
            });
            if let Some(c) = best {
                kept.push(c);
            }
        }
    }

    fn far_from(&self, c: usize, kept: &[usize], radius: f32) -> bool {
        let (x, y) = (self.endpoints[2 * c], self.endpoints[2 * c + 1]);
        kept.iter().all(|&o| {
            let (dx, dy) = (self.endpoints[2 * o] - x, self.endpoints[2 * o + 1] - y);
            dx * dx + dy * dy > radius * radius
        })
    }

    fn fill(&self, kept: &mut Vec<usize>, k: usize, radius: Option<f32>) {
        let order = self.order_by_score();
        if let Some(r) = radius {
            for &c in &order {
                if kept.len() == k {
                    return;
                }
                if !kept.contains(&c) && self.far_from(c, kept, r) {
                    kept.push(c);
                }
            }
        }
        for &c in &order {
            if kept.len() == k {
                return;
            }
            if !kept.contains(&c) {
                kept.push(c);
            }
        }
    }

    /// The kept candidates' scores as cluster masses: every candidate's score goes to the kept
    /// forecast whose endpoint is nearest to its own (ties to the one kept first), so a forecast
    /// that stands for many similar candidates outranks a lone one with a higher own score.
    /// The masses sum to the candidates' total score.
    pub fn cluster_masses(&self, kept: &[usize]) -> Vec<f32> {
        let mut mass = vec![0.0f32; kept.len()];
        if kept.is_empty() {
            return mass;
        }
        for c in 0..self.lanes * self.modes {
            let (x, y) = (self.endpoints[2 * c], self.endpoints[2 * c + 1]);
            let mut best = (f32::INFINITY, 0usize);
            for (slot, &o) in kept.iter().enumerate() {
                let (dx, dy) = (self.endpoints[2 * o] - x, self.endpoints[2 * o + 1] - y);
                let d2 = dx * dx + dy * dy;
                if d2 < best.0 {
                    best = (d2, slot);
                }
            }
            mass[best.1] += self.scores[c];
        }
        mass
    }

    /// Greedy weighted k-medians over the endpoints: adds to `kept`, until it holds `k`, the
    /// candidate that most lowers `sum_i score_i * min_{j kept} |end_i - end_j|` (the expected
    /// endpoint error of the nearest kept forecast under the scores). The first pick is the
    /// weighted medoid; ties go to the higher score, then the lower index. `O(k C^2)` for `C`
    /// candidates (36 by default: a few thousand distances).
    pub fn k_medians(&self, kept: &mut Vec<usize>, k: usize) {
        let c = self.lanes * self.modes;
        let dist = |a: usize, b: usize| {
            let (dx, dy) = (
                self.endpoints[2 * a] - self.endpoints[2 * b],
                self.endpoints[2 * a + 1] - self.endpoints[2 * b + 1],
            );
            dx.hypot(dy)
        };
        let mut nearest = vec![f32::INFINITY; c];
        for &j in kept.iter() {
            for (i, n) in nearest.iter_mut().enumerate() {
                *n = n.min(dist(i, j));
            }
        }
        while kept.len() < k.min(c) {
            let mut best: Option<(f32, usize)> = None;
            for j in (0..c).filter(|j| !kept.contains(j)) {
                let cost: f32 = (0..c)
                    .map(|i| self.scores[i] * nearest[i].min(dist(i, j)))
                    .sum();
                let better = match best {
                    None => true,
                    Some((bc, bj)) => cost < bc || (cost == bc && self.scores[j] > self.scores[bj]),
                };
                if better {
                    best = Some((cost, j));
                }
            }
            let Some((_, j)) = best else { break };
            kept.push(j);
            for (i, n) in nearest.iter_mut().enumerate() {
                *n = n.min(dist(i, j));
            }
        }
    }

    /// The scores the probabilities of the `kept` forecasts (in the order kept) come from under
    /// `rule`: their own scores, their clusters' masses ([`Selection::scores_clusters`]), and
    /// for [`Selection::KMedians`] the first one's mass raised just above the largest, so the
    /// weighted medoid is the most probable forecast.
    pub fn kept_scores(&self, rule: Selection, kept: &[usize]) -> Vec<f32> {
        if !rule.scores_clusters() {
            return kept.iter().map(|&j| self.scores[j]).collect();
        }
        let mut mass = self.cluster_masses(kept);
        if rule == Selection::KMedians
            && let Some(max) = mass.iter().copied().reduce(f32::max)
            && !mass.is_empty()
        {
            // The next float above the largest mass (masses are >= 0).
            mass[0] = f32::from_bits(max.max(0.0).to_bits() + 1);
        }
        mass
    }

    /// The `k` candidates `rule` keeps, in the order kept (not yet sorted by probability).
    pub fn select(&self, rule: Selection, k: usize) -> Vec<usize> {
        let k = k.min(self.lanes * self.modes);
        let mut kept = Vec::with_capacity(k);
        match rule {
            Selection::TopK => self.fill(&mut kept, k, None),
            Selection::LaneFirst => {
                self.lanes_first(0.0, &mut kept, k);
                self.fill(&mut kept, k, None);
            }
            Selection::Nms { radius } | Selection::NmsClusters { radius } => {
                self.fill(&mut kept, k, Some(radius))
            }
            Selection::KMedians => self.k_medians(&mut kept, k),
            Selection::LaneFirstNms {
                min_lane_prob,
                radius,
            } => {
                self.lanes_first(min_lane_prob, &mut kept, k);
                self.fill(&mut kept, k, Some(radius));
            }
        }
        kept
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two lanes, three modes; lane 0 is likely and its modes end 1 m apart; lane 1's best
    /// mode ends 10 m away.
    fn scene() -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        let lane_probs = vec![0.8, 0.2];
        let scores = vec![0.4, 0.25, 0.15, 0.1, 0.06, 0.04];
        let endpoints = vec![
            0.0, 0.0, 1.0, 0.0, 2.0, 0.0, // lane 0
            0.0, 10.0, 0.0, 10.5, 5.0, 10.0, // lane 1
        ];
        (lane_probs, scores, endpoints)
    }

    fn cands<'a>(l: &'a [f32], s: &'a [f32], e: &'a [f32]) -> Candidates<'a> {
        Candidates {
            lanes: 2,
            modes: 3,
            lane_probs: l,
            scores: s,
            endpoints: e,
        }
    }

    #[test]
    fn each_rule_keeps_what_it_says() {
        let (l, s, e) = scene();
        let c = cands(&l, &s, &e);
        assert_eq!(c.select(Selection::TopK, 3), vec![0, 1, 2]);
        assert_eq!(c.select(Selection::LaneFirst, 3), vec![0, 3, 1]);
        // Radius 1.5 m: mode 1 (1 m from mode 0) and mode 4 (0.5 m from mode 3) are skipped.
        assert_eq!(c.select(Selection::Nms { radius: 1.5 }, 3), vec![0, 2, 3]);
        assert_eq!(
            c.select(Selection::Nms { radius: 1.5 }, 5),
            vec![0, 2, 3, 5, 1]
        );
        let lf = |p| Selection::LaneFirstNms {
            min_lane_prob: p,
            radius: 1.5,
        };
        assert_eq!(c.select(lf(0.1), 3), vec![0, 3, 2]);
        // Lane 1 below the threshold: no guaranteed slot, plain NMS order.
        assert_eq!(c.select(lf(0.5), 3), vec![0, 2, 3]);
        assert_eq!(c.select(Selection::TopK, 10).len(), 6);
    }

    #[test]
    fn cluster_masses_collect_the_nearest_candidates() {
        let (l, s, e) = scene();
        let c = cands(&l, &s, &e);
        // Kept: mode 0 (0, 0) and lane 1's mode 3 (0, 10). Modes 1, 2 go to mode 0; 4 and 5
        // (0.5 m and 5 m from mode 3) to mode 3.
        let m = c.cluster_masses(&[3, 0]);
        assert!((m[0] - (0.1 + 0.06 + 0.04)).abs() < 1e-6, "{m:?}");
        assert!((m[1] - (0.4 + 0.25 + 0.15)).abs() < 1e-6, "{m:?}");
        // Kept (0, 0) and (1, 0): (2, 0) and (5, 10) are nearer (1, 0); (0, 10), (0, 10.5)
        // nearer (0, 0).
        let m = c.cluster_masses(&[0, 1]);
        assert!((m[0] - (0.4 + 0.1 + 0.06)).abs() < 1e-6, "{m:?}");
        assert!((m[1] - (0.25 + 0.15 + 0.04)).abs() < 1e-6, "{m:?}");
        assert!(c.cluster_masses(&[]).is_empty());
    }

    #[test]
    fn k_medians_starts_at_the_weighted_medoid() {
        let (l, s, e) = scene();
        let c = cands(&l, &s, &e);
        // Expected endpoint errors (hand-computed): candidate 1 at (1, 0) costs 2.619 against
        // 2.627 for the top score at (0, 0): the medoid is not the mode. Then (0, 10) lowers
        // the cost most (to 0.78), then (0, 0) (to 0.38).
        assert_eq!(c.select(Selection::KMedians, 3), vec![1, 3, 0]);
        assert_eq!(c.select(Selection::KMedians, 10).len(), 6);
        // Probabilities from cluster masses: lane 0's three (0.8) to (1, 0), lane 1's (0.2)
        // to (0, 10); the first stays above the largest, here its own.
        let kept = c.select(Selection::KMedians, 2);
        let m = c.kept_scores(Selection::KMedians, &kept);
        let plain = c.cluster_masses(&kept);
        assert!(
            m[0] > plain[0] && (m[0] - 0.8).abs() < 1e-6 && (m[1] - 0.2).abs() < 1e-6,
            "{m:?}"
        );
        // A first forecast whose cluster is lighter is still raised above the heaviest.
        let m = c.kept_scores(Selection::KMedians, &[3, 1]);
        assert!(m[0] > m[1] && (m[1] - 0.8).abs() < 1e-6, "{m:?}");
        // Other rules: own scores, or plain masses.
        assert_eq!(c.kept_scores(Selection::TopK, &[3, 1]), vec![0.1, 0.25]);
        let plain = c.kept_scores(Selection::NmsClusters { radius: 2.0 }, &[3, 1]);
        assert!((plain[0] - 0.2).abs() < 1e-6 && (plain[1] - 0.8).abs() < 1e-6);
    }

    #[test]
    fn padded_lanes_get_no_slot() {
        let l = vec![1.0, 0.0];
        let s = vec![0.5, 0.3, 0.2, 0.0, 0.0, 0.0];
        let (_, _, e) = scene();
        let c = cands(&l, &s, &e);
        assert_eq!(c.select(Selection::LaneFirst, 2), vec![0, 1]);
    }
}
