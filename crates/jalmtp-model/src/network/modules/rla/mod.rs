//! RLA encoder-decoder (module 5, eqs. 4-8), batched over scenarios x lanes (x modes).
//!
//! One step, for every row (a lane of a scenario, or a lane x mode in the decoder):
//! 1. `e = emb(a_{t-1})`; waypoint GRU (2 layers): `b_t = a_{t-1} + MLP(h_wp^top)`.
//! 2. `A`, `B` = nearest lane nodes to `a_{t-1}`, `b_t` (detached: no gradient through an
//!    argmin); the window is nodes `A ..= clamp(B, A, A + W - 1)` (at least 1, at most `W`).
//! 3. `R = MLP(D, cos dtheta, sin dtheta)`: `D` = distance from `a_{t-1}` to the node, `dtheta`
//!    = angle between the agent's heading (`a_{t-1} - a_{t-2}`, x-axis when it is shorter than
//!    1e-6) and the lane direction at the node (both detached: geometry inputs).
//!    `E = MLP(l~ || R)`; the lane half of `E`'s first layer is computed once per node.
//! 4. `alpha = softmax(q K^T / sqrt(d)) V`, `q = h^top W_Q`, `K = E W_K`, `V = E W_V`;
//!    `h~^top = h^top + alpha`.
//! 5. `h_t = GRU_next(e, h~)` (2 layers), decoder only: `a_t = a_{t-1} + MLP(h_t^top)`.
//!
//! Encoder: `T_p - 1` teacher-forced steps over `x_{-T_p+1} .. x_{-1}` with the target motion
//! features as `e`. Decoder: `T_f` autoregressive steps from `x_0`, `e = relu(W [a, da])`, on
//! `N x K` rows: the encoder state is replicated `K` times and a learned mode embedding is added
//! to the top layer. Initial states are zero.
//!
//! Speed (exact rewrites, parity-tested against the twin): `E`'s output layer and `W_K`,
//! `W_V` are folded into per-pass `[d, d]` matrices so `K`, `V`, `E` are never formed (see
//! `RlaDecoder::fold` in `tables.rs`); the two bottom GRU layers that read the step input
//! share one matmul; the encoder's waypoint GRU (lane-independent) runs once per scenario, not
//! per lane.

use burn::module::Param;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{relu, softmax};

use crate::network::config::{JalMtpConfig, LaneAttention};
use crate::network::layers::attention::MASKED_LOGIT;
use crate::network::layers::{GruCell, Mlp, StackedGru, fused, fused_train};
use crate::parallel;

mod attention;
mod tables;

/// Attention over a window of lane nodes with the relation features `R`.
#[derive(Module, Debug)]
pub struct WindowAttention {
    /// `R = MLP(D, cos, sin)`, 3 -> d -> d; absent for WIMP (window without `R`).
    pub rel: Option<Mlp>,
    /// `E` first layer, lane half (with the bias).
    pub e_lane: Linear,
    /// `E` first layer, `R` half.
    pub e_rel: Option<Linear>,
    /// `E` second layer.
    pub e_out: Linear,
    /// Query projection.
    pub wq: Linear,
    /// Key projection.
    pub wk: Linear,
    /// Value projection.
    pub wv: Linear,
}

/// Lane vector for MTPLA (max-pool) and LaPred (GRU over nodes), projected and added to the
/// hidden state at every step.
#[derive(Module, Debug)]
pub struct LaneVector {
    /// GRU over the nodes (LaPred only).
    pub gru: Option<GruCell>,
    /// Projection of the lane vector.
    pub proj: Linear,
}

/// Recurrent state of the rows: GRU_next layers and waypoint GRU layers.
#[derive(Debug, Clone)]
pub struct EncoderState {
    /// GRU_next states `[R, d]`, bottom first.
    pub h: Vec<Tensor<2>>,
    /// Waypoint GRU states `[R, d]`, bottom first.
    pub wp: Vec<Tensor<2>>,
    /// Waypoints predicted during the encoder `[B, N, T_p - 1, 2]`.
    pub waypoints: Tensor<4>,
}

