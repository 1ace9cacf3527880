//! Every knob of the simulator in one serde struct with defaults, so a run can be saved beside
//! its output (`simulate_config.json`) and reproduced exactly.

use serde::{Deserialize, Serialize};

use jalmtp_data::Protocol;

use crate::error::{SimError, SimResult};

/// Closed range `[min, max]` from which a value is drawn uniformly.
pub type Range = [f64; 2];

/// Complete simulator configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Observed steps per scenario (Argoverse 1: 20, Argoverse 2: 50).
    pub num_observed: usize,
    /// Future steps per scenario (Argoverse 1: 30, Argoverse 2: 60).
    pub num_future: usize,
    /// Steps simulated before the window starts, so traffic is in steady state.
    pub warmup_steps: usize,
    /// How many consecutive scenario indices share one procedural map (1: a map per scenario).
    pub scenarios_per_map: usize,
    /// `city` column of the written scenarios.
    pub city: String,
    /// Procedural map generation.
    pub map: MapConfig,
    /// Spawning, routes and noise.
    pub traffic: TrafficConfig,
    /// Intelligent Driver Model parameters.
    pub driver: DriverConfig,
    /// Traffic signals at four-way and T junctions.
    pub signals: SignalConfig,
    /// Focal agent mining and track categories.
    pub mining: MiningConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            num_observed: 20,
            num_future: 30,
            warmup_steps: 150,
            scenarios_per_map: 1,
            city: "simcity".to_string(),
            map: MapConfig::default(),
            traffic: TrafficConfig::default(),
            driver: DriverConfig::default(),
            signals: SignalConfig::default(),
            mining: MiningConfig::default(),
        }
    }
}

/// Relative frequency of each procedural layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LayoutWeights {
    /// Four-way intersection.
    pub four_way: f64,
    /// T intersection.
    pub t_junction: f64,
    /// One-way road splitting into a through branch and an exit.
    pub fork: f64,
    /// On-ramp joining a one-way road.
    pub merge: f64,
}

impl Default for LayoutWeights {
    fn default() -> Self {
        LayoutWeights {
            four_way: 0.4,
            t_junction: 0.3,
            fork: 0.15,
            merge: 0.15,
        }
    }
}

/// Procedural road network generation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapConfig {
    /// Layout frequencies.
    pub layouts: LayoutWeights,
    /// Lanes per direction, inclusive range (1..=3).
    pub lanes_per_direction: [usize; 2],
    /// Lane width, metres.
    pub lane_width: f64,
    /// Length of each road arm from the junction, metres.
    pub arm_length: Range,
    /// Probability that an arm is curved rather than straight.
    pub curved_arm_prob: f64,
    /// Largest heading change along a curved arm, degrees.
    pub max_arm_bend_deg: f64,
    /// Length of the lane segments an arm is cut into, metres.
    pub segment_length: Range,
    /// Random deviation of junction arm angles from the ideal, degrees.
    pub angle_jitter_deg: f64,
}

impl Default for MapConfig {
    fn default() -> Self {
        MapConfig {
            layouts: LayoutWeights::default(),
            lanes_per_direction: [1, 3],
            lane_width: 3.5,
            arm_length: [90.0, 140.0],
            curved_arm_prob: 0.4,
            max_arm_bend_deg: 35.0,
            segment_length: [35.0, 60.0],
            angle_jitter_deg: 10.0,
        }
    }
}

/// Route choice weights at junctions and forks (need not sum to 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TurnWeights {
    /// The straightest successor.
    pub straight: f64,
    /// Successors turning left of it.
    pub left: f64,
    /// Successors turning right of it.
    pub right: f64,
}

impl Default for TurnWeights {
    fn default() -> Self {
        TurnWeights {
            straight: 0.5,
            left: 0.25,
            right: 0.25,
        }
    }
}

