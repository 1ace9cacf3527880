// End-to-end tests of `jalmtp predict` on real Argoverse 2 scenarios.

use crate::common::*;
use std::path::Path;
use std::process::Output;

use jalmtp::eval::io::{read_jsonl, read_submission};
use jalmtp::eval::prediction::Prediction;

fn predict(model: &str, data: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut a = vec![
        "predict",
        "--model",
        model,
        "--data",
        data.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    a.extend_from_slice(extra);
    jalmtp(&a)
}

fn read_all(p: &Path) -> Vec<Prediction> {
    read_jsonl(p).unwrap().collect::<Result<_, _>>().unwrap()
}

#[test]
fn cv_writes_jsonl_and_parquet_with_the_same_numbers() {
    let data = small_dataset(3);
    let out = tempfile::tempdir().unwrap();
    let j = out.path().join("cv.jsonl");
    let q = out.path().join("cv.parquet");
    ok(&predict("cv", data.path(), &j, &[]));
    ok(&predict("cv", data.path(), &q, &[]));
    let a = read_all(&j);
    assert_eq!(a.len(), 3);
    for p in &a {
        assert_eq!((p.k(), p.horizon()), (1, 30));
        assert_eq!(p.probabilities, vec![1.0]);
        assert!(p.scenario_id.starts_with("adcf7d18-"));
    }
    assert_eq!(read_submission(&q).unwrap(), a);
}

#[test]
fn lane_cv_and_nn_give_k_normalised_trajectories() {
    let data = small_dataset(3);
    let out = tempfile::tempdir().unwrap();
    let l = out.path().join("lane.jsonl");
    ok(&predict("lane-cv", data.path(), &l, &[]));
    for p in read_all(&l) {
        assert_eq!((p.k(), p.horizon()), (6, 30));
        assert!((p.probabilities.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    }
    let n = out.path().join("nn.jsonl");
    let train = data.path().to_str().unwrap();
    ok(&predict(
        "nn",
        data.path(),
        &n,
        &["--train", train, "--horizon", "20"],
    ));
    for p in read_all(&n) {
        // Leave-one-out on 3 scenarios leaves 2 neighbours.
        assert_eq!((p.k(), p.horizon()), (2, 20));
    }
}

#[test]
fn bad_models_and_outputs_are_clear_errors() {
    let data = small_dataset(1);
    let out = tempfile::tempdir().unwrap();
    let j = out.path().join("p.jsonl");
    assert!(err(&predict("nn", data.path(), &j, &[])).contains("needs --train"));
    assert!(err(&predict("/no/such/model", data.path(), &j, &[])).contains("not a baseline"));
    // An existing folder that holds no run or checkpoint: the learned-model loader says so.
    let ckpt = out.path().to_str().unwrap();
    let e = err(&predict(ckpt, data.path(), &j, &[]));
    assert!(e.contains("loading the learned model"), "{e}");
    let csv = out.path().join("p.csv");
    assert!(err(&predict("cv", data.path(), &csv, &[])).contains("unknown extension"));
    assert!(err(&predict("cv", data.path(), &j, &["--k", "0"])).contains("--k"));
}

/// The fixture run folder written before the protocol setting (old `features` section with
/// the sizes and the proposals' horizon, no `protocol`): `jalmtp-model/tests/fixtures`.
fn run_before_protocol() -> std::path::PathBuf {
    std::path::PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../jalmtp-model/tests/fixtures/run_before_protocol"
    ))
}

/// A run written by jalmtp before the protocol setting loads and forecasts what it forecast
/// then (`predictions_dev4.jsonl`, written by that version): within 1e-4 m and 1e-6, the float
/// noise of another CPU's kernels (on the machine that wrote it they agree to the bit).
#[test]
fn a_run_saved_before_the_protocol_predicts_as_before() {
    let fixture = run_before_protocol();
    let data = small_dataset(4);
    let out = tempfile::tempdir().unwrap();
    let j = out.path().join("now.jsonl");
    ok(&predict(s(&fixture), data.path(), &j, &["--k", "4"]));
    let now = read_all(&j);
    let then = read_all(&fixture.join("predictions_dev4.jsonl"));
    assert_eq!(now.len(), 4);
    assert_eq!(now.len(), then.len());
    for (a, b) in now.iter().zip(&then) {
        assert_eq!((&a.scenario_id, &a.track_id), (&b.scenario_id, &b.track_id));
        assert_eq!((a.k(), a.horizon()), (b.k(), b.horizon()));
        for (ta, tb) in a.trajectories.iter().zip(&b.trajectories) {
            for (p, q) in ta.iter().zip(tb) {
                let d = (p[0] - q[0]).abs().max((p[1] - q[1]).abs());
                assert!(d < 1e-4, "{}: {p:?} vs {q:?}", a.scenario_id);
            }
        }
        for (p, q) in a.probabilities.iter().zip(&b.probabilities) {
            assert!((p - q).abs() < 1e-6, "{}: {p} vs {q}", a.scenario_id);
        }
    }
    // It is an Argoverse 1 run: 110-step data is refused, naming both protocols.
    let sim = out.path().join("sim-av2");
    crate::train::simulate_with(&sim, &["--protocol", "av2", "--scenarios", "1", "--quiet"]);
    let e = err(&predict(
        s(&fixture),
        &sim,
        &out.path().join("x.jsonl"),
        &["--k", "4"],
    ));
    assert!(
        e.contains("is av2 (50 observed + 60 future steps), but this is set up for av1"),
        "{e}"
    );
}

/// The Argoverse 2 protocol end to end at a tiny size: `simulate --protocol av2` writes
/// 110-step scenarios, `train --protocol av2` records the protocol, `predict --out X.parquet`
/// writes a 60-step submission (the official loader reads it in the Python tests), `eval`
/// leads with brier-minFDE6; each mix of protocols is a clear error naming both.
#[test]
fn the_av2_protocol_trains_predicts_and_refuses_av1_data() {
    let d = tempfile::tempdir().unwrap();
    let sim = d.path().join("sim");
    let flags = words("--protocol av2 --scenarios 4 --seed 3 --quiet");
    crate::train::simulate_with(&sim, &flags);
    let ds = jalmtp::data::Dataset::open(&sim).unwrap();
    let sc = ds.load(0).unwrap();
    assert_eq!((sc.num_timesteps, sc.num_observed), (110, 50));
    let cfg = crate::train::tiny_config(d.path());
    let run = d.path().join("run");
    let steps = words("--protocol av2 --epochs 1 --max-steps 2 --threads 2");
    ok(&crate::train::train(&[&sim], &run, &cfg, &steps));
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("best/config.json")).unwrap())
            .unwrap();
    assert_eq!(saved["protocol"], "av2");
    assert_eq!(
        (
            saved["model"]["obs_len"].as_u64(),
            saved["model"]["fut_len"].as_u64()
        ),
        (Some(50), Some(60))
    );
    assert!(saved["features"].get("fut_len").is_none(), "{saved}");

    let sub = d.path().join("sub.parquet");
    ok(&predict(s(&run), &sim, &sub, &["--k", "4"]));
    let preds = read_submission(&sub).unwrap();
    assert_eq!(preds.len(), 4);
    assert!(preds.iter().all(|p| (p.k(), p.horizon()) == (4, 60)));
    let table = ok(&jalmtp(&[
        "eval",
        "--data",
        s(&sim),
        "--predictions",
        s(&sub),
    ]));
    let first = table.lines().next().unwrap_or("");
    assert!(
        first.starts_with("protocol av2 (50 observed + 60 future steps): brier-minFDE6 "),
        "{table}"
    );
    assert!(
        table
            .lines()
            .nth(1)
            .unwrap_or("")
            .contains("t(s)  brier-minFDE"),
        "{table}"
    );
    let json: serde_json::Value = serde_json::from_str(&ok(&jalmtp(&[
        "eval",
        "--data",
        s(&sim),
        "--predictions",
        s(&sub),
        "--json",
    ])))
    .unwrap();
    assert_eq!(
        (json["protocol"].as_str(), json["ranking"]["k"].as_u64()),
        (Some("av2"), Some(6))
    );
    let six = json["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["k"] == 6 && r["horizon_steps"] == 60);
    assert_eq!(json["ranking"]["value"], six.unwrap()["brier-minFDE"]);

    // The other protocol's data, flags and predictions, each named.
    let av1 = small_dataset(2);
    let x = d.path().join("x.jsonl");
    let e = err(&predict(s(&run), av1.path(), &x, &["--k", "4"]));
    assert!(
        e.contains("is av1 (20 observed + 30 future steps), but this is set up for av2"),
        "{e}"
    );
    let e = err(&predict(
        s(&run),
        &sim,
        &x,
        &["--k", "4", "--protocol", "av1"],
    ));
    assert!(
        e.contains("was trained at av2 (50 observed + 60 future steps), not --protocol av1"),
        "{e}"
    );
    let e = err(&predict("cv", av1.path(), &x, &["--protocol", "av2"]));
    assert!(
        e.contains("--protocol") && e.contains("is av1 (20 observed"),
        "{e}"
    );
    let e = err(&jalmtp(&[
        "eval",
        "--data",
        s(&sim),
        "--predictions",
        s(&sub),
        "--protocol",
        "av1",
    ]));
    assert!(
        e.contains("is av2 (50 observed + 60 future steps), but this is set up for av1"),
        "{e}"
    );
    let short = d.path().join("cv30.jsonl");
    ok(&predict("cv", &sim, &short, &["--horizon", "30"]));
    let e = err(&jalmtp(&[
        "eval",
        "--data",
        s(&sim),
        "--predictions",
        s(&short),
    ]));
    assert!(
        e.contains("forecasts of 30 steps (3 s), but the data is av2"),
        "{e}"
    );
    let e = err(&crate::train::train(
        &[av1.path()],
        &d.path().join("r2"),
        &cfg,
        &steps,
    ));
    assert!(
        e.contains("is av1 (20 observed + 30 future steps), but this is set up for av2"),
        "{e}"
    );
    let init = ["--init", s(&run), "--protocol", "av1", "--max-steps", "1"];
    let e = err(&crate::train::train(
        &[av1.path()],
        &d.path().join("r3"),
        &cfg,
        &init,
    ));
    assert!(e.contains("fine-tuning keeps the protocol"), "{e}");
}
