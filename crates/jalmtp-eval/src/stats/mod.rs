//! Statistics that tell datasets apart (simulated vs real traffic): per scenario, the focal
//! agent's motion (speed, acceleration, yaw rate, curvature, constant-velocity error, turning,
//! braking, stopping, lane changes), the scene (tracks and agents by type, completeness), the
//! observation noise and the map (distance to the lane, proposals); per dataset, the samples
//! of each statistic; between datasets, Wasserstein-1 and Kolmogorov-Smirnov distances.
//!
//! Every statistic uses the scenario's own observed/future split (`num_observed`): `t0` is
//! the last observed step, and a statistic that needs a horizon the scenario does not have is
//! left out for that scenario (not counted as zero). Speeds come from positions (mean over
//! 0.5 s, as the constant-velocity baseline estimates them), so AV1, AV2 and simulated data
//! are measured the same way whatever velocity fields they carry.

pub mod distance;

use std::sync::Arc;

use jalmtp_data::features::{FeatureConfig, propose_for_focal};
use jalmtp_data::geometry::wrap_angle;
use jalmtp_data::map::LaneGraph;
use jalmtp_data::time::{STEP_S, STEPS_PER_SECOND};
use jalmtp_data::{ObjectType, Scenario, Track};

pub use distance::{kolmogorov_smirnov, wasserstein1};

/// Steps over which a speed is averaged (0.5 s, the constant-velocity baseline's window).
const SPEED_WINDOW: usize = 5;
/// Below this speed (m/s) an agent counts as standing; its heading is not trusted.
const MOVING: f64 = 1.0;
/// A stop: the speed falls below this (m/s) in the future.
const STOPPED: f64 = 0.5;
/// A turn: heading changes by more than this over the future, degrees.
const TURN_DEG: f64 = 20.0;
/// Braking: the future speed falls this far below its running peak, m/s.
const BRAKE_DROP: f64 = 1.5;
/// A lane matches an agent when its centerline is this close (metres) and runs within
/// `LANE_ANGLE_DEG` of the agent's heading.
const LANE_RADIUS: f64 = 3.0;
const LANE_ANGLE_DEG: f64 = 45.0;
/// Successor depth searched when deciding whether the final lane is still "the same lane".
const LANE_DEPTH: usize = 12;

/// One statistic: its key (JSON, file names), label (tables, plots), unit, and whether it is
/// a share (a 0/1 sample whose mean is the share).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct StatDef {
    /// Stable key, e.g. `focal_speed`.
    pub key: &'static str,
    /// Readable label.
    pub label: &'static str,
    /// Unit ("" for counts and shares).
    pub unit: &'static str,
    /// A 0/1 indicator per scenario.
    pub share: bool,
}

const fn def(key: &'static str, label: &'static str, unit: &'static str, share: bool) -> StatDef {
    StatDef {
        key,
        label,
        unit,
        share,
    }
}

/// Agent groups counted per scenario and per step.
const GROUPS: [(&str, &[ObjectType]); 5] = [
    ("vehicles", &[ObjectType::Vehicle]),
    ("pedestrians", &[ObjectType::Pedestrian]),
    ("cyclists", &[ObjectType::Cyclist, ObjectType::Motorcyclist]),
    ("buses", &[ObjectType::Bus]),
    (
        "other",
        &[
            ObjectType::Static,
            ObjectType::Background,
            ObjectType::Construction,
            ObjectType::RiderlessBicycle,
            ObjectType::Unknown,
        ],
    ),
];

