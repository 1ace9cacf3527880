//! The lane tables of the RLA decoder: per-lane node features and geometry computed once per
//! forward pass, the weight folding that keeps `K`, `V` and `E` from ever being formed, and the
//! row layout (lane x mode) the steps run on.

use super::*;

impl RlaDecoder {
    /// Folds the attention's linear maps once per pass. With `P_w = relu(pre_w)` the window
    /// keys and values are `K_w = P_w W_eo W_K + b_eo W_K`, `V_w = P_w W_eo W_V + b_eo W_V`, so
    /// - `q . K_w / sqrt(d) = P_w . (h W_Q (W_eo W_K)^T / sqrt(d)) + c`, where `c` is the same
    ///   for every key of a row and cancels in the softmax;
    /// - `sum_w p_w V_w = (sum_w p_w P_w) W_eo W_V + b_eo W_V` (the weights sum to 1);
    /// - `R`'s last layer and `E`'s `R` half compose: `(g W_r2 + b_r2) W_er`.
    ///
    /// The `[R, W, d]` keys, values and `E` are never formed: per step only one `[R W, d] x
    /// [d, d]` matmul remains (the `R` MLP), instead of five.
    pub(super) fn fold(&self) -> Folded {
        let first = |g: &StackedGru| {
            // Invariant: the stacks are built with 2 layers.
            let c = &g.layers[0].input;
            (c.weight.val(), c.bias.as_ref().map(|b| b.val()))
        };
        let (w_wp, b_wp) = first(&self.wp_gru);
        let (w_g, b_g) = first(&self.gru);
        let gi = Tensor::cat(vec![w_wp, w_g], 1);
        let gi_bias = match (b_wp, b_g) {
            (Some(a), Some(b)) => {
                let n = a.dims()[0] + b.dims()[0];
                Some(Tensor::cat(vec![a, b], 0).reshape([1, n]))
            }
            _ => None,
        };
        let dev = gi.device();
        let Some(att) = &self.attention else {
            let z = Tensor::zeros([1, 1], &dev);
            return Folded {
                q: z.clone(),
                v: z,
                v_bias: None,
                rel: None,
                gi,
                gi_bias,
            };
        };
        let w_eo = att.e_out.weight.val();
        let d = w_eo.dims()[1];
        let wk = w_eo.clone().matmul(att.wk.weight.val());
        let q = att
            .wq
            .weight
            .val()
            .matmul(wk.transpose())
            .div_scalar((d as f32).sqrt());
        let v = w_eo.matmul(att.wv.weight.val());
        let v_bias = att
            .e_out
            .bias
            .as_ref()
            .map(|b| b.val().reshape([1, d]).matmul(att.wv.weight.val()));
        let rel = match (&att.rel, &att.e_rel) {
            (Some(rel), Some(e_rel)) => Some((
                rel.l1.weight.val(),
                rel.l1.bias.as_ref().map(|b| b.val().reshape([1, d])),
                rel.l2.weight.val().matmul(e_rel.weight.val()),
            )),
            _ => None,
        };
        Folded {
            q,
            v,
            v_bias,
            rel,
            gi,
            gi_bias,
        }
    }

    /// Builds the per-lane tables from `lanes [B, N, H, 2]` and instance-level lanes
    /// `lane_feats [B, N, H, d]` (`None` exactly when [`Self::uses_lane_features`] is false).
    pub fn lane_tables(&self, lanes: Tensor<4>, lane_feats: Option<Tensor<4>>) -> LaneTables {
        let [b, n, h, _] = lanes.dims();
        let pos = lanes.reshape([b * n, h, 2]);
        let seg = if h > 1 {
            let diff = pos.clone().narrow(1, 1, h - 1) - pos.clone().narrow(1, 0, h - 1);
            // The last node takes the direction of the last segment.
            Tensor::cat(vec![diff.clone(), diff.narrow(1, h - 2, 1)], 1)
        } else {
            Tensor::zeros([b * n, 1, 2], &pos.device())
        };
        let dir = unit_or_x(seg.reshape([b * n * h, 2]));
        let geo = Tensor::cat(vec![pos.clone().reshape([b * n * h, 2]), dir], 1);
        let folded = self.fold();
        let e_lane = self
            .attention
            .as_ref()
            .zip(lane_feats.clone())
            .map(|(a, f)| {
                let d = f.dims()[3];
                let e = a.e_lane.forward(f.reshape([b * n * h, d]));
                match (&a.rel, &a.e_rel) {
                    (Some(rel), Some(e_rel)) => match &rel.l2.bias {
                        Some(b2) => e + b2.val().reshape([1, d]).matmul(e_rel.weight.val()),
                        None => e,
                    },
                    _ => e,
                }
            });
        let vector = self.lane_vector.as_ref().zip(lane_feats).map(|(lv, f)| {
            let d = f.dims()[3];
            let f = f.reshape([b * n, h, d]);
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
        let raw = self.raw_tables(&geo, e_lane.as_ref(), &folded);
        LaneTables {
            pos,
            geo,
            e_lane,
            folded,
            vector,
            raw,
            b,
            n,
            h,
        }
    }

    /// The tables and the encoder state of one lane per scenario, `lane [B]` (indices into
    /// `0..N`): what a pass that decodes only that lane needs (training: the lane closest to
    /// the ground truth, the only one the loss reads). Selecting rows is exact: every row reads
    /// only its own lane. The encoder waypoints keep every lane.
    pub fn select_lane(
        &self,
        t: &LaneTables,
        state: EncoderState,
        lane: Tensor<1, Int>,
    ) -> (LaneTables, EncoderState) {
        let (b, n, h) = (t.b, t.n, t.h);
        let dev = t.pos.device();
        let rows = Tensor::<1, Int>::arange(0..b as i64, &dev).mul_scalar(n as i64) + lane;
        let per_lane = |x: &Tensor<2>| {
            let c = x.dims()[1];
            x.clone()
                .reshape([b * n, h * c])
                .select(0, rows.clone())
                .reshape([b * h, c])
        };
        let geo = per_lane(&t.geo);
        let e_lane = t.e_lane.as_ref().map(per_lane);
        let raw = self.raw_tables(&geo, e_lane.as_ref(), &t.folded);
        let tables = LaneTables {
            pos: t.pos.clone().select(0, rows.clone()),
            geo,
            e_lane,
            folded: t.folded.clone(),
            vector: t.vector.clone().map(|v| v.select(0, rows.clone())),
            raw,
            b,
            n: 1,
            h,
        };
        let pick = |v: Vec<Tensor<2>>| v.into_iter().map(|x| x.select(0, rows.clone())).collect();
        let state = EncoderState {
            h: pick(state.h),
            wp: pick(state.wp),
            waypoints: state.waypoints,
        };
        (tables, state)
    }

    pub(super) fn rows(&self, t: &LaneTables, reps: usize) -> Rows {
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
            start: 0,
            reps,
        }
    }

    /// The tables' values for [`Self::context_fused`], when nothing is tracked by autodiff.
    pub(super) fn raw_tables(
        &self,
        geo: &Tensor<2>,
        e_lane: Option<&Tensor<2>>,
        f: &Folded,
    ) -> Option<RawTables> {
        let read = |t: &Tensor<2>| fused::Values::of(t.clone()).ok();
        let rel = match &f.rel {
            Some((w1, b1, _)) => Some((
                read(w1)?,
                match b1 {
                    Some(b) => Some(read(b)?),
                    None => None,
                },
            )),
            None => None,
        };
        Some(RawTables {
            geo: read(geo)?,
            e_lane: read(e_lane?)?,
            rel,
        })
    }
}
