//! LaneGCN's loss (its `PredLoss`): over every actor with a ground-truth future, the mode whose
//! endpoint (at the actor's last valid future step) is nearest the truth is regressed with a
//! smooth L1 loss over the valid steps, and the scores get a max-margin loss pushing the
//! nearest mode's score at least `margin` above every clearly worse mode's.
//!
//! `L = cls_coef * sum max(0, margin - (s_best - s_k)) / n_cls + reg_coef * sum smoothL1 /
//! n_reg`, where the margin terms count only actors whose best endpoint is within
//! `cls_threshold` of the truth and modes whose endpoint is more than `cls_ignore` farther than
//! the best's, `n_cls` is the number of margin terms that are active (`s_best - s_k <
//! margin`), and `n_reg` the number of valid future steps of the actors counted.

use burn::prelude::*;

use super::config::LaneGcnConfig;
use super::inputs::LaneGcnInputs;
use crate::error::{ModelError, Result};

/// The loss of one batch.
#[derive(Debug, Clone)]
pub struct LaneGcnLoss {
    /// Total `[1]` (on the autodiff device when the inputs are).
    pub total: Tensor<1>,
    /// Classification part, already divided by `num_cls`.
    pub cls: f64,
    /// Regression part, already divided by `num_reg`.
    pub reg: f64,
    /// Active margin terms.
    pub num_cls: usize,
    /// Valid future steps regressed.
    pub num_reg: usize,
}

/// Denominator guard of LaneGCN's normalisation (`+ 1e-10`).
const EPS: f64 = 1e-10;

fn float_tensor<const D: usize>(v: Vec<f32>, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(v, shape), device)
}

/// The loss of `reg [A, K, T_f, 2]` and `cls [A, K]` against the actors' futures in `x`.
/// Errors when no actor of the batch has a ground-truth future.
pub fn lanegcn_loss(
    reg: &Tensor<4>,
    cls: &Tensor<2>,
    x: &LaneGcnInputs,
    cfg: &LaneGcnConfig,
) -> Result<LaneGcnLoss> {
    let [a, k, t, _] = reg.dims();
    let device = reg.device();
    let has = &x.future_mask_values;
    // Rows with a valid future and their last valid step.
    let (rows, last): (Vec<usize>, Vec<usize>) = (0..a)
        .filter_map(|r| (0..t).rev().find(|&s| has[r * t + s] > 0.0).map(|s| (r, s)))
        .unzip();
    if rows.is_empty() {
        return Err(ModelError::NoGroundTruth);
    }
    let n = rows.len();
    let values = reg
        .clone()
        .try_into_vec_as::<f32>()
        .map_err(|e| ModelError::Config(format!("reading the trajectories: {e:?}")))?;
    let gt = &x.future_values;
    // Per counted row: the nearest mode (first of equals) and the modes its margin covers.
    let mut best = vec![0.0f32; n * k];
    let mut covered = vec![0.0f32; n * k];
    for (i, (&r, &s)) in rows.iter().zip(&last).enumerate() {
        let g = [gt[(r * t + s) * 2], gt[(r * t + s) * 2 + 1]];
        let d: Vec<f32> = (0..k)
            .map(|m| {
                let p = ((r * k + m) * t + s) * 2;
                (values[p] - g[0]).hypot(values[p + 1] - g[1])
            })
            .collect();
        let (mut j, mut dmin) = (0, d[0]);
        for (m, &dm) in d.iter().enumerate() {
            if dm < dmin {
                (j, dmin) = (m, dm);
            }
        }
        best[i * k + j] = 1.0;
        if dmin < cfg.cls_threshold {
            for m in 0..k {
                if d[m] - dmin > cfg.cls_ignore {
                    covered[i * k + m] = 1.0;
                }
            }
        }
    }
    let idx = Tensor::<1, Int>::from_data(
        TensorData::new(rows.iter().map(|&r| r as i64).collect::<Vec<_>>(), [n]),
        &device,
    );
    let best = float_tensor(best, [n, k], &device);
    let covered = float_tensor(covered, [n, k], &device);
    let cls = cls.clone().select(0, idx.clone());
    let cls_best = (cls.clone() * best.clone()).sum_dim(1);
    let mgn = cls_best - cls;
    let active = mgn.clone().lower_elem(cfg.margin).float() * covered;
    let num_cls = active.clone().sum().into_scalar::<f64>().round() as usize;
    let cls_sum = (active * (mgn.neg().add_scalar(cfg.margin))).sum();

    let pred = (reg.clone().select(0, idx.clone()) * best.reshape([n, k, 1, 1]))
        .sum_dim(1)
        .reshape([n, t, 2]);
    let has = x.future_mask.clone().select(0, idx.clone());
    let num_reg = has.clone().sum().into_scalar::<f64>().round() as usize;
    let diff = (pred - x.future.clone().select(0, idx)).abs();
    // Smooth L1 with beta 1: 0.5 d^2 below 1, d - 0.5 above, as 0.5 min(d, 1)^2 + d - min(d, 1).
    let small = diff.clone().clamp_max(1.0);
    let sl1 = small.clone().powi_scalar(2).mul_scalar(0.5) + diff - small;
    let reg_sum = (sl1 * has.reshape([n, t, 1])).sum();

    let cls_term = cls_sum.mul_scalar(f64::from(cfg.cls_coef) / (num_cls as f64 + EPS));
    let reg_term = reg_sum.mul_scalar(f64::from(cfg.reg_coef) / (num_reg as f64 + EPS));
    let cls_v = cls_term.clone().into_scalar::<f64>();
    let reg_v = reg_term.clone().into_scalar::<f64>();
    Ok(LaneGcnLoss {
        total: cls_term + reg_term,
        cls: cls_v,
        reg: reg_v,
        num_cls,
        num_reg,
    })
}
