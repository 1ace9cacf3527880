//! Fused inference kernels: several element-wise ops in one pass over plain `f32` slices.
//!
//! At batch 1 the decoder's tensors are tiny (`[36, 64]`), and each burn-flex op costs a few
//! microseconds of dispatch, allocation and an alignment copy of its output, more than its
//! arithmetic (BENCHMARKS.md). Where autodiff tracks none of the inputs, the hot element-wise
//! chains (a GRU cell's gates; see also `modules::rla`'s window attention) run here as one loop
//! each. Tracked inputs keep burn's ops: their backward is what training needs.
//!
//! Every kernel is checked against the burn composite it replaces (tests below and in
//! `modules::rla`), and through it against the PyTorch twin's fixtures.

use burn::prelude::*;

/// `e^x` with a relative error of about 1e-7 (Cephes' `expf` polynomial after a round-to-
/// nearest range reduction), written with plain arithmetic and bit operations so that loops
/// over slices vectorise; libm's `expf` is a call per element.
///
/// Inputs are clamped to `[-86.5, 88]` (`e^-86.5` is still a normal float, `e^88 ~ 1.65e38`
/// is finite), so very negative inputs give ~3e-38 instead of 0 and very positive ones
/// ~1.65e38 instead of infinity: `tanh` below saturates to exactly +-1, `sigmoid` to exactly 1
/// and to below 1e-38 instead of 0. NaN stays NaN.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    // 1.5 * 2^23: adding it rounds to an integer held in the low mantissa bits.
    const ROUND: f32 = 12_582_912.0;
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    // ln 2 split in two (Cody-Waite) so that n * C1 is exact.
    const C1: f32 = 0.693_359_4;
    const C2: f32 = -2.121_944_4e-4;
    let xc = x.clamp(-86.5, 88.0);
    let t = xc * LOG2E + ROUND;
    let n = t - ROUND;
    let f = xc - n * C1 - n * C2;
    let mut p = 1.987_569_1e-4f32;
    p = p * f + 1.398_199_9e-3;
    p = p * f + 8.333_452e-3;
    p = p * f + 4.166_579_6e-2;
    p = p * f + 1.666_666_5e-1;
    p = p * f + 0.5;
    let y = p * f * f + f + 1.0;
    // 2^n into the exponent field: n = bits(t) - bits(ROUND) for |n| < 2^22.
    let ni = (t.to_bits() as i32).wrapping_sub(ROUND.to_bits() as i32);
    let e = f32::from_bits((y.to_bits() as i32).wrapping_add(ni << 23) as u32);
    if x.is_nan() { x } else { e }
}

/// `1 / (1 + e^-x)`.
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

/// `1 - 2 / (e^2x + 1)`.
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    1.0 - 2.0 / (exp(2.0 * x) + 1.0)
}

/// The values of an untracked `f32` tensor (contiguous, row-major), or `None` when autodiff
/// tracks it or it cannot be read as `f32`: the caller then takes burn's ops.
pub fn values<const D: usize>(t: &Tensor<D>) -> Option<TensorData> {
    if t.is_tracked() {
        return None;
    }
    let data = t.clone().try_into_data().ok()?;
    data.as_slice::<f32>().ok()?;
    Some(data)
}

/// Borrows the `f32` values that [`values`] checked.
pub fn slice(data: &TensorData) -> &[f32] {
    // `values` only returns data that reads as f32.
    data.as_slice::<f32>().unwrap_or(&[])
}

/// A tensor from row-major values on `device`.
pub fn tensor<const D: usize>(v: Vec<f32>, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(v, shape), device)
}

/// A GRU layer's update from its input and hidden transforms, PyTorch semantics:
/// `r, z = sigmoid(gi + gh)` (first `2d` columns), `n = tanh(gi_n + r * gh_n)`,
/// `h' = n + z * (h - n)`. Shapes `gi, gh [R, 3d]`, `h [R, d]`. `None` when any input is
/// tracked by autodiff.
pub fn gru_update(gi: &Tensor<2>, gh: &Tensor<2>, h: &Tensor<2>) -> Option<Tensor<2>> {
    let [r, d] = h.dims();
    if gi.dims() != [r, 3 * d] || gh.dims() != [r, 3 * d] {
        return None;
    }
    let (gi_d, gh_d, h_d) = (values(gi)?, values(gh)?, values(h)?);
    let (gi_s, gh_s, h_s) = (slice(&gi_d), slice(&gh_d), slice(&h_d));
    let mut out = vec![0.0f32; r * d];
    wide(|| gru_rows(gi_s, gh_s, h_s, &mut out, d));
    Some(tensor(out, [r, d], &h.device()))
}

