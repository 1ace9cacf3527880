//! Writes the LaneGCN parity fixtures (`tests/fixtures/lanegcn_*/`): burn-initialised weights
//! (`weights.safetensors` + the model config `weights.json`) and a batch of LaneGCN inputs
//! built from real scenarios of `../shared/data/av2-real-dev` (`inputs.json`);
//! `scripts/lanegcn_torch/make_golden.py` then writes the PyTorch reference's outputs,
//! loss and gradients beside them (`golden.json`).
//!
//! `cargo run --release -p jalmtp-model --example lanegcn_fixture`

use std::path::{Path, PathBuf};

use jalmtp_data::Dataset;
use jalmtp_data::features::{ActorMapConfig, stack_actor_maps};
use jalmtp_model::burn::module::Module;
use jalmtp_model::burn::prelude::*;
use jalmtp_model::inference::featurize_actor_map;
use jalmtp_model::training::model_to_safetensors;
use jalmtp_model::{LaneGcn, LaneGcnConfig};
use serde_json::{Value, json};

fn arr(shape: &[usize], data: &[f32]) -> Value {
    json!({"shape": shape, "data": data})
}

fn edges(e: &[[u32; 2]]) -> Value {
    json!(e)
}

fn write(
    dir: &Path,
    cfg: &LaneGcnConfig,
    feats: &ActorMapConfig,
    ids: &[usize],
    seed: u64,
) -> Result<(), Box<dyn std::error::Error>> {
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/av2-real-dev");
    let ds = Dataset::open(&data)?;
    let items = ids
        .iter()
        .map(|&i| featurize_actor_map(&ds.load(i)?, feats))
        .collect::<Result<Vec<_>, _>>()?;
    let b = stack_actor_maps(&items, feats)?;
    let device = Device::flex();
    device.seed(seed);
    let model = LaneGcn::new(cfg, &device)?;
    std::fs::create_dir_all(dir)?;
    std::fs::write(
        dir.join("weights.safetensors"),
        model_to_safetensors(&model)?,
    )?;
    std::fs::write(dir.join("weights.json"), serde_json::to_string_pretty(cfg)?)?;
    let (a, v) = (b.actor_offsets[b.batch_size], b.node_offsets[b.batch_size]);
    let (tp, tf) = (cfg.obs_len, cfg.fut_len);
    let nodes = &b.lane_nodes;
    let inputs = json!({
        "scenario_ids": b.scenario_ids,
        "actor_offsets": b.actor_offsets,
        "node_offsets": b.node_offsets,
        "actors": arr(&[a, tp, 3], &b.actors),
        "actor_ctrs": arr(&[a, 2], &b.actor_ctrs),
        "actor_future": arr(&[a, tf, 2], &b.actor_future),
        "actor_future_mask": arr(&[a, tf], &b.actor_future_mask),
        "node_ctrs": arr(&[v, 2], &nodes.ctrs),
        "node_feats": arr(&[v, 2], &nodes.feats),
        "node_meta": arr(&[v, 4], &nodes.meta),
        "pre": nodes.pre.iter().map(|e| edges(e)).collect::<Vec<_>>(),
        "suc": nodes.suc.iter().map(|e| edges(e)).collect::<Vec<_>>(),
        "left": edges(&nodes.left),
        "right": edges(&nodes.right),
    });
    std::fs::write(dir.join("inputs.json"), inputs.to_string())?;
    println!(
        "{}: {} params, {a} actors, {v} nodes",
        dir.display(),
        model.num_params()
    );
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let tiny = LaneGcnConfig::tiny();
    let tiny_feats = ActorMapConfig {
        obs_len: tiny.obs_len,
        fut_len: tiny.fut_len,
        num_scales: tiny.num_scales,
        map_range: 12.0,
        max_actors: 4,
        ..ActorMapConfig::default()
    };
    write(
        &root.join("lanegcn_tiny"),
        &tiny,
        &tiny_feats,
        &[0, 40],
        300,
    )?;
    let cpu = LaneGcnConfig::cpu();
    let cpu_feats = ActorMapConfig {
        map_range: 25.0,
        max_actors: 12,
        ..ActorMapConfig::default()
    };
    write(&root.join("lanegcn_cpu"), &cpu, &cpu_feats, &[7], 301)?;
    Ok(())
}
