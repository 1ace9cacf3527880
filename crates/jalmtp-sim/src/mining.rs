//! Recording a window of the simulation as a [`Scenario`], mining the focal agent the way
//! Argoverse did (approaching a junction or fork, turning, changing speed) and setting track
//! categories as AV2 does; plus the ground truth the plausibility tests need.

use std::sync::Arc;

use jalmtp_data::geometry::wrap_angle;
use jalmtp_data::scenario::SourceFormat;
use jalmtp_data::{LaneId, ObjectState, ObjectType, Scenario, Track, TrackCategory};
use rand::Rng;

use crate::mapgen::Layout;
use crate::network::Network;
use crate::rng::{normal, weighted_index};
use crate::traffic::{Cause, Pose, World};
use jalmtp_data::time::STEP_S;

/// Simulator-side truth about one track (same order as the scenario's tracks).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TrackTruth {
    /// Body length, metres.
    pub length: f64,
    /// Body width, metres.
    pub width: f64,
    /// Parked car (never moves, off the lanes).
    pub parked: bool,
    /// Moving vehicle that follows lanes.
    pub on_lanes: bool,
    /// Lane id per recorded state (moving vehicles only).
    pub lanes: Vec<Option<LaneId>>,
    /// Whether the vehicle was changing lanes, per recorded state.
    pub lane_changing: Vec<bool>,
    /// What limited its acceleration, per recorded state.
    pub causes: Vec<Cause>,
}

/// Simulator-side truth about one scenario.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ScenarioTruth {
    /// Procedural layout (`None` on a user map).
    pub layout: Option<Layout>,
    /// Per track, aligned with `Scenario::tracks`.
    pub tracks: Vec<TrackTruth>,
    /// The focal agent's future runs on a lane entered as a left or right branch (a turn at a
    /// junction, the exit of a fork, a ramp), i.e. not straight ahead.
    pub focal_branch: bool,
    /// The focal agent's heading changes by more than 20 degrees over the future.
    pub focal_turn: bool,
    /// Why the focal agent slows down by at least 1.5 m/s in the future, if it does.
    pub focal_decel: Option<Cause>,
}

#[derive(Debug, Clone)]
pub(crate) struct Rec {
    id: u64,
    kind: ObjectType,
    length: f64,
    width: f64,
    parked: bool,
    on_lanes: bool,
    states: Vec<ObjectState>,
    lanes: Vec<Option<LaneId>>,
    lc: Vec<bool>,
    causes: Vec<Cause>,
}

fn state(t: usize, obs: usize, p: Pose) -> ObjectState {
    ObjectState {
        timestep: t,
        observed: t < obs,
        position: p.pos,
        heading: Some(p.heading),
        velocity: Some(p.vel),
    }
}

/// Runs `world` for the window and records every agent.
// Vehicle indices address both the world and the record table.
#[allow(clippy::needless_range_loop)]
pub(crate) fn record(world: &mut World, len: usize, obs: usize) -> Vec<Rec> {
    let mut recs: Vec<Rec> = Vec::new();
    let mut veh_rec: Vec<Option<usize>> = Vec::new();
    let mut other_rec: Vec<usize> = Vec::new();
    for i in 0..world.others.len() {
        let o = &world.others[i];
        other_rec.push(recs.len());
        recs.push(Rec {
            id: o.id,
            kind: o.kind,
            length: o.length,
            width: o.width,
            parked: o.parked,
            on_lanes: false,
            states: Vec::with_capacity(len),
            lanes: Vec::new(),
            lc: Vec::new(),
            causes: Vec::new(),
        });
    }
    for t in 0..len {
        if t > 0 {
            world.advance();
        }
        veh_rec.resize(world.vehicles.len(), None);
        for i in 0..world.vehicles.len() {
            if !world.vehicles[i].alive {
                continue;
            }
            let r = *veh_rec[i].get_or_insert_with(|| {
                let v = &world.vehicles[i];
                recs.push(Rec {
                    id: v.id,
                    kind: v.kind,
                    length: v.length,
                    width: v.width,
                    parked: false,
                    on_lanes: true,
                    states: Vec::with_capacity(len),
                    lanes: Vec::with_capacity(len),
                    lc: Vec::with_capacity(len),
                    causes: Vec::with_capacity(len),
                });
                recs.len() - 1
            });
            let pose = world.vehicle_pose(i);
            let lane = world.lane_id(i);
            let v = &world.vehicles[i];
            let rec = &mut recs[r];
            rec.states.push(state(t, obs, pose));
            rec.lanes.push(Some(lane));
            rec.lc.push(v.lane_changing());
            rec.causes.push(v.cause);
        }
        for (i, &r) in other_rec.iter().enumerate() {
            let pose = world.other_pose(i);
            recs[r].states.push(state(t, obs, pose));
            recs[r].lanes.push(None);
            recs[r].lc.push(false);
            recs[r].causes.push(Cause::Free);
        }
    }
    recs
}

