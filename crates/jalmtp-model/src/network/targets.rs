//! What the network is trained towards, from the inputs alone: the lane closest to the ground
//! truth (`D1`, docs/SPEC.md#loss), which the loss labels with and the training forward pass
//! decodes ([`super::JalMtp::forward_train`]).

use burn::prelude::*;

use super::inputs::Inputs;

/// Distance-to-lane score `D1 [B, N]` (no gradient; inputs only), invalid lanes at 1e9.
pub fn lane_distance(x: &Inputs) -> Tensor<2> {
    let [b, n, h, _] = x.lanes.dims();
    let tf = x.future.dims()[1];
    let dev = x.lanes.device();
    let g = x.future.clone().reshape([b, 1, tf, 1, 2]);
    let l = x.lanes.clone().reshape([b, n, 1, h, 2]);
    let dist = (g - l)
        .square()
        .sum_dim(4)
        .min_dim(3)
        .sqrt()
        .reshape([b, n, tf]);
    let t = Tensor::<1, Int>::arange(1..tf as i64 + 1, &dev)
        .float()
        .reshape([1, tf]);
    let w = (x.future_mask.clone() * t).reshape([b, 1, tf]);
    let num = (dist * w.clone()).sum_dim(2).reshape([b, n]);
    let den = w.sum_dim(2).reshape([b, 1]).clamp_min(1e-6);
    (num / den).mask_fill(x.lanes_mask.clone().lower_elem(0.5), 1e9)
}
