// End-to-end tests of `jalmtp train` through the binary: argument and config errors, and a
// tiny training run on simulated data with an exact resume.

use crate::common::*;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A tiny network and batch so a few steps take well under a second (the lengths are the
/// default protocol's, av1; every section is partial).
const TINY: &str = r#"{
  "model": {"hidden": 8, "max_agents": 4, "max_lanes": 2, "modes": 2, "lane_nodes": 20},
  "training": {"batch_size": 4, "seed": 5, "prefetch": true}
}"#;

pub(crate) fn tiny_config(dir: &Path) -> PathBuf {
    let path = dir.join("tiny.json");
    fs::write(&path, TINY).unwrap();
    path
}

/// A temporary folder with `scenarios` simulated scenarios of seed `seed` in `sim/` and the
/// tiny config: the folder, the data and the config.
pub(crate) fn simulated(scenarios: &str, seed: &str) -> (tempfile::TempDir, PathBuf, PathBuf) {
    let d = tempfile::tempdir().unwrap();
    let data = d.path().join("sim");
    simulate(&data, scenarios, seed);
    let cfg = tiny_config(d.path());
    (d, data, cfg)
}

/// `jalmtp train --data DATA --val DATA --out RUN` plus `extra` flags; the failure's stderr.
fn train_fails(data: &Path, run: &Path, extra: &[&str]) -> String {
    let mut a = vec![
        "train",
        "--data",
        s(data),
        "--val",
        s(data),
        "--out",
        s(run),
    ];
    a.extend_from_slice(extra);
    err(&jalmtp(&a))
}

#[test]
fn resume_without_a_run_is_a_clear_error() {
    let d = tempfile::tempdir().unwrap();
    let e = train_fails(d.path(), &d.path().join("run"), &["--resume"]);
    assert!(e.contains("nothing to resume"), "{e}");
}

#[test]
fn missing_data_folder_is_named() {
    let d = tempfile::tempdir().unwrap();
    let missing = d.path().join("no-such-data");
    let e = train_fails(&missing, &d.path().join("run"), &["--epochs", "1"]);
    assert!(e.contains("--data") && e.contains("no-such-data"), "{e}");
}

#[test]
fn malformed_and_inconsistent_configs_are_named() {
    let d = tempfile::tempdir().unwrap();
    let bad = d.path().join("bad.json");
    let run = d.path().join("run");
    for (text, want) in [
        ("{\"training\": {\"batch_size\": }", "bad.json"),
        (
            r#"{"model": {"obs_len": 10}}"#,
            "model.obs_len is not set by hand: it follows from protocol",
        ),
        (
            r#"{"features": {"max_agents": 3}}"#,
            "features.max_agents is not set by hand: it follows from model.max_agents",
        ),
        (r#"{"protocol": "av9"}"#, "av9"),
        (r#"{"training": {"batch_sise": 3}}"#, "batch_sise"),
    ] {
        fs::write(&bad, text).unwrap();
        let e = train_fails(d.path(), &run, &["--config", s(&bad)]);
        assert!(e.contains(want), "{text}: {e}");
    }
}

/// Simulates a small dataset, trains 2 steps, resumes to 4, and checks the run folder.
/// Needs the simulator, the readers and the feature extraction from `main`.
#[test]
fn trains_on_simulated_data_and_resumes() {
    let (d, data, cfg) = simulated("8", "1");
    let run = d.path().join("run");
    let steps = |n: &'static str, resume: bool| {
        let mut a = vec!["--epochs", "1", "--max-steps", n, "--threads", "2"];
        if resume {
            a.push("--resume");
        }
        train(&[&data], &run, &cfg, &a)
    };
    let step_in_state = || last_state(&run)["step"].clone();
    ok(&steps("1", false));
    assert_eq!(step_in_state(), 1);
    // Starting again into the same folder without --resume is refused.
    assert!(err(&steps("1", false)).contains("--resume"));
    ok(&steps("2", true));
    assert_eq!(step_in_state(), 2);
    let csv = fs::read_to_string(run.join("metrics.csv")).unwrap();
    assert!(csv.starts_with("epoch,step,train_loss,train_loss_reg,train_loss_lane,train_loss_traj,train_loss_wp,lr,val_min_ade1,val_min_fde1,val_min_ade6,val_min_fde6,val_mr6,val_brier_min_fde6,seconds\n"));
    assert_eq!(csv.lines().count(), 3);
    assert!(run.join("config.json").is_file());
    assert!(run.join("best/model.safetensors").is_file());
    assert!(run.join("metrics.jsonl").is_file());
}

/// The run's `last/state.json`.
pub(crate) fn last_state(run: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(run.join("last/state.json")).unwrap()).unwrap()
}

