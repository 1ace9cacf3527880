//! Agents off the lanes: parked cars, pedestrians, static objects and cyclists. Kept apart from
//! the lane-following vehicle model because they share nothing with it but the world's RNG and
//! id counter: they are placed once and then walk (or stand) on their own paths.

use jalmtp_data::ObjectType;
use jalmtp_data::geometry::{cumulative_lengths, heading_at, point_at, wrap_angle};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::{Pose, World};
use crate::rng::uniform;
use jalmtp_data::time::STEP_S;

/// A static or walking non-vehicle agent, or a parked car.
#[derive(Debug, Clone)]
pub(crate) struct Other {
    pub id: u64,
    pub kind: ObjectType,
    pub length: f64,
    pub width: f64,
    path: Vec<[f64; 2]>,
    cum: Vec<f64>,
    s: f64,
    speed: f64,
    dir: f64,
    pub parked: bool,
}

impl World<'_> {
    /// Places the parked cars, pedestrians, static objects and cyclists of a new world.
    pub(super) fn place_others(&mut self) {
        // Copies of the shared references, so the borrows outlive `&mut self` calls.
        let (cfg, map) = (self.cfg, self.map);
        let (t, ex) = (&cfg.traffic, &map.extras);
        if !ex.parking.is_empty() && t.max_parked > 0 {
            self.place_parked(t.min_parked, t.max_parked);
        }
        let sidewalks = !ex.sidewalks.is_empty();
        if sidewalks && t.max_pedestrians > 0 {
            let k = self.rng.random_range(t.min_pedestrians..=t.max_pedestrians);
            for _ in 0..k {
                // A fifth of the pedestrians stand (waiting, talking).
                self.place_walker(ObjectType::Pedestrian, [0.5, 0.5], |rng| {
                    if rng.random::<f64>() < 0.2 {
                        0.0
                    } else {
                        uniform(rng, [0.8, 1.6])
                    }
                });
            }
        }
        let [o_lo, o_hi] = t.static_objects;
        if sidewalks && o_hi > 0 {
            let k = self.rng.random_range(o_lo..=o_hi);
            for _ in 0..k {
                self.place_static();
            }
        }
        let [c_lo, c_hi] = t.cyclists;
        if sidewalks && c_hi > 0 {
            let k = self.rng.random_range(c_lo..=c_hi);
            for _ in 0..k {
                self.place_walker(ObjectType::Cyclist, [1.8, 0.7], |rng| {
                    uniform(rng, [3.0, 6.0])
                });
            }
        }
    }

    /// Up to a draw from `min..=max` parked cars, each on a distinct parking spot (a spot
    /// drawn twice is skipped, not redrawn).
    fn place_parked(&mut self, min: usize, max: usize) {
        let map = self.map;
        let ex = &map.extras;
        let k = self.rng.random_range(min..=max);
        let mut used: Vec<usize> = Vec::new();
        for _ in 0..k {
            let j = self.rng.random_range(0..ex.parking.len());
            if used.contains(&j) {
                continue;
            }
            used.push(j);
            let sp = ex.parking[j];
            let length = uniform(&mut self.rng, [4.2, 5.0]);
            self.push_standing(ObjectType::Vehicle, [length, 1.9], sp.pos, sp.heading);
        }
    }

    /// A static object beside a random sidewalk point.
    fn place_static(&mut self) {
        let Some((side, cum, s)) = self.sidewalk_spot() else {
            return;
        };
        // Between the sidewalk and the kerb.
        let p = point_at(&side, &cum, s);
        let h = heading_at(&side, &cum, s);
        let off = uniform(&mut self.rng, [-1.2, 1.2]);
        let p = [p[0] - off * h.sin(), p[1] + off * h.cos()];
        self.push_standing(ObjectType::Static, [0.6, 0.6], p, h);
    }

    /// A pedestrian or cyclist at a random sidewalk point, going either way at `speed(rng)`.
    fn place_walker(
        &mut self,
        kind: ObjectType,
        size: [f64; 2],
        speed: impl FnOnce(&mut ChaCha8Rng) -> f64,
    ) {
        let Some((path, cum, s)) = self.sidewalk_spot() else {
            return;
        };
        let speed = speed(&mut self.rng);
        let dir = if self.rng.random::<bool>() { 1.0 } else { -1.0 };
        self.push_other(kind, size, (path, cum), Some((s, speed, dir)));
    }

    /// A random sidewalk (path, arc lengths) and a uniform arc length on it; `None` for a
    /// degenerate sidewalk of one point.
    fn sidewalk_spot(&mut self) -> Option<(Vec<[f64; 2]>, Vec<f64>, f64)> {
        let map = self.map;
        let sidewalks = &map.extras.sidewalks;
        let j = self.rng.random_range(0..sidewalks.len());
        let path = sidewalks[j].clone();
        if path.len() < 2 {
            return None;
        }
        let cum = cumulative_lengths(&path);
        let len = cum.last().copied().unwrap_or(0.0);
        let s = self.rng.random::<f64>() * len;
        Some((path, cum, s))
    }

    /// An agent that never moves at `pos`: its path is a one-metre stub that only carries the
    /// heading.
    fn push_standing(&mut self, kind: ObjectType, size: [f64; 2], pos: [f64; 2], heading: f64) {
        let path = vec![pos, [pos[0] + heading.cos(), pos[1] + heading.sin()]];
        let cum = cumulative_lengths(&path);
        self.push_other(kind, size, (path, cum), None);
    }

    /// Adds an agent with the next id; `motion` is `(s, speed, dir)` of a walker, `None` for
    /// one parked at the start of its path.
    fn push_other(
        &mut self,
        kind: ObjectType,
        [length, width]: [f64; 2],
        (path, cum): (Vec<[f64; 2]>, Vec<f64>),
        motion: Option<(f64, f64, f64)>,
    ) {
        let (s, speed, dir) = motion.unwrap_or((0.0, 0.0, 1.0));
        let id = self.take_id();
        self.others.push(Other {
            id,
            kind,
            length,
            width,
            path,
            cum,
            s,
            speed,
            dir,
            parked: motion.is_none(),
        });
    }

    /// One step of the walking agents: back and forth along their paths.
    pub(super) fn move_others(&mut self) {
        for o in &mut self.others {
            if o.speed > 0.0 {
                let len = o.cum.last().copied().unwrap_or(0.0);
                o.s += o.dir * o.speed * STEP_S;
                if o.s > len || o.s < 0.0 {
                    o.dir = -o.dir;
                    o.s = o.s.clamp(0.0, len);
                }
            }
        }
    }

    /// Kinematic state of other agent `i` now.
    pub fn other_pose(&self, i: usize) -> Pose {
        let o = &self.others[i];
        let pos = point_at(&o.path, &o.cum, o.s);
        let mut h = heading_at(&o.path, &o.cum, o.s);
        if o.dir < 0.0 {
            h += std::f64::consts::PI;
        }
        let h = wrap_angle(h);
        Pose {
            pos,
            heading: h,
            vel: [o.speed * h.cos(), o.speed * h.sin()],
        }
    }
}
