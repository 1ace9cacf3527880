//! MapNet: LaneGraphCNN over the lane nodes (LaneGCN Sec. 3.2). Each layer sums, per node, its
//! own transform and one transform per relation (predecessor and successor at every dilation,
//! left, right) of the nodes it receives from, then norm, ReLU, a linear layer with norm and
//! a residual connection. The same layer is the lane-to-lane block of the fusion net.

use burn::nn::{GroupNorm, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::IndexingUpdateOp;
use burn::tensor::activation::relu;

use super::config::LaneGcnConfig;
use super::inputs::{MapGraph, Pairs};
use super::layers::{LinearGn, linear_no_bias, norm};

/// One LaneGraphCNN layer (LaneGCN's `fuse[key][i]`).
#[derive(Module, Debug)]
pub struct LaneConv {
    /// The node's own transform.
    pub ctr: Linear,
    /// Predecessor transforms, one per dilation.
    pub pre: Vec<Linear>,
    /// Successor transforms, one per dilation.
    pub suc: Vec<Linear>,
    /// Left-neighbour transform.
    pub left: Linear,
    /// Right-neighbour transform.
    pub right: Linear,
    /// Norm of the sum.
    pub norm: GroupNorm,
    /// Output linear layer with norm (no activation; the residual's ReLU follows).
    pub ctr2: LinearGn,
}

impl LaneConv {
    /// New layer on `c` channels with `scales` dilations.
    pub fn new(c: usize, scales: usize, device: &Device) -> Self {
        let lin = || linear_no_bias(c, c, device);
        LaneConv {
            ctr: lin(),
            pre: (0..scales).map(|_| lin()).collect(),
            suc: (0..scales).map(|_| lin()).collect(),
            left: lin(),
            right: lin(),
            norm: norm(c, device),
            ctr2: LinearGn::new(c, c, false, device),
        }
    }

    /// `[V, c] -> [V, c]`.
    ///
    /// Every transform is applied to all nodes in one matrix product (the weights side by
    /// side), then each relation's rows are gathered at its senders and added at its
    /// receivers: `W feat[v]` gathered equals `(feat W)[v]`, so this is LaneGCN's sum.
    pub fn forward(&self, feat: Tensor<2>, graph: &MapGraph) -> Tensor<2> {
        let [_, c] = feat.dims();
        let mut weights = vec![self.ctr.weight.val()];
        let mut relations: Vec<&Option<Pairs>> = Vec::new();
        for (s, (p, q)) in self.pre.iter().zip(&self.suc).enumerate() {
            weights.push(p.weight.val());
            relations.push(graph.pre.get(s).unwrap_or(&None));
            weights.push(q.weight.val());
            relations.push(graph.suc.get(s).unwrap_or(&None));
        }
        weights.push(self.left.weight.val());
        relations.push(&graph.left);
        weights.push(self.right.weight.val());
        relations.push(&graph.right);
        let y = feat.clone().matmul(Tensor::cat(weights, 1));
        let mut temp = y.clone().narrow(1, 0, c);
        for (r, rel) in relations.iter().enumerate() {
            if let Some(p) = rel {
                let msg = y.clone().narrow(1, (r + 1) * c, c).select(0, p.v.clone());
                temp = temp.select_assign(0, p.u.clone(), msg, IndexingUpdateOp::Add);
            }
        }
        let h = self.ctr2.forward(relu(self.norm.forward(temp)));
        relu(h + feat)
    }
}

/// The two-layer input embedding of a node coordinate: `Linear(2, c)` with bias, ReLU,
/// `Linear(c, c)` with norm.
#[derive(Module, Debug)]
pub struct PointEmbed {
    /// First layer (with bias).
    pub l1: Linear,
    /// Second layer with norm, no activation.
    pub l2: LinearGn,
}

impl PointEmbed {
    /// New embedding into `c` channels.
    pub fn new(c: usize, act: bool, device: &Device) -> Self {
        PointEmbed {
            l1: LinearConfig::new(2, c).init(device),
            l2: LinearGn::new(c, c, act, device),
        }
    }

    /// `[R, 2] -> [R, c]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        self.l2.forward(relu(self.l1.forward(x)))
    }
}

/// MapNet: `relu(embed(ctrs) + embed(segment vectors))`, then `map_layers` LaneGraphCNN layers.
#[derive(Module, Debug)]
pub struct MapNet {
    /// Embedding of the node positions.
    pub input: PointEmbed,
    /// Embedding of the segment vectors.
    pub seg: PointEmbed,
    /// LaneGraphCNN layers.
    pub layers: Vec<LaneConv>,
}

impl MapNet {
    /// New MapNet of `cfg`'s `map_channels`, `num_scales` and `map_layers`.
    pub fn new(cfg: &LaneGcnConfig, device: &Device) -> Self {
        let c = cfg.map_channels;
        MapNet {
            input: PointEmbed::new(c, false, device),
            seg: PointEmbed::new(c, false, device),
            layers: (0..cfg.map_layers)
                .map(|_| LaneConv::new(c, cfg.num_scales, device))
                .collect(),
        }
    }

    /// Node features `[V, map_channels]`.
    pub fn forward(&self, graph: &MapGraph) -> Tensor<2> {
        let mut feat =
            relu(self.input.forward(graph.ctrs.clone()) + self.seg.forward(graph.feats.clone()));
        for l in &self.layers {
            feat = l.forward(feat, graph);
        }
        feat
    }
}