pub(crate) fn simulate(out: &Path, n: &str, seed: &str) {
    simulate_with(out, &["--scenarios", n, "--seed", seed]);
}

/// `jalmtp simulate --out OUT` plus `flags`, which must succeed.
pub(crate) fn simulate_with(out: &Path, flags: &[&str]) {
    let mut a = vec!["simulate", "--out", s(out)];
    a.extend_from_slice(flags);
    let o = jalmtp(&a);
    assert!(o.status.success(), "simulate failed: {}", stderr(&o));
}

/// `jalmtp train` with the tiny config on `data` into `run`, plus `extra` flags.
pub(crate) fn train(
    data: &[&Path],
    run: &Path,
    cfg: &Path,
    extra: &[&str],
) -> std::process::Output {
    let mut a: Vec<String> = vec!["train".into()];
    for d in data {
        a.push("--data".into());
        a.push(s(d).into());
    }
    for x in ["--val", s(data[0]), "--out", s(run), "--config", s(cfg)] {
        a.push(x.into());
    }
    a.extend(extra.iter().map(|x| x.to_string()));
    Command::new(env!("CARGO_BIN_EXE_jalmtp"))
        .args(&a)
        .output()
        .unwrap()
}

/// A given number of batch parts gives the same weights bit for bit on 1 and 2 threads; a run
/// without `--parts` takes the machine's (one per thread), its `config.json` records the
/// number, and a run resumed on another thread count keeps it and ends where an uninterrupted
/// one does (a `--parts` that disagrees with the run's is refused).
#[test]
fn weights_do_not_depend_on_the_thread_count_and_resume_across_them() {
    let (d, data, cfg) = simulated("8", "3");
    let weights = |run: &Path| fs::read(run.join("last/model.safetensors")).unwrap();
    let (one, two, split) = (
        d.path().join("one"),
        d.path().join("two"),
        d.path().join("split"),
    );
    let parts = |run: &Path| -> serde_json::Value {
        let text = fs::read_to_string(run.join("config.json")).unwrap();
        serde_json::from_str::<serde_json::Value>(&text).unwrap()["training"]["parts"].clone()
    };
    // `jalmtp train` on the data into `run` with the flags `args` (split at spaces).
    let train_with =
        |run: &Path, args: &str| train(&[&data], run, &cfg, &args.split(' ').collect::<Vec<_>>());
    let trained = |run: &Path, args: &str| {
        let o = train_with(run, args);
        assert!(o.status.success(), "{}", stderr(&o));
        o
    };
    for (run, threads) in [(&one, "1"), (&two, "2")] {
        trained(
            run,
            &format!("--max-steps 4 --epochs 2 --threads {threads} --parts 2"),
        );
        assert_eq!(parts(run), 2);
    }
    assert!(
        weights(&one) == weights(&two),
        "1 vs 2 threads: weights differ"
    );
    trained(&split, "--max-steps 2 --epochs 2 --threads 2");
    assert_eq!(parts(&split), 2, "the machine's: one part per thread");
    let e = err(&train_with(
        &split,
        "--max-steps 4 --epochs 2 --resume --parts 3",
    ));
    assert!(
        e.contains("--parts 3: the run was started with 2 parts"),
        "{e}"
    );
    trained(&split, "--max-steps 4 --epochs 2 --threads 1 --resume");
    assert!(
        weights(&split) == weights(&one),
        "resumed on 1 thread after 2: weights differ"
    );
    assert_eq!(parts(&split), 2, "the resumed run keeps its parts");
    let single = d.path().join("single");
    let o = trained(&single, "--max-steps 1 --epochs 1 --threads 1");
    assert_eq!(parts(&single), 1, "one thread: one part");
    assert!(
        stderr(&o).contains("training on cpu, 1 parts per batch"),
        "{}",
        stderr(&o)
    );
    assert!(
        stderr(&o).contains("first step (batch 1) done"),
        "{}",
        stderr(&o)
    );
}

