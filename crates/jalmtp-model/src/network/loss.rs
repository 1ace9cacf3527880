//! Training loss, eqs. 9-12 of the paper plus a waypoint loss (`docs/SPEC.md#loss`):
//!
//! `L = L_reg + lambda1 L_lanecls + lambda2 L_trajcls + lambda_wp L_wp`, averaged over the
//! scenarios of the batch that have ground truth.
//!
//! - `D1(lane) = sum_t w_t dist(g_t, lane) / sum_t w_t`, `w_t = t m_t` (`beta(t) = t`,
//!   `t = 1..T_f`, `m_t` the ground-truth validity), `dist` = Euclidean distance to the nearest
//!   node; invalid lanes get `D1 = 1e9`. The best lane `i* = argmin D1`.
//! - `L_reg = min_k sum_t m_t |a_kt - g_t|_1 / sum_t m_t` on lane `i*` (L1 norm of the
//!   displacement, averaged over valid steps).
//! - Lane labels `softmax(-D1)`; trajectory labels `softmax(-D2)` over the modes of `i*`, `D2` =
//!   mean Euclidean displacement; both losses are soft-target cross-entropies on the logits.
//! - `L_wp`: L1 norm between each waypoint `b_t` of lane `i*` (encoder steps and all decoder
//!   modes) and the true position `lookahead` steps after `a_{t-1}` (observed or future),
//!   averaged over the terms whose target exists and is valid.

use burn::prelude::*;
use burn::tensor::activation::{log_softmax, softmax};

use super::config::JalMtpConfig;
use super::inputs::Inputs;
use super::model::Output;
use super::targets::lane_distance;
use crate::error::{ModelError, Result};

/// The four terms of the loss, one `T` each: scalar tensors here, their values in the
/// training step ([`crate::StepLoss`]) and the loop (`Option<f64>`, `None` for a term a network
/// does not have: LaneGCN has no lane or waypoint term). The log's `train_loss_<term>` columns
/// take these names.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LossTerms<T> {
    /// `L_reg`.
    pub reg: T,
    /// `L_lanecls` (zero with selectors off).
    pub lane: T,
    /// `L_trajcls` (zero with selectors off; LaneGCN's mode classification).
    pub traj: T,
    /// `L_wp`.
    pub wp: T,
}

impl<T> LossTerms<T> {
    /// Each term through `f`.
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> LossTerms<U> {
        LossTerms {
            reg: f(self.reg),
            lane: f(self.lane),
            traj: f(self.traj),
            wp: f(self.wp),
        }
    }

    /// Each term through the fallible `f`; the first error is the result.
    pub fn try_map<U, E>(
        self,
        mut f: impl FnMut(T) -> std::result::Result<U, E>,
    ) -> std::result::Result<LossTerms<U>, E> {
        Ok(LossTerms {
            reg: f(self.reg)?,
            lane: f(self.lane)?,
            traj: f(self.traj)?,
            wp: f(self.wp)?,
        })
    }

    /// The terms in a fixed order: reg, lane, traj, wp.
    pub fn into_array(self) -> [T; 4] {
        [self.reg, self.lane, self.traj, self.wp]
    }
}

impl<T: std::ops::AddAssign> std::ops::AddAssign for LossTerms<T> {
    fn add_assign(&mut self, other: Self) {
        self.reg += other.reg;
        self.lane += other.lane;
        self.traj += other.traj;
        self.wp += other.wp;
    }
}

/// The loss of a batch, each a scalar tensor `[1]` averaged over scenarios with ground truth.
#[derive(Debug, Clone)]
pub struct LossOutput {
    /// Weighted sum of the terms.
    pub total: Tensor<1>,
    /// The terms.
    pub terms: LossTerms<Tensor<1>>,
}

fn pick<const D: usize>(t: Tensor<D>, best: &Tensor<2, Int>) -> Tensor<D> {
    // Selects lane `best [B, 1]` along axis 1, keeping a size-1 axis.
    let dims = t.dims();
    let b = dims[0];
    let rest: usize = dims[2..].iter().product();
    let flat = t.reshape([b, dims[1], rest]);
    let out = flat.gather(1, best.clone().reshape([b, 1, 1]).expand([b, 1, rest]));
    let mut shape = dims;
    shape[1] = 1;
    out.reshape(shape)
}

