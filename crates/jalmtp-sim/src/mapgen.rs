//! Procedural road networks: one junction (four-way, T, fork or merge) whose arms are straight
//! or curved roads with 1-3 lanes per direction, cut into lane segments like Argoverse 2 maps,
//! with connector lanes through the junction, parking spots and sidewalks.
//!
//! Geometry: the junction sits at the origin (then the whole map is rotated and shifted). Each
//! arm has a reference line leaving the junction; outgoing lanes lie right of it, incoming lanes
//! left of it (right-hand traffic); one-way arms centre their lanes on it.

use std::f64::consts::PI;

use jalmtp_data::map::{DrivableArea, LaneSegment, Point3};
use jalmtp_data::{LaneId, VectorMap};
use rand::Rng;

use crate::config::MapConfig;
use crate::rng::{uniform, weighted_index};

/// Which template a procedural map follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Layout {
    /// Four-way intersection.
    FourWay,
    /// T intersection.
    TJunction,
    /// One-way road splitting into a through road and an exit.
    Fork,
    /// On-ramp joining a one-way road.
    Merge,
}

/// A fixed-time signal plan: phases in order, each green then yellow then all-red.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SignalPlan {
    pub greens: Vec<f64>,
    pub yellow: f64,
    pub all_red: f64,
    pub offset: f64,
}

/// Signal aspect for one phase group.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Light {
    Green,
    Yellow,
    Red,
}

impl SignalPlan {
    fn cycle(&self) -> f64 {
        self.greens
            .iter()
            .map(|g| g + self.yellow + self.all_red)
            .sum()
    }

    /// Aspect shown to `group` at time `t`, seconds.
    pub fn light(&self, t: f64, group: usize) -> Light {
        let cycle = self.cycle();
        if cycle <= 0.0 {
            return Light::Green;
        }
        let mut p = (t + self.offset).rem_euclid(cycle);
        for (i, g) in self.greens.iter().enumerate() {
            if p < *g {
                return if i == group { Light::Green } else { Light::Red };
            }
            p -= g;
            if p < self.yellow {
                return if i == group {
                    Light::Yellow
                } else {
                    Light::Red
                };
            }
            p -= self.yellow + self.all_red;
            if p < 0.0 {
                return Light::Red;
            }
        }
        Light::Red
    }
}

/// A parking spot: centre and heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ParkSpot {
    pub pos: [f64; 2],
    pub heading: f64,
}

/// What the generator adds to the lanes: signals, parking, sidewalks.
#[derive(Debug, Clone)]
pub(crate) struct Extras {
    pub layout: Option<Layout>,
    pub plans: Vec<SignalPlan>,
    /// Lane id -> (plan, phase group) for connector lanes under signal control.
    pub signal_of: Vec<(LaneId, usize, usize)>,
    pub parking: Vec<ParkSpot>,
    pub sidewalks: Vec<Vec<[f64; 2]>>,
}

#[derive(Debug, Clone)]
struct Arm {
    /// Outward direction at the junction.
    angle: f64,
    /// Distance of the arm's start from the junction centre.
    start_r: f64,
    length: f64,
    kappa: f64,
    n_in: usize,
    n_out: usize,
    /// Lateral shift of the reference line (used to line up one-way roads).
    shift: f64,
}

impl Arm {
    /// Point at arc length `u` of the reference line, offset `o` to its left; and heading.
    fn point(&self, u: f64, o: f64) -> ([f64; 2], f64) {
        let h0 = self.angle;
        let s0 = [self.start_r * h0.cos(), self.start_r * h0.sin()];
        let (p, h) = if self.kappa.abs() < 1e-9 {
            ([s0[0] + u * h0.cos(), s0[1] + u * h0.sin()], h0)
        } else {
            let h = h0 + self.kappa * u;
            (
                [
                    s0[0] + (h.sin() - h0.sin()) / self.kappa,
                    s0[1] - (h.cos() - h0.cos()) / self.kappa,
                ],
                h,
            )
        };
        let o = o + self.shift;
        ([p[0] - o * h.sin(), p[1] + o * h.cos()], h)
    }

