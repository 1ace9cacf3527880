//! Social-to-lane message passing (module 3, eq. 3).
//!
//! For each lane node `h` and each related agent `j` (rollout within the relation radius):
//! `phi_agg(l_h || MLP(p_h - r_j) || S_j)`, summed over `j`, added to `l_h`; then
//! `l~ = u + Conv1d(phi_res(u))` with `u = l + sum` (a residual, so lanes with no related agent
//! keep their encoding).
//!
//! Exact rewrites (`docs/SPEC.md#exact-rewrites`): `phi_agg`'s first layer is split into a lane,
//! an offset and an agent part (lane part once per node, agent part once per agent), and its
//! last layer is applied after the sum: `sum_j (W2 g_j + b2) = W2 sum_j g_j + count * b2`.
//! The offset MLP's last layer is folded into `phi_agg`'s offset part, and only the related
//! pairs are computed (gathered by index, summed back with an indexed add).

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::IndexingUpdateOp;
use burn::tensor::activation::relu;

use crate::network::layers::{Conv1dSame, Mlp};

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
        let lane_part = self.agg_lane.forward(lanes.clone()).reshape([b * n * h, d]);
        let agent_part = self.agg_agent.forward(agents).reshape([b * m, d]);
        // The offset MLP's last layer and phi_agg's offset part compose:
        // (relu(o W1 + b1) W2 + b2) W_off = relu(o W1 + b1) (W2 W_off) + b2 W_off, so one
        // matmul instead of two; b2 W_off joins the lane part.
        let w_off = self.agg_offset.weight.val();
        let lane_part = match &self.offset_mlp.l2.bias {
            Some(b2) => lane_part + b2.val().reshape([1, d]).matmul(w_off.clone()),
            None => lane_part,
        };
        let w_fold = self.offset_mlp.l2.weight.val().matmul(w_off);
        // Only related (node, agent) pairs contribute: gather them instead of forming the
        // dense [B, N, H, M, d] tensor (the mask is mostly zeros). Each message is still
        // weighted by its mask value, as in the dense sum.
        let mask = rel_mask.reshape([b * n * h * m]);
        let pairs = mask.clone().not_equal_elem(0.0).argwhere();
        let np = pairs.dims()[0];
        let count = mask.clone().reshape([b * n * h, m]).sum_dim(1);
        let mut agg = if np == 0 {
            Tensor::zeros([b * n * h, d], &lanes.device())
        } else {
            let pair = pairs.reshape([np]);
            let node = pair.clone().div_scalar(m as i64);
            let agent = pair
                .clone()
                .div_scalar((n * h * m) as i64)
                .mul_scalar(m as i64)
                + pair.clone().remainder_scalar(m as i64);
            let off = rel_offset
                .reshape([b * n * h * m, 2])
                .select(0, pair.clone());
            let off_part = relu(self.offset_mlp.l1.forward(off)).matmul(w_fold);
            let g =
                relu(lane_part.select(0, node.clone()) + agent_part.select(0, agent) + off_part)
                    * mask.select(0, pair).reshape([np, 1]);
            // phi_agg's last layer after the sum: W2 sum g + count * b2.
            let gsum = Tensor::zeros([b * n * h, d], &lanes.device()).select_assign(
                0,
                node,
                g,
                IndexingUpdateOp::Add,
            );
            gsum.matmul(self.agg_out.weight.val())
        };
        if let Some(bias) = &self.agg_out.bias {
            agg = agg + count * bias.val().reshape([1, d]);
        }
        let agg = agg.reshape([b, n, h, d]);
        let u = lanes + agg;
        let v = self.res.forward(u.clone()).reshape([b * n, h, d]);
        u + self.conv.forward(v).reshape([b, n, h, d])
    }
}