/// Spawning, routing, lane changes, noise, parked cars and pedestrians.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrafficConfig {
    /// Arrival rate per entry lane, vehicles per second (drawn per map: light to heavy).
    pub arrival_rate: Range,
    /// Initial spacing between vehicles on a lane, metres (drawn per lane).
    pub initial_spacing: Range,
    /// Route choice at every lane with several successors.
    pub turn_weights: TurnWeights,
    /// Mean desired speed, m/s.
    pub desired_speed_mean: f64,
    /// Standard deviation of the desired speed, m/s.
    pub desired_speed_std: f64,
    /// Desired speeds are clipped to this range, m/s.
    pub desired_speed_range: Range,
    /// Largest lateral acceleration drivers accept in curves, m/s^2.
    pub max_lateral_accel: f64,
    /// Share of buses among spawned vehicles.
    pub bus_share: f64,
    /// Whether vehicles change lanes.
    pub lane_changes: bool,
    /// Rate of discretionary lane-change attempts, per second per vehicle.
    pub lane_change_rate: f64,
    /// Duration of a lane change, seconds.
    pub lane_change_duration: Range,
    /// Standard deviation of the lateral offset from the centerline, metres (clipped at 2x).
    pub lateral_noise_std: f64,
    /// Correlation length of the lateral offset along the path, metres.
    pub lateral_noise_length: f64,
    /// Standard deviation of the acceleration noise, m/s^2.
    pub accel_noise_std: f64,
    /// Largest number of parked cars per procedural map.
    pub max_parked: usize,
    /// Largest number of pedestrians per procedural map.
    pub max_pedestrians: usize,
    /// Smallest number of parked cars per procedural map (drawn uniformly up to `max_parked`;
    /// fewer where the map has fewer parking spots).
    pub min_parked: usize,
    /// Smallest number of pedestrians per procedural map (drawn uniformly up to
    /// `max_pedestrians`).
    pub min_pedestrians: usize,
    /// Smallest and largest number of cyclists per procedural map; they ride the paths beside
    /// the road (the sidewalks) at 3-6 m/s, off the lanes.
    pub cyclists: [usize; 2],
    /// Smallest and largest number of static objects (AV2 `static`: bins, cones, poles the
    /// labellers tracked) per procedural map, standing beside the road.
    pub static_objects: [usize; 2],
    /// Each vehicle keeps a constant offset from the lane centre drawn uniformly from
    /// `[-lateral_bias, lateral_bias]`, metres (drivers off-centre in wide urban lanes; on top
    /// of the correlated lateral noise).
    pub lateral_bias: f64,
    /// Standard deviation of the wander of each driver's desired speed around its own value,
    /// m/s (an Ornstein-Uhlenbeck process: speeding up and easing off on a free road); 0: none.
    pub speed_wander_std: f64,
    /// Correlation time of that wander, seconds.
    pub speed_wander_time: f64,
    /// Standard deviation of white noise added to every recorded position, metres (labelling
    /// noise; velocities then become finite differences of the noisy positions, as in the
    /// real logs). 0: exact positions and velocities.
    pub observation_noise_std: f64,
}

impl Default for TrafficConfig {
    fn default() -> Self {
        TrafficConfig {
            arrival_rate: [0.08, 0.4],
            initial_spacing: [18.0, 60.0],
            turn_weights: TurnWeights::default(),
            desired_speed_mean: 13.0,
            desired_speed_std: 2.5,
            desired_speed_range: [7.0, 19.0],
            max_lateral_accel: 2.5,
            bus_share: 0.04,
            lane_changes: true,
            lane_change_rate: 0.08,
            lane_change_duration: [2.5, 4.0],
            lateral_noise_std: 0.15,
            lateral_noise_length: 25.0,
            accel_noise_std: 0.08,
            max_parked: 4,
            max_pedestrians: 4,
            min_parked: 0,
            min_pedestrians: 0,
            cyclists: [0, 0],
            static_objects: [0, 0],
            lateral_bias: 0.0,
            speed_wander_std: 0.0,
            speed_wander_time: 5.0,
            observation_noise_std: 0.0,
        }
    }
}

