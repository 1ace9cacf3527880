//! AV1 vector-map XML: read-after-write, the official layout, and bad input.

use std::path::{Path, PathBuf};

use jalmtp_data::formats::av1_xml::{read_vector_map_xml, write_vector_map_xml};
use jalmtp_data::formats::av2_map::read_log_map;
use jalmtp_data::map::TurnDirection;
use jalmtp_data::{DataError, LaneSegment, VectorMap};

fn data_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
}

fn av1_lane(id: u64, centerline: Vec<[f64; 2]>) -> LaneSegment {
    LaneSegment {
        left_mark_type: "UNKNOWN".into(),
        right_mark_type: "UNKNOWN".into(),
        turn_direction: Some(TurnDirection::None),
        has_traffic_control: Some(false),
        ..LaneSegment::vehicle(id, centerline)
    }
}

fn sample_map() -> VectorMap {
    let mut a = av1_lane(
        9604854,
        vec![[3168.066310258233, 1674.663991981186], [3170.5, 1680.25]],
    );
    a.successors = vec![9604855, 77];
    a.predecessors = vec![9608794, 9609147];
    a.right_neighbor = Some(9604856);
    a.has_traffic_control = Some(true);
    let mut b = av1_lane(
        9604855,
        vec![[3170.5, 1680.25], [3171.0, 1690.0], [3165.125, 1700.0]],
    );
    b.turn_direction = Some(TurnDirection::Left);
    b.is_intersection = true;
    b.left_neighbor = Some(1);
    let mut c = av1_lane(12, vec![[-1e-7, 2.5e6], [0.1 + 0.2, -0.0]]);
    c.turn_direction = Some(TurnDirection::Right);
    VectorMap::new("seq", vec![a, b, c], Vec::new(), Vec::new(), "test").unwrap()
}

/// The text [`write_vector_map_xml`] writes for [`sample_map`].
fn sample_xml() -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("seq.xml");
    write_vector_map_xml(&sample_map(), &p).unwrap();
    std::fs::read_to_string(&p).unwrap()
}

fn write_tmp(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("m.xml");
    std::fs::write(&p, text).unwrap();
    p
}

fn read_err(text: &str) -> DataError {
    let dir = tempfile::tempdir().unwrap();
    read_vector_map_xml(&write_tmp(dir.path(), text)).unwrap_err()
}

#[test]
fn read_after_write_equals() {
    let dir = tempfile::tempdir().unwrap();
    let m = sample_map();
    let p = dir.path().join("seq.xml");
    write_vector_map_xml(&m, &p).unwrap();
    let back = read_vector_map_xml(&p).unwrap();
    assert_eq!(back, m);
    // Deterministic bytes.
    let q = dir.path().join("seq2.xml");
    write_vector_map_xml(&back, &q).unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), std::fs::read(&q).unwrap());
}

