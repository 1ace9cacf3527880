//! Social encoder (module 2): kernel-3 Conv1d + ReLU over each agent's `(x, y, dx, dy)`, then a
//! 1-layer GRU; the last hidden state is the agent's feature.
//!
//! Validity: positions are multiplied by the step mask, displacements by `m_t * m_{t-1}` (no
//! jump from a padded zero), and the GRU holds its state on invalid steps
//! (`h = m h' + (1 - m) h`), so an agent that never appears stays at zero.

use burn::prelude::*;
use burn::tensor::activation::relu;

use crate::network::layers::{Conv1dSame, GruCell};

/// `agents [B, M, T_p, 2]` + mask -> `[B, M, d]`.
#[derive(Module, Debug)]
pub struct SocialEncoder {
    /// Temporal convolution.
    pub conv: Conv1dSame,
    /// GRU over the convolved steps.
    pub gru: GruCell,
}

impl SocialEncoder {
    /// New encoder with hidden size `d`.
    pub fn new(d: usize, device: &Device) -> Self {
        SocialEncoder {
            conv: Conv1dSame::new(4, d, 1, device),
            gru: GruCell::new(d, d, device),
        }
    }

    /// `agents [B, M, T, 2]`, `mask [B, M, T]` -> `[B, M, d]`.
    pub fn forward(&self, agents: Tensor<4>, mask: Tensor<3>) -> Tensor<3> {
        let [b, m, t, _] = agents.dims();
        let dev = agents.device();
        let p = agents.reshape([b * m, t, 2]);
        let mk = mask.reshape([b * m, t, 1]);
        let mut feats = vec![p.clone() * mk.clone()];
        if t > 1 {
            let diff = p.clone().narrow(1, 1, t - 1) - p.narrow(1, 0, t - 1);
            let dm = mk.clone().narrow(1, 1, t - 1) * mk.clone().narrow(1, 0, t - 1);
            feats.push(Tensor::cat(
                vec![Tensor::zeros([b * m, 1, 2], &dev), diff * dm],
                1,
            ));
        } else {
            feats.push(Tensor::zeros([b * m, t, 2], &dev));
        }
        let x = relu(self.conv.forward(Tensor::cat(feats, 2)));
        let d = self.gru.d_hidden();
        let mut h = Tensor::zeros([b * m, d], &dev);
        for s in 0..t {
            let xs = x.clone().narrow(1, s, 1).reshape([b * m, d]);
            let ms = mk.clone().narrow(1, s, 1).reshape([b * m, 1]);
            let hn = self.gru.forward(xs, h.clone());
            h = h.clone() + ms * (hn - h);
        }
        h.reshape([b, m, d])
    }
}