/// Intelligent Driver Model parameters, drawn per vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DriverConfig {
    /// Desired time headway T, seconds.
    pub time_headway: Range,
    /// Minimum standstill gap s0, metres.
    pub min_gap: f64,
    /// Maximum acceleration a, m/s^2.
    pub max_accel: Range,
    /// Comfortable deceleration b, m/s^2.
    pub comfortable_decel: Range,
    /// Hard bound on deceleration (emergency braking), m/s^2.
    pub max_decel: f64,
    /// Acceleration exponent delta.
    pub delta: f64,
}

impl Default for DriverConfig {
    fn default() -> Self {
        DriverConfig {
            time_headway: [1.0, 1.8],
            min_gap: 2.0,
            max_accel: [1.0, 2.0],
            comfortable_decel: [1.5, 2.5],
            max_decel: 7.0,
            delta: 4.0,
        }
    }
}

/// Fixed-time signals: opposite arms share a phase, left turns yield to oncoming traffic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SignalConfig {
    /// Probability that a four-way or T junction is signalised (otherwise first come, first
    /// served yielding).
    pub signalized_prob: f64,
    /// Green time per phase, seconds.
    pub green: Range,
    /// Yellow time, seconds.
    pub yellow: f64,
    /// All-red clearance time, seconds.
    pub all_red: f64,
}

impl Default for SignalConfig {
    fn default() -> Self {
        SignalConfig {
            signalized_prob: 0.7,
            green: [8.0, 20.0],
            yellow: 3.0,
            all_red: 2.0,
        }
    }
}

/// Focal agent mining and track categories.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MiningConfig {
    /// Candidates are drawn with weight `exp(bias * score)`: 0 picks uniformly, large values
    /// always pick the most interesting vehicle.
    pub interesting_bias: f64,
    /// Fully observed vehicles within this distance of the focal agent (at the last observed
    /// step) are scored (category 2); farther ones are unscored (1).
    pub scored_radius: f64,
    /// Attempts (fresh sub-seeds) before giving up when no vehicle is observed over the whole
    /// window.
    pub max_attempts: usize,
    /// Focal candidates must travel at least this far over the window, metres (the real sets
    /// cut one scenario per moving vehicle); 0 accepts standing vehicles. When no vehicle
    /// qualifies, every fully observed vehicle is a candidate.
    pub min_focal_travel: f64,
    /// Other agents are recorded only at the steps where they are within this distance of the
    /// focal agent, metres (a sensor's range: tracks enter and leave, leaving fragments);
    /// 0 records every agent on the map at every step.
    pub visible_radius: f64,
}

impl Default for MiningConfig {
    fn default() -> Self {
        MiningConfig {
            interesting_bias: 1.0,
            scored_radius: 50.0,
            max_attempts: 8,
            min_focal_travel: 0.0,
            visible_radius: 0.0,
        }
    }
}

fn check_range(field: &str, r: Range, lo: f64, hi: f64) -> SimResult<()> {
    if !(r[0].is_finite() && r[1].is_finite() && lo <= r[0] && r[0] <= r[1] && r[1] <= hi) {
        return Err(SimError::config(
            field,
            format!(
                "[{}, {}] must satisfy {lo} <= min <= max <= {hi}",
                r[0], r[1]
            ),
        ));
    }
    Ok(())
}

fn check_value(field: &str, v: f64, lo: f64, hi: f64) -> SimResult<()> {
    if !(v.is_finite() && lo <= v && v <= hi) {
        return Err(SimError::config(
            field,
            format!("{v} is outside [{lo}, {hi}]"),
        ));
    }
    Ok(())
}

/// Route and layout weights: each finite and non-negative, and not all zero (a draw needs
/// something to pick).
fn check_weights(field: &str, weights: &[(&str, f64)]) -> SimResult<()> {
    for &(f, w) in weights {
        check_value(f, w, 0.0, f64::MAX)?;
    }
    if weights.iter().map(|&(_, w)| w).sum::<f64>() <= 0.0 {
        return Err(SimError::config(field, "all weights are zero"));
    }
    Ok(())
}