/// What the decoder produces.
#[derive(Debug, Clone)]
pub struct DecoderOutput {
    /// `[B, N, K, T_f, 2]`.
    pub trajectories: Tensor<5>,
    /// Waypoints `b_t` of the decoder steps `[B, N, K, T_f, 2]`.
    pub waypoints: Tensor<5>,
    /// Final top-layer state `[B, N, K, d]`.
    pub final_hidden: Tensor<4>,
}

/// Attention weights folded once per forward pass (exact algebraic rewrites, see
/// `RlaDecoder::fold` in `tables.rs`).
#[derive(Debug, Clone)]
struct Folded {
    /// `W_Q (W_eo W_K)^T / sqrt(d)` `[d, d]`: the query against `relu(pre)` directly.
    q: Tensor<2>,
    /// `W_eo W_V` `[d, d]`.
    v: Tensor<2>,
    /// `b_eo W_V` `[1, d]`.
    v_bias: Option<Tensor<2>>,
    /// `R` MLP first layer `[3, d]` and bias `[1, d]`, and `W_r2 W_er` `[d, d]` (with `R`).
    rel: Option<(Tensor<2>, Option<Tensor<2>>, Tensor<2>)>,
    /// Input transforms of the bottom waypoint-GRU and GRU_next layers side by side
    /// `[d, 6d]` and bias `[1, 6d]` (both read the same step input).
    gi: Tensor<2>,
    gi_bias: Option<Tensor<2>>,
}

/// Per-lane tables shared by the rows of one forward pass.
#[derive(Debug, Clone)]
pub struct LaneTables {
    /// Lane positions `[B * N, H, 2]`.
    pos: Tensor<3>,
    /// Lane positions and unit lane directions `[B * N * H, 4]` (one gather per step).
    geo: Tensor<2>,
    /// Precomputed lane half of `E`'s first layer `[B * N * H, d]` (window variants), with
    /// the folded bias of the `R` half (`b_r2 W_er`) already added.
    e_lane: Option<Tensor<2>>,
    /// Folded weights of this pass.
    folded: Folded,
    /// Projected lane vector `[B * N, d]` (pooled / recurrent variants).
    vector: Option<Tensor<2>>,
    /// Plain copies of the tables for the fused inference attention (untracked passes of the
    /// window variants only).
    raw: Option<RawTables>,
    b: usize,
    n: usize,
    h: usize,
}

/// Row-major values of the lane tables and of the `R` MLP's first layer, read once per pass.
#[derive(Debug, Clone)]
struct RawTables {
    /// `[B * N * H, 4]`: position and unit direction of every node.
    geo: fused::Values,
    /// `[B * N * H, d]`: the lane half of `E`'s first layer.
    e_lane: fused::Values,
    /// `R` MLP first layer `[3, d]` and bias `[d]` (with `R`).
    rel: Option<(fused::Values, Option<fused::Values>)>,
}

/// Rows of one pass: lane positions per row and the row's offset in the flattened node table.
struct Rows {
    pos: Tensor<3>,
    base: Tensor<2, Int>,
    vector: Option<Tensor<2>>,
    /// Index of the first row in the pass and rows per lane (the lane of row `i` is
    /// `(start + i) / reps`), for the fused attention.
    start: usize,
    reps: usize,
}

/// The RLA encoder-decoder.
#[derive(Module, Debug)]
pub struct RlaDecoder {
    /// Decoder input embedding of `(a, da)`.
    pub dec_embed: Linear,
    /// Waypoint GRU (2 layers).
    pub wp_gru: StackedGru,
    /// Waypoint offset head.
    pub wp_head: Mlp,
    /// GRU_next (2 layers).
    pub gru: StackedGru,
    /// Trajectory offset head.
    pub traj_head: Mlp,
    /// Learned mode embedding `[K, d]`.
    pub mode_embedding: Param<Tensor<2>>,
    /// Window / overall attention (RLA, WIMP, overall).
    pub attention: Option<WindowAttention>,
    /// Lane vector (MTPLA, LaPred).
    pub lane_vector: Option<LaneVector>,
    #[module(skip)]
    variant: LaneAttention,
    window: usize,
    lookahead: usize,
    modes: usize,
    mode_input: bool,
}

