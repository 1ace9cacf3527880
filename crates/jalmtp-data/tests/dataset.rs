//! Dataset indexing and loading over the real AV2 layouts in shared/data and over broken
//! folders made in a tempdir.

use std::path::{Path, PathBuf};

use jalmtp_data::dataset::Dataset;
use jalmtp_data::scenario::SourceFormat;
use jalmtp_data::{DataError, Result, VectorMap};

fn data_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
}

/// Stand-in map reader: an empty map named after the file it was given, so tests can check
/// which map file a scenario was paired with without depending on the JSON reader.
fn named_empty_map(path: &Path) -> Result<VectorMap> {
    if !path.is_file() {
        return Err(DataError::invalid(path.display().to_string(), "no map"));
    }
    Ok(VectorMap {
        name: path.file_name().unwrap().to_string_lossy().into_owned(),
        ..VectorMap::default()
    })
}

fn real_dev() -> Dataset {
    Dataset::open(&data_dir().join("av2-real-dev"))
        .unwrap()
        .with_map_reader(named_empty_map)
}

#[test]
fn folder_of_scenario_folders_is_indexed_sorted() {
    let ds = real_dev();
    assert_eq!(ds.len(), 88);
    assert!(!ds.is_empty());
    assert!(ds.entries.windows(2).all(|w| w[0].id < w[1].id));
    let e = &ds.entries[0];
    assert_eq!(e.id, "adcf7d18-000-293bdc1c");
    assert_eq!(e.format, SourceFormat::Av2);
    assert!(
        e.scenario_path
            .ends_with("adcf7d18-000-293bdc1c/scenario_adcf7d18-000-293bdc1c.parquet")
    );
    assert!(
        e.map_path
            .ends_with("adcf7d18-000-293bdc1c/log_map_archive_adcf7d18-000-293bdc1c.json")
    );
    // Deterministic: a second open gives the same entries.
    assert_eq!(ds.entries, real_dev().entries);
}

#[test]
fn load_reads_scenario_and_its_map() {
    let ds = real_dev();
    let s = ds.load(3).unwrap();
    assert_eq!(s.id, ds.entries[3].id);
    assert_eq!(s.map.name, format!("log_map_archive_{}.json", s.id));
    assert_eq!(s.num_observed, 20);
}

#[test]
fn load_out_of_range_is_an_error() {
    let ds = real_dev();
    let err = ds.load(88).unwrap_err();
    assert!(err.to_string().contains("out of range"), "{err}");
}

#[test]
fn load_many_keeps_the_order_of_indices() {
    let ds = real_dev();
    let idx = [5, 0, 87, 5];
    let got = ds.load_many(&idx);
    assert_eq!(got.len(), 4);
    for (i, r) in idx.iter().zip(&got) {
        assert_eq!(r.as_ref().unwrap().id, ds.entries[*i].id);
    }
    let err = &ds.load_many(&[0, 1000])[1];
    assert!(err.is_err());
}

#[test]
fn iter_streams_every_scenario_in_order() {
    let ds = real_dev();
    let ids: Vec<String> = ds.iter(16).map(|r| r.unwrap().id).collect();
    let expected: Vec<String> = ds.entries.iter().map(|e| e.id.clone()).collect();
    assert_eq!(ids, expected);
    assert_eq!(ds.iter(0).count(), 88, "chunk 0 is treated as 1");
}

#[test]
fn one_scenario_folder_and_one_file() {
    let id = "0a1e6f0a-1817-4a98-b02e-db8c9327d151";
    let folder = data_dir().join("av2-sample").join(id);
    for path in [
        folder.clone(),
        folder.join(format!("scenario_{id}.parquet")),
        data_dir().join("av2-sample"),
    ] {
        let ds = Dataset::open(&path)
            .unwrap()
            .with_map_reader(named_empty_map);
        assert_eq!(ds.len(), 1, "{}", path.display());
        assert_eq!(ds.entries[0].id, id);
        assert_eq!(
            ds.entries[0].map_path,
            folder.join(format!("log_map_archive_{id}.json"))
        );
        let s = ds.load(0).unwrap();
        assert_eq!(s.num_observed, 50);
    }
}

/// Copies the sample scenario into `dir/<sub>/scenario_<id>.parquet`.
fn copy_sample(dir: &Path, sub: &str, id: &str) -> PathBuf {
    let src_id = "0a1e6f0a-1817-4a98-b02e-db8c9327d151";
    let src = data_dir().join(format!("av2-sample/{src_id}/scenario_{src_id}.parquet"));
    let d = dir.join(sub);
    std::fs::create_dir_all(&d).unwrap();
    let dst = d.join(format!("scenario_{id}.parquet"));
    std::fs::copy(src, &dst).unwrap();
    dst
}

#[test]
fn any_log_map_archive_name_is_accepted() {
    let dir = tempfile::tempdir().unwrap();
    copy_sample(dir.path(), "s1", "abc");
    let map = dir.path().join("s1/log_map_archive_some_log__Summer.json");
    std::fs::write(&map, "{}").unwrap();
    // An unrelated subfolder without a scenario is skipped, and listed.
    std::fs::create_dir_all(dir.path().join("notes")).unwrap();
    let ds = Dataset::open(dir.path()).unwrap();
    assert_eq!(ds.entries.len(), 1);
    assert_eq!(ds.skipped.len(), 1);
    assert_eq!(ds.skipped[0].path, dir.path().join("notes"));
    assert_eq!(ds.entries[0].id, "abc");
    assert_eq!(ds.entries[0].map_path, map);
}

