//! Single-head scaled dot-product attention with a validity mask.

use burn::prelude::*;
use burn::tensor::activation::softmax;

/// Logit given to masked keys: large and finite, so a fully masked row stays finite.
pub const MASKED_LOGIT: f32 = -1e9;

/// `softmax(q k^T / sqrt(d))` over the valid keys, times `v`.
///
/// Shapes: `q [R, d]`, `k [R, W, d]`, `v [R, W, dv]`, `valid [R, W]` (true = attend).
/// Returns `[R, dv]`. A row with no valid key gets the mean of its values; callers keep at
/// least one key valid (the A..B window always holds node A).
pub fn masked_attention(
    q: Tensor<2>,
    k: Tensor<3>,
    v: Tensor<3>,
    valid: Option<Tensor<2, Bool>>,
) -> Tensor<2> {
    let [r, d] = q.dims();
    let dv = v.dims()[2];
    let scores = q
        .unsqueeze_dim::<3>(1)
        .matmul(k.swap_dims(1, 2))
        .reshape([r, k_len(&v)])
        .div_scalar((d as f32).sqrt());
    let scores = match valid {
        Some(m) => scores.mask_fill(m.bool_not(), MASKED_LOGIT),
        None => scores,
    };
    let p = softmax(scores, 1);
    p.unsqueeze_dim::<3>(1).matmul(v).reshape([r, dv])
}

fn k_len(v: &Tensor<3>) -> usize {
    v.dims()[1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_with_mask() {
        let dev = Device::flex();
        // d = 1 would make sqrt(d) = 1; use d = 4 so the scale matters: q . k = 2 * x.
        let q = Tensor::<2>::from_data([[1.0f32, 1.0, 0.0, 0.0]], &dev);
        let k = Tensor::<3>::from_data(
            [[
                [1.0f32, 1.0, 0.0, 0.0],
                [0.0, 0.0, 0.0, 0.0],
                [5.0, 5.0, 5.0, 5.0],
            ]],
            &dev,
        );
        let v = Tensor::<3>::from_data([[[1.0f32, 0.0], [0.0, 1.0], [100.0, 100.0]]], &dev);
        let valid = Tensor::<2, Bool>::from_data([[true, true, false]], &dev);
        let out = masked_attention(q, k, v, Some(valid));
        // scores 2/2 = 1 and 0; p = (e/(e+1), 1/(e+1)).
        let e = std::f32::consts::E;
        let want = [e / (e + 1.0), 1.0 / (e + 1.0)];
        let got = out.try_into_vec_as::<f32>().unwrap();
        for (a, b) in got.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{got:?}");
        }
    }
}
