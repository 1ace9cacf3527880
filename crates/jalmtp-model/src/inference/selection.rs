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
use serde::{Deserialize, Serialize};

use crate::error::{ModelError, Result as ModelResult};
use crate::network::Output;

/// How the final forecasts are chosen among the candidates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Selection {
    /// The `k` highest scores (the paper's top-k).
    TopK,
    /// The best mode of each lane, lanes in order of probability, then the rest by score.
    LaneFirst,
    /// Non-maximum suppression on endpoints within `radius` metres, then the rest by score.
    Nms {
        /// Suppression radius, metres.
        radius: f32,
    },
    /// [`Selection::Nms`], then each kept forecast scored by the mass of its cluster (the
    /// scores of every candidate whose endpoint is nearer to it than to any other kept one,
    /// [`Candidates::cluster_masses`]) instead of its own score: the most probable forecast is
    /// then the one standing for the most probability, which is what minFDE1 rewards.
    NmsClusters {
        /// Suppression radius, metres.
        radius: f32,
    },
    /// Greedy weighted k-medians on the endpoints ([`Candidates::k_medians`]): the first
    /// forecast is the candidate with the least expected endpoint error under the scores (the
    /// weighted medoid, the best single forecast for FDE), each next one the candidate that
    /// lowers the expected error of the nearest kept forecast most. Scored by cluster mass like
    /// [`Selection::NmsClusters`], the first raised just above the largest so that it stays
    /// the first forecast.
    KMedians,
    /// [`Selection::LaneFirst`] among lanes with `P(lane) >= min_lane_prob`, then
    /// [`Selection::Nms`] with `radius` over every candidate left.
    LaneFirstNms {
        /// Lanes less probable than this get no guaranteed slot.
        min_lane_prob: f32,
        /// Suppression radius of the second stage, metres.
        radius: f32,
    },
}

impl Default for Selection {
    /// [`Selection::default_rule`].
    fn default() -> Self {
        Selection::default_rule()
    }
}

/// One rule as the command line (`jalmtp predict --selection`) and the Python module spell it:
/// its name, then its parameters after colons, all or none (none: the defaults of `default`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SelectionSpelling {
    /// The rule's name (`nms-clusters`).
    pub name: &'static str,
    /// Its parameters in the order they are written, as the help names them (`RADIUS`).
    pub params: &'static [&'static str],
    /// The rule with its default parameters (what the bare name means).
    pub default: Selection,
    /// What the rule keeps, in a few words (for the help).
    pub summary: &'static str,
}

/// Writes the table of spellings, [`SELECTION_SPELLINGS`], and the macro
/// `selection_spellings!()` that expands to the same spellings as one string literal, so that
/// the parser and every help text (`#[doc = concat!(..)]` of the Python module, clap's
/// `help = concat!(..)`) are generated from one list.
macro_rules! spellings {
    (
        $first:literal $([$($first_param:literal),+])? => $first_default:expr, $first_summary:literal;
        $($name:literal $([$($param:literal),+])? => $default:expr, $summary:literal;)*
    ) => {
        /// Every rule's spelling, in the order the help lists them; [`Selection`]'s `FromStr`
        /// and `Display` read it, and a test fails if a rule has no row.
        pub const SELECTION_SPELLINGS: &[SelectionSpelling] = &[
            SelectionSpelling {
                name: $first,
                params: &[$($($first_param),+)?],
                default: $first_default,
                summary: $first_summary,
            },
            $(SelectionSpelling {
                name: $name,
                params: &[$($($param),+)?],
                default: $default,
                summary: $summary,
            }),*
        ];

        /// The selection rules' spellings as one string literal (`k-medians,
        /// nms-clusters[:RADIUS], ...`), generated from the table of
        /// [`SELECTION_SPELLINGS`](crate::inference::selection::SELECTION_SPELLINGS), for help
        /// texts that must be literals (doc attributes: `#[doc = concat!(..)]`).
        #[macro_export]
        macro_rules! selection_spellings {
            () => {
                concat!(
                    $first, $("[", $(":", $first_param),+, "]",)?
                    $(", ", $name, $("[", $(":", $param),+, "]",)?)*
                )
            };
        }
    };
}

