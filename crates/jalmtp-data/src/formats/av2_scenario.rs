//! Argoverse 2 scenario parquet (`scenario_<id>.parquet`), read and written with arrow/parquet.
//!
//! One row per (track, timestep) with the official columns `observed, track_id, object_type,
//! object_category, timestep, position_x, position_y, heading, velocity_x, velocity_y,
//! scenario_id, start_timestamp, end_timestamp, num_timestamps, focal_track_id, city` and the
//! optional `map_id, slice_id`. Real files differ in physical types (`string` or
//! `large_string`, `int64` or `uint8` timesteps, `uint64` or `int64` map ids), so the reader
//! casts every column to one canonical type and accepts any width of the right kind, but never
//! a different kind (a string `position_x` is an error, not a parse).

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use arrow_array::Array;
use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, Int64Type, UInt64Type};
use arrow_array::{
    ArrayRef, BooleanArray, Float64Array, Int64Array, RecordBatch, StringArray, UInt64Array,
};
use arrow_cast::cast::{CastOptions, cast_with_options};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ProjectionMask;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::arrow_writer::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;

use crate::atomic::AtomicFile;
use crate::error::{DataError, Result};
use crate::limits;
use crate::map::VectorMap;
use crate::scenario::{ObjectState, ObjectType, Scenario, SourceFormat, Track, TrackCategory};

/// Logical kind of a column; decides which physical types are accepted and what it is cast to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// `bool` only.
    Bool,
    /// Any integer width, cast to `int64`.
    Int,
    /// Any integer width, cast to `uint64` (negative values are an error).
    UInt,
    /// Any float or integer, cast to `float64`.
    Float,
    /// `string`, `large_string`, `string_view` or a dictionary of them, cast to `string`.
    Str,
}

impl Kind {
    fn canonical(self) -> DataType {
        match self {
            Kind::Bool => DataType::Boolean,
            Kind::Int => DataType::Int64,
            Kind::UInt => DataType::UInt64,
            Kind::Float => DataType::Float64,
            Kind::Str => DataType::Utf8,
        }
    }

    fn accepts(self, t: &DataType) -> bool {
        match self {
            Kind::Bool => matches!(t, DataType::Boolean),
            Kind::Int | Kind::UInt => t.is_integer(),
            Kind::Float => t.is_integer() || t.is_floating(),
            Kind::Str => match t {
                DataType::Utf8 | DataType::LargeUtf8 | DataType::Utf8View => true,
                DataType::Dictionary(_, v) => {
                    matches!(
                        **v,
                        DataType::Utf8 | DataType::LargeUtf8 | DataType::Utf8View
                    )
                }
                _ => false,
            },
        }
    }

    fn describe(self) -> &'static str {
        match self {
            Kind::Bool => "a boolean",
            Kind::Int | Kind::UInt => "an integer",
            Kind::Float => "a number",
            Kind::Str => "a string",
        }
    }
}

/// The official columns, in the official order, with their kind and whether they are required.
/// The writer uses the same order; the reader projects exactly these.
const COLUMNS: [(&str, Kind, bool); 18] = [
    ("observed", Kind::Bool, true),
    ("track_id", Kind::Str, true),
    ("object_type", Kind::Str, true),
    ("object_category", Kind::Int, true),
    ("timestep", Kind::Int, true),
    ("position_x", Kind::Float, true),
    ("position_y", Kind::Float, true),
    ("heading", Kind::Float, true),
    ("velocity_x", Kind::Float, true),
    ("velocity_y", Kind::Float, true),
    ("scenario_id", Kind::Str, true),
    ("start_timestamp", Kind::Float, true),
    ("end_timestamp", Kind::Float, true),
    ("num_timestamps", Kind::Int, true),
    ("focal_track_id", Kind::Str, true),
    ("city", Kind::Str, true),
    ("map_id", Kind::UInt, false),
    ("slice_id", Kind::Str, false),
];

