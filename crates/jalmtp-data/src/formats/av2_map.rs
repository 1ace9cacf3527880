//! Argoverse 2 log-map JSON (`log_map_archive_<id>.json`), read and written with serde.
//!
//! Layout (as av2 `ArgoverseStaticMap.from_json` reads it): a top-level object with
//! `lane_segments`, `drivable_areas` and `pedestrian_crossings`, each an object from the id (as
//! a string) to a record that repeats the id. Lane records hold `id`, `is_intersection`,
//! `lane_type` (`VEHICLE`/`BUS`/`BIKE`), `left_lane_boundary` / `right_lane_boundary` (lists of
//! `{x, y, z}`), `left_lane_mark_type` / `right_lane_mark_type`, `successors`,
//! `predecessors`, `left_neighbor_id`, `right_neighbor_id` (integer or null). Other keys (the
//! motion-forecasting files also carry a `centerline`) are ignored, as the official API does;
//! the centerline is always recomputed from the boundaries by
//! [`centerline_from_boundaries`].
//!
//! Decisions, each tested:
//! - `successors`, `predecessors` and neighbour ids that name no lane in this map are kept
//!   verbatim (log maps are cut out of a city map, so real files have many such ids; the
//!   official API keeps them too). Consumers must treat them as dangling ([`VectorMap::lane`]
//!   returns `None`).
//! - A map with zero lanes is valid (an empty `lane_segments` object).
//! - `lane_segments` is required; missing `drivable_areas` or `pedestrian_crossings` read as
//!   empty (the official API tolerates a missing crossing list).
//! - A duplicate id (a repeated JSON key, or two records with the same `id`) is an error, and
//!   so is a record whose `id` differs from its key.
//! - `left_neighbor_id` and `right_neighbor_id` must be present (null for none): a missing
//!   or misspelt key is an error, not "no neighbour".
//! - Mark types must be one of the official `LaneMarkType` spellings; lane types one of the
//!   three [`LaneType`]s.
//! - Drivable areas and crossings are sorted by id, like lanes, so maps compare and write
//!   deterministically.

use std::collections::HashSet;
use std::fmt;
use std::marker::PhantomData;
use std::path::Path;

use serde::de::{Deserialize, Deserializer, MapAccess, Visitor};
use serde::ser::{Serialize, SerializeMap, Serializer};

use crate::error::{DataError, Result};
use crate::map::centerline::centerline_from_boundaries;
use crate::map::{DrivableArea, LaneSegment, LaneType, PedestrianCrossing, Point3, VectorMap};

/// The official AV2 `LaneMarkType` spellings.
pub const LANE_MARK_TYPES: [&str; 15] = [
    "DASH_SOLID_YELLOW",
    "DASH_SOLID_WHITE",
    "DASHED_WHITE",
    "DASHED_YELLOW",
    "DOUBLE_SOLID_YELLOW",
    "DOUBLE_SOLID_WHITE",
    "DOUBLE_DASH_YELLOW",
    "DOUBLE_DASH_WHITE",
    "SOLID_YELLOW",
    "SOLID_WHITE",
    "SOLID_DASH_WHITE",
    "SOLID_DASH_YELLOW",
    "SOLID_BLUE",
    "NONE",
    "UNKNOWN",
];

/// A JSON object read as its entries in file order, so repeated keys are seen (serde's maps
/// would silently keep the last one).
struct Entries<T>(Vec<(String, T)>);

impl<T> Default for Entries<T> {
    fn default() -> Self {
        Entries(Vec::new())
    }
}

impl<T> Entries<T> {
    /// The records converted by `convert`, sorted by `id`, so the map does not depend on the
    /// file's key order.
    fn into_sorted<U>(self, mut convert: impl FnMut(T) -> U, id: impl FnMut(&U) -> u64) -> Vec<U> {
        let mut out: Vec<U> = self.0.into_iter().map(|(_, r)| convert(r)).collect();
        out.sort_by_key(id);
        out
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Entries<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V<T>(PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for V<T> {
            type Value = Entries<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object from id to record")
            }
            fn visit_map<A: MapAccess<'de>>(
                self,
                mut m: A,
            ) -> std::result::Result<Self::Value, A::Error> {
                let mut out = Vec::new();
                while let Some(e) = m.next_entry::<String, T>()? {
                    out.push(e);
                }
                Ok(Entries(out))
            }
        }
        d.deserialize_map(V(PhantomData))
    }
}

