//! Lane encoder (module 1): multi-scale 1D CNN over the `H` nodes of every lane.

use burn::prelude::*;

use crate::network::layers::MultiScaleConv;
use crate::network::layers::conv::with_displacements;

/// Per-node input `(x, y, dx, dy)` -> `[B, N, H, d]`.
#[derive(Module, Debug)]
pub struct LaneEncoder {
    /// Dilation 1/2/4 branches + output conv.
    pub cnn: MultiScaleConv,
}

impl LaneEncoder {
    /// New encoder with hidden size `d`.
    pub fn new(d: usize, device: &Device) -> Self {
        LaneEncoder {
            cnn: MultiScaleConv::new(4, d, device),
        }
    }

    /// `lanes [B, N, H, 2]` -> `[B, N, H, d]`.
    pub fn forward(&self, lanes: Tensor<4>) -> Tensor<4> {
        let [b, n, h, _] = lanes.dims();
        let x = with_displacements(lanes.reshape([b * n, h, 2]));
        let y = self.cnn.forward(x);
        let d = y.dims()[2];
        y.reshape([b, n, h, d])
    }
}