    /// Lateral offsets (left of the outward direction) of the outgoing lanes, leftmost first.
    fn out_offsets(&self, w: f64) -> Vec<f64> {
        if self.n_in == 0 {
            (0..self.n_out)
                .map(|k| ((self.n_out as f64 - 1.0) / 2.0 - k as f64) * w)
                .collect()
        } else {
            (0..self.n_out).map(|k| -(k as f64 + 0.5) * w).collect()
        }
    }

    /// Lateral offsets of the incoming lanes, leftmost (in their driving direction) first.
    fn in_offsets(&self, w: f64) -> Vec<f64> {
        if self.n_out == 0 {
            (0..self.n_in)
                .map(|k| -((self.n_in as f64 - 1.0) / 2.0 - k as f64) * w)
                .collect()
        } else {
            (0..self.n_in).map(|k| (k as f64 + 0.5) * w).collect()
        }
    }

    /// Offsets of the road's left and right edges (relative to the outward direction).
    fn edges(&self, w: f64) -> (f64, f64) {
        let all: Vec<f64> = self
            .out_offsets(w)
            .into_iter()
            .chain(self.in_offsets(w))
            .collect();
        let hi = all.iter().copied().fold(f64::MIN, f64::max) + w / 2.0;
        let lo = all.iter().copied().fold(f64::MAX, f64::min) - w / 2.0;
        (hi, lo)
    }
}

fn p3(p: [f64; 2]) -> Point3 {
    Point3 {
        x: p[0],
        y: p[1],
        z: 0.0,
    }
}

struct Builder {
    lanes: Vec<LaneSegment>,
    next_id: LaneId,
    w: f64,
}

impl Builder {
    fn add(
        &mut self,
        center: Vec<[f64; 2]>,
        left: Vec<[f64; 2]>,
        right: Vec<[f64; 2]>,
        marks: (&str, &str),
        is_intersection: bool,
    ) -> LaneId {
        let id = self.next_id;
        self.next_id += 1;
        self.lanes.push(LaneSegment {
            is_intersection,
            left_boundary: left.into_iter().map(p3).collect(),
            right_boundary: right.into_iter().map(p3).collect(),
            left_mark_type: marks.0.to_string(),
            right_mark_type: marks.1.to_string(),
            ..LaneSegment::vehicle(id, center)
        });
        id
    }

    fn lane_mut(&mut self, id: LaneId) -> &mut LaneSegment {
        // Ids are handed out sequentially from the first lane's id, so this is an index.
        let first = self.lanes[0].id;
        &mut self.lanes[(id - first) as usize]
    }

    fn link(&mut self, from: LaneId, to: LaneId) {
        self.lane_mut(from).successors.push(to);
        self.lane_mut(to).predecessors.push(from);
    }

    /// Lane along `arm` between `u0` and `u1` at offset `o`, outward or inward.
    fn arm_lane(
        &mut self,
        arm: &Arm,
        u0: f64,
        u1: f64,
        o: f64,
        outward: bool,
        marks: (&str, &str),
    ) -> LaneId {
        let len = u1 - u0;
        let n = if arm.kappa.abs() < 1e-9 {
            ((len / 10.0).ceil() as usize).max(1) + 1
        } else {
            ((len / 2.5).ceil() as usize).max(1) + 1
        };
        let hw = self.w / 2.0;
        let mut c = Vec::with_capacity(n);
        let mut l = Vec::with_capacity(n);
        let mut r = Vec::with_capacity(n);
        for k in 0..n {
            let u = u0 + len * k as f64 / (n - 1) as f64;
            c.push(arm.point(u, o).0);
            // Left of the driving direction: +N outward, -N inward.
            let sign = if outward { 1.0 } else { -1.0 };
            l.push(arm.point(u, o + sign * hw).0);
            r.push(arm.point(u, o - sign * hw).0);
        }
        if !outward {
            c.reverse();
            l.reverse();
            r.reverse();
        }
        self.add(c, l, r, marks, false)
    }

