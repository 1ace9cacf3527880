//! Ground truth of single-agent evaluation: the focal track's future positions.

use jalmtp_data::Scenario;

use crate::error::{EvalError, Result};

/// The focal track's future, `[T_f, 2]` map-frame positions at timesteps
/// `num_observed..num_timesteps`.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundTruth {
    /// Scenario id.
    pub scenario_id: String,
    /// Focal track id.
    pub track_id: String,
    /// Future positions, one per step.
    pub future: Vec<[f64; 2]>,
}

/// Extracts the focal future of `scenario`. Errors when the scenario has no future steps (a
/// test split) or when the focal track misses any of them: AV2 focal tracks are complete by
/// construction, so a gap means the data is not fit for scoring, and scoring fewer steps
/// would silently change the metric.
pub fn ground_truth(scenario: &Scenario) -> Result<GroundTruth> {
    let focal = scenario
        .tracks
        .get(scenario.focal_index)
        .ok_or_else(|| EvalError::scenario(&scenario.id, "focal track index out of range"))?;
    let (t0, t1) = (scenario.num_observed, scenario.num_timesteps);
    if t1 <= t0 {
        return Err(EvalError::scenario(
            &scenario.id,
            "no future timesteps to score (is this a test split?)",
        ));
    }
    let future = (t0..t1)
        .map(|t| {
            focal.state_at(t).map(|s| s.position).ok_or_else(|| {
                EvalError::scenario(
                    &scenario.id,
                    format!(
                        "focal track {} has no state at future timestep {t}",
                        focal.id
                    ),
                )
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(GroundTruth {
        scenario_id: scenario.id.clone(),
        track_id: focal.id.clone(),
        future,
    })
}
