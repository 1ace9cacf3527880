//! One training step: forward, loss, backward, Adam (lr 1e-3) with gradient clipping.

use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;

use crate::error::{ModelError, Result};
use crate::loss::loss;
use crate::predictor::{Inputs, JalMtp};

/// Loss values of one step (before the update).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepLoss {
    /// Total loss.
    pub total: f32,
    /// `L_reg`.
    pub reg: f32,
    /// `L_lanecls`.
    pub lane_cls: f32,
    /// `L_trajcls`.
    pub traj_cls: f32,
    /// `L_wp`.
    pub waypoint: f32,
}

/// A model on an autodiff device and its Adam state.
///
/// Clipping is burn's `GradientClipping::Norm`, which clips each parameter tensor's gradient
/// to the norm (PyTorch's `clip_grad_norm_` clips the global norm instead). Adam's epsilon is
/// PyTorch's 1e-8.
pub struct Trainer {
    /// The model being trained (parameters on an autodiff device).
    pub model: JalMtp,
    optim: ModuleOptimizer,
    lr: f64,
}

fn scalar(t: Tensor<1>) -> Result<f32> {
    t.try_into_vec_as::<f32>()
        .ok()
        .and_then(|v| v.first().copied())
        .ok_or_else(|| ModelError::Config("loss is not a scalar".into()))
}

impl Trainer {
    /// Wraps `model` (built on `device.autodiff()`) with Adam from its config.
    pub fn new(model: JalMtp) -> Self {
        let cfg = model.config();
        let lr = cfg.learning_rate;
        let optim = AdamConfig::new()
            .with_epsilon(1e-8)
            .with_grad_clipping(Some(GradientClippingConfig::Norm(cfg.grad_clip)))
            .init();
        Trainer { model, optim, lr }
    }

    /// One step on `x`; returns the loss before the update. Errors on a batch without ground
    /// truth or a non-finite loss (the model is then left unchanged).
    pub fn step(&mut self, x: &Inputs) -> Result<StepLoss> {
        let out = self.model.forward(x);
        let l = loss(&out, x, self.model.config())?;
        let values = StepLoss {
            total: scalar(l.total.clone())?,
            reg: scalar(l.reg)?,
            lane_cls: scalar(l.lane_cls)?,
            traj_cls: scalar(l.traj_cls)?,
            waypoint: scalar(l.waypoint)?,
        };
        if !values.total.is_finite() {
            return Err(ModelError::NonFinite("loss"));
        }
        let grads = GradientsParams::from_grads(l.total.backward(), &self.model);
        self.model = self.optim.step(self.lr, self.model.clone(), grads);
        Ok(values)
    }
}
