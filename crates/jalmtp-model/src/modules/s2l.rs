//! Social-to-lane message passing (module 3, eq. 3).
//!
//! For each lane node `h` and each related agent `j` (rollout within the relation radius):
//! `phi_agg(l_h || MLP(p_h - r_j) || S_j)`, summed over `j`, added to `l_h`; then
//! `l~ = u + Conv1d(phi_res(u))` with `u = l + sum` (a residual, so lanes with no related agent
//! keep their encoding).
//!
//! Exact rewrites (`MODEL.md`, "What it costs"): `phi_agg`'s first layer is split into a lane,
//! an offset and an agent part (lane part once per node, agent part once per agent), and its
//! last layer is applied after the sum: `sum_j (W2 g_j + b2) = W2 sum_j g_j + count * b2`.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

use crate::layers::{Conv1dSame, Mlp};

/// S2L block, hidden size `d`.
#[derive(Module, Debug)]
pub struct S2l {
    /// `MLP(p_h - r_j)`: 2 -> d -> d.
    pub offset_mlp: Mlp,
    /// `phi_agg` first layer, lane part (with the layer's bias).
    pub agg_lane: Linear,
    /// `phi_agg` first layer, offset part.
    pub agg_offset: Linear,
    /// `phi_agg` first layer, agent part.
    pub agg_agent: Linear,
    /// `phi_agg` second layer.
    pub agg_out: Linear,
    /// `phi_res`, 2-layer MLP.
    pub res: Mlp,
    /// Message passing across nodes.
    pub conv: Conv1dSame,
}

impl S2l {
    /// New block with hidden size `d`.
    pub fn new(d: usize, device: &Device) -> Self {
        let nb = |i, o| LinearConfig::new(i, o).with_bias(false).init(device);
        S2l {
            offset_mlp: Mlp::new(2, d, d, device),
            agg_lane: LinearConfig::new(d, d).init(device),
            agg_offset: nb(d, d),
            agg_agent: nb(d, d),
            agg_out: LinearConfig::new(d, d).init(device),
            res: Mlp::new(d, d, d, device),
            conv: Conv1dSame::new(d, d, 1, device),
        }
    }

    /// `lanes [B, N, H, d]`, `agents [B, M, d]`, `rel_mask [B, N, H, M]`,
    /// `rel_offset [B, N, H, M, 2]` -> instance-level lanes `[B, N, H, d]`.
    pub fn forward(
        &self,
        lanes: Tensor<4>,
        agents: Tensor<3>,
        rel_mask: Tensor<4>,
        rel_offset: Tensor<5>,
    ) -> Tensor<4> {
        let [b, n, h, d] = lanes.dims();
        let m = agents.dims()[1];
        let lane_part = self.agg_lane.forward(lanes.clone()).unsqueeze_dim::<5>(3);
        let agent_part = self.agg_agent.forward(agents).reshape([b, 1, 1, m, d]);
        let off_part = self.agg_offset.forward(self.offset_mlp.forward(rel_offset));
        let g = relu(lane_part + off_part + agent_part);
        let mk = rel_mask.unsqueeze_dim::<5>(4);
        let gsum = (g * mk.clone()).sum_dim(3).reshape([b, n, h, d]);
        let count = mk.sum_dim(3).reshape([b, n, h, 1]);
        // phi_agg's last layer after the sum: W2 sum g + count * b2.
        let w = self.agg_out.weight.val();
        let mut agg = gsum.matmul(w.unsqueeze::<4>());
        if let Some(bias) = &self.agg_out.bias {
            agg = agg + count * bias.val().reshape([1, 1, 1, d]);
        }
        let u = lanes + agg;
        let v = self.res.forward(u.clone()).reshape([b * n, h, d]);
        u + self.conv.forward(v).reshape([b, n, h, d])
    }
}
