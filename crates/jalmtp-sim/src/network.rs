//! The simulator's view of a [`VectorMap`]: lane geometry with arc lengths, a curvature speed
//! profile, topology as indices, turn classes of successors and conflict zones between lanes
//! that cross, merge or diverge. Built once per map and shared by every scenario on it.

use std::collections::HashMap;

use jalmtp_data::geometry::{cumulative_lengths, heading_at, point_at, project, wrap_angle};
use jalmtp_data::{LaneId, VectorMap};

use crate::error::{SimError, SimResult};

/// Spacing of the curvature speed profile, metres.
pub(crate) const CURVE_STEP: f64 = 2.0;
/// Two lanes conflict when their centerlines come closer than this, metres (adjacent parallel
/// lanes are 3.5 m apart and do not).
const CONFLICT_DETECT: f64 = 2.0;
/// A conflict zone covers the stretch of a lane within this distance of the other lane's
/// centerline: half a car length plus half a bus width, with margin, so bodies in the two
/// lanes can only touch inside the zones.
const CONFLICT_ZONE: f64 = 5.0;

/// Direction of a successor relative to the straightest one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Turn {
    /// The straightest successor (heading change under ~35 degrees).
    Straight,
    /// Turning left of straight.
    Left,
    /// Turning right of straight.
    Right,
}

/// Stretches of two lanes where vehicles on them could touch.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Conflict {
    /// The other lane (index).
    pub other: usize,
    /// Zone on the other lane, arc length `[start, end]`.
    pub other_zone: [f64; 2],
}

/// One lane, ready for simulation.
#[derive(Debug, Clone)]
pub(crate) struct Lane {
    pub id: LaneId,
    pub pts: Vec<[f64; 2]>,
    pub cum: Vec<f64>,
    pub len: f64,
    pub succ: Vec<usize>,
    pub pred: Vec<usize>,
    pub left: Option<usize>,
    pub right: Option<usize>,
    pub is_intersection: bool,
    /// Turn class of each successor (aligned with `succ`).
    pub succ_turn: Vec<Turn>,
    /// Index into `succ` of the straightest successor.
    pub straight_succ: Option<usize>,
    /// Conflicts with other lanes; entering this lane needs them free.
    pub conflicts: Vec<Conflict>,
    /// Largest conflict zone end on this lane (claims are released once past it).
    pub zone_end: f64,
    /// Curvature speed limit at `k * CURVE_STEP`, m/s.
    pub vcurve: Vec<f64>,
    /// Signal (plan index, phase group) controlling entry, where there is one.
    pub signal: Option<(usize, usize)>,
}

impl Lane {
    /// Point at arc length `s`.
    pub fn point(&self, s: f64) -> [f64; 2] {
        point_at(&self.pts, &self.cum, s)
    }

    /// Tangent heading at arc length `s`.
    pub fn heading(&self, s: f64) -> f64 {
        heading_at(&self.pts, &self.cum, s)
    }

    /// Curvature speed limit at `s`.
    pub fn vcurve_at(&self, s: f64) -> f64 {
        let k = ((s / CURVE_STEP).round().max(0.0) as usize).min(self.vcurve.len() - 1);
        self.vcurve[k]
    }
}

/// All lanes of a map as indices.
#[derive(Debug, Clone)]
pub(crate) struct Network {
    pub lanes: Vec<Lane>,
}

fn bbox(pts: &[[f64; 2]]) -> [f64; 4] {
    let mut b = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
    for p in pts {
        b[0] = b[0].min(p[0]);
        b[1] = b[1].min(p[1]);
        b[2] = b[2].max(p[0]);
        b[3] = b[3].max(p[1]);
    }
    b
}

/// Samples of `a` every metre and their distance to polyline `b`.
fn distances(a: &Lane, b: &Lane) -> Vec<(f64, f64)> {
    let n = (a.len.ceil() as usize).max(1);
    (0..=n)
        .map(|k| {
            let s = a.len * k as f64 / n as f64;
            let d = project(&b.pts, a.point(s)).map_or(f64::MAX, |p| p.distance);
            (s, d)
        })
        .collect()
}

fn zone(samples: &[(f64, f64)], len: f64) -> Option<[f64; 2]> {
    let inside: Vec<f64> = samples
        .iter()
        .filter(|(_, d)| *d < CONFLICT_ZONE)
        .map(|(s, _)| *s)
        .collect();
    let (lo, hi) = (inside.first()?, inside.last()?);
    Some([(lo - 1.0).max(0.0), (hi + 1.0).min(len)])
}

/// Successor and predecessor lists made symmetric: some maps list only one side. `fwd` and
/// `back` pick the two lists, so one pass serves both directions.
fn mirror(
    lanes: &mut [Lane],
    fwd: fn(&mut Lane) -> &mut Vec<usize>,
    back: fn(&mut Lane) -> &mut Vec<usize>,
) {
    for i in 0..lanes.len() {
        for k in 0..fwd(&mut lanes[i]).len() {
            let j = fwd(&mut lanes[i])[k];
            let list = back(&mut lanes[j]);
            if !list.contains(&i) {
                list.push(i);
            }
        }
    }
}

