// End-to-end tests of `jalmtp plot --data` (scene images) on the real AV2 fixtures.

use crate::common::*;
use std::path::Path;
use std::process::Output;

const DEV: &str = "av2-real-dev";
const ID: &str = "adcf7d18-000-293bdc1c";

fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// `jalmtp plot --data DATA --out OUT EXTRA...`: the scene images of a dataset.
fn scenes(data: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut a = vec!["plot", "--data", s(data), "--out", s(out)];
    a.extend(extra);
    jalmtp(&a)
}

#[test]
fn scenes_png_limit_and_size() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("scenes");
    let data = shared_data().join(DEV);
    let o = scenes(
        &data,
        &out,
        &["--limit", "3", "--width", "640", "--height", "480"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let names = files(&out);
    assert_eq!(names.len(), 3, "{names:?}");
    for n in &names {
        assert!(n.ends_with(".png"));
        let bytes = std::fs::read(out.join(n)).unwrap();
        assert!(bytes.len() > 5_000, "{n}: only {} bytes", bytes.len());
        assert_eq!(png_size(&bytes), (640, 480));
    }
}

#[test]
fn scene_svg_with_predictions_names_the_scenario() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("scenes");
    let data = shared_data().join(DEV);
    // Well-formed predictions (30 steps, K = 2) for another agent than the focal one: rejected.
    let pred = dir.path().join("p.jsonl");
    let traj: Vec<[f64; 2]> = vec![[0.0, 0.0]; 30];
    let line = serde_json::json!({
        "scenario_id": ID, "track_id": "not-the-focal-track",
        "trajectories": [traj, traj], "probabilities": [0.5, 0.5]
    });
    std::fs::write(&pred, format!("{line}\n")).unwrap();
    let o = scenes(
        &data,
        &out,
        &[
            "--scenario",
            ID,
            "--predictions",
            s(&pred),
            "--format",
            "svg",
        ],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("focal track"), "{}", stderr(&o));

    let o = scenes(&data, &out, &["--scenario", ID, "--format", "svg"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let svg = std::fs::read_to_string(out.join(format!("{ID}.svg"))).unwrap();
    assert!(svg.contains(&format!("scenario {ID}")), "title missing");
    assert!(svg.contains("minFDE n/a"));
}

#[test]
fn bad_selection_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("scenes");
    let data = shared_data().join(DEV);
    let o = scenes(&data, &out, &["--scenario", "no-such-id"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("unknown scenario id(s)"),
        "{}",
        stderr(&o)
    );
    assert!(stderr(&o).contains("no-such-id"));

    // A prediction file for scenarios that are not in the dataset.
    let pred = dir.path().join("other.jsonl");
    let line = serde_json::json!({
        "scenario_id": "elsewhere", "track_id": "1",
        "trajectories": [[[0.0, 0.0]]], "probabilities": [1.0]
    });
    std::fs::write(&pred, format!("{line}\n")).unwrap();
    let o = scenes(&data, &out, &["--predictions", s(&pred), "--limit", "2"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("no prediction for any"),
        "{}",
        stderr(&o)
    );

    // An empty dataset folder.
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let o = scenes(&empty, &out, &[]);
    assert!(!o.status.success());
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
}