impl Rec {
    /// Keeps the states where the agent is within `radius` of the focal's position at the
    /// same step (`focal` holds one position per step of the window).
    fn keep_visible(&mut self, focal: &[[f64; 2]], radius: f64) {
        let keep: Vec<bool> = self
            .states
            .iter()
            .map(|s| {
                focal
                    .get(s.timestep)
                    .is_some_and(|f| (s.position[0] - f[0]).hypot(s.position[1] - f[1]) <= radius)
            })
            .collect();
        retain_mask(&mut self.states, &keep);
        retain_mask(&mut self.lanes, &keep);
        retain_mask(&mut self.lc, &keep);
        retain_mask(&mut self.causes, &keep);
    }

    /// Adds white noise of `std` metres to every position; velocities become backward finite
    /// differences of the noisy positions (the first state keeps its speed's direction).
    fn add_noise(&mut self, std: f64, rng: &mut impl Rng) {
        for s in &mut self.states {
            s.position[0] += std * normal(rng);
            s.position[1] += std * normal(rng);
        }
        for k in 1..self.states.len() {
            let (a, b) = (self.states[k - 1], self.states[k]);
            let dt = (b.timestep - a.timestep) as f64 * STEP_S;
            self.states[k].velocity = Some([
                (b.position[0] - a.position[0]) / dt,
                (b.position[1] - a.position[1]) / dt,
            ]);
        }
    }
}

/// Keeps the items of `v` whose `keep` entry is true (`v` and `keep` align).
fn retain_mask<T>(v: &mut Vec<T>, keep: &[bool]) {
    let mut k = keep.iter();
    v.retain(|_| k.next().copied().unwrap_or(false));
}

/// Distance travelled over the recorded states, metres.
fn travel(r: &Rec) -> f64 {
    r.states
        .windows(2)
        .map(|w| {
            let (a, b) = (w[0].position, w[1].position);
            (b[0] - a[0]).hypot(b[1] - a[1])
        })
        .sum()
}

fn speed(s: &ObjectState) -> f64 {
    s.velocity.map_or(0.0, |v| v[0].hypot(v[1]))
}

/// Interest score of a fully observed moving vehicle.
fn score(r: &Rec, net: &Network) -> f64 {
    let mut sc = 0.0;
    let h0 = r.states[0].heading.unwrap_or(0.0);
    let h1 = r.states[r.states.len() - 1].heading.unwrap_or(0.0);
    if wrap_angle(h1 - h0).abs() > 0.35 {
        sc += 2.0;
    }
    let junction = r.lanes.iter().flatten().any(|&id| {
        net_lane(net, id).is_some_and(|l| l.is_intersection || l.succ.len() > 1 || l.pred.len() > 1)
    });
    if junction {
        sc += 2.0;
    }
    let speeds: Vec<f64> = r.states.iter().map(speed).collect();
    let (lo, hi) = speeds
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    if hi - lo > 2.5 {
        sc += 1.0;
    }
    if speeds.iter().sum::<f64>() / (speeds.len() as f64) < 1.0 {
        sc -= 3.0;
    }
    sc
}

fn net_lane(net: &Network, id: LaneId) -> Option<&crate::network::Lane> {
    net.lanes
        .binary_search_by_key(&id, |l| l.id)
        .ok()
        .map(|i| &net.lanes[i])
}

fn focal_truth(r: &Rec, net: &Network, obs: usize) -> (bool, bool, Option<Cause>) {
    let n = r.states.len();
    // Branch: a lane occupied in the future was entered from a lane with several successors,
    // and is not that lane's straightest successor.
    let mut branch = false;
    for t in 1..n {
        let (Some(a), Some(b)) = (r.lanes[t - 1], r.lanes[t]) else {
            continue;
        };
        if a == b {
            continue;
        }
        let Some(la) = net_lane(net, a) else { continue };
        let Some(k) = la.succ.iter().position(|&j| net.lanes[j].id == b) else {
            continue;
        };
        let still_in_future = r.lanes[obs.saturating_sub(1)..].contains(&Some(b));
        if la.succ_turn[k] != crate::network::Turn::Straight && still_in_future {
            branch = true;
        }
    }
    let hf0 = r.states[obs - 1].heading.unwrap_or(0.0);
    let hf1 = r.states[n - 1].heading.unwrap_or(0.0);
    let turn = wrap_angle(hf1 - hf0).abs() > 20f64.to_radians();
    let speeds: Vec<f64> = r.states[obs - 1..].iter().map(speed).collect();
    let mut drop: f64 = 0.0;
    let mut peak = speeds[0];
    for &v in &speeds {
        peak = peak.max(v);
        drop = drop.max(peak - v);
    }
    let decel = if drop >= 1.5 {
        let mut counts = [0usize; 4];
        for c in &r.causes[obs - 1..] {
            match c {
                Cause::Leader => counts[0] += 1,
                Cause::Signal => counts[1] += 1,
                Cause::Yield => counts[2] += 1,
                Cause::Curve => counts[3] += 1,
                Cause::Free => {}
            }
        }
        let best = (0..4).max_by_key(|&k| (counts[k], 4 - k)).unwrap_or(0);
        if counts[best] == 0 {
            Some(Cause::Free)
        } else {
            Some([Cause::Leader, Cause::Signal, Cause::Yield, Cause::Curve][best])
        }
    } else {
        None
    };
    (branch, turn, decel)
}

