//! The multimodal header (LaneGCN Sec. 3.4): K regression branches, each a residual block and
//! a linear layer to `T_f` offsets from the actor's position, and a score per trajectory from
//! the actor's feature joined to the offset of the trajectory's endpoint (`AttDest`).

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;

use super::config::LaneGcnConfig;
use super::layers::{LinearGn, LinearRes};
use super::map::PointEmbed;

/// One regression branch: `LinearRes`, then `Linear(n, 2 T_f)` with bias.
#[derive(Module, Debug)]
pub struct RegBranch {
    /// Residual block.
    pub res: LinearRes,
    /// Output layer.
    pub out: Linear,
}

/// LaneGCN's `AttDest`: the offset actor - endpoint, embedded, joined to the actor feature.
#[derive(Module, Debug)]
pub struct AttDest {
    /// Embedding of the offset.
    pub dist: PointEmbed,
    /// `Linear(2 n, n)` with norm and ReLU over `(offset embedding, actor feature)`.
    pub agt: LinearGn,
}

/// The header: regression branches, endpoint attention, score head.
#[derive(Module, Debug)]
pub struct PredNet {
    /// One branch per mode.
    pub pred: Vec<RegBranch>,
    /// Endpoint attention.
    pub att_dest: AttDest,
    /// Score head residual block.
    pub cls_res: LinearRes,
    /// Score head output `Linear(n, 1)` with bias.
    pub cls_out: Linear,
    #[module(skip)]
    fut_len: usize,
}

impl PredNet {
    /// New header of `cfg`'s modes, `T_f` and `actor_channels`.
    pub fn new(cfg: &LaneGcnConfig, device: &Device) -> Self {
        let n = cfg.actor_channels;
        PredNet {
            pred: (0..cfg.modes)
                .map(|_| RegBranch {
                    res: LinearRes::new(n, device),
                    out: LinearConfig::new(n, 2 * cfg.fut_len).init(device),
                })
                .collect(),
            att_dest: AttDest {
                dist: PointEmbed::new(n, true, device),
                agt: LinearGn::new(2 * n, n, true, device),
            },
            cls_res: LinearRes::new(n, device),
            cls_out: LinearConfig::new(n, 1).init(device),
            fut_len: cfg.fut_len,
        }
    }

    /// Trajectories `[A, K, T_f, 2]` (agent frame: the actors' positions added) and scores
    /// `[A, K]` of actors `[A, n]` at `ctrs [A, 2]`.
    ///
    /// The endpoints enter the score detached, as in LaneGCN. The modes are not sorted by
    /// score here (LaneGCN sorts them in its header): the loss does not depend on their
    /// order, and prediction sorts.
    pub fn forward(&self, actors: Tensor<2>, ctrs: &Tensor<2>) -> (Tensor<4>, Tensor<2>) {
        let [a, n] = actors.dims();
        let (k, t) = (self.pred.len(), self.fut_len);
        let reg: Vec<Tensor<3>> = self
            .pred
            .iter()
            .map(|b| {
                b.out
                    .forward(b.res.forward(actors.clone()))
                    .reshape([a, 1, 2 * t])
            })
            .collect();
        let reg = Tensor::cat(reg, 1).reshape([a, k, t, 2]) + ctrs.clone().reshape([a, 1, 1, 2]);
        let dest = reg.clone().narrow(2, t - 1, 1).reshape([a, k, 2]).detach();
        let offset = (ctrs.clone().reshape([a, 1, 2]) - dest).reshape([a * k, 2]);
        let d = self.att_dest.dist.forward(offset);
        let rep = actors
            .reshape([a, 1, n])
            .repeat_dim(1, k)
            .reshape([a * k, n]);
        let feats = self.att_dest.agt.forward(Tensor::cat(vec![d, rep], 1));
        let cls = self
            .cls_out
            .forward(self.cls_res.forward(feats))
            .reshape([a, k]);
        (reg, cls)
    }
}
