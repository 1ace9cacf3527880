// End-to-end tests of `jalmtp bench`.

use crate::common::*;

/// `bench model --model lanegcn-cpu` times LaneGCN on simulated scenarios (JSON keys as
/// JAL-MTP's); a batch larger than the data is a clear error.
#[test]
fn bench_model_times_lanegcn() {
    let o = ok(&jalmtp(&[
        "bench",
        "model",
        "--model",
        "lanegcn-cpu",
        "--batch",
        "2",
        "--reps",
        "1",
        "--train-steps",
        "1",
        "--json",
    ]));
    let v: serde_json::Value = serde_json::from_str(o.trim()).unwrap();
    assert!(v["train_step_b32_ms"].as_f64().unwrap() > 0.0, "{v}");
    assert_eq!(v["batch"], 2);
    assert!(
        v["params"].as_u64().unwrap() > 200_000,
        "the CPU preset: {v}"
    );
    let d = small_dataset(2);
    let e = err(&jalmtp(&[
        "bench",
        "model",
        "--model",
        "lanegcn-cpu",
        "--batch",
        "3",
        "--data",
        s(d.path()),
    ]));
    assert!(e.contains("fewer than --batch 3"), "{e}");
}