// Indices into COLUMNS, named so the row loop reads like the schema.
const OBSERVED: usize = 0;
const TRACK_ID: usize = 1;
const OBJECT_TYPE: usize = 2;
const OBJECT_CATEGORY: usize = 3;
const TIMESTEP: usize = 4;
const POSITION_X: usize = 5;
const POSITION_Y: usize = 6;
const HEADING: usize = 7;
const VELOCITY_X: usize = 8;
const VELOCITY_Y: usize = 9;
const SCENARIO_ID: usize = 10;
const START_TIMESTAMP: usize = 11;
const END_TIMESTAMP: usize = 12;
const NUM_TIMESTAMPS: usize = 13;
const FOCAL_TRACK_ID: usize = 14;
const CITY: usize = 15;
const MAP_ID: usize = 16;
const SLICE_ID: usize = 17;

fn name(col: usize) -> &'static str {
    COLUMNS[col].0
}

/// Scenario-level values, taken from the first row and checked constant on every other row.
#[derive(Debug, Clone, PartialEq)]
struct Header {
    scenario_id: String,
    start_timestamp: f64,
    end_timestamp: f64,
    num_timestamps: usize,
    focal_track_id: String,
    city: String,
    map_id: Option<u64>,
    slice_id: Option<String>,
}

/// Per-timestep `observed` flag seen so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Seen {
    Nothing,
    Observed,
    Future,
}

/// The columns of one record batch, cast to their canonical types.
struct Columns {
    observed: BooleanArray,
    track_id: StringArray,
    object_type: StringArray,
    object_category: Int64Array,
    timestep: Int64Array,
    floats: [Float64Array; 5],
    scenario_id: StringArray,
    start_timestamp: Float64Array,
    end_timestamp: Float64Array,
    num_timestamps: Int64Array,
    focal_track_id: StringArray,
    city: StringArray,
    map_id: Option<UInt64Array>,
    slice_id: Option<StringArray>,
}

/// Most rows (track states) a scenario file may hold: [`limits::MAX_TRACKS`] tracks of the
/// AV2 110 steps would be 11 M; real files have a few thousand.
const MAX_ROWS: usize = 2_000_000;

/// Column indices of the five per-row floats, in `Columns::floats` order.
const FLOAT_COLS: [usize; 5] = [POSITION_X, POSITION_Y, HEADING, VELOCITY_X, VELOCITY_Y];

/// Reads one AV2 scenario parquet; `map` is the scenario's log map.
///
/// `num_timesteps` comes from `num_timestamps` (never assumed to be 110); `num_observed` is the
/// number of leading timesteps whose rows are marked `observed` (the observed timesteps must
/// form a prefix and agree across rows). Tracks keep the order of their first row; states are
/// sorted by timestep. Every inconsistency is an error naming the file and the column.
pub fn read_scenario(path: &Path, map: Arc<VectorMap>) -> Result<Scenario> {
    // The parquet decoder can panic on corrupt pages (seen in the fuzz campaign: a shift
    // overflow in its bit unpacking); a corrupt file is an error like any other.
    crate::atomic::catch_decoder_panic(path, "parquet", || read_scenario_inner(path, map))
}

fn read_scenario_inner(path: &Path, map: Arc<VectorMap>) -> Result<Scenario> {
    let malformed = |message: String| DataError::Malformed {
        path: path.to_path_buf(),
        format: "parquet",
        message,
    };
    // The whole file in one read (a scenario is ~150 KB): reading through `File` costs a
    // seek and a small read per column chunk and page header.
    let bytes = bytes::Bytes::from(std::fs::read(path).map_err(|e| DataError::io(path, e))?);
    let builder =
        ParquetRecordBatchReaderBuilder::try_new(bytes).map_err(|e| malformed(e.to_string()))?;

    // Find the columns by name; anything else in the file is not read at all.
    let schema = builder.schema().clone();
    let mut present: [Option<usize>; COLUMNS.len()] = [None; COLUMNS.len()];
    for (col, (field_name, kind, required)) in COLUMNS.iter().enumerate() {
        match schema.index_of(field_name) {
            Ok(i) => {
                let t = schema.field(i).data_type();
                if !kind.accepts(t) {
                    return Err(DataError::invalid_field(
                        path,
                        *field_name,
                        format!("expected {}, found {t}", kind.describe()),
                    ));
                }
                present[col] = Some(i);
            }
            Err(_) if *required => {
                return Err(DataError::MissingField {
                    path: path.to_path_buf(),
                    field: (*field_name).to_string(),
                });
            }
            Err(_) => {}
        }
    }
    let total_rows = usize::try_from(builder.metadata().file_metadata().num_rows()).unwrap_or(0);
    // A few kilobytes of run-length encoded pages can claim billions of rows: bound them
    // before the decoder allocates.
    limits::check_size("num_rows", total_rows, MAX_ROWS)
        .map_err(|m| malformed(format!("file metadata: {m}")))?;
    let mask = ProjectionMask::roots(builder.parquet_schema(), present.iter().flatten().copied());
    let reader = builder
        .with_projection(mask)
        // One batch per file in practice (a scenario is a few thousand rows).
        .with_batch_size(total_rows.clamp(1, 1 << 16))
        .build()
        .map_err(|e| malformed(e.to_string()))?;

    let mut state = ReadState::default();
    for batch in reader {
        let batch = batch.map_err(|e| malformed(e.to_string()))?;
        let cols = cast_batch(path, &batch)?;
        state.add_batch(path, &cols)?;
    }
    state.finish(path, map)
}

