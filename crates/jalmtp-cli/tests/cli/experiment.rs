// End-to-end `jalmtp experiment paper --quick`: every configuration is trained and scored, the
// three tables and the six claims are written with the paper's numbers beside ours, the
// figures exist; a second call trains nothing, a removed score is redone from its checkpoint
// with the same numbers, a folder made before LaneGCN is extended with it, and a folder of
// other settings or of someone else is refused.

use crate::common::*;

/// Configurations of the three tables (the quick run trains each twice).
const CONFIGS: [&str; 11] = [
    "full",
    "gru-ed",
    "la-window",
    "la-rla",
    "rla-s2l",
    "la-mtpla",
    "la-lapred",
    "la-overall",
    "la-wimp",
    "social-gat",
    "lanegcn",
];

#[test]
fn quick_paper_experiment_writes_tables_claims_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    let args = ["experiment", "paper", "--quick", "--out", s(&out)];
    let first = ok(&jalmtp(&args));
    assert!(
        first.contains("22 run(s) trained, 0 found finished"),
        "{first}"
    );

    for f in [
        "experiment.json",
        "results.md",
        "results.json",
        "data/train.done",
        "data/test.done",
        "baselines/nn.json",
        "plots/horizon.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    for c in CONFIGS {
        for seed in 0..2 {
            assert!(
                out.join(format!("runs/{c}/seed-{seed}/scores.json"))
                    .is_file(),
                "{c}"
            );
            let png = out.join(format!("plots/curves/{c}-seed-{seed}.png"));
            let (w, h) = png_size(&std::fs::read(&png).unwrap());
            assert!(w > 100 && h > 100, "{c}: {w}x{h}");
        }
    }
    // Test, validation and training sets are simulations from different seeds.
    let ids = |split: &str| -> Vec<String> {
        std::fs::read_dir(out.join("data").join(split))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with("sim-"))
            .collect()
    };
    assert!(ids("train").iter().all(|n| n.starts_with("sim-0-")));
    assert!(ids("test").iter().all(|n| n.starts_with("sim-2-")));
    assert_eq!(ids("test").len(), 10);

    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    for heading in ["## Table I:", "## Table II:", "## Table III:", "## Claims"] {
        assert!(md.contains(heading), "{heading} missing in\n{md}");
    }
    // Our number (mean ± spread over 2 seeds) beside the paper's in every implemented cell.
    let gru = md
        .lines()
        .find(|l| l.starts_with("| none (GRU ED)"))
        .unwrap();
    assert_eq!(gru.matches(" ± ").count(), 5, "{gru}");
    assert!(gru.contains("(1.71)") && gru.contains("(2.40)"), "{gru}");
    assert!(md.lines().any(|l| l.starts_with("| LA-WIMP (WIMP-style")));
    assert!(md.contains("| TPCN (not implemented here: its voxel branch needs sparse convolutions, which burn lacks) | not implemented (2.95)"));
    let lanegcn = md.lines().find(|l| l.starts_with("| LaneGCN (")).unwrap();
    assert_eq!(lanegcn.matches(" ± ").count(), 5, "{lanegcn}");
    assert!(lanegcn.contains("(1.08)"), "{lanegcn}");
    assert!(
        md.lines()
            .any(|l| l.starts_with("| nn (non-learned baseline"))
    );
    assert!(md.contains("NMS 2 m scored by cluster mass (`nms-clusters`, jalmtp's default)"));
    // Every claim is decided from two seeds: none is left "not run".
    let claims: Vec<&str> = md.lines().filter(|l| l.starts_with("- **")).collect();
    assert_eq!(claims.len(), 6, "{md}");
    assert!(
        claims
            .iter()
            .any(|c| c.contains("similar performance to the GNN-based models")),
        "{md}"
    );
    for c in &claims {
        assert!(
            c.starts_with("- **holds**")
                || c.starts_with("- **does not hold**")
                || c.starts_with("- **not resolved**"),
            "{c}"
        );
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    assert_eq!(json["claims"].as_array().unwrap().len(), 6);
    let full = &json["configs"]["full"]["summary"]["min_fde6"];
    assert!(
        full["mean"].as_f64().unwrap().is_finite() && full["n"] == 2,
        "{full}"
    );

    // A second call finds everything finished and writes the same tables.
    let again = ok(&jalmtp(&args));
    assert!(
        again.contains("0 run(s) trained, 22 found finished"),
        "{again}"
    );
    assert_eq!(std::fs::read_to_string(out.join("results.md")).unwrap(), md);

    // A run whose score is gone is picked up from its checkpoint, not retrained, and scores
    // the same.
    let scores = out.join("runs/gru-ed/seed-1/scores.json");
    let before: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&scores).unwrap()).unwrap();
    std::fs::remove_file(&scores).unwrap();
    let third = ok(&jalmtp(&args));
    assert!(
        third.contains("1 run(s) trained, 21 found finished"),
        "{third}"
    );
    let after: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&scores).unwrap()).unwrap();
    assert_eq!(before["top_k"], after["top_k"]);
    assert_eq!(before["steps"], after["steps"]);

    // A folder made before LaneGCN (its settings have no `lanegcn` part) is extended with it:
    // the other runs are kept, LaneGCN's are trained.
    let marker = out.join("experiment.json");
    let mut plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&marker).unwrap()).unwrap();
    plan["settings"].as_object_mut().unwrap().remove("lanegcn");
    std::fs::write(&marker, plan.to_string()).unwrap();
    std::fs::remove_dir_all(out.join("runs/lanegcn")).unwrap();
    let fourth = ok(&jalmtp(&args));
    assert!(
        fourth.contains("2 run(s) trained, 20 found finished"),
        "{fourth}"
    );
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&marker).unwrap()).unwrap();
    assert!(
        plan["settings"]["lanegcn"]["model"]["network"] == "lanegcn",
        "{plan}"
    );

    // Other settings on the same folder are refused, naming the difference.
    let e = err(&jalmtp(&[
        "experiment",
        "paper",
        "--quick",
        "--test-scenarios",
        "11",
        "--out",
        s(&out),
    ]));
    assert!(
        e.contains("other settings") && e.contains("test_scenarios"),
        "{e}"
    );
}

#[test]
fn paper_experiment_refuses_bad_flags_and_foreign_folders() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("thesis.tex"), "x").unwrap();
    let e = err(&jalmtp(&[
        "experiment",
        "paper",
        "--quick",
        "--out",
        s(dir.path()),
    ]));
    assert!(e.contains("not an experiment folder"), "{e}");
    assert!(dir.path().join("thesis.tex").is_file());
    let out = dir.path().join("new");
    // `jalmtp experiment paper FLAGS --out NEW`, which must fail; its stderr.
    let refused = |flags: &str| {
        let mut a = vec!["experiment", "paper"];
        a.extend(words(flags));
        a.extend(["--out", s(&out)]);
        err(&jalmtp(&a))
    };
    let e = refused("--table 4");
    assert!(e.contains("--table 4"), "{e}");
    let e = refused("--seeds 0");
    assert!(e.contains("seeds"), "{e}");
    let e = refused("--steps-per-model 3 --minutes-per-model 1");
    assert!(e.contains("cannot be used with"), "{e}");
    let e = refused("--test /no/such");
    assert!(e.contains("--test /no/such"), "{e}");
    assert!(!out.exists(), "nothing written for refused flags");
}
