// `jalmtp predict --model pretrained` and `jalmtp models`: the weights compiled into the
// binary forecast the real dev scenes with no training, at the score their card records.

use crate::common::*;
use std::fs;

fn card() -> serde_json::Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../jalmtp-model/pretrained/av1/card.json"
    );
    serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn pretrained_weights_score_av2_real_dev_as_their_card_says() {
    let d = tempfile::tempdir().unwrap();
    let preds = d.path().join("pretrained.jsonl");
    let dev = data("av2-real-dev");
    ok(&jalmtp(&[
        "predict",
        "--model",
        "pretrained",
        "--data",
        &dev,
        "--out",
        s(&preds),
    ]));
    let out = ok(&jalmtp(&[
        "eval",
        "--data",
        &dev,
        "--predictions",
        s(&preds),
        "--json",
    ]));
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(r["num_scenarios"], 88);
    let row = |k: u64| {
        r["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|x| x["k"] == k && x["horizon_steps"] == 30)
            .unwrap()
            .clone()
    };
    let (one, six) = (row(1), row(6));
    let want = &card()["scores"]["av2-real-dev"];
    for (got, key) in [
        (&one["minFDE"], "minFDE1"),
        (&six["minFDE"], "minFDE6"),
        (&six["MR"], "MR6"),
        (&six["brier-minFDE"], "brier-minFDE6"),
    ] {
        let (g, w) = (got.as_f64().unwrap(), want[key].as_f64().unwrap());
        // Float rounding of another CPU's kernels, not a different model.
        assert!((g - w).abs() < 2e-3, "{key}: {g} vs the card's {w}");
    }
}

#[test]
fn models_lists_the_weights_with_their_hash_and_av2_is_a_clear_error() {
    let text = ok(&jalmtp(&["models"]));
    let sha = card()["sha256"].as_str().unwrap().to_string();
    assert_eq!(sha.len(), 64);
    assert!(
        text.contains(&sha) && text.contains("match their manifest"),
        "{text}"
    );
    assert!(text.contains("CC BY-NC-SA 4.0"), "{text}");
    let json: serde_json::Value =
        serde_json::from_str(ok(&jalmtp(&["models", "--json"])).lines().next().unwrap()).unwrap();
    assert_eq!(json["verified"], true);
    assert_eq!(json["name"], "pretrained:av1");

    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("p.jsonl");
    let e = err(&jalmtp(&[
        "predict",
        "--model",
        "pretrained:av2",
        "--data",
        &data("av2-real-dev"),
        "--out",
        s(&out),
    ]));
    assert!(
        e.contains("Argoverse 2") && e.contains("pretrained:av1"),
        "{e}"
    );
    let e = err(&jalmtp(&[
        "predict",
        "--model",
        "pretrained",
        "--protocol",
        "av2",
        "--data",
        &data("av2-real-dev"),
        "--out",
        s(&out),
    ]));
    assert!(e.contains("not --protocol"), "{e}");
}