/// Casts the projected columns of `batch` to their canonical types, rejecting nulls in
/// required columns.
fn cast_batch(path: &Path, batch: &RecordBatch) -> Result<Columns> {
    let options = CastOptions {
        safe: false,
        ..Default::default()
    };
    let get = |col: usize| -> Result<Option<ArrayRef>> {
        let (field_name, kind, required) = COLUMNS[col];
        let Some(array) = batch.column_by_name(field_name) else {
            return Ok(None);
        };
        let cast = cast_with_options(array, &kind.canonical(), &options)
            .map_err(|e| DataError::invalid_field(path, field_name, e.to_string()))?;
        if required && cast.null_count() > 0 {
            return Err(DataError::invalid_field(
                path,
                field_name,
                format!("{} null value(s)", cast.null_count()),
            ));
        }
        Ok(Some(cast))
    };
    // Required columns are present: read_scenario checked the schema before projecting.
    let req = |col: usize| -> Result<ArrayRef> {
        get(col)?.ok_or_else(|| DataError::MissingField {
            path: path.to_path_buf(),
            field: name(col).to_string(),
        })
    };
    let s = |col: usize| -> Result<StringArray> { Ok(req(col)?.as_string::<i32>().clone()) };
    let i =
        |col: usize| -> Result<Int64Array> { Ok(req(col)?.as_primitive::<Int64Type>().clone()) };
    let f = |col: usize| -> Result<Float64Array> {
        Ok(req(col)?.as_primitive::<Float64Type>().clone())
    };
    Ok(Columns {
        observed: req(OBSERVED)?.as_boolean().clone(),
        track_id: s(TRACK_ID)?,
        object_type: s(OBJECT_TYPE)?,
        object_category: i(OBJECT_CATEGORY)?,
        timestep: i(TIMESTEP)?,
        floats: [
            f(POSITION_X)?,
            f(POSITION_Y)?,
            f(HEADING)?,
            f(VELOCITY_X)?,
            f(VELOCITY_Y)?,
        ],
        scenario_id: s(SCENARIO_ID)?,
        start_timestamp: f(START_TIMESTAMP)?,
        end_timestamp: f(END_TIMESTAMP)?,
        num_timestamps: i(NUM_TIMESTAMPS)?,
        focal_track_id: s(FOCAL_TRACK_ID)?,
        city: s(CITY)?,
        map_id: get(MAP_ID)?.map(|a| a.as_primitive::<UInt64Type>().clone()),
        slice_id: get(SLICE_ID)?.map(|a| a.as_string::<i32>().clone()),
    })
}

/// Row-by-row accumulation over the batches of one file.
#[derive(Default)]
struct ReadState {
    header: Option<Header>,
    tracks: Vec<Track>,
    index: HashMap<String, usize>,
    /// Per-timestep `observed` flag, `num_timestamps` long once the header is known.
    seen: Vec<Seen>,
}