impl SimConfig {
    /// The default traffic at the Argoverse 2 protocol (50 observed + 60 future steps, longer
    /// arms): `SimConfig::default().with_protocol(Protocol::Av2)`.
    pub fn argoverse2() -> Self {
        SimConfig::default().with_protocol(Protocol::Av2)
    }

    /// Shortest arms, metres, of a map for an Argoverse 2 window: 11 s after the warm-up, so
    /// that a car of the presets' speeds (up to ~15 m/s) stays on the map for the whole window
    /// instead of leaving it before its future ends (with 90-140 m arms most 11 s focal
    /// tracks were cut).
    const AV2_ARM_LENGTH: Range = [150.0, 220.0];

    /// This configuration at `protocol`'s window: its observed and future steps, and for
    /// Argoverse 2 arms at least `AV2_ARM_LENGTH` (150-220 m) long. The traffic is left as it is,
    /// so any preset can be simulated at either protocol.
    pub fn with_protocol(mut self, protocol: Protocol) -> Self {
        self.num_observed = protocol.obs_len();
        self.num_future = protocol.fut_len();
        if protocol == Protocol::Av2 {
            let [lo, hi] = self.map.arm_length;
            self.map.arm_length = [
                lo.max(Self::AV2_ARM_LENGTH[0]),
                hi.max(Self::AV2_ARM_LENGTH[1]),
            ];
        }
        self
    }

    /// The protocol of this window's lengths, if any.
    pub fn protocol(&self) -> Option<Protocol> {
        Protocol::of_lengths(self.num_observed, self.num_future)
    }

