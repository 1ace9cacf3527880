// End-to-end `jalmtp simulate`: writes the AV2 layout, reproducible, bad input is an error.

use crate::common::*;

#[test]
fn simulate_writes_av2_layout() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args(["simulate", "--out"])
        .arg(dir.path())
        .args([
            "--scenarios",
            "3",
            "--seed",
            "4",
            "--obs",
            "20",
            "--fut",
            "30",
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("wrote 3 scenarios"), "{text}");
    let id = "sim-4-0000002";
    assert!(
        dir.path()
            .join(id)
            .join(format!("scenario_{id}.parquet"))
            .is_file()
    );
    assert!(
        dir.path()
            .join(id)
            .join(format!("log_map_archive_{id}.json"))
            .is_file()
    );
    assert!(dir.path().join("simulate_config.json").is_file());
}

#[test]
fn simulate_rejects_bad_config() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("c.json");
    let out = dir.path().join("o");
    for (text, want) in [
        (
            r#"{"map": {"lanes_per_direction": [1, 9]}}"#,
            "lanes_per_direction",
        ),
        ("{not json", "c.json"),
    ] {
        std::fs::write(&cfg, text).unwrap();
        let e = err(&jalmtp(&[
            "simulate",
            "--out",
            s(&out),
            "--config",
            s(&cfg),
        ]));
        assert!(e.contains(want), "{text}: {e}");
    }
}

/// `--protocol` sets the window; lengths by hand and a config file's lengths conflict with it.
#[test]
fn the_protocol_and_hand_set_lengths_exclude_each_other() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    // `jalmtp simulate --out OUT --protocol av2 ... --quiet` with the flags `between`.
    let av2 = |between: &[&str]| {
        let mut a = vec!["simulate", "--out", s(&out), "--protocol", "av2"];
        a.extend_from_slice(between);
        a.push("--quiet");
        outcome(&a)
    };
    let (good, _, e) = av2(&["--obs", "20"]);
    assert!(
        !good && e.contains("--protocol") && e.contains("--obs"),
        "{e}"
    );
    let cfg = dir.path().join("c.json");
    std::fs::write(&cfg, r#"{"num_future": 30}"#).unwrap();
    let (good, _, e) = av2(&["--config", s(&cfg)]);
    assert!(
        !good && e.contains("num_future") && e.contains("--protocol av2"),
        "{e}"
    );
    let (good, _, e) = outcome(&["simulate", "--out", s(&out), "--protocol", "av3"]);
    assert!(!good && e.contains("av3"), "{e}");
}
