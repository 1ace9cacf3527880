//! Streaming accumulation of per-scenario metrics: update once per scenario, read the means at
//! the end, so evaluation never holds every prediction in memory. Accumulators of disjoint
//! scenario sets merge, which lets rayon score in parallel.

use crate::error::{EvalError, Result};
use crate::metrics::calibration::{CalibrationAccumulator, CalibrationReport, top_one_outcome};
use crate::metrics::{MetricSpec, ScenarioMetrics, scenario_metrics};

/// Running sums of every metric of one [`MetricSpec`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Sums {
    n: usize,
    min_ade: f64,
    min_fde: f64,
    miss: f64,
    p_min_ade: f64,
    p_min_fde: f64,
    p_miss: f64,
    brier_min_ade: f64,
    brier_min_fde: f64,
}

impl Sums {
    fn add(&mut self, m: &ScenarioMetrics) {
        self.n += 1;
        self.min_ade += m.min_ade;
        self.min_fde += m.min_fde;
        self.miss += m.miss;
        self.p_min_ade += m.p_min_ade;
        self.p_min_fde += m.p_min_fde;
        self.p_miss += m.p_miss;
        self.brier_min_ade += m.brier_min_ade;
        self.brier_min_fde += m.brier_min_fde;
    }

    fn merge(&mut self, o: &Sums) {
        self.n += o.n;
        self.min_ade += o.min_ade;
        self.min_fde += o.min_fde;
        self.miss += o.miss;
        self.p_min_ade += o.p_min_ade;
        self.p_min_fde += o.p_min_fde;
        self.p_miss += o.p_miss;
        self.brier_min_ade += o.brier_min_ade;
        self.brier_min_fde += o.brier_min_fde;
    }
}

/// The means of one metric variant over all scenarios seen.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MetricsRow {
    /// Guesses kept.
    pub k: usize,
    /// Steps scored.
    pub horizon_steps: usize,
    /// Steps scored, in seconds at 10 Hz.
    pub horizon_s: f64,
    /// Miss threshold, metres.
    pub miss_threshold: f64,
    /// Number of scenarios averaged.
    pub count: usize,
    /// Mean minADE, metres.
    #[serde(rename = "minADE")]
    pub min_ade: f64,
    /// Mean minFDE, metres.
    #[serde(rename = "minFDE")]
    pub min_fde: f64,
    /// Miss rate.
    #[serde(rename = "MR")]
    pub mr: f64,
    /// Mean p-minADE.
    #[serde(rename = "p-minADE")]
    pub p_min_ade: f64,
    /// Mean p-minFDE.
    #[serde(rename = "p-minFDE")]
    pub p_min_fde: f64,
    /// Mean p-MR.
    #[serde(rename = "p-MR")]
    pub p_mr: f64,
    /// Mean brier-minADE.
    #[serde(rename = "brier-minADE")]
    pub brier_min_ade: f64,
    /// Mean brier-minFDE.
    #[serde(rename = "brier-minFDE")]
    pub brier_min_fde: f64,
}

/// Every row of an evaluation: the full-horizon rows first (one per K), then the per-horizon
/// rows.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MetricsReport {
    /// Scenarios scored.
    pub num_scenarios: usize,
    /// One row per metric variant.
    pub rows: Vec<MetricsRow>,
    /// Top-1 calibration and collapse at the variant with the largest K and, among those, the
    /// longest horizon (the main K = 6 row); `None` only in reports written before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<CalibrationReport>,
}

impl MetricsReport {
    /// The row of (`k`, `horizon_steps`), if it was computed.
    pub fn row(&self, k: usize, horizon_steps: usize) -> Option<&MetricsRow> {
        self.rows
            .iter()
            .find(|r| r.k == k && r.horizon_steps == horizon_steps)
    }
}

/// Streaming accumulator over a fixed list of metric variants.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsAccumulator {
    specs: Vec<MetricSpec>,
    sums: Vec<Sums>,
    calibration: CalibrationAccumulator,
}