/// How many blocks of rows the decoder runs side by side ([`parallel::parts`]): inference
/// only (autodiff's graph stays on one thread), at least 8 rows a block. The rows are
/// independent (each reads only its own state and the shared lane tables), so at batch 1 the
/// two cores split the 36 lane x mode rows instead of one core running ~1,800 small ops. On
/// the CPU only (`parallel::parts`).
fn decoder_chunks(rows: usize, h: &Tensor<2>) -> usize {
    if h.is_tracked() {
        1
    } else {
        parallel::parts(&h.device(), rows, 8)
    }
}

fn unit_or_x(v: Tensor<2>) -> Tensor<2> {
    // v / |v|, or (1, 0) where |v| < 1e-6.
    let [r, _] = v.dims();
    let norm = v.clone().square().sum_dim(1).sqrt();
    let ok = norm.clone().greater_elem(1e-6).float();
    let u = v / norm.clamp_min(1e-6);
    let x = Tensor::<2>::from_data([[1.0f32, 0.0]], &u.device()).expand([r, 2]);
    u * ok.clone() + x * (ok.neg() + 1.0)
}

impl RlaDecoder {
    /// New encoder-decoder for `cfg`.
    pub fn new(cfg: &JalMtpConfig, device: &Device) -> Self {
        let d = cfg.hidden;
        let nb = |i, o| LinearConfig::new(i, o).with_bias(false).init(device);
        let attention = match cfg.lane_attention {
            LaneAttention::Rla | LaneAttention::Overall | LaneAttention::WindowNoR => {
                let with_r = cfg.lane_attention != LaneAttention::WindowNoR;
                Some(WindowAttention {
                    rel: with_r.then(|| Mlp::new(3, d, d, device)),
                    e_lane: LinearConfig::new(d, d).init(device),
                    e_rel: with_r.then(|| nb(d, d)),
                    e_out: LinearConfig::new(d, d).init(device),
                    wq: nb(d, d),
                    wk: nb(d, d),
                    wv: nb(d, d),
                })
            }
            _ => None,
        };
        let lane_vector = match cfg.lane_attention {
            LaneAttention::Pooled | LaneAttention::RecurrentVector => Some(LaneVector {
                gru: (cfg.lane_attention == LaneAttention::RecurrentVector)
                    .then(|| GruCell::new(d, d, device)),
                proj: LinearConfig::new(d, d).init(device),
            }),
            _ => None,
        };
        let mode_embedding = Param::from_tensor(Tensor::random(
            [cfg.modes, d],
            burn::tensor::Distribution::Normal(0.0, 1.0),
            device,
        ));
        RlaDecoder {
            dec_embed: LinearConfig::new(4, d).init(device),
            wp_gru: StackedGru::new(d, d, 2, device),
            wp_head: Mlp::new(d, d, 2, device),
            gru: StackedGru::new(d, d, 2, device),
            traj_head: Mlp::new(d, d, 2, device),
            mode_embedding,
            attention,
            lane_vector,
            variant: cfg.lane_attention,
            window: cfg.window_len(),
            lookahead: cfg.waypoint_lookahead,
            modes: cfg.modes,
            mode_input: cfg.mode_input,
        }
    }

    /// Whether the decoder reads the instance-level lane features (every variant but the plain
    /// GRU ED). When it does not, the caller must not compute them: burn's autodiff keeps the
    /// graph of a tracked tensor that never reaches the loss, and GRU ED training grew by
    /// ~3 MB per step until it did not (BENCHMARKS.md).
    pub fn uses_lane_features(&self) -> bool {
        self.attention.is_some() || self.lane_vector.is_some()
    }

    /// Input transforms of the bottom waypoint-GRU and GRU_next layers for step inputs
    /// `emb [.., d]` -> `[.., 6d]` (one matmul for both).
    fn input_gates(&self, t: &LaneTables, emb: Tensor<2>) -> Tensor<2> {
        let g = emb.matmul(t.folded.gi.clone());
        match &t.folded.gi_bias {
            Some(b) => g + b.clone(),
            None => g,
        }
    }

    /// Waypoint half of a step: new waypoint-GRU states and `b_t = a_{t-1} + MLP(h_wp^top)`
    /// from the bottom layer's input transform `gi [R, 3d]`.
    fn waypoint_step(
        &self,
        wp: Vec<Tensor<2>>,
        gi: Tensor<2>,
        a_prev: Tensor<2>,
    ) -> (Vec<Tensor<2>>, Tensor<2>) {
        let wp = self.wp_gru.forward_gates(gi, wp);
        // Invariant: the stacks are built with 2 layers.
        let wp_top = wp.last().expect("2 layers").clone();
        let b_t = a_prev + self.wp_head.forward(wp_top);
        (wp, b_t)
    }

