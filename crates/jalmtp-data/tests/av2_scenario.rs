//! AV2 scenario parquet reader/writer against the real files in shared/data (values
//! cross-checked with pyarrow) and against hand-made bad files.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{
    ArrayRef, BooleanArray, Float64Array, Int64Array, LargeStringArray, RecordBatch, StringArray,
    UInt8Array,
};
use arrow_schema::{DataType, Field, Schema};
use jalmtp_data::formats::av2_scenario::{official_schema, read_scenario, write_scenario};
use jalmtp_data::scenario::SourceFormat;
use jalmtp_data::{DataError, ObjectType, Scenario, TrackCategory, VectorMap};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

fn data_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
}

const SAMPLE_ID: &str = "0a1e6f0a-1817-4a98-b02e-db8c9327d151";

fn sample_path() -> PathBuf {
    data_dir().join(format!(
        "av2-sample/{SAMPLE_ID}/scenario_{SAMPLE_ID}.parquet"
    ))
}

fn no_map() -> Arc<VectorMap> {
    Arc::new(VectorMap::default())
}

fn real_dev_files() -> Vec<PathBuf> {
    let mut out = Vec::new();
    for dir in std::fs::read_dir(data_dir().join("av2-real-dev")).unwrap() {
        let dir = dir.unwrap().path();
        let id = dir.file_name().unwrap().to_str().unwrap().to_string();
        out.push(dir.join(format!("scenario_{id}.parquet")));
    }
    out.sort();
    out
}

fn rows(s: &Scenario) -> usize {
    s.tracks.iter().map(|t| t.states.len()).sum()
}

#[test]
fn sample_matches_pyarrow() {
    let s = read_scenario(&sample_path(), no_map()).unwrap();
    // Reference values: pyarrow.parquet.read_table(...).to_pandas() on the same file.
    assert_eq!(s.id, SAMPLE_ID);
    assert_eq!(rows(&s), 2434);
    assert_eq!(s.tracks.len(), 58);
    assert_eq!(s.num_timesteps, 110);
    assert_eq!(s.num_observed, 50);
    assert_eq!(s.num_future(), 60);
    assert_eq!(s.city, "austin");
    assert_eq!(s.map_id, Some(74806));
    assert_eq!(
        s.slice_id.as_deref(),
        Some("7bef7e1f-8c90-4ba5-b39e-b3f134aa5bbe")
    );
    assert_eq!(s.start_timestamp_ns, 3.15986559459579e+17);
    assert_eq!(s.end_timestamp_ns, 3.15986570359579e+17);
    assert_eq!(s.source, SourceFormat::Av2);
    assert_eq!(
        s.tracks[0].id, "138902",
        "tracks keep first-appearance order"
    );
    let focal = s.focal();
    assert_eq!(focal.id, "138951");
    assert_eq!(focal.category, TrackCategory::Focal);
    assert_eq!(focal.object_type, ObjectType::Vehicle);
    assert_eq!(focal.states.len(), 110);
    let st = focal.state_at(5).unwrap();
    assert_eq!(st.position, [-424.7426710548116, 1417.4526522228246]);
    assert_eq!(st.heading, Some(1.494759926933674));
    assert_eq!(st.velocity, Some([0.6986859238375256, 10.035730412973342]));
    assert!(st.observed);
    assert!(!focal.state_at(50).unwrap().observed);
    assert_eq!(
        s.tracks.iter().find(|t| t.id == "AV").unwrap().states.len(),
        110
    );
}

#[test]
fn every_real_dev_scenario_parses() {
    let files = real_dev_files();
    assert_eq!(files.len(), 88);
    let mut total = 0;
    for f in &files {
        let s = read_scenario(f, no_map()).unwrap_or_else(|e| panic!("{e}"));
        let folder = f.parent().unwrap().file_name().unwrap().to_str().unwrap();
        assert_eq!(s.id, folder);
        assert_eq!((s.num_observed, s.num_timesteps), (20, 50), "{folder}");
        assert_eq!(s.focal().category, TrackCategory::Focal, "{folder}");
        assert_eq!(s.city, "pittsburgh");
        assert_eq!(s.map_id, Some(0));
        for t in &s.tracks {
            assert!(t.states.windows(2).all(|w| w[0].timestep < w[1].timestep));
            assert!(t.states.iter().all(|st| st.observed == (st.timestep < 20)));
        }
        total += rows(&s);
    }
    // pyarrow: sum of num_rows over the 88 files.
    assert_eq!(total, 332_836);
}

