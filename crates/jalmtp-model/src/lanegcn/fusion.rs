//! FusionNet (LaneGCN Sec. 3.3): actor-to-lane, lane-to-lane, lane-to-actor and actor-to-actor
//! blocks. The "attention" of the paper is LaneGCN's `Att`: for every (target, context) pair
//! within a radius, a message from the pair's offset, the target's query and the context's
//! feature is added to the target (a sum, no softmax), then norm, ReLU, a linear layer with
//! norm and a residual connection.

use burn::nn::{GroupNorm, Linear};
use burn::prelude::*;
use burn::tensor::IndexingUpdateOp;
use burn::tensor::activation::relu;

use super::config::LaneGcnConfig;
use super::inputs::{MapGraph, Pairs};
use super::layers::{LinearGn, linear_no_bias, norm};
use super::map::{LaneConv, PointEmbed};

/// LaneGCN's `Att(n_agt, n_ctx)`: context rows passed to target rows.
#[derive(Module, Debug)]
pub struct Att {
    /// Embedding of the offset target - context.
    pub dist: PointEmbed,
    /// The target's query.
    pub query: LinearGn,
    /// First message layer over `(offset, query, context)` `[3 n_ctx, n_agt]`, with norm.
    pub ctx0: LinearGn,
    /// Second message layer (no bias, no norm).
    pub ctx1: Linear,
    /// The target's own transform.
    pub agt: Linear,
    /// Norm of the sum.
    pub norm: GroupNorm,
    /// Output layer with norm (no activation; the residual's ReLU follows).
    pub linear: LinearGn,
}

impl Att {
    /// New block with `n_agt` target and `n_ctx` context channels.
    pub fn new(n_agt: usize, n_ctx: usize, device: &Device) -> Self {
        Att {
            dist: PointEmbed::new(n_ctx, true, device),
            query: LinearGn::new(n_agt, n_ctx, true, device),
            ctx0: LinearGn::new(3 * n_ctx, n_agt, true, device),
            ctx1: linear_no_bias(n_agt, n_agt, device),
            agt: linear_no_bias(n_agt, n_agt, device),
            norm: norm(n_agt, device),
            linear: LinearGn::new(n_agt, n_agt, false, device),
        }
    }

    /// Targets `agts [R, n_agt]` at `agt_ctrs [R, 2]` receive from `ctx [S, n_ctx]` at
    /// `ctx_ctrs [S, 2]` over `pairs` (`u`: target row, `v`: context row).
    ///
    /// With no context row at all (`ctx` is `None`) the norm is skipped, as LaneGCN's
    /// `len(ctx) == 0` branch does; with context rows but no pair within the radius, the
    /// targets only get their own transform, normed (LaneGCN fails on an empty `torch.cat`).
    /// The first message layer over the concatenation `(offset, query, context)` is applied as
    /// three products with the matching rows of its weight, the query and context ones before
    /// the gather (the same sum).
    ///
    /// `no_context` (`[R, n_agt]`, 1 on some rows) sends those rows through the no-context
    /// branch although the batch has context: the targets of a scenario without any context
    /// row then get what they get when their scenario is the whole batch.
    pub fn forward(
        &self,
        agts: Tensor<2>,
        agt_ctrs: &Tensor<2>,
        ctx: Option<(&Tensor<2>, &Tensor<2>)>,
        pairs: &Option<Pairs>,
        no_context: Option<&Tensor<2>>,
    ) -> Tensor<2> {
        let res = agts.clone();
        let mut a = self.agt.forward(agts.clone());
        let Some((ctx, ctx_ctrs)) = ctx else {
            let h = self.linear.forward(relu(a));
            return relu(h + res);
        };
        if let Some(p) = pairs {
            let n_ctx = ctx.dims()[1];
            let w = self.ctx0.linear.weight.val();
            let (w_d, w_q, w_c) = (
                w.clone().narrow(0, 0, n_ctx),
                w.clone().narrow(0, n_ctx, n_ctx),
                w.narrow(0, 2 * n_ctx, n_ctx),
            );
            let offset =
                agt_ctrs.clone().select(0, p.u.clone()) - ctx_ctrs.clone().select(0, p.v.clone());
            let d = self.dist.forward(offset).matmul(w_d);
            let q = self.query.forward(agts).matmul(w_q).select(0, p.u.clone());
            let c = ctx.clone().matmul(w_c).select(0, p.v.clone());
            let m = relu(self.ctx0.norm.forward(d + q + c));
            let m = self.ctx1.forward(m);
            a = a.select_assign(0, p.u.clone(), m, IndexingUpdateOp::Add);
        }
        let h = match no_context {
            None => relu(self.norm.forward(a)),
            Some(m) => {
                let with = m.clone().neg().add_scalar(1.0);
                relu(self.norm.forward(a.clone())) * with + relu(a) * m.clone()
            }
        };
        let h = self.linear.forward(h);
        relu(h + res)
    }
}

