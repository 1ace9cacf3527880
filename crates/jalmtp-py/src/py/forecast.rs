//! `Forecaster`: a trained JAL-MTP or LaneGCN (`ModelPredictor`), or a baseline by name
//! (`jalmtp::pipeline::BaselinePredictor`), forecasting scenarios from Python.

use std::path::PathBuf;

use jalmtp::pipeline::{self, BaselineOptions, BaselinePredictor};
use jalmtp_eval::Prediction;
use jalmtp_eval::baselines::Baseline;
use jalmtp_model::DeviceSpec;
use jalmtp_model::inference::ModelPredictor;
use jalmtp_model::training::TrainError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use super::data::{PyDataset, reshape};
use super::features::{Items, items};
use super::{to_py, to_python};
use crate::core::Error;

/// A trained JAL-MTP or LaneGCN model, or a baseline. Build it with :meth:`Forecaster.load`,
/// :meth:`Forecaster.pretrained` or :meth:`Forecaster.baseline`.
#[pyclass(name = "Forecaster", module = "jalmtp", frozen)]
pub struct PyForecaster {
    inner: Engine,
}

/// What forecasts.
enum Engine {
    /// A trained network.
    Model(Box<ModelPredictor>),
    /// cv, lane-cv or nn, built by the pipeline as `jalmtp predict --model NAME` builds them.
    Baseline(BaselinePredictor),
}

/// Scenarios loaded and forecast per chunk, so a large dataset is never in memory at once.
const CHUNK: usize = 256;

/// Predictions of `k` trajectories of `t` steps each as the dict `predict` returns; a scenario
/// with fewer trajectories or other steps is an error naming it (the arrays cannot hold it).
fn predictions_dict<'py>(
    py: Python<'py>,
    preds: Vec<Prediction>,
    k: usize,
    t: usize,
) -> PyResult<Bound<'py, PyDict>> {
    if let Some(p) = preds
        .iter()
        .find(|p| p.k() != k || p.trajectories.iter().any(|x| x.len() != t))
    {
        return Err(to_py(Error::Invalid(format!(
            "scenario {}: {} trajectories of {} steps, where the others have {k} of {t}: \
             predict scenarios of one protocol at a time",
            p.scenario_id,
            p.k(),
            p.horizon()
        ))));
    }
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