#[test]
fn real_dev_spot_values_match_pyarrow() {
    let files = real_dev_files();
    let s = read_scenario(&files[0], no_map()).unwrap();
    assert_eq!(s.id, "adcf7d18-000-293bdc1c");
    assert_eq!(rows(&s), 2753);
    assert_eq!(s.tracks.len(), 63);
    assert_eq!(s.focal().id, "293bdc1c-7e08-45d5-8da2-8f53b1d225bf");
    assert_eq!(s.tracks[0].id, "05b99369-a556-4ed0-8ff9-43328e6be1a4");
    assert_eq!(s.tracks[0].object_type, ObjectType::Pedestrian);
    let st = s.focal().state_at(5).unwrap();
    assert_eq!(st.position, [1548.344045586851, 237.05467086283366]);
    assert_eq!(st.heading, Some(0.3584194468058107));
    assert_eq!(st.velocity, Some([2.367203674839402, 0.9522386005666306]));

    let s = read_scenario(files.last().unwrap(), no_map()).unwrap();
    assert_eq!(s.id, "adcf7d18-100-defe1ad3");
    assert_eq!((rows(&s), s.tracks.len()), (5135, 135));
    let st = s.focal().state_at(5).unwrap();
    assert_eq!(st.position, [1474.056112940665, 214.13703819407652]);
}

fn assert_same(a: &Scenario, b: &Scenario) {
    assert_eq!(a.id, b.id);
    assert_eq!(a.city, b.city);
    assert_eq!(a.tracks, b.tracks);
    assert_eq!(a.focal_index, b.focal_index);
    assert_eq!(a.num_observed, b.num_observed);
    assert_eq!(a.num_timesteps, b.num_timesteps);
    assert_eq!(a.start_timestamp_ns, b.start_timestamp_ns);
    assert_eq!(a.end_timestamp_ns, b.end_timestamp_ns);
    assert_eq!(a.map_id, b.map_id);
    assert_eq!(a.slice_id, b.slice_id);
}

#[test]
fn round_trip_is_exact_and_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    for src in [sample_path(), real_dev_files()[0].clone()] {
        let a = read_scenario(&src, no_map()).unwrap();
        let p1 = dir.path().join("a.parquet");
        let p2 = dir.path().join("b.parquet");
        write_scenario(&a, &p1).unwrap();
        write_scenario(&a, &p2).unwrap();
        let b = read_scenario(&p1, no_map()).unwrap();
        assert_same(&a, &b);
        assert_eq!(std::fs::read(&p1).unwrap(), std::fs::read(&p2).unwrap());
        // Re-writing what was read back gives the same bytes again.
        let p3 = dir.path().join("c.parquet");
        write_scenario(&b, &p3).unwrap();
        assert_eq!(std::fs::read(&p1).unwrap(), std::fs::read(&p3).unwrap());
    }
}

#[test]
fn written_file_has_official_types_and_snappy() {
    let dir = tempfile::tempdir().unwrap();
    let s = read_scenario(&real_dev_files()[0], no_map()).unwrap();
    let p = dir.path().join("s.parquet");
    write_scenario(&s, &p).unwrap();
    let b = ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(&p).unwrap()).unwrap();
    let types: Vec<(String, DataType)> = b
        .schema()
        .fields()
        .iter()
        .map(|f| (f.name().clone(), f.data_type().clone()))
        .collect();
    // The av2-sample file as pyarrow reports it (the official release's types).
    let sample =
        ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(sample_path()).unwrap())
            .unwrap();
    let sample_types: Vec<(String, DataType)> = sample
        .schema()
        .fields()
        .iter()
        .map(|f| (f.name().clone(), f.data_type().clone()))
        .collect();
    assert_eq!(types, sample_types);
    assert_eq!(types.len(), official_schema().fields().len());
    assert_eq!(types[4], ("timestep".into(), DataType::Int64));
    assert_eq!(types[16], ("map_id".into(), DataType::UInt64));
    let rg = b.metadata().row_group(0);
    assert!(
        rg.columns()
            .iter()
            .all(|c| c.compression() == parquet::basic::Compression::SNAPPY)
    );
    assert_eq!(b.metadata().file_metadata().num_rows(), 2753);
}

