//! Target motion encoder (module 4): kernel-3 Conv1d + ReLU over the target's `(x, y, dx, dy)`.
//! Its per-step features are the inputs of the teacher-forced RLA encoder.

use burn::prelude::*;
use burn::tensor::activation::relu;

use crate::network::layers::Conv1dSame;
use crate::network::layers::conv::with_displacements;

/// `X [B, T_p, 2]` -> `[B, T_p, d]`.
#[derive(Module, Debug)]
pub struct MotionEncoder {
    /// The convolution.
    pub conv: Conv1dSame,
}

impl MotionEncoder {
    /// New encoder with hidden size `d`.
    pub fn new(d: usize, device: &Device) -> Self {
        MotionEncoder {
            conv: Conv1dSame::new(4, d, 1, device),
        }
    }

    /// `history [B, T_p, 2]` -> `[B, T_p, d]`.
    pub fn forward(&self, history: Tensor<3>) -> Tensor<3> {
        relu(self.conv.forward(with_displacements(history)))
    }
}
