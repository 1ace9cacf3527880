//! AV2 log-map JSON: real maps, the official centerline, round trips and bad input.

use std::path::{Path, PathBuf};

use jalmtp_data::formats::av2_map::{read_log_map, write_log_map};
use jalmtp_data::geometry::project;
use jalmtp_data::{DataError, LaneType, VectorMap};

fn data_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
}

/// Every real log map on disk (av2-sample, av2-maps, av2-real-dev).
fn real_maps() -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![data_dir()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p
                .file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("log_map_archive_"))
            {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

fn sample_map() -> PathBuf {
    data_dir().join(
        "av2-sample/0a1e6f0a-1817-4a98-b02e-db8c9327d151/log_map_archive_0a1e6f0a-1817-4a98-b02e-db8c9327d151.json",
    )
}

fn write_tmp(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A minimal valid lane record with the given id, boundaries and successors.
fn lane_json(id: u64, left: &str, right: &str, successors: &str) -> String {
    format!(
        r#""{id}": {{"id": {id}, "is_intersection": false, "lane_type": "VEHICLE",
        "left_lane_boundary": {left}, "right_lane_boundary": {right},
        "left_lane_mark_type": "NONE", "right_lane_mark_type": "SOLID_WHITE",
        "successors": {successors}, "predecessors": [], "left_neighbor_id": null,
        "right_neighbor_id": null}}"#
    )
}

const LEFT: &str = r#"[{"x": 0.0, "y": 2.0, "z": 0.0}, {"x": 9.0, "y": 2.0, "z": 0.0}]"#;
const RIGHT: &str = r#"[{"x": 0.0, "y": -2.0, "z": 0.0}, {"x": 9.0, "y": -2.0, "z": 0.0}]"#;

fn map_with_lanes(lanes: &[String]) -> String {
    format!(
        r#"{{"lane_segments": {{{}}}, "drivable_areas": {{}}, "pedestrian_crossings": {{}}}}"#,
        lanes.join(",")
    )
}

/// Reads a map file holding just `lanes`.
fn read_lanes(lanes: &[String]) -> Result<VectorMap, DataError> {
    let dir = tempfile::tempdir().unwrap();
    let p = write_tmp(dir.path(), "log_map_archive_x.json", &map_with_lanes(lanes));
    read_log_map(&p)
}

