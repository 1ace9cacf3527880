//! The interface every forecaster implements (baselines here, the learned JAL-MTP model in
//! `jalmtp-model`), so `jalmtp predict` drives them all the same way.

use jalmtp_data::scenario::SourceFormat;
use jalmtp_data::{Protocol, Scenario, Track};

use crate::error::{EvalError, Result};
use crate::prediction::Prediction;

/// Future steps of Argoverse 1 (3 s at 10 Hz; [`Protocol::Av1`]).
pub const AV1_FUTURE_STEPS: usize = Protocol::Av1.fut_len();
/// Future steps of Argoverse 2 (6 s at 10 Hz; [`Protocol::Av2`]).
pub const AV2_FUTURE_STEPS: usize = Protocol::Av2.fut_len();

/// A forecaster for the focal agent of a scenario.
pub trait Predictor: Send + Sync {
    /// Short name for logs and errors (`cv`, `lane-cv`, `nn`, a checkpoint path, ...).
    fn name(&self) -> &str;

    /// Forecasts the focal track of `scenario`: K trajectories in the map frame, each
    /// [`Predictor`]-chosen horizon long (see [`prediction_horizon`]), with probabilities
    /// summing to 1.
    fn predict(&self, scenario: &Scenario) -> Result<Prediction>;
}

/// How many steps to forecast: `fixed` when given; otherwise the scenario's future length
/// when it has one (validation splits); otherwise the dataset's standard (test splits ship no
/// future: 30 steps for AV1, 60 for AV2 and in-memory scenarios).
pub fn prediction_horizon(scenario: &Scenario, fixed: Option<usize>) -> usize {
    if let Some(h) = fixed {
        return h;
    }
    match scenario.num_timesteps.saturating_sub(scenario.num_observed) {
        0 => match scenario.source {
            SourceFormat::Av1 => AV1_FUTURE_STEPS,
            SourceFormat::Av2 | SourceFormat::Memory => AV2_FUTURE_STEPS,
        },
        n => n,
    }
}

/// The focal track, or an error naming the scenario.
pub fn focal_track(scenario: &Scenario) -> Result<&Track> {
    scenario
        .tracks
        .get(scenario.focal_index)
        .ok_or_else(|| EvalError::scenario(&scenario.id, "focal track index out of range"))
}

/// The focal track's observed states as `(timestep, position)`, oldest first. Errors when it
/// has none.
pub fn observed_history(scenario: &Scenario) -> Result<Vec<(usize, [f64; 2])>> {
    let focal = focal_track(scenario)?;
    let h: Vec<(usize, [f64; 2])> = focal
        .states
        .iter()
        .filter(|s| s.timestep < scenario.num_observed)
        .map(|s| (s.timestep, s.position))
        .collect();
    if h.is_empty() {
        return Err(EvalError::scenario(
            &scenario.id,
            format!("focal track {} has no observed state", focal.id),
        ));
    }
    Ok(h)
}

/// [`observed_history`], requiring a state at the last observed step (`num_observed - 1`):
/// the learned model refuses a scenario without it (its agent frame is anchored there), so the
/// baselines do too instead of extrapolating from an older position.
pub fn observed_history_to_last(scenario: &Scenario) -> Result<Vec<(usize, [f64; 2])>> {
    let h = observed_history(scenario)?;
    let last = scenario.num_observed.saturating_sub(1);
    match h.last() {
        Some(&(t, _)) if t == last => Ok(h),
        Some(&(t, _)) => Err(EvalError::scenario(
            &scenario.id,
            format!(
                "focal track {} is absent at the last observed timestep {last} (last seen at \
                 {t})",
                focal_track(scenario)?.id
            ),
        )),
        None => Ok(h),
    }
}

/// Mean velocity over the last `window` steps of `history` (`(timestep, position)`, oldest
/// first), metres per step: `(p_last - p_first) / (t_last - t_first)` over the states with
/// `t >= t_last - window`. Zero with a single state or `window = 0` (documented fallback: a
/// lone observation is treated as standing still).
pub fn velocity_per_step(history: &[(usize, [f64; 2])], window: usize) -> [f64; 2] {
    let Some(&(t1, p1)) = history.last() else {
        return [0.0, 0.0];
    };
    let start = t1.saturating_sub(window);
    let Some(&(t0, p0)) = history.iter().find(|(t, _)| *t >= start) else {
        return [0.0, 0.0];
    };
    if t1 <= t0 {
        return [0.0, 0.0];
    }
    let dt = (t1 - t0) as f64;
    [(p1[0] - p0[0]) / dt, (p1[1] - p0[1]) / dt]
}
