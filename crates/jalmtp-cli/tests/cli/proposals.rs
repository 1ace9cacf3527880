// End-to-end tests of `jalmtp proposals` on the real av2-real-dev scenarios.

use crate::common::*;

#[test]
fn proposals_are_json_lines_in_dataset_order_on_stdout_and_in_a_file() {
    let dir = data("av2-real-dev");
    let out = jalmtp(&["proposals", "--data", &dir]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let mut ids = Vec::new();
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        ids.push(v["scenario_id"].as_str().unwrap().to_string());
        assert!(v["focal_track_id"].is_string());
        assert!(v["virtual"].is_boolean());
        let props = v["proposals"].as_array().unwrap();
        assert!((1..=6).contains(&props.len()));
        for p in props {
            let pts = p.as_array().unwrap();
            assert_eq!(pts.len(), 50);
            assert!(pts[0][0].as_f64().unwrap().is_finite() && pts[0][1].is_f64());
        }
    }
    assert_eq!(ids.len(), 88);
    let mut sorted = ids.clone();
    sorted.sort();
    assert_eq!(ids, sorted, "dataset order (entries sorted by id)");

    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("p.jsonl");
    let out = jalmtp(&[
        "proposals",
        "--data",
        &dir,
        "--out",
        file.to_str().unwrap(),
        "--max-proposals",
        "2",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.stdout.is_empty());
    let written = std::fs::read_to_string(&file).unwrap();
    assert_eq!(written.lines().count(), 88);
    for (a, b) in written.lines().zip(text.lines()) {
        let a: serde_json::Value = serde_json::from_str(a).unwrap();
        let b: serde_json::Value = serde_json::from_str(b).unwrap();
        assert_eq!(a["scenario_id"], b["scenario_id"]);
        assert!(a["proposals"].as_array().unwrap().len() <= 2);
        // Proposals are ranked: the best two of six are the first two.
        assert_eq!(a["proposals"][0], b["proposals"][0]);
    }
}

#[test]
fn proposals_name_the_bad_path() {
    let out = jalmtp(&["proposals", "--data", "/nonexistent/dir"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/dir"), "{err}");
}