#[test]
fn reads_every_real_map() {
    let maps = real_maps();
    assert!(maps.len() >= 90, "found {} maps", maps.len());
    let mut lanes = 0;
    for p in &maps {
        let m = read_log_map(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert!(!m.lanes.is_empty());
        lanes += m.lanes.len();
        for l in &m.lanes {
            assert_eq!(l.centerline.len(), 10, "lane {}", l.id);
        }
    }
    assert!(lanes > 17_000);
}

#[test]
fn sample_map_contents() {
    let m = read_log_map(&sample_map()).unwrap();
    assert_eq!(m.name, "0a1e6f0a-1817-4a98-b02e-db8c9327d151");
    assert_eq!(m.lanes.len(), 71);
    assert!(m.lanes.windows(2).all(|w| w[0].id < w[1].id));
    let l = m.lane(205119120).unwrap();
    assert_eq!(l.lane_type, LaneType::Bike);
    assert!(l.turn_direction.is_none() && l.has_traffic_control.is_none());
    assert!(!m.drivable_areas.is_empty());
    assert!(!m.pedestrian_crossings.is_empty());
}

#[test]
fn centerline_matches_numpy_reference() {
    // Produced by scripts/av2_centerline_reference.py (numpy twin of av2 interp_arc and
    // compute_midpoint_line) on real lanes of three maps.
    let text = include_str!("fixtures/av2_centerline_reference.json");
    let cases: serde_json::Value = serde_json::from_str(text).unwrap();
    let cases = cases.as_array().unwrap();
    assert!(cases.len() >= 10);
    let mut worst: f64 = 0.0;
    for c in cases {
        let m = read_log_map(&data_dir().join(c["file"].as_str().unwrap())).unwrap();
        let lane = m.lane(c["lane_id"].as_u64().unwrap()).unwrap();
        let want = c["centerline"].as_array().unwrap();
        assert_eq!(lane.centerline.len(), want.len());
        for (got, w) in lane.centerline.iter().zip(want) {
            for k in 0..2 {
                worst = worst.max((got[k] - w[k].as_f64().unwrap()).abs());
            }
        }
    }
    assert!(worst < 1e-9, "max deviation {worst} m");
}

#[test]
fn centerline_follows_the_files_own_centerline() {
    // The motion-forecasting sample also ships a `centerline` per lane (ignored by the official
    // reader, and by ours), made by another, denser method: on curves the two differ by up to
    // 17 cm, far less than a lane width (a wrong boundary pairing would be off by metres).
    let raw: serde_json::Value =
        serde_json::from_slice(&std::fs::read(sample_map()).unwrap()).unwrap();
    let m = read_log_map(&sample_map()).unwrap();
    let mut worst: f64 = 0.0;
    for l in &m.lanes {
        let given: Vec<[f64; 2]> = raw["lane_segments"][l.id.to_string()]["centerline"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| [p["x"].as_f64().unwrap(), p["y"].as_f64().unwrap()])
            .collect();
        for q in &l.centerline {
            worst = worst.max(project(&given, *q).unwrap().distance);
        }
    }
    assert!(worst < 0.25, "max distance {worst} m");
}

#[test]
fn dangling_successors_are_kept() {
    let m = read_lanes(&[
        lane_json(1, LEFT, RIGHT, "[2, 999]"),
        lane_json(2, LEFT, RIGHT, "[]"),
    ])
    .unwrap();
    assert_eq!(m.lane(1).unwrap().successors, vec![2, 999]);
    assert!(m.lane(999).is_none());
    // Hand-computed: boundaries y = +-2, x in [0, 9] -> centerline (k, 0).
    for (k, q) in m.lane(1).unwrap().centerline.iter().enumerate() {
        assert!((q[0] - k as f64).abs() < 1e-12 && q[1].abs() < 1e-12);
    }
}

#[test]
fn round_trip_real_maps() {
    let dir = tempfile::tempdir().unwrap();
    let mut maps = real_maps();
    maps.truncate(6);
    maps.push(sample_map());
    for p in maps {
        let m = read_log_map(&p).unwrap();
        let out = dir.path().join(p.file_name().unwrap());
        write_log_map(&m, &out).unwrap();
        let back = read_log_map(&out).unwrap();
        assert_eq!(back, m, "{}", p.display());
        // Deterministic: writing again gives the same bytes.
        let out2 = dir.path().join("again.json");
        write_log_map(&back, &out2).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&out2).unwrap());
    }
}

#[test]
fn writer_output_has_the_official_layout() {
    let dir = tempfile::tempdir().unwrap();
    let m = read_log_map(&sample_map()).unwrap();
    let out = dir.path().join("log_map_archive_x.json");
    write_log_map(&m, &out).unwrap();
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let lanes = v["lane_segments"].as_object().unwrap();
    assert_eq!(lanes.len(), 71);
    let l = &lanes["205119120"];
    for key in [
        "id",
        "is_intersection",
        "lane_type",
        "left_lane_boundary",
        "right_lane_boundary",
        "left_lane_mark_type",
        "right_lane_mark_type",
        "successors",
        "predecessors",
        "left_neighbor_id",
        "right_neighbor_id",
    ] {
        assert!(l.get(key).is_some(), "missing {key}");
    }
    assert_eq!(l["lane_type"], "BIKE");
    assert!(l["left_lane_boundary"][0]["z"].is_f64());
    let da = v["drivable_areas"].as_object().unwrap();
    let (k, a) = da.iter().next().unwrap();
    assert_eq!(a["id"].as_u64().unwrap().to_string(), *k);
    assert!(a["area_boundary"].is_array());
    let pc = v["pedestrian_crossings"].as_object().unwrap();
    assert!(
        pc.values()
            .all(|c| c["edge1"].is_array() && c["edge2"].is_array())
    );
}