/// Every statistic, in table order; [`ScenarioStats::values`] and
/// [`DatasetStats::samples`] follow it.
pub const STATS: [StatDef; 31] = [
    def("focal_speed", "focal speed at t0", "m/s", false),
    def("focal_accel", "focal acceleration at t0", "m/s^2", false),
    def(
        "focal_yaw_rate",
        "focal |yaw rate| at t0 (moving)",
        "deg/s",
        false,
    ),
    def(
        "focal_curvature",
        "focal |curvature| at t0 (moving)",
        "1/m",
        false,
    ),
    def("cv_fde_1s", "constant-velocity FDE at 1 s", "m", false),
    def("cv_fde_2s", "constant-velocity FDE at 2 s", "m", false),
    def("cv_fde_3s", "constant-velocity FDE at 3 s", "m", false),
    def("cv_fde_3s_below_2m", "share CV FDE at 3 s < 2 m", "", true),
    def("standing", "share standing at t0 (< 1 m/s)", "", true),
    def(
        "turning",
        "share turning (heading change > 20 deg)",
        "",
        true,
    ),
    def("braking", "share braking (slows by > 1.5 m/s)", "", true),
    def(
        "stopping",
        "share stopping (moving at t0, < 0.5 m/s later)",
        "",
        true,
    ),
    def("lane_change", "share changing lanes", "", true),
    def("tracks", "tracks per scenario", "", false),
    def("vehicles", "vehicles per scenario", "", false),
    def("pedestrians", "pedestrians per scenario", "", false),
    def("cyclists", "cyclists per scenario", "", false),
    def("buses", "buses per scenario", "", false),
    def("other", "other agents per scenario", "", false),
    def("vehicles_per_step", "vehicles per step", "", false),
    def("pedestrians_per_step", "pedestrians per step", "", false),
    def("cyclists_per_step", "cyclists per step", "", false),
    def("buses_per_step", "buses per step", "", false),
    def("other_per_step", "other agents per step", "", false),
    def(
        "completeness",
        "track completeness (seen share of the window)",
        "",
        false,
    ),
    def(
        "full_tracks",
        "share of tracks seen at every step",
        "",
        false,
    ),
    def(
        "jitter",
        "focal observed |second difference|, median",
        "m/s^2",
        false,
    ),
    def(
        "lane_distance",
        "focal distance to the nearest centerline",
        "m",
        false,
    ),
    def("proposals", "lane proposals per scenario", "", false),
    def("future_steps", "future steps", "", false),
    def("observed_steps", "observed steps", "", false),
];

/// Index of `key` in [`STATS`].
pub fn stat_index(key: &str) -> Option<usize> {
    STATS.iter().position(|d| d.key == key)
}

/// One scenario's statistics, aligned with [`STATS`]; `None` where a statistic does not apply
/// (horizon too short, focal standing, no lane near).
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioStats {
    /// Values in [`STATS`] order.
    pub values: Vec<Option<f64>>,
}

impl ScenarioStats {
    /// The value of statistic `key`.
    pub fn get(&self, key: &str) -> Option<f64> {
        stat_index(key).and_then(|i| self.values[i])
    }
}

/// The position of `track` at `t`.
fn pos(track: &Track, t: usize) -> Option<[f64; 2]> {
    track.state_at(t).map(|s| s.position)
}

/// Speed at `t`: displacement over the last [`SPEED_WINDOW`] steps (fewer at the start of the
/// track), m/s.
fn speed_at(track: &Track, t: usize) -> Option<f64> {
    let p1 = pos(track, t)?;
    let k = (1..=SPEED_WINDOW.min(t))
        .rev()
        .find(|&k| track.state_at(t - k).is_some())?;
    let p0 = pos(track, t - k)?;
    Some((p1[0] - p0[0]).hypot(p1[1] - p0[1]) / (k as f64 * STEP_S))
}

/// Heading at `t`: the track's heading field, else the direction of the last 0.5 s of motion.
fn heading_at(track: &Track, t: usize) -> Option<f64> {
    let s = track.state_at(t)?;
    if let Some(h) = s.heading {
        return Some(h);
    }
    let k = (1..=SPEED_WINDOW.min(t))
        .rev()
        .find(|&k| track.state_at(t - k).is_some())?;
    let p0 = pos(track, t - k)?;
    let d = [s.position[0] - p0[0], s.position[1] - p0[1]];
    (d[0].hypot(d[1]) > 1e-6).then(|| d[1].atan2(d[0]))
}

