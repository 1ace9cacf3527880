//! `plot_scene`: one scenario with its lanes, agents, ground truth, predictions and proposals.

use std::path::PathBuf;
use std::sync::Arc;

use jalmtp_data::features::{FeatureConfig, propose_for_focal};
use jalmtp_data::map::LaneGraph;
use jalmtp_eval::Prediction;
use jalmtp_plot::{ImageFormat, SceneConfig, ScenePlot, save};
use pyo3::prelude::*;

use super::data::PyScenario;
use super::eval::{f64_array, predictions_from_dict};
use super::to_py;
use crate::core::Error;

/// The focal agent's predictions for `scenario` out of `predictions`: the dict `Forecaster.predict`
/// returns (the row of this scenario) or a pair `(trajectories [K, T, 2], probabilities [K])`.
fn prediction_for(
    scenario: &jalmtp_data::Scenario,
    predictions: &Bound<'_, PyAny>,
) -> PyResult<Prediction> {
    if predictions.hasattr("keys")? {
        let all = predictions_from_dict(predictions)?;
        let p = all
            .into_iter()
            .find(|p| p.scenario_id == scenario.id)
            .ok_or_else(|| {
                to_py(Error::Invalid(format!(
                    "no prediction for scenario {} in the predictions given",
                    scenario.id
                )))
            })?;
        if p.track_id != scenario.focal().id {
            return Err(to_py(Error::Invalid(format!(
                "scenario {}: predictions are for track {}, but the focal track is {}",
                scenario.id,
                p.track_id,
                scenario.focal().id
            ))));
        }
        return Ok(p);
    }
    let (tr, pr): (Bound<'_, PyAny>, Bound<'_, PyAny>) = predictions.extract()?;
    let (ts, t) = f64_array(&tr, "trajectories")?;
    let (ps, p) = f64_array(&pr, "probabilities")?;
    if ts.len() != 3 || ts[2] != 2 || ps != [ts[0]] {
        return Err(to_py(Error::Invalid(format!(
            "predictions: trajectories {ts:?} and probabilities {ps:?}; expected [K, T, 2] and [K]"
        ))));
    }
    Ok(Prediction {
        scenario_id: scenario.id.clone(),
        track_id: scenario.focal().id.clone(),
        trajectories: t
            .chunks_exact(ts[1] * 2)
            .map(|c| c.chunks_exact(2).map(|q| [q[0], q[1]]).collect())
            .collect(),
        probabilities: p,
    })
}

/// Draws ``scenario`` (lanes, agents, the focal agent's history and ground truth, its lane
/// proposals and optional predictions) and writes it to ``path``, a ``.png`` or ``.svg``
/// (the format follows the extension), as ``jalmtp plot scenes`` does.
///
/// ``predictions``: the dict :meth:`Forecaster.predict` returns (this scenario's row is
/// drawn) or a pair ``(trajectories [K, T, 2], probabilities [K])`` in the map frame;
/// ``proposals``: draw the lane proposals the model sees (none are drawn when the focal's
/// features cannot be computed); ``width``/``height`` in pixels.
#[pyfunction]
#[pyo3(signature = (scenario, path, predictions = None, proposals = true, width = 900, height = 900))]
fn plot_scene(
    py: Python<'_>,
    scenario: PyRef<'_, PyScenario>,
    path: PathBuf,
    predictions: Option<&Bound<'_, PyAny>>,
    proposals: bool,
    width: u32,
    height: u32,
) -> PyResult<()> {
    let s = Arc::clone(&scenario.inner);
    let set = match predictions {
        Some(p) if !p.is_none() => Some(prediction_for(&s, p)?),
        _ => None,
    };
    py.detach(move || -> Result<(), Error> {
        let format = ImageFormat::from_path(&path).ok_or_else(|| {
            Error::Invalid(format!("{}: use a .png or .svg file name", path.display()))
        })?;
        let lanes = if proposals {
            let graph = LaneGraph::new(Arc::clone(&s.map));
            propose_for_focal(&s, &graph, &FeatureConfig::default())
                .map(|p| p.lanes.into_iter().map(|l| l.nodes).collect())
                .unwrap_or_default()
        } else {
            Vec::new()
        };
        let mut plot = ScenePlot::new(&s)
            .config(SceneConfig {
                width,
                height,
                ..SceneConfig::default()
            })
            .proposals(lanes);
        if let Some(set) = &set {
            plot = plot.predictions(set)?;
        }
        save(&plot, &path, format)?;
        Ok(())
    })
    .map_err(to_py)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(plot_scene, m)?)?;
    Ok(())
}
