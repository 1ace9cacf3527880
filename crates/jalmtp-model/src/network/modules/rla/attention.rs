//! The window attention of one RLA step (eqs. 4-6): nearest nodes, window, relation features
//! `R`, scores and the weighted sum, as burn ops (autodiff, with the fused training op) or as
//! the fused inference kernel.

use super::*;

impl RlaDecoder {
    /// Nearest node indices `[R, 2]` of each row's lane to `a [R, 2]` (column 0) and
    /// `b [R, 2]` (column 1), in one pass.
    pub(super) fn nearest2(pos: &Tensor<3>, a: Tensor<2>, b: Tensor<2>) -> Tensor<2, Int> {
        let [r, h, _] = pos.dims();
        let pts = Tensor::cat(vec![a, b], 1).reshape([r, 2, 1, 2]);
        let d2 = (pos.clone().unsqueeze_dim::<4>(1) - pts)
            .square()
            .sum_dim(3);
        d2.reshape([r, 2, h]).argmin(2).reshape([r, 2])
    }

    /// Lane context `alpha [R, d]` for one step, or `None` for the plain GRU ED.
    pub(super) fn context(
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
        self.attention.as_ref()?;
        if let Some(alpha) = self.context_fused(t, rows, &h_top, &a_prev, &disp, &b_t) {
            return Some(alpha);
        }
        Some(self.context_ops(t, rows, h_top, a_prev, disp, b_t))
    }

    /// [`Self::context`] of the window variants with burn's ops (tracked passes).
    pub(super) fn context_ops(
        &self,
        t: &LaneTables,
        rows: &Rows,
        h_top: Tensor<2>,
        a_prev: Tensor<2>,
        disp: Tensor<2>,
        b_t: Tensor<2>,
    ) -> Tensor<2> {
        let [r, _] = a_prev.dims();
        let dev = a_prev.device();
        let w = self.window;
        let a_det = a_prev.detach();
        let offs = Tensor::<1, Int>::arange(0..w as i64, &dev).reshape([1, w]);
        if self.variant == LaneAttention::Overall {
            let idx = offs.expand([r, w]);
            return self.attend(t, rows, idx, None, h_top, a_det, disp);
        }
        let ab = Self::nearest2(&rows.pos, a_det.clone(), b_t.detach());
        let a_node = ab.clone().narrow(1, 0, 1);
        // Window A ..= clamp(B, A, A + W - 1): `count + 1` nodes.
        let count = (ab.narrow(1, 1, 1) - a_node.clone()).clamp(0, w as i64 - 1);
        let idx = (a_node.expand([r, w]) + offs.clone().expand([r, w])).clamp_max(t.h as i64 - 1);
        let valid = offs.expand([r, w]).lower_equal(count.expand([r, w]));
        self.attend(t, rows, idx, Some(valid), h_top, a_det, disp)
    }

    /// [`Self::context`] for the window variants in one pass over plain slices (inference;
    /// `None` when autodiff tracks an input, and the burn ops below run). Same arithmetic:
    /// nearest nodes `A`, `B`, the window, `R`'s features and first layer, then (after the one
    /// `[R W, d] x [d, d]` matmul) `relu`, scores, masked softmax and the weighted sum.
    pub(super) fn context_fused(
        &self,
        t: &LaneTables,
        rows: &Rows,
        h_top: &Tensor<2>,
        a_prev: &Tensor<2>,
        disp: &Tensor<2>,
        b_t: &Tensor<2>,
    ) -> Option<Tensor<2>> {
        let raw = t.raw.as_ref()?;
        let (geo, e_lane) = (raw.geo.as_slice(), raw.e_lane.as_slice());
        let f = &t.folded;
        let [r, d] = h_top.dims();
        let (w, hn) = (self.window, t.h);
        let overall = self.variant == LaneAttention::Overall;
        let dev = h_top.device();
        let read = |t: Tensor<2>| fused::Values::of(t).ok();
        let q_v = read(h_top.clone().matmul(f.q.clone()))?;
        let (a_v, b_v, disp_v) = (
            read(a_prev.clone())?,
            read(b_t.clone())?,
            read(disp.clone())?,
        );
        let (a, b, dsp) = (a_v.as_slice(), b_v.as_slice(), disp_v.as_slice());
        // Window node (global index into the tables) and validity of every (row, slot).
        let mut node = vec![0usize; r * w];
        let mut valid = vec![false; r * w];
        for i in 0..r {
            let lane = (rows.start + i) / rows.reps;
            let first = lane * hn;
            let nearest = |px: f32, py: f32| {
                let (mut best, mut at) = (f32::INFINITY, 0usize);
                for j in 0..hn {
                    let g = &geo[(first + j) * 4..(first + j) * 4 + 2];
                    let (dx, dy) = (g[0] - px, g[1] - py);
                    let d2 = dx * dx + dy * dy;
                    if d2 < best {
                        (best, at) = (d2, j);
                    }
                }
                at
            };
            let (start, count) = if overall {
                (0, w - 1)
            } else {
                let na = nearest(a[2 * i], a[2 * i + 1]);
                let nb = nearest(b[2 * i], b[2 * i + 1]);
                (na, nb.saturating_sub(na).min(w - 1))
            };
            for s in 0..w {
                node[i * w + s] = first + (start + s).min(hn - 1);
                valid[i * w + s] = s <= count;
            }
        }
        let mut pre = vec![0.0f32; r * w * d];
        for (slot, p) in pre.chunks_exact_mut(d).enumerate() {
            let g = node[slot];
            p.copy_from_slice(&e_lane[g * d..(g + 1) * d]);
        }
        if let (Some((w1, b1)), Some((_, _, w2))) = (&raw.rel, &f.rel) {
            let mut hidden = vec![0.0f32; r * w * d];
            let (w1, b1) = (w1.as_slice(), b1.as_ref().map(fused::Values::as_slice));
            fused::relation_hidden(geo, &node, a, dsp, w1, b1, w, &mut hidden);
            let g = fused::tensor(hidden, [r * w, d], &dev).matmul(w2.clone());
            let g_v = read(g)?;
            for (p, x) in pre.iter_mut().zip(g_v.as_slice()) {
                *p += x;
            }
        }
        let mut ctx = vec![0.0f32; r * d];
        fused::window_attention(&mut pre, q_v.as_slice(), &valid, w, d, &mut ctx);
        let alpha = fused::tensor(ctx, [r, d], &dev).matmul(f.v.clone());
        Some(match &f.v_bias {
            Some(b) => alpha + b.clone(),
            None => alpha,
        })
    }

