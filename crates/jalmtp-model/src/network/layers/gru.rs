//! Single-step GRU cells with PyTorch semantics.
//!
//! burn's `nn::Gru` is sequence-only and keeps three gate controllers (six small matmuls per
//! step). This cell packs the gates like PyTorch: one `[in, 3d]` input transform and one
//! `[d, 3d]` hidden transform, columns in (r, z, n) order, so a step is two matmuls:
//!
//! ```text
//! r = sigmoid(x W_ir + b_ir + h W_hr + b_hr)
//! z = sigmoid(x W_iz + b_iz + h W_hz + b_hz)
//! n = tanh(x W_in + b_in + r * (h W_hn + b_hn))   // reset applied after the hidden transform
//! h' = (1 - z) * n + z * h
//! ```
//!
//! PyTorch mapping: `weight_ih = input.weight^T` (`[3d, in]`), `bias_ih = input.bias`,
//! `weight_hh = hidden.weight^T`, `bias_hh = hidden.bias`.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{sigmoid, tanh};

/// One GRU layer, one time step.
#[derive(Module, Debug)]
pub struct GruCell {
    /// Input transform `[in, 3d]`, gates (r, z, n).
    pub input: Linear,
    /// Hidden transform `[d, 3d]`, gates (r, z, n).
    pub hidden: Linear,
}

impl GruCell {
    /// New cell `d_in -> d_hidden`.
    pub fn new(d_in: usize, d_hidden: usize, device: &Device) -> Self {
        GruCell {
            input: LinearConfig::new(d_in, 3 * d_hidden).init(device),
            hidden: LinearConfig::new(d_hidden, 3 * d_hidden).init(device),
        }
    }

    /// Hidden size `d`.
    pub fn d_hidden(&self) -> usize {
        self.hidden.weight.dims()[0]
    }

    /// One step: `x [R, in]`, `h [R, d]` -> `h' [R, d]`.
    pub fn forward(&self, x: Tensor<2>, h: Tensor<2>) -> Tensor<2> {
        let gi = self.input.forward(x);
        self.forward_gates(gi, h)
    }

    /// One step from a precomputed input transform `gi = x W_i + b_i [R, 3d]` (lets callers
    /// batch the input transform of many steps, or of several cells sharing one input, into
    /// one matmul).
    pub fn forward_gates(&self, gi: Tensor<2>, h: Tensor<2>) -> Tensor<2> {
        let d = self.d_hidden();
        let gh = self.hidden.forward(h.clone());
        // Inference: one fused pass.
        let (gi, gh, h) = match super::fused::gru_update(gi, gh, h) {
            Ok(out) => return out,
            Err(back) => back,
        };
        // Training on the CPU: one op with a hand-written backward (`fused_train`).
        let [rows, _] = h.dims();
        let fits = gi.dims() == [rows, 3 * d] && gh.dims() == [rows, 3 * d];
        if fits && super::fused_train::flex_autodiff(&h) {
            return super::fused_train::gru_update(gi, gh, h);
        }
        // r and z in one sigmoid over the first 2d columns.
        let rz = sigmoid(gi.clone().narrow(1, 0, 2 * d) + gh.clone().narrow(1, 0, 2 * d));
        let r = rz.clone().narrow(1, 0, d);
        let z = rz.narrow(1, d, d);
        let n = tanh(gi.narrow(1, 2 * d, d) + r * gh.narrow(1, 2 * d, d));
        // h' = n + z * (h - n) == (1 - z) n + z h
        n.clone() + z * (h - n)
    }
}

/// Stacked GRU layers run one step at a time (layer l's output feeds layer l + 1).
#[derive(Module, Debug)]
pub struct StackedGru {
    /// Layers, bottom first.
    pub layers: Vec<GruCell>,
}

impl StackedGru {
    /// `n_layers` layers: `d_in -> d`, then `d -> d`.
    pub fn new(d_in: usize, d_hidden: usize, n_layers: usize, device: &Device) -> Self {
        let layers = (0..n_layers)
            .map(|l| GruCell::new(if l == 0 { d_in } else { d_hidden }, d_hidden, device))
            .collect();
        StackedGru { layers }
    }

    /// One step: `x [R, in]`, one state `[R, d]` per layer -> the new states (top last).
    pub fn forward(&self, x: Tensor<2>, state: Vec<Tensor<2>>) -> Vec<Tensor<2>> {
        let gi = self.layers[0].input.forward(x);
        self.forward_gates(gi, state)
    }

