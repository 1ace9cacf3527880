//! LaneGCN's building blocks (its `fractal` layers): a bias-free linear layer followed by a
//! one-group group norm (`Linear`), the residual MLP block (`LinearRes`), and the residual
//! 1D-CNN block of ActorNet (`Res1d`), plus a fixed linear-interpolation upsampling.
//!
//! Every norm in LaneGCN is `GroupNorm(gcd(1, n), n)`, i.e. one group: over `[rows, C]` it is a
//! layer norm over the channels, over `[rows, C, T]` a norm over channels and time together,
//! each with a per-channel scale and shift (burn's `GroupNorm` with one group, eps 1e-5 as
//! PyTorch's).

use burn::nn::conv::{Conv1d, Conv1dConfig};
use burn::nn::{GroupNorm, GroupNormConfig, Linear, LinearConfig, PaddingConfig1d};
use burn::prelude::*;
use burn::tensor::activation::relu;

/// One-group group norm over `c` channels.
pub fn norm(c: usize, device: &Device) -> GroupNorm {
    GroupNormConfig::new(1, c).init(device)
}

/// A linear layer without bias.
pub fn linear_no_bias(c_in: usize, c_out: usize, device: &Device) -> Linear {
    LinearConfig::new(c_in, c_out).with_bias(false).init(device)
}

/// `relu?(norm(W x))`: LaneGCN's `Linear(n_in, n_out, norm="GN", ng=1, act)`.
#[derive(Module, Debug)]
pub struct LinearGn {
    /// Bias-free weight `[in, out]`.
    pub linear: Linear,
    /// One-group norm.
    pub norm: GroupNorm,
    #[module(skip)]
    act: bool,
}

impl LinearGn {
    /// New `c_in -> c_out`, with a ReLU at the end when `act`.
    pub fn new(c_in: usize, c_out: usize, act: bool, device: &Device) -> Self {
        LinearGn {
            linear: linear_no_bias(c_in, c_out, device),
            norm: norm(c_out, device),
            act,
        }
    }

    /// `[R, c_in] -> [R, c_out]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let y = self.norm.forward(self.linear.forward(x));
        if self.act { relu(y) } else { y }
    }
}

/// `relu(norm2(W2 relu(norm1(W1 x))) + x)`: LaneGCN's `LinearRes` with `n_in == n_out`.
#[derive(Module, Debug)]
pub struct LinearRes {
    /// First weight.
    pub linear1: Linear,
    /// Second weight.
    pub linear2: Linear,
    /// Norm after the first.
    pub norm1: GroupNorm,
    /// Norm after the second.
    pub norm2: GroupNorm,
}

impl LinearRes {
    /// New block on `c` channels.
    pub fn new(c: usize, device: &Device) -> Self {
        LinearRes {
            linear1: linear_no_bias(c, c, device),
            linear2: linear_no_bias(c, c, device),
            norm1: norm(c, device),
            norm2: norm(c, device),
        }
    }

    /// `[R, c] -> [R, c]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let h = relu(self.norm1.forward(self.linear1.forward(x.clone())));
        relu(self.norm2.forward(self.linear2.forward(h)) + x)
    }
}

/// Kernel-`k` bias-free Conv1d with padding `(k - 1) / 2` and `stride` over `[R, C, T]`.
fn conv(c_in: usize, c_out: usize, kernel: usize, stride: usize, device: &Device) -> Conv1d {
    let pad = (kernel - 1) / 2;
    Conv1dConfig::new(c_in, c_out, kernel)
        .with_stride(stride)
        .with_padding(PaddingConfig1d::Explicit(pad, pad))
        .with_bias(false)
        .init(device)
}

/// `norm(conv(x))`, optionally ReLU: LaneGCN's `Conv1d` block (kernel 3, bias-free), the
/// pyramid's lateral connections.
#[derive(Module, Debug)]
pub struct ConvGn {
    /// Kernel-3 convolution `[out, in, 3]`.
    pub conv: Conv1d,
    /// One-group norm.
    pub norm: GroupNorm,
    #[module(skip)]
    act: bool,
}

impl ConvGn {
    /// New `c_in -> c_out`, stride 1.
    pub fn new(c_in: usize, c_out: usize, act: bool, device: &Device) -> Self {
        ConvGn {
            conv: conv(c_in, c_out, 3, 1, device),
            norm: norm(c_out, device),
            act,
        }
    }

    /// `[R, c_in, T] -> [R, c_out, T]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let y = self.norm.forward(self.conv.forward(x));
        if self.act { relu(y) } else { y }
    }
}

/// The 1x1 strided convolution and norm that match a residual's shape to the block's output.
#[derive(Module, Debug)]
pub struct Downsample {
    /// Kernel-1 convolution.
    pub conv: Conv1d,
    /// One-group norm.
    pub norm: GroupNorm,
}

/// LaneGCN's `Res1d`: `relu?(norm2(conv2(relu(norm1(conv1(x))))) + down(x))`, kernel 3,
/// `conv1` with `stride`; `down` is a kernel-1 convolution and norm when the stride or the
/// channel count changes, else the identity.
#[derive(Module, Debug)]
pub struct Res1d {
    /// First convolution (strided).
    pub conv1: Conv1d,
    /// Second convolution.
    pub conv2: Conv1d,
    /// Norm after the first.
    pub bn1: GroupNorm,
    /// Norm after the second.
    pub bn2: GroupNorm,
    /// Shape-matching residual path.
    pub downsample: Option<Downsample>,
    #[module(skip)]
    act: bool,
}

