//! Lane proposals (candidate centerlines) for a focal agent, after the Argoverse map API's
//! `get_candidate_centerlines_for_traj`, made deterministic and ranked.
//!
//! The algorithm, step by step (official names in brackets):
//! 1. **Seeds** (`get_lane_ids_in_xy_bbox`): lanes whose centerline passes within
//!    `r + LANE_HALF_WIDTH` of the last observed position, `r` starting at 2.5 m and doubling
//!    until a lane is found or `r` reaches `max_seed_distance`. The official query tests the
//!    square `r` against lane polygons hallucinated 1.9 m around the centerline; measuring the
//!    real distance to the centerline plus the same half width keeps the neighbouring lanes a
//!    lane change would use and drops lanes a box corner happens to touch.
//! 2. **Search ahead** (`dfs` over successors): every branch up to `decision distance =
//!    max(MIN_DECISION_DISTANCE, 1.5 * speed * horizon + DECISION_MARGIN)` ahead of the agent's
//!    projection, `speed` being the larger of the recent and the mean observed speed. Beyond that
//!    distance a branch is extended without branching along the straightest successor until it
//!    covers the resampled nodes (`(nodes - 1) * spacing - start_behind` ahead), so choices that
//!    only matter after the horizon do not multiply near-identical proposals.
//! 3. **Search behind** (`dfs` over predecessors + `remove_extended_predecessors`): one chain
//!    of predecessors, at each step the one nearest the oldest observed position, until it covers
//!    `max(start_behind, travelled distance) + DECISION_MARGIN` behind the agent.
//! 4. **Overlaps** (`remove_overlapping_lane_seq`): sequences that repeat or are contained in
//!    another are dropped.
//! 5. **Filters** (`filter_candidate_centerlines`): unless the agent is stationary, candidates
//!    whose direction at the agent differs from its heading by more than 90 degrees are dropped;
//!    of the rest, those whose distance travelled along the centerline matches the observed path
//!    length (within `max(2 m, 30 %)`) or that the agent is on now (within
//!    [`OCCUPIED_DISTANCE`]) are kept, and if none does all are kept (the official
//!    fallback, `get_centerlines_most_aligned_with_trajectory`).
//! 6. **Ranking** (the official code keeps every candidate and the baselines sample at random;
//!    here the order is deterministic): score = `-(d_end + 0.5 * d_mean + 4 * |dtheta| +
//!    0.25 * e_along)` where `d_end` is the distance of the last observed position to the
//!    centerline, `d_mean` the mean distance of the observed positions, `dtheta` (radians) the
//!    angle between the observed heading and the lane at the agent, `e_along` the path-length
//!    mismatch of step 5. Ties break by lane ids. Candidates whose resampled nodes stay within
//!    `DUPLICATE_TOLERANCE` of a better one up to the decision distance are dropped, then the best
//!    `max_proposals` are kept.
//! 7. **Resampling**: `nodes` points every `node_spacing` metres from `start_behind` metres
//!    behind the last observed position's projection. [`geometry::sample_by_spacing`]
//!    extrapolates straight past either end, so a short lane sequence (a dead end, a lane at the
//!    border of a log map) still yields `nodes` points: the extra points continue the last
//!    segment's direction.
//!
//! 8. **Straight fallback**: when fewer than `max_proposals` lane proposals remain, one more is
//!    the straight line along the heading (no lane ids, lowest score), unless a lane proposal
//!    already runs along it: agents do leave the mapped lanes (driveways, parking lots, the
//!    border of a log map), and a lane-only set has nothing for them.
//!
//! Without any lane within `max_seed_distance` (empty map, off-map agent) the result is one
//! virtual straight proposal along the heading, with `is_virtual = true` and no lane ids.
//! Positions are assumed 10 Hz ([`STEP_S`]).

use crate::geometry::{self, dist};
use crate::map::{LaneGraph, LaneId};

