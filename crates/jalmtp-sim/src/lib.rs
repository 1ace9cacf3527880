//! Built-in traffic simulator: procedural road networks, IDM traffic, AV2 scenario output.
//!
//! Everything in jalmtp trains and evaluates without a download on data made here. A map is
//! generated from a seed (four-way and T junctions with turn lanes, forks, merges, straight and
//! curved roads with 1-3 lanes per direction) or taken from any AV2 log map; vehicles follow
//! routes chosen at every branch, drive by the Intelligent Driver Model, slow for curves, stop
//! at signals, yield at conflict zones and change lanes; a window is cut after a warm-up and the
//! focal agent is mined as Argoverse did.
//!
//! ```
//! let cfg = jalmtp_sim::SimConfig::default();
//! let scenario = jalmtp_sim::simulate_scenario(&cfg, 7, 0).unwrap();
//! assert_eq!(scenario.num_timesteps, 50);
//! ```
#![warn(missing_docs)]

pub mod config;
mod dataset;
pub mod error;
pub mod mapgen;
mod mining;
mod network;
pub mod rng;
mod traffic;

use std::collections::HashMap;
use std::sync::Arc;

use jalmtp_data::{Scenario, VectorMap};

pub use config::SimConfig;
pub use dataset::{DatasetSummary, write_dataset};
pub use error::{SimError, SimResult};
pub use mapgen::Layout;
pub use mining::{ScenarioTruth, TrackTruth};
pub use traffic::Cause;

use crate::mapgen::Extras;
use crate::network::Network;

/// RNG stream of map generation.
const STREAM_MAP: u64 = 1;
/// RNG stream of signal plans.
const STREAM_SIGNALS: u64 = 2;
/// First RNG stream of traffic (one more per retry).
const STREAM_TRAFFIC: u64 = 100;

/// A map ready for simulation: the lanes plus the simulator's indices, signals, parking spots
/// and sidewalks. Build once, simulate many scenarios on it.
#[derive(Debug, Clone)]
pub struct SimMap {
    map: Arc<VectorMap>,
    pub(crate) net: Network,
    pub(crate) extras: Extras,
    map_index: u64,
}

impl SimMap {
    /// The procedural map number `map_index` of dataset `seed`.
    pub fn procedural(cfg: &SimConfig, seed: u64, map_index: u64) -> SimResult<SimMap> {
        cfg.validate()?;
        let mut rng = rng::rng_for(seed, map_index, STREAM_MAP);
        let name = format!("sim-{seed}-map{map_index}");
        let (raw, mut extras, sig) = mapgen::generate(&cfg.map, &mut rng, &name);
        let map = VectorMap::new(
            raw.name,
            raw.lanes,
            raw.drivable_areas,
            raw.pedestrian_crossings,
            &name,
        )?;
        let mut rng = rng::rng_for(seed, map_index, STREAM_SIGNALS);
        mapgen::add_signals(&mut extras, &sig, &cfg.signals, &mut rng);
        Self::build(cfg, Arc::new(map), extras, map_index)
    }

    /// A user map (e.g. an AV2 log map). No signals, parking or pedestrians: only lanes are
    /// known; junction lanes are protected by yielding alone.
    pub fn from_vector_map(cfg: &SimConfig, map: Arc<VectorMap>) -> SimResult<SimMap> {
        cfg.validate()?;
        let extras = Extras {
            layout: None,
            plans: Vec::new(),
            signal_of: Vec::new(),
            parking: Vec::new(),
            sidewalks: Vec::new(),
        };
        Self::build(cfg, map, extras, 0)
    }

    fn build(
        cfg: &SimConfig,
        map: Arc<VectorMap>,
        extras: Extras,
        map_index: u64,
    ) -> SimResult<SimMap> {
        let signals: HashMap<_, _> = extras
            .signal_of
            .iter()
            .map(|&(id, plan, group)| (id, (plan, group)))
            .collect();
        let net = Network::new(&map, cfg.traffic.max_lateral_accel, &signals)?;
        Ok(SimMap {
            map,
            net,
            extras,
            map_index,
        })
    }

    /// The lanes.
    pub fn vector_map(&self) -> &Arc<VectorMap> {
        &self.map
    }

    /// Procedural layout; `None` for a user map.
    pub fn layout(&self) -> Option<Layout> {
        self.extras.layout
    }

    /// Whether the junction has traffic signals.
    pub fn is_signalized(&self) -> bool {
        !self.extras.plans.is_empty()
    }

    /// Number of lane pairs whose conflict zones vehicles must claim before entering (for
    /// tests and `inspect`).
    pub fn conflict_lanes(&self) -> Vec<jalmtp_data::LaneId> {
        self.net
            .lanes
            .iter()
            .filter(|l| !l.conflicts.is_empty())
            .map(|l| l.id)
            .collect()
    }
}

/// Scenario id of (`seed`, `index`): also the folder name in the AV2 layout.
pub fn scenario_id(seed: u64, index: u64) -> String {
    format!("sim-{seed}-{index:07}")
}

/// Which procedural map scenario `index` uses.
pub fn map_index(cfg: &SimConfig, index: u64) -> u64 {
    index / cfg.scenarios_per_map.max(1) as u64
}

/// Simulates scenario `index` of dataset `seed` on its procedural map.
pub fn simulate_scenario(cfg: &SimConfig, seed: u64, index: u64) -> SimResult<Scenario> {
    simulate_scenario_with_truth(cfg, seed, index).map(|(s, _)| s)
}

/// As [`simulate_scenario`], also returning the simulator's truth (dimensions, lanes, lane
/// changes, deceleration causes) for checks.
pub fn simulate_scenario_with_truth(
    cfg: &SimConfig,
    seed: u64,
    index: u64,
) -> SimResult<(Scenario, ScenarioTruth)> {
    let map = SimMap::procedural(cfg, seed, map_index(cfg, index))?;
    simulate_on(cfg, &map, seed, index)
}

/// Simulates scenario `index` of dataset `seed` on `map` (deterministic in all three).
pub fn simulate_on(
    cfg: &SimConfig,
    map: &SimMap,
    seed: u64,
    index: u64,
) -> SimResult<(Scenario, ScenarioTruth)> {
    cfg.validate()?;
    let (len, obs) = (cfg.window_len(), cfg.num_observed);
    for attempt in 0..cfg.mining.max_attempts as u64 {
        let rng = rng::rng_for(seed, index, STREAM_TRAFFIC + attempt);
        let mut world = traffic::World::new(cfg, map, rng);
        for _ in 0..cfg.warmup_steps {
            world.advance();
        }
        let start_step = world.step;
        let recs = mining::record(&mut world, len, obs);
        let args = mining::MineArgs {
            id: scenario_id(seed, index),
            city: &cfg.city,
            len,
            obs,
            start_step,
            map_id: map.map_index,
            net: &map.net,
            map: map.map.clone(),
            layout: map.extras.layout,
            bias: cfg.mining.interesting_bias,
            scored_radius: cfg.mining.scored_radius,
            min_travel: cfg.mining.min_focal_travel,
            visible_radius: cfg.mining.visible_radius,
            noise_std: cfg.traffic.observation_noise_std,
        };
        if let Some(out) = mining::mine(recs, args, &mut world.rng) {
            return Ok(out);
        }
    }
    Err(SimError::NoFocal {
        seed,
        index,
        message: format!(
            "no vehicle stayed on map `{}` for all {len} steps in {} attempts",
            map.map.name, cfg.mining.max_attempts
        ),
    })
}