    /// Cubic Bezier connector from `p0` (heading `h0`) to `p3` (heading `h3`).
    fn connector(
        &mut self,
        p0: [f64; 2],
        h0: f64,
        p3: [f64; 2],
        h3: f64,
        is_intersection: bool,
    ) -> LaneId {
        let chord = (p3[0] - p0[0]).hypot(p3[1] - p0[1]);
        let d = 0.4 * chord;
        let c1 = [p0[0] + d * h0.cos(), p0[1] + d * h0.sin()];
        let c2 = [p3[0] - d * h3.cos(), p3[1] - d * h3.sin()];
        let n = ((chord / 1.5).ceil() as usize).max(4) + 1;
        let hw = self.w / 2.0;
        let (mut c, mut l, mut r) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..n {
            let t = k as f64 / (n - 1) as f64;
            let mt = 1.0 - t;
            let b = |i: usize| {
                mt * mt * mt * p0[i]
                    + 3.0 * mt * mt * t * c1[i]
                    + 3.0 * mt * t * t * c2[i]
                    + t * t * t * p3[i]
            };
            let db = |i: usize| {
                3.0 * mt * mt * (c1[i] - p0[i])
                    + 6.0 * mt * t * (c2[i] - c1[i])
                    + 3.0 * t * t * (p3[i] - c2[i])
            };
            let p = [b(0), b(1)];
            let (dx, dy) = (db(0), db(1));
            let h = if dx.hypot(dy) > 1e-9 {
                dy.atan2(dx)
            } else {
                h0
            };
            let nrm = [-h.sin(), h.cos()];
            c.push(p);
            l.push([p[0] + hw * nrm[0], p[1] + hw * nrm[1]]);
            r.push([p[0] - hw * nrm[0], p[1] - hw * nrm[1]]);
        }
        self.add(c, l, r, ("NONE", "NONE"), is_intersection)
    }
}

/// Lane ids of one arm: `out[seg][k]`, `inn[seg][k]` (segment 0 touches the junction).
struct ArmLanes {
    out: Vec<Vec<LaneId>>,
    inn: Vec<Vec<LaneId>>,
}

fn split_points(rng: &mut impl Rng, length: f64, seg: [f64; 2]) -> Vec<f64> {
    let mut u = vec![0.0];
    let mut at = 0.0;
    loop {
        let step = uniform(rng, seg);
        if at + step + seg[0] * 0.5 >= length {
            break;
        }
        at += step;
        u.push(at);
    }
    u.push(length);
    u
}

// Indices tie lane ids across segments and lanes, so index loops read clearest.
#[allow(clippy::needless_range_loop)]
fn build_arm(b: &mut Builder, rng: &mut impl Rng, arm: &Arm, seg: [f64; 2]) -> ArmLanes {
    let w = b.w;
    let us = split_points(rng, arm.length, seg);
    let oo = arm.out_offsets(w);
    let io = arm.in_offsets(w);
    let two_way = arm.n_in > 0 && arm.n_out > 0;
    let mark = |k: usize, n: usize, side_left: bool| -> &'static str {
        if side_left {
            if k > 0 {
                "DASHED_WHITE"
            } else if two_way {
                "DOUBLE_SOLID_YELLOW"
            } else {
                "SOLID_YELLOW"
            }
        } else if k + 1 < n {
            "DASHED_WHITE"
        } else {
            "SOLID_WHITE"
        }
    };
    let mut out = Vec::new();
    let mut inn = Vec::new();
    for wnd in us.windows(2) {
        // One direction's lanes of this segment; outward first, as ids follow creation order.
        let mut side = |offsets: &[f64], outward: bool| -> Vec<LaneId> {
            let n = offsets.len();
            (0..n)
                .map(|k| {
                    let marks = (mark(k, n, true), mark(k, n, false));
                    b.arm_lane(arm, wnd[0], wnd[1], offsets[k], outward, marks)
                })
                .collect()
        };
        out.push(side(&oo, true));
        inn.push(side(&io, false));
    }
    for segs in [&out, &inn] {
        for ids in segs.iter() {
            for k in 0..ids.len() {
                if k > 0 {
                    b.lane_mut(ids[k]).left_neighbor = Some(ids[k - 1]);
                }
                if k + 1 < ids.len() {
                    b.lane_mut(ids[k]).right_neighbor = Some(ids[k + 1]);
                }
            }
        }
    }
    for j in 0..out.len().saturating_sub(1) {
        for k in 0..arm.n_out {
            b.link(out[j][k], out[j + 1][k]);
        }
        for k in 0..arm.n_in {
            b.link(inn[j + 1][k], inn[j][k]);
        }
    }
    ArmLanes { out, inn }
}