    /// GRU_next half of a step: lane context on the top state, then GRU_next from the bottom
    /// layer's input transform `gi [R, 3d]`.
    #[allow(clippy::too_many_arguments)]
    fn next_step(
        &self,
        t: &LaneTables,
        rows: &Rows,
        h: Vec<Tensor<2>>,
        gi: Tensor<2>,
        a_prev: Tensor<2>,
        disp: Tensor<2>,
        b_t: Tensor<2>,
    ) -> Vec<Tensor<2>> {
        let mut h = h;
        let top = h.len() - 1;
        if let Some(alpha) = self.context(t, rows, h[top].clone(), a_prev, disp, b_t) {
            h[top] = h[top].clone() + alpha;
        }
        self.gru.forward_gates(gi, h)
    }

    /// Teacher-forced encoder over `history [B, T_p, 2]` with motion features
    /// `motion [B, T_p, d]`, one row per lane.
    ///
    /// The waypoint GRU sees only the lane-independent motion features, so it runs on `B`
    /// rows and its outputs are shared by the `N` lanes (identical numbers, `N` times less
    /// work); the input transforms of all steps are one matmul.
    pub fn encode(&self, t: &LaneTables, history: Tensor<3>, motion: Tensor<3>) -> EncoderState {
        let [b, tp, _] = history.dims();
        let d = motion.dims()[2];
        let n = t.n;
        let dev = history.device();
        let rows = self.rows(t, 1);
        let per_row = |x: Tensor<3>| {
            let [_, s, c] = x.dims();
            x.unsqueeze_dim::<4>(1)
                .expand([b, n, s, c])
                .reshape([b * n, s, c])
        };
        let per_row2 = |x: Tensor<2>| {
            let c = x.dims()[1];
            x.unsqueeze_dim::<3>(1)
                .expand([b, n, c])
                .reshape([b * n, c])
        };
        let steps = tp - 1;
        let gi = self
            .input_gates(t, motion.narrow(1, 0, steps).reshape([b * steps, d]))
            .reshape([b, steps, 6 * d]);
        let g3 = gi.dims()[2] / 2;
        let gi_wp = gi.clone().narrow(2, 0, g3);
        let gi_next = per_row(gi.narrow(2, g3, g3));
        // Waypoint GRU on B rows.
        let mut wp = vec![Tensor::<2>::zeros([b, d], &dev); 2];
        let mut wps = Vec::with_capacity(steps);
        for s in 0..steps {
            let a = history.clone().narrow(1, s, 1).reshape([b, 2]);
            let g = gi_wp.clone().narrow(1, s, 1).reshape([b, g3]);
            let (wp2, b_t) = self.waypoint_step(wp, g, a);
            wp = wp2;
            wps.push(b_t);
        }
        let hist = per_row(history);
        let mut h = vec![Tensor::<2>::zeros([b * n, d], &dev); 2];
        for (s, b_t) in wps.iter().enumerate() {
            let a = hist.clone().narrow(1, s, 1).reshape([b * n, 2]);
            let disp = if s == 0 {
                Tensor::zeros([b * n, 2], &dev)
            } else {
                a.clone() - hist.clone().narrow(1, s - 1, 1).reshape([b * n, 2])
            };
            let g = gi_next.clone().narrow(1, s, 1).reshape([b * n, g3]);
            h = self.next_step(t, &rows, h, g, a, disp, per_row2(b_t.clone()));
        }
        let waypoints = Tensor::stack::<3>(wps, 1)
            .unsqueeze_dim::<4>(1)
            .expand([b, n, steps, 2]);
        EncoderState {
            h,
            wp: wp.into_iter().map(per_row2).collect(),
            waypoints,
        }
    }

