//! Writing a simulated dataset in the AV2 layout and reading it back with our own readers;
//! byte-identical output for the same seed; simulation on a real AV2 log map.

use std::path::Path;
use std::sync::Arc;

use jalmtp_data::formats::{av2_map, av2_scenario};
use jalmtp_sim::{SimConfig, SimMap, scenario_id, simulate_on, simulate_scenario, write_dataset};

fn shared_data() -> &'static str {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data")
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(files(&p));
        } else {
            out.push((
                p.strip_prefix(dir).unwrap().display().to_string(),
                std::fs::read(&p).unwrap(),
            ));
        }
    }
    out.sort();
    out
}

#[test]
fn written_dataset_reads_back_and_is_deterministic() {
    let cfg = SimConfig {
        scenarios_per_map: 2,
        ..SimConfig::default()
    };
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let sum = write_dataset(&cfg, a.path(), 11, 5, None, &|| {}).unwrap();
    assert_eq!(sum.scenarios, 5);
    write_dataset(&cfg, b.path(), 11, 5, None, &|| {}).unwrap();
    let (fa, fb) = (files(a.path()), files(b.path()));
    assert_eq!(fa.len(), 5 * 2 + 1);
    assert!(
        fa == fb,
        "same seed and config must give byte-identical output"
    );
    let id = scenario_id(11, 3);
    let dir = a.path().join(&id);
    let map =
        Arc::new(av2_map::read_log_map(&dir.join(format!("log_map_archive_{id}.json"))).unwrap());
    let back =
        av2_scenario::read_scenario(&dir.join(format!("scenario_{id}.parquet")), map).unwrap();
    let mem = simulate_scenario(&cfg, 11, 3).unwrap();
    assert_eq!(back.id, mem.id);
    assert_eq!(back.num_observed, 20);
    assert_eq!(back.num_timesteps, 50);
    assert_eq!(back.focal().id, mem.focal().id);
    assert_eq!(back.tracks.len(), mem.tracks.len());
    for (x, y) in back.tracks.iter().zip(&mem.tracks) {
        assert_eq!(x.category, y.category);
        assert_eq!(x.object_type, y.object_type);
        assert_eq!(x.states.len(), y.states.len());
        for (p, q) in x.states.iter().zip(&y.states) {
            assert!((p.position[0] - q.position[0]).abs() < 1e-6);
            assert!((p.position[1] - q.position[1]).abs() < 1e-6);
        }
    }
    assert_eq!(back.map.lanes.len(), mem.map.lanes.len());
    assert!(a.path().join("simulate_config.json").exists());
}

#[test]
fn simulates_on_a_real_av2_log_map() {
    let root = Path::new(shared_data()).join("av2-sample");
    let dir = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.is_dir())
        .unwrap();
    let json = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "json"))
        .unwrap();
    let map = Arc::new(av2_map::read_log_map(&json).unwrap());
    let cfg = SimConfig::default();
    let sm = SimMap::from_vector_map(&cfg, map).unwrap();
    let mut ok = 0;
    for i in 0..10 {
        if let Ok((s, _)) = simulate_on(&cfg, &sm, 1, i) {
            s.validate().unwrap();
            assert_eq!(s.focal().states.len(), 50);
            ok += 1;
        }
    }
    assert!(
        ok >= 5,
        "only {ok} of 10 scenarios found a focal agent on the real map"
    );
}
