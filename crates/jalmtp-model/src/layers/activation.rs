//! Sigmoid and tanh for the recurrent cells, fast where no gradient is tracked.
//!
//! burn-flex 0.22.1 evaluates `sigmoid` with a branch per element and `tanh` with libm's
//! `tanhf`: 6.5 and 13 ns per element here, against 3 ns for `exp` and under 0.3 ns for the
//! arithmetic ops. The GRU layers of the decoder spend a third of a batch-1 forward in them
//! (BENCHMARKS.md). Written with one `exp` and arithmetic, both are 2-3x faster:
//! `sigmoid(x) = 1 / (1 + e^-x)`, `tanh(x) = 1 - 2 / (e^2x + 1)`; both saturate correctly
//! (`e^x = inf` gives 0 and 1, or 1 and -1) and differ from the fused ops by a few float ulps
//! (absolute error below 1e-6, tested).
//!
//! Under autodiff the fused ops stay: their backward is one op that reuses the output, while
//! the composite would record four to six nodes per call and keep two more activations alive
//! until backward.

use burn::prelude::*;
use burn::tensor::activation;

/// `sigmoid(x)`: the fused op when `x` is tracked by autodiff, one `exp` otherwise.
pub fn sigmoid<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    if x.is_tracked() {
        activation::sigmoid(x)
    } else {
        x.neg().exp().add_scalar(1.0).recip()
    }
}

/// `tanh(x)`: the fused op when `x` is tracked by autodiff, one `exp` otherwise.
pub fn tanh<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    if x.is_tracked() {
        activation::tanh(x)
    } else {
        x.mul_scalar(2.0)
            .exp()
            .add_scalar(1.0)
            .recip()
            .mul_scalar(-2.0)
            .add_scalar(1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(dev: &Device) -> Tensor<1> {
        // Dense around 0 (where tanh's composite cancels), the saturation edges of f32, and
        // values whose exp overflows.
        let mut v: Vec<f32> = (-2000..=2000).map(|i| i as f32 * 0.005).collect();
        v.extend([
            -1e-7f32, 1e-7, -20.0, 20.0, -44.0, 44.0, -88.0, 88.0, -100.0, 100.0, -1e30, 1e30,
        ]);
        Tensor::from_data(TensorData::new(v.clone(), [v.len()]), dev)
    }

    fn max_abs_diff(a: Tensor<1>, b: Tensor<1>) -> f32 {
        let (a, b) = (
            a.try_into_vec_as::<f32>().unwrap(),
            b.try_into_vec_as::<f32>().unwrap(),
        );
        assert!(a.iter().all(|x| x.is_finite()), "non-finite output");
        a.iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max)
    }

    #[test]
    fn untracked_matches_the_fused_ops_in_f64() {
        let dev = Device::flex();
        let x = grid(&dev);
        assert!(!x.is_tracked());
        let xs = x.clone().try_into_vec_as::<f32>().unwrap();
        let want = |f: fn(f64) -> f64| {
            let v: Vec<f32> = xs.iter().map(|&x| f(x as f64) as f32).collect();
            Tensor::<1>::from_data(TensorData::new(v, [xs.len()]), &dev)
        };
        let s = max_abs_diff(sigmoid(x.clone()), want(|x| 1.0 / (1.0 + (-x).exp())));
        let t = max_abs_diff(tanh(x.clone()), want(f64::tanh));
        assert!(s < 1e-6 && t < 1e-6, "sigmoid {s}, tanh {t}");
        // And the fused ops agree with the same f64 reference.
        assert!(max_abs_diff(activation::tanh(x), want(f64::tanh)) < 1e-6);
    }

    #[test]
    fn tracked_inputs_get_exact_gradients() {
        let dev = Device::flex().autodiff();
        let x = grid(&dev).require_grad();
        assert!((x.clone() * 2.0).is_tracked());
        let y = sigmoid(x.clone()) + tanh(x.clone());
        let g = y.sum().backward();
        let grad = x
            .grad(&g)
            .expect("x is tracked")
            .try_into_vec_as::<f32>()
            .unwrap();
        let xs = x.try_into_vec_as::<f32>().unwrap();
        for (x, g) in xs.iter().zip(&grad) {
            let (s, t) = (1.0 / (1.0 + (-*x as f64).exp()), (*x as f64).tanh());
            let want = s * (1.0 - s) + 1.0 - t * t;
            assert!((*g as f64 - want).abs() < 1e-6, "x {x}: {g} vs {want}");
        }
    }
}
