//! Lane selector and trajectory selector (module 6).

use burn::prelude::*;

use crate::network::layers::Mlp;

/// 2-layer MLP on the encoder's final top-layer state `h^i` -> one score per lane.
#[derive(Module, Debug)]
pub struct LaneSelector {
    /// d -> d -> 1.
    pub mlp: Mlp,
}

impl LaneSelector {
    /// New selector with hidden size `d`.
    pub fn new(d: usize, device: &Device) -> Self {
        LaneSelector {
            mlp: Mlp::new(d, d, 1, device),
        }
    }

    /// `h [B, N, d]` -> logits `[B, N]`.
    pub fn forward(&self, h: Tensor<3>) -> Tensor<2> {
        let [b, n, _] = h.dims();
        self.mlp.forward(h).reshape([b, n])
    }
}

/// 2-layer MLP on (decoder final top-layer state || flattened trajectory) -> one score per mode.
#[derive(Module, Debug)]
pub struct TrajectorySelector {
    /// (d + 2 T_f) -> d -> 1.
    pub mlp: Mlp,
}

impl TrajectorySelector {
    /// New selector with hidden size `d` for `T_f = fut_len`.
    pub fn new(d: usize, fut_len: usize, device: &Device) -> Self {
        TrajectorySelector {
            mlp: Mlp::new(d + 2 * fut_len, d, 1, device),
        }
    }

    /// `h [B, N, K, d]`, `traj [B, N, K, T_f, 2]` -> logits `[B, N, K]`.
    pub fn forward(&self, h: Tensor<4>, traj: Tensor<5>) -> Tensor<3> {
        let [b, n, k, t, _] = traj.dims();
        let x = Tensor::cat(vec![h, traj.reshape([b, n, k, t * 2])], 3);
        self.mlp.forward(x).reshape([b, n, k])
    }
}