#[derive(serde::Deserialize)]
struct RawMap {
    lane_segments: Option<Entries<RawLane>>,
    #[serde(default)]
    drivable_areas: Entries<RawArea>,
    #[serde(default)]
    pedestrian_crossings: Entries<RawCrossing>,
}

#[derive(serde::Deserialize)]
struct RawLane {
    id: u64,
    is_intersection: bool,
    lane_type: LaneType,
    left_lane_boundary: Vec<Point3>,
    right_lane_boundary: Vec<Point3>,
    left_lane_mark_type: String,
    right_lane_mark_type: String,
    successors: Vec<u64>,
    predecessors: Vec<u64>,
    // Required keys whose value may be null: serde would read a missing (or corrupted) key
    // of an `Option` as "no neighbour" without a word.
    #[serde(deserialize_with = "Option::deserialize")]
    left_neighbor_id: Option<u64>,
    #[serde(deserialize_with = "Option::deserialize")]
    right_neighbor_id: Option<u64>,
}

#[derive(serde::Deserialize)]
struct RawArea {
    id: u64,
    area_boundary: Vec<Point3>,
}

#[derive(serde::Deserialize)]
struct RawCrossing {
    id: u64,
    edge1: Vec<Point3>,
    edge2: Vec<Point3>,
}

/// Checks keys against record ids and for repeats; `what` is the top-level key.
fn check_ids<T>(
    path: &Path,
    what: &str,
    entries: &Entries<T>,
    id: impl Fn(&T) -> u64,
) -> Result<()> {
    let mut seen = HashSet::with_capacity(entries.0.len());
    for (key, rec) in &entries.0 {
        let rid = id(rec);
        if key.parse::<u64>().ok() != Some(rid) {
            return Err(DataError::invalid_field(
                path,
                format!("{what}.{key}.id"),
                format!("record id {rid} differs from its key `{key}`"),
            ));
        }
        if !seen.insert(rid) {
            return Err(DataError::invalid_field(
                path,
                format!("{what}.{key}"),
                format!("id {rid} appears twice"),
            ));
        }
    }
    Ok(())
}

fn check_mark(path: &Path, lane: u64, side: &str, mark: &str) -> Result<()> {
    if LANE_MARK_TYPES.contains(&mark) {
        Ok(())
    } else {
        Err(DataError::invalid_field(
            path,
            format!("lane_segments.{lane}.{side}_lane_mark_type"),
            format!("unknown lane mark type `{mark}`"),
        ))
    }
}