    /// Autoregressive decoder from `x_0` (last row of `history [B, T_p, 2]`) for `fut_len` steps
    /// on `N x K` rows per scenario; inference splits the rows across threads (see
    /// `decoder_chunks`).
    pub fn decode(
        &self,
        t: &LaneTables,
        state: EncoderState,
        history: Tensor<3>,
        fut_len: usize,
    ) -> DecoderOutput {
        let [b, _, _] = history.dims();
        let rows = b * t.n * self.modes;
        let top = state.h.len() - 1;
        let blocks = decoder_chunks(rows, &state.h[top]);
        self.decode_in_blocks(t, state, history, fut_len, blocks)
    }

    /// [`Self::decode`] with the rows in `blocks` blocks on as many threads (1: this thread).
    pub(crate) fn decode_in_blocks(
        &self,
        t: &LaneTables,
        state: EncoderState,
        history: Tensor<3>,
        fut_len: usize,
        blocks: usize,
    ) -> DecoderOutput {
        let [b, tp, _] = history.dims();
        let (n, k) = (t.n, self.modes);
        let r = b * n * k;
        let rows = self.rows(t, k);
        let rep = |x: Tensor<2>| {
            let d = x.dims()[1];
            x.unsqueeze_dim::<3>(1)
                .expand([b * n, k, d])
                .reshape([r, d])
        };
        let d = state.h[0].dims()[1];
        let mut h: Vec<Tensor<2>> = state.h.into_iter().map(rep).collect();
        let top = h.len() - 1;
        let modes = self
            .mode_embedding
            .val()
            .unsqueeze_dim::<3>(0)
            .expand([b * n, k, d]);
        let modes = modes.reshape([r, d]);
        h[top] = h[top].clone() + modes.clone();
        // With `mode_input`, every step's input embedding carries the mode too, so that the
        // modes cannot forget which they are (the GRU contracts the initial difference).
        let mode_input = self.mode_input.then_some(modes);
        let wp: Vec<Tensor<2>> = state.wp.into_iter().map(rep).collect();
        let last = |i: usize| {
            let x = history.clone().narrow(1, i, 1).reshape([b, 1, 2]);
            x.expand([b, n * k, 2]).reshape([r, 2])
        };
        let a = last(tp - 1);
        let disp = a.clone() - last(tp - 2);
        let parts = parallel::in_parts(r, blocks, |range| {
            let (start, len) = (range.start, range.len());
            let cut = |x: &Tensor<2>| x.clone().narrow(0, start, len);
            let part = Rows {
                pos: rows.pos.clone().narrow(0, start, len),
                base: rows.base.clone().narrow(0, start, len),
                vector: rows.vector.as_ref().map(cut),
                start,
                reps: rows.reps,
            };
            self.decode_rows(
                t,
                &part,
                h.iter().map(cut).collect(),
                wp.iter().map(cut).collect(),
                cut(&a),
                cut(&disp),
                mode_input.as_ref().map(cut),
                fut_len,
            )
        });
        let (mut traj, mut wps, mut last_h) = (Vec::new(), Vec::new(), Vec::new());
        for (tr, w, hh) in parts {
            traj.push(tr);
            wps.push(w);
            last_h.push(hh);
        }
        let (traj, wps, last_h) = (
            Tensor::cat(traj, 0),
            Tensor::cat(wps, 0),
            Tensor::cat(last_h, 0),
        );
        DecoderOutput {
            trajectories: traj.reshape([b, n, k, fut_len, 2]),
            waypoints: wps.reshape([b, n, k, fut_len, 2]),
            final_hidden: last_h.reshape([b, n, k, d]),
        }
    }