/// Constant-velocity FDE after `h` future steps: the velocity over the last 0.5 s observed,
/// extrapolated from the last observed position (the `cv` baseline's rule).
fn cv_fde(track: &Track, t0: usize, h: usize) -> Option<f64> {
    let p1 = pos(track, t0)?;
    let k = (1..=SPEED_WINDOW.min(t0))
        .rev()
        .find(|&k| track.state_at(t0 - k).is_some());
    let v = match k {
        Some(k) => {
            let p0 = pos(track, t0 - k)?;
            [(p1[0] - p0[0]) / k as f64, (p1[1] - p0[1]) / k as f64]
        }
        None => [0.0, 0.0],
    };
    let gt = pos(track, t0 + h)?;
    let pred = [p1[0] + v[0] * h as f64, p1[1] + v[1] * h as f64];
    Some((pred[0] - gt[0]).hypot(pred[1] - gt[1]))
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Median `|p(t+1) - 2 p(t) + p(t-1)| / dt^2` over the observed consecutive triples.
fn jitter(track: &Track, num_observed: usize) -> Option<f64> {
    let obs: Vec<&jalmtp_data::ObjectState> = track
        .states
        .iter()
        .filter(|s| s.timestep < num_observed)
        .collect();
    let d: Vec<f64> = obs
        .windows(3)
        .filter(|w| w[1].timestep == w[0].timestep + 1 && w[2].timestep == w[1].timestep + 1)
        .map(|w| {
            let (a, b, c) = (w[0].position, w[1].position, w[2].position);
            (c[0] - 2.0 * b[0] + a[0]).hypot(c[1] - 2.0 * b[1] + a[1]) / (STEP_S * STEP_S)
        })
        .collect();
    median(d)
}

/// The lane the agent drives on at `p` with heading `h`: the nearest centerline within
/// [`LANE_RADIUS`] running within [`LANE_ANGLE_DEG`] of `h`.
fn matched_lane(graph: &LaneGraph, p: [f64; 2], h: f64) -> Option<usize> {
    graph
        .lanes_near(p, LANE_RADIUS)
        .into_iter()
        .find(|&(i, _)| {
            graph
                .lane_direction_at(i, p)
                .is_some_and(|d| wrap_angle(d - h).abs() <= LANE_ANGLE_DEG.to_radians())
        })
        .map(|(i, _)| i)
}

/// Whether the focal ends on a lane that is a left or right neighbour of its own route (lanes
/// reachable from its lane at t0) but not on that route: a lane change.
fn lane_change(graph: &LaneGraph, start: usize, end: usize) -> bool {
    let mut route = vec![start];
    let mut frontier = vec![start];
    for _ in 0..LANE_DEPTH {
        let mut next = Vec::new();
        for &i in &frontier {
            for &j in graph.successors(i) {
                if !route.contains(&j) {
                    route.push(j);
                    next.push(j);
                }
            }
        }
        if next.is_empty() {
            break;
        }
        frontier = next;
    }
    if route.contains(&end) {
        return false;
    }
    let map = graph.map();
    route.iter().any(|&i| {
        let l = &map.lanes[i];
        [l.left_neighbor, l.right_neighbor]
            .into_iter()
            .flatten()
            .any(|id| map.lane_index(id) == Some(end))
    })
}

/// The values of one scenario being measured, in [`STATS`] order; a non-finite value is
/// stored as `None` (not measurable) so a summary never averages a NaN.
struct Values(Vec<Option<f64>>);

impl Values {
    fn set(&mut self, key: &str, x: Option<f64>) {
        if let Some(i) = stat_index(key) {
            self.0[i] = x.filter(|x| x.is_finite());
        }
    }
}

/// 1.0 or 0.0: a yes/no statistic whose mean is a share.
fn share(b: bool) -> Option<f64> {
    Some(if b { 1.0 } else { 0.0 })
}

/// Measures one scenario. `graph` is the lane graph of `scenario.map`. Never fails: a
/// statistic that cannot be measured is `None` (e.g. proposals when the focal has no usable
/// heading).
pub fn measure(scenario: &Scenario, graph: &LaneGraph) -> ScenarioStats {
    measure_with(scenario, Some(graph))
}

/// [`measure`] without the map statistics (`lane_distance`, `lane_change`, `proposals` stay
/// `None`), so no lane graph is built: what grouping scenarios by motion needs
/// (`groups.rs`, `jalmtp eval --by`).
pub fn measure_motion(scenario: &Scenario) -> ScenarioStats {
    measure_with(scenario, None)
}

fn measure_with(scenario: &Scenario, graph: Option<&LaneGraph>) -> ScenarioStats {
    let mut v = Values(vec![None; STATS.len()]);
    let n_obs = scenario.num_observed;
    let n_fut = scenario.num_timesteps.saturating_sub(n_obs);
    v.set("future_steps", Some(n_fut as f64));
    v.set("observed_steps", Some(n_obs as f64));
    measure_scene(&mut v, scenario);
    if let (Some(focal), Some(t0)) = (
        scenario.tracks.get(scenario.focal_index),
        n_obs.checked_sub(1),
    ) {
        let motion = measure_focal_motion(&mut v, focal, t0, n_fut);
        if let Some(graph) = graph {
            measure_map(&mut v, scenario, graph, focal, t0, motion);
        }
    }
    ScenarioStats { values: v.0 }
}

/// Counts and observation shares of the scene's tracks.
fn measure_scene(v: &mut Values, scenario: &Scenario) {
    let n_all = scenario.num_timesteps;
    v.set("tracks", Some(scenario.tracks.len() as f64));
    for (name, types) in GROUPS {
        let of: Vec<&Track> = scenario
            .tracks
            .iter()
            .filter(|t| types.contains(&t.object_type))
            .collect();
        let states: usize = of.iter().map(|t| t.states.len()).sum();
        v.set(name, Some(of.len() as f64));
        v.set(
            &format!("{name}_per_step"),
            Some(states as f64 / n_all.max(1) as f64),
        );
    }
    if !scenario.tracks.is_empty() && n_all > 0 {
        let n = scenario.tracks.len() as f64;
        let seen: f64 = scenario
            .tracks
            .iter()
            .map(|t| t.states.len() as f64 / n_all as f64)
            .sum();
        let full = scenario
            .tracks
            .iter()
            .filter(|t| t.states.len() == n_all)
            .count();
        v.set("completeness", Some(seen / n));
        v.set("full_tracks", Some(full as f64 / n));
    }
}

/// What the focal-motion statistics found that the map statistics need.
#[derive(Clone, Copy)]
struct FocalMotion {
    /// Moving at the last observed step (speed >= [`MOVING`]).
    moving: bool,
    /// The focal's last timestep after `t0`, if it has one.
    last: Option<usize>,
}

/// The focal's speed, acceleration, turning, braking and the constant-velocity errors, from
/// its state at the last observed step `t0`.
fn measure_focal_motion(v: &mut Values, focal: &Track, t0: usize, n_fut: usize) -> FocalMotion {
    // One second back from t0, for the acceleration and the yaw rate.
    let one_s = STEPS_PER_SECOND;
    v.set("jitter", jitter(focal, t0 + 1));
    let v0 = speed_at(focal, t0);
    v.set("focal_speed", v0);
    let moving = v0.is_some_and(|s| s >= MOVING);
    if let Some(s0) = v0 {
        v.set("standing", share(s0 < MOVING));
        if t0 >= one_s {
            v.set(
                "focal_accel",
                speed_at(focal, t0 - one_s).map(|s1| (s0 - s1) / (one_s as f64 * STEP_S)),
            );
        }
    }
    if moving && t0 >= one_s {
        let yaw = match (heading_at(focal, t0), heading_at(focal, t0 - one_s)) {
            (Some(a), Some(b)) => Some(wrap_angle(a - b).abs() / (one_s as f64 * STEP_S)),
            _ => None,
        };
        v.set("focal_yaw_rate", yaw.map(f64::to_degrees));
        v.set(
            "focal_curvature",
            yaw.zip(v0).map(|(y, s)| y / s.max(MOVING)),
        );
    }
    for (sec, key) in [(1usize, "cv_fde_1s"), (2, "cv_fde_2s"), (3, "cv_fde_3s")] {
        let h = sec * STEPS_PER_SECOND;
        if n_fut >= h {
            let fde = cv_fde(focal, t0, h);
            v.set(key, fde);
            if sec == 3 {
                v.set(
                    "cv_fde_3s_below_2m",
                    fde.map(|f| if f < 2.0 { 1.0 } else { 0.0 }),
                );
            }
        }
    }
    let last = focal.states.last().map(|s| s.timestep).filter(|&t| t > t0);
    if let Some(last) = last {
        if let (Some(a), Some(b)) = (heading_at(focal, t0), heading_at(focal, last)) {
            v.set(
                "turning",
                share(moving && wrap_angle(b - a).abs() > TURN_DEG.to_radians()),
            );
        }
        let speeds: Vec<f64> = (t0..=last).filter_map(|t| speed_at(focal, t)).collect();
        if let Some(&first) = speeds.first() {
            let mut peak = first;
            let mut drop: f64 = 0.0;
            for &s in &speeds {
                peak = peak.max(s);
                drop = drop.max(peak - s);
            }
            v.set("braking", share(drop > BRAKE_DROP));
            let min_after = speeds[1..].iter().copied().fold(f64::INFINITY, f64::min);
            v.set("stopping", share(moving && min_after < STOPPED));
        }
    }
    FocalMotion { moving, last }
}

/// The focal's distance to the nearest lane, whether it changed lanes, and how many lane
/// proposals the model's own path gives it.
fn measure_map(
    v: &mut Values,
    scenario: &Scenario,
    graph: &LaneGraph,
    focal: &Track,
    t0: usize,
    motion: FocalMotion,
) {
    if let Some(p0) = pos(focal, t0) {
        v.set("lane_distance", graph.nearest_lane(p0).map(|(_, d)| d));
        if let (Some(last), Some(h0)) = (motion.last, heading_at(focal, t0))
            && motion.moving
        {
            let start = matched_lane(graph, p0, h0);
            let end = pos(focal, last).zip(heading_at(focal, last));
            let end = end.and_then(|(p, h)| matched_lane(graph, p, h));
            if let (Some(a), Some(b)) = (start, end) {
                v.set("lane_change", share(lane_change(graph, a, b)));
            }
        }
    }
    let n_obs = scenario.num_observed;
    let cfg = FeatureConfig {
        obs_len: n_obs.min(FeatureConfig::default().obs_len),
        ..FeatureConfig::default()
    };
    if n_obs > 0 {
        v.set(
            "proposals",
            propose_for_focal(scenario, graph, &cfg).ok().map(|p| {
                if p.is_virtual {
                    0.0
                } else {
                    p.lanes.len() as f64
                }
            }),
        );
    }
}

/// Measures a scenario, building its lane graph.
pub fn measure_scenario(scenario: &Scenario) -> ScenarioStats {
    let graph = LaneGraph::new(Arc::clone(&scenario.map));
    measure(scenario, &graph)
}

/// Summary of one statistic over a dataset.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Scenarios where it applies.
    pub n: usize,
    /// Mean (for a share: the share).
    pub mean: Option<f64>,
    /// Median.
    pub median: Option<f64>,
}