/// Reads an AV2 log-map archive; centerlines are computed from the boundaries as the official
/// API does. The map's name is the log id from the file name (`log_map_archive_<id>.json`).
pub fn read_log_map(path: &Path) -> Result<VectorMap> {
    let bytes = std::fs::read(path).map_err(|e| DataError::io(path, e))?;
    let raw: RawMap = serde_json::from_slice(&bytes).map_err(|e| DataError::Malformed {
        path: path.to_path_buf(),
        format: "JSON",
        message: e.to_string(),
    })?;
    let lanes_raw = raw.lane_segments.ok_or_else(|| DataError::MissingField {
        path: path.to_path_buf(),
        field: "lane_segments".into(),
    })?;
    check_ids(path, "lane_segments", &lanes_raw, |l| l.id)?;
    check_ids(path, "drivable_areas", &raw.drivable_areas, |a| a.id)?;
    check_ids(
        path,
        "pedestrian_crossings",
        &raw.pedestrian_crossings,
        |c| c.id,
    )?;

    let mut lanes = Vec::with_capacity(lanes_raw.0.len());
    for (_, l) in lanes_raw.0 {
        check_mark(path, l.id, "left", &l.left_lane_mark_type)?;
        check_mark(path, l.id, "right", &l.right_lane_mark_type)?;
        for (side, b) in [
            ("left", &l.left_lane_boundary),
            ("right", &l.right_lane_boundary),
        ] {
            if b.is_empty() {
                return Err(DataError::invalid_field(
                    path,
                    format!("lane_segments.{}.{side}_lane_boundary", l.id),
                    "boundary has no points",
                ));
            }
        }
        let centerline = centerline_from_boundaries(&l.left_lane_boundary, &l.right_lane_boundary);
        if centerline.len() < 2 {
            return Err(DataError::invalid_field(
                path,
                format!("lane_segments.{}", l.id),
                "both boundaries have a single point, so the lane has no centerline",
            ));
        }
        lanes.push(LaneSegment {
            id: l.id,
            is_intersection: l.is_intersection,
            lane_type: l.lane_type,
            centerline,
            left_boundary: l.left_lane_boundary,
            right_boundary: l.right_lane_boundary,
            left_mark_type: l.left_lane_mark_type,
            right_mark_type: l.right_lane_mark_type,
            successors: l.successors,
            predecessors: l.predecessors,
            left_neighbor: l.left_neighbor_id,
            right_neighbor: l.right_neighbor_id,
            turn_direction: None,
            has_traffic_control: None,
        });
    }
    let areas = raw.drivable_areas.into_sorted(
        |a| DrivableArea {
            id: a.id,
            boundary: a.area_boundary,
        },
        |a| a.id,
    );
    let crossings = raw.pedestrian_crossings.into_sorted(
        |c| PedestrianCrossing {
            id: c.id,
            edge1: c.edge1,
            edge2: c.edge2,
        },
        |c| c.id,
    );
    // serde_json never yields a non-finite f64 (no NaN literal; `1e999` is a parse error), so
    // the coordinates are finite here; VectorMap::new re-checks the lanes anyway.
    let ctx = path.display().to_string();
    VectorMap::new(map_name(path), lanes, areas, crossings, &ctx)
}

fn finite(p: &Point3) -> bool {
    p.x.is_finite() && p.y.is_finite() && p.z.is_finite()
}

/// Log id from `log_map_archive_<id>.json`, else the file stem.
fn map_name(path: &Path) -> String {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    match stem.strip_prefix("log_map_archive_") {
        Some(id) => id.to_string(),
        None => stem,
    }
}

/// Serialises `(id, record)` pairs as a JSON object keyed by the id as a string, in the given
/// (sorted) order.
struct ById<'a, T>(&'a [(u64, T)]);

impl<T: Serialize> Serialize for ById<'_, T> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (id, rec) in self.0 {
            m.serialize_entry(&id.to_string(), rec)?;
        }
        m.end()
    }
}

// Field order is alphabetical, as in the official files.
#[derive(serde::Serialize)]
struct OutMap<'a> {
    drivable_areas: ById<'a, OutArea<'a>>,
    lane_segments: ById<'a, OutLane<'a>>,
    pedestrian_crossings: ById<'a, OutCrossing<'a>>,
}

#[derive(serde::Serialize)]
struct OutArea<'a> {
    area_boundary: &'a [Point3],
    id: u64,
}

#[derive(serde::Serialize)]
struct OutCrossing<'a> {
    edge1: &'a [Point3],
    edge2: &'a [Point3],
    id: u64,
}

#[derive(serde::Serialize)]
struct OutLane<'a> {
    id: u64,
    is_intersection: bool,
    lane_type: LaneType,
    left_lane_boundary: &'a [Point3],
    left_lane_mark_type: &'a str,
    left_neighbor_id: Option<u64>,
    predecessors: &'a [u64],
    right_lane_boundary: &'a [Point3],
    right_lane_mark_type: &'a str,
    right_neighbor_id: Option<u64>,
    successors: &'a [u64],
}

