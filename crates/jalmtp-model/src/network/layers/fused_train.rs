//! Fused training kernels: the GRU update and the window-attention core as single autodiff
//! ops with a hand-written backward.
//!
//! Under autodiff every burn op records a node, saves its inputs and allocates its output and,
//! in the backward, its gradients: a GRU update is ~12 such ops and the attention core ~8, run
//! 4 and 1 times per decoded step for every lane x mode row (the profile in BENCHMARKS.md,
//! "Fused training ops with a hand-written backward": output allocation ~17% and sigmoid/tanh
//! under autodiff ~16% of a training step). Here each is one forward pass over plain slices
//! that keeps what its backward needs (the gates, the softmax weights) and one backward pass
//! that writes all input gradients at once.
//!
//! The ops are burn backend extensions (`#[backend_extension(Flex, Autodiff)]`) for the CPU
//! backend only; callers check [`flex_autodiff`] and keep burn's ops on other devices. Every
//! kernel is checked against burn's ops (values and gradients, tests below) and, through the
//! model tests, against the PyTorch twin's gradient fixtures.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, Dispatch, Flex, backend_extension};
use burn::prelude::*;
use burn_flex::FlexTensor;

use super::fused::{sigmoid, tanh, wide_fn};

/// The environment variable that switches the fused training ops off for a whole process
/// (`JALMTP_FUSED_TRAINING=0`): benchmarks time burn's ops against them in one binary.
pub const ENV_SWITCH: &str = "JALMTP_FUSED_TRAINING";

/// Whether the process runs the fused ops (read once from [`ENV_SWITCH`]).
fn enabled_by_env() -> bool {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ON.get_or_init(|| std::env::var(ENV_SWITCH).map_or(true, |v| v.trim() != "0"))
}

thread_local! {
    /// Off inside [`with_burn_ops`].
    static ENABLED: std::cell::Cell<bool> = const { std::cell::Cell::new(true) };
    /// Fused ops run on this thread, so tests can tell which path ran.
    static CALLS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// How many fused training ops this thread has run (tests check which path a pass took).
pub fn calls_on_this_thread() -> usize {
    CALLS.with(|c| c.get())
}

/// Runs `f` with the fused training ops switched off on this thread, so that burn's own ops
/// run instead: the reference the tests hold the fused ops to.
pub fn with_burn_ops<R>(f: impl FnOnce() -> R) -> R {
    let before = ENABLED.with(|e| e.replace(false));
    let out = f();
    ENABLED.with(|e| e.set(before));
    out
}

/// True when the fused ops apply to `t`: it lives on the CPU (flex) backend under autodiff as
/// `f32` (the only case the ops are registered for; they would panic on any other backend),
/// and this thread is not inside [`with_burn_ops`].
pub fn flex_autodiff<const D: usize>(t: &Tensor<D>) -> bool {
    let dev = t.device();
    ENABLED.with(|e| e.get())
        && enabled_by_env()
        && dev.is_autodiff()
        && matches!(
            dev.inner().as_dispatch(),
            burn::backend::DispatchDevice::Flex(_)
        )
        && t.dtype() == burn::tensor::DType::F32
}

/// The fused training ops (see the module docs).
#[backend_extension(Flex, Autodiff)]
pub trait FusedTrainOps: burn::backend::Backend {
    /// GRU update `h' [R, d]` from `gi, gh [R, 3d]` (gates r, z, n) and `h [R, d]`:
    /// `r, z = sigmoid(gi + gh)`, `n = tanh(gi_n + r gh_n)`, `h' = n + z (h - n)`.
    fn gru_update(
        gi: FloatTensor<Self>,
        gh: FloatTensor<Self>,
        h: FloatTensor<Self>,
    ) -> FloatTensor<Self>;

    /// Window-attention core `ctx [R, d]` from queries `q [R, d]`, window features
    /// `pre [R, w, d]` and a validity mask `valid [R, w]` (1 valid, 0 not; not differentiated):
    /// `p = relu(pre)`, `a = softmax over valid s of q . p_s`, `ctx = sum_s a_s p_s`.
    fn window_attention(
        q: FloatTensor<Self>,
        pre: FloatTensor<Self>,
        valid: FloatTensor<Self>,
    ) -> FloatTensor<Self>;
}

/// [`FusedTrainOps::gru_update`] on burn tensors (caller checked [`flex_autodiff`]).
pub fn gru_update(gi: Tensor<2>, gh: Tensor<2>, h: Tensor<2>) -> Tensor<2> {
    CALLS.with(|c| c.set(c.get() + 1));
    Tensor::from_dispatch(<Dispatch as FusedTrainOps>::gru_update(
        gi.into_dispatch(),
        gh.into_dispatch(),
        h.into_dispatch(),
    ))
}

/// [`FusedTrainOps::window_attention`] on burn tensors (caller checked [`flex_autodiff`]).
pub fn window_attention(q: Tensor<2>, pre: Tensor<3>, valid: Tensor<2>) -> Tensor<2> {
    CALLS.with(|c| c.set(c.get() + 1));
    Tensor::from_dispatch(<Dispatch as FusedTrainOps>::window_attention(
        q.into_dispatch(),
        pre.into_dispatch(),
        valid.into_dispatch(),
    ))
}

/// Row-major `f32` values of a flex tensor (a copy only when it is a strided view).
fn values(t: &FlexTensor) -> std::borrow::Cow<'_, [f32]> {
    match t.as_slice::<f32>() {
        Some(s) => std::borrow::Cow::Borrowed(s),
        None => {
            std::borrow::Cow::Owned(t.to_contiguous().as_slice::<f32>().unwrap_or(&[]).to_vec())
        }
    }
}

