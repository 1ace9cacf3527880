// End-to-end `jalmtp demo --quick`: every stage runs, every file is written, the table has a
// row of finite numbers per model; a foreign output folder is refused.

use crate::common::*;

const MODELS: [&str; 5] = ["cv", "lane-cv", "nn", "jalmtp", "jalmtp-top-k"];

#[test]
fn quick_demo_writes_everything() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("demo");
    let run = || {
        bin()
            .args(["demo", "--quick", "--seed", "5", "--out"])
            .arg(&out_dir)
            .output()
            .unwrap()
    };
    let out = run();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);

    for f in [
        "demo.json",
        "results.md",
        "results.json",
        "data/train/simulate_config.json",
        "data/val/simulate_config.json",
        "run/config.json",
        "run/metrics.csv",
        "plots/horizon.png",
        "plots/curves.png",
        "plots/calibration.png",
    ] {
        assert!(out_dir.join(f).is_file(), "{f} missing\n{stdout}\n{stderr}");
    }
    for m in MODELS {
        let p = out_dir.join(format!("predictions/{m}.jsonl"));
        let lines = std::fs::read_to_string(&p).unwrap().lines().count();
        assert_eq!(lines, 10, "{m}: one prediction per validation scenario");
    }
    let scenes = std::fs::read_dir(out_dir.join("plots"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with("scene_")
        })
        .count();
    assert_eq!(scenes, 2);
    // Training and validation sets are simulated with different seeds (so different maps).
    let train_ids: Vec<_> = std::fs::read_dir(out_dir.join("data/train"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("sim-"))
        .collect();
    assert_eq!(train_ids.len(), 40);
    assert!(train_ids.iter().all(|n| n.starts_with("sim-5-")));
    assert!(out_dir.join("data/val/sim-6-0000009").is_dir());

    // The printed table (and results.md): one row per model, eleven finite numbers each (eight
    // Argoverse metrics, top-1 ECE, top-1 Brier, collapse share).
    let md = std::fs::read_to_string(out_dir.join("results.md")).unwrap();
    for text in [stdout.as_ref(), md.as_str()] {
        for m in MODELS {
            let row = text
                .lines()
                .find(|l| l.starts_with(&format!("| {m} |")))
                .unwrap_or_else(|| panic!("no row for {m} in\n{text}"));
            let nums: Vec<f64> = row
                .split('|')
                .map(str::trim)
                .filter(|c| !c.is_empty())
                .skip(1)
                .map(|c| c.parse::<f64>().unwrap_or(f64::NAN))
                .collect();
            assert_eq!(nums.len(), 11, "{row}");
            assert!(nums.iter().all(|v| v.is_finite() && *v >= 0.0), "{row}");
        }
    }
    // results.json agrees with the table for one number.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("results.json")).unwrap())
            .unwrap();
    let rows = json["models"]["cv"]["report"]["rows"].as_array().unwrap();
    let k1 = rows
        .iter()
        .find(|r| r["k"] == 1 && r["horizon_steps"] == 30)
        .unwrap();
    let fde1 = k1["minFDE"].as_f64().unwrap();
    let cv_row = md.lines().find(|l| l.starts_with("| cv |")).unwrap();
    assert!(
        cv_row.contains(&format!("| {fde1:.3} |")),
        "{cv_row} vs {fde1}"
    );
    // The calibration table is in results.json too: cv keeps one trajectory, so p1 = 1, it is
    // always the best one and its single endpoint is "collapsed".
    let cal = &json["models"]["cv"]["report"]["calibration"];
    assert_eq!(cal["k"], 6);
    assert_eq!(cal["ece"].as_f64(), Some(0.0));
    assert_eq!(cal["collapse_share"].as_f64(), Some(1.0));
    assert_eq!(cal["bins"].as_array().map(Vec::len), Some(10));
    assert!(stdout.contains("demo finished"), "{stdout}");

    // Running again into the same demo folder replaces the previous demo.
    let again = run();
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
}

#[test]
fn foreign_output_folder_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("paper.tex"), "keep me").unwrap();
    let out = bin()
        .args(["demo", "--quick", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("not a demo folder"), "{stderr}");
    assert!(dir.path().join("paper.tex").is_file());
}