/// Actor-to-lane: node meta flags joined to the node features, then `fusion_layers` `Att`
/// blocks from the actors within `actor2map_dist`.
#[derive(Module, Debug)]
pub struct A2M {
    /// `Linear(n_map + 4, n_map)` with norm and ReLU over `(feature, left turn, right turn,
    /// control, intersection)`.
    pub meta: LinearGn,
    /// Attention blocks.
    pub att: Vec<Att>,
}

/// Node flags per node: left turn, right turn, traffic control, intersection.
pub const NODE_META: usize = 4;

impl A2M {
    /// New block of `cfg`'s sizes.
    pub fn new(cfg: &LaneGcnConfig, device: &Device) -> Self {
        A2M {
            meta: LinearGn::new(cfg.map_channels + NODE_META, cfg.map_channels, true, device),
            att: (0..cfg.fusion_layers)
                .map(|_| Att::new(cfg.map_channels, cfg.actor_channels, device))
                .collect(),
        }
    }

    /// Node features `[V, n_map]` updated from the actors `[A, n_actor]`.
    pub fn forward(
        &self,
        nodes: Tensor<2>,
        graph: &MapGraph,
        actors: &Tensor<2>,
        actor_ctrs: &Tensor<2>,
        pairs: &Option<Pairs>,
    ) -> Tensor<2> {
        let mut feat = self
            .meta
            .forward(Tensor::cat(vec![nodes, graph.meta.clone()], 1));
        for a in &self.att {
            feat = a.forward(feat, &graph.ctrs, Some((actors, actor_ctrs)), pairs, None);
        }
        feat
    }
}

/// Lane-to-lane: `map_layers` more LaneGraphCNN layers.
#[derive(Module, Debug)]
pub struct M2M {
    /// The layers.
    pub layers: Vec<LaneConv>,
}

impl M2M {
    /// New block of `cfg`'s sizes.
    pub fn new(cfg: &LaneGcnConfig, device: &Device) -> Self {
        M2M {
            layers: (0..cfg.map_layers)
                .map(|_| LaneConv::new(cfg.map_channels, cfg.num_scales, device))
                .collect(),
        }
    }

    /// `[V, n_map] -> [V, n_map]`.
    pub fn forward(&self, mut feat: Tensor<2>, graph: &MapGraph) -> Tensor<2> {
        for l in &self.layers {
            feat = l.forward(feat, graph);
        }
        feat
    }
}

/// Lane-to-actor (from nodes within `map2actor_dist`) or actor-to-actor (within
/// `actor2actor_dist`, every actor itself included): `fusion_layers` `Att` blocks.
#[derive(Module, Debug)]
pub struct ToActor {
    /// Attention blocks.
    pub att: Vec<Att>,
}

impl ToActor {
    /// New block: actors of `n_actor` channels receiving from rows of `n_ctx` channels.
    pub fn new(cfg: &LaneGcnConfig, n_ctx: usize, device: &Device) -> Self {
        ToActor {
            att: (0..cfg.fusion_layers)
                .map(|_| Att::new(cfg.actor_channels, n_ctx, device))
                .collect(),
        }
    }

    /// Actors `[A, n_actor]` updated from `ctx` (`None`: no context row in the batch);
    /// `ctx` is the actors themselves (updated block by block) when `self_context`;
    /// `no_context` as [`Att::forward`]'s.
    pub fn forward(
        &self,
        mut actors: Tensor<2>,
        actor_ctrs: &Tensor<2>,
        ctx: Option<(&Tensor<2>, &Tensor<2>)>,
        pairs: &Option<Pairs>,
        self_context: bool,
        no_context: Option<&Tensor<2>>,
    ) -> Tensor<2> {
        for a in &self.att {
            actors = if self_context {
                let c = actors.clone();
                a.forward(
                    actors,
                    actor_ctrs,
                    Some((&c, actor_ctrs)),
                    pairs,
                    no_context,
                )
            } else {
                a.forward(actors, actor_ctrs, ctx, pairs, no_context)
            };
        }
        actors
    }
}