/// A forecaster from `load` on the device `device` names (parsed first, so a bad name fails
/// before any loading), loaded with the GIL released, then `selection` and `temperature` over
/// the model's own.
fn build(
    py: Python<'_>,
    device: &str,
    selection: Option<String>,
    temperature: Option<f32>,
    load: impl FnOnce(DeviceSpec) -> Result<ModelPredictor, Error> + Send,
) -> PyResult<PyForecaster> {
    let spec = device
        .parse::<DeviceSpec>()
        .map_err(|e| to_py(TrainError::from(e).into()))?;
    let inner = py
        .detach(move || configure(load(spec)?, selection.as_deref(), temperature))
        .map_err(to_py)?;
    Ok(PyForecaster {
        inner: Engine::Model(Box::new(inner)),
    })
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
        build(py, device, selection, temperature, move |spec| {
            let device = spec.device().map_err(TrainError::from)?;
            Ok(ModelPredictor::load_on(&path, &device)?)
        })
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
        let name = name.to_string();
        build(py, device, selection, temperature, move |spec| {
            Ok(jalmtp_model::pretrained::find(&name)?.load_on(spec)?)
        })
    }

    /// A baseline by name, as ``jalmtp predict --model NAME`` builds it: ``"cv"`` (constant
    /// velocity, one trajectory), ``"lane-cv"`` (constant speed along each lane proposal) or
    /// ``"nn"`` (nearest neighbour: the futures of the ``train`` scenarios, a :class:`Dataset`
    /// or a dataset path, whose observed tracks are closest to the query's; read once here).
    /// ``k``: trajectories per scenario (default 1 for cv, 6 for the others);
    /// ``exclude_same_track``: nn never uses a training scenario of the query's focal track id
    /// (``--nn-exclude-same-track``, for sets cut from one log into overlapping windows);
    /// ``protocol`` (``"av1"``, ``"av2"``): forecast its future and, for nn, compare its
    /// observed steps, like ``--protocol``; without one, forecasts are as long as each
    /// scenario's own future.
    #[staticmethod]
    #[pyo3(signature = (name, train = None, k = None, exclude_same_track = false, protocol = None))]
    fn baseline(
        py: Python<'_>,
        name: &str,
        train: Option<&Bound<'_, PyAny>>,
        k: Option<usize>,
        exclude_same_track: bool,
        protocol: Option<&str>,
    ) -> PyResult<Self> {
        let protocol = protocol
            .map(str::parse::<jalmtp_data::Protocol>)
            .transpose()
            .map_err(|e| to_py(Error::Invalid(format!("protocol: {e}"))))?;
        let baseline: Baseline = name
            .parse()
            .map_err(|e: jalmtp_eval::EvalError| to_py(e.into()))?;
        let train = train.map(|t| PyDataset::of(py, t)).transpose()?;
        let b = py
            .detach(move || -> Result<BaselinePredictor, Error> {
                let opts = BaselineOptions {
                    exclude_same_track,
                    ..BaselineOptions::at(protocol)
                };
                let b = BaselinePredictor::build(baseline, &opts, train.as_deref(), &|| {})?;
                Ok(match k {
                    Some(k) => b.with_k(k)?,
                    None => b,
                })
            })
            .map_err(to_py)?;
        Ok(PyForecaster {
            inner: Engine::Baseline(b),
        })
    }

    /// The most forecasts a scenario can get: JAL-MTP's lanes x modes (N x K candidates),
    /// LaneGCN's modes, 1 for cv, 1000 for lane-cv and nn.
    #[getter]
    fn max_k(&self) -> usize {
        match &self.inner {
            Engine::Model(m) => m.max_k(),
            Engine::Baseline(b) => b.max_k(),
        }
    }

    /// Forecasts per scenario when :meth:`predict` is given no ``k``.
    #[getter]
    fn k(&self) -> usize {
        match &self.inner {
            Engine::Model(m) => m.k(),
            Engine::Baseline(b) => b.k(),
        }
    }

    /// Predicted steps T; None for a baseline built without a ``protocol`` (each scenario's
    /// own future).
    #[getter]
    fn horizon(&self) -> Option<usize> {
        match &self.inner {
            Engine::Model(m) => Some(m.fut_len()),
            Engine::Baseline(b) => b.horizon(),
        }
    }

    /// ``"jalmtp"``, ``"lanegcn"``, or the baseline's name (``"cv"``, ``"lane-cv"``, ``"nn"``).
    #[getter]
    fn network(&self) -> &'static str {
        match &self.inner {
            Engine::Model(m) => m.network().name(),
            Engine::Baseline(b) => b.baseline().name(),
        }
    }

    /// The feature config the model was trained with, as a dict (None for a baseline). For
    /// JAL-MTP pass it as ``jalmtp.features(..., config=forecaster.feature_config)`` to get
    /// its inputs; for LaneGCN it is the actor and lane-node config (``jalmtp.features`` does
    /// not build those).
    #[getter]
    fn feature_config<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let Engine::Model(m) = &self.inner else {
            return Ok(None);
        };
        match (m.feature_config(), m.lanegcn_config()) {
            (Some(f), _) => to_python(py, f),
            (None, Some(c)) => to_python(py, &c.feature_config()),
            (None, None) => to_python(py, &m.config_json()["features"]),
        }
        .map(Some)
    }

    /// The model's whole run config (model, features, training), as a dict (None for a
    /// baseline).
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        match &self.inner {
            Engine::Model(m) => to_python(py, &m.config_json()).map(Some),
            Engine::Baseline(_) => Ok(None),
        }
    }

    /// Forecasts the focal agent of each scenario. A model: features, batched forward passes,
    /// the top ``k`` modes turned back into the map frame (``ModelPredictor``, as ``jalmtp
    /// predict``); a baseline: one scenario per task (``jalmtp::pipeline::predict_all``).
    ///
    /// ``data``: a :class:`Scenario`, a list of them, a :class:`Dataset` or a dataset path;
    /// ``indices``: which items (all when None); ``k``: forecasts kept per scenario, at most
    /// :attr:`max_k` (default :attr:`k`: 6 for a model with that many candidates), chosen by
    /// the model's selection rule (``ModelPredictor::with_k``, as ``jalmtp predict --k``).
    ///
    /// Returns a dict: ``trajectories`` float64 ``[N, k, T, 2]`` (map frame, metres),
    /// ``probabilities`` float64 ``[N, k]`` (rows sum to 1, most probable first),
    /// ``scenario_ids`` and ``track_ids`` (lists of N strings). It is what
    /// :func:`evaluate` and :func:`plot_scene` take as predictions. A scenario whose features
    /// fail, or that a baseline gives fewer than ``k`` trajectories or another ``T``, raises
    /// :class:`JalmtpError` naming it.
    #[pyo3(signature = (data, indices = None, k = None))]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        data: &Bound<'py, PyAny>,
        indices: Option<Vec<isize>>,
        k: Option<usize>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let k = k.unwrap_or_else(|| self.k());
        let items = items(py, data, indices)?;
        let preds = py
            .detach(|| -> Result<Vec<Prediction>, Error> {
                // Another k: the same network and config (burn shares the weights' storage),
                // or the same baseline (nn keeps its index).
                let other;
                let engine = if k == self.k() {
                    &self.inner
                } else {
                    other = match &self.inner {
                        Engine::Model(m) => Engine::Model(Box::new((**m).clone().with_k(k)?)),
                        Engine::Baseline(b) => Engine::Baseline(b.clone().with_k(k)?),
                    };
                    &other
                };
                let mut out = Vec::new();
                let mut run = |scenarios: &[jalmtp_data::Scenario]| -> Result<(), Error> {
                    match engine {
                        Engine::Model(m) => {
                            for p in m.predict_many(scenarios) {
                                out.push(p?);
                            }
                        }
                        Engine::Baseline(b) => {
                            out.extend(pipeline::predict_all(b, scenarios, &|| {})?);
                        }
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
        let t = self
            .horizon()
            .or_else(|| preds.first().map(Prediction::horizon))
            .unwrap_or(0);
        predictions_dict(py, preds, k, t)
    }

    fn __repr__(&self) -> String {
        match &self.inner {
            Engine::Model(m) => format!(
                "Forecaster({:?}, network={}, max_k={}, horizon={})",
                m.weights().display().to_string(),
                self.network(),
                self.max_k(),
                m.fut_len()
            ),
            Engine::Baseline(b) => {
                format!("Forecaster.baseline({:?}, k={})", self.network(), b.k())
            }
        }
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyForecaster>()?;
    Ok(())
}