    /// The decoder's step loop on one block of rows: trajectories and waypoints `[R, T_f, 2]`
    /// and the final top-layer state `[R, d]`.
    #[allow(clippy::too_many_arguments)]
    fn decode_rows(
        &self,
        t: &LaneTables,
        rows: &Rows,
        h: Vec<Tensor<2>>,
        wp: Vec<Tensor<2>>,
        a: Tensor<2>,
        disp: Tensor<2>,
        mode_input: Option<Tensor<2>>,
        fut_len: usize,
    ) -> (Tensor<3>, Tensor<3>, Tensor<2>) {
        let (mut h, mut wp, mut a, mut disp) = (h, wp, a, disp);
        let top = h.len() - 1;
        let (mut traj, mut wps) = (Vec::with_capacity(fut_len), Vec::with_capacity(fut_len));
        for _ in 0..fut_len {
            let emb = relu(
                self.dec_embed
                    .forward(Tensor::cat(vec![a.clone(), disp.clone()], 1)),
            );
            let emb = match &mode_input {
                Some(m) => emb + m.clone(),
                None => emb,
            };
            let gi = self.input_gates(t, emb);
            let g3 = gi.dims()[1] / 2;
            let (wp2, b_t) = self.waypoint_step(wp, gi.clone().narrow(1, 0, g3), a.clone());
            wp = wp2;
            h = self.next_step(
                t,
                rows,
                h,
                gi.narrow(1, g3, g3),
                a.clone(),
                disp,
                b_t.clone(),
            );
            let a_next = a.clone() + self.traj_head.forward(h[top].clone());
            disp = a_next.clone() - a;
            a = a_next;
            traj.push(a.clone());
            wps.push(b_t);
        }
        (
            Tensor::stack::<3>(traj, 1),
            Tensor::stack::<3>(wps, 1),
            h[top].clone(),
        )
    }

    /// The waypoint lookahead (steps).
    pub fn lookahead(&self) -> usize {
        self.lookahead
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    /// The fused inference attention gives the burn ops' numbers for every window variant,
    /// with windows of every length (positions near and between lane nodes), a stationary
    /// agent (the heading falls back to the x-axis) and rows of several lanes and modes.
    #[test]
    fn fused_context_matches_the_burn_ops() {
        let _rng = crate::rng_lock();
        for variant in [
            LaneAttention::Rla,
            LaneAttention::Overall,
            LaneAttention::WindowNoR,
        ] {
            let dev = Device::flex();
            dev.seed(7);
            let cfg = JalMtpConfig {
                lane_attention: variant,
                // Not a multiple of the kernels' 16 lanes: the tails are covered too.
                hidden: 20,
                lane_nodes: 12,
                window_max: 5,
                ..JalMtpConfig::default()
            };
            let dec = RlaDecoder::new(&cfg, &dev);
            let (b, n, h, d, k) = (2, 3, cfg.lane_nodes, cfg.hidden, 2);
            // Lanes along x with 2 m spacing, each offset and bent a little.
            let xs = Tensor::<1, Int>::arange(0..h as i64, &dev)
                .float()
                .mul_scalar(2.0)
                .reshape([1, 1, h, 1]);
            let bend = xs.clone().square().mul_scalar(0.02);
            let lanes = Tensor::cat(vec![xs, bend], 3).expand([b, n, h, 2])
                + Tensor::random([b, n, 1, 2], Distribution::Normal(0.0, 1.0), &dev);
            let feats = Tensor::random([b, n, h, d], Distribution::Normal(0.0, 1.0), &dev);
            let tables = dec.lane_tables(lanes, Some(feats));
            assert!(
                tables.raw.is_some(),
                "{variant:?}: untracked tables are read"
            );
            let rows = dec.rows(&tables, k);
            let r = b * n * k;
            let along = |hi: f64| Tensor::<2>::random([r, 1], Distribution::Uniform(0.0, hi), &dev);
            let across = Tensor::random([r, 1], Distribution::Normal(0.0, 1.0), &dev);
            let a_prev = Tensor::cat(vec![along(2.0 * h as f64), across], 1);
            // b_t 0-14 m ahead: windows from 1 node up to the cap of 5.
            let ahead = Tensor::cat(vec![along(14.0), Tensor::zeros([r, 1], &dev)], 1);
            let b_t = a_prev.clone() + ahead;
            let disp = Tensor::random([r, 2], Distribution::Normal(0.0, 1.0), &dev).mask_fill(
                Tensor::<1, Int>::arange(0..r as i64, &dev)
                    .reshape([r, 1])
                    .lower_elem(2)
                    .expand([r, 2]),
                0.0,
            );
            let h_top = Tensor::random([r, d], Distribution::Normal(0.0, 1.0), &dev);
            let fused = dec
                .context_fused(&tables, &rows, &h_top, &a_prev, &disp, &b_t)
                .expect("untracked inputs take the fused path");
            let ops = dec.context_ops(&tables, &rows, h_top, a_prev, disp, b_t);
            let diff = (fused - ops).abs().max().into_scalar::<f32>();
            assert!(diff < 1e-5, "{variant:?}: max |fused - ops| = {diff}");
        }
    }
}
