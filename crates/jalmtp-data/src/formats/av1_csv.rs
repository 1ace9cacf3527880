//! Argoverse 1 forecasting CSV (`TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME`).
//!
//! One file is one sequence: a row per (track, timestamp). Conventions, each tested:
//! - `TIMESTAMP` is seconds (a float, e.g. `315969629.02`). Timestep `k` is the `k`-th distinct
//!   timestamp in increasing order (AV1 samples at about 10 Hz; the exact spacing is not
//!   checked), and `num_timesteps` is the number of distinct timestamps: 50 for train/val
//!   (20 observed + 30 future), 20 for the test split. Fewer than `num_observed` is an error.
//! - `OBJECT_TYPE` `AGENT` is the focal track (category Focal, type Vehicle), exactly one track
//!   must carry it; `AV` is the ego (Scored, Vehicle); `OTHERS` are context (Unscored) of type
//!   [`ObjectType::Unknown`]: AV1 does not say what they are (mostly vehicles, but also
//!   pedestrians and cyclists), so no class is invented. Consumers that want AV1 social agents
//!   must not filter on the type.
//! - Heading and velocity are `None` (the format has neither).
//! - The scenario id is the file stem; the city must be the same on every row.
//! - Tracks are listed in order of first appearance in the file.
//! - A (track, timestamp) pair twice, a non-finite number, an unknown `OBJECT_TYPE`, a track
//!   whose type changes between rows, a missing column or an empty file are errors naming the
//!   file, the column and the line.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use crate::error::{DataError, Result};
use crate::map::VectorMap;
use crate::scenario::{ObjectState, ObjectType, Scenario, SourceFormat, Track, TrackCategory};

/// Largest gap between consecutive distinct timestamps, seconds (100 steps at 10 Hz).
pub const MAX_TIMESTAMP_GAP_S: f64 = 10.0;

/// The columns every AV1 CSV has, in the official order.
pub const AV1_COLUMNS: [&str; 6] = [
    "TIMESTAMP",
    "TRACK_ID",
    "OBJECT_TYPE",
    "X",
    "Y",
    "CITY_NAME",
];

#[derive(serde::Deserialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
struct Row {
    timestamp: f64,
    track_id: String,
    object_type: String,
    x: f64,
    y: f64,
    city_name: String,
}

/// AV1 role of a track.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Role {
    Agent,
    Av,
    Others,
}

impl Role {
    fn parse(s: &str) -> Option<Self> {
        match s {
            "AGENT" => Some(Role::Agent),
            "AV" => Some(Role::Av),
            "OTHERS" => Some(Role::Others),
            _ => None,
        }
    }

    fn type_and_category(self) -> (ObjectType, TrackCategory) {
        match self {
            Role::Agent => (ObjectType::Vehicle, TrackCategory::Focal),
            Role::Av => (ObjectType::Vehicle, TrackCategory::Scored),
            Role::Others => (ObjectType::Unknown, TrackCategory::Unscored),
        }
    }
}

/// Turns a csv error into a typed one, naming the column where csv knows it; `line` is the
/// record's line in the file where the caller knows it.
fn csv_error(
    path: &Path,
    headers: &csv::StringRecord,
    e: csv::Error,
    line: Option<u64>,
) -> DataError {
    let line = line.or_else(|| e.position().map(|p| p.line()));
    let at = line.map(|l| format!("line {l}: ")).unwrap_or_default();
    match e.kind() {
        csv::ErrorKind::Io(_) => DataError::io(path, std::io::Error::other(e.to_string())),
        csv::ErrorKind::Deserialize { err, .. } => {
            let field = err
                .field()
                .and_then(|i| headers.get(i as usize))
                .unwrap_or("?")
                .to_string();
            DataError::invalid_field(path, field, format!("{at}{}", err.kind()))
        }
        _ => DataError::Malformed {
            path: path.to_path_buf(),
            format: "CSV",
            message: e.to_string(),
        },
    }
}

