//! `Forecaster`: a trained JAL-MTP or LaneGCN (`ModelPredictor`) forecasting scenarios from
//! Python.

use std::path::PathBuf;

use jalmtp_eval::Prediction;
use jalmtp_model::DeviceSpec;
use jalmtp_model::inference::ModelPredictor;
use jalmtp_model::training::TrainError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use super::data::reshape;
use super::features::{Items, items};
use super::{to_py, to_python};
use crate::core::Error;

/// A trained JAL-MTP or LaneGCN model. Build it with :meth:`Forecaster.load`.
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

/// `selection` and `temperature` over a loaded model's own.
fn configure(
    mut m: ModelPredictor,
    selection: Option<&str>,
    temperature: Option<f32>,
) -> Result<ModelPredictor, Error> {
    if let Some(text) = selection {
        let rule: jalmtp_model::Selection = text
            .parse()
            .map_err(|e| Error::Invalid(format!("selection: {e}")))?;
        m = m.with_selection(rule)?;
    }
    if let Some(t) = temperature {
        m = m.with_temperature(t)?;
    }
    Ok(m)
}

#[pymethods]
impl PyForecaster {
    /// Loads a training run folder (its ``best/`` checkpoint, else ``last/``), a checkpoint
    /// folder, or a ``.safetensors`` file with its ``config.json`` beside it, as
    /// ``jalmtp predict --model`` does. ``selection`` (one of
    #[doc = concat!(" ", jalmtp_model::selection_spellings!(), ")")]
    /// and ``temperature`` replace the checkpoint's rule for choosing the final forecasts and
    /// its score temperature, like ``--selection`` and ``--temperature``. ``device`` (``cpu``, the
    /// default; ``wgpu``, ``wgpu:N``, ``cuda:N`` in a build with that backend) is where the
    /// network runs, like ``--device``; a checkpoint loads on any device.
    #[staticmethod]
    #[pyo3(signature = (path, selection = None, temperature = None, device = "cpu"))]
    fn load(
        py: Python<'_>,
        path: PathBuf,
        selection: Option<String>,
        temperature: Option<f32>,
        device: &str,
    ) -> PyResult<Self> {
        let spec = device
            .parse::<DeviceSpec>()
            .map_err(|e| to_py(TrainError::from(e).into()))?;
        let inner = py
            .detach(move || -> Result<ModelPredictor, Error> {
                let device = spec.device().map_err(TrainError::from)?;
                let m = ModelPredictor::load_on(&path, &device)?;
                configure(m, selection.as_deref(), temperature)
            })
            .map_err(to_py)?;
        Ok(PyForecaster { inner })
    }

    /// The pretrained weights compiled into the module, as ``jalmtp predict --model
    /// pretrained`` uses them (``"pretrained"`` or ``"pretrained:av1"``: Argoverse 1's
    /// protocol, fine-tuned on real Argoverse 2 data, CC BY-NC-SA 4.0; ``jalmtp models`` and
    /// docs/MODEL_CARD.md say what they are). No file is read; the weights are checked
    /// against their SHA-256. ``selection``, ``temperature`` and ``device`` as in ``load``.
    #[staticmethod]
    #[pyo3(signature = (name = "pretrained", selection = None, temperature = None, device = "cpu"))]
    fn pretrained(
        py: Python<'_>,
        name: &str,
        selection: Option<String>,
        temperature: Option<f32>,
        device: &str,
    ) -> PyResult<Self> {
        let spec = device
            .parse::<DeviceSpec>()
            .map_err(|e| to_py(TrainError::from(e).into()))?;
        let name = name.to_string();
        let inner = py
            .detach(move || -> Result<ModelPredictor, Error> {
                let m = jalmtp_model::pretrained::find(&name)?.load_on(spec)?;
                configure(m, selection.as_deref(), temperature)
            })
            .map_err(to_py)?;
        Ok(PyForecaster { inner })
    }

    /// The most forecasts a scenario can get: JAL-MTP's lanes x modes (N x K candidates),
    /// LaneGCN's modes.
    #[getter]
    fn max_k(&self) -> usize {
        self.inner.max_k()
    }

    /// Predicted steps T.
    #[getter]
    fn horizon(&self) -> usize {
        self.inner.fut_len()
    }

    /// ``"jalmtp"`` or ``"lanegcn"``.
    #[getter]
    fn network(&self) -> &'static str {
        self.inner.network().name()
    }

    /// The feature config the model was trained with, as a dict. For JAL-MTP pass it as
    /// ``jalmtp.features(..., config=forecaster.feature_config)`` to get its inputs; for
    /// LaneGCN it is the actor and lane-node config (``jalmtp.features`` does not build those).
    #[getter]
    fn feature_config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match (self.inner.feature_config(), self.inner.lanegcn_config()) {
            (Some(f), _) => to_python(py, f),
            (None, Some(c)) => to_python(py, &c.feature_config()),
            (None, None) => to_python(py, &self.inner.config_json()["features"]),
        }
    }

    /// The whole run config (model, features, training), as a dict.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, &self.inner.config_json())
    }

    /// Forecasts the focal agent of each scenario: features, batched forward passes, the top
    /// ``k`` modes turned back into the map frame (``ModelPredictor``, as ``jalmtp predict``).
    ///
    /// ``data``: a :class:`Scenario`, a list of them, a :class:`Dataset` or a dataset path;
    /// ``indices``: which items (all when None); ``k``: forecasts kept per scenario, at most
    /// :attr:`max_k`, chosen by the model's selection rule (``ModelPredictor::with_k``, as
    /// ``jalmtp predict --k``).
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
        let items = items(py, data, indices)?;
        let preds = py
            .detach(|| -> Result<Vec<Prediction>, Error> {
                // Another k: the same network and config (burn shares the weights' storage).
                let other;
                let predictor = if k == self.inner.k() {
                    &self.inner
                } else {
                    other = self.inner.clone().with_k(k)?;
                    &other
                };
                let mut out = Vec::new();
                let mut run = |scenarios: &[jalmtp_data::Scenario]| -> Result<(), Error> {
                    for p in predictor.predict_many(scenarios) {
                        out.push(p?);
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
            "Forecaster({:?}, network={}, max_k={}, horizon={})",
            self.inner.weights().display().to_string(),
            self.network(),
            self.max_k(),
            self.horizon()
        )
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyForecaster>()?;
    Ok(())
}
