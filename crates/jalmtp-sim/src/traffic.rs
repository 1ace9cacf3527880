//! Microscopic traffic at 10 Hz: IDM car following along each vehicle's route, curvature speed
//! limits, signal phases and first-come-first-served claims on conflict zones (so crossing and
//! merging vehicles never share a zone), discretionary lane changes, smooth lateral and
//! acceleration noise, parked cars and pedestrians on sidewalks.

mod others;

use jalmtp_data::time::STEP_S;
use jalmtp_data::{LaneId, ObjectType};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::SimMap;
use crate::config::SimConfig;
use crate::mapgen::Light;
use crate::network::{CURVE_STEP, Network, Turn};
use crate::rng::{normal, uniform, weighted_index};
use others::Other;

/// What limited a vehicle's acceleration at a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Cause {
    /// Free road (accelerating towards the desired speed, or cruising).
    Free,
    /// Following a leader on its route.
    Leader,
    /// Waiting at a red or yellow signal.
    Signal,
    /// Yielding to a vehicle holding a conflicting zone.
    Yield,
    /// Slowing for a curve.
    Curve,
}

#[derive(Debug, Clone)]
struct LaneChange {
    from: usize,
    offset0: f64,
    dist: f64,
    done: f64,
}

#[derive(Debug, Clone)]
pub(crate) struct Vehicle {
    pub id: u64,
    pub kind: ObjectType,
    pub length: f64,
    pub width: f64,
    route: Vec<usize>,
    pos: usize,
    s: f64,
    pub v: f64,
    a: f64,
    v0: f64,
    /// The driver's own desired speed; `v0` wanders around it (`speed_wander_std`).
    v0_base: f64,
    headway: f64,
    a_max: f64,
    b_comf: f64,
    odo: f64,
    lat_target: f64,
    lat: f64,
    /// Constant offset from the lane centre, metres.
    bias: f64,
    lc: Option<LaneChange>,
    pub alive: bool,
    pub cause: Cause,
    heading: f64,
}

impl Vehicle {
    pub fn lane(&self) -> usize {
        self.route[self.pos]
    }

    pub fn lane_changing(&self) -> bool {
        self.lc.is_some()
    }

    /// Arc length of this vehicle's centre measured along `lane`: on it, in a lane change away
    /// from it, on a successor (beyond its end) or, with `preds`, on a predecessor (negative).
    /// `None` when it is elsewhere.
    fn s_along(&self, net: &Network, lane: usize, preds: bool) -> Option<f64> {
        let (on, len) = (self.lane(), net.lanes[lane].len);
        if on == lane {
            Some(self.s)
        } else if self.lc.as_ref().is_some_and(|lc| lc.from == lane) {
            Some(self.s * len / net.lanes[on].len)
        } else if net.lanes[lane].succ.contains(&on) {
            Some(self.s + len)
        } else if preds && net.lanes[lane].pred.contains(&on) {
            Some(self.s - net.lanes[on].len)
        } else {
            None
        }
    }

    fn lc_offset(&self) -> (f64, f64) {
        match &self.lc {
            None => (0.0, 0.0),
            Some(lc) => {
                let x = (lc.done / lc.dist).clamp(0.0, 1.0);
                let off = lc.offset0 * (1.0 - (3.0 * x * x - 2.0 * x * x * x));
                let slope = lc.offset0 * (-6.0 * x + 6.0 * x * x) / lc.dist;
                (off, slope)
            }
        }
    }
}

/// One agent's kinematic state at a step.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pose {
    pub pos: [f64; 2],
    pub heading: f64,
    pub vel: [f64; 2],
}

/// The running simulation.
pub(crate) struct World<'a> {
    pub cfg: &'a SimConfig,
    pub map: &'a SimMap,
    pub rng: ChaCha8Rng,
    pub vehicles: Vec<Vehicle>,
    pub others: Vec<Other>,
    claims: Vec<Vec<(usize, f64)>>,
    occ: Vec<Vec<(f64, usize)>>,
    touched: Vec<usize>,
    sources: Vec<(usize, f64)>,
    rate: f64,
    next_id: u64,
    pub step: usize,
}