impl ReadState {
    fn add_batch(&mut self, path: &Path, c: &Columns) -> Result<()> {
        let rows = c.observed.len();
        if rows == 0 {
            return Ok(());
        }
        let header = header_at(path, c, 0)?;
        match &self.header {
            None => {
                self.seen = vec![Seen::Nothing; header.num_timestamps];
                self.header = Some(header);
            }
            Some(h) => check_same(path, h, &header)?,
        }
        // The header is known from here on (set just above when it was not).
        let Some(header) = self.header.clone() else {
            return Ok(());
        };
        check_constant(path, c)?;

        let floats = c.floats.each_ref().map(|a| a.values());
        let timesteps = c.timestep.values();
        let categories = c.object_category.values();
        let mut current: Option<usize> = None;
        for row in 0..rows {
            let track_id = c.track_id.value(row);
            // Rows of a track are usually contiguous: skip the hash lookup then.
            let ti = match current {
                Some(ti) if self.tracks[ti].id == track_id => ti,
                _ => {
                    let ti = self.track_index(path, c, row)?;
                    current = Some(ti);
                    ti
                }
            };
            let track = &mut self.tracks[ti];
            let type_str = c.object_type.value(row);
            if type_str != track.object_type.as_av2_str() {
                return Err(DataError::invalid_field(
                    path,
                    name(OBJECT_TYPE),
                    format!(
                        "track {track_id}: `{type_str}` differs from `{}` on an earlier row",
                        track.object_type.as_av2_str()
                    ),
                ));
            }
            if categories[row] != track.category.code() {
                return Err(DataError::invalid_field(
                    path,
                    name(OBJECT_CATEGORY),
                    format!(
                        "track {track_id}: {} differs from {} on an earlier row",
                        categories[row],
                        track.category.code()
                    ),
                ));
            }
            let t = timesteps[row];
            let timestep = usize::try_from(t)
                .ok()
                .filter(|&t| t < header.num_timestamps)
                .ok_or_else(|| {
                    DataError::invalid_field(
                        path,
                        name(TIMESTEP),
                        format!(
                            "track {track_id}: timestep {t} outside 0..{} (num_timestamps)",
                            header.num_timestamps
                        ),
                    )
                })?;
            for (k, values) in floats.iter().enumerate() {
                if let Err(m) = limits::check_coord(values[row]) {
                    return Err(DataError::invalid_field(
                        path,
                        name(FLOAT_COLS[k]),
                        format!("track {track_id}: {m} at timestep {timestep}"),
                    ));
                }
            }
            let observed = c.observed.value(row);
            let flag = if observed {
                Seen::Observed
            } else {
                Seen::Future
            };
            match self.seen[timestep] {
                Seen::Nothing => self.seen[timestep] = flag,
                s if s == flag => {}
                _ => {
                    return Err(DataError::invalid_field(
                        path,
                        name(OBSERVED),
                        format!(
                            "timestep {timestep} is observed on some rows and not on others \
                             (track {track_id})"
                        ),
                    ));
                }
            }
            track.states.push(ObjectState {
                timestep,
                observed,
                position: [floats[0][row], floats[1][row]],
                heading: Some(floats[2][row]),
                velocity: Some([floats[3][row], floats[4][row]]),
            });
        }
        Ok(())
    }

    /// Index of the track of `row`, creating it (with its type and category) on first sight.
    fn track_index(&mut self, path: &Path, c: &Columns, row: usize) -> Result<usize> {
        let track_id = c.track_id.value(row);
        if let Some(&ti) = self.index.get(track_id) {
            return Ok(ti);
        }
        let type_str = c.object_type.value(row);
        let object_type = ObjectType::from_av2_str(type_str).ok_or_else(|| {
            DataError::invalid_field(
                path,
                name(OBJECT_TYPE),
                format!("track {track_id}: unknown object type `{type_str}`"),
            )
        })?;
        let code = c.object_category.value(row);
        let category = TrackCategory::from_code(code).ok_or_else(|| {
            DataError::invalid_field(
                path,
                name(OBJECT_CATEGORY),
                format!("track {track_id}: {code} is outside 0..=3"),
            )
        })?;
        let ti = self.tracks.len();
        if ti >= limits::MAX_TRACKS {
            return Err(DataError::invalid_field(
                path,
                name(TRACK_ID),
                format!("more than {} tracks", limits::MAX_TRACKS),
            ));
        }
        self.tracks.push(Track {
            id: track_id.to_string(),
            object_type,
            category,
            states: Vec::new(),
        });
        self.index.insert(track_id.to_string(), ti);
        Ok(ti)
    }

