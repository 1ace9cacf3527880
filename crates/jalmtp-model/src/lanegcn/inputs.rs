//! LaneGCN's inputs as tensors: an [`ActorMapBatch`] checked against the config, its edge
//! lists as index tensors, and the (target, context) pairs of the fusion blocks, found on the
//! CPU from the positions and the radii (within a scenario only).

use burn::prelude::*;
use jalmtp_data::features::ActorMapBatch;

use super::config::LaneGcnConfig;
use crate::error::{ModelError, Result};
use crate::network::inputs::tensor;

/// Index pairs: `u` receives from `v` (LaneGCN's `index_add_(0, u, f(x[v]))`).
#[derive(Debug, Clone)]
pub struct Pairs {
    /// Receiving rows.
    pub u: Tensor<1, Int>,
    /// Sending rows.
    pub v: Tensor<1, Int>,
    /// Number of pairs (> 0).
    pub len: usize,
}

impl Pairs {
    /// `None` when `pairs` is empty (an index tensor of length 0 is never built).
    pub fn new(pairs: &[[u32; 2]], device: &Device) -> Option<Pairs> {
        if pairs.is_empty() {
            return None;
        }
        let col = |i: usize| {
            let v: Vec<i64> = pairs.iter().map(|p| i64::from(p[i])).collect();
            Tensor::<1, Int>::from_data(TensorData::new(v, [pairs.len()]), device)
        };
        Some(Pairs {
            u: col(0),
            v: col(1),
            len: pairs.len(),
        })
    }
}

/// The lane nodes of a batch (at least one).
#[derive(Debug, Clone)]
pub struct MapGraph {
    /// Node positions `[V, 2]`.
    pub ctrs: Tensor<2>,
    /// Segment vectors `[V, 2]`.
    pub feats: Tensor<2>,
    /// Flags `[V, 4]`.
    pub meta: Tensor<2>,
    /// Predecessor relations per dilation (`None`: no edge).
    pub pre: Vec<Option<Pairs>>,
    /// Successor relations per dilation.
    pub suc: Vec<Option<Pairs>>,
    /// Left relations.
    pub left: Option<Pairs>,
    /// Right relations.
    pub right: Option<Pairs>,
}

/// LaneGCN's inputs of a batch, agent frame.
#[derive(Debug, Clone)]
pub struct LaneGcnInputs {
    /// Scenarios `B`.
    pub batch_size: usize,
    /// Actor row ranges per scenario `[B + 1]`.
    pub actor_offsets: Vec<usize>,
    /// Actor histories `[A, T_p, 3]`.
    pub actors: Tensor<3>,
    /// Actor positions `[A, 2]`.
    pub actor_ctrs: Tensor<2>,
    /// Actor futures `[A, T_f, 2]` (zeros without ground truth).
    pub future: Tensor<3>,
    /// Future validity `[A, T_f]`.
    pub future_mask: Tensor<2>,
    /// The futures as plain values `[A, T_f, 2]` (the loss picks modes with them).
    pub future_values: Vec<f32>,
    /// The future validity as plain values `[A, T_f]` (the loss picks rows and steps with it).
    pub future_mask_values: Vec<f32>,
    /// Lane nodes, `None` when no scenario of the batch has one.
    pub graph: Option<MapGraph>,
    /// Actor-to-lane pairs (`u`: node, `v`: actor) within `actor2map_dist`.
    pub a2m: Option<Pairs>,
    /// Lane-to-actor pairs (`u`: actor, `v`: node) within `map2actor_dist`.
    pub m2a: Option<Pairs>,
    /// Actor-to-actor pairs within `actor2actor_dist` (every actor with itself too).
    pub a2a: Option<Pairs>,
    /// `[A, actor_channels]`: 1 on the rows of the actors of a scenario without lane nodes in
    /// a batch that has some, 0 elsewhere; `None` when there is no such scenario. LaneGCN's
    /// `Att` skips its norm when the whole batch has no context row, so without this such a
    /// scenario would forecast differently alone and beside others; with it, its actors take
    /// that branch in the lane-to-actor block whatever the batch.
    pub m2a_without_map: Option<Tensor<2>>,
}

/// The rows of actors whose scenario has no lane node, as [`LaneGcnInputs::m2a_without_map`].
fn actors_without_map(
    actor_offsets: &[usize],
    node_offsets: &[usize],
    channels: usize,
    device: &Device,
) -> Option<Tensor<2>> {
    let empty = |w: &[usize]| w[0] == w[1];
    let nodes = node_offsets.windows(2);
    if nodes.clone().all(empty) || !nodes.clone().any(empty) {
        return None;
    }
    let a = actor_offsets.last().copied().unwrap_or(0);
    let mut mask = vec![0.0f32; a * channels];
    for (rows, nodes) in actor_offsets.windows(2).zip(nodes) {
        if empty(nodes) {
            mask[rows[0] * channels..rows[1] * channels].fill(1.0);
        }
    }
    Some(Tensor::from_data(
        TensorData::new(mask, [a, channels]),
        device,
    ))
}

/// Pairs `(target, context)` of each scenario whose positions are within `radius` (`<=`, as
/// LaneGCN), rows indexed into the concatenated targets and contexts.
fn pairs_within(
    targets: &[f32],
    target_offsets: &[usize],
    context: &[f32],
    context_offsets: &[usize],
    radius: f32,
) -> Vec<[u32; 2]> {
    let r2 = radius * radius;
    let mut out = Vec::new();
    for (t, c) in target_offsets.windows(2).zip(context_offsets.windows(2)) {
        for i in t[0]..t[1] {
            let (x, y) = (targets[2 * i], targets[2 * i + 1]);
            for j in c[0]..c[1] {
                let (dx, dy) = (x - context[2 * j], y - context[2 * j + 1]);
                if dx * dx + dy * dy <= r2 {
                    out.push([i as u32, j as u32]);
                }
            }
        }
    }
    out
}

