//! `features` and `proposals`: the model's input tensors and the focal agent's lane proposals.

use std::path::PathBuf;
use std::sync::Arc;

use jalmtp_data::features::{FeatureConfig, ScenarioFeatures, propose_for_focal};
use jalmtp_data::map::LaneGraph;
use jalmtp_data::{Dataset, Scenario};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use super::data::{PyDataset, PyScenario, reshape};
use super::{config_json, to_py};
use crate::core::{self, Error};

/// What a data argument names: dataset items, or scenarios already in memory.
pub(crate) enum Items {
    /// Items of a dataset, by position.
    Dataset(Arc<Dataset>, Vec<usize>),
    /// Loaded scenarios.
    Scenarios(Vec<Arc<Scenario>>),
}

/// `data` (a Dataset, a folder or file path, a Scenario, or a sequence of Scenarios) and
/// `indices` (dataset positions, negative from the end; all when None) as [`Items`].
pub(crate) fn items(
    py: Python<'_>,
    data: &Bound<'_, PyAny>,
    indices: Option<Vec<isize>>,
) -> PyResult<Items> {
    let from_dataset = |ds: &PyDataset, indices: Option<Vec<isize>>| -> PyResult<Items> {
        let idx = match indices {
            Some(v) => v
                .into_iter()
                .map(|i| ds.position(i))
                .collect::<PyResult<Vec<_>>>()?,
            None => (0..ds.inner.len()).collect(),
        };
        Ok(Items::Dataset(Arc::clone(&ds.inner), idx))
    };
    if let Ok(ds) = data.extract::<PyRef<'_, PyDataset>>() {
        return from_dataset(&ds, indices);
    }
    let pick = |all: Vec<Arc<Scenario>>, indices: Option<Vec<isize>>| -> PyResult<Items> {
        match indices {
            None => Ok(Items::Scenarios(all)),
            Some(v) => {
                let n = all.len() as isize;
                v.into_iter()
                    .map(|i| {
                        let j = if i < 0 { i + n } else { i };
                        if j < 0 || j >= n {
                            Err(pyo3::exceptions::PyIndexError::new_err(format!(
                                "index {i} out of range for {n} scenarios"
                            )))
                        } else {
                            Ok(Arc::clone(&all[j as usize]))
                        }
                    })
                    .collect::<PyResult<Vec<_>>>()
                    .map(Items::Scenarios)
            }
        }
    };
    if let Ok(s) = data.extract::<PyRef<'_, PyScenario>>() {
        return pick(vec![Arc::clone(&s.inner)], indices);
    }
    if let Ok(path) = data.extract::<PathBuf>() {
        let ds = py
            .detach(move || PyDataset::open(path, None))
            .map_err(to_py)?;
        return from_dataset(&ds, indices);
    }
    if let Ok(list) = data.extract::<Vec<PyRef<'_, PyScenario>>>() {
        return pick(list.iter().map(|s| Arc::clone(&s.inner)).collect(), indices);
    }
    Err(pyo3::exceptions::PyTypeError::new_err(format!(
        "expected a Dataset, a path, a Scenario or a list of Scenarios, got {}",
        data.get_type().name()?
    )))
}

/// Featurises `items` with the GIL released.
pub(crate) fn featurize(
    py: Python<'_>,
    items: Items,
    cfg: &FeatureConfig,
) -> Vec<Result<ScenarioFeatures, String>> {
    py.detach(|| match &items {
        Items::Dataset(ds, idx) => core::featurize_dataset(ds, idx, cfg),
        Items::Scenarios(all) => {
            let refs: Vec<&Scenario> = all.iter().map(|s| s.as_ref()).collect();
            core::featurize_scenarios(&refs, cfg)
        }
    })
}

/// A stacked `FeatureBatch` as the dict `features` returns; the arrays take over the batch's
/// buffers (no copy).
fn batch_dict<'py>(
    py: Python<'py>,
    s: core::Stacked,
    cfg: &FeatureConfig,
) -> PyResult<Bound<'py, PyDict>> {
    let core::Stacked {
        batch: b,
        lanes_virtual,
        skipped,
    } = s;
    let (n, tp, tf, m) = (b.batch_size, cfg.obs_len, cfg.fut_len, cfg.max_agents);
    let (l, h) = (cfg.proposals.max_proposals, cfg.proposals.nodes);
    let d = PyDict::new(py);
    d.set_item("history", reshape(py, b.history, &[n, tp, 2])?)?;
    d.set_item("history_mask", reshape(py, b.history_mask, &[n, tp])?)?;
    d.set_item("future", reshape(py, b.future, &[n, tf, 2])?)?;
    d.set_item("future_mask", reshape(py, b.future_mask, &[n, tf])?)?;
    d.set_item("agents", reshape(py, b.agents, &[n, m, tp, 2])?)?;
    d.set_item("agents_mask", reshape(py, b.agents_mask, &[n, m, tp])?)?;
    d.set_item("rollouts", reshape(py, b.rollouts, &[n, m, tf, 2])?)?;
    d.set_item("lanes", reshape(py, b.lanes, &[n, l, h, 2])?)?;
    d.set_item("lanes_mask", reshape(py, b.lanes_mask, &[n, l])?)?;
    d.set_item(
        "relation_mask",
        reshape(py, b.relation_mask, &[n, l, h, m])?,
    )?;
    d.set_item(
        "relation_offset",
        reshape(py, b.relation_offset, &[n, l, h, m, 2])?,
    )?;
    d.set_item("lanes_virtual", reshape(py, lanes_virtual, &[n])?)?;
    let origin: Vec<f64> = b.frames.iter().flat_map(|f| f.origin).collect();
    d.set_item("origin", reshape(py, origin, &[n, 2])?)?;
    let heading: Vec<f64> = b.frames.iter().map(|f| f.heading).collect();
    d.set_item("heading", reshape(py, heading, &[n])?)?;
    d.set_item("scenario_ids", PyList::new(py, b.scenario_ids)?)?;
    d.set_item("track_ids", PyList::new(py, b.track_ids)?)?;
    d.set_item("skipped", PyList::new(py, skipped)?)?;
    Ok(d)
}

