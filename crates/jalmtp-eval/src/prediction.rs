//! One scenario's forecast for one track: K trajectories in the map frame with their
//! probabilities, and the checks the official submission checker applies to it.

use crate::error::{EvalError, Result};

/// One trajectory: `[T, 2]` map-frame positions, one per 10 Hz step.
pub type Trajectory = Vec<[f64; 2]>;

/// Probabilities must sum to 1 within this tolerance (`np.isclose(1, sum)` of av2-api's
/// `ChallengeSubmission`: `atol + rtol * 1 = 1e-8 + 1e-5`).
pub const PROBABILITY_SUM_TOLERANCE: f64 = 1e-8 + 1e-5;

/// A forecast: `trajectories` is `[K, T, 2]` (map frame, metres, 10 Hz steps after the last
/// observed one), `probabilities` is `[K]`. The JSON-lines form is exactly this struct:
/// `{"scenario_id", "track_id", "trajectories": [[[x, y], ...], ...], "probabilities": [...]}`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Prediction {
    /// Scenario id.
    pub scenario_id: String,
    /// Track the forecast is for (the focal track in single-agent evaluation).
    pub track_id: String,
    /// `[K, T, 2]` future positions.
    pub trajectories: Vec<Vec<[f64; 2]>>,
    /// `[K]` probabilities, non-negative, summing to 1.
    pub probabilities: Vec<f64>,
}

/// What a valid prediction must look like.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PredictionRules {
    /// At most this many trajectories (the `--k` of the evaluation).
    pub max_k: usize,
    /// Exactly this many trajectories, when set (the AV2 challenge requires 6).
    pub exact_k: Option<usize>,
    /// Exactly this many steps per trajectory, when set (the dataset's future length).
    pub horizon: Option<usize>,
}

impl Default for PredictionRules {
    fn default() -> Self {
        PredictionRules {
            max_k: 6,
            exact_k: None,
            horizon: None,
        }
    }
}

impl Prediction {
    /// Number of trajectories K.
    pub fn k(&self) -> usize {
        self.trajectories.len()
    }

    /// Whether every coordinate and probability is finite (what every writer requires).
    pub fn is_finite(&self) -> bool {
        self.probabilities.iter().all(|v| v.is_finite())
            && self
                .trajectories
                .iter()
                .flatten()
                .flatten()
                .all(|v| v.is_finite())
    }

    /// Steps of the first trajectory (0 when there is none).
    pub fn horizon(&self) -> usize {
        self.trajectories.first().map_or(0, Vec::len)
    }