impl LaneGcnInputs {
    /// Converts `batch` for a network of `cfg`, checking every array's length and that the
    /// offsets and edges are consistent.
    pub fn from_batch(batch: &ActorMapBatch, cfg: &LaneGcnConfig, device: &Device) -> Result<Self> {
        let b = batch.batch_size;
        let shape_err = |field: &'static str, want: usize, got: usize| ModelError::Shape {
            field,
            shape: "the batch's offsets".into(),
            expected: want,
            got,
        };
        if b == 0 {
            return Err(shape_err("batch_size", 1, 0));
        }
        let offsets_ok =
            |o: &[usize]| o.len() == b + 1 && o[0] == 0 && o.windows(2).all(|w| w[0] <= w[1]);
        if !offsets_ok(&batch.actor_offsets) {
            return Err(shape_err("actor_offsets", b + 1, batch.actor_offsets.len()));
        }
        if !offsets_ok(&batch.node_offsets) {
            return Err(shape_err("node_offsets", b + 1, batch.node_offsets.len()));
        }
        if batch.actor_offsets.windows(2).any(|w| w[0] == w[1]) {
            return Err(shape_err("actor_offsets", 1, 0));
        }
        let (tp, tf) = (cfg.obs_len, cfg.fut_len);
        let a = batch.actor_offsets[b];
        let v = batch.node_offsets[b];
        let actors = tensor("actors", &batch.actors, [a, tp, 3], device)?;
        let actor_ctrs = tensor("actor_ctrs", &batch.actor_ctrs, [a, 2], device)?;
        let future = tensor("actor_future", &batch.actor_future, [a, tf, 2], device)?;
        let future_mask = tensor(
            "actor_future_mask",
            &batch.actor_future_mask,
            [a, tf],
            device,
        )?;
        let nodes = &batch.lane_nodes;
        for (field, got) in [
            ("node_ctrs", nodes.ctrs.len()),
            ("node_feats", nodes.feats.len()),
        ] {
            if got != v * 2 {
                return Err(shape_err(field, v * 2, got));
            }
        }
        if nodes.meta.len() != v * 4 {
            return Err(shape_err("node_meta", v * 4, nodes.meta.len()));
        }
        if nodes.pre.len() != cfg.num_scales || nodes.suc.len() != cfg.num_scales {
            return Err(shape_err(
                "pre / suc",
                cfg.num_scales,
                nodes.pre.len().min(nodes.suc.len()),
            ));
        }
        for e in nodes.edges() {
            if let Some(bad) = e.iter().find(|p| p[0] as usize >= v || p[1] as usize >= v) {
                return Err(ModelError::Config(format!(
                    "lane-node edge {bad:?} points past the batch's {v} nodes"
                )));
            }
        }
        let graph = if v == 0 {
            None
        } else {
            Some(MapGraph {
                ctrs: tensor("node_ctrs", &nodes.ctrs, [v, 2], device)?,
                feats: tensor("node_feats", &nodes.feats, [v, 2], device)?,
                meta: tensor("node_meta", &nodes.meta, [v, 4], device)?,
                pre: nodes.pre.iter().map(|e| Pairs::new(e, device)).collect(),
                suc: nodes.suc.iter().map(|e| Pairs::new(e, device)).collect(),
                left: Pairs::new(&nodes.left, device),
                right: Pairs::new(&nodes.right, device),
            })
        };
        let within = |t: &[f32], to: &[usize], c: &[f32], co: &[usize], r: f32| {
            Pairs::new(&pairs_within(t, to, c, co, r), device)
        };
        let (ac, ao, nc, no) = (
            &batch.actor_ctrs,
            &batch.actor_offsets,
            &nodes.ctrs,
            &batch.node_offsets,
        );
        Ok(LaneGcnInputs {
            batch_size: b,
            actor_offsets: batch.actor_offsets.clone(),
            actors,
            actor_ctrs,
            future,
            future_mask,
            future_values: batch.actor_future.clone(),
            future_mask_values: batch.actor_future_mask.clone(),
            graph,
            a2m: within(nc, no, ac, ao, cfg.actor2map_dist),
            m2a: within(ac, ao, nc, no, cfg.map2actor_dist),
            a2a: within(ac, ao, ac, ao, cfg.actor2actor_dist),
            m2a_without_map: actors_without_map(ao, no, cfg.actor_channels, device),
        })
    }

    /// Number of actors `A` in the batch.
    pub fn num_actors(&self) -> usize {
        self.actor_offsets.last().copied().unwrap_or(0)
    }

    /// The focal agents' rows (the first actor of each scenario) `[B]`.
    pub fn focal_rows(&self) -> Vec<usize> {
        self.actor_offsets[..self.batch_size].to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_stay_inside_their_scenario() {
        // Two scenarios: targets 0-1 | 2, contexts 0 | 1-2; every position at the origin.
        let t = [0.0f32; 6];
        let c = [0.0f32, 0.0, 0.0, 0.0, 5.0, 0.0];
        let p = pairs_within(&t, &[0, 2, 3], &c, &[0, 1, 3], 4.0);
        assert_eq!(p, vec![[0, 0], [1, 0], [2, 1]]);
        let p = pairs_within(&t, &[0, 2, 3], &c, &[0, 1, 3], 5.0);
        assert_eq!(p.last(), Some(&[2, 2]), "the radius is inclusive");
    }
}