/// [`pick`], or `t` itself when only the best lane was decoded (its lane axis has size 1).
fn pick_decoded<const D: usize>(t: Tensor<D>, best: &Tensor<2, Int>, decoded: bool) -> Tensor<D> {
    if decoded { t } else { pick(t, best) }
}

/// The loss of `out` against the ground truth in `x`. Errors when no scenario of the batch
/// has a valid future step.
pub fn loss(out: &Output, x: &Inputs, cfg: &JalMtpConfig) -> Result<LossOutput> {
    loss_part(out, x, cfg, scenarios_with_ground_truth(x)?)
}

/// Per scenario of `x`: 1 when it has at least one ground-truth step, else 0.
fn has_ground_truth(x: &Inputs) -> Result<Vec<f32>> {
    let [b, _] = x.future_mask.dims();
    Ok(x.future_mask
        .clone()
        .sum_dim(1)
        .reshape([b])
        .try_into_vec_as::<f32>()
        .map_err(|e| ModelError::Config(format!("reading future_mask: {e:?}")))?
        .into_iter()
        .map(|v| if v > 0.0 { 1.0 } else { 0.0 })
        .collect())
}

/// How many scenarios of `x` have ground truth (the loss averages over them).
pub fn scenarios_with_ground_truth(x: &Inputs) -> Result<f32> {
    Ok(has_ground_truth(x)?.iter().sum())
}

