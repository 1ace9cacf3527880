//! Parity of LaneGCN with its PyTorch reference (`scripts/lanegcn_torch/`): the fixtures hold
//! burn-initialised weights, LaneGCN inputs built from real Argoverse 2 scenarios, and the
//! reference's module outputs, loss terms and weight gradients (computed in float64).
//!
//! Tolerance: `|rust - torch| <= ATOL + RTOL * |torch|`, RTOL = 1e-4, ATOL = 5e-5 for the tiny
//! config (8 channels) and 2e-4 for the CPU preset's forward (32 channels, sums over up to a
//! few hundred messages per node in another order than the reference's).

use std::path::{Path, PathBuf};

use burn::module::ParamId;
use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::store::ModuleSnapshot;
use jalmtp_data::features::{ActorMapBatch, AgentFrame, LaneNodes};
use jalmtp_model::lanegcn::{LaneGcnInputs, lanegcn_loss};
use jalmtp_model::training::load_model_weights;
use jalmtp_model::{LaneGcn, LaneGcnConfig};
use serde_json::Value;

const RTOL: f32 = 1e-4;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures")).join(name)
}

fn read(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn arr(v: &Value) -> (Vec<usize>, Vec<f32>) {
    let shape = v["shape"].as_array().unwrap();
    let data = v["data"].as_array().unwrap();
    (
        shape.iter().map(|x| x.as_u64().unwrap() as usize).collect(),
        data.iter().map(|x| x.as_f64().unwrap() as f32).collect(),
    )
}

fn usizes(v: &Value) -> Vec<usize> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as usize)
        .collect()
}

fn edges(v: &Value) -> Vec<[u32; 2]> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| [p[0].as_u64().unwrap() as u32, p[1].as_u64().unwrap() as u32])
        .collect()
}