/// Sorts by id and rejects repeats; `what` names the collection in errors.
fn sorted_unique<T>(path: &Path, what: &str, mut v: Vec<(u64, T)>) -> Result<Vec<(u64, T)>> {
    v.sort_by_key(|e| e.0);
    if let Some(w) = v.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(DataError::invalid_field(
            path,
            what,
            format!("id {} appears twice", w[0].0),
        ));
    }
    Ok(v)
}

/// Writes `map` as an AV2 log-map archive that our reader and the official API read back:
/// ids sorted numerically, keys in alphabetical order, numbers in shortest round-trip form.
///
/// The centerline is not written (the format has none; readers recompute it from the
/// boundaries). Errors, before anything is written, on a lane without both boundaries (an AV1
/// lane cannot be expressed in this format), on an unknown mark type, on a non-finite
/// coordinate (JSON has no NaN; serde_json would write `null`) and on duplicate ids.
pub fn write_log_map(map: &VectorMap, path: &Path) -> Result<()> {
    let ctx = path.display().to_string();
    for l in &map.lanes {
        if l.left_boundary.is_empty() || l.right_boundary.is_empty() {
            return Err(DataError::invalid(
                &ctx,
                format!(
                    "lane {}: AV2 maps need left and right boundaries, this lane has {} and {} points",
                    l.id,
                    l.left_boundary.len(),
                    l.right_boundary.len()
                ),
            ));
        }
        check_mark(path, l.id, "left", &l.left_mark_type)?;
        check_mark(path, l.id, "right", &l.right_mark_type)?;
        if !l.left_boundary.iter().chain(&l.right_boundary).all(finite) {
            return Err(DataError::invalid(
                &ctx,
                format!("lane {}: non-finite coordinate", l.id),
            ));
        }
    }
    for a in &map.drivable_areas {
        if !a.boundary.iter().all(finite) {
            return Err(DataError::invalid(
                &ctx,
                format!("drivable area {}: non-finite coordinate", a.id),
            ));
        }
    }
    for c in &map.pedestrian_crossings {
        if !c.edge1.iter().chain(&c.edge2).all(finite) {
            return Err(DataError::invalid(
                &ctx,
                format!("pedestrian crossing {}: non-finite coordinate", c.id),
            ));
        }
    }
    let lanes = sorted_unique(
        path,
        "lane_segments",
        map.lanes
            .iter()
            .map(|l| {
                (
                    l.id,
                    OutLane {
                        id: l.id,
                        is_intersection: l.is_intersection,
                        lane_type: l.lane_type,
                        left_lane_boundary: &l.left_boundary,
                        left_lane_mark_type: &l.left_mark_type,
                        left_neighbor_id: l.left_neighbor,
                        predecessors: &l.predecessors,
                        right_lane_boundary: &l.right_boundary,
                        right_lane_mark_type: &l.right_mark_type,
                        right_neighbor_id: l.right_neighbor,
                        successors: &l.successors,
                    },
                )
            })
            .collect(),
    )?;
    let areas = sorted_unique(
        path,
        "drivable_areas",
        map.drivable_areas
            .iter()
            .map(|a| {
                (
                    a.id,
                    OutArea {
                        area_boundary: &a.boundary,
                        id: a.id,
                    },
                )
            })
            .collect(),
    )?;
    let crossings = sorted_unique(
        path,
        "pedestrian_crossings",
        map.pedestrian_crossings
            .iter()
            .map(|c| {
                (
                    c.id,
                    OutCrossing {
                        edge1: &c.edge1,
                        edge2: &c.edge2,
                        id: c.id,
                    },
                )
            })
            .collect(),
    )?;
    let out = OutMap {
        drivable_areas: ById(&areas),
        lane_segments: ById(&lanes),
        pedestrian_crossings: ById(&crossings),
    };
    let file = crate::atomic::AtomicFile::create(path).map_err(|e| DataError::io(path, e))?;
    let mut w = std::io::BufWriter::new(file);
    serde_json::to_writer(&mut w, &out)
        .map_err(|e| DataError::io(path, std::io::Error::other(e.to_string())))?;
    w.into_inner()
        .map_err(|e| DataError::io(path, e.into_error()))?
        .commit()
        .map_err(|e| DataError::io(path, e))
}