/// Reads the header row and checks every AV1 column is there.
fn read_headers<R: std::io::Read>(
    path: &Path,
    rdr: &mut csv::Reader<R>,
) -> Result<csv::StringRecord> {
    let headers = rdr
        .headers()
        .map_err(|e| csv_error(path, &csv::StringRecord::new(), e, None))?
        .clone();
    if headers.is_empty() || headers.iter().all(str::is_empty) {
        return Err(DataError::invalid(path.display().to_string(), "empty file"));
    }
    for col in AV1_COLUMNS {
        if !headers.iter().any(|h| h == col) {
            return Err(DataError::MissingField {
                path: path.to_path_buf(),
                field: col.into(),
            });
        }
    }
    Ok(headers)
}

/// Parses one record into a row and its line, checking the numbers are finite and plausible.
fn parse_row(
    path: &Path,
    headers: &csv::StringRecord,
    rec: &csv::StringRecord,
) -> Result<(u64, Row)> {
    let line = rec.position().map_or(0, |p| p.line());
    let row: Row = rec
        .deserialize(Some(headers))
        .map_err(|e| csv_error(path, headers, e, Some(line)))?;
    for (name, v) in [("X", row.x), ("Y", row.y)] {
        if let Err(m) = crate::limits::check_coord(v) {
            return Err(DataError::invalid_field(
                path,
                name,
                format!("line {line}: track {}: {m}", row.track_id),
            ));
        }
    }
    if !row.timestamp.is_finite() {
        return Err(DataError::invalid_field(
            path,
            "TIMESTAMP",
            format!(
                "line {line}: track {}: non-finite value {}",
                row.track_id, row.timestamp
            ),
        ));
    }
    Ok((line, row))
}

/// A track as read: its rows in file order, not yet placed on the timeline.
struct RawTrack {
    id: String,
    role: Role,
    rows: Vec<(f64, [f64; 2])>,
}

/// Rows grouped into tracks in order of first appearance, with the one city they share.
#[derive(Default)]
struct Grouping {
    tracks: Vec<RawTrack>,
    index: HashMap<String, usize>,
    city: Option<String>,
}

impl Grouping {
    /// Files `row` (from `line`) under its track, checking the city and the track's role.
    fn add(&mut self, path: &Path, line: u64, row: Row) -> Result<()> {
        match &self.city {
            None => self.city = Some(row.city_name.clone()),
            Some(c) if *c != row.city_name => {
                return Err(DataError::invalid_field(
                    path,
                    "CITY_NAME",
                    format!(
                        "line {line}: two cities in one sequence: `{c}` and `{}`",
                        row.city_name
                    ),
                ));
            }
            Some(_) => {}
        }
        let role = Role::parse(&row.object_type).ok_or_else(|| {
            DataError::invalid_field(
                path,
                "OBJECT_TYPE",
                format!(
                    "line {line}: track {}: unknown object type `{}` (expected AGENT, AV or OTHERS)",
                    row.track_id, row.object_type
                ),
            )
        })?;
        let i = match self.index.get(&row.track_id) {
            Some(&i) => i,
            None => {
                self.index.insert(row.track_id.clone(), self.tracks.len());
                self.tracks.push(RawTrack {
                    id: row.track_id.clone(),
                    role,
                    rows: Vec::new(),
                });
                self.tracks.len() - 1
            }
        };
        if self.tracks[i].role != role {
            return Err(DataError::invalid_field(
                path,
                "OBJECT_TYPE",
                format!(
                    "line {line}: track {}: object type changes to `{}`",
                    row.track_id, row.object_type
                ),
            ));
        }
        self.tracks[i].rows.push((row.timestamp, [row.x, row.y]));
        Ok(())
    }
}

