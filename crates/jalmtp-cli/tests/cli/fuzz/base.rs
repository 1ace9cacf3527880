// The base inputs of the fuzz campaign: good files of every input kind that the mutations
// start from.

use std::fs;
use std::path::{Path, PathBuf};

use crate::common::*;

use super::file_name;

/// The good inputs every case starts from, in one temporary folder.
pub(super) struct Base {
    _dir: tempfile::TempDir,
    pub(super) root: PathBuf,
    /// A dataset of 3 real scenarios (never mutated).
    pub(super) data: PathBuf,
    /// Its first member folder, scenario parquet and map.
    pub(super) member: PathBuf,
    pub(super) scenario: PathBuf,
    pub(super) map: PathBuf,
    pub(super) av1_csv: PathBuf,
    pub(super) av1_xml: PathBuf,
    pub(super) submission: PathBuf,
    pub(super) jsonl: PathBuf,
    /// A trained checkpoint folder (tiny network, one step), or None when training failed.
    pub(super) checkpoint: PathBuf,
    pub(super) tiny_config: PathBuf,
}

/// The tiny training config: every section partial, the lengths the protocol's (av1).
const TINY: &str = r#"{
  "model": {"hidden": 8, "max_agents": 4, "max_lanes": 2, "modes": 2, "lane_nodes": 20},
  "training": {"batch_size": 2, "seed": 5, "prefetch": false}
}"#;

/// The tiny config with `edit` applied, as JSON text.
pub(super) fn tiny_config_text(edit: &dyn Fn(&mut serde_json::Value)) -> String {
    let mut v: serde_json::Value = serde_json::from_str(TINY).unwrap();
    edit(&mut v);
    v.to_string()
}

/// Builds the base inputs: a 3-scenario dataset, an AV1 CSV/XML pair, predictions in both
/// formats and a one-step checkpoint, each checked good by the binary.
pub(super) fn base() -> Base {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().to_path_buf();
    let small = small_dataset(3);
    let data = root.join("data");
    copy_dir(small.path(), &data);
    let mut members: Vec<PathBuf> = fs::read_dir(&data)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    members.sort();
    let member = members[0].clone();
    let find = |pre: &str| {
        fs::read_dir(&member)
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| file_name(p).starts_with(pre))
            .unwrap()
    };
    let scenario = find("scenario_");
    let map = find("log_map_archive_");
    // AV1: a 50-step sequence (the sample CSV has 2 steps, too few for the 20 observed
    // ones) on an XML written from the AV2 log map, the agent driving along its first lane.
    let av1_xml = root.join("map.xml");
    let vm = jalmtp_data::formats::av2_map::read_log_map(&map).unwrap();
    jalmtp_data::formats::av1_xml::write_vector_map_xml(&vm, &av1_xml).unwrap();
    let origin = vm.lanes[0].centerline[0];
    let mut csv = String::from("TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME\n");
    for t in 0..50 {
        let ts = 315_969_629.0 + 0.1 * f64::from(t);
        for (id, role, dy) in [("a", "AGENT", 0.0), ("b", "OTHERS", 3.5), ("c", "AV", -3.5)] {
            csv.push_str(&format!(
                "{ts:.2},{id},{role},{:.3},{:.3},PIT\n",
                origin[0] + 0.8 * f64::from(t),
                origin[1] + dy
            ));
        }
    }
    let av1_csv = root.join("av1.csv");
    fs::write(&av1_csv, csv).unwrap();
    // The base inputs are good: every must-fail case then fails for its own defect.
    ok(&jalmtp(&["inspect", s(&av1_csv), "--av1-map", s(&av1_xml)]));
    ok(&jalmtp(&["inspect", s(&data)]));
    let submission = root.join("sub.parquet");
    let jsonl = root.join("pred.jsonl");
    for out in [&submission, &jsonl] {
        ok(&jalmtp(&predict_args("lane-cv", &data, out)));
    }
    let tiny_config = root.join("tiny.json");
    fs::write(&tiny_config, tiny_config_text(&|_| {})).unwrap();
    let run = root.join("run");
    ok(&jalmtp(&[
        "train",
        "--data",
        s(&data),
        "--val",
        s(&data),
        "--out",
        s(&run),
        "--config",
        s(&tiny_config),
        "--max-steps",
        "1",
        "--threads",
        "2",
    ]));
    let checkpoint = run.join("last");
    assert!(checkpoint.join("model.safetensors").is_file());
    Base {
        _dir: dir,
        root,
        data,
        member,
        scenario,
        map,
        av1_csv,
        av1_xml,
        submission,
        jsonl,
        checkpoint,
        tiny_config,
    }
}

/// Recursive copy of folder `src` to `dst`.
pub(super) fn copy_dir(src: &Path, dst: &Path) {
    fs::create_dir_all(dst).unwrap();
    for e in fs::read_dir(src).unwrap() {
        let p = e.unwrap().path();
        let to = dst.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_dir(&p, &to);
        } else {
            fs::copy(&p, &to).unwrap();
        }
    }
}

/// A fresh one-scenario dataset under `root/name` (a copy of the base member); returns
/// (dataset folder, member folder).
pub(super) fn one_member(b: &Base, name: &str) -> (PathBuf, PathBuf) {
    let ds = b.root.join(name);
    let _ = fs::remove_dir_all(&ds);
    let m = ds.join(file_name(&b.member));
    copy_dir(&b.member, &m);
    (ds, m)
}