    fn finish(mut self, path: &Path, map: Arc<VectorMap>) -> Result<Scenario> {
        let Some(header) = self.header.take() else {
            return Err(DataError::invalid(
                path.display().to_string(),
                "no rows: the scenario has no track states",
            ));
        };
        for track in &mut self.tracks {
            if !track.states.is_sorted_by_key(|s| s.timestep) {
                track.states.sort_by_key(|s| s.timestep);
            }
            if let Some(w) = track
                .states
                .windows(2)
                .find(|w| w[0].timestep == w[1].timestep)
            {
                return Err(DataError::invalid_field(
                    path,
                    name(TIMESTEP),
                    format!(
                        "track {}: timestep {} appears more than once",
                        track.id, w[0].timestep
                    ),
                ));
            }
        }
        let num_observed = observed_prefix(path, &self.seen)?;
        let focal_index = self
            .index
            .get(header.focal_track_id.as_str())
            .copied()
            .ok_or_else(|| {
                DataError::invalid_field(
                    path,
                    name(FOCAL_TRACK_ID),
                    format!("no track has id `{}`", header.focal_track_id),
                )
            })?;
        let scenario = Scenario {
            id: header.scenario_id,
            city: header.city,
            tracks: self.tracks,
            focal_index,
            num_observed,
            num_timesteps: header.num_timestamps,
            start_timestamp_ns: header.start_timestamp,
            end_timestamp_ns: header.end_timestamp,
            map_id: header.map_id,
            slice_id: header.slice_id,
            source: SourceFormat::Av2,
            map,
        };
        // Everything validate() checks was checked above with better messages; this is a
        // guard against the two drifting apart.
        scenario.validate()?;
        Ok(scenario)
    }
}

/// Number of observed timesteps: the observed timesteps must come before every future one.
/// Timesteps without any row do not count either way.
fn observed_prefix(path: &Path, seen: &[Seen]) -> Result<usize> {
    let Some(last_observed) = seen.iter().rposition(|&s| s == Seen::Observed) else {
        return Err(DataError::invalid_field(
            path,
            name(OBSERVED),
            "no row is marked observed",
        ));
    };
    if let Some(first_future) = seen.iter().position(|&s| s == Seen::Future)
        && first_future < last_observed
    {
        return Err(DataError::invalid_field(
            path,
            name(OBSERVED),
            format!(
                "observed timesteps are not a leading prefix: timestep {first_future} is not \
                 observed but timestep {last_observed} is"
            ),
        ));
    }
    Ok(last_observed + 1)
}

/// Scenario-level values of `row`.
fn header_at(path: &Path, c: &Columns, row: usize) -> Result<Header> {
    let num = c.num_timestamps.value(row);
    let num_timestamps = usize::try_from(num)
        .ok()
        .filter(|&n| n > 0)
        .ok_or_else(|| {
            DataError::invalid_field(path, name(NUM_TIMESTAMPS), format!("{num} is not positive"))
        })?;
    // Bounded before `seen` (one entry per timestep) is allocated.
    limits::check_size(name(NUM_TIMESTAMPS), num_timestamps, limits::MAX_TIMESTEPS)
        .map_err(|m| DataError::invalid_field(path, name(NUM_TIMESTAMPS), m))?;
    let start_timestamp = c.start_timestamp.value(row);
    let end_timestamp = c.end_timestamp.value(row);
    for (col, v) in [
        (START_TIMESTAMP, start_timestamp),
        (END_TIMESTAMP, end_timestamp),
    ] {
        if !v.is_finite() {
            return Err(DataError::invalid_field(
                path,
                name(col),
                format!("non-finite value {v}"),
            ));
        }
    }
    Ok(Header {
        scenario_id: c.scenario_id.value(row).to_string(),
        start_timestamp,
        end_timestamp,
        num_timestamps,
        focal_track_id: c.focal_track_id.value(row).to_string(),
        city: c.city.value(row).to_string(),
        map_id: c
            .map_id
            .as_ref()
            .and_then(|a| a.is_valid(row).then(|| a.value(row))),
        slice_id: c
            .slice_id
            .as_ref()
            .and_then(|a| a.is_valid(row).then(|| a.value(row).to_string())),
    })
}