/// A flex tensor from row-major values.
fn flex(v: Vec<f32>, shape: &[usize]) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(v, shape.to_vec()))
}

/// Dims of a flex tensor.
fn dims(t: &FlexTensor) -> Vec<usize> {
    t.layout().shape().to_vec()
}

wide_fn! {
    /// GRU forward of `R` rows into `out [R, d]`; with `cache` (`[R, 4d]`) also the gates
    /// `r, z, n` and `gh_n` that the backward reads.
    fn gru_forward_rows(gi: &[f32], gh: &[f32], h: &[f32], out: &mut [f32], cache: &mut [f32], d: usize) {
        let keep = !cache.is_empty();
        for (row, o) in out.chunks_exact_mut(d).enumerate() {
            let gi_row = &gi[row * 3 * d..(row + 1) * 3 * d];
            let gh_row = &gh[row * 3 * d..(row + 1) * 3 * d];
            let h_row = &h[row * d..(row + 1) * d];
            for j in 0..d {
                let rg = sigmoid(gi_row[j] + gh_row[j]);
                let zg = sigmoid(gi_row[d + j] + gh_row[d + j]);
                let ng = tanh(gi_row[2 * d + j] + rg * gh_row[2 * d + j]);
                o[j] = ng + zg * (h_row[j] - ng);
                if keep {
                    let c = &mut cache[row * 4 * d..(row + 1) * 4 * d];
                    c[j] = rg;
                    c[d + j] = zg;
                    c[2 * d + j] = ng;
                    c[3 * d + j] = gh_row[2 * d + j];
                }
            }
        }
    }
}

