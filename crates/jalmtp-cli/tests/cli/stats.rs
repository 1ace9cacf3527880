// End-to-end `jalmtp stats` (and `simulate --preset`): one column per dataset, distances to
// the first, JSON, histograms, bad input named.

use crate::common::*;

fn simulate(out: &std::path::Path, preset: &str, n: &str) {
    ok(&jalmtp(&[
        "simulate",
        "--out",
        s(out),
        "--scenarios",
        n,
        "--seed",
        "3",
        "--preset",
        preset,
        "--quiet",
    ]));
}

/// The mean of statistic `key` for dataset `d` in `stats --json` output.
fn mean(doc: &serde_json::Value, key: &str, d: usize) -> f64 {
    let row = doc["statistics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["key"] == key)
        .unwrap_or_else(|| panic!("no statistic {key}"));
    row["summaries"][d]["mean"]
        .as_f64()
        .unwrap_or_else(|| panic!("{key}: no mean for dataset {d}"))
}

#[test]
fn stats_compares_real_and_simulated_sets() {
    let real = small_dataset(4);
    let tmp = tempfile::tempdir().unwrap();
    let sim = tmp.path().join("sim");
    simulate(&sim, "default", "4");
    let av2 = tmp.path().join("av2");
    simulate(&av2, "av2", "4");

    let table = ok(&jalmtp(&[
        "stats",
        "--data",
        s(real.path()),
        "--data",
        s(&sim),
        "--name",
        "real",
        "--name",
        "sim",
    ]));
    let head = table.lines().next().unwrap();
    assert!(
        head.contains("| real |") && head.contains("W1 sim") && head.contains("KS sim"),
        "{head}"
    );
    assert!(table.contains("| scenarios | 4 | 4 |"), "{table}");
    assert!(table.contains("constant-velocity FDE at 3 s"), "{table}");

    let plots = tmp.path().join("plots");
    let out = jalmtp(&[
        "stats",
        "--data",
        s(real.path()),
        "--data",
        s(&sim),
        "--data",
        s(&av2),
        "--json",
        "--plot",
        s(&plots),
    ]);
    let doc: serde_json::Value = serde_json::from_str(&ok(&out)).unwrap();
    assert_eq!(doc["datasets"].as_array().unwrap().len(), 3);
    let rows = doc["statistics"].as_array().unwrap();
    assert!(rows.len() > 20);
    // Three columns, two distances (each later set against the first).
    let speed = rows.iter().find(|r| r["key"] == "focal_speed").unwrap();
    assert_eq!(speed["summaries"].as_array().unwrap().len(), 3);
    assert_eq!(speed["wasserstein1"].as_array().unwrap().len(), 2);
    let ks = speed["ks"][0].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&ks), "{ks}");
    // Each set's own horizon: the real sets and both presets are 20 + 30 steps.
    for d in 0..3 {
        assert_eq!(mean(&doc, "observed_steps", d), 20.0);
        assert_eq!(mean(&doc, "future_steps", d), 30.0);
    }
    // Real scenes are dense; the av2 preset is denser than the default.
    assert!(mean(&doc, "tracks", 0) > 50.0);
    assert!(mean(&doc, "tracks", 2) > mean(&doc, "tracks", 1));
    let png = std::fs::read(plots.join("focal_speed.png")).unwrap();
    assert_eq!(png_size(&png), (800, 500));
    assert!(plots.join("turning.png").is_file());
}

#[test]
fn stats_rejects_bad_input() {
    let e = err(&jalmtp(&["stats", "--data", "/no/such/dataset"]));
    assert!(e.contains("/no/such/dataset"), "{e}");
    let real = small_dataset(1);
    let e = err(&jalmtp(&[
        "stats",
        "--data",
        s(real.path()),
        "--name",
        "a",
        "--name",
        "b",
    ]));
    assert!(e.contains("--name"), "{e}");
    let e = err(&jalmtp(&["stats"]));
    assert!(e.contains("--data"), "{e}");
    let e = err(&jalmtp(&[
        "simulate", "--out", "/tmp/x", "--preset", "av3", "--quiet",
    ]));
    assert!(e.contains("av3") && e.contains("av2"), "{e}");
}
