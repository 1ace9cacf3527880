//! AV1 forecasting CSV: the official API's test file and bad input.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use jalmtp_data::formats::av1_csv::read_av1_csv;
use jalmtp_data::scenario::SourceFormat;
use jalmtp_data::{DataError, ObjectType, TrackCategory, VectorMap};

fn data_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
}

fn map() -> Arc<VectorMap> {
    Arc::new(VectorMap::default())
}

const HEADER: &str = "TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME\n";

fn write_tmp(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("seq.csv");
    std::fs::write(&p, text).unwrap();
    p
}

fn read_err(text: &str, num_observed: usize) -> DataError {
    let dir = tempfile::tempdir().unwrap();
    read_av1_csv(&write_tmp(dir.path(), text), num_observed, map()).unwrap_err()
}

/// Asserts that reading `text` fails with a message holding `needle`.
#[track_caller]
fn assert_err_contains(text: &str, num_observed: usize, needle: &str) {
    let e = read_err(text, num_observed);
    assert!(e.to_string().contains(needle), "`{e}` lacks `{needle}`");
}

/// Asserts that reading `text` fails on column `field` with a message holding `needle`.
#[track_caller]
fn assert_invalid_field(text: &str, num_observed: usize, field: &str, needle: &str) {
    let e = read_err(text, num_observed);
    assert!(
        matches!(&e, DataError::InvalidField { field: f, .. } if f == field),
        "{e}"
    );
    assert!(e.to_string().contains(needle), "`{e}` lacks `{needle}`");
}

#[test]
fn official_test_file() {
    let s = read_av1_csv(&data_dir().join("av1-sample/0.csv"), 1, map()).unwrap();
    assert_eq!(s.id, "0");
    assert_eq!(s.city, "MIA");
    assert_eq!(s.num_timesteps, 2);
    assert_eq!(s.num_observed, 1);
    assert_eq!(s.num_future(), 1);
    assert_eq!(s.source, SourceFormat::Av1);
    assert_eq!(s.tracks.len(), 3);
    let f = s.focal();
    assert_eq!(f.id, "00000000-0000-0000-0000-000000008206");
    assert_eq!(f.category, TrackCategory::Focal);
    assert_eq!(f.object_type, ObjectType::Vehicle);
    assert_eq!(f.states[0].position, [10.0, 5.0]);
    assert_eq!(f.states[1].position, [10.0, 10.0]);
    assert!(f.states[0].observed && !f.states[1].observed);
    assert!(f.states[0].heading.is_none() && f.states[0].velocity.is_none());
    let av = s
        .tracks
        .iter()
        .find(|t| t.id.ends_with("000000000000"))
        .unwrap();
    assert_eq!(
        (av.object_type, av.category),
        (ObjectType::Vehicle, TrackCategory::Scored)
    );
    let other = s.tracks.iter().find(|t| t.id.ends_with("7735")).unwrap();
    assert_eq!(
        (other.object_type, other.category),
        (ObjectType::Unknown, TrackCategory::Unscored)
    );
    assert_eq!(s.start_timestamp_ns, 0.0);
    assert_eq!(s.end_timestamp_ns, 1e9);
}

#[test]
fn official_test_file_with_20_observed_errors_clearly() {
    let e = read_av1_csv(&data_dir().join("av1-sample/0.csv"), 20, map()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("2 distinct timestamps") && msg.contains("20"),
        "{msg}"
    );
}

