//! The in-memory scenario model shared by every reader, the simulator and the features.
//!
//! Readers turn files into these types once; nothing downstream re-parses strings. Positions
//! are in the map (city) frame, metres; headings in radians, counter-clockwise from +x;
//! velocities in m/s. Timesteps are 10 Hz indices starting at 0.

use std::sync::Arc;

use crate::error::{DataError, Result};
use crate::limits;
use crate::map::VectorMap;

/// Kind of road user, with the spellings of the Argoverse 2 `object_type` column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectType {
    /// Passenger car, van, truck.
    Vehicle,
    /// Person on foot.
    Pedestrian,
    /// Rider on a motorcycle.
    Motorcyclist,
    /// Rider on a bicycle.
    Cyclist,
    /// Bus.
    Bus,
    /// Static object (AV2 `static`).
    Static,
    /// Background object (AV2 `background`).
    Background,
    /// Construction object (AV2 `construction`).
    Construction,
    /// Bicycle without rider (AV2 `riderless_bicycle`).
    RiderlessBicycle,
    /// Unknown type (AV2 `unknown`; AV1 `OTHERS`).
    Unknown,
}

impl ObjectType {
    /// All variants, in the order AV2 documents them.
    pub const ALL: [ObjectType; 10] = [
        ObjectType::Vehicle,
        ObjectType::Pedestrian,
        ObjectType::Motorcyclist,
        ObjectType::Cyclist,
        ObjectType::Bus,
        ObjectType::Static,
        ObjectType::Background,
        ObjectType::Construction,
        ObjectType::RiderlessBicycle,
        ObjectType::Unknown,
    ];

    /// The AV2 spelling (`vehicle`, `riderless_bicycle`, ...).
    pub fn as_av2_str(self) -> &'static str {
        match self {
            ObjectType::Vehicle => "vehicle",
            ObjectType::Pedestrian => "pedestrian",
            ObjectType::Motorcyclist => "motorcyclist",
            ObjectType::Cyclist => "cyclist",
            ObjectType::Bus => "bus",
            ObjectType::Static => "static",
            ObjectType::Background => "background",
            ObjectType::Construction => "construction",
            ObjectType::RiderlessBicycle => "riderless_bicycle",
            ObjectType::Unknown => "unknown",
        }
    }

    /// Parses the AV2 spelling; `None` for anything else.
    pub fn from_av2_str(s: &str) -> Option<Self> {
        ObjectType::ALL.into_iter().find(|t| t.as_av2_str() == s)
    }

    /// Whether this type moves like a vehicle on lanes (used to pick social agents and focal
    /// candidates).
    pub fn is_vehicle_like(self) -> bool {
        matches!(
            self,
            ObjectType::Vehicle | ObjectType::Bus | ObjectType::Motorcyclist
        )
    }
}

/// Scoring category of a track, with the numbers AV2's `object_category` column uses.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
pub enum TrackCategory {
    /// 0: short or low-quality track, never scored.
    Fragment = 0,
    /// 1: complete enough to be context but not scored.
    Unscored = 1,
    /// 2: scored in multi-agent evaluation.
    Scored = 2,
    /// 3: the focal agent, scored in single-agent evaluation.
    Focal = 3,
}

impl TrackCategory {
    /// Parses the AV2 integer; `None` outside 0..=3.
    pub fn from_code(code: i64) -> Option<Self> {
        match code {
            0 => Some(TrackCategory::Fragment),
            1 => Some(TrackCategory::Unscored),
            2 => Some(TrackCategory::Scored),
            3 => Some(TrackCategory::Focal),
            _ => None,
        }
    }

    /// The AV2 integer.
    pub fn code(self) -> i64 {
        self as i64
    }
}

/// One object's state at one timestep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectState {
    /// 10 Hz timestep index within the scenario, from 0.
    pub timestep: usize,
    /// Whether this timestep belongs to the observed history (AV2 `observed`).
    pub observed: bool,
    /// Position in the map frame, metres.
    pub position: [f64; 2],
    /// Heading, radians; `None` where the format has none (AV1).
    pub heading: Option<f64>,
    /// Velocity, m/s; `None` where the format has none (AV1).
    pub velocity: Option<[f64; 2]>,
}

/// One object's trajectory: its states sorted by strictly increasing timestep. Gaps are allowed
/// (objects appear and vanish); duplicates are rejected by the readers.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Track id as the file spells it.
    pub id: String,
    /// Object type.
    pub object_type: ObjectType,
    /// Scoring category.
    pub category: TrackCategory,
    /// States, sorted by timestep, unique timesteps.
    pub states: Vec<ObjectState>,
}

impl Track {
    /// State at `timestep`, if the object was seen then.
    pub fn state_at(&self, timestep: usize) -> Option<&ObjectState> {
        self.states
            .binary_search_by_key(&timestep, |s| s.timestep)
            .ok()
            .map(|i| &self.states[i])
    }

