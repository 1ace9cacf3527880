// End-to-end test of `--device wgpu` (cargo feature `wgpu`; CI runs it on Mesa's software
// Vulkan driver, lavapipe): a tiny `train` -> `predict` -> `eval` on the device, and the same
// checkpoint predicting on the CPU within float rounding of the device's forecasts.

use crate::common::*;
use crate::train::{simulated, train};
use std::fs;

/// The forecasts of a predictions file, every coordinate in file order.
fn coordinates(path: &std::path::Path) -> Vec<f64> {
    let text = fs::read_to_string(path).unwrap();
    let mut out = Vec::new();
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        for traj in v["trajectories"].as_array().unwrap() {
            for p in traj.as_array().unwrap() {
                out.extend(p.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()));
            }
        }
    }
    out
}

#[test]
fn train_predict_eval_on_wgpu() {
    let (d, data, cfg) = simulated("8", "2");
    let run = d.path().join("run");
    let o = train(
        &[&data],
        &run,
        &cfg,
        &["--epochs", "1", "--max-steps", "2", "--device", "wgpu"],
    );
    let log = stderr(&o);
    assert!(o.status.success(), "{log}");
    assert!(log.contains("training on wgpu, 1 parts per batch"), "{log}");

    let (on_gpu, on_cpu) = (d.path().join("gpu.jsonl"), d.path().join("cpu.jsonl"));
    for (out, device) in [(&on_gpu, "wgpu"), (&on_cpu, "cpu")] {
        let mut a = predict_args(s(&run), &data, out);
        a.extend(["--k", "2", "--device", device]);
        ok(&jalmtp(&a));
    }
    let (g, c) = (coordinates(&on_gpu), coordinates(&on_cpu));
    assert_eq!(
        g.len(),
        8 * 2 * 30 * 2,
        "8 scenarios x 2 forecasts x 30 steps"
    );
    // Map-frame metres: float rounding of the two backends, far below a centimetre.
    let worst = g
        .iter()
        .zip(&c)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(worst < 1e-2, "wgpu vs cpu forecasts differ by {worst} m");

    let report = ok(&jalmtp(&[
        "eval",
        "--data",
        s(&data),
        "--predictions",
        s(&on_gpu),
    ]));
    assert!(report.contains("minFDE"), "{report}");
}