/// Everything [`mine`] needs besides the records.
pub(crate) struct MineArgs<'a> {
    pub id: String,
    pub city: &'a str,
    pub len: usize,
    pub obs: usize,
    pub start_step: usize,
    pub map_id: u64,
    pub net: &'a Network,
    pub map: Arc<jalmtp_data::VectorMap>,
    pub layout: Option<Layout>,
    pub bias: f64,
    pub scored_radius: f64,
    pub min_travel: f64,
    pub visible_radius: f64,
    pub noise_std: f64,
}

/// Picks the focal agent and builds the scenario; `None` when no moving vehicle was observed
/// over the whole window.
pub(crate) fn mine(
    recs: Vec<Rec>,
    a: MineArgs,
    rng: &mut impl Rng,
) -> Option<(Scenario, ScenarioTruth)> {
    let mut full: Vec<usize> = (0..recs.len())
        .filter(|&i| recs[i].on_lanes && recs[i].states.len() == a.len)
        .collect();
    if a.min_travel > 0.0 {
        let moving: Vec<usize> = full
            .iter()
            .copied()
            .filter(|&i| travel(&recs[i]) >= a.min_travel)
            .collect();
        if !moving.is_empty() {
            full = moving;
        }
    }
    let weights: Vec<f64> = full
        .iter()
        .map(|&i| (a.bias * score(&recs[i], a.net)).exp())
        .collect();
    let focal = full[weighted_index(rng, &weights)?];
    let fpos = recs[focal].states[a.obs - 1].position;
    let (branch, turn, decel) = focal_truth(&recs[focal], a.net, a.obs);
    let mut recs = recs;
    if a.visible_radius > 0.0 {
        let path: Vec<[f64; 2]> = recs[focal].states.iter().map(|s| s.position).collect();
        for (i, r) in recs.iter_mut().enumerate() {
            if i != focal {
                r.keep_visible(&path, a.visible_radius);
            }
        }
    }
    if a.noise_std > 0.0 {
        for r in &mut recs {
            r.add_noise(a.noise_std, rng);
        }
    }
    let mut tracks = Vec::with_capacity(recs.len());
    let mut truths = Vec::with_capacity(recs.len());
    let mut focal_index = 0;
    for (i, r) in recs.into_iter().enumerate() {
        if r.states.is_empty() {
            // Never within the sensor's range: not in the scenario.
            continue;
        }
        let complete = r.states.len() == a.len;
        let category = if i == focal {
            focal_index = tracks.len();
            TrackCategory::Focal
        } else if r.parked || r.kind == ObjectType::Pedestrian {
            if complete {
                TrackCategory::Unscored
            } else {
                TrackCategory::Fragment
            }
        } else if complete {
            let p = r.states[a.obs - 1].position;
            if (p[0] - fpos[0]).hypot(p[1] - fpos[1]) <= a.scored_radius {
                TrackCategory::Scored
            } else {
                TrackCategory::Unscored
            }
        } else {
            TrackCategory::Fragment
        };
        tracks.push(Track {
            id: r.id.to_string(),
            object_type: r.kind,
            category,
            states: r.states,
        });
        truths.push(TrackTruth {
            length: r.length,
            width: r.width,
            parked: r.parked,
            on_lanes: r.on_lanes,
            lanes: r.lanes,
            lane_changing: r.lc,
            causes: r.causes,
        });
    }
    let start = a.start_step as f64 * 1e8;
    let scenario = Scenario {
        id: a.id,
        city: a.city.to_string(),
        tracks,
        focal_index,
        num_observed: a.obs,
        num_timesteps: a.len,
        start_timestamp_ns: start,
        end_timestamp_ns: start + (a.len - 1) as f64 * 1e8,
        map_id: Some(a.map_id),
        slice_id: None,
        source: SourceFormat::Memory,
        map: a.map,
    };
    let truth = ScenarioTruth {
        layout: a.layout,
        tracks: truths,
        focal_branch: branch,
        focal_turn: turn,
        focal_decel: decel,
    };
    Some((scenario, truth))
}
