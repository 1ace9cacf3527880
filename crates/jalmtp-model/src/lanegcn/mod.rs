//! LaneGCN (Liang et al., "Learning Lane Graph Representations for Motion Forecasting", ECCV
//! 2020) in burn, beside JAL-MTP: ActorNet over every actor's history, MapNet over the lane
//! nodes of the local map, the four fusion blocks (actor-to-lane, lane-to-lane, lane-to-actor,
//! actor-to-actor) and the multimodal header, trained with the max-margin and smooth-L1 loss
//! on every actor with a future.
//!
//! Inputs come from the same scenario and lane-graph pipeline as JAL-MTP's, through
//! `jalmtp_data::features::actor_map` (the whole local map, not lane proposals). Where this
//! differs from uber-research/LaneGCN, and why:
//! - The frame is JAL-MTP's [`jalmtp_data::features::AgentFrame`] (heading from the last
//!   observed displacements, the lane direction for a standing agent), not the last
//!   displacement alone, so both networks see the same rotation.
//! - ActorNet upsamples each pyramid level to the exact length of the one below instead of
//!   doubling it: the same for Argoverse 1's 20 steps, and it makes Argoverse 2's 50 work.
//! - Argoverse 2 maps have no turn direction or traffic control: those node flags are 0 there
//!   (LaneGCN reads them from Argoverse 1).
//! - Fusion pairs are found per scenario; LaneGCN's `Att` shifts its row counters only for
//!   scenarios that have a pair, which misaligns the rows of a later scenario in a batch where
//!   an earlier one has none. With context rows but no pair in the whole batch the targets are
//!   normed (LaneGCN fails on the empty concatenation).
//! - LaneGCN's `Att` skips its norm when the whole batch has no context row, so a scenario
//!   without lane nodes forecast alone (as `jalmtp predict` does) and in a batch with others
//!   (as `Forecaster.predict` and validation do) came out differently. Here its actors take
//!   the no-context branch of the lane-to-actor block in every batch
//!   ([`LaneGcnInputs::m2a_without_map`]); batches where every scenario has nodes, which is all
//!   the parity fixtures hold, are unchanged.
//! - The header does not sort the modes by score (the loss does not depend on their order;
//!   prediction sorts), and the scores become probabilities by a softmax with a fitted
//!   temperature (LaneGCN reports raw scores), so the probability metrics mean something.
//! - Lanes past `max_nodes` (farthest first) and actors past `max_actors` are dropped, so no
//!   map can make one scenario allocate without bound.
//! - The loss is taken in the agent frame; LaneGCN rotates its outputs back to the map frame
//!   first. The regression's smooth L1 acts per coordinate, so the two differ slightly: here
//!   x is along the agent's heading whatever the map's orientation.
//! - The node-level left / right relations are not in LaneGCN's released code (only in its
//!   preprocessed data, named `crs_dist6_angle90`); they follow the rule its forks
//!   reconstruct: the nearest node within 6 m on the neighbour lane or its predecessors and
//!   successors, the two directions within 45 degrees
//!   (`jalmtp_data::features::actor_map`).

pub mod actor;
pub mod config;
pub mod fusion;
pub mod header;
pub mod inputs;
pub mod layers;
pub mod loss;
pub mod map;

use burn::prelude::*;

pub use config::{LaneGcnConfig, LaneGcnTag};
pub use inputs::{LaneGcnInputs, MapGraph, Pairs};
pub use loss::{LaneGcnLoss, lanegcn_loss};

use crate::error::{ModelError, Result};
use actor::ActorNet;
use fusion::{A2M, M2M, ToActor};
use header::PredNet;
use map::MapNet;

/// Raw outputs for every actor of a batch.
#[derive(Debug, Clone)]
pub struct LaneGcnOutput {
    /// Trajectories `[A, K, T_f, 2]`, agent frame.
    pub reg: Tensor<4>,
    /// Scores `[A, K]`.
    pub cls: Tensor<2>,
}

/// The K forecasts of each scenario's focal agent, best first, as plain values.
#[derive(Debug, Clone, PartialEq)]
pub struct FocalTopK {
    /// Forecasts per scenario.
    pub k: usize,
    /// `[B, k, T_f, 2]`, agent frame.
    pub trajectories: Vec<f32>,
    /// `[B, k]`, each row sums to 1.
    pub probabilities: Vec<f32>,
}