fn lanes_count(rng: &mut impl Rng, cfg: &MapConfig) -> usize {
    let [lo, hi] = cfg.lanes_per_direction;
    rng.random_range(lo..=hi)
}

/// Arms, lane-level moves (in arm, in lane, out arm, out lane) and each arm's signal phase of
/// one layout.
struct LayoutPlan {
    arms: Vec<Arm>,
    moves: Vec<(usize, usize, usize, usize)>,
    phases_of_arm: Vec<usize>,
}

/// A uniform angle jitter in `[-jitter, jitter]`.
fn jitter(rng: &mut dyn rand::RngCore, cfg: &MapConfig) -> f64 {
    (rng.random::<f64>() * 2.0 - 1.0) * cfg.angle_jitter_deg.to_radians()
}

/// A four-way or T junction: arm angles around `theta0`, then the arms, then the moves.
fn junction_layout(cfg: &MapConfig, rng: &mut impl Rng, layout: Layout, theta0: f64) -> LayoutPlan {
    let jit = |rng: &mut dyn rand::RngCore| jitter(rng, cfg);
    let angles: Vec<f64> = if layout == Layout::FourWay {
        (0..4)
            .map(|i| theta0 + i as f64 * PI / 2.0 + jit(rng))
            .collect()
    } else {
        // Through road (arms 0 and 1) and the stem (arm 2).
        vec![
            theta0 + jit(rng),
            theta0 + PI + jit(rng),
            theta0 + PI / 2.0 + jit(rng),
        ]
    };
    let phases_of_arm = if layout == Layout::FourWay {
        vec![0, 1, 0, 1]
    } else {
        vec![0, 0, 1]
    };
    let arms = junction_arms(cfg, rng, &angles);
    let moves = junction_moves(&arms);
    LayoutPlan {
        arms,
        moves,
        phases_of_arm,
    }
}

/// The arms of a junction at `angles`: lane counts, a common start radius that keeps the
/// widest arms apart, lengths and bends.
fn junction_arms(cfg: &MapConfig, rng: &mut impl Rng, angles: &[f64]) -> Vec<Arm> {
    let w = cfg.lane_width;
    let arm_len = |rng: &mut dyn rand::RngCore| uniform(rng, cfg.arm_length);
    let mut arms = Vec::with_capacity(angles.len());
    let counts: Vec<(usize, usize)> = angles
        .iter()
        .map(|_| {
            let n = lanes_count(rng, cfg);
            // Mostly symmetric roads; sometimes one more lane towards the junction.
            let m = if n < 3 && rng.random::<f64>() < 0.25 {
                n + 1
            } else {
                n
            };
            (m, n)
        })
        .collect();
    let wmax = counts
        .iter()
        .map(|(a, b)| (*a.max(b)) as f64 * w)
        .fold(0.0, f64::max)
        + 1.0;
    // Smallest gap between angularly adjacent arms.
    let mut sorted: Vec<f64> = angles.iter().map(|a| a.rem_euclid(2.0 * PI)).collect();
    sorted.sort_by(f64::total_cmp);
    let gaps: Vec<f64> = (0..sorted.len())
        .map(|i| (sorted[(i + 1) % sorted.len()] - sorted[i]).rem_euclid(2.0 * PI))
        .collect();
    let min_gap = gaps.iter().copied().fold(PI, f64::min);
    let r = (wmax + 2.5) / (min_gap / 2.0).tan();
    for (i, &a) in angles.iter().enumerate() {
        // Bend limited so neighbours keep >= 40 degrees apart even if both bend
        // towards each other.
        let side_gap = angles
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, b)| {
                let d = (b - a).rem_euclid(2.0 * PI);
                d.min(2.0 * PI - d)
            })
            .fold(PI, f64::min);
        let max_bend = cfg
            .max_arm_bend_deg
            .to_radians()
            .min(((side_gap - 40f64.to_radians()) / 2.0).max(0.0));
        let length = arm_len(rng);
        let bend = if rng.random::<f64>() < cfg.curved_arm_prob {
            (rng.random::<f64>() * 2.0 - 1.0) * max_bend
        } else {
            0.0
        };
        arms.push(Arm {
            angle: a,
            start_r: r,
            length,
            kappa: bend / length,
            n_in: counts[i].0,
            n_out: counts[i].1,
            shift: 0.0,
        });
    }
    arms
}