wide_fn! {
    /// GRU backward of `R` rows: from `g = dL/dh' [R, d]`, the cache and `h`, the gradients
    /// `dgi, dgh [R, 3d]` and `dh [R, d]`.
    fn gru_backward_rows(g: &[f32], cache: &[f32], h: &[f32], dgi: &mut [f32], dgh: &mut [f32], dh: &mut [f32], d: usize) {
        for row in 0..h.len() / d {
            let c = &cache[row * 4 * d..(row + 1) * 4 * d];
            let (gr, hr) = (&g[row * d..(row + 1) * d], &h[row * d..(row + 1) * d]);
            let dgi_row = &mut dgi[row * 3 * d..(row + 1) * 3 * d];
            let dgh_row = &mut dgh[row * 3 * d..(row + 1) * 3 * d];
            let dh_row = &mut dh[row * d..(row + 1) * d];
            for j in 0..d {
                let (r, z, n, ghn) = (c[j], c[d + j], c[2 * d + j], c[3 * d + j]);
                let gj = gr[j];
                dh_row[j] = gj * z;
                let dz = gj * (hr[j] - n);
                let dan = gj * (1.0 - z) * (1.0 - n * n);
                let dpr = dan * ghn * r * (1.0 - r);
                let dpz = dz * z * (1.0 - z);
                dgi_row[j] = dpr;
                dgi_row[d + j] = dpz;
                dgi_row[2 * d + j] = dan;
                dgh_row[j] = dpr;
                dgh_row[d + j] = dpz;
                dgh_row[2 * d + j] = dan * r;
            }
        }
    }
}

/// GRU forward on flex tensors: `h'` and, when `keep`, the cache `[R, 4d]` (else `[0]`).
fn gru_forward(
    gi: &FlexTensor,
    gh: &FlexTensor,
    h: &FlexTensor,
    keep: bool,
) -> (FlexTensor, FlexTensor) {
    let hd = dims(h);
    let (r, d) = (hd[0], hd[1]);
    let (gi, gh, hv) = (values(gi), values(gh), values(h));
    let mut out = vec![0.0f32; r * d];
    let mut cache = if keep {
        vec![0.0f32; r * 4 * d]
    } else {
        Vec::new()
    };
    gru_forward_rows(&gi, &gh, &hv, &mut out, &mut cache, d);
    let shape = if keep { vec![r, 4 * d] } else { vec![0] };
    (flex(out, &[r, d]), flex(cache, &shape))
}

impl FusedTrainOps for Flex {
    fn gru_update(gi: FlexTensor, gh: FlexTensor, h: FlexTensor) -> FlexTensor {
        gru_forward(&gi, &gh, &h, false).0
    }

    fn window_attention(q: FlexTensor, pre: FlexTensor, valid: FlexTensor) -> FlexTensor {
        attention_forward(&q, &pre, &valid).0
    }
}

/// Saved for the GRU backward: the gates (`[R, 4d]`) and `h`.
type GruState = (FlexTensor, FlexTensor);

#[derive(Debug)]
struct GruBackward;

impl Backward<Flex, 3> for GruBackward {
    type State = GruState;

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node_gi, node_gh, node_h] = ops.parents;
        let grad = grads.consume::<Flex>(&ops.node);
        let (cache, h) = ops.state;
        let hd = dims(&h);
        let (r, d) = (hd[0], hd[1]);
        let (g, c, hv) = (values(&grad), values(&cache), values(&h));
        let mut dgi = vec![0.0f32; r * 3 * d];
        let mut dgh = vec![0.0f32; r * 3 * d];
        let mut dh = vec![0.0f32; r * d];
        gru_backward_rows(&g, &c, &hv, &mut dgi, &mut dgh, &mut dh, d);
        if let Some(node) = node_gi {
            grads.register::<Flex>(node.id, flex(dgi, &[r, 3 * d]));
        }
        if let Some(node) = node_gh {
            grads.register::<Flex>(node.id, flex(dgh, &[r, 3 * d]));
        }
        if let Some(node) = node_h {
            grads.register::<Flex>(node.id, flex(dh, &[r, d]));
        }
    }
}

