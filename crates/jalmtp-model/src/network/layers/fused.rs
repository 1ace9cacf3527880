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

/// The values of a tensor that autodiff does not track, row-major `f32`.
#[derive(Debug, Clone)]
pub struct Values {
    data: TensorData,
    device: Device,
}

impl Values {
    /// Moves the values out of `t`, without a copy when nothing else holds its buffer (a
    /// clone shares it, and then burn copies). `Err(t)` when autodiff tracks `t`, it lives on
    /// a device other than the CPU (a GPU keeps burn's ops: reading its tensors back here would
    /// cost a transfer each), or it does not read as contiguous `f32`: the caller then takes
    /// burn's ops.
    #[allow(clippy::result_large_err)] // The tensor comes back as it went in; no allocation.
    pub fn of<const D: usize>(t: Tensor<D>) -> Result<Self, Tensor<D>> {
        if t.is_tracked() || !crate::device::is_cpu(&t.device()) {
            return Err(t);
        }
        let device = t.device();
        // Invariant: reading an untracked tensor fails only on a device error, which the CPU
        // backend does not have (the same read as every `into_data` in burn).
        let data = t.into_data();
        if data.as_slice::<f32>().is_ok() {
            Ok(Values { data, device })
        } else {
            Err(Tensor::from_data(data, &device))
        }
    }

    /// The values (checked readable by [`Values::of`]).
    pub fn as_slice(&self) -> &[f32] {
        self.data.as_slice::<f32>().unwrap_or(&[])
    }

    /// Back into a tensor (for a fallback after a later input failed to read).
    pub fn into_tensor<const D: usize>(self) -> Tensor<D> {
        Tensor::from_data(self.data, &self.device)
    }
}

/// A tensor from row-major values on `device`.
pub fn tensor<const D: usize>(v: Vec<f32>, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(v, shape), device)
}

/// A GRU layer's update from its input and hidden transforms, PyTorch semantics:
/// `r, z = sigmoid(gi + gh)` (first `2d` columns), `n = tanh(gi_n + r * gh_n)`,
/// `h' = n + z * (h - n)`. Shapes `gi, gh [R, 3d]`, `h [R, d]`. The inputs come back
/// unchanged (`Err`) when autodiff tracks one of them or the shapes do not fit.
#[allow(clippy::type_complexity, clippy::result_large_err)] // The inputs come back as they went in.
pub fn gru_update(
    gi: Tensor<2>,
    gh: Tensor<2>,
    h: Tensor<2>,
) -> Result<Tensor<2>, (Tensor<2>, Tensor<2>, Tensor<2>)> {
    let [r, d] = h.dims();
    let fits = gi.dims() == [r, 3 * d] && gh.dims() == [r, 3 * d];
    if !fits || gi.is_tracked() || gh.is_tracked() || h.is_tracked() {
        return Err((gi, gh, h));
    }
    let device = h.device();
    let (gi, gh, h) = match (Values::of(gi), Values::of(gh), Values::of(h)) {
        (Ok(a), Ok(b), Ok(c)) => (a, b, c),
        (a, b, c) => {
            let back = |v: Result<Values, Tensor<2>>| v.map_or_else(|t| t, Values::into_tensor);
            return Err((back(a), back(b), back(c)));
        }
    };
    let mut out = vec![0.0f32; r * d];
    gru_rows(gi.as_slice(), gh.as_slice(), h.as_slice(), &mut out, d);
    Ok(tensor(out, [r, d], &device))
}

/// Defines `fn name(args)` whose body is compiled three times, for AVX-512, AVX2 and the
/// baseline SSE2, and picks the widest the CPU has at run time: the kernels are plain loops that
/// the compiler vectorises 16, 8 or 4 lanes wide. Same operations in the same order on every
/// path (no FMA contraction), so results do not depend on the CPU. (A macro rather than the
/// `multiversion` crate: three small kernels do not need a proc-macro dependency.)
macro_rules! wide_fn {
    ($(#[$m:meta])* $vis:vis fn $name:ident($($a:ident: $t:ty),* $(,)?) $body:block) => {
        $(#[$m])*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name($($a: $t),*) {
            #[inline(always)]
            #[allow(clippy::too_many_arguments)]
            fn body($($a: $t),*) $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f")]
                #[allow(clippy::too_many_arguments)]
                fn avx512($($a: $t),*) {
                    body($($a),*)
                }
                #[target_feature(enable = "avx2")]
                #[allow(clippy::too_many_arguments)]
                fn avx2($($a: $t),*) {
                    body($($a),*)
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU supports AVX-512F (checked on the line above).
                    return unsafe { avx512($($a),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU supports AVX2 (checked on the line above).
                    return unsafe { avx2($($a),*) };
                }
            }
            body($($a),*)
        }
    };
}

pub(crate) use wide_fn;

/// Lanes of the partial sums in [`dot`]: a float sum is only vectorised when written as
/// independent lanes (the compiler may not reorder it).
const LANES: usize = 16;

/// `sum_j a_j b_j`, summed in [`LANES`] interleaved partial sums.
#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; LANES];
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..LANES {
            acc[l] += x[l] * y[l];
        }
    }
    let tail: f32 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    acc.iter().sum::<f32>() + tail
}