#[test]
fn writer_rejects_unwritable_maps() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("m.json");
    let mut m = read_log_map(&sample_map()).unwrap();
    m.lanes[0].left_boundary[0].x = f64::NAN;
    let e = write_log_map(&m, &out).unwrap_err();
    assert!(e.to_string().contains("non-finite"), "{e}");
    let mut m = read_log_map(&sample_map()).unwrap();
    m.lanes[0].right_boundary.clear();
    let e = write_log_map(&m, &out).unwrap_err();
    assert!(e.to_string().contains("boundaries"), "{e}");
    let mut m = read_log_map(&sample_map()).unwrap();
    m.lanes[0].left_mark_type = "PURPLE".into();
    assert!(write_log_map(&m, &out).is_err());
    let mut m = read_log_map(&sample_map()).unwrap();
    m.drivable_areas[0].boundary[0].y = f64::INFINITY;
    assert!(write_log_map(&m, &out).is_err());
    let mut m = read_log_map(&sample_map()).unwrap();
    let dup = m.lanes[0].clone();
    m.lanes.push(dup);
    assert!(write_log_map(&m, &out).is_err());
}

#[test]
fn empty_map_is_valid() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_tmp(dir.path(), "m.json", &map_with_lanes(&[]));
    let m = read_log_map(&p).unwrap();
    assert_eq!(
        m,
        VectorMap {
            name: "m".into(),
            ..Default::default()
        }
    );
    // Missing areas and crossings read as empty.
    let p = write_tmp(dir.path(), "n.json", r#"{"lane_segments": {}}"#);
    assert!(read_log_map(&p).unwrap().lanes.is_empty());
    let out = dir.path().join("w.json");
    write_log_map(&m, &out).unwrap();
    assert!(read_log_map(&out).unwrap().lanes.is_empty());
}

fn read_err(text: &str) -> DataError {
    let dir = tempfile::tempdir().unwrap();
    let p = write_tmp(dir.path(), "bad.json", text);
    read_log_map(&p).unwrap_err()
}

#[test]
fn malformed_json() {
    let e = read_err("{\"lane_segments\": [1, 2,, 3]}");
    assert!(
        matches!(e, DataError::Malformed { format: "JSON", .. }),
        "{e}"
    );
}

#[test]
fn truncated_json() {
    let full = map_with_lanes(&[lane_json(1, LEFT, RIGHT, "[]")]);
    let e = read_err(&full[..full.len() / 2]);
    assert!(matches!(e, DataError::Malformed { .. }), "{e}");
    assert!(e.to_string().contains("EOF"), "{e}");
}