/// A device this build cannot run, an unknown one and zero parts fail before any data is read,
/// saying why.
#[test]
fn device_and_parts_errors_are_clear() {
    let d = tempfile::tempdir().unwrap();
    let run = d.path().join("run");
    let mut cases = vec![
        (&["--device", "tpu"][..], "unknown device `tpu`"),
        (&["--device", "cuda:0,cuda:1"][..], "one device at a time"),
        (&["--parts", "0"][..], "--parts must be >= 1"),
    ];
    if cfg!(not(feature = "wgpu")) {
        cases.push((&["--device", "wgpu"][..], "build with `--features wgpu`"));
    }
    if cfg!(not(feature = "cuda")) {
        cases.push((&["--device", "cuda:1"][..], "build with `--features cuda`"));
    }
    for (flags, want) in cases {
        let mut a = vec!["--epochs", "1"];
        a.extend_from_slice(flags);
        let e = train_fails(d.path(), &run, &a);
        assert!(e.contains(want), "{flags:?}: {e}");
        assert!(!run.exists(), "{flags:?}: nothing written");
    }
}

/// `--init` starts a new run from another run's weights (and its config); a `--config` whose
/// network does not fit them is refused naming the field. Several `--data` folders train on
/// their union; the same folder twice is refused.
#[test]
fn init_from_a_run_and_train_on_several_folders() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    simulate(&a, "4", "5");
    simulate(&b, "4", "6");
    let cfg = tiny_config(d.path());
    let first = d.path().join("first");
    let o = train(
        &[&a, &b],
        &first,
        &cfg,
        &["--max-steps", "2", "--epochs", "1"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let m: serde_json::Value = serde_json::from_str(
        fs::read_to_string(first.join("metrics.jsonl"))
            .unwrap()
            .lines()
            .last()
            .unwrap(),
    )
    .unwrap();
    assert_eq!(
        m["step"], 2,
        "8 scenarios of two folders in batches of 4: {m}"
    );

    let tuned = d.path().join("tuned");
    let o = Command::new(env!("CARGO_BIN_EXE_jalmtp"))
        .args([
            "train",
            "--data",
            s(&b),
            "--val",
            s(&b),
            "--out",
            s(&tuned),
            "--init",
            s(&first),
            "--max-steps",
            "1",
            "--epochs",
            "1",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let saved: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(tuned.join("config.json")).unwrap()).unwrap();
    assert_eq!(
        saved["model"]["hidden"], 8,
        "the init run's network: {saved}"
    );
    assert_eq!(
        saved["training"]["batch_size"], 32,
        "training settings start anew"
    );

    // Shares per folder are recorded in the run config; a count that does not match the
    // folders, or shares that are all zero, are refused before training.
    let shared = d.path().join("shared");
    let o = train(
        &[&a, &b],
        &shared,
        &cfg,
        &["--data-shares", "1,3", "--max-steps", "1", "--epochs", "1"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let saved: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(shared.join("config.json")).unwrap()).unwrap();
    assert_eq!(
        saved["training"]["data_shares"],
        serde_json::json!([1.0, 3.0])
    );
    for (shares, want) in [
        ("1", "1 share(s) for 2"),
        ("0,0", "all be 0"),
        ("1,-2", ">= 0"),
    ] {
        let o = train(
            &[&a, &b],
            &d.path().join(format!("bad-shares-{shares}")),
            &cfg,
            &["--data-shares", shares, "--max-steps", "1", "--epochs", "1"],
        );
        assert!(!o.status.success(), "{shares}");
        assert!(stderr(&o).contains(want), "{shares}: {}", stderr(&o));
    }

    let wide = d.path().join("wide.json");
    let text = fs::read_to_string(&cfg)
        .unwrap()
        .replace("\"hidden\": 8", "\"hidden\": 16");
    fs::write(&wide, text).unwrap();
    let o = train(
        &[&b],
        &d.path().join("bad"),
        &wide,
        &["--init", s(&first), "--max-steps", "1", "--epochs", "1"],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("hidden: 16 vs 8"), "{}", stderr(&o));

    let o = train(
        &[&a, &a],
        &d.path().join("twice"),
        &cfg,
        &["--max-steps", "1", "--epochs", "1"],
    );
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("in two of the datasets"),
        "{}",
        stderr(&o)
    );
}

/// A tiny LaneGCN (`model.network` = "lanegcn"): 8 channels, 2 dilations, lanes within 30 m.
const TINY_LANEGCN: &str = r#"{
  "model": {"network": "lanegcn", "actor_channels": 8, "map_channels": 8, "pyramid": [4, 4, 8],
            "num_scales": 2, "map_layers": 1, "fusion_layers": 1, "modes": 3},
  "features": {"map_range": 30.0, "max_actors": 6, "max_nodes": 256},
  "training": {"batch_size": 4, "seed": 3}
}"#;

/// LaneGCN through the commands JAL-MTP has: trained (its config says so; JAL-MTP's does
/// not), resumed bit for bit in another process, refused under the other network's flag,
/// predicted and scored, and drawn beside a JAL-MTP by `plot --compare`.
#[test]
fn lanegcn_trains_resumes_predicts_and_compares() {
    let d = tempfile::tempdir().unwrap();
    let data = d.path().join("sim");
    simulate(&data, "8", "4");
    let cfg = d.path().join("lanegcn.json");
    fs::write(&cfg, TINY_LANEGCN).unwrap();
    let (straight, split) = (d.path().join("straight"), d.path().join("split"));
    let steps = |run: &Path, n: &str, extra: &[&str]| {
        let mut a = vec!["--epochs", "1", "--max-steps", n];
        a.extend_from_slice(extra);
        train(&[&data], run, &cfg, &a)
    };
    ok(&steps(&straight, "2", &[]));
    let saved = fs::read_to_string(straight.join("config.json")).unwrap();
    assert!(saved.contains("\"network\": \"lanegcn\""), "{saved}");
    ok(&steps(&split, "1", &[]));
    ok(&steps(&split, "2", &["--resume"]));
    let w = |r: &Path| fs::read(r.join("last/model.safetensors")).unwrap();
    assert_eq!(w(&split), w(&straight), "resumed weights differ");
    let e = err(&steps(&split, "3", &["--resume", "--model", "jalmtp"]));
    assert!(e.contains("is a lanegcn run"), "{e}");
    let e = err(&train(
        &[&data],
        &d.path().join("wrong"),
        &tiny_config(d.path()),
        &["--model", "lanegcn", "--max-steps", "1"],
    ));
    // A JAL-MTP config read as LaneGCN's: its JAL-MTP keys are named.
    assert!(e.contains("unknown field `hidden`"), "{e}");

    let preds = d.path().join("lanegcn.jsonl");
    let mut a = predict_args(s(&straight), &data, &preds);
    a.extend(["--k", "3"]);
    ok(&jalmtp(&a));
    let text = fs::read_to_string(&preds).unwrap();
    assert_eq!(text.lines().count(), 8);
    let first: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    assert_eq!(
        first["trajectories"].as_array().unwrap().len(),
        3,
        "3 modes"
    );
    let report = ok(&jalmtp(&[
        "eval",
        "--data",
        s(&data),
        "--predictions",
        s(&preds),
    ]));
    assert!(report.contains("minFDE"), "{report}");
    let e = err(&jalmtp(&[
        "predict",
        "--model",
        s(&straight),
        "--data",
        s(&data),
        "--out",
        s(&d.path().join("x.jsonl")),
        "--k",
        "3",
        "--selection",
        "nms",
    ]));
    assert!(e.contains("LaneGCN ranks its K modes"), "{e}");

    let jal = d.path().join("jal");
    ok(&train(
        &[&data],
        &jal,
        &tiny_config(d.path()),
        &["--epochs", "1", "--max-steps", "1"],
    ));
    assert!(
        !fs::read_to_string(jal.join("config.json"))
            .unwrap()
            .contains("network")
    );
    let plots = d.path().join("plots");
    // `jalmtp plot --compare` of the two runs on the data, plus `extra` flags.
    let compare = |lanegcn: &Path, jal: &Path, extra: &[&str]| {
        let mut a = vec![
            "plot",
            "--compare",
            "--lanegcn",
            s(lanegcn),
            "--jalmtp",
            s(jal),
            "--data",
            s(&data),
            "--out",
            s(&plots),
        ];
        a.extend_from_slice(extra);
        jalmtp(&a)
    };
    let o = ok(&compare(
        &straight,
        &jal,
        &["--width", "600", "--height", "500"],
    ));
    let png = fs::read(plots.join("compare.png")).unwrap();
    let rows = o.lines().filter(|l| l.contains(": sim-")).count() as u32;
    assert!(rows >= 1, "{o}");
    assert_eq!(png_size(&png), (3 * 300, rows * 250), "{o}");
    let e = err(&compare(&jal, &jal, &[]));
    assert!(e.contains("a jalmtp run, not lanegcn"), "{e}");

    // Fine-tuning a LaneGCN as a JAL-MTP is fine-tuned: two folders at shares, WiSE-FT at the
    // end; the protocol is the run's, and JAL-MTP's batch parts are refused.
    let real = d.path().join("sim2");
    simulate(&real, "4", "9");
    let tuned = d.path().join("tuned");
    let o = train(
        &[&data, &real],
        &tuned,
        &cfg,
        &[
            "--init",
            s(&straight),
            "--data-shares",
            "1,1",
            "--interpolate",
            "0.5",
            "--max-steps",
            "2",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("interpolated"), "{}", stderr(&o));
    let saved: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(tuned.join("config.json")).unwrap()).unwrap();
    assert_eq!(saved["model"]["network"], "lanegcn", "{saved}");
    assert_eq!(saved["protocol"], "av1", "{saved}");
    assert_eq!(
        saved["training"]["data_shares"],
        serde_json::json!([1.0, 1.0])
    );
    assert_eq!(saved["training"]["init_interpolation"], 0.5);
    assert!(tuned.join("best/finetuned.safetensors").is_file());
    assert!(tuned.join("init.safetensors").is_file());
    for (extra, want) in [
        (
            vec!["--init", s(&straight), "--protocol", "av2"],
            "fine-tuning keeps the protocol",
        ),
        (vec!["--parts", "2"], "LaneGCN computes each batch"),
    ] {
        let mut a = extra.clone();
        a.extend(["--max-steps", "1"]);
        let e = err(&train(&[&data], &d.path().join("refused"), &cfg, &a));
        assert!(e.contains(want), "{extra:?}: {e}");
    }
}

/// The float tensors of a safetensors file by name (the format: an 8-byte little-endian header
/// length, a JSON header of dtype, shape and byte offsets, then the data).
fn safetensors_floats(path: &Path) -> std::collections::BTreeMap<String, Vec<f32>> {
    let bytes = fs::read(path).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    let data = &bytes[8 + n..];
    let mut out = std::collections::BTreeMap::new();
    for (name, t) in header.as_object().unwrap() {
        if name == "__metadata__" || t["dtype"] != "F32" {
            continue;
        }
        let (a, b) = (
            t["data_offsets"][0].as_u64().unwrap() as usize,
            t["data_offsets"][1].as_u64().unwrap() as usize,
        );
        let v = data[a..b]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        out.insert(name.clone(), v);
    }
    out
}

/// `--interpolate A` (WiSE-FT): the best checkpoint holds `(1 - A) * init + A * fine-tuned`
/// for every tensor, keeps the fine-tuned weights beside them (in its manifest), the run keeps
/// its copy of the init weights, a resumed run does not interpolate twice, and the model
/// predicts; without --init, or out of (0, 1], it is refused.
#[test]
fn interpolate_mixes_the_best_weights_with_the_init_weights() {
    let (d, data, cfg) = simulated("4", "5");
    let first = d.path().join("first");
    let o = train(
        &[&data],
        &first,
        &cfg,
        &["--max-steps", "2", "--epochs", "1"],
    );
    assert!(o.status.success(), "{}", stderr(&o));

    let wise = d.path().join("wise");
    let flags = [
        "--init",
        s(&first),
        "--interpolate",
        "0.25",
        "--max-steps",
        "3",
    ];
    let o = train(&[&data], &wise, &cfg, &flags);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("interpolated"), "{}", stderr(&o));
    let saved: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(wise.join("config.json")).unwrap()).unwrap();
    assert_eq!(saved["training"]["init_interpolation"], 0.25);
    assert_eq!(
        fs::read(wise.join("init.safetensors")).unwrap(),
        fs::read(first.join("best/model.safetensors")).unwrap()
    );
    let best = wise.join("best");
    let (init, tuned, mixed) = (
        safetensors_floats(&wise.join("init.safetensors")),
        safetensors_floats(&best.join("finetuned.safetensors")),
        safetensors_floats(&best.join("model.safetensors")),
    );
    assert!(mixed.len() > 10 && mixed.len() == init.len() && tuned.len() == init.len());
    let mut moved = 0;
    for (name, m) in &mixed {
        let (i, t) = (&init[name], &tuned[name]);
        for ((m, i), t) in m.iter().zip(i).zip(t) {
            assert!(
                (m - (0.75 * i + 0.25 * t)).abs() <= 1e-6 * (1.0 + i.abs() + t.abs()),
                "{name}: {m} vs 0.75 * {i} + 0.25 * {t}"
            );
            moved += usize::from(i != t);
        }
    }
    assert!(moved > 0, "three steps of fine-tuning changed some weight");
    let manifest = fs::read_to_string(best.join("manifest.json")).unwrap();
    assert!(manifest.contains("finetuned.safetensors"), "{manifest}");

    // A resume that finds the budget spent leaves the interpolated weights as they are.
    let before = fs::read(best.join("model.safetensors")).unwrap();
    let o = train(&[&data], &wise, &cfg, &["--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("interpolated"), "{}", stderr(&o));
    assert_eq!(fs::read(best.join("model.safetensors")).unwrap(), before);
    let preds = d.path().join("wise.jsonl");
    let mut a = predict_args(s(&wise), &data, &preds);
    a.extend(["--k", "2"]);
    ok(&jalmtp(&a));
    assert_eq!(fs::read_to_string(preds).unwrap().lines().count(), 4);

    let o = train(
        &[&data],
        &d.path().join("no-init"),
        &cfg,
        &["--interpolate", "0.5"],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--init"), "{}", stderr(&o));
    let o = train(
        &[&data],
        &d.path().join("too-far"),
        &cfg,
        &["--init", s(&first), "--interpolate", "1.5"],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("(0, 1]"), "{}", stderr(&o));
}