/// Which in-lane of each arm continues into which out-lane: straight on lane by lane, left
/// turns from the leftmost lane, right turns from the rightmost, a T stem's middle lanes
/// towards the nearer side.
#[allow(clippy::needless_range_loop)]
fn junction_moves(arms: &[Arm]) -> Vec<(usize, usize, usize, usize)> {
    let mut moves = Vec::new();
    for a in 0..arms.len() {
        let travel = arms[a].angle + PI;
        let mut straight = None;
        let mut lefts = Vec::new();
        let mut rights = Vec::new();
        for bi in 0..arms.len() {
            if bi == a {
                continue;
            }
            let d = (arms[bi].angle - travel + PI).rem_euclid(2.0 * PI) - PI;
            if d.abs() < PI / 4.0 {
                straight = Some(bi);
            } else if d > 0.0 {
                lefts.push(bi);
            } else {
                rights.push(bi);
            }
        }
        let n_in = arms[a].n_in;
        for k in 0..n_in {
            let mut any = false;
            if let Some(s) = straight
                && (k < arms[s].n_out || (k + 1 == n_in && rights.is_empty()))
            {
                moves.push((a, k, s, k.min(arms[s].n_out - 1)));
                any = true;
            }
            if k == 0 {
                for &bi in &lefts {
                    moves.push((a, k, bi, 0));
                    any = true;
                }
            }
            if k + 1 == n_in {
                for &bi in &rights {
                    moves.push((a, k, bi, arms[bi].n_out - 1));
                    any = true;
                }
            }
            if !any {
                // Middle lane of a T stem: turn towards the nearer side.
                if 2 * k < n_in
                    && let Some(&bi) = lefts.first()
                {
                    moves.push((a, k, bi, k.min(arms[bi].n_out - 1)));
                } else if let Some(&bi) = rights.first() {
                    let off = n_in - 1 - k;
                    moves.push((a, k, bi, arms[bi].n_out - 1 - off.min(arms[bi].n_out - 1)));
                } else if let Some(&bi) = lefts.first() {
                    moves.push((a, k, bi, k.min(arms[bi].n_out - 1)));
                }
            }
        }
    }
    moves
}

/// A fork (one road splits in two) or a merge (two roads join), the side road on a random side.
fn fork_merge_layout(
    cfg: &MapConfig,
    rng: &mut impl Rng,
    layout: Layout,
    theta0: f64,
) -> LayoutPlan {
    let w = cfg.lane_width;
    let arm_len = |rng: &mut dyn rand::RngCore| uniform(rng, cfg.arm_length);
    let mut moves = Vec::new();
    let n = lanes_count(rng, cfg);
    let side_left = rng.random::<bool>();
    let ds =
        uniform(rng, [22f64.to_radians(), 35f64.to_radians()]) * if side_left { 1.0 } else { -1.0 };
    let dt = (rng.random::<f64>() * 2.0 - 1.0) * 5f64.to_radians();
    let sep = ((n as f64 + 1.0) * w / 2.0 + 2.5) / (ds - dt).abs().sin();
    let trunk_len = arm_len(rng);
    let bend = |rng: &mut dyn rand::RngCore, away: f64| {
        if rng.random::<f64>() < cfg.curved_arm_prob {
            away * rng.random::<f64>() * cfg.max_arm_bend_deg.to_radians() * 0.5
        } else {
            0.0
        }
    };
    let fork = layout == Layout::Fork;
    // Trunk: the shared one-way road. Branches leave opposite to it.
    let trunk = Arm {
        angle: theta0,
        start_r: 2.0,
        length: trunk_len,
        kappa: 0.0,
        n_in: if fork { n } else { 0 },
        n_out: if fork { 0 } else { n },
        shift: 0.0,
    };
    let through_len = arm_len(rng);
    let side_len = arm_len(rng);
    let sgn = if side_left { 1.0 } else { -1.0 };
    // For a fork, branches run away from the trunk; "away from the sibling" is the
    // side's own direction. For a merge the arms point backwards, mirrored.
    let dir = if fork { 1.0 } else { -1.0 };
    let through = Arm {
        angle: theta0 + PI + dir * dt,
        start_r: sep,
        length: through_len,
        kappa: bend(rng, -sgn * dir) / through_len,
        n_in: if fork { 0 } else { n },
        n_out: if fork { n } else { 0 },
        shift: 0.0,
    };
    let side = Arm {
        angle: theta0 + PI + dir * ds,
        start_r: sep,
        length: side_len,
        kappa: bend(rng, sgn * dir) / side_len,
        n_in: if fork { 0 } else { 1 },
        n_out: if fork { 1 } else { 0 },
        shift: 0.0,
    };
    let arms = vec![trunk, through, side];
    // The lane next to the side road is the choice (fork) or merge (merge) lane.
    let edge_lane = if side_left { 0 } else { n - 1 };
    for k in 0..n {
        if fork {
            moves.push((0, k, 1, k));
        } else {
            moves.push((1, k, 0, k));
        }
    }
    if fork {
        moves.push((0, edge_lane, 2, 0));
    } else {
        moves.push((2, 0, 0, edge_lane));
    }
    LayoutPlan {
        arms,
        moves,
        phases_of_arm: Vec::new(),
    }
}