#[test]
fn missing_lane_segments() {
    let e = read_err(r#"{"drivable_areas": {}, "pedestrian_crossings": {}}"#);
    assert!(
        matches!(&e, DataError::MissingField { field, .. } if field == "lane_segments"),
        "{e}"
    );
}

#[test]
fn missing_file() {
    let e = read_log_map(Path::new("/nonexistent/log_map_archive_x.json")).unwrap_err();
    assert!(matches!(e, DataError::Io { .. }), "{e}");
}

#[test]
fn one_point_boundary_uses_the_official_pivot() {
    let one = r#"[{"x": 0.0, "y": 0.0, "z": 0.0}]"#;
    let arc = r#"[{"x": 2.0, "y": 0.0, "z": 0.0}, {"x": 2.0, "y": 2.0, "z": 0.0}, {"x": 0.0, "y": 2.0, "z": 0.0}]"#;
    let m = read_lanes(&[lane_json(7, one, arc, "[]")]).unwrap();
    assert_eq!(
        m.lane(7).unwrap().centerline,
        vec![[1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    );
    // Both boundaries single points: no centerline, error names the lane.
    let e = read_err(&map_with_lanes(&[lane_json(7, one, one, "[]")]));
    assert!(e.to_string().contains("lane_segments.7"), "{e}");
    // Empty boundary.
    let e = read_err(&map_with_lanes(&[lane_json(8, "[]", RIGHT, "[]")]));
    assert!(
        e.to_string().contains("lane_segments.8.left_lane_boundary"),
        "{e}"
    );
}

#[test]
fn nan_and_overflowing_numbers() {
    let nan = r#"[{"x": NaN, "y": 2.0, "z": 0.0}, {"x": 9.0, "y": 2.0, "z": 0.0}]"#;
    let e = read_err(&map_with_lanes(&[lane_json(1, nan, RIGHT, "[]")]));
    assert!(matches!(e, DataError::Malformed { .. }), "{e}");
    let huge = r#"[{"x": 1e999, "y": 2.0, "z": 0.0}, {"x": 9.0, "y": 2.0, "z": 0.0}]"#;
    let e = read_err(&map_with_lanes(&[lane_json(1, huge, RIGHT, "[]")]));
    assert!(matches!(e, DataError::Malformed { .. }), "{e}");
    assert!(e.to_string().contains("out of range"), "{e}");
    // An id beyond u64.
    let e = read_err(&map_with_lanes(&[lane_json(
        1,
        LEFT,
        RIGHT,
        "[99999999999999999999999]",
    )]));
    assert!(matches!(e, DataError::Malformed { .. }), "{e}");
}

#[test]
fn unknown_lane_type_and_mark_type() {
    let l = lane_json(1, LEFT, RIGHT, "[]").replace("VEHICLE", "TRAM");
    let e = read_err(&map_with_lanes(&[l]));
    assert!(e.to_string().contains("TRAM"), "{e}");
    let l = lane_json(1, LEFT, RIGHT, "[]").replace("SOLID_WHITE", "PLAID");
    let e = read_err(&map_with_lanes(&[l]));
    assert!(
        e.to_string()
            .contains("lane_segments.1.right_lane_mark_type"),
        "{e}"
    );
}

#[test]
fn duplicate_lane_ids() {
    // The same JSON key twice.
    let e = read_err(&map_with_lanes(&[
        lane_json(3, LEFT, RIGHT, "[]"),
        lane_json(3, LEFT, RIGHT, "[]"),
    ]));
    assert!(e.to_string().contains("appears twice"), "{e}");
    // A record whose id disagrees with its key (and so would collide).
    let l = lane_json(4, LEFT, RIGHT, "[]").replacen("\"4\"", "\"5\"", 1);
    let e = read_err(&map_with_lanes(&[lane_json(4, LEFT, RIGHT, "[]"), l]));
    assert!(e.to_string().contains("differs from its key"), "{e}");
}

#[test]
fn a_corrupted_neighbour_key_is_an_error_not_no_neighbour() {
    let lane = lane_json(1, LEFT, RIGHT, "[]").replace("right_neighbor_id", "right_neighbor_ie");
    let e = read_lanes(&[lane]).unwrap_err().to_string();
    assert!(e.contains("right_neighbor_id"), "{e}");
}

#[test]
fn implausible_coordinates_are_errors() {
    let far = r#"[{"x": 0.0, "y": 2.0, "z": 0.0}, {"x": 1e300, "y": 2.0, "z": 0.0}]"#;
    let e = read_lanes(&[lane_json(1, far, RIGHT, "[]")])
        .unwrap_err()
        .to_string();
    assert!(e.contains("lane 1") && e.contains("plausible"), "{e}");
}

#[test]
fn dangling_references_are_counted() {
    let m = read_lanes(&[
        lane_json(1, LEFT, RIGHT, "[2, 99]"),
        lane_json(2, LEFT, RIGHT, "[]")
            .replace(r#""left_neighbor_id": null"#, r#""left_neighbor_id": 77"#),
    ])
    .unwrap();
    assert_eq!(m.dangling_references(), (1, 1));
}