impl MetricsAccumulator {
    /// An accumulator for `specs` (at least one; each with `k >= 1`, `horizon >= 1` and a
    /// finite, non-negative miss threshold).
    pub fn new(specs: Vec<MetricSpec>) -> Result<Self> {
        if specs.is_empty() {
            return Err(EvalError::Config("no metric variants requested".into()));
        }
        for s in &specs {
            if s.k == 0 || s.horizon == 0 {
                return Err(EvalError::Config(format!(
                    "k = {} and horizon = {} must both be at least 1",
                    s.k, s.horizon
                )));
            }
            if !(s.miss_threshold.is_finite() && s.miss_threshold >= 0.0) {
                return Err(EvalError::Config(format!(
                    "miss threshold {} must be finite and non-negative",
                    s.miss_threshold
                )));
            }
        }
        let sums = vec![Sums::default(); specs.len()];
        // Non-empty, checked above.
        let main = specs
            .iter()
            .copied()
            .max_by_key(|s| (s.k, s.horizon))
            .ok_or_else(|| EvalError::Config("no metric variants requested".into()))?;
        Ok(MetricsAccumulator {
            specs,
            sums,
            calibration: CalibrationAccumulator::new(main)?,
        })
    }

    /// The standard variant list: for each `k` in `ks`, the full `horizon` first, then every
    /// `step` steps below it (e.g. 10, 20 for a 30-step horizon with `step = 10`; none when
    /// `step` is 0 or not below the horizon).
    pub fn standard_specs(
        ks: &[usize],
        horizon: usize,
        step: usize,
        miss_threshold: f64,
    ) -> Vec<MetricSpec> {
        let mut specs: Vec<MetricSpec> = ks
            .iter()
            .map(|&k| MetricSpec {
                k,
                horizon,
                miss_threshold,
            })
            .collect();
        if step > 0 {
            for &k in ks {
                for h in (step..horizon).step_by(step) {
                    specs.push(MetricSpec {
                        k,
                        horizon: h,
                        miss_threshold,
                    });
                }
            }
        }
        specs
    }

    /// The variants scored.
    pub fn specs(&self) -> &[MetricSpec] {
        &self.specs
    }

    /// The variant the top-1 calibration and collapse are scored at (largest K, then longest
    /// horizon).
    pub fn calibration_spec(&self) -> &MetricSpec {
        self.calibration.spec()
    }

    /// Scores one scenario under every variant and adds it (see [`scenario_metrics`] and
    /// [`top_one_outcome`]).
    pub fn update(
        &mut self,
        trajectories: &[Vec<[f64; 2]>],
        probabilities: &[f64],
        gt: &[[f64; 2]],
    ) -> Result<()> {
        // Compute all first so a failing variant leaves the sums untouched.
        let ms = self
            .specs
            .iter()
            .map(|s| scenario_metrics(trajectories, probabilities, gt, s))
            .collect::<Result<Vec<_>>>()?;
        let top1 = top_one_outcome(trajectories, probabilities, gt, self.calibration.spec())?;
        for (sum, m) in self.sums.iter_mut().zip(&ms) {
            sum.add(m);
        }
        self.calibration.add(&top1);
        Ok(())
    }

    /// Adds the sums of another accumulator over the same variants.
    pub fn merge(&mut self, other: &MetricsAccumulator) -> Result<()> {
        if self.specs != other.specs {
            return Err(EvalError::Config(
                "cannot merge accumulators over different metric variants".into(),
            ));
        }
        self.calibration.merge(&other.calibration)?;
        for (a, b) in self.sums.iter_mut().zip(&other.sums) {
            a.merge(b);
        }
        Ok(())
    }

    /// Number of scenarios added.
    pub fn count(&self) -> usize {
        self.sums.first().map_or(0, |s| s.n)
    }