#[test]
fn scenario_without_map_and_slice_ids_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = read_scenario(&real_dev_files()[0], no_map()).unwrap();
    s.map_id = None;
    s.slice_id = None;
    let p = dir.path().join("s.parquet");
    write_scenario(&s, &p).unwrap();
    let b = read_scenario(&p, no_map()).unwrap();
    assert_same(&s, &b);
}

#[test]
fn writing_a_state_without_heading_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = read_scenario(&real_dev_files()[0], no_map()).unwrap();
    s.tracks[1].states[0].heading = None;
    let err = write_scenario(&s, &dir.path().join("s.parquet")).unwrap_err();
    assert!(err.to_string().contains("heading"), "{err}");
}

#[test]
fn writing_observed_flags_that_disagree_with_num_observed_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = read_scenario(&real_dev_files()[0], no_map()).unwrap();
    s.num_observed = 19;
    let err = write_scenario(&s, &dir.path().join("s.parquet")).unwrap_err();
    assert!(err.to_string().contains("num_observed = 19"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// Hand-made files: a tiny valid scenario, then one defect per test.

/// Rows of a 5-step scenario (2 observed): focal vehicle `F` and pedestrian `P`, rows of `P`
/// first and out of order to exercise grouping and sorting.
struct Rows {
    observed: Vec<bool>,
    track_id: Vec<String>,
    object_type: Vec<String>,
    object_category: Vec<i64>,
    timestep: Vec<i64>,
    position_x: Vec<f64>,
    position_y: Vec<f64>,
    heading: Vec<f64>,
    num_timestamps: Vec<i64>,
    focal_track_id: Vec<String>,
    scenario_id: Vec<String>,
}

impl Rows {
    fn new() -> Rows {
        let mut r = Rows {
            observed: vec![],
            track_id: vec![],
            object_type: vec![],
            object_category: vec![],
            timestep: vec![],
            position_x: vec![],
            position_y: vec![],
            heading: vec![],
            num_timestamps: vec![],
            focal_track_id: vec![],
            scenario_id: vec![],
        };
        for (id, ty, cat, steps) in [
            ("P", "pedestrian", 1, [3, 0, 1, 2, 4]),
            ("F", "vehicle", 3, [0, 1, 2, 3, 4]),
        ] {
            for t in steps {
                r.observed.push(t < 2);
                r.track_id.push(id.into());
                r.object_type.push(ty.into());
                r.object_category.push(cat);
                r.timestep.push(t);
                r.position_x.push(10.0 * t as f64);
                r.position_y.push(if id == "F" { 1.0 } else { -1.0 });
                r.heading.push(0.5);
                r.num_timestamps.push(5);
                r.focal_track_id.push("F".into());
                r.scenario_id.push("tiny".into());
            }
        }
        r
    }

    fn len(&self) -> usize {
        self.observed.len()
    }

    fn columns(&self) -> Vec<(&'static str, ArrayRef)> {
        let n = self.len();
        let s = |v: &Vec<String>| -> ArrayRef { Arc::new(StringArray::from(v.clone())) };
        let f = |v: &Vec<f64>| -> ArrayRef { Arc::new(Float64Array::from(v.clone())) };
        vec![
            (
                "observed",
                Arc::new(BooleanArray::from(self.observed.clone())),
            ),
            ("track_id", s(&self.track_id)),
            ("object_type", s(&self.object_type)),
            (
                "object_category",
                Arc::new(Int64Array::from(self.object_category.clone())),
            ),
            (
                "timestep",
                Arc::new(Int64Array::from(self.timestep.clone())),
            ),
            ("position_x", f(&self.position_x)),
            ("position_y", f(&self.position_y)),
            ("heading", f(&self.heading)),
            ("velocity_x", f(&vec![1.0; n])),
            ("velocity_y", f(&vec![0.0; n])),
            ("scenario_id", s(&self.scenario_id)),
            ("start_timestamp", f(&vec![1e9; n])),
            ("end_timestamp", f(&vec![1.4e9; n])),
            (
                "num_timestamps",
                Arc::new(Int64Array::from(self.num_timestamps.clone())),
            ),
            ("focal_track_id", s(&self.focal_track_id)),
            ("city", s(&vec!["austin".to_string(); n])),
        ]
    }
}

fn write_columns(path: &Path, cols: Vec<(&'static str, ArrayRef)>) {
    let fields: Vec<Field> = cols
        .iter()
        .map(|(n, a)| Field::new(*n, a.data_type().clone(), true))
        .collect();
    let batch = RecordBatch::try_new(
        Arc::new(Schema::new(fields)),
        cols.into_iter().map(|(_, a)| a).collect(),
    )
    .unwrap();
    let mut w =
        ArrowWriter::try_new(std::fs::File::create(path).unwrap(), batch.schema(), None).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
}

/// Writes `cols` to a temp file and reads it back.
fn read_cols(cols: Vec<(&'static str, ArrayRef)>) -> Result<Scenario, DataError> {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("scenario_tiny.parquet");
    write_columns(&p, cols);
    read_scenario(&p, no_map())
}

fn read_rows(r: &Rows) -> Result<Scenario, DataError> {
    read_cols(r.columns())
}

/// Asserts an `InvalidField` on `field` whose message contains `needle`.
fn assert_field_error(res: Result<Scenario, DataError>, field: &str, needle: &str) {
    match res {
        Err(DataError::InvalidField {
            field: f, message, ..
        }) => {
            assert_eq!(f, field, "{message}");
            assert!(message.contains(needle), "`{message}` lacks `{needle}`");
        }
        other => panic!("expected InvalidField on {field}, got {other:?}"),
    }
}

fn replace(
    mut cols: Vec<(&'static str, ArrayRef)>,
    name: &str,
    a: ArrayRef,
) -> Vec<(&'static str, ArrayRef)> {
    let c = cols.iter_mut().find(|(n, _)| *n == name).unwrap();
    c.1 = a;
    cols
}

#[test]
fn tiny_valid_file_groups_and_sorts() {
    let s = read_rows(&Rows::new()).unwrap();
    assert_eq!((s.num_observed, s.num_timesteps), (2, 5));
    assert_eq!(s.tracks.len(), 2);
    assert_eq!(s.tracks[0].id, "P");
    assert_eq!(s.focal_index, 1);
    let steps: Vec<usize> = s.tracks[0].states.iter().map(|st| st.timestep).collect();
    assert_eq!(steps, [0, 1, 2, 3, 4]);
    assert_eq!(s.tracks[0].states[3].position, [30.0, -1.0]);
    assert_eq!(s.map_id, None);
    assert_eq!(s.slice_id, None);
}

#[test]
fn narrow_and_large_physical_types_are_accepted() {
    let r = Rows::new();
    let mut cols = r.columns();
    let ts: Vec<u8> = r.timestep.iter().map(|&t| t as u8).collect();
    cols = replace(cols, "timestep", Arc::new(UInt8Array::from(ts)));
    cols = replace(
        cols,
        "track_id",
        Arc::new(LargeStringArray::from(r.track_id.clone())),
    );
    cols.push(("map_id", Arc::new(Int64Array::from(vec![7; r.len()]))));
    let s = read_cols(cols).unwrap();
    assert_eq!(s.map_id, Some(7));
    assert_eq!(s.focal().states.len(), 5);
}

#[test]
fn negative_map_id_is_an_error() {
    let r = Rows::new();
    let mut cols = r.columns();
    cols.push(("map_id", Arc::new(Int64Array::from(vec![-1; r.len()]))));
    assert_field_error(read_cols(cols), "map_id", "");
}

#[test]
fn truncated_parquet_is_malformed() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(sample_path()).unwrap();
    let p = dir.path().join("scenario_cut.parquet");
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    let err = read_scenario(&p, no_map()).unwrap_err();
    assert!(
        matches!(
            err,
            DataError::Malformed {
                format: "parquet",
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("scenario_cut.parquet"));
}

#[test]
fn not_a_parquet_is_malformed() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("scenario_text.parquet");
    std::fs::write(&p, "track_id,timestep\nA,0\n").unwrap();
    let err = read_scenario(&p, no_map()).unwrap_err();
    assert!(matches!(err, DataError::Malformed { .. }), "{err:?}");
}

#[test]
fn missing_file_is_io_error() {
    let err = read_scenario(Path::new("/nonexistent/scenario_x.parquet"), no_map()).unwrap_err();
    assert!(matches!(err, DataError::Io { .. }), "{err:?}");
}

#[test]
fn missing_column_is_named() {
    let cols: Vec<_> = Rows::new()
        .columns()
        .into_iter()
        .filter(|(n, _)| *n != "heading")
        .collect();
    match read_cols(cols) {
        Err(DataError::MissingField { field, .. }) => assert_eq!(field, "heading"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn string_position_is_a_type_error() {
    let r = Rows::new();
    let xs: Vec<String> = r.position_x.iter().map(|x| x.to_string()).collect();
    let cols = replace(r.columns(), "position_x", Arc::new(StringArray::from(xs)));
    assert_field_error(read_cols(cols), "position_x", "expected a number");
}

#[test]
fn null_in_required_column_is_an_error() {
    let r = Rows::new();
    let mut ys: Vec<Option<f64>> = r.position_y.iter().copied().map(Some).collect();
    ys[2] = None;
    let cols = replace(r.columns(), "position_y", Arc::new(Float64Array::from(ys)));
    assert_field_error(read_cols(cols), "position_y", "null");
}

/// One edit of the good rows per case: the label, the edit, and the column and words the
/// error must name.
type RowEdit = (&'static str, fn(&mut Rows), &'static str, &'static str);

const ROW_EDITS: &[RowEdit] = &[
    (
        "nan position",
        |r| r.position_y[7] = f64::NAN,
        "position_y",
        "track F",
    ),
    (
        "huge num_timestamps is refused before allocating",
        |r| r.num_timestamps = vec![1_000_000_000_000; r.len()],
        "num_timestamps",
        "exceeds the limit of 10000",
    ),
    (
        "implausible finite x",
        |r| r.position_x[2] = 1.7e308,
        "position_x",
        "plausible bound",
    ),
    (
        "implausible finite y",
        |r| r.position_y[6] = 1e143,
        "position_y",
        "track F",
    ),
    (
        "infinite heading",
        |r| r.heading[1] = f64::INFINITY,
        "heading",
        "track P",
    ),
    (
        "missing focal track",
        |r| r.focal_track_id = vec!["nobody".into(); r.len()],
        "focal_track_id",
        "nobody",
    ),
    (
        // F's timestep 1 becomes a second 0 (both observed).
        "duplicate timestep",
        |r| r.timestep[6] = 0,
        "timestep",
        "track F: timestep 0",
    ),
    (
        "unknown object type",
        |r| {
            for t in &mut r.object_type[..5] {
                *t = "spaceship".into();
            }
        },
        "object_type",
        "spaceship",
    ),
    (
        "object type changing within a track",
        |r| r.object_type[3] = "cyclist".into(),
        "object_type",
        "cyclist",
    ),
    (
        "object category out of range",
        |r| r.object_category = vec![4; r.len()],
        "object_category",
        "4 is outside 0..=3",
    ),
    (
        "timestep beyond num_timestamps",
        |r| r.timestep[9] = 5,
        "timestep",
        "timestep 5 outside 0..5",
    ),
    (
        "negative timestep",
        |r| r.timestep[9] = -1,
        "timestep",
        "-1",
    ),
    (
        "no observed rows",
        |r| r.observed = vec![false; r.len()],
        "observed",
        "no row is marked observed",
    ),
    (
        // F at timestep 0, while P at timestep 0 is observed.
        "observed disagreeing between rows",
        |r| r.observed[5] = false,
        "observed",
        "timestep 0",
    ),
    (
        // Timestep 3 observed everywhere, timestep 2 not.
        "observed not a prefix",
        |r| {
            for i in [0, 5 + 3] {
                r.observed[i] = true;
            }
        },
        "observed",
        "not a leading prefix",
    ),
    (
        "non-constant scenario_id",
        |r| r.scenario_id[4] = "other".into(),
        "scenario_id",
        "other",
    ),
    (
        "non-constant num_timestamps",
        |r| r.num_timestamps[0] = 6,
        "num_timestamps",
        "6",
    ),
];

#[test]
fn each_bad_edit_is_an_error_naming_its_column() {
    for &(what, edit, field, needle) in ROW_EDITS {
        let mut r = Rows::new();
        edit(&mut r);
        // Captured, so shown only when this case fails.
        println!("case: {what}");
        assert_field_error(read_rows(&r), field, needle);
    }
}

#[test]
fn empty_file_is_an_error() {
    let mut r = Rows::new();
    let n = r.len();
    for v in [&mut r.track_id, &mut r.object_type, &mut r.focal_track_id] {
        v.clear();
    }
    r.scenario_id.clear();
    r.observed.clear();
    r.object_category.clear();
    r.timestep.clear();
    r.position_x.clear();
    r.position_y.clear();
    r.heading.clear();
    r.num_timestamps.clear();
    assert_eq!(r.len(), 0);
    assert!(n > 0);
    match read_rows(&r) {
        Err(DataError::Invalid { message, .. }) => assert!(message.contains("no rows")),
        other => panic!("{other:?}"),
    }
}