/// Parking spots on the right of two-way arms, sidewalks along both edges (junctions only) and
/// each arm's drivable area.
fn roadside(
    arms: &[Arm],
    w: f64,
    junction: bool,
    rng: &mut impl Rng,
) -> (Vec<ParkSpot>, Vec<Vec<[f64; 2]>>, Vec<DrivableArea>) {
    let mut parking = Vec::new();
    let mut sidewalks = Vec::new();
    let mut areas = Vec::new();
    for (i, arm) in arms.iter().enumerate() {
        let (hi, lo) = arm.edges(w);
        let n = ((arm.length / 5.0).ceil() as usize).max(1) + 1;
        let us: Vec<f64> = (0..n)
            .map(|k| arm.length * k as f64 / (n - 1) as f64)
            .collect();
        if junction {
            let from = 12.0_f64.min(arm.length * 0.3);
            let ws = |o: f64| {
                us.iter()
                    .filter(|u| **u >= from)
                    .map(|&u| arm.point(u, o).0)
                    .collect::<Vec<_>>()
            };
            sidewalks.push(ws(hi + 2.5));
            sidewalks.push(ws(lo - 2.5));
        }
        let mut boundary: Vec<Point3> = us.iter().map(|&u| p3(arm.point(u, hi).0)).collect();
        boundary.extend(us.iter().rev().map(|&u| p3(arm.point(u, lo).0)));
        areas.push(DrivableArea {
            id: 1 + i as u64,
            boundary,
        });
        for (outward, edge) in [(true, lo), (false, hi)] {
            let exists = if outward { arm.n_out > 0 } else { arm.n_in > 0 };
            if !exists {
                continue;
            }
            let o = if outward { edge - 1.1 } else { edge + 1.1 };
            let mut u = 20.0 + rng.random::<f64>() * 20.0;
            while u < arm.length - 10.0 {
                let (p, h) = arm.point(u, o);
                parking.push(ParkSpot {
                    pos: p,
                    heading: if outward { h } else { h + PI },
                });
                u += 7.0 + rng.random::<f64>() * 10.0;
            }
        }
    }
    (parking, sidewalks, areas)
}