    /// The means. Errors when no scenario was added (a mean of nothing is not a number).
    pub fn finish(&self) -> Result<MetricsReport> {
        let n = self.count();
        if n == 0 {
            return Err(EvalError::Config("no scenario was scored".into()));
        }
        let d = n as f64;
        let rows = self
            .specs
            .iter()
            .zip(&self.sums)
            .map(|(s, m)| MetricsRow {
                k: s.k,
                horizon_steps: s.horizon,
                horizon_s: jalmtp_data::time::seconds(s.horizon),
                miss_threshold: s.miss_threshold,
                count: m.n,
                min_ade: m.min_ade / d,
                min_fde: m.min_fde / d,
                mr: m.miss / d,
                p_min_ade: m.p_min_ade / d,
                p_min_fde: m.p_min_fde / d,
                p_mr: m.p_miss / d,
                brier_min_ade: m.brier_min_ade / d,
                brier_min_fde: m.brier_min_fde / d,
            })
            .collect();
        Ok(MetricsReport {
            num_scenarios: n,
            rows,
            calibration: Some(self.calibration.finish()?),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn means_over_scenarios_and_merge() {
        let specs = MetricsAccumulator::standard_specs(&[1, 6], 3, 1, 2.0);
        // Full horizon for k = 1 and 6, then horizons 1, 2 for each.
        assert_eq!(specs.len(), 6);
        assert_eq!(specs[2].horizon, 1);
        let gt: Vec<[f64; 2]> = vec![[0.0, 0.0]; 3];
        let near: Vec<[f64; 2]> = vec![[1.0, 0.0]; 3];
        let far: Vec<[f64; 2]> = vec![[3.0, 0.0]; 3];
        let mut a = MetricsAccumulator::new(specs.clone()).unwrap();
        a.update(std::slice::from_ref(&near), &[1.0], &gt).unwrap();
        let mut b = MetricsAccumulator::new(specs).unwrap();
        b.update(std::slice::from_ref(&far), &[1.0], &gt).unwrap();
        a.merge(&b).unwrap();
        let r = a.finish().unwrap();
        assert_eq!(r.num_scenarios, 2);
        let row = r.row(6, 3).unwrap();
        assert_eq!(row.min_fde, 2.0);
        assert_eq!(row.mr, 0.5);
        assert_eq!(row.p_mr, 0.5, "p = 1 on the hit: 1 - p = 0");
        assert_eq!(row.brier_min_ade, 2.0);
        // Calibration at K = 6, 3 steps: one trajectory each, p1 = 1 and always the best.
        let c = r.calibration.as_ref().unwrap();
        assert_eq!((c.k, c.horizon_steps, c.count), (6, 3, 2));
        assert_eq!((c.ece, c.top1_brier, c.collapse_share), (0.0, 0.0, 1.0));
        assert_eq!(c.bins[9].count, 2);
    }

    #[test]
    fn calibration_streams_with_the_rows() {
        let specs = MetricsAccumulator::standard_specs(&[1, 2], 2, 1, 2.0);
        let mut a = MetricsAccumulator::new(specs).unwrap();
        assert_eq!(
            (a.calibration_spec().k, a.calibration_spec().horizon),
            (2, 2)
        );
        let gt = vec![[0.0, 0.0], [10.0, 0.0]];
        let right = vec![[0.0, 0.0], [10.0, 0.0]];
        let wrong = vec![[0.0, 0.0], [10.0, 8.0]];
        // p1 = 0.8 on the right one, then p1 = 0.8 on the wrong one: bin 8, observed 0.5.
        a.update(&[right.clone(), wrong.clone()], &[0.8, 0.2], &gt)
            .unwrap();
        a.update(&[right, wrong], &[0.2, 0.8], &gt).unwrap();
        let c = a.finish().unwrap().calibration.unwrap();
        assert!((c.ece - 0.3).abs() < 1e-12, "{}", c.ece);
        assert!((c.top1_brier - (0.04 + 0.64) / 2.0).abs() < 1e-12);
        assert_eq!(c.bins[8].observed, Some(0.5));
        assert_eq!(c.collapse_share, 0.0, "endpoints 8 m apart");
    }

    #[test]
    fn empty_and_bad_configs_are_errors() {
        assert!(MetricsAccumulator::new(vec![]).is_err());
        let bad = MetricSpec {
            k: 1,
            horizon: 3,
            miss_threshold: f64::NAN,
        };
        assert!(MetricsAccumulator::new(vec![bad]).is_err());
        let acc = MetricsAccumulator::new(MetricsAccumulator::standard_specs(&[1], 3, 0, 2.0));
        let acc = acc.unwrap();
        assert_eq!(acc.specs().len(), 1);
        assert!(acc.finish().is_err());
        // A failing update leaves the sums untouched.
        let mut acc = acc;
        let short: Vec<[f64; 2]> = vec![[0.0, 0.0]; 2];
        assert!(
            acc.update(std::slice::from_ref(&short), &[1.0], &short)
                .is_err()
        );
        assert_eq!(acc.count(), 0);
    }
}