spellings! {
    "k-medians" => Selection::KMedians,
        "the default: weighted k-medians on the endpoints, the weighted medoid first";
    "nms-clusters" ["RADIUS"] => Selection::NmsClusters { radius: 2.0 },
        "NMS on endpoints within RADIUS metres (2), scored by cluster mass";
    "nms" ["RADIUS"] => Selection::Nms { radius: 2.0 },
        "NMS on endpoints within RADIUS metres (2)";
    "top-k" => Selection::TopK, "the k highest scores (the paper's)";
    "lane-first" => Selection::LaneFirst,
        "the best mode of every lane first";
    "lane-first-nms" ["MIN_LANE_PROB", "RADIUS"] =>
        Selection::LaneFirstNms { min_lane_prob: 0.05, radius: 2.0 },
        "lane-first over lanes with P(lane) >= MIN_LANE_PROB (0.05), then NMS within RADIUS (2)";
}

/// A `--selection` text that names no rule, has the wrong number of parameters, or
/// parameters out of range; the message names the text and lists the spellings.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ParseSelectionError(String);

impl std::str::FromStr for Selection {
    type Err = ParseSelectionError;

    /// Parses a spelling of [`SELECTION_SPELLINGS`] (`nms-clusters`, `nms:3.5`,
    /// `lane-first-nms:0.1:2`), checking the parameters ([`Selection::validate`]).
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let mut it = text.split(':');
        let name = it.next().unwrap_or_default();
        let args: Vec<&str> = it.collect();
        let Some(row) = SELECTION_SPELLINGS.iter().find(|r| r.name == name) else {
            return Err(ParseSelectionError(format!(
                "selection {text:?}: expected one of {}",
                Selection::spellings()
            )));
        };
        let rule = if args.is_empty() {
            row.default
        } else if args.len() == row.params.len() {
            let mut values = Vec::with_capacity(args.len());
            for (arg, what) in args.iter().zip(row.params) {
                values.push(arg.parse::<f32>().map_err(|_| {
                    ParseSelectionError(format!(
                        "selection {text:?}: {what} {arg:?} is not a number"
                    ))
                })?);
            }
            row.default.with_params(&values)
        } else {
            return Err(ParseSelectionError(format!(
                "selection {text:?}: {} takes {}",
                row.name,
                row.spelling()
            )));
        };
        rule.validate()
            .map_err(|e| ParseSelectionError(format!("selection {text:?}: {e}")))?;
        Ok(rule)
    }
}

impl std::fmt::Display for Selection {
    /// The spelling [`FromStr`](std::str::FromStr) reads back: the name, and the parameters
    /// when the rule has any (`nms-clusters:2`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.spelling_row().name)?;
        for p in self.params() {
            write!(f, ":{p}")?;
        }
        Ok(())
    }
}

impl SelectionSpelling {
    /// How the help writes this rule: `nms-clusters[:RADIUS]`, `top-k`.
    pub fn spelling(&self) -> String {
        if self.params.is_empty() {
            self.name.to_string()
        } else {
            format!("{}[:{}]", self.name, self.params.join(":"))
        }
    }
}

impl Selection {
    /// The default rule: [`Selection::KMedians`]. On simulated and real data (BENCHMARKS.md,
    /// "Real roads") it lowers minFDE1 (its first forecast is the weighted medoid, not the
    /// heaviest cluster's best) and minFDE6 against [`Selection::NmsClusters`] at 2 m, the
    /// earlier default, at about the same MR6 and brier-minFDE6. Runs trained before keep the
    /// rule their `config.json` names.
    pub fn default_rule() -> Self {
        Selection::KMedians
    }

    /// Every rule's spelling, `k-medians, nms-clusters[:RADIUS], ...`, as the help lists
    /// them ([`SELECTION_SPELLINGS`]).
    pub fn spellings() -> String {
        let all: Vec<String> = SELECTION_SPELLINGS.iter().map(|r| r.spelling()).collect();
        all.join(", ")
    }