    /// Checks ordering, uniqueness, finiteness and plausibility (every value within
    /// [`crate::limits::MAX_COORD`]); `context` names the file or scenario.
    pub fn validate(&self, context: &str) -> Result<()> {
        for w in self.states.windows(2) {
            if w[1].timestep <= w[0].timestep {
                return Err(DataError::invalid(
                    context,
                    format!(
                        "track {}: timestep {} is duplicated or out of order",
                        self.id, w[1].timestep
                    ),
                ));
            }
        }
        for s in &self.states {
            let finite = s.position.iter().all(|v| v.is_finite())
                && s.heading.is_none_or(f64::is_finite)
                && s.velocity.is_none_or(|v| v.iter().all(|c| c.is_finite()));
            if !finite {
                return Err(DataError::invalid(
                    context,
                    format!(
                        "track {}: non-finite position, heading or velocity at timestep {}",
                        self.id, s.timestep
                    ),
                ));
            }
            let plausible = s.position.iter().all(|&v| limits::plausible_coord(v))
                && s.heading.is_none_or(limits::plausible_coord)
                && s.velocity
                    .is_none_or(|v| v.iter().all(|&c| limits::plausible_coord(c)));
            if !plausible {
                return Err(DataError::invalid(
                    context,
                    format!(
                        "track {}: position, heading or velocity at timestep {} is beyond the \
                         plausible bound of {:e}",
                        self.id,
                        s.timestep,
                        limits::MAX_COORD
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Which dataset format a scenario came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum SourceFormat {
    /// Argoverse 1 forecasting CSV.
    Av1,
    /// Argoverse 2 scenario parquet.
    Av2,
    /// Made in memory (simulator, tests).
    Memory,
}

/// One motion-forecasting scenario: every track, which one is focal, how many steps are
/// observed, and the map the tracks drive on.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Scenario id (AV2 `scenario_id`; AV1: the CSV's file stem).
    pub id: String,
    /// City name (AV2 `city`, AV1 `CITY_NAME`).
    pub city: String,
    /// All tracks, focal included.
    pub tracks: Vec<Track>,
    /// Index into `tracks` of the focal (target) agent.
    pub focal_index: usize,
    /// Number of observed timesteps (from the `observed` column; AV1: 20).
    pub num_observed: usize,
    /// Total number of timesteps (observed + future).
    pub num_timesteps: usize,
    /// Timestamp of timestep 0, nanoseconds (AV2 `start_timestamp`; AV1: first TIMESTAMP).
    pub start_timestamp_ns: f64,
    /// Timestamp of the last timestep, nanoseconds.
    pub end_timestamp_ns: f64,
    /// AV2 `map_id`, where given.
    pub map_id: Option<u64>,
    /// AV2 `slice_id`, where given.
    pub slice_id: Option<String>,
    /// Format the scenario was read from.
    pub source: SourceFormat,
    /// The lanes the agents drive on (shared: AV1 city maps serve many scenarios).
    pub map: Arc<VectorMap>,
}

impl Scenario {
    /// A scenario made in memory ([`SourceFormat::Memory`]: the simulator's, the tests'):
    /// `tracks` on `map`, the focal one at `focal_index`, the first `num_observed` of
    /// `num_timesteps` steps observed; both timestamps 0 and no AV2 map or slice id (set the
    /// fields after where they are known).
    pub fn in_memory(
        id: impl Into<String>,
        city: impl Into<String>,
        tracks: Vec<Track>,
        focal_index: usize,
        (num_observed, num_timesteps): (usize, usize),
        map: Arc<VectorMap>,
    ) -> Scenario {
        Scenario {
            id: id.into(),
            city: city.into(),
            tracks,
            focal_index,
            num_observed,
            num_timesteps,
            start_timestamp_ns: 0.0,
            end_timestamp_ns: 0.0,
            map_id: None,
            slice_id: None,
            source: SourceFormat::Memory,
            map,
        }
    }

    /// The focal track.
    pub fn focal(&self) -> &Track {
        &self.tracks[self.focal_index]
    }

    /// Number of future (to be predicted) timesteps.
    pub fn num_future(&self) -> usize {
        self.num_timesteps - self.num_observed
    }

    /// Checks the invariants every consumer relies on: a valid focal index, observed <= total,
    /// tracks sorted, unique and finite.
    pub fn validate(&self) -> Result<()> {
        if self.focal_index >= self.tracks.len() {
            return Err(DataError::invalid(
                &self.id,
                "focal track index out of range",
            ));
        }
        if self.num_timesteps > limits::MAX_TIMESTEPS {
            return Err(DataError::invalid(
                &self.id,
                format!(
                    "num_timesteps = {} exceeds the limit of {}",
                    self.num_timesteps,
                    limits::MAX_TIMESTEPS
                ),
            ));
        }
        if self.num_observed == 0 || self.num_observed > self.num_timesteps {
            return Err(DataError::invalid(
                &self.id,
                format!(
                    "{} observed steps out of {} total",
                    self.num_observed, self.num_timesteps
                ),
            ));
        }
        for t in &self.tracks {
            t.validate(&self.id)?;
            if let Some(last) = t.states.last()
                && last.timestep >= self.num_timesteps
            {
                return Err(DataError::invalid(
                    &self.id,
                    format!(
                        "track {}: timestep {} beyond num_timestamps {}",
                        t.id, last.timestep, self.num_timesteps
                    ),
                ));
            }
        }
        Ok(())
    }
}
