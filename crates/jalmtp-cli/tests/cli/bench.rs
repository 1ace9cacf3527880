// End-to-end tests of `jalmtp bench model`: the table, the thread scaling and LaneGCN.

use crate::common::*;

/// The smallest benchmark: batches of 2, one repetition, one training step.
const QUICK: [&str; 6] = ["--batch", "2", "--reps", "1", "--train-steps", "1"];

/// `jalmtp bench model` plus `flags`.
fn bench_model<'a>(flags: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec!["bench", "model"];
    a.extend_from_slice(flags);
    a
}

/// `jalmtp bench model --model lanegcn-cpu` plus `flags`.
fn lanegcn<'a>(flags: &[&'a str]) -> Vec<&'a str> {
    bench_model(&[&["--model", "lanegcn-cpu"], flags].concat())
}

/// `--threads 2` prints the benchmark and the scaling at 1 and 2 threads, each run in a process
/// of its own with one part per thread; `--json` is one object for the threads asked.
#[test]
fn bench_model_prints_the_scaling() {
    let mut tiny = bench_model(&["--hidden", "4"]);
    tiny.extend(QUICK);
    let mut a = tiny.clone();
    a.extend(["--threads", "2"]);
    let out = ok(&jalmtp(&a));
    assert!(out.contains("cpu, 2 threads, 2 parts"), "{out}");
    assert!(out.contains("| threads | parts | train step ms"), "{out}");
    let rows: Vec<&str> = out
        .lines()
        .filter(|l| l.starts_with("| 1 | 1 |") || l.starts_with("| 2 | 2 |"))
        .collect();
    assert_eq!(rows.len(), 2, "{out}");
    assert!(rows[0].contains("1.00x"), "{out}");

    let mut a = tiny;
    a.extend(["--threads", "1", "--json", "--parts", "2"]);
    let json: serde_json::Value = serde_json::from_str(ok(&jalmtp(&a)).trim()).unwrap();
    assert_eq!(
        (json["threads"].as_u64(), json["parts"].as_u64()),
        (Some(1), Some(2))
    );
    assert_eq!(json["device"], "cpu");
    assert!(json["train_scenarios_per_s"].as_f64().unwrap() > 0.0);
}

/// `bench model --model lanegcn-cpu` times LaneGCN on simulated scenarios (JSON keys as
/// JAL-MTP's, its device and protocol among them); a batch larger than the data and
/// JAL-MTP's `--parts` are clear errors.
#[test]
fn bench_model_times_lanegcn() {
    let mut a = lanegcn(&QUICK);
    a.push("--json");
    let o = ok(&jalmtp(&a));
    let v: serde_json::Value = serde_json::from_str(o.trim()).unwrap();
    assert!(v["train_step_b32_ms"].as_f64().unwrap() > 0.0, "{v}");
    assert_eq!(v["batch"], 2);
    assert_eq!(
        (&v["device"], &v["protocol"], &v["parts"]),
        (&"cpu".into(), &"av1".into(), &1.into()),
        "{v}"
    );
    assert!(
        v["params"].as_u64().unwrap() > 200_000,
        "the CPU preset: {v}"
    );
    let d = small_dataset(2);
    let e = err(&jalmtp(&lanegcn(&["--batch", "3", "--data", s(d.path())])));
    assert!(e.contains("fewer than --batch 3"), "{e}");
    let e = err(&jalmtp(&lanegcn(&["--parts", "2"])));
    assert!(e.contains("LaneGCN computes each batch"), "{e}");
}