/// Errors unless every scenario-level column holds the same value on every row.
fn check_constant(path: &Path, c: &Columns) -> Result<()> {
    fn strings(path: &Path, col: usize, a: &StringArray) -> Result<()> {
        let first = a.value(0);
        match (1..a.len()).find(|&r| a.value(r) != first) {
            None => Ok(()),
            Some(r) => Err(not_constant(path, col, first, a.value(r))),
        }
    }
    fn nums<T: PartialEq + Copy + std::fmt::Display>(
        path: &Path,
        col: usize,
        v: &[T],
    ) -> Result<()> {
        let first = v[0];
        match v.iter().find(|&&x| x != first) {
            None => Ok(()),
            Some(&x) => Err(not_constant(path, col, first, x)),
        }
    }
    strings(path, SCENARIO_ID, &c.scenario_id)?;
    strings(path, FOCAL_TRACK_ID, &c.focal_track_id)?;
    strings(path, CITY, &c.city)?;
    nums(path, START_TIMESTAMP, c.start_timestamp.values())?;
    nums(path, END_TIMESTAMP, c.end_timestamp.values())?;
    nums(path, NUM_TIMESTAMPS, c.num_timestamps.values())?;
    if let Some(a) = &c.map_id {
        let first = a.is_valid(0).then(|| a.value(0));
        if let Some(r) = (1..a.len()).find(|&r| a.is_valid(r).then(|| a.value(r)) != first) {
            return Err(not_constant(
                path,
                MAP_ID,
                format!("{first:?}"),
                format!("{:?}", a.is_valid(r).then(|| a.value(r))),
            ));
        }
    }
    if let Some(a) = &c.slice_id {
        let at = |r: usize| a.is_valid(r).then(|| a.value(r));
        if let Some(r) = (1..a.len()).find(|&r| at(r) != at(0)) {
            return Err(not_constant(
                path,
                SLICE_ID,
                format!("{:?}", at(0)),
                format!("{:?}", at(r)),
            ));
        }
    }
    Ok(())
}

fn check_same(path: &Path, a: &Header, b: &Header) -> Result<()> {
    if a == b {
        Ok(())
    } else {
        Err(DataError::invalid_field(
            path,
            "scenario-level columns",
            format!("differ between record batches: {a:?} vs {b:?}"),
        ))
    }
}

fn not_constant(
    path: &Path,
    col: usize,
    first: impl std::fmt::Display,
    other: impl std::fmt::Display,
) -> DataError {
    DataError::invalid_field(
        path,
        name(col),
        format!("must be the same on every row, found `{first}` and `{other}`"),
    )
}

/// The Arrow schema [`write_scenario`] writes: the official column order with the physical
/// types of the official AV2 release (`string`, `int64` timesteps and categories, `uint64`
/// `map_id`). `map_id` and `slice_id` are nullable: a scenario without them gets nulls, so
/// the official loader (which indexes both columns) still finds them.
pub fn official_schema() -> Schema {
    Schema::new(
        COLUMNS
            .iter()
            .map(|(n, kind, required)| Field::new(*n, kind.canonical(), !required))
            .collect::<Vec<_>>(),
    )
}

/// Writes `scenario` as an AV2 scenario parquet with the official schema.
///
/// Rows go track by track, states in timestep order, as the official serializer writes them.
/// Snappy-compressed, one row group, no wall-clock data in the metadata: the same scenario
/// always gives byte-identical files. Errors (before creating the file) on a scenario that
/// fails [`Scenario::validate`], on a state without heading or velocity (AV2 has no nulls
/// there) and on `observed` flags that disagree with `num_observed`.
pub fn write_scenario(scenario: &Scenario, path: &Path) -> Result<()> {
    let batch = scenario_batch(scenario)?;
    let file = AtomicFile::create(path).map_err(|e| DataError::io(path, e))?;
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .build();
    let parquet_err = |e: parquet::errors::ParquetError| DataError::Malformed {
        path: path.to_path_buf(),
        format: "parquet",
        message: format!("writing: {e}"),
    };
    let mut writer =
        ArrowWriter::try_new(file, batch.schema(), Some(props)).map_err(parquet_err)?;
    writer.write(&batch).map_err(parquet_err)?;
    writer
        .into_inner()
        .map_err(parquet_err)?
        .commit()
        .map_err(|e| DataError::io(path, e))
}