/// The batched input tensors of the Rust JAL-MTP model, as numpy arrays, for the focal agent
/// of each scenario: the same functions and layout as the model's training loader (load,
/// lane graph, ``features::extract``, ``features::stack``), run in parallel with the GIL
/// released.
///
/// ``data``: a :class:`Dataset`, a dataset path, a :class:`Scenario` or a list of them;
/// ``indices``: which items (all when None); ``config``: a dict (or JSON string) of
/// ``FeatureConfig`` fields replacing the defaults (``obs_len`` T_p = 20, ``fut_len``
/// T_f = 30, ``max_agents`` M = 16, ``proposals.max_proposals`` N = 6, ``proposals.nodes``
/// H = 50, ...). With ``skip_errors``, scenarios whose features fail are left out and listed
/// in ``skipped`` as ``(position, message)``; without, the first failure raises
/// :class:`JalmtpError`.
///
/// Returns a dict; arrays are float32 unless noted, in the agent frame (origin at the focal
/// agent's last observed position, x along its heading), metres; masks are 1.0 / 0.0:
///
/// - ``history`` ``[B, T_p, 2]``, ``history_mask`` ``[B, T_p]``
/// - ``future`` ``[B, T_f, 2]``, ``future_mask`` ``[B, T_f]`` (zeros without ground truth)
/// - ``agents`` ``[B, M, T_p, 2]``, ``agents_mask`` ``[B, M, T_p]``
/// - ``rollouts`` ``[B, M, T_f, 2]`` (constant-acceleration rollouts of the agents)
/// - ``lanes`` ``[B, N, H, 2]``, ``lanes_mask`` ``[B, N]``, ``lanes_virtual`` bool ``[B]``
/// - ``relation_mask`` ``[B, N, H, M]``, ``relation_offset`` ``[B, N, H, M, 2]``
/// - ``origin`` float64 ``[B, 2]`` (map frame) and ``heading`` float64 ``[B]`` (radians):
///   map = origin + R(heading) @ local
/// - ``scenario_ids``, ``track_ids``: lists of B strings; ``skipped``: list of pairs
#[pyfunction]
#[pyo3(signature = (data, indices = None, config = None, skip_errors = false))]
fn features<'py>(
    py: Python<'py>,
    data: &Bound<'py, PyAny>,
    indices: Option<Vec<isize>>,
    config: Option<&Bound<'py, PyAny>>,
    skip_errors: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = core::feature_config(config_json(config)?.as_deref()).map_err(to_py)?;
    let items = items(py, data, indices)?;
    let feats = featurize(py, items, &cfg);
    let s = py
        .detach(|| core::stack_features(feats, &cfg, skip_errors))
        .map_err(to_py)?;
    batch_dict(py, s, &cfg)
}

/// The focal agent's lane proposals, exactly as :func:`features` computes them (same window,
/// same heading), in the map frame, best first.
///
/// Returns a dict: ``nodes`` (list of float64 ``[H, 2]``, the resampled nodes the model
/// sees), ``polylines`` (list of float64 ``[P, 2]``, the concatenated centerlines),
/// ``lane_ids`` (list of lists of lane ids), ``scores`` (list of floats, higher first) and
/// ``virtual`` (True when no lane is near and the single proposal follows the heading).
#[pyfunction]
#[pyo3(signature = (scenario, config = None))]
fn proposals<'py>(
    py: Python<'py>,
    scenario: PyRef<'py, PyScenario>,
    config: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = core::feature_config(config_json(config)?.as_deref()).map_err(to_py)?;
    let s = Arc::clone(&scenario.inner);
    let p = py
        .detach(move || {
            let graph = LaneGraph::new(Arc::clone(&s.map));
            propose_for_focal(&s, &graph, &cfg).map_err(Error::from)
        })
        .map_err(to_py)?;
    let d = PyDict::new(py);
    let nodes = PyList::empty(py);
    let polylines = PyList::empty(py);
    for l in &p.lanes {
        let v: Vec<f64> = l.nodes.iter().flatten().copied().collect();
        nodes.append(reshape(py, v, &[l.nodes.len(), 2])?)?;
        let v: Vec<f64> = l.polyline.iter().flatten().copied().collect();
        polylines.append(reshape(py, v, &[l.polyline.len(), 2])?)?;
    }
    d.set_item("nodes", nodes)?;
    d.set_item("polylines", polylines)?;
    let ids: Vec<Vec<u64>> = p.lanes.iter().map(|l| l.lane_ids.clone()).collect();
    d.set_item("lane_ids", ids)?;
    let scores: Vec<f64> = p.lanes.iter().map(|l| l.score).collect();
    d.set_item("scores", scores)?;
    d.set_item("virtual", p.is_virtual)?;
    Ok(d)
}

/// The default ``FeatureConfig`` as a dict (the fields ``config`` arguments may replace).
#[pyfunction]
fn default_feature_config<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
    super::to_python(py, &FeatureConfig::default())
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(features, m)?)?;
    m.add_function(wrap_pyfunction!(proposals, m)?)?;
    m.add_function(wrap_pyfunction!(default_feature_config, m)?)?;
    Ok(())
}