fn batch(x: &Value) -> ActorMapBatch {
    let f = |k: &str| arr(&x[k]).1;
    let ids: Vec<String> = x["scenario_ids"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect();
    let b = ids.len();
    ActorMapBatch {
        batch_size: b,
        track_ids: vec!["focal".into(); b],
        scenario_ids: ids,
        frames: vec![
            AgentFrame {
                origin: [0.0, 0.0],
                heading: 0.0
            };
            b
        ],
        actor_offsets: usizes(&x["actor_offsets"]),
        actors: f("actors"),
        actor_ctrs: f("actor_ctrs"),
        actor_future: f("actor_future"),
        actor_future_mask: f("actor_future_mask"),
        node_offsets: usizes(&x["node_offsets"]),
        lane_nodes: LaneNodes {
            ctrs: f("node_ctrs"),
            feats: f("node_feats"),
            meta: f("node_meta"),
            pre: x["pre"].as_array().unwrap().iter().map(edges).collect(),
            suc: x["suc"].as_array().unwrap().iter().map(edges).collect(),
            left: edges(&x["left"]),
            right: edges(&x["right"]),
        },
    }
}

/// Worst `err / tol` (<= 1 passes) of `got` against `want`.
fn check<const D: usize>(name: &str, got: Tensor<D>, want: &Value, atol: f32) -> f32 {
    let (shape, w) = arr(want);
    assert_eq!(got.dims().to_vec(), shape, "{name}: shape");
    let g = got.try_into_vec_as::<f32>().unwrap();
    let mut worst = 0.0f32;
    for (i, (a, b)) in g.iter().zip(&w).enumerate() {
        let ratio = (a - b).abs() / (atol + RTOL * b.abs());
        assert!(ratio <= 1.0, "{name}[{i}]: rust {a} torch {b}");
        worst = worst.max(ratio);
    }
    worst
}

/// Compares every module output, the loss terms and (with `grads`) every weight gradient.
fn run(name: &str, atol: f32, grads: bool) {
    let dir = fixture(name);
    let golden = read(&dir.join("golden.json"));
    let cfg: LaneGcnConfig = serde_json::from_value(read(&dir.join("weights.json"))).unwrap();
    let device = Device::flex().autodiff();
    let model = load_model_weights(
        LaneGcn::new(&cfg, &device).unwrap(),
        &dir.join("weights.safetensors"),
    )
    .unwrap();
    let x =
        LaneGcnInputs::from_batch(&batch(&read(&dir.join("inputs.json"))), &cfg, &device).unwrap();
    let o = &golden["outputs"];
    let mut worst = 0.0f32;
    let mut note = |w: f32| worst = worst.max(w);

    // Module by module, each from the reference's own input to it where it has one.
    let g = x.graph.as_ref().unwrap();
    let actors = model.actor_net.forward(x.actors.clone());
    note(check("actor_net", actors.clone(), &o["actor_net"], atol));
    let nodes = model.map_net.forward(g);
    note(check("map_net", nodes.clone(), &o["map_net"], atol));
    let nodes = model.a2m.forward(nodes, g, &actors, &x.actor_ctrs, &x.a2m);
    note(check("a2m", nodes.clone(), &o["a2m"], atol));
    let nodes = model.m2m.forward(nodes, g);
    note(check("m2m", nodes.clone(), &o["m2m"], atol));
    let actors = model.m2a.forward(
        actors,
        &x.actor_ctrs,
        Some((&nodes, &g.ctrs)),
        &x.m2a,
        false,
        x.m2a_without_map.as_ref(),
    );
    note(check("m2a", actors.clone(), &o["m2a"], atol));
    let actors = model
        .a2a
        .forward(actors, &x.actor_ctrs, None, &x.a2a, true, None);
    note(check("a2a", actors, &o["a2a"], atol));

    // The whole network, and the same on the inference device.
    let out = model.forward(&x);
    note(check("reg", out.reg.clone(), &o["reg"], atol));
    note(check("cls", out.cls.clone(), &o["cls"], atol));
    let plain = Device::flex();
    let infer = load_model_weights(
        LaneGcn::new(&cfg, &plain).unwrap(),
        &dir.join("weights.safetensors"),
    )
    .unwrap();
    let xi =
        LaneGcnInputs::from_batch(&batch(&read(&dir.join("inputs.json"))), &cfg, &plain).unwrap();
    note(check(
        "inference reg",
        infer.forward(&xi).reg,
        &o["reg"],
        atol,
    ));

    // Loss terms.
    let l = lanegcn_loss(&out.reg, &out.cls, &x, &cfg).unwrap();
    let total = l.total.clone().into_scalar::<f32>();
    for (k, got) in [
        ("total", total),
        ("cls", l.cls as f32),
        ("reg", l.reg as f32),
    ] {
        let want = golden["loss"][k].as_f64().unwrap() as f32;
        let ratio = (got - want).abs() / (atol + RTOL * want.abs());
        assert!(ratio <= 1.0, "loss {k}: rust {got} torch {want}");
        note(ratio);
    }

    if grads {
        let gr = GradientsParams::from_grads(l.total.backward(), &model);
        let want = golden["grads"].as_object().unwrap();
        let snaps = model.collect(None, None, false);
        assert_eq!(snaps.len(), want.len(), "parameter tensors");
        for s in snaps {
            let w = &want[&s.name];
            let id = ParamId::from(s.param_id.unwrap());
            let r = match s.shape.len() {
                1 => gr.get::<1>(id).map(|g| check(&s.name, g, w, atol)),
                2 => gr.get::<2>(id).map(|g| check(&s.name, g, w, atol)),
                3 => gr.get::<3>(id).map(|g| check(&s.name, g, w, atol)),
                r => panic!("rank {r}"),
            };
            match r {
                Some(r) => note(r),
                None => assert!(
                    arr(w).1.iter().all(|v| *v == 0.0),
                    "{}: no gradient in burn, but torch has one",
                    s.name
                ),
            }
        }
    }
    eprintln!("{name}: worst err/tol {worst:.3}");
}

#[test]
fn parity_tiny_outputs_loss_and_gradients() {
    run("lanegcn_tiny", 5e-5, true);
}

#[test]
fn parity_cpu_preset_forward() {
    run("lanegcn_cpu", 2e-4, false);
}