    /// One step with the bottom layer's input transform precomputed (`gi [R, 3d]`, see
    /// [`GruCell::forward_gates`]).
    pub fn forward_gates(&self, gi: Tensor<2>, state: Vec<Tensor<2>>) -> Vec<Tensor<2>> {
        let mut out: Vec<Tensor<2>> = Vec::with_capacity(state.len());
        for (l, (cell, h)) in self.layers.iter().zip(state).enumerate() {
            let h = match out.last() {
                Some(below) if l > 0 => cell.forward(below.clone(), h),
                _ => cell.forward_gates(gi.clone(), h),
            };
            out.push(h);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::Param;

    fn set(l: &mut Linear, w: Vec<f32>, b: Vec<f32>, din: usize, dout: usize, dev: &Device) {
        l.weight = Param::from_tensor(Tensor::from_data(TensorData::new(w, [din, dout]), dev));
        l.bias = Some(Param::from_tensor(Tensor::from_data(
            TensorData::new(b, [dout]),
            dev,
        )));
    }

    /// d = 1, in = 1, hand-computed with the PyTorch formulas.
    #[test]
    fn hand_computed_step() {
        let _rng = crate::rng_lock();
        let dev = Device::flex();
        let mut c = GruCell::new(1, 1, &dev);
        // (r, z, n) columns.
        set(
            &mut c.input,
            vec![0.5, -1.0, 2.0],
            vec![0.1, 0.0, -0.2],
            1,
            3,
            &dev,
        );
        set(
            &mut c.hidden,
            vec![1.0, 0.5, -1.5],
            vec![0.0, 0.3, 0.4],
            1,
            3,
            &dev,
        );
        let (x, h) = (0.7f64, -0.4f64);
        let sig = |v: f64| 1.0 / (1.0 + (-v).exp());
        let r = sig(0.5 * x + 0.1 + 1.0 * h + 0.0);
        let z = sig(-x + 0.5 * h + 0.3);
        let n = (2.0 * x - 0.2 + r * (-1.5 * h + 0.4)).tanh();
        let want = (1.0 - z) * n + z * h;
        let got = c.forward(
            Tensor::from_data([[x as f32]], &dev),
            Tensor::from_data([[h as f32]], &dev),
        );
        let got = got.try_into_vec_as::<f32>().unwrap()[0] as f64;
        assert!((got - want).abs() < 1e-6, "{got} vs {want}");
    }

    /// The packed cell agrees with burn's own `nn::Gru` (reset after) given the same gates.
    #[test]
    fn matches_burn_gru_sequence() {
        let _rng = crate::rng_lock();
        let dev = Device::flex();
        dev.seed(3);
        let (din, d, t, rows) = (3, 4, 5, 2);
        let g = burn::nn::gru::GruConfig::new(din, d, true).init(&dev);
        let cat = |a: &Linear, b: &Linear, c: &Linear| -> Linear {
            let w = Tensor::cat(vec![a.weight.val(), b.weight.val(), c.weight.val()], 1);
            let bias = Tensor::cat(
                vec![
                    a.bias.as_ref().unwrap().val(),
                    b.bias.as_ref().unwrap().val(),
                    c.bias.as_ref().unwrap().val(),
                ],
                0,
            );
            Linear {
                weight: Param::from_tensor(w),
                bias: Some(Param::from_tensor(bias)),
            }
        };
        let cell = GruCell {
            input: cat(
                &g.reset_gate.input_transform,
                &g.update_gate.input_transform,
                &g.new_gate.input_transform,
            ),
            hidden: cat(
                &g.reset_gate.hidden_transform,
                &g.update_gate.hidden_transform,
                &g.new_gate.hidden_transform,
            ),
        };
        let x = Tensor::<3>::random(
            [rows, t, din],
            burn::tensor::Distribution::Normal(0.0, 1.0),
            &dev,
        );
        let want = g.forward(x.clone(), None);
        let mut h = Tensor::zeros([rows, d], &dev);
        for s in 0..t {
            let xs = x.clone().narrow(1, s, 1).reshape([rows, din]);
            h = cell.forward(xs, h);
            let w = want.clone().narrow(1, s, 1).reshape([rows, d]);
            let diff = (h.clone() - w).abs().max().into_scalar::<f32>();
            assert!(diff < 1e-5, "step {s}: {diff}");
        }
    }
}
