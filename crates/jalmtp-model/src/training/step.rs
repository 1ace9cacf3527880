//! One training step: forward, loss, backward, Adam with global-norm gradient clipping.

use burn::optim::{GradientsAccumulator, GradientsParams, ModuleOptimizer};
use burn::prelude::*;

use super::clip::clip_global_norm;
use crate::error::{ModelError, Result};
use crate::network::loss::{loss_part, scenarios_with_ground_truth};
use crate::network::{Inputs, JalMtp, LossTerms};
use crate::run_config::TrainConfig;

/// Loss values of one step (before the update).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepLoss {
    /// Total loss.
    pub total: f32,
    /// The terms.
    pub terms: LossTerms<f32>,
}

/// A model on an autodiff device and its Adam state: one optimizer step of a training run
/// ([`super::TrainLoop`]) at a constant learning rate, for benchmarks and tests.
///
/// Everything comes from a [`TrainConfig`], as in the training loop: Adam's betas and epsilon
/// (PyTorch's 1e-8), the learning rate, the global-norm gradient clipping (PyTorch's
/// `clip_grad_norm_`) and the number of batch parts.
pub struct Trainer {
    /// The model being trained (parameters on an autodiff device).
    pub model: JalMtp,
    optim: ModuleOptimizer,
    lr: f64,
    grad_clip_norm: Option<f32>,
    parts: usize,
}

fn scalar(t: Tensor<1>) -> Result<f32> {
    t.try_into_vec_as::<f32>()
        .ok()
        .and_then(|v| v.first().copied())
        .ok_or_else(|| ModelError::Config("loss is not a scalar".into()))
}

impl Trainer {
    /// Wraps `model` (built on `device.autodiff()`) with the optimizer of `cfg`; the batch is
    /// split into `cfg`'s parts, or the machine's ([`TrainConfig::parts_on`]).
    pub fn new(model: JalMtp, cfg: &TrainConfig) -> Self {
        let parts = match model.devices().first() {
            Some(d) => cfg.parts_on(d),
            None => cfg.parts.unwrap_or(DEFAULT_PARTS),
        };
        Trainer {
            model,
            optim: cfg.adam(),
            lr: cfg.lr,
            grad_clip_norm: cfg.grad_clip_norm,
            parts,
        }
    }

    /// The number of parts each batch is split into.
    pub fn parts(&self) -> usize {
        self.parts
    }

    /// One step on `x`; returns the loss before the update. Errors on a batch without ground
    /// truth or a non-finite loss (the model is then left unchanged).
    pub fn step(&mut self, x: &Inputs) -> Result<StepLoss> {
        let (values, mut grads) = gradients_in_parts(&self.model, x, self.parts)?;
        if !values.total.is_finite() {
            return Err(ModelError::NonFinite("loss"));
        }
        if let Some(c) = self.grad_clip_norm {
            clip_global_norm(&self.model, &mut grads, c);
        }
        self.model = self.optim.step(self.lr, self.model.clone(), grads);
        Ok(values)
    }
}

/// How many parts [`gradients`] splits a batch into (a fixed number, so that its results do
/// not depend on the machine; a training run's own number is `TrainConfig::parts`).
pub const DEFAULT_PARTS: usize = 2;

/// Loss values and gradients of `model` (on an autodiff device) on the batch `x`, split into
/// [`DEFAULT_PARTS`] parts (see [`gradients_in_parts`]).
pub fn gradients(model: &JalMtp, x: &Inputs) -> Result<(StepLoss, GradientsParams)> {
    gradients_in_parts(model, x, DEFAULT_PARTS)
}

/// Loss values and gradients of `model` on `x`, with the batch split into `parts` parts of
/// consecutive scenarios.
///
/// Each part runs forward ([`JalMtp::forward_train`]: only the lane closest to the ground
/// truth is decoded) and backward with its own copy of the parameters (`Module::fork`: new
/// autodiff leaves, same parameter ids), so that the parts build separate autodiff graphs that
/// do not share a lock, and the parts run side by side on up to one thread per rayon thread
/// (none inside the rayon pool; `parallel::in_parts_on`). Each part's loss is averaged over the
/// whole batch's scenarios with ground truth ([`loss_part`]), so the parts' gradients add up to
/// the whole batch's (up to float rounding); they are summed in part order. The parts depend on
/// `parts` only, never on the thread count, so a run gives the same weights on 1, 2 or 16
/// threads. Burn-flex's ops are too small to use two cores inside one graph: this is what does.
/// When the loss is not finite the gradients are empty (the caller must not step).
pub fn gradients_in_parts(
    model: &JalMtp,
    x: &Inputs,
    parts: usize,
) -> Result<(StepLoss, GradientsParams)> {
    let b = x.history.dims()[0];
    let parts = parts.clamp(1, b.max(1));
    let count = scenarios_with_ground_truth(x)?;
    let cfg = model.config();
    let device = model.devices().into_iter().next();
    let threads = device
        .as_ref()
        .map_or(1, |d| crate::parallel::threads_for(d, parts));
    let mut results = crate::parallel::in_parts_on(
        b,
        parts,
        threads,
        |r| -> Result<(StepLoss, GradientsParams)> {
            let (m, xp) = if parts == 1 {
                (model.clone(), x.clone())
            } else {
                let m = match &device {
                    Some(d) => model.clone().fork(d),
                    None => model.clone(),
                };
                (m, x.scenarios(r.start, r.len()))
            };
            let out = m.forward_train(&xp);
            let l = loss_part(&out, &xp, cfg, count)?;
            let values = StepLoss {
                total: scalar(l.total.clone())?,
                terms: l.terms.try_map(scalar)?,
            };
            if !values.total.is_finite() {
                return Ok((values, GradientsParams::new()));
            }
            Ok((values, GradientsParams::from_grads(l.total.backward(), &m)))
        },
    );
    // One part: its gradients as they are (no accumulation), as before the split existed.
    if parts == 1
        && let Some(single) = results.pop()
    {
        return single;
    }
    let mut total = StepLoss {
        total: 0.0,
        terms: LossTerms::default(),
    };
    let mut acc = GradientsAccumulator::<JalMtp>::new();
    for r in results {
        let (v, g) = r?;
        total.total += v.total;
        total.terms += v.terms;
        acc.accumulate(model, g);
    }
    if !total.total.is_finite() {
        return Ok((total, GradientsParams::new()));
    }
    Ok((total, acc.grads()))
}