wide_fn! {
    /// Attention forward of `R` rows (see [`FusedTrainOps::window_attention`]): `ctx [R, d]`
    /// and the softmax weights `a [R, w]` (0 on invalid slots). A row without a valid slot
    /// gets `ctx = 0`.
    fn attention_forward_rows(q: &[f32], pre: &[f32], valid: &[f32], ctx: &mut [f32], a: &mut [f32], w: usize, d: usize) {
        for (i, c) in ctx.chunks_exact_mut(d).enumerate() {
            let qi = &q[i * d..(i + 1) * d];
            let win = &pre[i * w * d..(i + 1) * w * d];
            let ai = &mut a[i * w..(i + 1) * w];
            let ok = &valid[i * w..(i + 1) * w];
            let mut max = f32::NEG_INFINITY;
            for s in 0..w {
                let p = &win[s * d..(s + 1) * d];
                let mut acc = 0.0f32;
                for j in 0..d {
                    acc += p[j].max(0.0) * qi[j];
                }
                ai[s] = acc;
                if ok[s] > 0.5 {
                    max = max.max(acc);
                }
            }
            let mut sum = 0.0f32;
            for s in 0..w {
                ai[s] = if ok[s] > 0.5 { super::fused::exp(ai[s] - max) } else { 0.0 };
                sum += ai[s];
            }
            let inv = if sum > 0.0 { 1.0 / sum } else { 0.0 };
            for s in 0..w {
                ai[s] *= inv;
                let p = &win[s * d..(s + 1) * d];
                let ps = ai[s];
                for j in 0..d {
                    c[j] += ps * p[j].max(0.0);
                }
            }
        }
    }
}

wide_fn! {
    /// Attention backward of `R` rows: from `g = dL/dctx [R, d]`, the inputs, `a` and `ctx`,
    /// the gradients `dq [R, d]` and `dpre [R, w, d]`.
    fn attention_backward_rows(g: &[f32], q: &[f32], pre: &[f32], a: &[f32], ctx: &[f32], dq: &mut [f32], dpre: &mut [f32], w: usize, d: usize) {
        let mut ds = vec![0.0f32; w];
        for i in 0..q.len() / d {
            let (gi, qi, ci) = (&g[i * d..(i + 1) * d], &q[i * d..(i + 1) * d], &ctx[i * d..(i + 1) * d]);
            let win = &pre[i * w * d..(i + 1) * w * d];
            let ai = &a[i * w..(i + 1) * w];
            let mut gc = 0.0f32;
            for j in 0..d {
                gc += gi[j] * ci[j];
            }
            for s in 0..w {
                let p = &win[s * d..(s + 1) * d];
                let mut gp = 0.0f32;
                for j in 0..d {
                    gp += gi[j] * p[j].max(0.0);
                }
                ds[s] = ai[s] * (gp - gc);
            }
            let dqi = &mut dq[i * d..(i + 1) * d];
            let dwin = &mut dpre[i * w * d..(i + 1) * w * d];
            for s in 0..w {
                let p = &win[s * d..(s + 1) * d];
                let dp = &mut dwin[s * d..(s + 1) * d];
                let (as_, dss) = (ai[s], ds[s]);
                for j in 0..d {
                    let pos = p[j] > 0.0;
                    dqi[j] += dss * p[j].max(0.0);
                    dp[j] = if pos { as_ * gi[j] + dss * qi[j] } else { 0.0 };
                }
            }
        }
    }
}

/// Attention forward on flex tensors: `ctx [R, d]` and the weights `a [R, w]`.
fn attention_forward(
    q: &FlexTensor,
    pre: &FlexTensor,
    valid: &FlexTensor,
) -> (FlexTensor, FlexTensor) {
    let pd = dims(pre);
    let (r, w, d) = (pd[0], pd[1], pd[2]);
    let (qv, pv, vv) = (values(q), values(pre), values(valid));
    let mut ctx = vec![0.0f32; r * d];
    let mut a = vec![0.0f32; r * w];
    attention_forward_rows(&qv, &pv, &vv, &mut ctx, &mut a, w, d);
    (flex(ctx, &[r, d]), flex(a, &[r, w]))
}

/// Saved for the attention backward: `q`, `pre`, the weights `a` and `ctx`.
type AttentionState = (FlexTensor, FlexTensor, FlexTensor, FlexTensor);

#[derive(Debug)]
struct AttentionBackward;

