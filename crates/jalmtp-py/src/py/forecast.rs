//! `Forecaster`: a trained JAL-MTP (`ModelPredictor`) forecasting scenarios from Python.

use std::path::PathBuf;

use jalmtp_eval::Prediction;
use jalmtp_model::training::ModelPredictor;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use super::data::reshape;
use super::features::{Items, items};
use super::{to_py, to_python};
use crate::core::Error;

/// A trained JAL-MTP model. Build it with :meth:`Forecaster.load`.
#[pyclass(name = "Forecaster", module = "jalmtp", frozen)]
pub struct PyForecaster {
    inner: ModelPredictor,
}

/// Scenarios loaded and forecast per chunk, so a large dataset is never in memory at once.
const CHUNK: usize = 256;

/// Predictions of `k` modes as the dict `predict` returns.
fn predictions_dict<'py>(
    py: Python<'py>,
    preds: Vec<Prediction>,
    k: usize,
    t: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let n = preds.len();
    let mut tr: Vec<f64> = Vec::with_capacity(n * k * t * 2);
    let mut pr: Vec<f64> = Vec::with_capacity(n * k);
    let mut ids = Vec::with_capacity(n);
    let mut tracks = Vec::with_capacity(n);
    for p in preds {
        for traj in &p.trajectories {
            tr.extend(traj.iter().flatten());
        }
        pr.extend(&p.probabilities);
        ids.push(p.scenario_id);
        tracks.push(p.track_id);
    }
    let d = PyDict::new(py);
    d.set_item("trajectories", reshape(py, tr, &[n, k, t, 2])?)?;
    d.set_item("probabilities", reshape(py, pr, &[n, k])?)?;
    d.set_item("scenario_ids", PyList::new(py, ids)?)?;
    d.set_item("track_ids", PyList::new(py, tracks)?)?;
    Ok(d)
}

/// The `k` most probable of `p`'s modes (the model returns them most probable first),
/// renormalised to sum to 1.
fn keep_top(mut p: Prediction, k: usize) -> Prediction {
    p.trajectories.truncate(k);
    p.probabilities.truncate(k);
    let sum: f64 = p.probabilities.iter().sum();
    if sum > 0.0 {
        p.probabilities.iter_mut().for_each(|q| *q /= sum);
    }
    p
}

#[pymethods]
impl PyForecaster {
    /// Loads a training run folder (its ``best/`` checkpoint, else ``last/``), a checkpoint
    /// folder, or a ``.safetensors`` file with its ``config.json`` beside it.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let inner = py
            .detach(move || ModelPredictor::load(&path))
            .map_err(|e| to_py(e.into()))?;
        Ok(PyForecaster { inner })
    }

    /// The most modes a forecast can hold (``min(6, lanes x modes)`` of the model).
    #[getter]
    fn max_k(&self) -> usize {
        let m = &self.inner.config().model;
        6.min(m.max_lanes * m.modes)
    }

    /// Predicted steps T.
    #[getter]
    fn horizon(&self) -> usize {
        self.inner.config().model.fut_len
    }

    /// The feature config the model was trained with, as a dict: pass it as
    /// ``jalmtp.features(..., config=forecaster.feature_config)`` to get its inputs.
    #[getter]
    fn feature_config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, &self.inner.config().features)
    }

    /// The whole run config (model, features, training), as a dict.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, self.inner.config())
    }

    /// Forecasts the focal agent of each scenario: features, batched forward passes, the top
    /// ``k`` modes turned back into the map frame (``ModelPredictor``, as ``jalmtp predict``).
    ///
    /// ``data``: a :class:`Scenario`, a list of them, a :class:`Dataset` or a dataset path;
    /// ``indices``: which items (all when None); ``k``: modes kept, at most :attr:`max_k`
    /// (fewer keeps the most probable, renormalised).
    ///
    /// Returns a dict: ``trajectories`` float64 ``[N, k, T, 2]`` (map frame, metres),
    /// ``probabilities`` float64 ``[N, k]`` (rows sum to 1, most probable first),
    /// ``scenario_ids`` and ``track_ids`` (lists of N strings). It is what
    /// :func:`evaluate` and :func:`plot_scene` take as predictions. A scenario whose features
    /// fail raises :class:`JalmtpError` naming it.
    #[pyo3(signature = (data, indices = None, k = 6))]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        data: &Bound<'py, PyAny>,
        indices: Option<Vec<isize>>,
        k: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let max_k = self.max_k();
        if k == 0 || k > max_k {
            return Err(to_py(Error::Invalid(format!(
                "k = {k} must be within 1..={max_k} (this model's modes)"
            ))));
        }
        let items = items(py, data, indices)?;
        let preds = py
            .detach(|| -> Result<Vec<Prediction>, Error> {
                let mut out = Vec::new();
                let mut run = |scenarios: &[jalmtp_data::Scenario]| -> Result<(), Error> {
                    for p in self.inner.predict_many(scenarios) {
                        out.push(keep_top(p?, k));
                    }
                    Ok(())
                };
                match &items {
                    Items::Dataset(ds, idx) => {
                        for chunk in idx.chunks(CHUNK) {
                            let loaded = ds
                                .load_many(chunk)
                                .into_iter()
                                .collect::<Result<Vec<_>, _>>()?;
                            run(&loaded)?;
                        }
                    }
                    Items::Scenarios(all) => {
                        for chunk in all.chunks(CHUNK) {
                            let owned: Vec<jalmtp_data::Scenario> =
                                chunk.iter().map(|s| s.as_ref().clone()).collect();
                            run(&owned)?;
                        }
                    }
                }
                Ok(out)
            })
            .map_err(to_py)?;
        predictions_dict(py, preds, k, self.horizon())
    }

    fn __repr__(&self) -> String {
        format!(
            "Forecaster({:?}, max_k={}, horizon={})",
            self.inner.weights().display().to_string(),
            self.max_k(),
            self.horizon()
        )
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyForecaster>()?;
    Ok(())
}
