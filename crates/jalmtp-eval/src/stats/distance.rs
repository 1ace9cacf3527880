//! Distances between two one-dimensional samples: Wasserstein-1 (earth mover's) and
//! Kolmogorov-Smirnov, both on the empirical distribution functions.

/// The sample's finite values, sorted.
fn sorted(x: &[f64]) -> Vec<f64> {
    let mut v: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v
}

/// Walks the merged support of two sorted samples, calling `f(x, next_x, F_a(x), F_b(x))` for
/// each interval `[x, next_x)` between consecutive distinct values.
fn walk(a: &[f64], b: &[f64], mut f: impl FnMut(f64, f64, f64, f64)) {
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (mut i, mut j) = (0usize, 0usize);
    while i < a.len() || j < b.len() {
        let x = match (a.get(i), b.get(j)) {
            (Some(&u), Some(&v)) => u.min(v),
            (Some(&u), None) => u,
            (None, Some(&v)) => v,
            (None, None) => break,
        };
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        let next = match (a.get(i), b.get(j)) {
            (Some(&u), Some(&v)) => u.min(v),
            (Some(&u), None) => u,
            (None, Some(&v)) => v,
            (None, None) => x,
        };
        f(x, next, i as f64 / na, j as f64 / nb);
    }
}

/// Wasserstein-1 distance between the empirical distributions of `a` and `b`: the integral of
/// `|F_a - F_b|`, in the samples' unit. Non-finite values are ignored; `None` when either
/// sample has no finite value.
pub fn wasserstein1(a: &[f64], b: &[f64]) -> Option<f64> {
    let (a, b) = (sorted(a), sorted(b));
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let mut w = 0.0;
    walk(&a, &b, |x, next, fa, fb| w += (fa - fb).abs() * (next - x));
    Some(w)
}

/// Two-sample Kolmogorov-Smirnov statistic: the largest `|F_a - F_b|`, in [0, 1].
/// Non-finite values are ignored; `None` when either sample has no finite value.
pub fn kolmogorov_smirnov(a: &[f64], b: &[f64]) -> Option<f64> {
    let (a, b) = (sorted(a), sorted(b));
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let mut d: f64 = 0.0;
    walk(&a, &b, |_, _, fa, fb| d = d.max((fa - fb).abs()));
    Some(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn wasserstein_of_known_samples() {
        // A shift by c moves every unit of mass by c.
        assert!(close(
            wasserstein1(&[0.0, 1.0, 2.0], &[3.0, 4.0, 5.0]).unwrap(),
            3.0
        ));
        // {0, 1} vs {0}: half the mass moves by 1.
        assert!(close(wasserstein1(&[0.0, 1.0], &[0.0]).unwrap(), 0.5));
        // {0, 0, 3} vs {1}: (1 + 1 + 2) / 3.
        assert!(close(
            wasserstein1(&[3.0, 0.0, 0.0], &[1.0]).unwrap(),
            4.0 / 3.0
        ));
        // Symmetric, zero on itself, order-free.
        let (a, b) = ([0.5, 2.0, -1.0, 7.0], [1.0, 1.5]);
        assert!(close(
            wasserstein1(&a, &b).unwrap(),
            wasserstein1(&b, &a).unwrap()
        ));
        assert!(close(wasserstein1(&a, &a).unwrap(), 0.0));
        assert_eq!(wasserstein1(&[], &[1.0]), None);
        assert_eq!(wasserstein1(&[f64::NAN], &[1.0]), None);
        // NaN is ignored, not propagated.
        assert!(close(wasserstein1(&[0.0, f64::NAN], &[2.0]).unwrap(), 2.0));
    }

    #[test]
    fn ks_of_known_samples() {
        // Disjoint supports: 1.
        assert!(close(
            kolmogorov_smirnov(&[0.0, 1.0], &[2.0, 3.0]).unwrap(),
            1.0
        ));
        // Identical: 0.
        assert!(close(
            kolmogorov_smirnov(&[1.0, 2.0], &[2.0, 1.0]).unwrap(),
            0.0
        ));
        // {1,2,3,4} vs {3,4,5,6}: at x = 2, F_a = 0.5, F_b = 0.
        assert!(close(
            kolmogorov_smirnov(&[1.0, 2.0, 3.0, 4.0], &[3.0, 4.0, 5.0, 6.0]).unwrap(),
            0.5
        ));
        // Ties across samples: {0, 1} vs {1, 1}: at x = 0, 0.5 vs 0; at 1 both 1.
        assert!(close(
            kolmogorov_smirnov(&[0.0, 1.0], &[1.0, 1.0]).unwrap(),
            0.5
        ));
        assert_eq!(kolmogorov_smirnov(&[1.0], &[]), None);
    }
}