impl Backward<Flex, 2> for AttentionBackward {
    type State = AttentionState;

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [node_q, node_pre] = ops.parents;
        let grad = grads.consume::<Flex>(&ops.node);
        let (q, pre, a, ctx) = ops.state;
        let pd = dims(&pre);
        let (r, w, d) = (pd[0], pd[1], pd[2]);
        let (g, qv, pv, av, cv) = (
            values(&grad),
            values(&q),
            values(&pre),
            values(&a),
            values(&ctx),
        );
        let mut dq = vec![0.0f32; r * d];
        let mut dpre = vec![0.0f32; r * w * d];
        attention_backward_rows(&g, &qv, &pv, &av, &cv, &mut dq, &mut dpre, w, d);
        if let Some(node) = node_q {
            grads.register::<Flex>(node.id, flex(dq, &[r, d]));
        }
        if let Some(node) = node_pre {
            grads.register::<Flex>(node.id, flex(dpre, &[r, w, d]));
        }
    }
}

impl<C: CheckpointStrategy> FusedTrainOps for Autodiff<Flex, C> {
    fn gru_update(
        gi: FloatTensor<Self>,
        gh: FloatTensor<Self>,
        h: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        match GruBackward
            .prepare::<C>([gi.node(), gh.node(), h.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let (out, cache) = gru_forward(gi.primitive(), gh.primitive(), h.primitive(), true);
                prep.finish((cache, h.primitive().clone()), out)
            }
            OpsKind::UnTracked(prep) => {
                prep.finish(gru_forward(gi.primitive(), gh.primitive(), h.primitive(), false).0)
            }
        }
    }