impl Res1d {
    /// New block `c_in -> c_out` with `stride`; ReLU at the end when `act`.
    pub fn new(c_in: usize, c_out: usize, stride: usize, act: bool, device: &Device) -> Self {
        Res1d {
            conv1: conv(c_in, c_out, 3, stride, device),
            conv2: conv(c_out, c_out, 3, 1, device),
            bn1: norm(c_out, device),
            bn2: norm(c_out, device),
            downsample: (stride != 1 || c_in != c_out).then(|| Downsample {
                conv: conv(c_in, c_out, 1, stride, device),
                norm: norm(c_out, device),
            }),
            act,
        }
    }

    /// `[R, c_in, T] -> [R, c_out, ceil(T / stride)]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let h = relu(self.bn1.forward(self.conv1.forward(x.clone())));
        let h = self.bn2.forward(self.conv2.forward(h));
        let res = match &self.downsample {
            Some(d) => d.norm.forward(d.conv.forward(x)),
            None => x,
        };
        let y = h + res;
        if self.act { relu(y) } else { y }
    }
}

/// The `[len_in, len_out]` matrix of PyTorch's `F.interpolate(mode="linear",
/// align_corners=False, size=len_out)`: output `j` reads input position `(j + 0.5) len_in /
/// len_out - 0.5`, clamped at 0, linearly between its two neighbours.
pub fn interpolation_matrix(len_in: usize, len_out: usize) -> Vec<f32> {
    let mut m = vec![0.0f32; len_in * len_out];
    if len_in == 0 {
        return m;
    }
    let scale = len_in as f64 / len_out.max(1) as f64;
    for j in 0..len_out {
        let src = ((j as f64 + 0.5) * scale - 0.5).max(0.0);
        let i0 = (src.floor() as usize).min(len_in - 1);
        let i1 = (i0 + 1).min(len_in - 1);
        let l1 = (src - i0 as f64) as f32;
        m[i0 * len_out + j] += 1.0 - l1;
        m[i1 * len_out + j] += l1;
    }
    m
}

/// `[R, C, len_in] -> [R, C, len_out]`, linear interpolation as [`interpolation_matrix`].
pub fn upsample(x: Tensor<3>, len_out: usize) -> Tensor<3> {
    let [r, c, len_in] = x.dims();
    let m = Tensor::<2>::from_data(
        TensorData::new(interpolation_matrix(len_in, len_out), [len_in, len_out]),
        &x.device(),
    );
    x.reshape([r * c, len_in])
        .matmul(m)
        .reshape([r, c, len_out])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_is_pytorchs() {
        // F.interpolate(torch.tensor([[[0., 1., 2.]]]), size=6, mode="linear",
        // align_corners=False) = [0, 0.25, 0.75, 1.25, 1.75, 2].
        let dev = Device::flex();
        let x = Tensor::<3>::from_data([[[0.0f32, 1.0, 2.0]]], &dev);
        let y = upsample(x, 6).try_into_vec_as::<f32>().unwrap();
        let want = [0.0f32, 0.25, 0.75, 1.25, 1.75, 2.0];
        for (a, b) in y.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{y:?}");
        }
        // 13 -> 25 (an odd pyramid): every column sums to 1.
        let m = interpolation_matrix(13, 25);
        for j in 0..25 {
            let s: f32 = (0..13).map(|i| m[i * 25 + j]).sum();
            assert!((s - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn residual_blocks_keep_or_halve_the_length() {
        let _rng = crate::rng_lock();
        let dev = Device::flex();
        let x = Tensor::<3>::ones([2, 3, 20], &dev);
        let b = Res1d::new(3, 8, 2, true, &dev);
        assert!(b.downsample.is_some());
        assert_eq!(b.forward(x.clone()).dims(), [2, 8, 10]);
        let b = Res1d::new(3, 3, 1, true, &dev);
        assert!(b.downsample.is_none());
        assert_eq!(b.forward(x).dims(), [2, 3, 20]);
        let y = Res1d::new(8, 8, 2, true, &dev).forward(Tensor::ones([1, 8, 13], &dev));
        assert_eq!(y.dims(), [1, 8, 7]);
    }

    #[test]
    fn linear_gn_normalises_over_channels() {
        let _rng = crate::rng_lock();
        let dev = Device::flex();
        let l = LinearGn::new(3, 4, false, &dev);
        let y = l
            .forward(Tensor::from_data(
                [[1.0f32, -2.0, 0.5], [0.0, 3.0, 1.0]],
                &dev,
            ))
            .try_into_vec_as::<f32>()
            .unwrap();
        for row in y.chunks(4) {
            let mean = row.iter().sum::<f32>() / 4.0;
            let var = row.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / 4.0;
            assert!(mean.abs() < 1e-5 && (var - 1.0).abs() < 1e-3, "{row:?}");
        }
    }
}