wide_fn! {
    /// GRU updates of `R` rows: `gi, gh [R, 3d]`, `h [R, d]` into `out [R, d]` (see
    /// [`gru_update`]).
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
}

wide_fn! {
    /// First layer of the relation MLP `R` for every (row, window slot):
    /// `out[s] = relu([D, cos, sin] W1 + b1)` (`W1 [3, d]`), where for slot `s` of row
    /// `i = s / w`, node `nodes[s]` of `geo [nodes, 4]` (position, unit direction): `D` is
    /// its distance from `a_i`, and `(cos, sin)` the angle from the heading `disp_i`
    /// (the x-axis when `|disp_i| <= 1e-6`) to the lane direction.
    pub fn relation_hidden(
        geo: &[f32],
        nodes: &[usize],
        a: &[f32],
        disp: &[f32],
        w1: &[f32],
        b1: Option<&[f32]>,
        w: usize,
        out: &mut [f32],
    ) {
        let d = w1.len() / 3;
        let (w_d, w_c, w_s) = (&w1[..d], &w1[d..2 * d], &w1[2 * d..3 * d]);
        for (slot, o) in out.chunks_exact_mut(d).enumerate() {
            let i = slot / w;
            let g = &geo[nodes[slot] * 4..nodes[slot] * 4 + 4];
            let (dx, dy) = (g[0] - a[2 * i], g[1] - a[2 * i + 1]);
            let dist = (dx * dx + dy * dy).sqrt();
            let (hx, hy) = (disp[2 * i], disp[2 * i + 1]);
            let norm = (hx * hx + hy * hy).sqrt();
            let (ux, uy) = if norm > 1e-6 {
                (hx / norm, hy / norm)
            } else {
                (1.0, 0.0)
            };
            let cos = g[2] * ux + g[3] * uy;
            let sin = g[2] * -uy + g[3] * ux;
            match b1 {
                Some(b1) => {
                    for j in 0..d {
                        o[j] = (dist * w_d[j] + cos * w_c[j] + sin * w_s[j] + b1[j]).max(0.0);
                    }
                }
                None => {
                    for j in 0..d {
                        o[j] = (dist * w_d[j] + cos * w_c[j] + sin * w_s[j]).max(0.0);
                    }
                }
            }
        }
    }
}

wide_fn! {
    /// Attention of each row over its window: `p = relu(pre [R, w, d])` (in place), scores
    /// `q_i . p_s` over the valid slots, softmax, and `ctx_i = sum_s softmax_s p_s` into
    /// `ctx [R, d]` (zeroed by the caller). Every row has at least one valid slot.
    pub fn window_attention(
        pre: &mut [f32],
        q: &[f32],
        valid: &[bool],
        w: usize,
        d: usize,
        ctx: &mut [f32],
    ) {
        let mut scores = vec![0.0f32; w];
        for (i, c) in ctx.chunks_exact_mut(d).enumerate() {
            let win = &mut pre[i * w * d..(i + 1) * w * d];
            let qi = &q[i * d..(i + 1) * d];
            let ok = &valid[i * w..(i + 1) * w];
            let mut max = f32::NEG_INFINITY;
            for (s, p) in win.chunks_exact_mut(d).enumerate() {
                for x in p.iter_mut() {
                    *x = x.max(0.0);
                }
                scores[s] = dot(p, qi);
                if ok[s] {
                    max = max.max(scores[s]);
                }
            }
            let mut sum = 0.0f32;
            for (sc, &v) in scores.iter_mut().zip(ok) {
                *sc = if v { exp(*sc - max) } else { 0.0 };
                sum += *sc;
            }
            for (p, sc) in win.chunks_exact(d).zip(&scores) {
                let ps = sc / sum;
                for (cj, x) in c.iter_mut().zip(p) {
                    *cj += ps * x;
                }
            }
        }
    }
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
        let _rng = crate::rng_lock();
        let dev = Device::flex();
        dev.seed(3);
        let (r, d) = (5, 7);
        let dist = burn::tensor::Distribution::Normal(0.0, 2.0);
        let gi = Tensor::<2>::random([r, 3 * d], dist, &dev);
        let gh = Tensor::<2>::random([r, 3 * d], dist, &dev);
        let h = Tensor::<2>::random([r, d], dist, &dev);
        let got = gru_update(gi.clone(), gh.clone(), h.clone())
            .unwrap_or_else(|_| panic!("untracked inputs take the fused kernel"));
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
        assert!(gru_update(gi.clone(), gi.clone(), h).is_err());
        let plain = Device::flex();
        let gi = Tensor::<2>::ones([2, 6], &plain);
        let back = gru_update(gi.clone(), gi, Tensor::<2>::ones([2, 3], &plain));
        assert!(back.is_err_and(|(a, _, c)| a.dims() == [2, 6] && c.dims() == [2, 3]));
    }
}