    /// Names accepted by [`SimConfig::preset`].
    pub const PRESETS: [&'static str; 2] = ["default", "av2"];

    /// A named preset: `default` ([`SimConfig::default`]) or `av2` ([`SimConfig::av2`]).
    pub fn preset(name: &str) -> SimResult<SimConfig> {
        match name {
            "default" => Ok(SimConfig::default()),
            "av2" => Ok(SimConfig::av2()),
            other => Err(SimError::config(
                "preset",
                format!(
                    "unknown preset {other:?} (expected one of {})",
                    SimConfig::PRESETS.join(", ")
                ),
            )),
        }
    }

    /// Traffic fitted to real Argoverse 2 logs (`jalmtp stats` on `av2-real-train`, checked on
    /// `av2-real-dev`; BENCHMARKS.md has the table): the real sets' horizon (20 observed + 30
    /// future steps), slower urban speeds, mostly straight routes, a focal picked uniformly
    /// among the moving vehicles, dense scenes (parked cars, pedestrians, cyclists) seen within
    /// a sensor's range, and labelling noise on the positions.
    pub fn av2() -> Self {
        let d = SimConfig::default();
        SimConfig {
            num_observed: 20,
            num_future: 30,
            map: MapConfig {
                lanes_per_direction: [2, 3],
                segment_length: [60.0, 110.0],
                curved_arm_prob: 0.5,
                max_arm_bend_deg: 40.0,
                ..d.map
            },
            traffic: TrafficConfig {
                arrival_rate: [0.25, 0.8],
                turn_weights: TurnWeights {
                    straight: 0.65,
                    left: 0.175,
                    right: 0.175,
                },
                desired_speed_mean: 9.0,
                desired_speed_range: [5.0, 14.0],
                speed_wander_std: 3.5,
                speed_wander_time: 4.0,
                lane_change_rate: 0.4,
                lateral_noise_std: 0.3,
                lateral_bias: 1.65,
                observation_noise_std: 0.0015,
                min_parked: 40,
                max_parked: 100,
                min_pedestrians: 8,
                max_pedestrians: 35,
                // The real sets have no cyclists.
                cyclists: [0, 0],
                static_objects: [12, 40],
                ..d.traffic
            },
            signals: SignalConfig {
                signalized_prob: 0.9,
                green: [5.0, 12.0],
                ..d.signals
            },
            mining: MiningConfig {
                interesting_bias: 0.85,
                min_focal_travel: 5.0,
                visible_radius: 120.0,
                ..d.mining
            },
            ..d
        }
    }

    /// This configuration with the fields of the JSON object `overrides` replaced (nested
    /// objects merge field by field), e.g. a `--config` file over a preset. Unknown fields and
    /// wrong types are errors naming the field, as when parsing a whole config.
    pub fn with_overrides(&self, overrides: &serde_json::Value) -> SimResult<SimConfig> {
        let mut base =
            serde_json::to_value(self).map_err(|e| SimError::config("config", e.to_string()))?;
        jalmtp_data::overlay::overlay(&mut base, overrides);
        serde_json::from_value(base).map_err(|e| SimError::config("config", e.to_string()))
    }

    /// Total steps of a scenario window.
    pub fn window_len(&self) -> usize {
        self.num_observed + self.num_future
    }

    /// Checks every field, naming the first one out of range.
    pub fn validate(&self) -> SimResult<()> {
        if self.num_observed == 0 || self.num_future == 0 {
            return Err(SimError::config(
                "num_observed/num_future",
                "both must be at least 1",
            ));
        }
        if self.window_len() > 2000 {
            return Err(SimError::config(
                "num_observed/num_future",
                "window longer than 2000 steps",
            ));
        }
        if self.warmup_steps > 100_000 {
            return Err(SimError::config("warmup_steps", "at most 100000"));
        }
        if self.scenarios_per_map == 0 {
            return Err(SimError::config("scenarios_per_map", "must be at least 1"));
        }
        self.map.validate()?;
        self.traffic.validate()?;
        self.driver.validate()?;
        self.signals.validate()?;
        self.mining.validate()
    }
}

impl MapConfig {
    fn validate(&self) -> SimResult<()> {
        let l = &self.layouts;
        check_weights(
            "map.layouts",
            &[
                ("map.layouts.four_way", l.four_way),
                ("map.layouts.t_junction", l.t_junction),
                ("map.layouts.fork", l.fork),
                ("map.layouts.merge", l.merge),
            ],
        )?;
        let [lo, hi] = self.lanes_per_direction;
        if !(1 <= lo && lo <= hi && hi <= 3) {
            return Err(SimError::config(
                "map.lanes_per_direction",
                format!("[{lo}, {hi}] must satisfy 1 <= min <= max <= 3"),
            ));
        }
        check_value("map.lane_width", self.lane_width, 2.5, 5.0)?;
        check_range("map.arm_length", self.arm_length, 30.0, 2000.0)?;
        check_value("map.curved_arm_prob", self.curved_arm_prob, 0.0, 1.0)?;
        check_value("map.max_arm_bend_deg", self.max_arm_bend_deg, 0.0, 60.0)?;
        check_range("map.segment_length", self.segment_length, 10.0, 2000.0)?;
        check_value("map.angle_jitter_deg", self.angle_jitter_deg, 0.0, 15.0)
    }
}

impl TrafficConfig {
    fn validate(&self) -> SimResult<()> {
        let t = self;
        check_range("traffic.arrival_rate", t.arrival_rate, 0.0, 2.0)?;
        check_range("traffic.initial_spacing", t.initial_spacing, 8.0, 10_000.0)?;
        let w = &t.turn_weights;
        check_weights(
            "traffic.turn_weights",
            &[
                ("traffic.turn_weights.straight", w.straight),
                ("traffic.turn_weights.left", w.left),
                ("traffic.turn_weights.right", w.right),
            ],
        )?;
        check_value(
            "traffic.desired_speed_mean",
            t.desired_speed_mean,
            1.0,
            40.0,
        )?;
        check_value("traffic.desired_speed_std", t.desired_speed_std, 0.0, 20.0)?;
        check_range(
            "traffic.desired_speed_range",
            t.desired_speed_range,
            1.0,
            40.0,
        )?;
        check_value("traffic.max_lateral_accel", t.max_lateral_accel, 0.5, 10.0)?;
        check_value("traffic.bus_share", t.bus_share, 0.0, 1.0)?;
        check_value("traffic.lane_change_rate", t.lane_change_rate, 0.0, 10.0)?;
        check_range(
            "traffic.lane_change_duration",
            t.lane_change_duration,
            1.0,
            20.0,
        )?;
        check_value("traffic.lateral_noise_std", t.lateral_noise_std, 0.0, 0.3)?;
        check_value(
            "traffic.lateral_noise_length",
            t.lateral_noise_length,
            1.0,
            1e4,
        )?;
        check_value("traffic.accel_noise_std", t.accel_noise_std, 0.0, 1.0)?;
        t.validate_counts()?;
        check_value("traffic.lateral_bias", t.lateral_bias, 0.0, 2.0)?;
        check_value("traffic.speed_wander_std", t.speed_wander_std, 0.0, 10.0)?;
        check_value(
            "traffic.speed_wander_time",
            t.speed_wander_time,
            0.1,
            1000.0,
        )?;
        check_value(
            "traffic.observation_noise_std",
            t.observation_noise_std,
            0.0,
            0.5,
        )
    }