    /// This rule's row of [`SELECTION_SPELLINGS`] (the one of its variant).
    fn spelling_row(&self) -> &'static SelectionSpelling {
        let me = std::mem::discriminant(self);
        SELECTION_SPELLINGS
            .iter()
            .find(|r| std::mem::discriminant(&r.default) == me)
            // The test `every_rule_has_a_spelling` holds the table to the variants.
            .unwrap_or(&SELECTION_SPELLINGS[0])
    }

    /// The parameters in the order the spelling writes them.
    fn params(&self) -> Vec<f32> {
        match *self {
            Selection::TopK | Selection::LaneFirst | Selection::KMedians => vec![],
            Selection::Nms { radius } | Selection::NmsClusters { radius } => vec![radius],
            Selection::LaneFirstNms {
                min_lane_prob,
                radius,
            } => vec![min_lane_prob, radius],
        }
    }

    /// This rule with `values` as its parameters, in the spelling's order (as many as the
    /// rule has: the parser checks the count).
    fn with_params(self, values: &[f32]) -> Self {
        let at = |i: usize, was: f32| values.get(i).copied().unwrap_or(was);
        match self {
            Selection::TopK | Selection::LaneFirst | Selection::KMedians => self,
            Selection::Nms { radius } => Selection::Nms {
                radius: at(0, radius),
            },
            Selection::NmsClusters { radius } => Selection::NmsClusters {
                radius: at(0, radius),
            },
            Selection::LaneFirstNms {
                min_lane_prob,
                radius,
            } => Selection::LaneFirstNms {
                min_lane_prob: at(0, min_lane_prob),
                radius: at(1, radius),
            },
        }
    }

    /// Whether the kept forecasts are scored by their clusters' mass
    /// ([`Selection::NmsClusters`], [`Selection::KMedians`]) rather than by their own scores.
    pub fn scores_clusters(&self) -> bool {
        matches!(self, Selection::NmsClusters { .. } | Selection::KMedians)
    }

    /// Checks the parameters (finite, radius >= 0, probability in [0, 1]).
    pub fn validate(&self) -> Result<(), String> {
        let radius_ok = |r: f32| r.is_finite() && r >= 0.0;
        match *self {
            Selection::TopK | Selection::LaneFirst | Selection::KMedians => Ok(()),
            Selection::Nms { radius } | Selection::NmsClusters { radius } if radius_ok(radius) => {
                Ok(())
            }
            Selection::LaneFirstNms {
                min_lane_prob,
                radius,
            } if radius_ok(radius) && (0.0..=1.0).contains(&min_lane_prob) => Ok(()),
            other => Err(format!("selection parameters out of range: {other:?}")),
        }
    }
}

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

    fn parse(text: &str) -> Result<Selection, ParseSelectionError> {
        text.parse()
    }

    /// The names serde gives `Selection`'s variants (`top_k`, ...), read off its derived
    /// `Deserialize`, so the list is complete whatever rules are added.
    fn serde_variants() -> &'static [&'static str] {
        struct Names(Option<&'static [&'static str]>);
        impl<'de> serde::Deserializer<'de> for &mut Names {
            type Error = serde::de::value::Error;
            fn deserialize_any<V: serde::de::Visitor<'de>>(
                self,
                _: V,
            ) -> Result<V::Value, Self::Error> {
                Err(serde::de::Error::custom("only enums"))
            }
            fn deserialize_enum<V: serde::de::Visitor<'de>>(
                self,
                _: &'static str,
                variants: &'static [&'static str],
                _: V,
            ) -> Result<V::Value, Self::Error> {
                self.0 = Some(variants);
                Err(serde::de::Error::custom("names read"))
            }
            serde::forward_to_deserialize_any! {
                bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes
                byte_buf option unit unit_struct newtype_struct seq tuple tuple_struct map
                struct identifier ignored_any
            }
        }
        let mut names = Names(None);
        let _ = Selection::deserialize(&mut names);
        names.0.expect("Selection deserializes as an enum")
    }

    #[test]
    fn every_rule_has_a_spelling() {
        let variants = serde_variants();
        assert_eq!(variants.len(), SELECTION_SPELLINGS.len(), "{variants:?}");
        for v in variants {
            let name = v.replace('_', "-");
            let row = SELECTION_SPELLINGS
                .iter()
                .find(|r| r.name == name)
                .unwrap_or_else(|| panic!("rule {v} has no row in SELECTION_SPELLINGS"));
            // The row's default is of its own variant (serde names it), and reads back.
            let json = serde_json::to_value(row.default).unwrap();
            let tag = json
                .as_str()
                .map(str::to_string)
                .or_else(|| json.as_object().and_then(|o| o.keys().next().cloned()));
            assert_eq!(tag.as_deref(), Some(*v), "{row:?}");
            assert_eq!(row.default.params().len(), row.params.len(), "{row:?}");
            assert_eq!(parse(row.name), Ok(row.default));
            assert_eq!(parse(&row.default.to_string()), Ok(row.default));
        }
        // The literal the help texts use is the table's.
        assert_eq!(selection_spellings!(), Selection::spellings());
        assert!(Selection::spellings().starts_with("k-medians, nms-clusters[:RADIUS], "));
    }

    #[test]
    fn display_reads_back() {
        for rule in [
            Selection::Nms { radius: 3.5 },
            Selection::NmsClusters { radius: 0.0 },
            Selection::LaneFirstNms {
                min_lane_prob: 0.1,
                radius: 2.0,
            },
        ] {
            assert_eq!(parse(&rule.to_string()), Ok(rule));
        }
        assert_eq!(
            Selection::NmsClusters { radius: 2.0 }.to_string(),
            "nms-clusters:2"
        );
    }

    #[test]
    fn parses_the_cli_spelling() {
        assert_eq!(parse("top-k"), Ok(Selection::TopK));
        assert_eq!(parse("nms:3.5"), Ok(Selection::Nms { radius: 3.5 }));
        assert_eq!(
            parse("lane-first-nms:0.1:2"),
            Ok(Selection::LaneFirstNms {
                min_lane_prob: 0.1,
                radius: 2.0
            })
        );
        assert_eq!(
            parse("lane-first-nms"),
            Ok(Selection::LaneFirstNms {
                min_lane_prob: 0.05,
                radius: 2.0
            })
        );
        assert_eq!(Selection::default(), Selection::KMedians);
        assert_eq!(
            parse("nms-clusters:3"),
            Ok(Selection::NmsClusters { radius: 3.0 })
        );
        assert!(parse("nms-clusters").is_ok_and(|s| s.scores_clusters()));
        assert_eq!(parse("k-medians"), Ok(Selection::KMedians));
        for bad in [
            "",
            "topk",
            "nms:x",
            "nms:-1",
            "lane-first:1",
            "lane-first-nms:0.1",
        ] {
            assert!(parse(bad).is_err(), "{bad}");
        }
        let e = parse("topk").unwrap_err().to_string();
        assert!(
            e.contains("\"topk\"") && e.contains(&Selection::spellings()),
            "{e}"
        );
        let e = parse("nms:x").unwrap_err().to_string();
        assert!(e.contains("RADIUS \"x\" is not a number"), "{e}");
        let e = parse("lane-first-nms:0.1").unwrap_err().to_string();
        assert!(e.contains("lane-first-nms[:MIN_LANE_PROB:RADIUS]"), "{e}");
    }

    #[test]
    fn validation_names_bad_parameters() {
        assert!(Selection::default_rule().validate().is_ok());
        assert!(Selection::Nms { radius: -1.0 }.validate().is_err());
        assert!(
            Selection::LaneFirstNms {
                min_lane_prob: 2.0,
                radius: 1.0
            }
            .validate()
            .is_err()
        );
    }
}
