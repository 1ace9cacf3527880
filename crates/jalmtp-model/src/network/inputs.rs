//! The network's inputs as tensors: [`Inputs`] from a feature batch, every array checked
//! against the config's shapes.

use burn::prelude::*;
use jalmtp_data::features::FeatureBatch;

use super::config::JalMtpConfig;
use crate::error::{ModelError, Result};

/// Model inputs as tensors (agent-centric frame), shapes from the config.
#[derive(Debug, Clone)]
pub struct Inputs {
    /// `[B, T_p, 2]`.
    pub history: Tensor<3>,
    /// `[B, T_p]`.
    pub history_mask: Tensor<2>,
    /// `[B, T_f, 2]` (zeros without ground truth).
    pub future: Tensor<3>,
    /// `[B, T_f]`.
    pub future_mask: Tensor<2>,
    /// `[B, M, T_p, 2]`.
    pub agents: Tensor<4>,
    /// `[B, M, T_p]`.
    pub agents_mask: Tensor<3>,
    /// `[B, N, H, 2]`.
    pub lanes: Tensor<4>,
    /// `[B, N]`.
    pub lanes_mask: Tensor<2>,
    /// `[B, N, H, M]`.
    pub relation_mask: Tensor<4>,
    /// `[B, N, H, M, 2]`.
    pub relation_offset: Tensor<5>,
}

impl Inputs {
    /// Scenarios `start .. start + len` of the batch (views, no copy).
    pub fn scenarios(&self, start: usize, len: usize) -> Inputs {
        Inputs {
            history: self.history.clone().narrow(0, start, len),
            history_mask: self.history_mask.clone().narrow(0, start, len),
            future: self.future.clone().narrow(0, start, len),
            future_mask: self.future_mask.clone().narrow(0, start, len),
            agents: self.agents.clone().narrow(0, start, len),
            agents_mask: self.agents_mask.clone().narrow(0, start, len),
            lanes: self.lanes.clone().narrow(0, start, len),
            lanes_mask: self.lanes_mask.clone().narrow(0, start, len),
            relation_mask: self.relation_mask.clone().narrow(0, start, len),
            relation_offset: self.relation_offset.clone().narrow(0, start, len),
        }
    }

    /// The same inputs on `device` (copied there; a GPU's own or the CPU's).
    pub fn to_device(&self, device: &Device) -> Inputs {
        Inputs {
            history: self.history.clone().to_device(device),
            history_mask: self.history_mask.clone().to_device(device),
            future: self.future.clone().to_device(device),
            future_mask: self.future_mask.clone().to_device(device),
            agents: self.agents.clone().to_device(device),
            agents_mask: self.agents_mask.clone().to_device(device),
            lanes: self.lanes.clone().to_device(device),
            lanes_mask: self.lanes_mask.clone().to_device(device),
            relation_mask: self.relation_mask.clone().to_device(device),
            relation_offset: self.relation_offset.clone().to_device(device),
        }
    }
}

/// `data` as a tensor of `shape` on `device`: a length or a non-finite value is an error
/// naming `field` (the checked way every network builds its inputs from feature arrays).
pub(crate) fn tensor<const D: usize>(
    field: &'static str,
    data: &[f32],
    shape: [usize; D],
    device: &Device,
) -> Result<Tensor<D>> {
    let expected: usize = shape.iter().product();
    if data.len() != expected {
        return Err(ModelError::Shape {
            field,
            shape: format!("{shape:?}"),
            expected,
            got: data.len(),
        });
    }
    if data.iter().any(|v| !v.is_finite()) {
        return Err(ModelError::NonFinite(field));
    }
    Ok(Tensor::from_data(
        TensorData::new(data.to_vec(), shape),
        device,
    ))
}

impl Inputs {
    /// Converts a feature batch, checking every array against the config's shapes.
    pub fn from_batch(batch: &FeatureBatch, cfg: &JalMtpConfig, device: &Device) -> Result<Self> {
        let b = batch.batch_size;
        if b == 0 {
            return Err(ModelError::Shape {
                field: "batch_size",
                shape: "[B > 0]".into(),
                expected: 1,
                got: 0,
            });
        }
        let (tp, tf, m, n, h) = cfg.input_dims();
        Ok(Inputs {
            history: tensor("history", &batch.history, [b, tp, 2], device)?,
            history_mask: tensor("history_mask", &batch.history_mask, [b, tp], device)?,
            future: tensor("future", &batch.future, [b, tf, 2], device)?,
            future_mask: tensor("future_mask", &batch.future_mask, [b, tf], device)?,
            agents: tensor("agents", &batch.agents, [b, m, tp, 2], device)?,
            agents_mask: tensor("agents_mask", &batch.agents_mask, [b, m, tp], device)?,
            lanes: tensor("lanes", &batch.lanes, [b, n, h, 2], device)?,
            lanes_mask: tensor("lanes_mask", &batch.lanes_mask, [b, n], device)?,
            relation_mask: tensor("relation_mask", &batch.relation_mask, [b, n, h, m], device)?,
            relation_offset: tensor(
                "relation_offset",
                &batch.relation_offset,
                [b, n, h, m, 2],
                device,
            )?,
        })
    }
}