    fn window_attention(
        q: FloatTensor<Self>,
        pre: FloatTensor<Self>,
        valid: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        match AttentionBackward
            .prepare::<C>([q.node(), pre.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let (ctx, a) = attention_forward(q.primitive(), pre.primitive(), valid.primitive());
                let state = (
                    q.primitive().clone(),
                    pre.primitive().clone(),
                    a,
                    ctx.clone(),
                );
                prep.finish(state, ctx)
            }
            OpsKind::UnTracked(prep) => {
                prep.finish(attention_forward(q.primitive(), pre.primitive(), valid.primitive()).0)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;
    use burn::tensor::activation::{relu, softmax};

    fn vals<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data()
            .convert::<f32>()
            .try_to_vec::<f32>()
            .unwrap_or_default()
    }

    /// `max |a - b| / (1 + max |b|)`.
    fn rel_err(a: &[f32], b: &[f32]) -> f32 {
        assert_eq!(a.len(), b.len());
        let scale = 1.0 + b.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        a.iter()
            .zip(b)
            .fold(0.0f32, |m, (x, y)| m.max((x - y).abs()))
            / scale
    }

    /// burn's ops for the GRU update (the composite `layers::gru` ran before).
    fn gru_ops(gi: Tensor<2>, gh: Tensor<2>, h: Tensor<2>) -> Tensor<2> {
        let d = h.dims()[1];
        let sig = burn::tensor::activation::sigmoid;
        let rz = sig(gi.clone().narrow(1, 0, 2 * d) + gh.clone().narrow(1, 0, 2 * d));
        let n = burn::tensor::activation::tanh(
            gi.narrow(1, 2 * d, d) + rz.clone().narrow(1, 0, d) * gh.narrow(1, 2 * d, d),
        );
        n.clone() + rz.narrow(1, d, d) * (h - n)
    }

    /// burn's ops for the attention core (the composite `modules::rla` runs off the CPU).
    fn attention_ops(q: Tensor<2>, pre: Tensor<3>, valid: Tensor<2>) -> Tensor<2> {
        let [r, w, d] = pre.dims();
        let p = relu(pre);
        let scores = q
            .reshape([r, 1, d])
            .matmul(p.clone().swap_dims(1, 2))
            .reshape([r, w]);
        let scores = scores.mask_fill(valid.lower_elem(0.5), -1e9);
        softmax(scores, 1)
            .reshape([r, 1, w])
            .matmul(p)
            .reshape([r, d])
    }

    /// Values and input gradients of `sum(out * u)` for the fused op and for burn's ops.
    #[test]
    fn gru_update_values_and_gradients_match_the_burn_ops() {
        let _rng = crate::rng_lock();
        let dev = Device::flex().autodiff();
        dev.seed(5);
        let (r, d) = (7, 9);
        let n = Distribution::Normal(0.0, 1.5);
        // gi as a strided view (a narrow of a wider tensor), as the decoder's input gates are.
        let wide = Tensor::<2>::random([r, 6 * d], n, &dev).require_grad();
        let gh = Tensor::<2>::random([r, 3 * d], n, &dev).require_grad();
        let h = Tensor::<2>::random([r, d], n, &dev).require_grad();
        let u = Tensor::<2>::random([r, d], n, &dev);
        let run = |fused: bool| {
            let gi = wide.clone().narrow(1, 3 * d, 3 * d);
            let before = calls_on_this_thread();
            let out = if fused {
                assert!(flex_autodiff(&h));
                gru_update(gi, gh.clone(), h.clone())
            } else {
                gru_ops(gi, gh.clone(), h.clone())
            };
            assert_eq!(calls_on_this_thread() - before, usize::from(fused));
            let grads = (out.clone() * u.clone()).sum().backward();
            let g = |t: &Tensor<2>| vals(t.grad(&grads).expect("tracked input has a gradient"));
            (vals(out), g(&wide), g(&gh), g(&h))
        };
        let (fo, fgi, fgh, fh) = run(true);
        let (bo, bgi, bgh, bh) = run(false);
        assert!(rel_err(&fo, &bo) < 1e-6, "values {}", rel_err(&fo, &bo));
        for (name, a, b) in [("gi", &fgi, &bgi), ("gh", &fgh, &bgh), ("h", &fh, &bh)] {
            let e = rel_err(a, b);
            assert!(e < 1e-5, "d{name}: {e}");
        }
        // The untouched half of `wide` gets a zero gradient.
        assert!(
            fgi.chunks(6 * d)
                .all(|row| row[..3 * d].iter().all(|&v| v == 0.0))
        );
        assert!(fgi.iter().any(|&v| v != 0.0));
    }

    /// Central finite differences of the fused op's own forward agree with its backward.
    #[test]
    fn gru_update_gradient_matches_finite_differences() {
        let _rng = crate::rng_lock();
        let dev = Device::flex().autodiff();
        dev.seed(6);
        let (r, d) = (3, 4);
        let n = Distribution::Normal(0.0, 1.0);
        let gi = vals(Tensor::<2>::random([r, 3 * d], n, &dev));
        let gh = vals(Tensor::<2>::random([r, 3 * d], n, &dev));
        let h = vals(Tensor::<2>::random([r, d], n, &dev));
        let u = vals(Tensor::<2>::random([r, d], n, &dev));
        let t = |v: &[f32], c: usize| {
            Tensor::<2>::from_data(TensorData::new(v.to_vec(), [v.len() / c, c]), &dev)
        };
        let loss = |gi: &[f32], gh: &[f32], h: &[f32]| {
            let out = vals(gru_update(t(gi, 3 * d), t(gh, 3 * d), t(h, d)));
            out.iter()
                .zip(&u)
                .map(|(a, b)| f64::from(a * b))
                .sum::<f64>()
        };
        let (tgi, tgh, th) = (
            t(&gi, 3 * d).require_grad(),
            t(&gh, 3 * d).require_grad(),
            t(&h, d).require_grad(),
        );
        let grads = (gru_update(tgi.clone(), tgh.clone(), th.clone()) * t(&u, d))
            .sum()
            .backward();
        let analytic = [
            vals(tgi.grad(&grads).expect("gi")),
            vals(tgh.grad(&grads).expect("gh")),
            vals(th.grad(&grads).expect("h")),
        ];
        let eps = 1e-2f32;
        for which in 0..3 {
            for i in 0..analytic[which].len() {
                let mut ins = [gi.clone(), gh.clone(), h.clone()];
                ins[which][i] += eps;
                let up = loss(&ins[0], &ins[1], &ins[2]);
                ins[which][i] -= 2.0 * eps;
                let down = loss(&ins[0], &ins[1], &ins[2]);
                let fd = (up - down) / (2.0 * f64::from(eps));
                let an = f64::from(analytic[which][i]);
                assert!(
                    (fd - an).abs() < 2e-3 * (1.0 + an.abs()),
                    "input {which}[{i}]: fd {fd} vs {an}"
                );
            }
        }
    }

    /// Values and gradients of the attention core for the fused op and burn's ops, with rows
    /// whose window has one, some and all slots valid.
    #[test]
    fn window_attention_values_and_gradients_match_the_burn_ops() {
        let _rng = crate::rng_lock();
        let dev = Device::flex().autodiff();
        dev.seed(7);
        let (r, w, d) = (4, 5, 6);
        let n = Distribution::Normal(0.0, 1.0);
        let q = Tensor::<2>::random([r, d], n, &dev).require_grad();
        let pre = Tensor::<3>::random([r, w, d], n, &dev).require_grad();
        let valid = Tensor::<2>::from_data(
            [
                [1.0f32, 0.0, 0.0, 0.0, 0.0],
                [1.0, 1.0, 1.0, 0.0, 0.0],
                [1.0, 1.0, 1.0, 1.0, 1.0],
                [1.0, 1.0, 0.0, 0.0, 0.0],
            ],
            &dev,
        );
        let u = Tensor::<2>::random([r, d], n, &dev);
        let run = |fused: bool| {
            let out = if fused {
                window_attention(q.clone(), pre.clone(), valid.clone())
            } else {
                attention_ops(q.clone(), pre.clone(), valid.clone())
            };
            let grads = (out.clone() * u.clone()).sum().backward();
            (
                vals(out),
                vals(q.grad(&grads).expect("q")),
                vals(pre.grad(&grads).expect("pre")),
            )
        };
        let (fo, fq, fp) = run(true);
        let (bo, bq, bp) = run(false);
        assert!(rel_err(&fo, &bo) < 1e-6, "values {}", rel_err(&fo, &bo));
        assert!(rel_err(&fq, &bq) < 1e-5, "dq {}", rel_err(&fq, &bq));
        assert!(rel_err(&fp, &bp) < 1e-5, "dpre {}", rel_err(&fp, &bp));
        // Invalid slots get no gradient; the first row's single slot carries no dq.
        assert!(fp[d..w * d].iter().all(|&v| v == 0.0));
        assert!(fq[..d].iter().all(|&v| v.abs() < 1e-7));
        assert!(fq[d..].iter().any(|&v| v != 0.0));
    }

    /// Without autodiff tracking (an autodiff device, no `require_grad`) the ops still compute
    /// the same values.
    #[test]
    fn untracked_inputs_compute_the_same_values() {
        let _rng = crate::rng_lock();
        let dev = Device::flex().autodiff();
        dev.seed(8);
        let n = Distribution::Normal(0.0, 1.0);
        let (gi, gh, h) = (
            Tensor::<2>::random([2, 6], n, &dev),
            Tensor::<2>::random([2, 6], n, &dev),
            Tensor::<2>::random([2, 2], n, &dev),
        );
        let e = rel_err(
            &vals(gru_update(gi.clone(), gh.clone(), h.clone())),
            &vals(gru_ops(gi, gh, h)),
        );
        assert!(e < 1e-6, "{e}");
        assert!(with_burn_ops(|| !flex_autodiff(&Tensor::<2>::zeros(
            [1, 1],
            &dev
        ))));
        assert!(!flex_autodiff(&Tensor::<2>::zeros([1, 1], &Device::flex())));
    }
}