/// The rows of `scenario` as one record batch in [`official_schema`].
fn scenario_batch(scenario: &Scenario) -> Result<RecordBatch> {
    scenario.validate()?;
    // The official schema has no nulls for these; NaN would be a file nobody can read back.
    if let Some((t, s)) = scenario.tracks.iter().find_map(|t| {
        t.states
            .iter()
            .find(|s| s.heading.is_none() || s.velocity.is_none())
            .map(|s| (t, s))
    }) {
        return Err(DataError::invalid(
            &scenario.id,
            format!(
                "track {} has no heading or velocity at timestep {}: AV2 requires both \
                 (an AV1 scenario must get them estimated before it is written as AV2)",
                t.id, s.timestep
            ),
        ));
    }
    // The reader derives num_observed from the flags, so they must agree with it.
    if let Some((t, s)) = scenario.tracks.iter().find_map(|t| {
        t.states
            .iter()
            .find(|s| s.observed != (s.timestep < scenario.num_observed))
            .map(|s| (t, s))
    }) {
        return Err(DataError::invalid(
            &scenario.id,
            format!(
                "track {} timestep {}: observed = {} disagrees with num_observed = {}",
                t.id, s.timestep, s.observed, scenario.num_observed
            ),
        ));
    }
    let rows: usize = scenario.tracks.iter().map(|t| t.states.len()).sum();
    let states = || {
        scenario
            .tracks
            .iter()
            .flat_map(|t| t.states.iter().map(move |s| (t, s)))
    };
    let consts = |v: &str| -> ArrayRef {
        Arc::new(StringArray::from_iter_values(std::iter::repeat_n(v, rows)))
    };
    let f64s = |f: &dyn Fn(&ObjectState) -> f64| -> ArrayRef {
        Arc::new(Float64Array::from_iter_values(states().map(|(_, s)| f(s))))
    };
    let num_timestamps = i64::try_from(scenario.num_timesteps)
        .map_err(|_| DataError::invalid(&scenario.id, "num_timesteps does not fit in int64"))?;
    let columns: Vec<ArrayRef> = vec![
        Arc::new(BooleanArray::from_iter(
            states().map(|(_, s)| Some(s.observed)),
        )),
        Arc::new(StringArray::from_iter_values(
            states().map(|(t, _)| t.id.as_str()),
        )),
        Arc::new(StringArray::from_iter_values(
            states().map(|(t, _)| t.object_type.as_av2_str()),
        )),
        Arc::new(Int64Array::from_iter_values(
            states().map(|(t, _)| t.category.code()),
        )),
        // Timesteps were validated below num_timesteps, which fits in i64.
        Arc::new(Int64Array::from_iter_values(
            states().map(|(_, s)| s.timestep as i64),
        )),
        f64s(&|s| s.position[0]),
        f64s(&|s| s.position[1]),
        // Checked above: every state has a heading and a velocity.
        f64s(&|s| s.heading.unwrap_or(f64::NAN)),
        f64s(&|s| s.velocity.map_or(f64::NAN, |v| v[0])),
        f64s(&|s| s.velocity.map_or(f64::NAN, |v| v[1])),
        consts(&scenario.id),
        Arc::new(Float64Array::from_value(scenario.start_timestamp_ns, rows)),
        Arc::new(Float64Array::from_value(scenario.end_timestamp_ns, rows)),
        Arc::new(Int64Array::from_value(num_timestamps, rows)),
        consts(&scenario.focal().id),
        consts(&scenario.city),
        Arc::new(UInt64Array::from_iter(std::iter::repeat_n(
            scenario.map_id,
            rows,
        ))),
        Arc::new(StringArray::from_iter(std::iter::repeat_n(
            scenario.slice_id.as_deref(),
            rows,
        ))),
    ];
    RecordBatch::try_new(Arc::new(official_schema()), columns)
        .map_err(|e| DataError::invalid(&scenario.id, format!("building the parquet rows: {e}")))
}
