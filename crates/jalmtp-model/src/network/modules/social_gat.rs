//! Social ablation "GAT" (Table III): the target attends over the agents (single head), and the
//! context is added to the RLA encoder's final top-layer state, so agents and lanes are learnt
//! separately instead of jointly as in S2L.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;

use crate::network::layers::masked_attention;

/// Target-over-agents attention.
#[derive(Module, Debug)]
pub struct SocialGat {
    /// Query from the target's last motion feature.
    pub wq: Linear,
    /// Keys from agent features.
    pub wk: Linear,
    /// Values from agent features.
    pub wv: Linear,
    /// Output projection.
    pub wo: Linear,
}

impl SocialGat {
    /// New block with hidden size `d`.
    pub fn new(d: usize, device: &Device) -> Self {
        let nb = || LinearConfig::new(d, d).with_bias(false).init(device);
        SocialGat {
            wq: nb(),
            wk: nb(),
            wv: nb(),
            wo: nb(),
        }
    }

    /// `target [B, d]`, `agents [B, M, d]`, `agent_valid [B, M]` (1 = present at any step) ->
    /// context `[B, d]` (zero for a scenario without agents).
    pub fn forward(
        &self,
        target: Tensor<2>,
        agents: Tensor<3>,
        agent_valid: Tensor<2>,
    ) -> Tensor<2> {
        let any = agent_valid.clone().max_dim(1);
        let valid = agent_valid.greater_elem(0.5);
        let ctx = masked_attention(
            self.wq.forward(target),
            self.wk.forward(agents.clone()),
            self.wv.forward(agents),
            Some(valid),
        );
        self.wo.forward(ctx) * any
    }
}