fn idm_accel(v: f64, v0: f64, gap: f64, dv: f64, veh: &Vehicle, s0: f64, delta: f64) -> (f64, f64) {
    let a_free = if v <= v0 {
        veh.a_max * (1.0 - (v / v0).powf(delta))
    } else {
        -(4.0 * veh.b_comf * (v / v0 - 1.0)).min(1.5 * veh.b_comf)
    };
    let a_int = if gap.is_finite() {
        let s_star =
            s0 + (v * veh.headway + v * dv / (2.0 * (veh.a_max * veh.b_comf).sqrt())).max(0.0);
        -veh.a_max * (s_star / gap.max(0.1)).powi(2)
    } else {
        0.0
    };
    (a_free, a_int)
}

impl<'a> World<'a> {
    pub fn new(cfg: &'a SimConfig, map: &'a SimMap, mut rng: ChaCha8Rng) -> World<'a> {
        let n = map.net.lanes.len();
        let rate = uniform(&mut rng, cfg.traffic.arrival_rate);
        let mut w = World {
            cfg,
            map,
            rng,
            vehicles: Vec::new(),
            others: Vec::new(),
            claims: vec![Vec::new(); n],
            occ: vec![Vec::new(); n],
            touched: Vec::new(),
            sources: Vec::new(),
            rate,
            next_id: 1,
            step: 0,
        };
        w.init();
        w
    }

    fn needs_permission(&self, lane: usize) -> bool {
        let l = &self.map.net.lanes[lane];
        !l.conflicts.is_empty() || l.signal.is_some()
    }

    fn plan_route(&mut self, start: usize) -> Vec<usize> {
        let tw = &self.cfg.traffic.turn_weights;
        let mut route = vec![start];
        let mut total = 0.0;
        let mut cur = start;
        while route.len() < 64 && total < 3000.0 {
            let lane = &self.map.net.lanes[cur];
            if lane.succ.is_empty() {
                break;
            }
            let weights: Vec<f64> = lane
                .succ_turn
                .iter()
                .map(|t| match t {
                    Turn::Straight => tw.straight,
                    Turn::Left => tw.left,
                    Turn::Right => tw.right,
                })
                .collect();
            let k = weighted_index(&mut self.rng, &weights).unwrap_or(0);
            cur = lane.succ[k];
            total += self.map.net.lanes[cur].len;
            route.push(cur);
        }
        route
    }

    fn new_vehicle(&mut self, lane: usize, s: f64, v: Option<f64>) -> Vehicle {
        let t = &self.cfg.traffic;
        let d = &self.cfg.driver;
        let route = self.plan_route(lane);
        // Buses only drive straight routes: an 11 m body on a tight junction turn sweeps over
        // the neighbouring lanes, which the conflict zones (sized for cars) do not cover.
        let straight_only = route.windows(2).all(|w| {
            let l = &self.map.net.lanes[w[0]];
            l.succ
                .iter()
                .position(|&j| j == w[1])
                .is_some_and(|k| l.succ_turn[k] == Turn::Straight)
        });
        let bus = self.rng.random::<f64>() < t.bus_share && straight_only;
        let (kind, length, width) = if bus {
            (ObjectType::Bus, uniform(&mut self.rng, [10.0, 12.5]), 2.5)
        } else {
            (
                ObjectType::Vehicle,
                uniform(&mut self.rng, [4.2, 5.0]),
                uniform(&mut self.rng, [1.75, 2.0]),
            )
        };
        let v0 = (t.desired_speed_mean + t.desired_speed_std * normal(&mut self.rng))
            .clamp(t.desired_speed_range[0], t.desired_speed_range[1])
            * if bus { 0.85 } else { 1.0 };
        let id = self.take_id();
        let v = v.unwrap_or(v0 * uniform(&mut self.rng, [0.7, 1.0]));
        let lat = self.cfg.traffic.lateral_noise_std * normal(&mut self.rng);
        let bias = if t.lateral_bias > 0.0 {
            uniform(&mut self.rng, [-t.lateral_bias, t.lateral_bias])
        } else {
            0.0
        };
        let heading = self.map.net.lanes[lane].heading(s);
        Vehicle {
            id,
            kind,
            length,
            width,
            route,
            pos: 0,
            s,
            v,
            a: 0.0,
            v0,
            v0_base: v0,
            headway: uniform(&mut self.rng, d.time_headway),
            a_max: uniform(&mut self.rng, d.max_accel) * if bus { 0.7 } else { 1.0 },
            b_comf: uniform(&mut self.rng, d.comfortable_decel),
            odo: 0.0,
            lat_target: lat,
            lat,
            bias,
            lc: None,
            alive: true,
            cause: Cause::Free,
            heading,
        }
    }

    fn init(&mut self) {
        let net = &self.map.net;
        let n = net.lanes.len();
        // Sources: lanes nobody feeds, outside junctions.
        for i in 0..n {
            let l = &net.lanes[i];
            if l.pred.is_empty() && !self.needs_permission(i) {
                let first = self.exp_arrival();
                self.sources.push((i, first));
            }
        }
        // Initial vehicles on every lane that needs no permission, spaced out.
        let mut placed: Vec<[f64; 2]> = Vec::new();
        for i in 0..n {
            if self.needs_permission(i) {
                continue;
            }
            let len = self.map.net.lanes[i].len;
            let spacing = uniform(&mut self.rng, self.cfg.traffic.initial_spacing);
            let mut s = self.rng.random::<f64>() * spacing;
            while s < len - 3.0 {
                let p = self.map.net.lanes[i].point(s);
                if placed
                    .iter()
                    .all(|q| (q[0] - p[0]).hypot(q[1] - p[1]) > 16.0)
                {
                    let mut veh = self.new_vehicle(i, s, None);
                    // Start at a speed that suits the spacing so warm-up is calm.
                    veh.v = veh.v.min((spacing - 8.0).max(0.0) / veh.headway);
                    placed.push(p);
                    self.vehicles.push(veh);
                }
                s += spacing;
            }
        }
        self.place_others();
    }

    fn take_id(&mut self) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        id
    }

    fn exp_arrival(&mut self) -> f64 {
        if self.rate <= 0.0 {
            return f64::INFINITY;
        }
        let u: f64 = self.rng.random::<f64>().max(1e-12);
        -u.ln() / self.rate
    }

    /// Time of the current step, seconds.
    fn time(&self) -> f64 {
        self.step as f64 * STEP_S
    }

    fn zone_free(&self, lane: usize, me: usize) -> bool {
        for c in &self.map.net.lanes[lane].conflicts {
            for &(h, start) in &self.claims[c.other] {
                if h == me {
                    continue;
                }
                let hv = &self.vehicles[h];
                let rear = hv.odo - start - hv.length / 2.0;
                if rear < c.other_zone[1] {
                    return false;
                }
            }
        }
        true
    }

    fn has_claim(&self, lane: usize, me: usize) -> bool {
        self.claims[lane].iter().any(|(h, _)| *h == me)
    }

    fn build_occupancy(&mut self) {
        for &l in &self.touched {
            self.occ[l].clear();
        }
        self.touched.clear();
        for (i, v) in self.vehicles.iter().enumerate() {
            if !v.alive {
                continue;
            }
            let l = v.lane();
            self.occ[l].push((v.s, i));
            self.touched.push(l);
            if let Some(lc) = &v.lc {
                let ratio = self.map.net.lanes[lc.from].len / self.map.net.lanes[l].len;
                self.occ[lc.from].push((v.s * ratio, i));
                self.touched.push(lc.from);
            }
        }
        self.touched.sort_unstable();
        self.touched.dedup();
        for &l in &self.touched {
            self.occ[l].sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        }
    }

    /// Nearest leader ahead of vehicle `i` on `lane` starting at `offset` (distance from `i`'s
    /// centre to the lane start), only beyond `s_min` on that lane.
    fn leader_on(&self, i: usize, lane: usize, offset: f64, s_min: f64) -> Option<(f64, f64)> {
        let me = &self.vehicles[i];
        self.occ[lane]
            .iter()
            .filter(|(s, o)| *o != i && (*s > s_min || (*s == s_min && *o > i)))
            .map(|&(s, o)| {
                let other = &self.vehicles[o];
                (offset + s - (me.length + other.length) / 2.0, other.v)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    fn accel(&mut self, i: usize) -> (f64, Cause) {
        let d = &self.cfg.driver;
        let (s0, delta) = (d.min_gap, d.delta);
        let veh = &self.vehicles[i];
        let v = veh.v;
        let commit = 10.0
            + (s0 + v * veh.headway + v * v / (2.0 * (veh.a_max * veh.b_comf).sqrt())).max(10.0);
        let brake_look = v * v / veh.b_comf + 10.0;
        let horizon = commit.max(brake_look).max(60.0);
        let mut gap = f64::INFINITY;
        let mut dv = 0.0;
        let mut obstacle = Cause::Leader;
        let mut v_allow = f64::INFINITY;
        let mut offset = -veh.s;
        let route = veh.route.clone();
        let (pos, s_me, length, b_look) = (veh.pos, veh.s, veh.length, 0.5 * veh.b_comf);
        if let Some(lc) = &veh.lc {
            let ratio = self.map.net.lanes[lc.from].len / self.map.net.lanes[route[pos]].len;
            let s_from = s_me * ratio;
            if let Some((g, vl)) = self.leader_on(i, lc.from, -s_from, s_from) {
                gap = g;
                dv = v - vl;
            }
        }
        for (p, &lane) in route.iter().enumerate().skip(pos) {
            if offset > horizon {
                break;
            }
            let lane_len = self.map.net.lanes[lane].len;
            if p > pos && self.needs_permission(lane) && !self.has_claim(lane, i) {
                let line = offset - length / 2.0;
                let signal = self.map.net.lanes[lane]
                    .signal
                    .map(|(plan, g)| self.map.extras.plans[plan].light(self.time(), g));
                let green = signal.is_none_or(|l| l == Light::Green);
                if line <= commit && green && self.zone_free(lane, i) {
                    let odo = self.vehicles[i].odo;
                    self.claims[lane].push((i, odo + offset));
                } else {
                    let g = line - 1.0;
                    if g < gap {
                        gap = g;
                        dv = v;
                        obstacle = if green { Cause::Yield } else { Cause::Signal };
                    }
                    break;
                }
            }
            // Curvature look-ahead: the speed that still allows slowing to each sample's limit.
            let l = &self.map.net.lanes[lane];
            let start = if p == pos { s_me } else { 0.0 };
            let mut s = (start / CURVE_STEP).ceil() * CURVE_STEP;
            while s <= lane_len && offset + s <= brake_look {
                let x = (offset + s).max(0.0);
                let vc = l.vcurve_at(s);
                v_allow = v_allow.min((vc * vc + 2.0 * b_look * x).sqrt());
                s += CURVE_STEP;
            }
            let s_min = if p == pos { s_me } else { f64::MIN };
            if let Some((g, vl)) = self.leader_on(i, lane, offset, s_min) {
                if g < gap {
                    gap = g;
                    dv = v - vl;
                    obstacle = Cause::Leader;
                }
                break;
            }
            offset += lane_len;
        }
        let veh = &self.vehicles[i];
        let v0 = veh.v0.min(v_allow).max(1.0);
        let (a_free, a_int) = idm_accel(v, v0, gap, dv, veh, s0, delta);
        let mut a = a_free + a_int;
        let cause = if a_int < -0.3 && -a_int > a_free.abs() {
            obstacle
        } else if v0 < veh.v0 && a < 0.0 {
            Cause::Curve
        } else {
            Cause::Free
        };
        if v > 0.5 {
            a += self.cfg.traffic.accel_noise_std * normal(&mut self.rng);
        }
        (a.clamp(-d.max_decel, veh.a_max), cause)
    }

    /// Advances one step.
    pub fn advance(&mut self) {
        self.build_occupancy();
        let n = self.vehicles.len();
        for i in 0..n {
            if self.vehicles[i].alive {
                let (a, c) = self.accel(i);
                self.vehicles[i].a = a;
                self.vehicles[i].cause = c;
            }
        }
        let noise = &self.cfg.traffic;
        if noise.speed_wander_std > 0.0 {
            // Ornstein-Uhlenbeck wander of the desired speed: drivers speed up and ease off.
            let rho = (-STEP_S / noise.speed_wander_time).exp();
            let k = noise.speed_wander_std * (1.0 - rho * rho).sqrt();
            let lo = noise.desired_speed_range[0] * 0.5;
            for veh in self.vehicles.iter_mut().filter(|v| v.alive) {
                let dev = (veh.v0 - veh.v0_base) * rho + k * normal(&mut self.rng);
                veh.v0 = (veh.v0_base + dev).max(lo);
            }
        }
        for i in 0..n {
            if !self.vehicles[i].alive {
                continue;
            }
            let (v, a) = (self.vehicles[i].v, self.vehicles[i].a);
            let mut v_new = v + a * STEP_S;
            let ds = if v_new < 0.0 {
                v_new = 0.0;
                if a < 0.0 { v * v / (-2.0 * a) } else { 0.0 }
            } else {
                (v + v_new) / 2.0 * STEP_S
            };
            let rho = (-ds / noise.lateral_noise_length).exp();
            let rho2 = (-ds / 8.0).exp();
            let eps = normal(&mut self.rng);
            let veh = &mut self.vehicles[i];
            veh.v = v_new;
            veh.s += ds;
            veh.odo += ds;
            let sd = noise.lateral_noise_std;
            veh.lat_target = (veh.lat_target * rho + sd * (1.0 - rho * rho).sqrt() * eps)
                .clamp(-2.0 * sd, 2.0 * sd);
            veh.lat += (veh.lat_target - veh.lat) * (1.0 - rho2);
            let mut moved_lane = false;
            if let Some(lc) = &mut veh.lc {
                lc.done += ds;
                if lc.done >= lc.dist {
                    veh.lc = None;
                }
            }
            while veh.s >= self.map.net.lanes[veh.route[veh.pos]].len {
                let len = self.map.net.lanes[veh.route[veh.pos]].len;
                if veh.pos + 1 < veh.route.len() {
                    veh.s -= len;
                    veh.pos += 1;
                    moved_lane = true;
                } else {
                    veh.alive = false;
                    break;
                }
            }
            if moved_lane && let Some(lc) = &mut veh.lc {
                // The old lane is behind now; keep the lateral motion, drop the shadow.
                lc.from = veh.route[veh.pos];
            }
        }
        // Release claims whose holder has cleared the lane's zones or left the map.
        for lane in 0..self.claims.len() {
            if self.claims[lane].is_empty() {
                continue;
            }
            let end = self.map.net.lanes[lane].zone_end;
            let vehicles = &self.vehicles;
            self.claims[lane].retain(|&(h, start)| {
                let hv = &vehicles[h];
                hv.alive && hv.odo - start - hv.length / 2.0 < end
            });
        }
        self.step += 1;
        if self.cfg.traffic.lane_changes {
            self.lane_changes();
        }
        self.spawn();
        self.move_others();
    }

    fn lane_changes(&mut self) {
        let p = self.cfg.traffic.lane_change_rate * STEP_S;
        let n = self.vehicles.len();
        for i in 0..n {
            let veh = &self.vehicles[i];
            if !veh.alive || veh.lc.is_some() || veh.v < 3.0 || veh.kind == ObjectType::Bus {
                continue;
            }
            if self.rng.random::<f64>() >= p {
                continue;
            }
            let cur = veh.lane();
            if self.needs_permission(cur) {
                continue;
            }
            let net = &self.map.net;
            let left = self.rng.random::<bool>();
            let target = if left {
                net.lanes[cur].left
            } else {
                net.lanes[cur].right
            };
            let Some(target) = target else { continue };
            if self.needs_permission(target) {
                continue;
            }
            let dur = uniform(&mut self.rng, self.cfg.traffic.lane_change_duration);
            let veh = &self.vehicles[i];
            let dist = veh.v.max(5.0) * dur;
            let (lc_len, lt_len) = (net.lanes[cur].len, net.lanes[target].len);
            if veh.s + dist + 5.0 > lc_len {
                continue;
            }
            let s_t = veh.s * lt_len / lc_len;
            // Gap check on the target lane: leader and follower (also lane changers there).
            let mut lead_gap = f64::INFINITY;
            let mut follow: Option<(f64, usize)> = None;
            for (j, o) in self.vehicles.iter().enumerate() {
                if j == i || !o.alive {
                    continue;
                }
                let Some(so) = o.s_along(net, target, true) else {
                    continue;
                };
                let g = (so - s_t).abs() - (o.length + veh.length) / 2.0;
                if so >= s_t {
                    lead_gap = lead_gap.min(g);
                } else if follow.is_none_or(|(fg, _)| g < fg) {
                    follow = Some((g, j));
                }
            }
            let s0 = self.cfg.driver.min_gap;
            if lead_gap < s0 + 0.6 * veh.v * veh.headway {
                continue;
            }
            if let Some((g, j)) = follow {
                let f = &self.vehicles[j];
                let (af, ai) = idm_accel(f.v, f.v0, g, f.v - veh.v, f, s0, self.cfg.driver.delta);
                if g < s0 + 0.8 * f.v * f.headway || af + ai < -f.b_comf {
                    continue;
                }
            }
            // Offset of the old lane seen from the target: left target -> we start right of it.
            let lane_gap = {
                let a = net.lanes[cur].point(veh.s);
                let b = net.lanes[target].point(s_t);
                (a[0] - b[0]).hypot(a[1] - b[1])
            };
            let offset0 = if left { -lane_gap } else { lane_gap };
            let mut route = self.plan_route(target);
            if route.is_empty() {
                route = vec![target];
            }
            let veh = &mut self.vehicles[i];
            veh.route = route;
            veh.pos = 0;
            veh.s = s_t;
            veh.lc = Some(LaneChange {
                from: cur,
                offset0,
                dist,
                done: 0.0,
            });
        }
    }

    fn spawn(&mut self) {
        let t = self.time();
        for k in 0..self.sources.len() {
            let (lane, at) = self.sources[k];
            if at > t {
                continue;
            }
            // First vehicle on the lane or its successors within 60 m.
            let mut first: Option<(f64, f64, f64)> = None;
            for o in self.vehicles.iter().filter(|o| o.alive) {
                let Some(s) = o.s_along(&self.map.net, lane, false) else {
                    continue;
                };
                let rear = s - o.length / 2.0;
                if first.is_none_or(|f| rear < f.0) {
                    first = Some((rear, o.v, o.length));
                }
            }
            let mut veh = self.new_vehicle(lane, 0.0, None);
            veh.s = veh.length / 2.0;
            let ok = match first {
                None => true,
                Some((rear, vl, _)) => {
                    let gap = rear - veh.length;
                    let s0 = self.cfg.driver.min_gap;
                    if gap > s0 + veh.v * veh.headway * 1.2 {
                        true
                    } else if gap > s0 + 4.0 {
                        veh.v = veh.v.min(vl).min((gap - s0) / veh.headway);
                        true
                    } else {
                        false
                    }
                }
            };
            if ok {
                self.vehicles.push(veh);
                let next = t + self.exp_arrival();
                self.sources[k].1 = next;
            } else {
                // Give the id back: the vehicle never existed.
                self.next_id -= 1;
            }
        }
    }

    /// Kinematic state of vehicle `i` now.
    pub fn vehicle_pose(&mut self, i: usize) -> Pose {
        let veh = &self.vehicles[i];
        let lane = &self.map.net.lanes[veh.lane()];
        let c = lane.point(veh.s);
        // Body heading: the chord between points 1.5 m behind and ahead along the route, as a
        // wheelbase smooths the heading over curvature jumps at lane joins.
        let along = |d: f64| -> [f64; 2] {
            let mut s = veh.s + d;
            let mut p = veh.pos;
            while s > self.map.net.lanes[veh.route[p]].len && p + 1 < veh.route.len() {
                s -= self.map.net.lanes[veh.route[p]].len;
                p += 1;
            }
            while s < 0.0 && p > veh.pos {
                p -= 1;
                s += self.map.net.lanes[veh.route[p]].len;
            }
            self.map.net.lanes[veh.route[p]].point(s)
        };
        let (b, f) = (along(-1.5), along(1.5));
        let h = (f[1] - b[1]).atan2(f[0] - b[0]);
        let (lco, lcs) = veh.lc_offset();
        let off = veh.lat + veh.bias + lco;
        let pos = [c[0] - off * h.sin(), c[1] + off * h.cos()];
        // Heading follows the lateral drift (slope of the offset along the path).
        let slope = lcs + (veh.lat_target - veh.lat) * (1.0 / 8.0);
        // The slope is geometric (per metre of path), so it holds at any speed.
        let heading = jalmtp_data::geometry::wrap_angle(h + slope.atan());
        let veh = &mut self.vehicles[i];
        veh.heading = heading;
        Pose {
            pos,
            heading,
            vel: [veh.v * heading.cos(), veh.v * heading.sin()],
        }
    }

    /// Lane id vehicle `i` is on.
    pub fn lane_id(&self, i: usize) -> LaneId {
        self.map.net.lanes[self.vehicles[i].lane()].id
    }
}