/// Seconds per step (10 Hz), from [`crate::time`].
pub use crate::time::STEP_S;
/// Assumed half width of a lane, metres (the official API's 3.8 m lane).
pub const LANE_HALF_WIDTH: f64 = 1.9;
/// First seed search radius, metres (the official `manhattan_threshold`).
pub const INITIAL_SEED_RADIUS: f64 = 2.5;
/// Below this total observed displacement, metres, an agent counts as stationary.
pub const STATIONARY_DISPLACEMENT: f64 = 0.5;
/// Shortest branching search ahead, metres.
pub const MIN_DECISION_DISTANCE: f64 = 20.0;
/// Added to the speed-based search distance, metres.
pub const DECISION_MARGIN: f64 = 10.0;
/// Proposals whose nodes stay this close to a better one (up to the decision distance) are
/// duplicates, metres.
pub const DUPLICATE_TOLERANCE: f64 = 0.5;
/// At most this many branches are explored ahead per seed (bounds the work in dense maps).
pub const MAX_BRANCHES_PER_SEED: usize = 32;
/// A candidate whose centerline passes this close to the agent's last position is the lane it
/// is on now, and survives the path-length filter even when its history came from elsewhere
/// (it just turned in or changed lanes), metres.
pub const OCCUPIED_DISTANCE: f64 = 1.0;
/// Observed steps of the heading estimate without a hint, from [`crate::time`].
pub use crate::time::HEADING_STEPS;

/// Knobs of the proposal search.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProposalConfig {
    /// At most this many proposals (N).
    pub max_proposals: usize,
    /// Nodes per resampled proposal (H).
    pub nodes: usize,
    /// Spacing of resampled nodes, metres.
    pub node_spacing: f64,
    /// Resampled proposals start this far behind the agent's projection, metres.
    pub start_behind: f64,
    /// Seed search box doubles up to this half-size, metres.
    pub max_seed_distance: f64,
    /// Prediction horizon, seconds (the search covers it at the agent's speed).
    pub horizon_s: f64,
}

impl Default for ProposalConfig {
    fn default() -> Self {
        ProposalConfig {
            max_proposals: 6,
            nodes: 50,
            node_spacing: 2.0,
            start_behind: 10.0,
            max_seed_distance: 50.0,
            horizon_s: 3.0,
        }
    }
}

/// One lane proposal: a centerline the agent may follow (a "candidate centerline" in the
/// Argoverse map API's words; in jalmtp a "candidate" is one of the network's N x K
/// trajectories).
#[derive(Debug, Clone, PartialEq)]
pub struct LaneProposal {
    /// Lane segments it follows, in driving order (empty for a virtual proposal).
    pub lane_ids: Vec<LaneId>,
    /// Concatenated centerline, map frame.
    pub polyline: Vec<[f64; 2]>,
    /// `nodes` points at `node_spacing`, from `start_behind` metres behind the agent, map frame.
    pub nodes: Vec<[f64; 2]>,
    /// Ranking score (higher first).
    pub score: f64,
}

/// Ranked proposals for one agent.
#[derive(Debug, Clone, PartialEq)]
pub struct Proposals {
    /// Best first, at most `max_proposals`, never empty.
    pub lanes: Vec<LaneProposal>,
    /// True when no lane was near and the single proposal is a straight line along the heading.
    pub is_virtual: bool,
}

/// Where a heading estimate came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeadingSource {
    /// The observed displacement (the agent moves).
    Motion,
    /// The direction of a lane near the agent (stationary agent).
    Lane,
    /// The caller's hint, e.g. the track's heading field (stationary, no lane near).
    Hint,
}