#[test]
fn timesteps_are_ranks_of_float_timestamps() {
    // Rows out of order, 10 Hz float seconds; a track missing the middle step.
    let text = format!(
        "{HEADER}315969629.12,a,AGENT,3,0,PIT\n315969629.02,a,AGENT,1,0,PIT\n\
         315969629.07,a,AGENT,2,0,PIT\n315969629.12,b,OTHERS,5,5,PIT\n315969629.02,b,OTHERS,4,4,PIT\n"
    );
    let dir = tempfile::tempdir().unwrap();
    let s = read_av1_csv(&write_tmp(dir.path(), &text), 2, map()).unwrap();
    assert_eq!(s.num_timesteps, 3);
    let a = &s.tracks[s.focal_index];
    let xs: Vec<(usize, f64)> = a
        .states
        .iter()
        .map(|st| (st.timestep, st.position[0]))
        .collect();
    assert_eq!(xs, vec![(0, 1.0), (1, 2.0), (2, 3.0)]);
    let b = s.tracks.iter().find(|t| t.id == "b").unwrap();
    assert_eq!(
        b.states.iter().map(|st| st.timestep).collect::<Vec<_>>(),
        vec![0, 2]
    );
    assert!((s.start_timestamp_ns - 315969629.02e9).abs() < 1.0);
    assert!((s.end_timestamp_ns - 315969629.12e9).abs() < 1.0);
}

#[test]
fn missing_column() {
    let e = read_err(
        "TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,CITY_NAME\n0,a,AGENT,1,MIA\n",
        1,
    );
    assert!(
        matches!(&e, DataError::MissingField { field, .. } if field == "Y"),
        "{e}"
    );
}

#[test]
fn non_numeric_x() {
    assert_invalid_field(&format!("{HEADER}0,a,AGENT,abc,0,MIA\n"), 1, "X", "line 2");
}

#[test]
fn nan_x() {
    assert_invalid_field(
        &format!("{HEADER}0,a,AGENT,NaN,0,MIA\n"),
        1,
        "X",
        "non-finite",
    );
    assert_invalid_field(
        &format!("{HEADER}0,a,AGENT,1,inf,MIA\n"),
        1,
        "Y",
        "non-finite",
    );
}

#[test]
fn no_agent_track() {
    assert_err_contains(
        &format!("{HEADER}0,a,AV,1,0,MIA\n1,a,AV,2,0,MIA\n"),
        1,
        "no AGENT",
    );
    let two = format!("{HEADER}0,a,AGENT,1,0,MIA\n0,b,AGENT,2,0,MIA\n");
    assert_err_contains(&two, 1, "exactly one");
}

#[test]
fn duplicate_track_timestamp() {
    let text = format!("{HEADER}0,a,AGENT,1,0,MIA\n0,a,AGENT,2,0,MIA\n");
    assert_err_contains(&text, 1, "two rows at timestamp 0");
}

#[test]
fn empty_file_and_header_only() {
    assert_err_contains("", 1, "empty file");
    assert_err_contains(HEADER, 1, "no rows");
}

#[test]
fn two_cities() {
    let text = format!("{HEADER}0,a,AGENT,1,0,MIA\n1,a,AGENT,2,0,PIT\n");
    assert_invalid_field(&text, 1, "CITY_NAME", "two cities");
}

#[test]
fn unknown_or_changing_object_type() {
    let car = format!("{HEADER}0,a,AGENT,1,0,MIA\n0,b,CAR,2,0,MIA\n");
    assert_err_contains(&car, 1, "unknown object type `CAR`");
    let change = format!("{HEADER}0,a,AGENT,1,0,MIA\n1,a,OTHERS,2,0,MIA\n");
    assert_err_contains(&change, 1, "changes");
}

#[test]
fn zero_observed_is_rejected() {
    assert_err_contains(&format!("{HEADER}0,a,AGENT,1,0,MIA\n"), 0, "observed");
}

#[test]
fn a_timestamp_far_off_is_an_error() {
    let mut text = HEADER.to_string();
    for (t, x) in [(0.0, 0.0), (0.1, 1.0), (30_000.2, 2.0)] {
        text.push_str(&format!("{t},a,AGENT,{x},0,MIA\n"));
    }
    assert_invalid_field(&text, 1, "TIMESTAMP", "apart");
}

#[test]
fn implausible_x_is_an_error() {
    assert_invalid_field(
        &format!("{HEADER}0,a,AGENT,1e300,0,MIA\n"),
        1,
        "X",
        "plausible",
    );
}