/// Generates a procedural map. `name` becomes the map's name.
pub(crate) fn generate(
    cfg: &MapConfig,
    rng: &mut impl Rng,
    name: &str,
) -> (VectorMap, Extras, SignalSeed) {
    let l = &cfg.layouts;
    let layout = match weighted_index(rng, &[l.four_way, l.t_junction, l.fork, l.merge]) {
        Some(0) | None => Layout::FourWay,
        Some(1) => Layout::TJunction,
        Some(2) => Layout::Fork,
        _ => Layout::Merge,
    };
    let w = cfg.lane_width;
    let theta0 = rng.random::<f64>() * 2.0 * PI;
    let LayoutPlan {
        arms,
        moves,
        phases_of_arm,
    } = match layout {
        Layout::FourWay | Layout::TJunction => junction_layout(cfg, rng, layout, theta0),
        Layout::Fork | Layout::Merge => fork_merge_layout(cfg, rng, layout, theta0),
    };
    let mut b = Builder {
        lanes: Vec::new(),
        next_id: rng.random_range(1_000u64..9_000) * 10_000,
        w,
    };
    let built: Vec<ArmLanes> = arms
        .iter()
        .map(|a| build_arm(&mut b, rng, a, cfg.segment_length))
        .collect();
    let junction = matches!(layout, Layout::FourWay | Layout::TJunction);
    let mut connectors: Vec<(LaneId, usize)> = Vec::new();
    for &(a, k, bi, m) in &moves {
        let from = built[a].inn[0][k];
        let to = built[bi].out[0][m];
        let (p0, h0) = {
            let o = arms[a].in_offsets(w)[k];
            let (p, h) = arms[a].point(0.0, o);
            (p, h + PI)
        };
        let (p3, h3) = arms[bi].point(0.0, arms[bi].out_offsets(w)[m]);
        let id = b.connector(p0, h0, p3, h3, junction);
        b.link(from, id);
        b.link(id, to);
        connectors.push((id, a));
    }
    let (mut parking, mut sidewalks, mut areas) = roadside(&arms, w, junction, rng);
    // Rotate nothing (theta0 already rotates); shift the whole map away from the origin.
    let shift = [
        uniform(rng, [-3000.0, 3000.0]),
        uniform(rng, [-3000.0, 3000.0]),
    ];
    let mv = |p: &mut [f64; 2]| {
        p[0] += shift[0];
        p[1] += shift[1];
    };
    for lane in &mut b.lanes {
        lane.centerline.iter_mut().for_each(mv);
        for q in lane
            .left_boundary
            .iter_mut()
            .chain(lane.right_boundary.iter_mut())
        {
            q.x += shift[0];
            q.y += shift[1];
        }
    }
    for a in &mut areas {
        for q in &mut a.boundary {
            q.x += shift[0];
            q.y += shift[1];
        }
    }
    parking.iter_mut().for_each(|p| mv(&mut p.pos));
    sidewalks.iter_mut().for_each(|s| s.iter_mut().for_each(mv));
    let map = VectorMap {
        name: name.to_string(),
        lanes: b.lanes,
        drivable_areas: areas,
        pedestrian_crossings: Vec::new(),
    };
    let extras = Extras {
        layout: Some(layout),
        plans: Vec::new(),
        signal_of: Vec::new(),
        parking,
        sidewalks,
    };
    let seed = SignalSeed {
        junction,
        connectors,
        phases_of_arm,
    };
    (map, extras, seed)
}

/// What is needed to put signals on a generated junction.
pub(crate) struct SignalSeed {
    junction: bool,
    connectors: Vec<(LaneId, usize)>,
    phases_of_arm: Vec<usize>,
}

/// Adds a fixed-time plan to `extras` with probability `signalized_prob`.
pub(crate) fn add_signals(
    extras: &mut Extras,
    seed: &SignalSeed,
    cfg: &crate::config::SignalConfig,
    rng: &mut impl Rng,
) {
    if !seed.junction || rng.random::<f64>() >= cfg.signalized_prob {
        return;
    }
    let n_phases = seed
        .phases_of_arm
        .iter()
        .copied()
        .max()
        .map_or(0, |m| m + 1);
    let plan = SignalPlan {
        greens: (0..n_phases).map(|_| uniform(rng, cfg.green)).collect(),
        yellow: cfg.yellow,
        all_red: cfg.all_red,
        offset: 0.0,
    };
    let cycle = plan.cycle();
    let plan = SignalPlan {
        offset: rng.random::<f64>() * cycle,
        ..plan
    };
    extras.plans.push(plan);
    for &(id, arm) in &seed.connectors {
        extras.signal_of.push((id, 0, seed.phases_of_arm[arm]));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signal_plan_cycles() {
        let p = SignalPlan {
            greens: vec![10.0, 5.0],
            yellow: 3.0,
            all_red: 2.0,
            offset: 0.0,
        };
        assert_eq!(p.light(0.0, 0), Light::Green);
        assert_eq!(p.light(0.0, 1), Light::Red);
        assert_eq!(p.light(11.0, 0), Light::Yellow);
        assert_eq!(p.light(14.0, 0), Light::Red);
        assert_eq!(p.light(14.0, 1), Light::Red);
        assert_eq!(p.light(16.0, 1), Light::Green);
        assert_eq!(p.light(16.0 + 25.0, 1), Light::Green);
        assert_eq!(p.light(21.5, 1), Light::Yellow);
    }
}