/// Heading of an agent with observed positions `history` (oldest first): the direction of the
/// displacement over the last `heading_steps` steps, or over the whole history when that is
/// shorter than [`STATIONARY_DISPLACEMENT`]; for a stationary agent the direction of the lane
/// within `2 * LANE_HALF_WIDTH` that is best aligned with `hint` (nearest when there is no hint),
/// then `hint` itself. `None` when none of these exists (or `history` is empty).
pub fn estimate_heading(
    graph: &LaneGraph,
    history: &[[f64; 2]],
    heading_steps: usize,
    hint: Option<f64>,
) -> Option<(f64, HeadingSource)> {
    let last = *history.last()?;
    let k = heading_steps.max(1).min(history.len() - 1);
    for from in [history[history.len() - 1 - k], history[0]] {
        let d = [last[0] - from[0], last[1] - from[1]];
        if (d[0] * d[0] + d[1] * d[1]).sqrt() >= STATIONARY_DISPLACEMENT {
            return Some((d[1].atan2(d[0]), HeadingSource::Motion));
        }
    }
    let hint = hint.filter(|h| h.is_finite());
    let lanes = graph.lanes_near(last, 2.0 * LANE_HALF_WIDTH);
    let lane_dir = match hint {
        Some(h) => lanes
            .iter()
            .filter_map(|&(i, _)| graph.lane_direction_at(i, last))
            .min_by(|a, b| {
                geometry::wrap_angle(a - h)
                    .abs()
                    .total_cmp(&geometry::wrap_angle(b - h).abs())
            }),
        None => lanes
            .first()
            .and_then(|&(i, _)| graph.lane_direction_at(i, last)),
    };
    lane_dir
        .map(|h| (h, HeadingSource::Lane))
        .or(hint.map(|h| (h, HeadingSource::Hint)))
}

/// Proposes lanes (the API's candidate centerlines) for an agent with observed positions
/// `history` (map frame, oldest first, at least one point). The heading comes from [`estimate_heading`] without a hint;
/// see [`propose_with_heading`]. Non-finite positions are skipped; with no finite position at
/// all the result is a virtual proposal at the origin along +x (callers such as
/// [`crate::features::extract`] reject such input before asking).
pub fn propose(graph: &LaneGraph, history: &[[f64; 2]], cfg: &ProposalConfig) -> Proposals {
    propose_with_heading(graph, history, None, cfg)
}

