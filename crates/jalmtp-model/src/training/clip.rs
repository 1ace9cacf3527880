//! Global-norm gradient clipping with PyTorch's `clip_grad_norm_` semantics.
//!
//! burn's `GradientClipping::Norm` clips every parameter tensor on its own; docs/SPEC.md#training
//! (and the PyTorch twin) clip the norm of all gradients together, which keeps the update
//! direction.

use burn::module::{Module, ModuleVisitor, Param, ParamId};
use burn::optim::GradientsParams;
use burn::tensor::Tensor;

/// Squared L2 norm over every float parameter's gradient.
struct NormVisitor<'a> {
    grads: &'a GradientsParams,
    parts: Vec<Tensor<1>>,
}

impl ModuleVisitor for NormVisitor<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.get::<D>(param.id) {
            self.parts.push(g.square().sum());
        }
    }
}

/// Collects the ids (and ranks) of the float parameters that have a gradient.
struct IdVisitor<'a> {
    grads: &'a GradientsParams,
    ids: Vec<(ParamId, usize)>,
}

impl ModuleVisitor for IdVisitor<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if self.grads.get::<D>(param.id).is_some() {
            self.ids.push((param.id, D));
        }
    }
}

fn scale<const D: usize>(grads: &mut GradientsParams, id: ParamId, coef: f32) {
    if let Some(g) = grads.remove::<D>(id) {
        grads.register::<D>(id, g.mul_scalar(coef));
    }
}

/// Scales all gradients of `model` in `grads` by `min(1, max_norm / (total_norm + 1e-6))`,
/// where `total_norm` is the L2 norm of all gradients concatenated; returns `total_norm`
/// (before clipping), as `torch.nn.utils.clip_grad_norm_` does.
pub fn clip_global_norm<M: Module>(model: &M, grads: &mut GradientsParams, max_norm: f32) -> f64 {
    let mut nv = NormVisitor {
        grads,
        parts: Vec::new(),
    };
    model.visit(&mut nv);
    if nv.parts.is_empty() {
        return 0.0;
    }
    let total_sq = Tensor::cat(nv.parts, 0).sum();
    let total: f64 = total_sq.into_scalar::<f64>().sqrt();
    let coef = f64::from(max_norm) / (total + 1e-6);
    if coef < 1.0 {
        let mut iv = IdVisitor {
            grads,
            ids: Vec::new(),
        };
        model.visit(&mut iv);
        let coef = coef as f32;
        for (id, rank) in iv.ids {
            // Ranks above 5 do not occur in this crate's networks (conv weights are rank 3).
            match rank {
                1 => scale::<1>(grads, id, coef),
                2 => scale::<2>(grads, id, coef),
                3 => scale::<3>(grads, id, coef),
                4 => scale::<4>(grads, id, coef),
                5 => scale::<5>(grads, id, coef),
                _ => tracing::warn!(rank, "gradient of unsupported rank not clipped"),
            }
        }
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::{Linear, LinearConfig};
    use burn::tensor::{Device, TensorData};

    /// The weight gradient of `model` as a plain vector.
    fn weight_grad(model: &Linear, grads: &GradientsParams) -> Vec<f32> {
        grads
            .get::<2>(model.weight.id)
            .unwrap()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap()
    }

    #[test]
    fn clips_to_the_global_norm_like_pytorch() {
        let _rng = crate::rng_lock();
        let device = Device::flex().autodiff();
        let model: Linear = LinearConfig::new(2, 1).init(&device);
        // loss = 100 * sum(W x + b) with x = (3, 4): dL/dW = (300, 400), dL/db = 100.
        let x = Tensor::<2>::from_data(TensorData::new(vec![3.0f32, 4.0], [1, 2]), &device);
        let loss = model.forward(x).sum().mul_scalar(100.0);
        let mut grads = GradientsParams::from_grads(loss.backward(), &model);
        let total = clip_global_norm(&model, &mut grads, 5.0);
        // Hand-computed: sqrt(300^2 + 400^2 + 100^2) = sqrt(260000) = 509.902
        assert!((total - 260000f64.sqrt()).abs() < 1e-3, "{total}");
        let gw = weight_grad(&model, &grads);
        let gb: Vec<f32> = grads
            .get::<1>(model.bias.as_ref().unwrap().id)
            .unwrap()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let c = 5.0 / (260000f64.sqrt() + 1e-6);
        assert!((f64::from(gw[0]) - 300.0 * c).abs() < 1e-4);
        assert!((f64::from(gw[1]) - 400.0 * c).abs() < 1e-4);
        assert!((f64::from(gb[0]) - 100.0 * c).abs() < 1e-4);
        let norm = (gw[0].powi(2) + gw[1].powi(2) + gb[0].powi(2)).sqrt();
        assert!((norm - 5.0).abs() < 1e-4, "{norm}");
    }

    #[test]
    fn small_gradients_are_untouched() {
        let _rng = crate::rng_lock();
        let device = Device::flex().autodiff();
        let model: Linear = LinearConfig::new(2, 1).init(&device);
        let x = Tensor::<2>::from_data(TensorData::new(vec![0.3f32, 0.4], [1, 2]), &device);
        let mut grads = GradientsParams::from_grads(model.forward(x).sum().backward(), &model);
        let total = clip_global_norm(&model, &mut grads, 5.0);
        assert!((total - (0.09f64 + 0.16 + 1.0).sqrt()).abs() < 1e-5);
        let gw = weight_grad(&model, &grads);
        assert!((gw[0] - 0.3).abs() < 1e-6 && (gw[1] - 0.4).abs() < 1e-6);
    }
}