    /// Window attention with the folded weights of [`RlaDecoder::fold`].
    #[allow(clippy::too_many_arguments)]
    pub(super) fn attend(
        &self,
        t: &LaneTables,
        rows: &Rows,
        idx: Tensor<2, Int>,
        valid: Option<Tensor<2, Bool>>,
        h_top: Tensor<2>,
        a_det: Tensor<2>,
        disp: Tensor<2>,
    ) -> Tensor<2> {
        let f = &t.folded;
        let [r, w] = idx.dims();
        let flat = (idx + rows.base.clone().expand([r, w])).reshape([r * w]);
        // Invariant: window variants always build `e_lane`.
        let e_lane = t.e_lane.clone().expect("window attention builds e_lane");
        let d = e_lane.dims()[1];
        let mut pre = e_lane.select(0, flat.clone()).reshape([r, w, d]);
        if let Some((w1, b1, w2)) = &f.rel {
            let geo = t.geo.clone().select(0, flat).reshape([r, w, 4]);
            let node = geo.clone().narrow(2, 0, 2);
            let dir = geo.narrow(2, 2, 2);
            let dist = (node - a_det.reshape([r, 1, 2])).square().sum_dim(2).sqrt();
            // (cos, sin) of the angle from the heading u to the lane direction v:
            // v . (ux, uy) and v . (-uy, ux), one batched matmul.
            let u = unit_or_x(disp.detach());
            let (ux, uy) = (u.clone().narrow(1, 0, 1), u.narrow(1, 1, 1));
            let rot = Tensor::cat(vec![ux.clone(), uy.clone().neg(), uy, ux], 1).reshape([r, 2, 2]);
            // 2D matmuls over all R W pairs (one gemm, not R small batched ones).
            let feats = Tensor::cat(vec![dist, dir.matmul(rot)], 2).reshape([r * w, 3]);
            let mut g = feats.matmul(w1.clone());
            if let Some(b1) = b1 {
                g = g + b1.clone();
            }
            pre = pre + relu(g).matmul(w2.clone()).reshape([r, w, d]);
        }
        let q = h_top.matmul(f.q.clone());
        let ctx = if fused_train::flex_autodiff(&pre) {
            // Training on the CPU: relu, scores, masked softmax and the weighted sum as one op
            // with a hand-written backward.
            let valid = match valid {
                Some(m) => m.float(),
                None => Tensor::ones([r, w], &pre.device()),
            };
            fused_train::window_attention(q, pre, valid)
        } else {
            let p_feat = relu(pre);
            let q = q.reshape([r, 1, d]);
            let scores = q.matmul(p_feat.clone().swap_dims(1, 2)).reshape([r, w]);
            let scores = match valid {
                Some(m) => scores.mask_fill(m.bool_not(), MASKED_LOGIT),
                None => scores,
            };
            let p = softmax(scores, 1).reshape([r, 1, w]);
            p.matmul(p_feat).reshape([r, d])
        };
        let ctx = ctx.matmul(f.v.clone());
        match &f.v_bias {
            Some(b) => ctx + b.clone(),
            None => ctx,
        }
    }
}
