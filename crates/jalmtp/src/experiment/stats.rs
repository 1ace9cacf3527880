//! Mean and spread over seeds, and the rule that decides whether a difference is resolved.

/// A metric over the seeds of one configuration.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SeedSpread {
    /// Mean over the seeds.
    pub mean: f64,
    /// Sample standard deviation over the seeds (0 for one seed, where it is unknown).
    pub spread: f64,
    /// Seeds that went into it.
    pub n: usize,
}

impl SeedSpread {
    /// Mean and sample standard deviation of `values`; `None` for no value or a non-finite
    /// one (a diverged run must not pass for a number).
    pub fn of(values: &[f64]) -> Option<SeedSpread> {
        if values.is_empty() || values.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let spread = if n > 1 {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Some(SeedSpread { mean, spread, n })
    }

    /// `1.234 ± 0.012` (`1.234 (1 seed)` when the spread is unknown).
    pub fn text(&self) -> String {
        if self.n > 1 {
            format!("{:.3} ± {:.3}", self.mean, self.spread)
        } else {
            format!("{:.3} (1 seed)", self.mean)
        }
    }
}

/// How two configurations compare on a lower-is-better metric.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Comparison {
    /// The first is lower by more than the two spreads together.
    Lower,
    /// The first is higher by more than the two spreads together.
    Higher,
    /// The difference lies within the spreads, or a side has fewer than two seeds.
    NotResolved,
}

/// Compares `a` with `b`: resolved only when both have at least two seeds and the means
/// differ by more than the sum of the two standard deviations (the mean +- spread intervals
/// do not overlap).
pub fn compare(a: &SeedSpread, b: &SeedSpread) -> Comparison {
    if a.n < 2 || b.n < 2 {
        return Comparison::NotResolved;
    }
    let d = a.mean - b.mean;
    if d.abs() <= a.spread + b.spread {
        Comparison::NotResolved
    } else if d < 0.0 {
        Comparison::Lower
    } else {
        Comparison::Higher
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_sample_spread() {
        let s = SeedSpread::of(&[1.0, 3.0]).unwrap();
        assert_eq!((s.mean, s.n), (2.0, 2));
        assert!((s.spread - 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(SeedSpread::of(&[5.0]).unwrap().spread, 0.0);
        assert!(SeedSpread::of(&[]).is_none());
        assert!(SeedSpread::of(&[1.0, f64::NAN]).is_none());
        assert_eq!(SeedSpread::of(&[1.0, 1.0]).unwrap().text(), "1.000 ± 0.000");
        assert_eq!(SeedSpread::of(&[1.0]).unwrap().text(), "1.000 (1 seed)");
    }

    fn spread(mean: f64, spread: f64, n: usize) -> SeedSpread {
        SeedSpread { mean, spread, n }
    }

    #[test]
    fn a_difference_inside_the_spread_is_not_resolved() {
        let a = spread(1.0, 0.1, 2);
        let b = spread(1.15, 0.1, 2);
        assert_eq!(compare(&a, &b), Comparison::NotResolved);
        let c = spread(1.25, 0.1, 2);
        assert_eq!(compare(&a, &c), Comparison::Lower);
        assert_eq!(compare(&c, &a), Comparison::Higher);
        let one = spread(9.0, 0.0, 1);
        assert_eq!(compare(&a, &one), Comparison::NotResolved);
    }
}