#[test]
fn written_layout_is_the_official_one() {
    let text = sample_xml();
    assert!(text.contains("<ArgoverseVectorMap>"));
    // Nodes first, then ways.
    let last_node = text.rfind("<node ").unwrap();
    let first_way = text.find("<way ").unwrap();
    assert!(last_node < first_way);
    assert!(
        text.contains(r#"<node id="0" x="-0.0000001" y="2500000"/>"#),
        "{text}"
    );
    assert!(text.contains(r#"<way lane_id="9604854">"#));
    assert!(text.contains(r#"<tag k="has_traffic_control" v="True"/>"#));
    assert!(text.contains(r#"<tag k="turn_direction" v="LEFT"/>"#));
    assert!(text.contains(r#"<tag k="l_neighbor_id" v="None"/>"#));
    assert!(text.contains(r#"<tag k="r_neighbor_id" v="9604856"/>"#));
    assert_eq!(text.matches(r#"<tag k="predecessor""#).count(), 2);
    assert_eq!(text.matches(r#"<tag k="successor""#).count(), 2);
    assert_eq!(text.matches("<nd ref=").count(), 7);
}

#[test]
fn reads_the_docstring_example() {
    // The way as the official loader's docstring shows it, with nodes before it.
    let text = r#"<?xml version="1.0"?>
<ArgoverseVectorMap>
  <node id="0" x="3168.066310258233" y="1674.663991981186" />
  <node id="9" x="3170.0" y="1680.0" height="-21.5" />
  <way lane_id="9604854">
    <tag k="has_traffic_control" v="False" />
    <tag k="turn_direction" v="NONE" />
    <tag k="is_intersection" v="False" />
    <tag k="l_neighbor_id" v="None" />
    <tag k="r_neighbor_id" v="None" />
    <nd ref="0" />
    <nd ref="9" />
    <tag k="predecessor" v="9608794" />
    <tag k="predecessor" v="9609147" />
    <tag k="some_future_key" v="ignored" />
  </way>
</ArgoverseVectorMap>
"#;
    let dir = tempfile::tempdir().unwrap();
    let m = read_vector_map_xml(&write_tmp(dir.path(), text)).unwrap();
    assert_eq!(m.name, "m");
    let l = m.lane(9604854).unwrap();
    assert_eq!(
        l.centerline,
        vec![[3168.066310258233, 1674.663991981186], [3170.0, 1680.0]]
    );
    assert_eq!(l.predecessors, vec![9608794, 9609147]);
    assert!(l.successors.is_empty());
    assert_eq!(l.turn_direction, Some(TurnDirection::None));
    assert_eq!(l.has_traffic_control, Some(false));
    assert_eq!(l.left_mark_type, "UNKNOWN");
    assert!(l.left_boundary.is_empty());
}

#[test]
fn av2_centerlines_survive_as_av1() {
    let p = data_dir().join("av2-maps");
    let json = std::fs::read_dir(&p)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let m = read_log_map(&json).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("city.xml");
    write_vector_map_xml(&m, &out).unwrap();
    let back = read_vector_map_xml(&out).unwrap();
    assert_eq!(back.lanes.len(), m.lanes.len());
    for (a, b) in m.lanes.iter().zip(&back.lanes) {
        assert_eq!(a.id, b.id);
        assert_eq!(a.centerline, b.centerline);
        assert_eq!(a.successors, b.successors);
        assert_eq!(a.left_neighbor, b.left_neighbor);
    }
}

fn way(body: &str) -> String {
    format!(
        r#"<ArgoverseVectorMap><node id="1" x="0" y="0"/><node id="2" x="1" y="0"/>
<way lane_id="5"><tag k="has_traffic_control" v="False"/><tag k="turn_direction" v="NONE"/>
<tag k="is_intersection" v="False"/><tag k="l_neighbor_id" v="None"/><tag k="r_neighbor_id" v="None"/>
{body}</way></ArgoverseVectorMap>"#
    )
}

#[test]
fn hand_written_valid_way() {
    let dir = tempfile::tempdir().unwrap();
    let m = read_vector_map_xml(&write_tmp(
        dir.path(),
        &way(r#"<nd ref="1"/><nd ref="2"/>"#),
    ))
    .unwrap();
    assert_eq!(m.lane(5).unwrap().centerline, vec![[0.0, 0.0], [1.0, 0.0]]);
}

#[test]
fn way_with_one_nd() {
    let e = read_err(&way(r#"<nd ref="1"/>"#));
    let msg = e.to_string();
    assert!(msg.contains("lane 5") && msg.contains("1 point"), "{msg}");
}

#[test]
fn nd_ref_to_missing_node() {
    let e = read_err(&way(r#"<nd ref="1"/><nd ref="3"/>"#));
    assert!(
        e.to_string().contains("way 5: node 3 does not exist"),
        "{e}"
    );
}

#[test]
fn non_numeric_and_non_finite_coordinates() {
    let e = read_err(r#"<ArgoverseVectorMap><node id="1" x="abc" y="0"/></ArgoverseVectorMap>"#);
    assert!(
        matches!(&e, DataError::InvalidField { field, .. } if field == "x"),
        "{e}"
    );
    assert!(e.to_string().contains("node 1"), "{e}");
    let e = read_err(r#"<ArgoverseVectorMap><node id="1" x="0" y="NaN"/></ArgoverseVectorMap>"#);
    assert!(e.to_string().contains("non-finite"), "{e}");
    let e = read_err(r#"<ArgoverseVectorMap><node id="1" x="0"/></ArgoverseVectorMap>"#);
    assert!(matches!(e, DataError::MissingField { .. }), "{e}");
    let e = read_err(
        r#"<ArgoverseVectorMap><node id="1" x="0" y="0"/><node id="1" x="2" y="0"/></ArgoverseVectorMap>"#,
    );
    assert!(e.to_string().contains("node 1 appears twice"), "{e}");
}

#[test]
fn missing_lane_id() {
    let e = read_err(&way("").replace(r#"lane_id="5""#, ""));
    assert!(
        matches!(&e, DataError::MissingField { field, .. } if field.contains("lane_id")),
        "{e}"
    );
}

#[test]
fn unknown_turn_direction_and_bad_tags() {
    let e = read_err(&way(r#"<nd ref="1"/><nd ref="2"/>"#).replace(r#"v="NONE""#, r#"v="UTURN""#));
    assert!(
        e.to_string().contains("unknown turn direction `UTURN`"),
        "{e}"
    );
    let e = read_err(&way(r#"<nd ref="1"/><nd ref="2"/>"#).replace(
        r#"<tag k="is_intersection" v="False"/>"#,
        r#"<tag k="is_intersection" v="yes"/>"#,
    ));
    assert!(e.to_string().contains("neither True nor False"), "{e}");
    let e = read_err(
        &way(r#"<nd ref="1"/><nd ref="2"/>"#).replace(r#"<tag k="l_neighbor_id" v="None"/>"#, ""),
    );
    assert!(e.to_string().contains("l_neighbor_id"), "{e}");
    let e = read_err(&way(
        r#"<nd ref="1"/><nd ref="2"/><tag k="turn_direction" v="LEFT"/>"#,
    ));
    assert!(e.to_string().contains("given twice"), "{e}");
    let e = read_err(&way(
        r#"<nd ref="1"/><nd ref="2"/><tag k="successor" v="x"/>"#,
    ));
    assert!(e.to_string().contains("not an id"), "{e}");
}

#[test]
fn malformed_xml() {
    let e = read_err(r#"<ArgoverseVectorMap><node id="1" x="0" y="0"></way></ArgoverseVectorMap>"#);
    assert!(
        matches!(e, DataError::Malformed { format: "XML", .. }),
        "{e}"
    );
    let e = read_err(r#"<ArgoverseVectorMap><relation id="1"/></ArgoverseVectorMap>"#);
    assert!(
        e.to_string().contains("unexpected element <relation>"),
        "{e}"
    );
    let e = read_err("");
    assert!(e.to_string().contains("no root"), "{e}");
}

#[test]
fn truncated_file() {
    let text = sample_xml();
    let cut = text.find("<way ").unwrap() + 40;
    let e = read_err(&text[..cut]);
    assert!(matches!(e, DataError::Malformed { .. }), "{e}");
    // Cut at a tag boundary: elements left open.
    let cut = text.find("</way>").unwrap();
    let e = read_err(&text[..cut]);
    assert!(e.to_string().contains("truncated"), "{e}");
}

#[test]
fn writer_rejects_bad_maps() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.xml");
    let mut m = sample_map();
    m.lanes[0].centerline[1][0] = f64::NAN;
    assert!(
        write_vector_map_xml(&m, &p)
            .unwrap_err()
            .to_string()
            .contains("non-finite")
    );
    let mut m = sample_map();
    m.lanes[0].centerline.truncate(1);
    assert!(write_vector_map_xml(&m, &p).is_err());
}

#[test]
fn empty_map_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("empty.xml");
    let m = VectorMap {
        name: "empty".into(),
        ..Default::default()
    };
    write_vector_map_xml(&m, &p).unwrap();
    assert_eq!(read_vector_map_xml(&p).unwrap(), m);
}

#[test]
fn an_nd_tag_turned_into_text_is_an_error() {
    let text = r#"<?xml version="1.0"?>
<ArgoverseVectorMap>
  <node id="0" x="0.0" y="0.0" />
  <node id="1" x="5.0" y="0.0" />
  <node id="2" x="9.0" y="0.0" />
  <way lane_id="7">
    <nd ref="0" />
    nd ref="1" />
    <nd ref="2" />
  </way>
</ArgoverseVectorMap>
"#;
    let e = read_err(text).to_string();
    assert!(e.contains("unexpected text") && e.contains("nd ref"), "{e}");
}

#[test]
fn an_implausible_node_is_an_error() {
    let text = way(r#"<nd ref="1"/><nd ref="2"/>"#).replace(r#"x="1" y="0""#, r#"x="1e300" y="0""#);
    let e = read_err(&text).to_string();
    assert!(e.contains("lane 5") && e.contains("plausible"), "{e}");
}