#[test]
fn several_maps_without_an_exact_match_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    copy_sample(dir.path(), "s1", "abc");
    std::fs::write(dir.path().join("s1/log_map_archive_x.json"), "{}").unwrap();
    std::fs::write(dir.path().join("s1/log_map_archive_y.json"), "{}").unwrap();
    let err = Dataset::open(dir.path()).unwrap_err();
    assert!(err.to_string().contains("several map files"), "{err}");
    // With the exact name present it is the one chosen.
    let exact = dir.path().join("s1/log_map_archive_abc.json");
    std::fs::write(&exact, "{}").unwrap();
    assert_eq!(
        Dataset::open(dir.path()).unwrap().entries[0].map_path,
        exact
    );
}

#[test]
fn missing_map_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    copy_sample(dir.path(), "s1", "abc");
    let err = Dataset::open(dir.path()).unwrap_err();
    assert!(
        err.to_string().contains("no log_map_archive_*.json"),
        "{err}"
    );
}

#[test]
fn empty_folder_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join("empty_sub")).unwrap();
    let err = Dataset::open(dir.path()).unwrap_err();
    assert!(err.to_string().contains("no scenarios found"), "{err}");
}

#[test]
fn unreadable_path_is_an_io_error() {
    let err = Dataset::open(Path::new("/nonexistent/jalmtp/dataset")).unwrap_err();
    assert!(matches!(err, DataError::Io { .. }), "{err:?}");
}

#[test]
fn duplicate_ids_are_an_error() {
    let dir = tempfile::tempdir().unwrap();
    for sub in ["a", "b"] {
        copy_sample(dir.path(), sub, "same");
        std::fs::write(dir.path().join(sub).join("log_map_archive_same.json"), "{}").unwrap();
    }
    let err = Dataset::open(dir.path()).unwrap_err();
    assert!(err.to_string().contains("appears twice"), "{err}");
}

#[test]
fn av1_empty_folder_and_missing_map_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("city_map.xml");
    let err = Dataset::open_av1(dir.path(), &map).unwrap_err();
    assert!(err.to_string().contains("no scenarios found"), "{err}");
    std::fs::copy(
        data_dir().join("av1-sample/0.csv"),
        dir.path().join("0.csv"),
    )
    .unwrap();
    let err = Dataset::open_av1(dir.path(), &map).unwrap_err();
    assert!(err.to_string().contains("map XML not found"), "{err}");
}

#[test]
fn real_maps_load_with_every_real_scenario() {
    // The default map reader (the AV2 log-map JSON reader), no stand-in.
    for sub in ["av2-real-dev", "av2-sample"] {
        let ds = Dataset::open(&data_dir().join(sub)).unwrap();
        for i in 0..ds.len() {
            let s = ds.load(i).unwrap();
            assert!(!s.map.lanes.is_empty(), "{}: map has no lanes", s.id);
            assert!(s.focal().state_at(s.num_observed - 1).is_some());
            s.validate().unwrap();
        }
    }
}

#[test]
fn av1_folder_with_a_written_city_map_loads() {
    use jalmtp_data::formats::av1_xml::write_vector_map_xml;
    let dir = tempfile::tempdir().unwrap();
    // A city map made from a real AV2 log map, written in the AV1 XML format.
    let av2 = Dataset::open(&data_dir().join("av2-sample")).unwrap();
    let map = av2.load(0).unwrap().map;
    let xml = dir.path().join("map.xml");
    write_vector_map_xml(&map, &xml).unwrap();
    let csv = dir.path().join("0.csv");
    std::fs::copy(data_dir().join("av1-sample/0.csv"), &csv).unwrap();
    let ds = Dataset::open_av1(dir.path(), &xml).unwrap();
    assert_eq!(ds.len(), 1);
    // The 7-line official sample has fewer than 20 timestamps: a clear error, not a panic.
    let err = ds.load(0).unwrap_err().to_string();
    assert!(err.contains("0.csv"), "{err}");
}

#[test]
fn members_without_a_scenario_are_listed_by_name() {
    let dir = tempfile::tempdir().unwrap();
    copy_sample(dir.path(), "s1", "abc");
    std::fs::write(dir.path().join("s1/log_map_archive_abc.json"), "{}").unwrap();
    // One level too deep, a folder with no parquet, a stray file, a hidden file (ignored).
    copy_sample(&dir.path().join("nested"), "inner", "def");
    std::fs::create_dir_all(dir.path().join("no-parquet")).unwrap();
    std::fs::write(dir.path().join("no-parquet/x.txt"), "x").unwrap();
    std::fs::write(dir.path().join("stray.csv"), "a,b").unwrap();
    std::fs::write(dir.path().join(".hidden"), "x").unwrap();
    let ds = Dataset::open(dir.path()).unwrap();
    assert_eq!(ds.entries.len(), 1);
    let names: Vec<String> = ds
        .skipped
        .iter()
        .map(|m| m.path.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["nested", "no-parquet", "stray.csv"]);
    assert!(
        ds.skipped[0].reason.contains("too deep"),
        "{:?}",
        ds.skipped[0]
    );
    let summary = ds.summary();
    assert!(
        summary.starts_with("1 scenarios, 3 member(s) skipped") && summary.contains("stray.csv"),
        "{summary}"
    );
}
