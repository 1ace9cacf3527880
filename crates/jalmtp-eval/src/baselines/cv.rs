//! Constant-velocity baseline (K = 1): the focal agent keeps its recent mean velocity.

use jalmtp_data::Scenario;

use crate::error::Result;
use crate::prediction::Prediction;
use crate::predictor::{
    Predictor, focal_track, observed_history_to_last, prediction_horizon, velocity_per_step,
};

/// Knobs of [`ConstantVelocity`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CvConfig {
    /// Velocity is the mean over this many last observed steps (5 = 0.5 s smooths the
    /// finite-difference noise of labelled positions).
    pub window: usize,
    /// Steps to forecast; `None`: see [`prediction_horizon`].
    pub horizon: Option<usize>,
}

impl Default for CvConfig {
    fn default() -> Self {
        CvConfig {
            window: 5,
            horizon: None,
        }
    }
}

/// Constant velocity from the last observed position.
#[derive(Debug, Clone, Default)]
pub struct ConstantVelocity {
    /// Configuration.
    pub config: CvConfig,
}

/// Positions `p + v * (t - t_last)` for the `horizon` steps after `num_observed - 1`, where
/// `(t_last, p)` is the last observed state and `v` is metres per step.
pub fn extrapolate(
    last: (usize, [f64; 2]),
    v: [f64; 2],
    num_observed: usize,
    horizon: usize,
) -> Vec<[f64; 2]> {
    let (t_last, p) = last;
    (0..horizon)
        .map(|i| {
            // Future step i sits at timestep num_observed + i; the last observed state may be
            // earlier than num_observed - 1 when the track has a gap.
            let dt = (num_observed + i) as f64 - t_last as f64;
            [p[0] + v[0] * dt, p[1] + v[1] * dt]
        })
        .collect()
}

impl Predictor for ConstantVelocity {
    fn name(&self) -> &str {
        "cv"
    }

    fn predict(&self, scenario: &Scenario) -> Result<Prediction> {
        let history = observed_history_to_last(scenario)?;
        let v = velocity_per_step(&history, self.config.window);
        let horizon = prediction_horizon(scenario, self.config.horizon);
        // observed_history is non-empty, so last() exists.
        let last = history[history.len() - 1];
        Ok(Prediction {
            scenario_id: scenario.id.clone(),
            track_id: focal_track(scenario)?.id.clone(),
            trajectories: vec![extrapolate(last, v, scenario.num_observed, horizon)],
            probabilities: vec![1.0],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baselines::test_util::scenario_from_positions;

    #[test]
    fn straight_line_is_continued_exactly() {
        // 1 m/step along x, then 0.5 m/step along y over the last 5 steps.
        let mut pos: Vec<[f64; 2]> = (0..15).map(|i| [i as f64, 0.0]).collect();
        for i in 1..=5 {
            pos.push([14.0, 0.5 * i as f64]);
        }
        let s = scenario_from_positions(&pos, 20, 50);
        let p = ConstantVelocity::default().predict(&s).unwrap();
        assert_eq!(p.k(), 1);
        assert_eq!(p.horizon(), 30);
        assert_eq!(p.trajectories[0][0], [14.0, 3.0]);
        assert_eq!(p.trajectories[0][29], [14.0, 2.5 + 0.5 * 30.0]);
        assert_eq!(p.track_id, "focal");
        let fixed = ConstantVelocity {
            config: CvConfig {
                window: 1,
                horizon: Some(3),
            },
        };
        assert_eq!(fixed.predict(&s).unwrap().horizon(), 3);
    }

    #[test]
    fn gaps_and_single_states() {
        // States at timesteps 0 and 10 only (gap), 1 m/step: the future step at timestep 20 is
        // 10 steps after the last observation.
        let v = velocity_per_step(&[(0, [0.0, 0.0]), (10, [10.0, 0.0])], 20);
        assert_eq!(v, [1.0, 0.0]);
        let traj = extrapolate((10, [10.0, 0.0]), v, 20, 2);
        assert_eq!(traj, vec![[20.0, 0.0], [21.0, 0.0]]);
        // One state: stand still.
        assert_eq!(velocity_per_step(&[(3, [1.0, 1.0])], 5), [0.0, 0.0]);
        assert_eq!(velocity_per_step(&[], 5), [0.0, 0.0]);
        let s = scenario_from_positions(&[[2.0, 3.0]], 20, 30);
        let p = ConstantVelocity::default().predict(&s).unwrap();
        assert!(p.trajectories[0].iter().all(|q| *q == [2.0, 3.0]));
    }
}