/// The LaneGCN network.
#[derive(Module, Debug)]
pub struct LaneGcn {
    /// Actor encoder.
    pub actor_net: ActorNet,
    /// Lane-node encoder.
    pub map_net: MapNet,
    /// Actor-to-lane fusion.
    pub a2m: A2M,
    /// Lane-to-lane fusion.
    pub m2m: M2M,
    /// Lane-to-actor fusion.
    pub m2a: ToActor,
    /// Actor-to-actor fusion.
    pub a2a: ToActor,
    /// Multimodal header.
    pub pred_net: PredNet,
    #[module(skip)]
    config: LaneGcnConfig,
}

impl LaneGcn {
    /// New network with freshly initialised weights on `device`.
    pub fn new(cfg: &LaneGcnConfig, device: &Device) -> Result<Self> {
        cfg.validate()?;
        Ok(LaneGcn {
            actor_net: ActorNet::new(cfg, device),
            map_net: MapNet::new(cfg, device),
            a2m: A2M::new(cfg, device),
            m2m: M2M::new(cfg, device),
            m2a: ToActor::new(cfg, cfg.map_channels, device),
            a2a: ToActor::new(cfg, cfg.actor_channels, device),
            pred_net: PredNet::new(cfg, device),
            config: cfg.clone(),
        })
    }

    /// The configuration the network was built with.
    pub fn config(&self) -> &LaneGcnConfig {
        &self.config
    }

    /// The same weights with another score temperature (checked by the caller: > 0).
    pub fn with_temperature(mut self, temperature: f32) -> Self {
        self.config.score_temperature = temperature;
        self
    }

    /// Forward pass over every actor of the batch.
    pub fn forward(&self, x: &LaneGcnInputs) -> LaneGcnOutput {
        let ctrs = &x.actor_ctrs;
        let mut actors = self.actor_net.forward(x.actors.clone());
        if let Some(g) = &x.graph {
            let nodes = self.map_net.forward(g);
            let nodes = self.a2m.forward(nodes, g, &actors, ctrs, &x.a2m);
            let nodes = self.m2m.forward(nodes, g);
            actors = self.m2a.forward(
                actors,
                ctrs,
                Some((&nodes, &g.ctrs)),
                &x.m2a,
                false,
                x.m2a_without_map.as_ref(),
            );
        } else {
            actors = self.m2a.forward(actors, ctrs, None, &None, false, None);
        }
        let actors = self.a2a.forward(actors, ctrs, None, &x.a2a, true, None);
        let (reg, cls) = self.pred_net.forward(actors, ctrs);
        LaneGcnOutput { reg, cls }
    }

    /// The `k` most probable forecasts of each focal agent: scores softmaxed with the
    /// config's temperature (in f64), sorted (ties by mode), the kept ones renormalised.
    /// Errors unless `1 <= k <= K`.
    pub fn focal_top_k(
        &self,
        out: &LaneGcnOutput,
        x: &LaneGcnInputs,
        k: usize,
    ) -> Result<FocalTopK> {
        let [_, modes, t, _] = out.reg.dims();
        if k == 0 || k > modes {
            return Err(ModelError::Config(format!(
                "k must be in 1..={modes} (LaneGCN's modes), got {k}"
            )));
        }
        let err = |e: burn::tensor::TensorReadError| {
            ModelError::Config(format!("reading the outputs: {e:?}"))
        };
        let reg = out.reg.clone().try_into_vec_as::<f32>().map_err(err)?;
        let cls = out.cls.clone().try_into_vec_as::<f32>().map_err(err)?;
        let temp = f64::from(self.config.score_temperature.max(1e-6));
        let mut trajectories = Vec::with_capacity(x.batch_size * k * t * 2);
        let mut probabilities = Vec::with_capacity(x.batch_size * k);
        for r in x.focal_rows() {
            let s: Vec<f64> = (0..modes)
                .map(|m| f64::from(cls[r * modes + m]) / temp)
                .collect();
            let max = s.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let w: Vec<f64> = s.iter().map(|v| (v - max).exp()).collect();
            let mut order: Vec<usize> = (0..modes).collect();
            order.sort_by(|&a, &b| w[b].total_cmp(&w[a]).then(a.cmp(&b)));
            order.truncate(k);
            let kept: f64 = order.iter().map(|&m| w[m]).sum();
            for &m in &order {
                probabilities.push((w[m] / kept.max(1e-300)) as f32);
                let p = (r * modes + m) * t * 2;
                trajectories.extend_from_slice(&reg[p..p + t * 2]);
            }
        }
        Ok(FocalTopK {
            k,
            trajectories,
            probabilities,
        })
    }
}

#[cfg(test)]
mod tests;
