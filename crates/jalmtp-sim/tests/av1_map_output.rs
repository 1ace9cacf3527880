//! Simulated maps also go out as Argoverse 1 vector-map XML and come back through the AV1
//! reader with the same lane graph (centerlines, topology, intersection flags).

use jalmtp_data::formats::av1_xml::{read_vector_map_xml, write_vector_map_xml};
use jalmtp_sim::{SimConfig, simulate_scenario};

#[test]
fn simulated_maps_round_trip_through_av1_xml() {
    let cfg = SimConfig::default();
    let dir = tempfile::tempdir().unwrap();
    for index in 0..4 {
        let s = simulate_scenario(&cfg, 11, index).unwrap();
        let path = dir.path().join(format!("map_{index}.xml"));
        write_vector_map_xml(&s.map, &path).unwrap();
        let back = read_vector_map_xml(&path).unwrap();
        assert_eq!(back.lanes.len(), s.map.lanes.len());
        assert!(!back.lanes.is_empty());
        for (a, b) in s.map.lanes.iter().zip(&back.lanes) {
            assert_eq!(a.id, b.id);
            assert_eq!(a.successors, b.successors);
            assert_eq!(a.predecessors, b.predecessors);
            assert_eq!(a.is_intersection, b.is_intersection);
            assert_eq!(a.centerline.len(), b.centerline.len());
            for (p, q) in a.centerline.iter().zip(&b.centerline) {
                assert!((p[0] - q[0]).abs() < 1e-6 && (p[1] - q[1]).abs() < 1e-6);
            }
        }
    }
}
