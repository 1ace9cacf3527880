//! 1D convolutions over sequences laid out `[rows, length, channels]` (the model's layout);
//! burn's `Conv1d` wants `[rows, channels, length]`, so these helpers transpose around it.

use burn::nn::PaddingConfig1d;
use burn::nn::conv::{Conv1d, Conv1dConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

/// Kernel-3 Conv1d with zero "same" padding (`padding = dilation`), so the length is kept.
/// Weight `[out, in, 3]`, identical to PyTorch's `nn.Conv1d(in, out, 3, padding=dil,
/// dilation=dil)`.
#[derive(Module, Debug)]
pub struct Conv1dSame {
    /// The convolution.
    pub conv: Conv1d,
}

impl Conv1dSame {
    /// New kernel-3 convolution `c_in -> c_out` with `dilation`.
    pub fn new(c_in: usize, c_out: usize, dilation: usize, device: &Device) -> Self {
        let conv = Conv1dConfig::new(c_in, c_out, 3)
            .with_dilation(dilation)
            .with_padding(PaddingConfig1d::Explicit(dilation, dilation))
            .init(device);
        Conv1dSame { conv }
    }

    /// `[R, L, c_in] -> [R, L, c_out]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        self.conv.forward(x.swap_dims(1, 2)).swap_dims(1, 2)
    }
}

/// Multi-scale lane CNN (`docs/SPEC.md#lane-encoder`): three kernel-3 branches with dilation 1, 2,
/// 4, summed, ReLU, then one more kernel-3 convolution (no activation after it).
#[derive(Module, Debug)]
pub struct MultiScaleConv {
    /// Dilation 1, 2 and 4 branches.
    pub branches: Vec<Conv1dSame>,
    /// Output convolution.
    pub out: Conv1dSame,
}

impl MultiScaleConv {
    /// New multi-scale CNN `c_in -> d`.
    pub fn new(c_in: usize, d: usize, device: &Device) -> Self {
        MultiScaleConv {
            branches: [1, 2, 4]
                .into_iter()
                .map(|dil| Conv1dSame::new(c_in, d, dil, device))
                .collect(),
            out: Conv1dSame::new(d, d, 1, device),
        }
    }

    /// `[R, L, c_in] -> [R, L, d]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let xt = x.swap_dims(1, 2);
        let mut sum: Option<Tensor<3>> = None;
        for b in &self.branches {
            let y = b.conv.forward(xt.clone());
            sum = Some(match sum {
                Some(s) => s + y,
                None => y,
            });
        }
        // Invariant: `new` always builds three branches.
        let h = relu(sum.expect("three branches"));
        self.out.conv.forward(h).swap_dims(1, 2)
    }
}

/// Per-step input `(x, y, dx, dy)` of a polyline `[R, L, 2]`: the point and its displacement
/// from the previous point (zero at the first point). Output `[R, L, 4]`.
pub fn with_displacements(p: Tensor<3>) -> Tensor<3> {
    let [r, l, _] = p.dims();
    let d = if l > 1 {
        let diff = p.clone().narrow(1, 1, l - 1) - p.clone().narrow(1, 0, l - 1);
        Tensor::cat(vec![Tensor::zeros([r, 1, 2], &p.device()), diff], 1)
    } else {
        Tensor::zeros([r, l, 2], &p.device())
    };
    Tensor::cat(vec![p, d], 2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::Param;

    #[test]
    fn dilated_conv_hand_computed() {
        let _rng = crate::rng_lock();
        let dev = Device::flex();
        let mut c = Conv1dSame::new(1, 1, 2, &dev);
        c.conv.weight = Param::from_tensor(Tensor::from_data([[[1.0f32, 10.0, 100.0]]], &dev));
        c.conv.bias = Some(Param::from_tensor(Tensor::from_data([0.5f32], &dev)));
        // x = 1..5; y_i = x_{i-2} + 10 x_i + 100 x_{i+2} + 0.5, zero padded.
        let x = Tensor::<3>::from_data([[[1.0f32], [2.0], [3.0], [4.0], [5.0]]], &dev);
        let y = c.forward(x).try_into_vec_as::<f32>().unwrap();
        let want = [310.5f32, 420.5, 531.5, 42.5, 53.5];
        for (a, b) in y.iter().zip(want) {
            assert!((a - b).abs() < 1e-4, "{y:?}");
        }
    }

    #[test]
    fn displacements() {
        let dev = Device::flex();
        let p = Tensor::<3>::from_data([[[0.0f32, 0.0], [1.0, 2.0], [3.0, 2.0]]], &dev);
        let v = with_displacements(p).try_into_vec_as::<f32>().unwrap();
        assert_eq!(v, vec![0., 0., 0., 0., 1., 2., 1., 2., 3., 2., 2., 0.]);
    }

    #[test]
    fn multiscale_keeps_length() {
        let _rng = crate::rng_lock();
        let dev = Device::flex();
        let m = MultiScaleConv::new(4, 8, &dev);
        let y = m.forward(Tensor::zeros([3, 7, 4], &dev));
        assert_eq!(y.dims(), [3, 7, 8]);
    }
}