/// [`propose`] with a known heading (radians, map frame), e.g. the agent frame's; `None`
/// estimates it with [`estimate_heading`] (falling back to +x when nothing gives a heading).
pub fn propose_with_heading(
    graph: &LaneGraph,
    history: &[[f64; 2]],
    heading: Option<f64>,
    cfg: &ProposalConfig,
) -> Proposals {
    let history: Vec<[f64; 2]> = history
        .iter()
        .copied()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .collect();
    let Some(&last) = history.last() else {
        return virtual_proposal([0.0, 0.0], 0.0, cfg);
    };
    let heading = heading
        .filter(|h| h.is_finite())
        .or_else(|| estimate_heading(graph, &history, HEADING_STEPS, None).map(|h| h.0))
        .unwrap_or(0.0);
    // Total observed displacement, as `filter_candidate_centerlines` measures it.
    let stationary = dist(history[0], last) < STATIONARY_DISPLACEMENT;

    let seeds = seed_lanes(graph, last, cfg.max_seed_distance);
    if seeds.is_empty() {
        return virtual_proposal(last, heading, cfg);
    }

    let travelled = geometry::polyline_length(&history);
    let speed = observed_speed(&history);
    let decision = (1.5 * speed * cfg.horizon_s + DECISION_MARGIN).max(MIN_DECISION_DISTANCE);
    let coverage_ahead =
        ((cfg.nodes.saturating_sub(1)) as f64 * cfg.node_spacing - cfg.start_behind).max(decision);
    let coverage_behind = cfg.start_behind.max(travelled) + DECISION_MARGIN;

    // Steps 2-3: lane sequences through every seed.
    let mut sequences: Vec<Vec<usize>> = Vec::new();
    for &seed in &seeds {
        let s_on_seed = geometry::project(graph.centerline(seed), last).map_or(0.0, |p| p.s);
        let behind = chain_behind(graph, seed, s_on_seed, coverage_behind, history[0]);
        let remaining = graph.lane_length(seed) - s_on_seed;
        let mut ahead = Vec::new();
        branches_ahead(
            graph,
            seed,
            remaining,
            decision,
            &mut vec![seed],
            &mut ahead,
        );
        for branch in ahead {
            let mut seq = behind.clone();
            // Both `behind` and the branch hold the seed: keep it once.
            seq.extend_from_slice(&extend_straight(graph, branch, remaining, coverage_ahead)[1..]);
            sequences.push(seq);
        }
    }
    // Step 4.
    let sequences = remove_overlapping(sequences);

    // Step 5: score every candidate.
    let mut cands: Vec<Candidate> = sequences
        .into_iter()
        .filter_map(|seq| Candidate::new(graph, seq, &history, heading, travelled, cfg))
        .collect();
    if !stationary {
        cands.retain(|c| c.dtheta.abs() <= std::f64::consts::FRAC_PI_2);
        let tol = (0.3 * travelled).max(2.0);
        let fits = |c: &Candidate| c.along_err <= tol || c.d_end <= OCCUPIED_DISTANCE;
        if cands.iter().any(fits) {
            cands.retain(fits);
        }
    }
    if cands.is_empty() {
        // Every lane near points the other way: the agent drives against the map (or the map
        // is wrong); a straight line is the honest guess.
        return virtual_proposal(last, heading, cfg);
    }
    // Step 6.
    cands.sort_by(|a, b| {
        b.score
            .total_cmp(&a.score)
            .then_with(|| a.lane_ids.cmp(&b.lane_ids))
    });
    let compare_nodes =
        (((cfg.start_behind + decision) / cfg.node_spacing.max(1e-6)).ceil() as usize + 1)
            .min(cfg.nodes);
    let mut kept: Vec<Candidate> = Vec::new();
    for c in cands {
        if kept.len() >= cfg.max_proposals.max(1) {
            break;
        }
        if !kept
            .iter()
            .any(|k| same_start(&k.nodes, &c.nodes, compare_nodes))
        {
            kept.push(c);
        }
    }
    let mut lanes: Vec<LaneProposal> = kept
        .into_iter()
        .map(|c| LaneProposal {
            lane_ids: c.lane_ids,
            polyline: c.polyline,
            nodes: c.nodes,
            score: c.score,
        })
        .collect();
    // Step 8: a free slot takes the straight line along the heading (agents leave the mapped
    // lanes: driveways, parking lots, log-map borders), unless a lane proposal already runs
    // along it.
    if lanes.len() < cfg.max_proposals {
        let worst = lanes.iter().map(|l| l.score).fold(f64::INFINITY, f64::min);
        let mut line = virtual_proposal(last, heading, cfg).lanes.remove(0);
        line.score = worst - 1.0;
        if !lanes
            .iter()
            .any(|k| same_start(&k.nodes, &line.nodes, compare_nodes))
        {
            lanes.push(line);
        }
    }
    Proposals {
        lanes,
        is_virtual: false,
    }
}

/// Whether node lists `a` and `b` agree within [`DUPLICATE_TOLERANCE`] over their first `n`
/// nodes: proposals that part only beyond the decision distance offer the agent one choice.
fn same_start(a: &[[f64; 2]], b: &[[f64; 2]], n: usize) -> bool {
    a.iter()
        .zip(b)
        .take(n)
        .all(|(p, q)| dist(*p, *q) <= DUPLICATE_TOLERANCE)
}

/// Step 1: seed lanes, nearest first.
fn seed_lanes(graph: &LaneGraph, p: [f64; 2], max_seed_distance: f64) -> Vec<usize> {
    let mut r = INITIAL_SEED_RADIUS;
    loop {
        let near = graph.lanes_near(p, r + LANE_HALF_WIDTH);
        if !near.is_empty() {
            return near.into_iter().map(|(i, _)| i).collect();
        }
        if r >= max_seed_distance {
            return Vec::new();
        }
        r = (r * 2.0).min(max_seed_distance);
    }
}

