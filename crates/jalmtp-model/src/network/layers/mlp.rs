//! Two-layer perceptron `Linear -> ReLU -> Linear`.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

/// `y = W2 relu(W1 x + b1) + b2` (weights `[in, out]`, burn's row layout).
#[derive(Module, Debug)]
pub struct Mlp {
    /// First layer.
    pub l1: Linear,
    /// Second layer.
    pub l2: Linear,
}

impl Mlp {
    /// New MLP `d_in -> d_hidden -> d_out`.
    pub fn new(d_in: usize, d_hidden: usize, d_out: usize, device: &Device) -> Self {
        Mlp {
            l1: LinearConfig::new(d_in, d_hidden).init(device),
            l2: LinearConfig::new(d_hidden, d_out).init(device),
        }
    }

    /// Applies the MLP on the last axis.
    pub fn forward<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        self.l2.forward(relu(self.l1.forward(x)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::Param;

    #[test]
    fn hand_computed() {
        let _rng = crate::rng_lock();
        let dev = Device::flex();
        let mut m = Mlp::new(2, 2, 1, &dev);
        // W1 = [[1, -1], [2, 1]] ([in, out]), b1 = [0, 0.5]; W2 = [[1], [3]], b2 = [-1].
        m.l1.weight = Param::from_tensor(Tensor::from_data([[1.0f32, -1.0], [2.0, 1.0]], &dev));
        m.l1.bias = Some(Param::from_tensor(Tensor::from_data([0.0f32, 0.5], &dev)));
        m.l2.weight = Param::from_tensor(Tensor::from_data([[1.0f32], [3.0]], &dev));
        m.l2.bias = Some(Param::from_tensor(Tensor::from_data([-1.0f32], &dev)));
        // x = (1, 1): h = relu(1 + 2, -1 + 1 + 0.5) = (3, 0.5); y = 3 + 1.5 - 1 = 3.5.
        // x = (1, -1): h = relu(1 - 2, -1 - 1 + 0.5) = (0, 0); y = -1.
        let y = m.forward(Tensor::<2>::from_data([[1.0f32, 1.0], [1.0, -1.0]], &dev));
        let v = y.try_into_vec_as::<f32>().unwrap();
        assert!(
            (v[0] - 3.5).abs() < 1e-6 && (v[1] + 1.0).abs() < 1e-6,
            "{v:?}"
        );
    }
}