/// One dataset's samples, aligned with [`STATS`].
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetStats {
    /// Label (e.g. the folder name).
    pub name: String,
    /// Scenarios measured.
    pub scenarios: usize,
    /// Per statistic, the values of the scenarios where it applies.
    pub samples: Vec<Vec<f64>>,
}

impl DatasetStats {
    /// An empty dataset called `name`.
    pub fn new(name: impl Into<String>) -> Self {
        DatasetStats {
            name: name.into(),
            scenarios: 0,
            samples: vec![Vec::new(); STATS.len()],
        }
    }

    /// Adds one scenario's values.
    pub fn push(&mut self, s: &ScenarioStats) {
        self.scenarios += 1;
        for (sample, v) in self.samples.iter_mut().zip(&s.values) {
            if let Some(v) = v {
                sample.push(*v);
            }
        }
    }

    /// The samples of statistic `key`.
    pub fn sample(&self, key: &str) -> &[f64] {
        stat_index(key).map_or(&[], |i| self.samples[i].as_slice())
    }

    /// Summary of statistic `i` (index into [`STATS`]).
    pub fn summary(&self, i: usize) -> Summary {
        let s = &self.samples[i];
        Summary {
            n: s.len(),
            mean: (!s.is_empty()).then(|| s.iter().sum::<f64>() / s.len() as f64),
            median: median(s.clone()),
        }
    }

