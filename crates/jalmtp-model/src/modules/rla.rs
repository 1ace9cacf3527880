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

use burn::module::Param;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

use crate::config::{JalMtpConfig, LaneAttention};
use crate::layers::{GruCell, Mlp, StackedGru, masked_attention};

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

/// Per-lane tables shared by the rows of one forward pass.
#[derive(Debug, Clone)]
pub struct LaneTables {
    /// Lane positions `[B * N, H, 2]`.
    pos: Tensor<3>,
    /// Unit lane directions `[B * N * H, 2]`.
    dir: Tensor<2>,
    /// Precomputed lane half of `E`'s first layer `[B * N * H, d]` (window variants).
    e_lane: Option<Tensor<2>>,
    /// Projected lane vector `[B * N, d]` (pooled / recurrent variants).
    vector: Option<Tensor<2>>,
    b: usize,
    n: usize,
    h: usize,
}

/// Rows of one pass: lane positions per row and the row's offset in the flattened node table.
struct Rows {
    pos: Tensor<3>,
    base: Tensor<2, Int>,
    vector: Option<Tensor<2>>,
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
        }
    }

    /// Builds the per-lane tables from `lanes [B, N, H, 2]` and instance-level lanes
    /// `lane_feats [B, N, H, d]`.
    pub fn lane_tables(&self, lanes: Tensor<4>, lane_feats: Tensor<4>) -> LaneTables {
        let [b, n, h, _] = lanes.dims();
        let d = lane_feats.dims()[3];
        let pos = lanes.reshape([b * n, h, 2]);
        let seg = if h > 1 {
            let diff = pos.clone().narrow(1, 1, h - 1) - pos.clone().narrow(1, 0, h - 1);
            // The last node takes the direction of the last segment.
            Tensor::cat(vec![diff.clone(), diff.narrow(1, h - 2, 1)], 1)
        } else {
            Tensor::zeros([b * n, 1, 2], &pos.device())
        };
        let dir = unit_or_x(seg.reshape([b * n * h, 2]));
        let e_lane = self
            .attention
            .as_ref()
            .map(|a| a.e_lane.forward(lane_feats.clone().reshape([b * n * h, d])));
        let vector = self.lane_vector.as_ref().map(|lv| {
            let f = lane_feats.reshape([b * n, h, d]);
            let v = match &lv.gru {
                Some(g) => {
                    let mut s = Tensor::zeros([b * n, d], &f.device());
                    for i in 0..h {
                        s = g.forward(f.clone().narrow(1, i, 1).reshape([b * n, d]), s);
                    }
                    s
                }
                None => f.max_dim(1).reshape([b * n, d]),
            };
            lv.proj.forward(v)
        });
        LaneTables {
            pos,
            dir,
            e_lane,
            vector,
            b,
            n,
            h,
        }
    }

    fn rows(&self, t: &LaneTables, reps: usize) -> Rows {
        let dev = t.pos.device();
        let bn = t.b * t.n;
        let lane_idx = Tensor::<1, Int>::arange(0..bn as i64, &dev);
        let base = lane_idx
            .reshape([bn, 1])
            .expand([bn, reps])
            .reshape([bn * reps, 1])
            .mul_scalar(t.h as i64);
        let rep3 = |x: Tensor<3>| {
            let [a, c, e] = x.dims();
            x.unsqueeze_dim::<4>(1)
                .expand([a, reps, c, e])
                .reshape([a * reps, c, e])
        };
        let rep2 = |x: Tensor<2>| {
            let [a, c] = x.dims();
            x.unsqueeze_dim::<3>(1)
                .expand([a, reps, c])
                .reshape([a * reps, c])
        };
        Rows {
            pos: if reps == 1 {
                t.pos.clone()
            } else {
                rep3(t.pos.clone())
            },
            base,
            vector: t
                .vector
                .clone()
                .map(|v| if reps == 1 { v } else { rep2(v) }),
        }
    }

    /// Nearest node index `[R, 1]` of each row's lane to `p [R, 2]`.
    fn nearest(pos: &Tensor<3>, p: Tensor<2>) -> Tensor<2, Int> {
        let [r, h, _] = pos.dims();
        let d2 = (pos.clone() - p.reshape([r, 1, 2])).square().sum_dim(2);
        d2.reshape([r, h]).argmin(1)
    }

    /// Lane context `alpha [R, d]` for one step, or `None` for the plain GRU ED.
    fn context(
        &self,
        t: &LaneTables,
        rows: &Rows,
        h_top: Tensor<2>,
        a_prev: Tensor<2>,
        disp: Tensor<2>,
        b_t: Tensor<2>,
    ) -> Option<Tensor<2>> {
        if let Some(v) = &rows.vector {
            return Some(v.clone());
        }
        let att = self.attention.as_ref()?;
        let [r, _] = a_prev.dims();
        let dev = a_prev.device();
        let w = self.window;
        let a_det = a_prev.detach();
        let idx = if self.variant == LaneAttention::Overall {
            Tensor::<1, Int>::arange(0..w as i64, &dev)
                .reshape([1, w])
                .expand([r, w])
        } else {
            let a_node = Self::nearest(&rows.pos, a_det.clone());
            let b_node = Self::nearest(&rows.pos, b_t.detach());
            let end = b_node
                .max_pair(a_node.clone())
                .min_pair(a_node.clone().add_scalar(w as i64 - 1));
            let offs = Tensor::<1, Int>::arange(0..w as i64, &dev).reshape([1, w]);
            let count = end - a_node.clone();
            let idx =
                (a_node.expand([r, w]) + offs.clone().expand([r, w])).clamp_max(t.h as i64 - 1);
            let valid = offs.expand([r, w]).lower_equal(count.expand([r, w]));
            return Some(self.attend(att, t, rows, idx, Some(valid), h_top, a_det, disp));
        };
        Some(self.attend(att, t, rows, idx, None, h_top, a_det, disp))
    }

    #[allow(clippy::too_many_arguments)]
    fn attend(
        &self,
        att: &WindowAttention,
        t: &LaneTables,
        rows: &Rows,
        idx: Tensor<2, Int>,
        valid: Option<Tensor<2, Bool>>,
        h_top: Tensor<2>,
        a_det: Tensor<2>,
        disp: Tensor<2>,
    ) -> Tensor<2> {
        let [r, w] = idx.dims();
        let flat = (idx + rows.base.clone().expand([r, w])).reshape([r * w]);
        // Invariant: window variants always build `e_lane`.
        let e_lane = t.e_lane.clone().expect("window attention builds e_lane");
        let d = e_lane.dims()[1];
        let mut pre = e_lane.select(0, flat.clone()).reshape([r, w, d]);
        if let (Some(rel), Some(e_rel)) = (&att.rel, &att.e_rel) {
            let node = t
                .pos
                .clone()
                .reshape([t.b * t.n * t.h, 2])
                .select(0, flat.clone());
            let node = node.reshape([r, w, 2]);
            let dir = t.dir.clone().select(0, flat).reshape([r, w, 2]);
            let dist = (node - a_det.reshape([r, 1, 2])).square().sum_dim(2).sqrt();
            let u = unit_or_x(disp.detach()).reshape([r, 1, 2]);
            let (ux, uy) = (u.clone().narrow(2, 0, 1), u.narrow(2, 1, 1));
            let (vx, vy) = (dir.clone().narrow(2, 0, 1), dir.narrow(2, 1, 1));
            let cos = ux.clone() * vx.clone() + uy.clone() * vy.clone();
            let sin = ux * vy - uy * vx;
            let feats = Tensor::cat(vec![dist, cos, sin], 2);
            pre = pre + e_rel.forward(rel.forward(feats));
        }
        let e = att.e_out.forward(relu(pre));
        masked_attention(
            att.wq.forward(h_top),
            att.wk.forward(e.clone()),
            att.wv.forward(e),
            valid,
        )
    }

    /// One step; returns the new states, the waypoint and the new top state.
    #[allow(clippy::too_many_arguments)]
    fn step(
        &self,
        t: &LaneTables,
        rows: &Rows,
        h: Vec<Tensor<2>>,
        wp: Vec<Tensor<2>>,
        a_prev: Tensor<2>,
        disp: Tensor<2>,
        emb: Tensor<2>,
    ) -> (Vec<Tensor<2>>, Vec<Tensor<2>>, Tensor<2>) {
        let wp = self.wp_gru.forward(emb.clone(), wp);
        // Invariant: the stacks are built with 2 layers.
        let wp_top = wp.last().expect("2 layers").clone();
        let b_t = a_prev.clone() + self.wp_head.forward(wp_top);
        let mut h = h;
        let top = h.len() - 1;
        if let Some(alpha) = self.context(t, rows, h[top].clone(), a_prev, disp, b_t.clone()) {
            h[top] = h[top].clone() + alpha;
        }
        let h = self.gru.forward(emb, h);
        (h, wp, b_t)
    }

    /// Teacher-forced encoder over `history [B, T_p, 2]` with motion features
    /// `motion [B, T_p, d]`, one row per lane.
    pub fn encode(&self, t: &LaneTables, history: Tensor<3>, motion: Tensor<3>) -> EncoderState {
        let [b, tp, _] = history.dims();
        let d = motion.dims()[2];
        let n = t.n;
        let dev = history.device();
        let rows = self.rows(t, 1);
        let per_row = |x: Tensor<3>, c: usize| {
            x.unsqueeze_dim::<4>(1)
                .expand([b, n, tp, c])
                .reshape([b * n, tp, c])
        };
        let hist = per_row(history, 2);
        let mot = per_row(motion, d);
        let zeros = || vec![Tensor::<2>::zeros([b * n, d], &dev); 2];
        let (mut h, mut wp) = (zeros(), zeros());
        let mut wps = Vec::with_capacity(tp - 1);
        for s in 0..tp - 1 {
            let a = hist.clone().narrow(1, s, 1).reshape([b * n, 2]);
            let disp = if s == 0 {
                Tensor::zeros([b * n, 2], &dev)
            } else {
                a.clone() - hist.clone().narrow(1, s - 1, 1).reshape([b * n, 2])
            };
            let emb = mot.clone().narrow(1, s, 1).reshape([b * n, d]);
            let (h2, wp2, b_t) = self.step(t, &rows, h, wp, a, disp, emb);
            h = h2;
            wp = wp2;
            wps.push(b_t);
        }
        EncoderState {
            h,
            wp,
            waypoints: Tensor::stack::<3>(wps, 1).reshape([b, n, tp - 1, 2]),
        }
    }

    /// Autoregressive decoder from `x_0` (last row of `history [B, T_p, 2]`) for `fut_len` steps
    /// on `N x K` rows per scenario.
    pub fn decode(
        &self,
        t: &LaneTables,
        state: EncoderState,
        history: Tensor<3>,
        fut_len: usize,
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
        h[top] = h[top].clone() + modes.reshape([r, d]);
        let mut wp: Vec<Tensor<2>> = state.wp.into_iter().map(rep).collect();
        let last = |i: usize| {
            let x = history.clone().narrow(1, i, 1).reshape([b, 1, 2]);
            x.expand([b, n * k, 2]).reshape([r, 2])
        };
        let mut a = last(tp - 1);
        let mut disp = a.clone() - last(tp - 2);
        let (mut traj, mut wps) = (Vec::with_capacity(fut_len), Vec::with_capacity(fut_len));
        for _ in 0..fut_len {
            let emb = relu(
                self.dec_embed
                    .forward(Tensor::cat(vec![a.clone(), disp.clone()], 1)),
            );
            let (h2, wp2, b_t) = self.step(t, &rows, h, wp, a.clone(), disp, emb);
            h = h2;
            wp = wp2;
            let a_next = a.clone() + self.traj_head.forward(h[top].clone());
            disp = a_next.clone() - a;
            a = a_next;
            traj.push(a.clone());
            wps.push(b_t);
        }
        DecoderOutput {
            trajectories: Tensor::stack::<3>(traj, 1).reshape([b, n, k, fut_len, 2]),
            waypoints: Tensor::stack::<3>(wps, 1).reshape([b, n, k, fut_len, 2]),
            final_hidden: h[top].clone().reshape([b, n, k, d]),
        }
    }

    /// The waypoint lookahead (steps).
    pub fn lookahead(&self) -> usize {
        self.lookahead
    }
}
