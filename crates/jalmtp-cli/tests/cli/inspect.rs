// End-to-end tests of `jalmtp inspect` on the real samples.

use crate::common::*;

#[test]
fn inspect_one_scenario_folder() {
    let dir = data("av2-sample");
    let entry = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .find(|e| e.path().is_dir())
        .unwrap()
        .path();
    let (ok, out, err) = outcome(&["inspect", entry.to_str().unwrap()]);
    assert!(ok, "{err}");
    for key in [
        "scenario ",
        "city ",
        "steps      50 observed / 110 total",
        "focal ",
        "lanes ",
        "proposals ",
    ] {
        assert!(out.contains(key), "missing {key:?} in\n{out}");
    }
    assert!(out.contains("vehicle"), "{out}");
}

#[test]
fn inspect_a_dataset_lists_every_scenario_and_totals() {
    let (ok, out, err) = outcome(&["inspect", &data("av2-real-dev")]);
    assert!(ok, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert!(lines[0].contains("88 scenarios"), "{}", lines[0]);
    assert_eq!(
        lines.iter().filter(|l| l.contains("20/50 steps")).count(),
        88
    );
    let total = lines.last().unwrap();
    assert!(
        total.starts_with("total: 88 scenarios") && total.contains("0 failed"),
        "{total}"
    );
}

#[test]
fn inspect_reports_bad_paths_and_missing_maps() {
    let (ok, _, err) = outcome(&["inspect", "/nonexistent/scenario"]);
    assert!(!ok);
    assert!(err.contains("/nonexistent/scenario"), "{err}");
    let (ok, _, err) = outcome(&["inspect", &data("av1-sample/0.csv")]);
    assert!(!ok);
    assert!(err.contains("--av1-map"), "{err}");
}