    /// Mean of statistic `key`.
    pub fn mean(&self, key: &str) -> Option<f64> {
        stat_index(key).and_then(|i| self.summary(i).mean)
    }
}

/// One statistic compared across datasets: each dataset's summary and, for the second and
/// later datasets, their distance to the first.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StatRow {
    /// The statistic.
    #[serde(flatten)]
    pub def: StatDef,
    /// One per dataset, in input order.
    pub summaries: Vec<Summary>,
    /// Wasserstein-1 to the first dataset, one per later dataset.
    pub wasserstein1: Vec<Option<f64>>,
    /// Kolmogorov-Smirnov to the first dataset, one per later dataset.
    pub ks: Vec<Option<f64>>,
}

/// The comparison table: one row per statistic of [`STATS`].
pub fn compare(datasets: &[DatasetStats]) -> Vec<StatRow> {
    STATS
        .iter()
        .enumerate()
        .map(|(i, def)| {
            let first = datasets
                .first()
                .map_or(&[][..], |d| d.samples[i].as_slice());
            let later = datasets.iter().skip(1);
            StatRow {
                def: *def,
                summaries: datasets.iter().map(|d| d.summary(i)).collect(),
                wasserstein1: later
                    .clone()
                    .map(|d| wasserstein1(first, &d.samples[i]))
                    .collect(),
                ks: later
                    .map(|d| kolmogorov_smirnov(first, &d.samples[i]))
                    .collect(),
            }
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use jalmtp_data::{ObjectState, TrackCategory, VectorMap};

    fn track(id: &str, kind: ObjectType, pts: &[(usize, [f64; 2])], obs: usize) -> Track {
        Track {
            id: id.into(),
            object_type: kind,
            category: TrackCategory::Unscored,
            states: pts
                .iter()
                .map(|&(t, p)| ObjectState {
                    timestep: t,
                    observed: t < obs,
                    position: p,
                    heading: None,
                    velocity: None,
                })
                .collect(),
        }
    }

    fn empty_map() -> Arc<VectorMap> {
        Arc::new(VectorMap::new("empty", Vec::new(), Vec::new(), Vec::new(), "t").unwrap())
    }

    /// Focal at 10 m/s along +x for 20 observed steps, then brakes to a stop at 2 m/s^2 over
    /// the first 5 s of future... with a 30-step (3 s) future.
    pub(crate) fn scenario() -> Scenario {
        let obs = 20;
        let len = 50;
        let mut pts = Vec::new();
        let mut x = 0.0;
        for t in 0..len {
            pts.push((t, [x, 5.0]));
            // 10 m/s while observed, then 10 - 2 (t - 19) * 0.1 ... decelerating 2 m/s^2.
            let v = if t < obs - 1 {
                10.0
            } else {
                (10.0 - 2.0 * (t + 1 - (obs - 1)) as f64 * STEP_S).max(0.0)
            };
            x += v * STEP_S;
        }
        let focal = Track {
            category: TrackCategory::Focal,
            ..track("f", ObjectType::Vehicle, &pts, obs)
        };
        let ped = track(
            "p",
            ObjectType::Pedestrian,
            &(0..25).map(|t| (t, [0.0, 0.0])).collect::<Vec<_>>(),
            obs,
        );
        let tracks = vec![focal, ped];
        Scenario {
            end_timestamp_ns: 4.9e9,
            ..Scenario::in_memory("s", "c", tracks, 0, (obs, len), empty_map())
        }
    }

    #[test]
    fn hand_built_scenario() {
        let s = measure_scenario(&scenario());
        let close = |k: &str, want: f64| {
            let got = s.get(k).unwrap_or(f64::NAN);
            assert!((got - want).abs() < 1e-9, "{k}: {got} vs {want}");
        };
        close("focal_speed", 10.0);
        close("focal_accel", 0.0);
        close("standing", 0.0);
        // Smooth constant-velocity history: no jitter.
        close("jitter", 0.0);
        // CV predicts 10 m/s; the truth brakes at 2 m/s^2 from t0: after h s the gap is h^2
        // (0.5 * 2 * h^2) up to the discretisation: positions advance by the speed at the
        // step's end, so the gap after n steps is sum_{k=1..n} 0.2 k * 0.1 = 0.01 n (n + 1).
        close("cv_fde_1s", 0.01 * 10.0 * 11.0);
        close("cv_fde_2s", 0.01 * 20.0 * 21.0);
        close("cv_fde_3s", 0.01 * 30.0 * 31.0);
        close("cv_fde_3s_below_2m", 0.0);
        close("braking", 1.0);
        close("turning", 0.0);
        // Ends at 4 m/s: no stop.
        close("stopping", 0.0);
        close("tracks", 2.0);
        close("vehicles", 1.0);
        close("pedestrians", 1.0);
        close("pedestrians_per_step", 25.0 / 50.0);
        close("completeness", (1.0 + 0.5) / 2.0);
        close("full_tracks", 0.5);
        close("future_steps", 30.0);
        // No lanes: no distance, no lane-change verdict, a virtual proposal counts 0.
        assert_eq!(s.get("lane_distance"), None);
        assert_eq!(s.get("lane_change"), None);
        close("proposals", 0.0);
    }

    #[test]
    fn short_future_leaves_long_horizons_out() {
        let mut sc = scenario();
        sc.num_timesteps = 35;
        for t in &mut sc.tracks {
            t.states.retain(|s| s.timestep < 35);
        }
        let s = measure_scenario(&sc);
        assert!(s.get("cv_fde_1s").is_some());
        assert_eq!(s.get("cv_fde_2s"), None);
        assert_eq!(s.get("cv_fde_3s"), None);
        assert_eq!(s.get("cv_fde_3s_below_2m"), None);
        let mut d = DatasetStats::new("x");
        d.push(&s);
        d.push(&measure_scenario(&scenario()));
        // Two scenarios, one with a 3 s horizon.
        assert_eq!(d.summary(stat_index("cv_fde_3s").unwrap()).n, 1);
        assert_eq!(d.summary(stat_index("focal_speed").unwrap()).n, 2);
    }

    #[test]
    fn compare_measures_against_the_first() {
        let mut a = DatasetStats::new("a");
        let mut b = DatasetStats::new("b");
        let i = stat_index("focal_speed").unwrap();
        a.samples[i] = vec![0.0, 1.0, 2.0];
        b.samples[i] = vec![3.0, 4.0, 5.0];
        let rows = compare(&[a, b]);
        let r = &rows[i];
        assert_eq!(r.summaries[0].mean, Some(1.0));
        assert_eq!(r.summaries[1].median, Some(4.0));
        assert!((r.wasserstein1[0].unwrap() - 3.0).abs() < 1e-12);
        assert_eq!(r.ks[0], Some(1.0));
        // Empty samples compare to nothing.
        assert_eq!(rows[stat_index("jitter").unwrap()].ks[0], None);
    }
}