/// Mean speed over the history and over its last [`HEADING_STEPS`] steps, whichever is larger,
/// m/s.
fn observed_speed(history: &[[f64; 2]]) -> f64 {
    let n = history.len();
    if n < 2 {
        return 0.0;
    }
    let mean = geometry::polyline_length(history) / ((n - 1) as f64 * STEP_S);
    let k = HEADING_STEPS.min(n - 1);
    let recent = geometry::polyline_length(&history[n - 1 - k..]) / (k as f64 * STEP_S);
    mean.max(recent)
}

/// Step 3: predecessors of `seed`, each the one nearest `oldest`, until `needed` metres behind
/// the agent (at `s_on_seed` along the seed) are covered. Returns the chain ending with `seed`.
fn chain_behind(
    graph: &LaneGraph,
    seed: usize,
    s_on_seed: f64,
    needed: f64,
    oldest: [f64; 2],
) -> Vec<usize> {
    let mut chain = vec![seed];
    let mut covered = s_on_seed;
    let mut cur = seed;
    while covered < needed {
        let best = graph
            .predecessors(cur)
            .iter()
            .copied()
            .filter(|p| !chain.contains(p))
            .map(|p| {
                let d =
                    geometry::project(graph.centerline(p), oldest).map_or(f64::MAX, |x| x.distance);
                (p, d)
            })
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        let Some((p, _)) = best else { break };
        chain.push(p);
        covered += graph.lane_length(p);
        cur = p;
    }
    chain.reverse();
    chain
}

/// Step 2, branching part: every successor path from `cur` until `covered >= needed`.
fn branches_ahead(
    graph: &LaneGraph,
    cur: usize,
    covered: f64,
    needed: f64,
    path: &mut Vec<usize>,
    out: &mut Vec<Vec<usize>>,
) {
    if out.len() >= MAX_BRANCHES_PER_SEED {
        return;
    }
    let next: Vec<usize> = graph
        .successors(cur)
        .iter()
        .copied()
        .filter(|s| !path.contains(s))
        .collect();
    if covered >= needed || next.is_empty() {
        out.push(path.clone());
        return;
    }
    for s in next {
        path.push(s);
        branches_ahead(graph, s, covered + graph.lane_length(s), needed, path, out);
        path.pop();
    }
}

/// Step 2, straight part: extends `branch` (seed first; the agent is `seed_remaining` metres
/// before the seed's end) along the straightest successor until `needed` metres are covered.
fn extend_straight(
    graph: &LaneGraph,
    mut branch: Vec<usize>,
    seed_remaining: f64,
    needed: f64,
) -> Vec<usize> {
    let mut covered = seed_remaining
        + branch[1..]
            .iter()
            .map(|&i| graph.lane_length(i))
            .sum::<f64>();
    while covered < needed {
        // Invariant: `branch` starts with the seed, so it is never empty.
        let cur = branch[branch.len() - 1];
        let cl = graph.centerline(cur);
        let end_dir = end_direction(cl);
        let best = graph
            .successors(cur)
            .iter()
            .copied()
            .filter(|s| !branch.contains(s))
            .map(|s| {
                let d = geometry::wrap_angle(start_direction(graph.centerline(s)) - end_dir).abs();
                (s, d)
            })
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        let Some((s, _)) = best else { break };
        branch.push(s);
        covered += graph.lane_length(s);
    }
    branch
}

fn end_direction(cl: &[[f64; 2]]) -> f64 {
    let n = cl.len();
    if n < 2 {
        return 0.0;
    }
    let (a, b) = (cl[n - 2], cl[n - 1]);
    (b[1] - a[1]).atan2(b[0] - a[0])
}

