//! Learning-rate schedules as pure functions of the training progress, so a resumed run gets
//! exactly the rate it would have had (no scheduler state to save).

/// How the learning rate changes over training. Progress is measured in epochs (fractional:
/// `step / steps_per_epoch`), so the schedule does not depend on the batch size.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LrSchedule {
    /// The base rate throughout.
    Constant,
    /// Step decay: `lr = base * gamma^floor(epoch / every_epochs)` (LaneGCN-style drops).
    Step {
        /// Epochs between drops.
        every_epochs: f64,
        /// Factor per drop.
        gamma: f64,
    },
    /// Cosine annealing from the base rate to `base * min_factor` over `epochs` epochs, then
    /// constant at the floor.
    Cosine {
        /// Length of the schedule in epochs (`None`: the run's `epochs`).
        epochs: Option<f64>,
        /// Final rate as a fraction of the base rate.
        min_factor: f64,
    },
}

impl Default for LrSchedule {
    /// Step decay halving every 10 epochs.
    fn default() -> Self {
        LrSchedule::Step {
            every_epochs: 10.0,
            gamma: 0.5,
        }
    }
}

impl LrSchedule {
    /// Checks the parameters (`run_epochs`: the run's epoch budget when known).
    pub fn validate(&self, run_epochs: Option<usize>) -> Result<(), String> {
        match self {
            LrSchedule::Constant => Ok(()),
            LrSchedule::Step {
                every_epochs,
                gamma,
            } => {
                if !(every_epochs.is_finite() && *every_epochs > 0.0) {
                    return Err(format!(
                        "schedule.every_epochs must be > 0, got {every_epochs}"
                    ));
                }
                if !(gamma.is_finite() && *gamma > 0.0) {
                    return Err(format!("schedule.gamma must be > 0, got {gamma}"));
                }
                Ok(())
            }
            LrSchedule::Cosine { epochs, min_factor } => {
                if !(min_factor.is_finite() && (0.0..=1.0).contains(min_factor)) {
                    return Err(format!(
                        "schedule.min_factor must be in [0, 1], got {min_factor}"
                    ));
                }
                match (epochs, run_epochs) {
                    (Some(e), _) if !(e.is_finite() && *e > 0.0) => {
                        Err(format!("schedule.epochs must be > 0, got {e}"))
                    }
                    (None, None) => Err(
                        "a cosine schedule needs a length: set schedule.epochs or train with --epochs"
                            .into(),
                    ),
                    _ => Ok(()),
                }
            }
        }
    }

    /// The rate at fractional epoch `progress` (0 at the start), for base rate `base`.
    /// `run_epochs` fills a cosine schedule's unset length.
    pub fn lr(&self, base: f64, progress: f64, run_epochs: Option<usize>) -> f64 {
        match self {
            LrSchedule::Constant => base,
            LrSchedule::Step {
                every_epochs,
                gamma,
            } => base * gamma.powf((progress / every_epochs).floor()),
            LrSchedule::Cosine { epochs, min_factor } => {
                // validate() guarantees a length; 1 epoch is a harmless fallback.
                let len = epochs.or(run_epochs.map(|e| e as f64)).unwrap_or(1.0);
                let t = (progress / len).clamp(0.0, 1.0);
                let floor = base * min_factor;
                floor + (base - floor) * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_decay_drops_at_boundaries() {
        let s = LrSchedule::Step {
            every_epochs: 2.0,
            gamma: 0.5,
        };
        assert_eq!(s.lr(1e-3, 0.0, None), 1e-3);
        assert_eq!(s.lr(1e-3, 1.99, None), 1e-3);
        assert_eq!(s.lr(1e-3, 2.0, None), 5e-4);
        assert_eq!(s.lr(1e-3, 4.5, None), 2.5e-4);
    }

    #[test]
    fn cosine_hits_ends_and_midpoint() {
        let s = LrSchedule::Cosine {
            epochs: None,
            min_factor: 0.1,
        };
        assert!((s.lr(1.0, 0.0, Some(10)) - 1.0).abs() < 1e-12);
        // Midpoint: floor + (1 - floor) / 2 = 0.55.
        assert!((s.lr(1.0, 5.0, Some(10)) - 0.55).abs() < 1e-12);
        assert!((s.lr(1.0, 10.0, Some(10)) - 0.1).abs() < 1e-12);
        assert!((s.lr(1.0, 20.0, Some(10)) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn validation_rejects_bad_parameters() {
        let cos = LrSchedule::Cosine {
            epochs: None,
            min_factor: 0.0,
        };
        assert!(cos.validate(None).unwrap_err().contains("--epochs"));
        assert!(cos.validate(Some(3)).is_ok());
        let bad = LrSchedule::Step {
            every_epochs: 0.0,
            gamma: 0.5,
        };
        assert!(bad.validate(None).is_err());
        let bad = LrSchedule::Cosine {
            epochs: Some(5.0),
            min_factor: 1.5,
        };
        assert!(bad.validate(None).is_err());
    }

    #[test]
    fn serde_round_trip() {
        let s = LrSchedule::default();
        let j = serde_json::to_string(&s).unwrap();
        assert!(j.contains("\"kind\":\"step\""));
        let back: LrSchedule = serde_json::from_str(&j).unwrap();
        assert_eq!(back, s);
    }
}
