//! ActorNet: a 1D CNN with a feature pyramid over each actor's history (LaneGCN Sec. 3.1).

use burn::prelude::*;

use super::config::LaneGcnConfig;
use super::layers::{ConvGn, Res1d, upsample};

/// Two residual blocks at one temporal resolution.
#[derive(Module, Debug)]
pub struct ResGroup {
    /// The blocks; the first changes channels (and halves the length after level 0).
    pub blocks: Vec<Res1d>,
}

/// ActorNet: pyramid levels of residual blocks (length T, T/2, T/4, ...), each projected to
/// `actor_channels` by a lateral convolution, merged top-down by linear upsampling and sums,
/// one more residual block, and the last time step as the actor's feature.
#[derive(Module, Debug)]
pub struct ActorNet {
    /// Pyramid levels.
    pub groups: Vec<ResGroup>,
    /// Lateral convolutions, one per level.
    pub lateral: Vec<ConvGn>,
    /// Output block.
    pub output: Res1d,
}

/// Per-step inputs of an actor: `(dx, dy, valid)`.
pub const ACTOR_INPUTS: usize = 3;

impl ActorNet {
    /// New ActorNet of `cfg`'s pyramid and `actor_channels`.
    pub fn new(cfg: &LaneGcnConfig, device: &Device) -> Self {
        let mut c_in = ACTOR_INPUTS;
        let mut groups = Vec::with_capacity(cfg.pyramid.len());
        for (i, &c) in cfg.pyramid.iter().enumerate() {
            let stride = if i == 0 { 1 } else { 2 };
            groups.push(ResGroup {
                blocks: vec![
                    Res1d::new(c_in, c, stride, true, device),
                    Res1d::new(c, c, 1, true, device),
                ],
            });
            c_in = c;
        }
        let n = cfg.actor_channels;
        ActorNet {
            groups,
            lateral: cfg
                .pyramid
                .iter()
                .map(|&c| ConvGn::new(c, n, false, device))
                .collect(),
            output: Res1d::new(n, n, 1, true, device),
        }
    }

    /// `[A, T_p, 3] -> [A, actor_channels]`.
    ///
    /// The top-down merge upsamples each level to the exact length of the one below (LaneGCN
    /// doubles it, which is the same for T_p = 20: 5 -> 10 -> 20, and fails for odd lengths
    /// such as Argoverse 2's 50: 50 -> 25 -> 13).
    pub fn forward(&self, actors: Tensor<3>) -> Tensor<2> {
        let mut out = actors.swap_dims(1, 2);
        let mut levels = Vec::with_capacity(self.groups.len());
        for g in &self.groups {
            for b in &g.blocks {
                out = b.forward(out);
            }
            levels.push(out.clone());
        }
        let top = levels.len() - 1;
        let mut y = self.lateral[top].forward(levels[top].clone());
        for i in (0..top).rev() {
            let len = levels[i].dims()[2];
            y = upsample(y, len) + self.lateral[i].forward(levels[i].clone());
        }
        let y = self.output.forward(y);
        let [a, c, t] = y.dims();
        y.narrow(2, t - 1, 1).reshape([a, c])
    }
}