fn start_direction(cl: &[[f64; 2]]) -> f64 {
    if cl.len() < 2 {
        return 0.0;
    }
    let (a, b) = (cl[0], cl[1]);
    (b[1] - a[1]).atan2(b[0] - a[0])
}

/// Step 4 (`remove_overlapping_lane_seq`): drops exact repeats and sequences contained in a
/// kept one, keeping the first of equals.
fn remove_overlapping(seqs: Vec<Vec<usize>>) -> Vec<Vec<usize>> {
    let mut kept: Vec<Vec<usize>> = Vec::new();
    for s in seqs {
        if kept.iter().any(|k| is_contained(&s, k)) {
            continue;
        }
        kept.retain(|k| !is_contained(k, &s));
        kept.push(s);
    }
    kept
}

/// Whether `a` appears as a contiguous run inside `b`.
fn is_contained(a: &[usize], b: &[usize]) -> bool {
    a.len() <= b.len() && b.windows(a.len()).any(|w| w == a)
}

/// A scored lane sequence.
struct Candidate {
    lane_ids: Vec<LaneId>,
    polyline: Vec<[f64; 2]>,
    nodes: Vec<[f64; 2]>,
    d_end: f64,
    dtheta: f64,
    along_err: f64,
    score: f64,
}

impl Candidate {
    fn new(
        graph: &LaneGraph,
        seq: Vec<usize>,
        history: &[[f64; 2]],
        heading: f64,
        travelled: f64,
        cfg: &ProposalConfig,
    ) -> Option<Candidate> {
        let mut polyline: Vec<[f64; 2]> = Vec::new();
        for &i in &seq {
            for &p in graph.centerline(i) {
                // Consecutive lanes share their junction point: keep it once.
                if polyline.last().is_none_or(|q| dist(*q, p) > 1e-6) {
                    polyline.push(p);
                }
            }
        }
        let last = *history.last()?;
        let end = geometry::project(&polyline, last)?;
        let start = geometry::project(&polyline, history[0])?;
        let cum = geometry::cumulative_lengths(&polyline);
        let dtheta = geometry::wrap_angle(geometry::heading_at(&polyline, &cum, end.s) - heading);
        let d_mean = history
            .iter()
            .filter_map(|p| geometry::project(&polyline, *p))
            .map(|p| p.distance)
            .sum::<f64>()
            / history.len() as f64;
        let along_err = ((end.s - start.s) - travelled).abs();
        let score = -(end.distance + 0.5 * d_mean + 4.0 * dtheta.abs() + 0.25 * along_err);
        let nodes = geometry::sample_by_spacing(
            &polyline,
            end.s - cfg.start_behind,
            cfg.node_spacing,
            cfg.nodes,
        );
        Some(Candidate {
            lane_ids: seq.iter().map(|&i| graph.map().lanes[i].id).collect(),
            polyline,
            nodes,
            d_end: end.distance,
            dtheta,
            along_err,
            score,
        })
    }
}

/// One straight proposal through `p` along `heading`.
fn virtual_proposal(p: [f64; 2], heading: f64, cfg: &ProposalConfig) -> Proposals {
    let (s, c) = heading.sin_cos();
    let ahead = (cfg.nodes.saturating_sub(1) as f64 * cfg.node_spacing - cfg.start_behind).max(1.0);
    let polyline = vec![
        [p[0] - c * cfg.start_behind, p[1] - s * cfg.start_behind],
        [p[0] + c * ahead, p[1] + s * ahead],
    ];
    let nodes = geometry::sample_by_spacing(&polyline, 0.0, cfg.node_spacing, cfg.nodes);
    Proposals {
        lanes: vec![LaneProposal {
            lane_ids: Vec::new(),
            polyline,
            nodes,
            score: 0.0,
        }],
        is_virtual: true,
    }
}

