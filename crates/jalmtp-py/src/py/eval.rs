//! `evaluate` (a dataset against predictions, as `jalmtp eval`) and `metrics` (plain arrays).

use std::path::{Path, PathBuf};

use jalmtp_eval::Prediction;
use jalmtp_eval::io::read_predictions;
use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;

use super::data::PyDataset;
use super::{to_py, to_python};
use crate::core::{self, Error};

/// `obj` as a C-contiguous float64 array (no copy when it already is one): shape and values.
pub(crate) fn f64_array(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<usize>, Vec<f64>)> {
    let np = obj.py().import("numpy")?;
    let a = np
        .call_method1("ascontiguousarray", (obj, "float64"))
        .map_err(|e| {
            pyo3::exceptions::PyTypeError::new_err(format!("{what}: not a float array: {e}"))
        })?;
    let a = a.cast_into::<PyArrayDyn<f64>>().map_err(|e| {
        pyo3::exceptions::PyTypeError::new_err(format!("{what}: not a float array: {e}"))
    })?;
    let ro = a.readonly();
    let shape = ro.shape().to_vec();
    let v = ro
        .as_slice()
        .map_err(|e| to_py(Error::Invalid(format!("{what}: {e}"))))?
        .to_vec();
    Ok((shape, v))
}

/// Predictions given as the dict :meth:`Forecaster.predict` returns.
pub(crate) fn predictions_from_dict(d: &Bound<'_, PyAny>) -> PyResult<Vec<Prediction>> {
    let ids: Vec<String> = d.get_item("scenario_ids")?.extract()?;
    let tracks: Vec<String> = d.get_item("track_ids")?.extract()?;
    let (ts, tr) = f64_array(&d.get_item("trajectories")?, "trajectories")?;
    let (ps, pr) = f64_array(&d.get_item("probabilities")?, "probabilities")?;
    let n = ids.len();
    if tracks.len() != n || ts.len() != 4 || ts[0] != n || ts[3] != 2 || ps != [n, ts[1]] {
        return Err(to_py(Error::Invalid(format!(
            "predictions: {n} scenario ids, {} track ids, trajectories {ts:?}, probabilities \
             {ps:?}; expected [N, K, T, 2] and [N, K]",
            tracks.len()
        ))));
    }
    let (k, t) = (ts[1], ts[2]);
    Ok(ids
        .into_iter()
        .zip(tracks)
        .enumerate()
        .map(|(i, (scenario_id, track_id))| Prediction {
            scenario_id,
            track_id,
            trajectories: (0..k)
                .map(|m| {
                    tr[(i * k + m) * t * 2..(i * k + m + 1) * t * 2]
                        .chunks_exact(2)
                        .map(|c| [c[0], c[1]])
                        .collect()
                })
                .collect(),
            probabilities: pr[i * k..(i + 1) * k].to_vec(),
        })
        .collect())
}

/// Scores predictions against a dataset's ground truth with the Argoverse metrics, exactly as
/// ``jalmtp eval --json`` does (same checks, same rows, same numbers).
///
/// ``data``: a :class:`Dataset` or a dataset path (with ground truth); ``predictions``: a
/// ``.jsonl`` / ``.parquet`` (AV2 submission) path, or the dict :meth:`Forecaster.predict`
/// returns. ``k``: largest K scored (rows for K = 1 and K); ``miss_threshold`` in metres;
/// ``horizon``: steps scored (default: the whole future); ``horizon_step``: per-horizon rows
/// every this many steps (0: none).
///
/// Returns ``{"num_scenarios": int, "rows": [{"k", "horizon_steps", "horizon_s",
/// "miss_threshold", "count", "minADE", "minFDE", "MR", "p-minADE", "p-minFDE", "p-MR",
/// "brier-minADE", "brier-minFDE"}, ...]}`` (metres; MR a fraction). Unknown, duplicated or missing scenarios and
/// invalid predictions raise :class:`JalmtpError`.
#[pyfunction]
#[pyo3(signature = (data, predictions, k = 6, miss_threshold = 2.0, horizon = None, horizon_step = 10))]
fn evaluate<'py>(
    py: Python<'py>,
    data: &Bound<'py, PyAny>,
    predictions: &Bound<'py, PyAny>,
    k: usize,
    miss_threshold: f64,
    horizon: Option<usize>,
    horizon_step: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let cfg = core::eval_config(k, miss_threshold, horizon, horizon_step).map_err(to_py)?;
    let ds = PyDataset::of(py, data)?;
    let report = if let Ok(path) = predictions.extract::<PathBuf>() {
        py.detach(|| -> Result<_, Error> {
            let preds = read_predictions(&path)?;
            core::evaluate(&ds, preds, &cfg, &path)
        })
    } else {
        let preds = predictions_from_dict(predictions)?;
        py.detach(|| {
            core::evaluate(
                &ds,
                preds.into_iter().map(Ok),
                &cfg,
                Path::new("predictions"),
            )
        })
    }
    .map_err(to_py)?;
    to_python(py, &report)
}

/// The Argoverse metrics of plain arrays: ``forecasts`` ``[N, K, T, 2]``, ``probabilities``
/// ``[N, K]`` (each row summing to 1), ``ground_truth`` ``[N, T, 2]``, any float dtype, same
/// frame and units (metres). Scored as :func:`evaluate` scores a file of the same predictions:
/// rows for K = 1 (the most probable guess) and K, over ``horizon`` steps (default T), and per
/// horizon every ``horizon_step`` steps (0: none). Returns the same dict as :func:`evaluate`.
#[pyfunction]
#[pyo3(signature = (forecasts, probabilities, ground_truth, miss_threshold = 2.0, horizon = None, horizon_step = 10))]
fn metrics<'py>(
    py: Python<'py>,
    forecasts: &Bound<'py, PyAny>,
    probabilities: &Bound<'py, PyAny>,
    ground_truth: &Bound<'py, PyAny>,
    miss_threshold: f64,
    horizon: Option<usize>,
    horizon_step: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let (fs, f) = f64_array(forecasts, "forecasts")?;
    let (_, p) = f64_array(probabilities, "probabilities")?;
    let (gs, g) = f64_array(ground_truth, "ground_truth")?;
    if fs.len() != 4 || fs[3] != 2 || gs.len() != 3 {
        return Err(to_py(Error::Invalid(format!(
            "forecasts must be [N, K, T, 2] (got {fs:?}) and ground_truth [N, T, 2] (got {gs:?})"
        ))));
    }
    let dims = (fs[0], fs[1], fs[2]);
    let report = py
        .detach(|| core::array_metrics(&f, &p, &g, dims, miss_threshold, horizon, horizon_step))
        .map_err(to_py)?;
    to_python(py, &report)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(metrics, m)?)?;
    Ok(())
}
