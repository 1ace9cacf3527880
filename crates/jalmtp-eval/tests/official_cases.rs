//! The official evaluators' test cases, ported as data (tests/data/*.json), plus random cases
//! scored by an independent numpy reference.

use jalmtp_eval::metrics::{
    MetricSpec, ScenarioMetrics, ade, brier_score, fde, is_miss, scenario_metrics,
};
use serde_json::Value;

fn data_dir() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data").to_string()
}

fn load(name: &str) -> Value {
    let s = std::fs::read_to_string(format!("{}/{name}", data_dir())).unwrap();
    serde_json::from_str(&s).unwrap()
}

fn traj(v: &Value) -> Vec<[f64; 2]> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect()
}

fn trajs(v: &Value) -> Vec<Vec<[f64; 2]>> {
    v.as_array().unwrap().iter().map(traj).collect()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn named(m: &ScenarioMetrics) -> [(&'static str, f64); 8] {
    [
        ("minADE", m.min_ade),
        ("minFDE", m.min_fde),
        ("MR", m.miss),
        ("p-minADE", m.p_min_ade),
        ("p-minFDE", m.p_min_fde),
        ("p-MR", m.p_miss),
        ("brier-minADE", m.brier_min_ade),
        ("brier-minFDE", m.brier_min_fde),
    ]
}

fn spec(c: &Value) -> MetricSpec {
    MetricSpec {
        k: c["k"].as_u64().unwrap() as usize,
        horizon: c["horizon"].as_u64().unwrap() as usize,
        miss_threshold: c["miss_threshold"].as_f64().unwrap(),
    }
}

#[test]
fn argoverse_api_test_compute_forecasting_metric() {
    let d = load("argoverse_api_cases.json");
    let gt = traj(&d["ground_truth"]);
    for c in d["cases"].as_array().unwrap() {
        let m = scenario_metrics(
            &trajs(&c["trajectories"]),
            &floats(&c["probabilities"]),
            &gt,
            &spec(c),
        )
        .unwrap();
        // The official test rounds to 2 decimals and compares to 2 decimals.
        let tol = 0.5 * 10f64.powi(-(c["decimals"].as_i64().unwrap() as i32)) + 1e-12;
        for (name, got) in named(&m) {
            let want = c["expected"][name].as_f64().unwrap();
            assert!(
                (got - want).abs() <= tol,
                "{} {name}: {got} vs {want}",
                c["name"]
            );
        }
    }
}

#[test]
fn av2_api_test_metrics() {
    let d = load("av2_api_cases.json");
    let gt = traj(&d["ground_truth"]);
    let cases = d["cases"].as_array().unwrap();
    let by_name = |n: &str| {
        cases
            .iter()
            .find(|c| c["name"] == n)
            .map(|c| trajs(&c["trajectories"]))
            .unwrap()
    };
    for c in cases {
        let ts = trajs(&c["trajectories"]);
        for ((t, a), f) in ts.iter().zip(floats(&c["ade"])).zip(floats(&c["fde"])) {
            assert!((ade(t, &gt) - a).abs() < 1e-7, "{} ade", c["name"]);
            assert!((fde(t, &gt) - f).abs() < 1e-12, "{} fde", c["name"]);
        }
    }
    for c in d["miss_cases"].as_array().unwrap() {
        let t = &by_name(c["trajectory"].as_str().unwrap())[0];
        let thr = c["miss_threshold"].as_f64().unwrap();
        assert_eq!(is_miss(t, &gt, thr), c["missed"].as_bool().unwrap(), "{c}");
    }
    for c in d["brier_cases"].as_array().unwrap() {
        let ts = by_name(c["trajectory"].as_str().unwrap());
        let ps = floats(&c["probabilities"]);
        for (i, t) in ts.iter().enumerate() {
            let ba = ade(t, &gt) + brier_score(ps[i]);
            let bf = fde(t, &gt) + brier_score(ps[i]);
            assert!((ba - floats(&c["brier_ade"])[i]).abs() < 1e-9, "{c}");
            assert!((bf - floats(&c["brier_fde"])[i]).abs() < 1e-9, "{c}");
        }
    }
}

#[test]
fn random_cases_match_the_numpy_reference() {
    let d = load("reference_cases.json");
    let cases = d["cases"].as_array().unwrap();
    assert!(cases.len() >= 20);
    for (i, c) in cases.iter().enumerate() {
        let m = scenario_metrics(
            &trajs(&c["trajectories"]),
            &floats(&c["probabilities"]),
            &traj(&c["ground_truth"]),
            &spec(c),
        )
        .unwrap();
        for (name, got) in named(&m) {
            let want = c["expected"][name].as_f64().unwrap();
            assert!(
                (got - want).abs() <= 1e-9,
                "case {i} {name}: {got} vs {want}"
            );
        }
    }
}