    /// Parked cars, pedestrians, cyclists and static objects: integer bounds, not ranges of
    /// reals, so they get their own messages.
    fn validate_counts(&self) -> SimResult<()> {
        let t = self;
        if t.max_parked > 100 || t.max_pedestrians > 100 || t.cyclists[1] > 100 {
            return Err(SimError::config(
                "traffic.max_parked/max_pedestrians/cyclists",
                "at most 100",
            ));
        }
        for (f, lo, hi_name, hi) in [
            (
                "traffic.min_parked",
                t.min_parked,
                "max_parked",
                t.max_parked,
            ),
            (
                "traffic.min_pedestrians",
                t.min_pedestrians,
                "max_pedestrians",
                t.max_pedestrians,
            ),
        ] {
            if lo > hi {
                return Err(SimError::config(f, format!("must not exceed {hi_name}")));
            }
        }
        for (f, [lo, hi]) in [
            ("traffic.cyclists", t.cyclists),
            ("traffic.static_objects", t.static_objects),
        ] {
            if lo > hi || hi > 200 {
                return Err(SimError::config(
                    f,
                    format!("[{lo}, {hi}] must satisfy min <= max <= 200"),
                ));
            }
        }
        Ok(())
    }
}

impl DriverConfig {
    fn validate(&self) -> SimResult<()> {
        check_range("driver.time_headway", self.time_headway, 0.3, 5.0)?;
        check_value("driver.min_gap", self.min_gap, 0.5, 10.0)?;
        check_range("driver.max_accel", self.max_accel, 0.3, 5.0)?;
        check_range("driver.comfortable_decel", self.comfortable_decel, 0.5, 5.0)?;
        // Emergency braking must be at least as hard as the hardest comfortable braking.
        let b = self.comfortable_decel[1];
        check_value("driver.max_decel", self.max_decel, b, 15.0)?;
        check_value("driver.delta", self.delta, 1.0, 10.0)
    }
}

impl SignalConfig {
    fn validate(&self) -> SimResult<()> {
        check_value("signals.signalized_prob", self.signalized_prob, 0.0, 1.0)?;
        check_range("signals.green", self.green, 2.0, 300.0)?;
        check_value("signals.yellow", self.yellow, 0.0, 30.0)?;
        check_value("signals.all_red", self.all_red, 0.0, 30.0)
    }
}

impl MiningConfig {
    fn validate(&self) -> SimResult<()> {
        check_value("mining.interesting_bias", self.interesting_bias, 0.0, 20.0)?;
        check_value("mining.scored_radius", self.scored_radius, 0.0, 1e4)?;
        check_value("mining.min_focal_travel", self.min_focal_travel, 0.0, 1e4)?;
        check_value("mining.visible_radius", self.visible_radius, 0.0, 1e5)?;
        if self.max_attempts == 0 {
            return Err(SimError::config(
                "mining.max_attempts",
                "must be at least 1",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip() {
        let c = SimConfig::default();
        c.validate().unwrap();
        SimConfig::argoverse2().validate().unwrap();
        let j = serde_json::to_string(&c).unwrap();
        let back: SimConfig = serde_json::from_str(&j).unwrap();
        assert_eq!(back, c);
        // Partial files fill the rest from defaults.
        let p: SimConfig = serde_json::from_str(r#"{"num_observed": 50}"#).unwrap();
        assert_eq!(p.num_observed, 50);
        assert_eq!(p.num_future, 30);
    }

    #[test]
    fn presets_and_overrides() {
        assert_eq!(SimConfig::preset("default").unwrap(), SimConfig::default());
        let av2 = SimConfig::preset("av2").unwrap();
        av2.validate().unwrap();
        // The real sets' horizon: 20 observed + 30 future steps at 10 Hz.
        assert_eq!((av2.num_observed, av2.num_future), (20, 30));
        assert_ne!(av2, SimConfig::default());
        let e = SimConfig::preset("av3").unwrap_err().to_string();
        assert!(e.contains("av3") && e.contains("av2"), "{e}");
        // A partial file over a preset keeps the preset's other fields.
        let o: serde_json::Value =
            serde_json::from_str(r#"{"num_future": 60, "traffic": {"max_parked": 7}}"#).unwrap();
        let c = av2.with_overrides(&o).unwrap();
        assert_eq!((c.num_future, c.traffic.max_parked), (60, 7));
        assert_eq!(c.traffic.min_pedestrians, av2.traffic.min_pedestrians);
        assert_eq!(c.mining, av2.mining);
        let bad: serde_json::Value = serde_json::from_str(r#"{"traffic": {"nope": 1}}"#).unwrap();
        assert!(
            av2.with_overrides(&bad)
                .unwrap_err()
                .to_string()
                .contains("nope")
        );
        let mut c = SimConfig::default();
        c.traffic.min_parked = 5;
        assert!(c.validate().unwrap_err().to_string().contains("min_parked"));
    }

    #[test]
    fn protocols_set_the_window_and_keep_the_traffic() {
        let a = SimConfig::preset("av2")
            .unwrap()
            .with_protocol(Protocol::Av2);
        a.validate().unwrap();
        assert_eq!(
            (a.num_observed, a.num_future, a.window_len()),
            (50, 60, 110)
        );
        assert_eq!(a.protocol(), Some(Protocol::Av2));
        assert_eq!(a.map.arm_length, [150.0, 220.0]);
        let av2 = SimConfig::av2();
        assert_eq!(
            (a.traffic.clone(), a.driver.clone()),
            (av2.traffic, av2.driver)
        );
        // Longer arms than the floor are kept; av1 changes only the lengths.
        let mut long = SimConfig::default();
        long.map.arm_length = [300.0, 400.0];
        assert_eq!(
            long.clone().with_protocol(Protocol::Av2).map.arm_length,
            [300.0, 400.0]
        );
        let back = SimConfig::argoverse2().with_protocol(Protocol::Av1);
        assert_eq!((back.num_observed, back.num_future), (20, 30));
        assert_eq!(SimConfig::default().protocol(), Some(Protocol::Av1));
    }

    #[test]
    fn bad_values_name_the_field() {
        let mut c = SimConfig::default();
        c.map.lanes_per_direction = [2, 4];
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("map.lanes_per_direction"), "{e}");
        let mut c = SimConfig::default();
        c.traffic.desired_speed_range = [10.0, f64::NAN];
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("desired_speed_range")
        );
        let mut c = SimConfig::default();
        c.traffic.turn_weights = TurnWeights {
            straight: 0.0,
            left: 0.0,
            right: 0.0,
        };
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("turn_weights")
        );
        let c = SimConfig {
            num_future: 0,
            ..SimConfig::default()
        };
        assert!(c.validate().is_err());
        assert!(serde_json::from_str::<SimConfig>(r#"{"no_such_knob": 1}"#).is_err());
    }
}