#[inline(always)]
fn gru_rows(gi: &[f32], gh: &[f32], h: &[f32], out: &mut [f32], d: usize) {
    for (row, o) in out.chunks_exact_mut(d).enumerate() {
        let gi_row = &gi[row * 3 * d..(row + 1) * 3 * d];
        let gh_row = &gh[row * 3 * d..(row + 1) * 3 * d];
        let h_row = &h[row * d..(row + 1) * d];
        let (gi_r, rest) = gi_row.split_at(d);
        let (gi_z, gi_n) = rest.split_at(d);
        let (gh_r, rest) = gh_row.split_at(d);
        let (gh_z, gh_n) = rest.split_at(d);
        for j in 0..d {
            let rg = sigmoid(gi_r[j] + gh_r[j]);
            let zg = sigmoid(gi_z[j] + gh_z[j]);
            let ng = tanh(gi_n[j] + rg * gh_n[j]);
            o[j] = ng + zg * (h_row[j] - ng);
        }
    }
}

/// Runs `f` compiled for the widest vector unit the CPU has (AVX-512, else AVX2, else the
/// baseline SSE2): the kernels above are plain loops that the compiler vectorises, 16, 8 or 4
/// lanes wide. Same operations in the same order on every path (no FMA contraction), so the
/// results do not depend on the CPU.
#[inline(always)]
pub fn wide<F: FnOnce()>(f: F) {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx512f")]
        fn avx512<F: FnOnce()>(f: F) {
            f()
        }
        #[target_feature(enable = "avx2")]
        fn avx2<F: FnOnce()>(f: F) {
            f()
        }
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F (checked on the line above).
            return unsafe { avx512(f) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked on the line above).
            return unsafe { avx2(f) };
        }
    }
    f()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Vec<f32> {
        let mut v: Vec<f32> = (-20_000..=20_000).map(|i| i as f32 * 0.005).collect();
        v.extend([
            -1e-7f32, 1e-7, -86.0, -87.0, -88.0, 88.0, 88.5, -100.0, 100.0, -1e30, 1e30,
        ]);
        v
    }

    #[test]
    fn exp_matches_f64_within_a_few_ulps() {
        for x in grid() {
            let want = (x as f64).clamp(-86.5, 88.0).exp();
            let got = exp(x) as f64;
            let rel = ((got - want) / want).abs();
            assert!(rel < 3e-7, "exp({x}) = {got}, want {want} (rel {rel:e})");
        }
        assert!(exp(f32::NAN).is_nan());
        assert!(exp(f32::INFINITY).is_finite() && exp(f32::NEG_INFINITY) > 0.0);
    }

    #[test]
    fn sigmoid_and_tanh_match_f64() {
        for x in grid() {
            let xd = x as f64;
            let s = 1.0 / (1.0 + (-xd).exp());
            assert!((sigmoid(x) as f64 - s).abs() < 1e-6, "sigmoid({x})");
            assert!((tanh(x) as f64 - xd.tanh()).abs() < 1e-6, "tanh({x})");
        }
        assert_eq!(sigmoid(1e30), 1.0);
        assert!((0.0..1e-38).contains(&sigmoid(-1e30)));
        assert_eq!((tanh(1e30), tanh(-1e30)), (1.0, -1.0));
    }

    #[test]
    fn gru_update_matches_the_burn_ops() {
        let dev = Device::flex();
        dev.seed(3);
        let (r, d) = (5, 7);
        let dist = burn::tensor::Distribution::Normal(0.0, 2.0);
        let gi = Tensor::<2>::random([r, 3 * d], dist, &dev);
        let gh = Tensor::<2>::random([r, 3 * d], dist, &dev);
        let h = Tensor::<2>::random([r, d], dist, &dev);
        let got = gru_update(&gi, &gh, &h).expect("untracked inputs take the fused kernel");
        let sig = burn::tensor::activation::sigmoid;
        let rz = sig(gi.clone().narrow(1, 0, 2 * d) + gh.clone().narrow(1, 0, 2 * d));
        let n = burn::tensor::activation::tanh(
            gi.narrow(1, 2 * d, d) + rz.clone().narrow(1, 0, d) * gh.narrow(1, 2 * d, d),
        );
        let want = n.clone() + rz.narrow(1, d, d) * (h - n);
        let diff = (got - want).abs().max().into_scalar::<f32>();
        assert!(diff < 1e-6, "max |fused - burn| = {diff}");
    }

    #[test]
    fn tracked_or_misshaped_inputs_are_refused() {
        let dev = Device::flex().autodiff();
        let gi = Tensor::<2>::ones([2, 6], &dev).require_grad();
        let h = Tensor::<2>::ones([2, 2], &dev);
        assert!(gru_update(&gi, &gi, &h).is_none());
        let plain = Device::flex();
        let gi = Tensor::<2>::ones([2, 6], &plain);
        assert!(gru_update(&gi, &gi, &Tensor::<2>::ones([2, 3], &plain)).is_none());
    }
}