impl Lane {
    /// Curvature speed limit every `CURVE_STEP` metres: the speed at which the lateral
    /// acceleration on the local curvature stays at `max_lat_accel`.
    fn curvature_profile(&self, max_lat_accel: f64) -> Vec<f64> {
        let m = (self.len / CURVE_STEP).ceil() as usize + 1;
        let heads: Vec<f64> = (0..m)
            .map(|k| heading_at(&self.pts, &self.cum, k as f64 * CURVE_STEP))
            .collect();
        (0..m)
            .map(|k| {
                let (a, b) = (k.saturating_sub(1), (k + 1).min(m - 1));
                if a == b {
                    return f64::INFINITY;
                }
                let kappa = wrap_angle(heads[b] - heads[a]).abs() / ((b - a) as f64 * CURVE_STEP);
                (max_lat_accel / kappa.max(1e-6)).sqrt()
            })
            .collect()
    }
}

/// Each lane of `map` with topology as indices; turn classes, conflicts and speed profile
/// are filled in later, once all lanes exist.
fn raw_lanes(map: &VectorMap, signals: &HashMap<LaneId, (usize, usize)>) -> Vec<Lane> {
    let idx = |id: LaneId| map.lane_index(id);
    map.lanes
        .iter()
        .map(|l| {
            let pts = l.centerline.clone();
            let cum = cumulative_lengths(&pts);
            let len = cum.last().copied().unwrap_or(0.0).max(1e-3);
            Lane {
                id: l.id,
                pts,
                cum,
                len,
                succ: l.successors.iter().filter_map(|&s| idx(s)).collect(),
                pred: l.predecessors.iter().filter_map(|&s| idx(s)).collect(),
                left: l.left_neighbor.and_then(idx),
                right: l.right_neighbor.and_then(idx),
                is_intersection: l.is_intersection,
                succ_turn: Vec::new(),
                straight_succ: None,
                conflicts: Vec::new(),
                zone_end: 0.0,
                vcurve: Vec::new(),
                signal: signals.get(&l.id).copied(),
            }
        })
        .collect()
}

/// Turn classes from the end heading of each successor relative to this lane's end.
fn classify_turns(lanes: &mut [Lane]) {
    for i in 0..lanes.len() {
        let end_h = lanes[i].heading(lanes[i].len);
        let deltas: Vec<f64> = lanes[i]
            .succ
            .iter()
            .map(|&j| wrap_angle(lanes[j].heading(lanes[j].len) - end_h))
            .collect();
        let straight =
            (0..deltas.len()).min_by(|&a, &b| deltas[a].abs().total_cmp(&deltas[b].abs()));
        let turns = deltas
            .iter()
            .enumerate()
            .map(|(k, &d)| {
                if Some(k) == straight && d.abs() < 0.6 {
                    Turn::Straight
                } else if d > 0.0 {
                    Turn::Left
                } else {
                    Turn::Right
                }
            })
            .collect();
        lanes[i].succ_turn = turns;
        lanes[i].straight_succ = straight;
    }
}

/// Conflicting pairs `(i, j, zone on i, zone on j)` with `i < j`: centerlines within
/// `CONFLICT_DETECT` and not consecutive along a route (within two successor hops either
/// way).
fn find_conflicts(lanes: &[Lane]) -> Vec<(usize, usize, [f64; 2], [f64; 2])> {
    let n = lanes.len();
    let boxes: Vec<[f64; 4]> = lanes.iter().map(|l| bbox(&l.pts)).collect();
    let near = |i: usize, j: usize| -> bool {
        lanes[i].succ.contains(&j) || lanes[i].succ.iter().any(|&k| lanes[k].succ.contains(&j))
    };
    let mut found = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let (a, b) = (boxes[i], boxes[j]);
            let m = CONFLICT_ZONE;
            if a[0] > b[2] + m || b[0] > a[2] + m || a[1] > b[3] + m || b[1] > a[3] + m {
                continue;
            }
            if near(i, j) || near(j, i) {
                continue;
            }
            let di = distances(&lanes[i], &lanes[j]);
            if di.iter().all(|(_, d)| *d >= CONFLICT_DETECT) {
                continue;
            }
            let dj = distances(&lanes[j], &lanes[i]);
            if let (Some(zi), Some(zj)) = (zone(&di, lanes[i].len), zone(&dj, lanes[j].len)) {
                found.push((i, j, zi, zj));
            }
        }
    }
    found
}

impl Network {
    /// Builds the network; `max_lat_accel` sets the curvature speed limit. Successor and
    /// neighbour ids missing from the map are ignored (cropped log maps reference lanes outside
    /// the crop).
    pub fn new(
        map: &VectorMap,
        max_lat_accel: f64,
        signals: &HashMap<LaneId, (usize, usize)>,
    ) -> SimResult<Network> {
        if map.lanes.is_empty() {
            return Err(SimError::Map {
                map: map.name.clone(),
                message: "it has no lane segments".into(),
            });
        }
        let mut lanes = raw_lanes(map, signals);
        mirror(&mut lanes, |l| &mut l.succ, |l| &mut l.pred);
        mirror(&mut lanes, |l| &mut l.pred, |l| &mut l.succ);
        for lane in &mut lanes {
            lane.succ.sort_unstable();
            lane.succ.dedup();
            lane.pred.sort_unstable();
            lane.pred.dedup();
            lane.vcurve = lane.curvature_profile(max_lat_accel);
        }
        classify_turns(&mut lanes);
        for (i, j, zi, zj) in find_conflicts(&lanes) {
            lanes[i].conflicts.push(Conflict {
                other: j,
                other_zone: zj,
            });
            lanes[j].conflicts.push(Conflict {
                other: i,
                other_zone: zi,
            });
            lanes[i].zone_end = lanes[i].zone_end.max(zi[1]);
            lanes[j].zone_end = lanes[j].zone_end.max(zj[1]);
        }
        Ok(Network { lanes })
    }
}