    /// Checks the prediction against `rules` and the format's invariants: at least one
    /// trajectory, as many probabilities as trajectories, equal lengths, finite coordinates,
    /// probabilities in [0, 1] summing to 1 within [`PROBABILITY_SUM_TOLERANCE`].
    pub fn validate(&self, rules: &PredictionRules) -> Result<()> {
        let id = &self.scenario_id;
        let err = |m: String| {
            Err(EvalError::invalid(
                id,
                format!("track {}: {m}", self.track_id),
            ))
        };
        let k = self.k();
        if k == 0 {
            return err("no trajectories".into());
        }
        if let Some(e) = rules.exact_k
            && k != e
        {
            return err(format!("{k} trajectories, expected exactly {e}"));
        }
        if k > rules.max_k {
            return err(format!(
                "{k} trajectories, at most k = {} allowed",
                rules.max_k
            ));
        }
        if self.probabilities.len() != k {
            return err(format!(
                "{k} trajectories but {} probabilities",
                self.probabilities.len()
            ));
        }
        let t = self.horizon();
        if let Some(h) = rules.horizon
            && t != h
        {
            return err(format!("trajectories have {t} steps, expected {h}"));
        }
        if t == 0 {
            return err("trajectories are empty".into());
        }
        for (i, traj) in self.trajectories.iter().enumerate() {
            if traj.len() != t {
                return err(format!(
                    "trajectory {i} has {} steps, trajectory 0 has {t}",
                    traj.len()
                ));
            }
            if let Some(s) = traj
                .iter()
                .position(|p| !(p[0].is_finite() && p[1].is_finite()))
            {
                return err(format!(
                    "trajectory {i} has a non-finite coordinate at step {s}"
                ));
            }
            // Finite but absurd (1e300) values overflow the squared distances of the metrics.
            if let Some(s) = traj
                .iter()
                .position(|p| !p.iter().all(|&v| jalmtp_data::limits::plausible_coord(v)))
            {
                return err(format!(
                    "trajectory {i} has a coordinate beyond the plausible bound of {:e} m at \
                     step {s}",
                    jalmtp_data::limits::MAX_COORD
                ));
            }
        }
        for (i, &p) in self.probabilities.iter().enumerate() {
            if !p.is_finite() || !(0.0..=1.0).contains(&p) {
                return err(format!("probability {i} is {p}, must be within [0, 1]"));
            }
        }
        let sum: f64 = self.probabilities.iter().sum();
        if (sum - 1.0).abs() > PROBABILITY_SUM_TOLERANCE {
            return err(format!("probabilities sum to {sum}, must sum to 1"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good() -> Prediction {
        Prediction {
            scenario_id: "s".into(),
            track_id: "t".into(),
            trajectories: vec![vec![[0.0, 0.0]; 3], vec![[1.0, 0.0]; 3]],
            probabilities: vec![0.6, 0.4],
        }
    }

    fn rules() -> PredictionRules {
        PredictionRules {
            max_k: 6,
            exact_k: None,
            horizon: Some(3),
        }
    }

    fn msg(p: &Prediction, r: &PredictionRules) -> String {
        p.validate(r).unwrap_err().to_string()
    }

    #[test]
    fn valid_prediction_passes() {
        good().validate(&rules()).unwrap();
        assert_eq!((good().k(), good().horizon()), (2, 3));
    }

    #[test]
    fn each_bad_case_names_its_problem() {
        let r = rules();
        let mut p = good();
        p.trajectories.clear();
        p.probabilities.clear();
        assert!(msg(&p, &r).contains("no trajectories"));

        let mut p = good();
        p.probabilities = vec![1.0];
        assert!(msg(&p, &r).contains("2 trajectories but 1 probabilities"));

        let p = good();
        let exact = PredictionRules {
            exact_k: Some(6),
            ..r
        };
        assert!(msg(&p, &exact).contains("expected exactly 6"));
        let small = PredictionRules { max_k: 1, ..r };
        assert!(msg(&p, &small).contains("at most k = 1"));

        let mut p = good();
        p.trajectories[1].pop();
        assert!(msg(&p, &PredictionRules { horizon: None, ..r }).contains("trajectory 1 has 2"));
        let mut p = good();
        for t in &mut p.trajectories {
            t.pop();
        }
        assert!(msg(&p, &r).contains("expected 3"));

        let mut p = good();
        p.trajectories[0][2][1] = f64::NAN;
        assert!(msg(&p, &r).contains("non-finite coordinate at step 2"));

        let mut p = good();
        p.probabilities = vec![1.2, -0.2];
        assert!(msg(&p, &r).contains("must be within [0, 1]"));
        let mut p = good();
        p.probabilities = vec![0.5, 0.4];
        assert!(msg(&p, &r).contains("sum to 0.9"));
        let mut p = good();
        p.probabilities = vec![f64::NAN, 0.4];
        assert!(p.validate(&r).is_err());
        // Within np.isclose's tolerance passes.
        let mut p = good();
        p.probabilities = vec![0.6 + 5e-6, 0.4];
        p.validate(&r).unwrap();
    }

    #[test]
    fn implausible_finite_coordinates_are_invalid() {
        let mut p = good();
        p.trajectories[0][1] = [1.7e308, 0.0];
        let e = p
            .validate(&PredictionRules::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("plausible bound") && e.contains("step 1"), "{e}");
    }
}