/// The loss of a part of a batch, averaged over the `batch_count` scenarios with ground truth of
/// the whole batch (not of the part), so that the parts' losses and gradients add up to the
/// whole batch's. Errors when `batch_count` is 0.
pub fn loss_part(
    out: &Output,
    x: &Inputs,
    cfg: &JalMtpConfig,
    batch_count: f32,
) -> Result<LossOutput> {
    let [b, _, k, tf, _] = out.trajectories.dims();
    let tp = x.history.dims()[1];
    let dev = x.lanes.device();
    if batch_count <= 0.0 {
        return Err(ModelError::NoGroundTruth);
    }
    let (has_gt, count) = (has_ground_truth(x)?, batch_count);
    let weight = Tensor::<1>::from_data(TensorData::new(has_gt, [b]), &dev).div_scalar(count);

    let d1 = lane_distance(x);
    let best = d1.clone().argmin(1);
    // The best lane's rows: picked from all lanes, or the only lane decoded (`forward_train`
    // decodes exactly `argmin D1`, the same lane).
    let decoded_best = out.decoded_lane.is_some();
    let fm = x.future_mask.clone().reshape([b, 1, tf]);
    let fm_den = x
        .future_mask
        .clone()
        .sum_dim(1)
        .clamp_min(1.0)
        .reshape([b, 1]);

    // Regression on the best lane.
    let pred = pick_decoded(out.trajectories.clone(), &best, decoded_best).reshape([b, k, tf, 2]);
    let diff = pred - x.future.clone().reshape([b, 1, tf, 2]);
    let l1 = diff.clone().abs().sum_dim(3).reshape([b, k, tf]);
    let ade_l1 = (l1 * fm.clone()).sum_dim(2).reshape([b, k]) / fm_den.clone();
    let reg = ade_l1.min_dim(1).reshape([b]);

    let zero = || Tensor::<1>::zeros([b], &dev);
    let (lane_cls, traj_cls) = if cfg.selectors {
        let y_lane = softmax(d1.neg(), 1);
        let lane_cls = (y_lane * log_softmax(out.lane_logits.clone(), 1))
            .sum_dim(1)
            .reshape([b])
            .neg();
        let l2 = diff.detach().square().sum_dim(3).sqrt().reshape([b, k, tf]);
        let d2 = (l2 * fm).sum_dim(2).reshape([b, k]) / fm_den;
        let y_traj = softmax(d2.div_scalar(cfg.loss.traj_label_temperature).neg(), 1);
        let logits = pick_decoded(out.traj_logits.clone(), &best, decoded_best).reshape([b, k]);
        let traj_cls = (y_traj * log_softmax(logits, 1))
            .sum_dim(1)
            .reshape([b])
            .neg();
        (lane_cls, traj_cls)
    } else {
        (zero(), zero())
    };

    // Waypoints: combined timeline of T_p + T_f positions.
    let la = cfg.waypoint_lookahead;
    let total = tp + tf;
    let c = Tensor::cat(vec![x.history.clone(), x.future.clone()], 1);
    let cm = Tensor::cat(vec![x.history_mask.clone(), x.future_mask.clone()], 1);
    let mut num = zero();
    let mut den = zero();
    // Encoder step s (input x_s, timeline index s) -> target index s + la.
    let n_e = (tp - 1).min(total.saturating_sub(la));
    if n_e > 0 {
        let wp = pick(out.encoder_waypoints.clone(), &best).reshape([b, tp - 1, 2]);
        let wp = wp.narrow(1, 0, n_e);
        let m = cm.clone().narrow(1, la, n_e);
        let e = (wp - c.clone().narrow(1, la, n_e))
            .abs()
            .sum_dim(2)
            .reshape([b, n_e]);
        num = num + (e * m.clone()).sum_dim(1).reshape([b]);
        den = den + m.sum_dim(1).reshape([b]);
    }
    // Decoder step j (input a at timeline index tp - 1 + j) -> target index tp - 1 + j + la.
    let n_d = tf.min((tf + 1).saturating_sub(la));
    if n_d > 0 {
        let wp = pick_decoded(out.waypoints.clone(), &best, decoded_best).reshape([b, k, tf, 2]);
        let wp = wp.narrow(2, 0, n_d);
        let target = c.narrow(1, tp - 1 + la, n_d).reshape([b, 1, n_d, 2]);
        let m = cm.narrow(1, tp - 1 + la, n_d).reshape([b, 1, n_d]);
        let e = (wp - target).abs().sum_dim(3).reshape([b, k, n_d]);
        num = num + (e * m.clone()).sum_dim(2).sum_dim(1).reshape([b]);
        den = den + m.sum_dim(2).reshape([b]).mul_scalar(k as f32);
    }
    let waypoint = num / den.clamp_min(1.0);

    let per = reg.clone()
        + lane_cls.clone().mul_scalar(cfg.loss.lambda_lane)
        + traj_cls.clone().mul_scalar(cfg.loss.lambda_traj)
        + waypoint.clone().mul_scalar(cfg.loss.lambda_wp);
    let avg = |t: Tensor<1>| (t * weight.clone()).sum();
    Ok(LossOutput {
        total: avg(per),
        terms: LossTerms {
            reg,
            lane: lane_cls,
            traj: traj_cls,
            wp: waypoint,
        }
        .map(avg),
    })
}

#[cfg(test)]
mod tests {
    use super::LossTerms;

    #[test]
    fn loss_terms_map_sum_and_keep_their_order() {
        let a = LossTerms {
            reg: 1.0f32,
            lane: 2.0,
            traj: 3.0,
            wp: 4.0,
        };
        assert_eq!(a.map(f64::from).into_array(), [1.0, 2.0, 3.0, 4.0]);
        let mut sum = LossTerms::default();
        sum += a;
        sum += a.map(|v| v * 10.0);
        assert_eq!(sum.into_array(), [11.0, 22.0, 33.0, 44.0]);
        let halves: Result<LossTerms<f32>, String> = a.try_map(|v| Ok(v / 2.0));
        assert_eq!(halves.unwrap().into_array(), [0.5, 1.0, 1.5, 2.0]);
        // The first failing term is the error; the later ones are not tried.
        let mut tried = Vec::new();
        let e = a.try_map(|v| {
            tried.push(v);
            if v >= 2.0 {
                Err(format!("term {v}"))
            } else {
                Ok(v)
            }
        });
        assert_eq!(
            (e.unwrap_err(), tried),
            ("term 2".to_string(), vec![1.0, 2.0])
        );
    }
}
