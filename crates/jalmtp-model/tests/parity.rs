//! Parity with the PyTorch twin (`scripts/torch_twin/`): the fixtures hold burn-initialised
//! weights, a small seeded batch and the twin's outputs, loss terms and weight gradients.
//!
//! Tolerance: `|rust - torch| <= atol + RTOL * |torch|`, RTOL = 1e-4, atol = 2e-5 for the
//! tiny configs (d = 8) and 1e-4 for the default-size forward (d = 64: longer dot products,
//! and S2L sums per-pair messages in a different order from the twin's literal eq. 3).

use std::path::{Path, PathBuf};

use burn::module::ParamId;
use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::store::ModuleSnapshot;
use jalmtp_data::features::{AgentFrame, FeatureBatch};
use jalmtp_model::{Inputs, JalMtp, JalMtpConfig, loss, parity};
use serde_json::Value;

const ATOL_TINY: f32 = 2e-5;
const ATOL_DEFAULT: f32 = 1e-4;
const RTOL: f32 = 1e-4;

fn fixtures() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures"))
}

fn read(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn arr(v: &Value) -> (Vec<usize>, Vec<f32>) {
    let shape = v["shape"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as usize);
    let data = v["data"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32);
    (shape.collect(), data.collect())
}

fn batch(inputs: &Value) -> FeatureBatch {
    let f = |k: &str| arr(&inputs[k]).1;
    let b = arr(&inputs["history"]).0[0];
    FeatureBatch {
        batch_size: b,
        scenario_ids: (0..b).map(|i| format!("s{i}")).collect(),
        track_ids: (0..b).map(|i| format!("t{i}")).collect(),
        frames: vec![
            AgentFrame {
                origin: [0.0, 0.0],
                heading: 0.0
            };
            b
        ],
        history: f("history"),
        history_mask: f("history_mask"),
        future: f("future"),
        future_mask: f("future_mask"),
        agents: f("agents"),
        agents_mask: f("agents_mask"),
        rollouts: f("rollouts"),
        lanes: f("lanes"),
        lanes_mask: f("lanes_mask"),
        relation_mask: f("relation_mask"),
        relation_offset: f("relation_offset"),
    }
}

/// Returns the worst `|a - b| / (ATOL + RTOL |b|)` (<= 1 passes) and the worst abs error.
fn check<const D: usize>(name: &str, got: Tensor<D>, want: &Value, atol: f32) -> (f32, f32) {
    let (shape, w) = arr(want);
    assert_eq!(got.dims().to_vec(), shape, "{name}: shape");
    let g = got.try_into_vec_as::<f32>().unwrap();
    let mut worst: (f32, f32) = (0.0, 0.0);
    for (i, (a, b)) in g.iter().zip(&w).enumerate() {
        let err = (a - b).abs();
        let ratio = err / (atol + RTOL * b.abs());
        assert!(ratio <= 1.0, "{name}[{i}]: rust {a} torch {b} (err {err})");
        worst = (worst.0.max(ratio), worst.1.max(err));
    }
    worst
}

fn run(name: &str) {
    let dir = fixtures().join(name);
    let golden = read(&dir.join("golden.json"));
    let device = Device::flex().autodiff();
    let model = parity::load(&dir.join("weights.safetensors"), &device).unwrap();
    let cfg: JalMtpConfig = model.config().clone();
    let x = Inputs::from_batch(&batch(&read(&dir.join("inputs.json"))), &cfg, &device).unwrap();
    let o = &golden["outputs"];
    let mut worst = (0.0f32, 0.0f32);
    let mut note = |w: (f32, f32)| worst = (worst.0.max(w.0), worst.1.max(w.1));
    let atol = if cfg.hidden > 16 {
        ATOL_DEFAULT
    } else {
        ATOL_TINY
    };

    // Per-module outputs.
    note(check(
        "lane_encoder",
        model.lane_encoder.forward(x.lanes.clone()),
        &o["lane_encoder"],
        atol,
    ));
    if let Some(se) = &model.social_encoder {
        let s = se.forward(x.agents.clone(), x.agents_mask.clone());
        note(check("social_encoder", s, &o["social_encoder"], atol));
    }
    if model.s2l.is_some() {
        note(check("s2l", model.lane_features(&x), &o["s2l"], atol));
    }
    let motion = model.motion_encoder.forward(x.history.clone());
    note(check("motion_encoder", motion, &o["motion_encoder"], atol));

    // Whole network.
    let out = model.forward(&x);
    // Each output against the twin's of the same name (a macro: the outputs' ranks differ).
    macro_rules! check_outputs {
        ($($field:ident),*) => {$(
            note(check(stringify!($field), out.$field.clone(), &o[stringify!($field)], atol));
        )*};
    }
    check_outputs!(
        trajectories,
        waypoints,
        encoder_waypoints,
        lane_logits,
        traj_logits
    );
    // The twin keeps the paper's plain top-k at temperature 1.
    let top = jalmtp_model::inference::select(&out, cfg.modes, jalmtp_model::Selection::TopK, 1.0)
        .unwrap();
    note(check(
        "top_k_probs",
        top.probabilities,
        &golden["top_k_probs"],
        atol,
    ));

    // Inference: the untracked forward takes the fused kernels and the row-parallel decoder
    // (`layers::fused`, `modules::rla`); same fixtures, same tolerance.
    let plain = Device::flex();
    let infer = parity::load(&dir.join("weights.safetensors"), &plain).unwrap();
    let xi = Inputs::from_batch(&batch(&read(&dir.join("inputs.json"))), &cfg, &plain).unwrap();
    let oi = infer.forward(&xi);
    assert!(!oi.trajectories.is_tracked());
    let (tr, wp) = (&o["trajectories"], &o["waypoints"]);
    note(check("inference trajectories", oi.trajectories, tr, atol));
    note(check("inference waypoints", oi.waypoints, wp, atol));
    note(check(
        "inference lane_logits",
        oi.lane_logits,
        &o["lane_logits"],
        atol,
    ));
    note(check(
        "inference traj_logits",
        oi.traj_logits,
        &o["traj_logits"],
        atol,
    ));

    // Loss terms.
    let l = loss(&out, &x, &cfg).unwrap();
    for (k, t) in [
        ("total", &l.total),
        ("reg", &l.terms.reg),
        ("lane_cls", &l.terms.lane),
        ("traj_cls", &l.terms.traj),
        ("waypoint", &l.terms.wp),
    ] {
        let want = golden["loss"][k].as_f64().unwrap() as f32;
        let got = t.clone().into_scalar::<f32>();
        let err = (got - want).abs();
        assert!(
            err <= atol + RTOL * want.abs(),
            "loss {k}: rust {got} torch {want}"
        );
        note((err / (atol + RTOL * want.abs()), err));
    }

    // Gradients of every weight (tiny configs).
    let grads_want = golden["grads"].as_object().unwrap();
    if !grads_want.is_empty() {
        let grads = GradientsParams::from_grads(l.total.backward(), &model);
        let snaps = model.collect(None, None, false);
        assert_eq!(snaps.len(), grads_want.len(), "parameter tensors");
        for s in snaps {
            let want = &grads_want[&s.name];
            let id = ParamId::from(s.param_id.unwrap());
            let w = match s.shape.len() {
                1 => grads.get::<1>(id).map(|g| check(&s.name, g, want, atol)),
                2 => grads.get::<2>(id).map(|g| check(&s.name, g, want, atol)),
                3 => grads.get::<3>(id).map(|g| check(&s.name, g, want, atol)),
                r => panic!("rank {r}"),
            };
            match w {
                Some(w) => note(w),
                // No gradient in burn: torch's must be all zero.
                None => assert!(arr(want).1.iter().all(|v| *v == 0.0), "{}: no grad", s.name),
            }
        }
    }
    eprintln!(
        "{name}: worst err/tol {:.3}, worst abs err {:.2e}",
        worst.0, worst.1
    );
}

#[test]
fn parity_rla_s2l() {
    run("rla_s2l");
}

#[test]
fn parity_overall_gat() {
    run("overall_gat");
}

#[test]
fn parity_wimp_no_social() {
    run("wimp_none");
}

#[test]
fn parity_pooled() {
    run("pooled");
}

#[test]
fn parity_lapred_no_selectors() {
    run("lapred_nosel");
}

#[test]
fn parity_gru_ed() {
    run("gru_ed");
}

#[test]
fn parity_default_size_forward() {
    run("default_size");
}

#[test]
fn default_size_param_count() {
    let m = JalMtp::new(&JalMtpConfig::default(), &Device::flex()).unwrap();
    assert_eq!(jalmtp_model::num_params(&m), 233_542);
}
