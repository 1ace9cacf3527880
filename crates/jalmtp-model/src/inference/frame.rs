//! The frame conversion: a network's forecasts, in the focal agent's frame, back to the map
//! frame as a [`Prediction`].

use jalmtp_data::features::AgentFrame;
use jalmtp_eval::Prediction;

use super::ModelPredictor;

impl ModelPredictor {
    /// Scenario `b` of a batch's top-k values as a [`Prediction`] in the map frame; `ids` =
    /// (scenario, focal track).
    pub(super) fn prediction(
        &self,
        ids: (&str, &str),
        frame: &AgentFrame,
        tr: &[f32],
        pr: &[f32],
        b: usize,
    ) -> Prediction {
        let (k, t) = (self.k, self.fut_len());
        let trajectories = (0..k)
            .map(|m| {
                (0..t)
                    .map(|s| {
                        let i = ((b * k + m) * t + s) * 2;
                        frame.to_global([f64::from(tr[i]), f64::from(tr[i + 1])])
                    })
                    .collect()
            })
            .collect();
        let probs: Vec<f64> = pr[b * k..(b + 1) * k]
            .iter()
            .map(|&p| f64::from(p))
            .collect();
        // top_k renormalises in f32; renormalise in f64 so the sum is 1 to 1e-12.
        let sum: f64 = probs.iter().sum();
        let probabilities = probs.iter().map(|p| p / sum.max(1e-12)).collect();
        Prediction {
            scenario_id: ids.0.to_string(),
            track_id: ids.1.to_string(),
            trajectories,
            probabilities,
        }
    }
}