/// Fraction of `(proposals, target)` pairs whose target lies within `threshold` metres of at
/// least one proposal's resampled node polyline: the proposal-quality number (recall) tracked
/// for `propose`, with `target` the ground-truth position at the last future step. `None` for
/// an empty input.
pub fn proposal_recall<'a>(
    items: impl IntoIterator<Item = (&'a Proposals, [f64; 2])>,
    threshold: f64,
) -> Option<f64> {
    let (mut hit, mut total) = (0usize, 0usize);
    for (props, target) in items {
        total += 1;
        if min_distance_to_proposals(props, target) <= threshold {
            hit += 1;
        }
    }
    (total > 0).then(|| hit as f64 / total as f64)
}

/// Smallest distance from `p` to any proposal's node polyline, metres (infinite when there is no
/// proposal with 2 nodes).
pub fn min_distance_to_proposals(props: &Proposals, p: [f64; 2]) -> f64 {
    props
        .lanes
        .iter()
        .filter_map(|l| geometry::project(&l.nodes, p))
        .map(|x| x.distance)
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::VectorMap;
    use crate::map::graph::tests::{lane, map, t_junction};
    use std::sync::Arc;

    /// Positions every 0.1 s at `speed` m/s along +x ending at `end`.
    fn straight_history(end: [f64; 2], speed: f64, n: usize) -> Vec<[f64; 2]> {
        (0..n)
            .map(|k| {
                let back = (n - 1 - k) as f64 * speed * STEP_S;
                [end[0] - back, end[1]]
            })
            .collect()
    }

    #[test]
    fn straight_or_left_at_a_t_junction() {
        let g = LaneGraph::new(t_junction());
        let hist = straight_history([20.0, 0.2], 10.0, 20);
        let cfg = ProposalConfig::default();
        let props = propose(&g, &hist, &cfg);
        assert!(!props.is_virtual);
        let ids: Vec<&[LaneId]> = props.lanes.iter().map(|l| l.lane_ids.as_slice()).collect();
        // Own lane straight (predecessor 0 covers the 29 m behind, then 1, 2) ranks first, then
        // the left turn; the parallel lane 9 also qualifies (a lane change) but sits 3.3 m off.
        assert_eq!(ids[0], &[0, 1, 2]);
        assert!(ids.contains(&&[0, 1, 3][..]), "{ids:?}");
        assert!(ids.contains(&&[9][..]), "{ids:?}");
        assert_eq!(ids.len(), 3);
        for l in &props.lanes {
            assert_eq!(l.nodes.len(), cfg.nodes);
        }
        // First node 10 m behind the projection (x = 20 -> 10), 2 m apart along the lane.
        let first = &props.lanes[0];
        assert!((first.nodes[0][0] - 10.0).abs() < 1e-9 && first.nodes[0][1].abs() < 1e-9);
        for w in first.nodes.windows(2) {
            assert!((dist(w[0], w[1]) - cfg.node_spacing).abs() < 1e-9);
        }
        // 50 nodes reach x = 10 + 98 = 108, past lane 2's end at 100: extrapolated straight.
        assert!((first.nodes[49][0] - 108.0).abs() < 1e-9);
        // Straight and left fit the history equally (tie broken by lane ids); lane 9 is worse.
        assert_eq!(ids, vec![&[0, 1, 2][..], &[0, 1, 3][..], &[9][..]]);
        assert_eq!(props.lanes[0].score, props.lanes[1].score);
        assert!(props.lanes[1].score > props.lanes[2].score);
    }

    #[test]
    fn opposite_lanes_are_filtered_and_empty_maps_give_a_virtual_line() {
        // Agent drives -x on a +x lane: every candidate is misaligned -> virtual.
        let g = LaneGraph::new(map(vec![lane(
            5,
            vec![[0.0, 0.0], [100.0, 0.0]],
            vec![],
            vec![],
        )]));
        let mut hist = straight_history([50.0, 0.0], 10.0, 20);
        hist.reverse();
        let p = propose(&g, &hist, &ProposalConfig::default());
        assert!(p.is_virtual);
        let n = &p.lanes[0].nodes;
        // The history ends at x = 31 heading -x: nodes start 10 m behind, at x = 41.
        assert!((n[0][0] - 41.0).abs() < 1e-9, "{:?}", n[0]);
        assert!((n[1][0] - 39.0).abs() < 1e-9);

        let empty = LaneGraph::new(Arc::new(VectorMap::default()));
        let p = propose(
            &empty,
            &straight_history([1.0, 2.0], 5.0, 10),
            &ProposalConfig::default(),
        );
        assert!(p.is_virtual);
        assert_eq!(p.lanes.len(), 1);
        assert!(p.lanes[0].lane_ids.is_empty());
        assert_eq!(p.lanes[0].nodes.len(), 50);
        // Off-map: lane 60 m away is beyond max_seed_distance.
        let far = LaneGraph::new(map(vec![lane(
            1,
            vec![[0.0, 60.0], [100.0, 60.0]],
            vec![],
            vec![],
        )]));
        assert!(
            propose(
                &far,
                &straight_history([50.0, 0.0], 5.0, 10),
                &ProposalConfig::default()
            )
            .is_virtual
        );
        // No finite position at all: documented fallback, no panic.
        assert!(propose(&g, &[[f64::NAN, 0.0]], &ProposalConfig::default()).is_virtual);
        assert!(propose(&g, &[], &ProposalConfig::default()).is_virtual);
    }

    #[test]
    fn stationary_agent_takes_the_lane_heading() {
        // Lane along +y; the agent stands still on it.
        let g = LaneGraph::new(map(vec![lane(
            1,
            vec![[0.0, -50.0], [0.0, 50.0]],
            vec![],
            vec![],
        )]));
        let hist = vec![[0.3, 0.0]; 20];
        let (h, src) = estimate_heading(&g, &hist, 5, None).unwrap();
        assert_eq!(src, HeadingSource::Lane);
        assert!((h - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        let p = propose(&g, &hist, &ProposalConfig::default());
        assert!(!p.is_virtual);
        assert!((p.lanes[0].nodes[0][1] + 10.0).abs() < 1e-9);
        // Off-map and stationary: the hint, then nothing.
        let empty = LaneGraph::new(Arc::new(VectorMap::default()));
        assert_eq!(
            estimate_heading(&empty, &hist, 5, Some(1.0)),
            Some((1.0, HeadingSource::Hint))
        );
        assert_eq!(estimate_heading(&empty, &hist, 5, None), None);
        // Moving: the displacement.
        let (h, src) =
            estimate_heading(&empty, &straight_history([0.0, 0.0], 5.0, 10), 5, None).unwrap();
        assert_eq!(src, HeadingSource::Motion);
        assert!(h.abs() < 1e-12);
    }

    #[test]
    fn overlap_removal_and_recall() {
        let seqs = vec![vec![1, 2, 3], vec![2, 3], vec![1, 2, 3], vec![1, 2, 4]];
        assert_eq!(remove_overlapping(seqs), vec![vec![1, 2, 3], vec![1, 2, 4]]);
        let g = LaneGraph::new(t_junction());
        let p = propose(
            &g,
            &straight_history([30.0, 0.0], 10.0, 20),
            &ProposalConfig::default(),
        );
        // On the straight: hit; 1.5 m off: hit at threshold 2; on the left-turn's end: hit; far: miss.
        assert_eq!(
            proposal_recall([(&p, [60.0, 0.0]), (&p, [60.0, 1.5])], 2.0),
            Some(1.0)
        );
        assert_eq!(
            proposal_recall([(&p, [60.0, 40.0]), (&p, [80.0, 30.0])], 2.0),
            Some(0.5)
        );
        assert_eq!(proposal_recall(std::iter::empty(), 2.0), None);
    }
}