/// The distinct timestamps in increasing order (timestep `k` is the `k`-th), checked for size,
/// gaps and against `num_observed`.
fn timeline(path: &Path, tracks: &[RawTrack], num_observed: usize) -> Result<Vec<f64>> {
    let mut stamps: Vec<f64> = tracks
        .iter()
        .flat_map(|t| t.rows.iter().map(|r| r.0))
        .collect();
    stamps.sort_by(f64::total_cmp);
    stamps.dedup();
    let num_timesteps = stamps.len();
    // Bounded before the per-timestep states are built.
    crate::limits::check_size(
        "TIMESTAMP (distinct values)",
        num_timesteps,
        crate::limits::MAX_TIMESTEPS,
    )
    .map_err(|m| DataError::invalid_field(path, "TIMESTAMP", m))?;
    // AV1 samples at 10 Hz with the odd dropped frame (the sample has a 1 s gap); a timestamp
    // far from its neighbours is corruption that would otherwise become its own step.
    if let Some(w) = stamps
        .windows(2)
        .find(|w| w[1] - w[0] > MAX_TIMESTAMP_GAP_S)
    {
        return Err(DataError::invalid_field(
            path,
            "TIMESTAMP",
            format!(
                "timestamps {} and {} are {:.1} s apart (more than {MAX_TIMESTAMP_GAP_S} s \
                 between consecutive steps)",
                w[0],
                w[1],
                w[1] - w[0]
            ),
        ));
    }
    if num_timesteps < num_observed {
        return Err(DataError::invalid(
            path.display().to_string(),
            format!(
                "{num_timesteps} distinct timestamps, fewer than the {num_observed} observed steps asked for"
            ),
        ));
    }
    Ok(stamps)
}

/// Index of the one AGENT track.
fn focal_index(ctx: &str, tracks: &[RawTrack]) -> Result<usize> {
    let agents: Vec<usize> = (0..tracks.len())
        .filter(|&i| tracks[i].role == Role::Agent)
        .collect();
    match agents.as_slice() {
        [i] => Ok(*i),
        [] => Err(DataError::invalid(ctx, "no AGENT track (the focal agent)")),
        _ => Err(DataError::invalid(
            ctx,
            format!("{} tracks are AGENT, expected exactly one", agents.len()),
        )),
    }
}

/// Places a track's rows on the timeline `stamps`; two rows at one timestamp are an error.
fn build_track(path: &Path, t: RawTrack, stamps: &[f64], num_observed: usize) -> Result<Track> {
    let (object_type, category) = t.role.type_and_category();
    let mut states: Vec<ObjectState> = t
        .rows
        .iter()
        .map(|&(ts, position)| {
            // Every timestamp is in `stamps` by construction.
            let timestep = stamps.partition_point(|&s| s < ts);
            ObjectState {
                timestep,
                observed: timestep < num_observed,
                position,
                heading: None,
                velocity: None,
            }
        })
        .collect();
    states.sort_by_key(|s| s.timestep);
    if let Some(w) = states.windows(2).find(|w| w[0].timestep == w[1].timestep) {
        return Err(DataError::invalid_field(
            path,
            "TIMESTAMP",
            format!(
                "track {}: two rows at timestamp {}",
                t.id, stamps[w[0].timestep]
            ),
        ));
    }
    Ok(Track {
        id: t.id,
        object_type,
        category,
        states,
    })
}

/// Reads one AV1 sequence; `num_observed` is 20 for the official splits; `map` is the city map.
pub fn read_av1_csv(path: &Path, num_observed: usize, map: Arc<VectorMap>) -> Result<Scenario> {
    let file = std::fs::File::open(path).map_err(|e| DataError::io(path, e))?;
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(file);
    let headers = read_headers(path, &mut rdr)?;
    let mut grouping = Grouping::default();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| csv_error(path, &headers, e, None))?;
        let (line, row) = parse_row(path, &headers, &rec)?;
        grouping.add(path, line, row)?;
    }
    let Grouping { tracks, city, .. } = grouping;
    let ctx = path.display().to_string();
    if tracks.is_empty() {
        return Err(DataError::invalid(&ctx, "no rows after the header"));
    }
    let stamps = timeline(path, &tracks, num_observed)?;
    let num_timesteps = stamps.len();
    let focal_index = focal_index(&ctx, &tracks)?;
    let tracks = tracks
        .into_iter()
        .map(|t| build_track(path, t, &stamps, num_observed))
        .collect::<Result<Vec<_>>>()?;

    let id = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let scenario = Scenario {
        id,
        city: city.unwrap_or_default(),
        tracks,
        focal_index,
        num_observed,
        num_timesteps,
        start_timestamp_ns: stamps[0] * 1e9,
        end_timestamp_ns: stamps[num_timesteps - 1] * 1e9,
        map_id: None,
        slice_id: None,
        source: SourceFormat::Av1,
        map,
    };
    scenario.validate()?;
    Ok(scenario)
}
