//! `Scenario`, `Dataset` and `load_scenario`: the data layer's types as Python objects, tracks
//! as numpy arrays.

use std::path::PathBuf;
use std::sync::Arc;

use jalmtp_data::{Dataset, Scenario};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::exceptions::PyIndexError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use super::to_py;
use crate::core::Error;

/// One motion-forecasting scenario: every track, which one is focal, how many steps are
/// observed, and its map. Positions are in the map frame, metres, at 10 Hz timesteps.
///
/// Per-track arrays have shape ``[A, T]`` (A tracks, T = ``num_timesteps``), NaN or False
/// where a track is not seen at a step. Each access builds a new array.
#[pyclass(name = "Scenario", module = "jalmtp", frozen)]
pub struct PyScenario {
    pub(crate) inner: Arc<Scenario>,
}

impl PyScenario {
    /// `[A, T, C]` of one per-state value (NaN where absent).
    fn per_state<const C: usize>(
        &self,
        value: impl Fn(&jalmtp_data::ObjectState) -> Option<[f64; C]>,
    ) -> Array3<f64> {
        let s = &self.inner;
        let mut a = Array3::from_elem((s.tracks.len(), s.num_timesteps, C), f64::NAN);
        for (i, t) in s.tracks.iter().enumerate() {
            for st in t.states.iter().filter(|st| st.timestep < s.num_timesteps) {
                if let Some(v) = value(st) {
                    for (c, x) in v.iter().enumerate() {
                        a[[i, st.timestep, c]] = *x;
                    }
                }
            }
        }
        a
    }

    fn per_state_flag(&self, value: impl Fn(&jalmtp_data::ObjectState) -> bool) -> Array2<bool> {
        let s = &self.inner;
        let mut a = Array2::from_elem((s.tracks.len(), s.num_timesteps), false);
        for (i, t) in s.tracks.iter().enumerate() {
            for st in t.states.iter().filter(|st| st.timestep < s.num_timesteps) {
                a[[i, st.timestep]] = value(st);
            }
        }
        a
    }
}

#[pymethods]
impl PyScenario {
    /// Scenario id.
    #[getter]
    fn id(&self) -> &str {
        &self.inner.id
    }

    /// City name.
    #[getter]
    fn city(&self) -> &str {
        &self.inner.city
    }

    /// Number of observed timesteps (the history).
    #[getter]
    fn num_observed(&self) -> usize {
        self.inner.num_observed
    }

    /// Number of timesteps, observed and future.
    #[getter]
    fn num_timesteps(&self) -> usize {
        self.inner.num_timesteps
    }

    /// Index of the focal (target) track in the per-track arrays.
    #[getter]
    fn focal_index(&self) -> usize {
        self.inner.focal_index
    }

    /// Id of the focal track.
    #[getter]
    fn focal_id(&self) -> &str {
        &self.inner.focal().id
    }

    /// Track ids, ``[A]``.
    #[getter]
    fn track_ids(&self) -> Vec<String> {
        self.inner.tracks.iter().map(|t| t.id.clone()).collect()
    }

    /// Object types in the Argoverse 2 spelling (``vehicle``, ``pedestrian``, ...), ``[A]``.
    #[getter]
    fn object_types(&self) -> Vec<&'static str> {
        self.inner
            .tracks
            .iter()
            .map(|t| t.object_type.as_av2_str())
            .collect()
    }

    /// Track categories as AV2 numbers them (0 fragment, 1 unscored, 2 scored, 3 focal),
    /// int64 ``[A]``.
    #[getter]
    fn categories<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let v: Vec<i64> = self
            .inner
            .tracks
            .iter()
            .map(|t| t.category.code())
            .collect();
        Array1::from(v).into_pyarray(py)
    }

    /// Positions, float64 ``[A, T, 2]``, map frame, metres; NaN where a track is not seen.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f64>> {
        self.per_state(|s| Some(s.position)).into_pyarray(py)
    }

    /// Velocities, float64 ``[A, T, 2]``, m/s; NaN where absent (AV1 has none).
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f64>> {
        self.per_state(|s| s.velocity).into_pyarray(py)
    }

    /// Headings, float64 ``[A, T]``, radians counter-clockwise from +x; NaN where absent.
    #[getter]
    fn headings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let a = self.per_state(|s| s.heading.map(|h| [h]));
        let (n, t, _) = a.dim();
        let a = a
            .into_shape_with_order((n, t))
            .map_err(|e| to_py(Error::Invalid(e.to_string())))?;
        Ok(a.into_pyarray(py))
    }

    /// Whether each track is seen at each step, bool ``[A, T]``.
    #[getter]
    fn valid<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<bool>> {
        self.per_state_flag(|_| true).into_pyarray(py)
    }

    /// The file's ``observed`` flag of each state, bool ``[A, T]`` (False where not seen).
    #[getter]
    fn observed<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<bool>> {
        self.per_state_flag(|s| s.observed).into_pyarray(py)
    }

    /// Name of the map.
    #[getter]
    fn map_name(&self) -> &str {
        &self.inner.map.name
    }

    /// The map's lane segments, one dict each: ``id`` (int), ``centerline`` float64
    /// ``[P, 2]``, ``left_boundary`` / ``right_boundary`` float64 ``[Q, 3]``, ``lane_type``
    /// (``VEHICLE``, ``BUS``, ``BIKE``), ``is_intersection``, ``successors`` and
    /// ``predecessors`` (lane ids).
    fn lanes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let out = PyList::empty(py);
        for l in &self.inner.map.lanes {
            let d = PyDict::new(py);
            d.set_item("id", l.id)?;
            let c: Vec<f64> = l.centerline.iter().flatten().copied().collect();
            d.set_item("centerline", reshape(py, c, &[l.centerline.len(), 2])?)?;
            for (name, b) in [
                ("left_boundary", &l.left_boundary),
                ("right_boundary", &l.right_boundary),
            ] {
                let v: Vec<f64> = b.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
                d.set_item(name, reshape(py, v, &[b.len(), 3])?)?;
            }
            let lane_type = match l.lane_type {
                jalmtp_data::LaneType::Vehicle => "VEHICLE",
                jalmtp_data::LaneType::Bus => "BUS",
                jalmtp_data::LaneType::Bike => "BIKE",
            };
            d.set_item("lane_type", lane_type)?;
            d.set_item("is_intersection", l.is_intersection)?;
            d.set_item("successors", l.successors.clone())?;
            d.set_item("predecessors", l.predecessors.clone())?;
            out.append(d)?;
        }
        Ok(out)
    }

    fn __repr__(&self) -> String {
        let s = &self.inner;
        format!(
            "Scenario(id={:?}, city={:?}, tracks={}, focal={:?}, steps={} ({} observed), lanes={})",
            s.id,
            s.city,
            s.tracks.len(),
            s.focal().id,
            s.num_timesteps,
            s.num_observed,
            s.map.lanes.len()
        )
    }
}

/// A flat vector as a numpy array of `shape`, without copying it.
pub(crate) fn reshape<'py, T: numpy::Element>(
    py: Python<'py>,
    v: Vec<T>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    let a = numpy::ndarray::ArrayD::from_shape_vec(shape, v)
        .map_err(|e| to_py(Error::Invalid(format!("array of shape {shape:?}: {e}"))))?;
    Ok(a.into_pyarray(py).into_any())
}

/// A dataset on disk, indexed when opened and read lazily: ``len(ds)``, ``ds[i]`` (negative
/// indices count from the end) and ``for s in ds`` load one :class:`Scenario` at a time.
///
/// ``path`` is an Argoverse 2 folder of scenario folders, one scenario folder, or one
/// scenario parquet; with ``av1_map`` (a city vector map XML), a folder of Argoverse 1 CSVs.
#[pyclass(name = "Dataset", module = "jalmtp", frozen)]
pub struct PyDataset {
    pub(crate) inner: Arc<Dataset>,
    pub(crate) root: PathBuf,
}

impl PyDataset {
    pub(crate) fn open(path: PathBuf, av1_map: Option<PathBuf>) -> Result<Self, Error> {
        let ds = match &av1_map {
            Some(map) => Dataset::open_av1(&path, map)?,
            None => Dataset::open(&path)?,
        };
        Ok(PyDataset {
            inner: Arc::new(ds),
            root: path,
        })
    }

    /// A :class:`Dataset` or a dataset path given from Python, opened with the GIL released.
    pub(crate) fn of(py: Python<'_>, data: &Bound<'_, PyAny>) -> PyResult<Arc<Dataset>> {
        if let Ok(d) = data.extract::<PyRef<'_, PyDataset>>() {
            return Ok(Arc::clone(&d.inner));
        }
        let path: PathBuf = data.extract()?;
        Ok(py
            .detach(move || PyDataset::open(path, None))
            .map_err(to_py)?
            .inner)
    }

    /// `index` (negative from the end) as a position, or IndexError.
    pub(crate) fn position(&self, index: isize) -> PyResult<usize> {
        let n = self.inner.len() as isize;
        let i = if index < 0 { index + n } else { index };
        if i < 0 || i >= n {
            return Err(PyIndexError::new_err(format!(
                "index {index} out of range for a dataset of {n} scenarios"
            )));
        }
        Ok(i as usize)
    }
}

fn load(py: Python<'_>, ds: &Arc<Dataset>, i: usize) -> PyResult<PyScenario> {
    let ds = Arc::clone(ds);
    py.detach(move || ds.load(i))
        .map(|s| PyScenario { inner: Arc::new(s) })
        .map_err(|e| to_py(e.into()))
}

#[pymethods]
impl PyDataset {
    #[new]
    #[pyo3(signature = (path, av1_map = None))]
    fn new(py: Python<'_>, path: PathBuf, av1_map: Option<PathBuf>) -> PyResult<Self> {
        py.detach(move || PyDataset::open(path, av1_map))
            .map_err(to_py)
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __getitem__(&self, py: Python<'_>, index: isize) -> PyResult<PyScenario> {
        let i = self.position(index)?;
        load(py, &self.inner, i)
    }

    fn __iter__(&self) -> DatasetIter {
        DatasetIter {
            ds: Arc::clone(&self.inner),
            next: 0,
        }
    }

    /// Scenario ids, in index order (sorted).
    #[getter]
    fn ids(&self) -> Vec<String> {
        self.inner.entries.iter().map(|e| e.id.clone()).collect()
    }

    /// Scenario files, in index order.
    #[getter]
    fn scenario_paths(&self) -> Vec<PathBuf> {
        self.inner
            .entries
            .iter()
            .map(|e| e.scenario_path.clone())
            .collect()
    }

    /// The folder or file the dataset was opened from.
    #[getter]
    fn path(&self) -> PathBuf {
        self.root.clone()
    }

    /// The scenarios at ``indices`` (all when None), read in parallel.
    #[pyo3(signature = (indices = None))]
    fn load_many(&self, py: Python<'_>, indices: Option<Vec<isize>>) -> PyResult<Vec<PyScenario>> {
        let idx = match indices {
            Some(v) => v
                .into_iter()
                .map(|i| self.position(i))
                .collect::<PyResult<Vec<_>>>()?,
            None => (0..self.inner.len()).collect(),
        };
        let ds = Arc::clone(&self.inner);
        let loaded = py.detach(move || ds.load_many(&idx));
        loaded
            .into_iter()
            .map(|r| {
                r.map(|s| PyScenario { inner: Arc::new(s) })
                    .map_err(|e| to_py(e.into()))
            })
            .collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "Dataset({:?}, {} scenarios)",
            self.root.display().to_string(),
            self.inner.len()
        )
    }
}

/// Iterator over a dataset's scenarios, read one at a time.
#[pyclass(module = "jalmtp")]
pub struct DatasetIter {
    ds: Arc<Dataset>,
    next: usize,
}

#[pymethods]
impl DatasetIter {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__(&mut self, py: Python<'_>) -> PyResult<Option<PyScenario>> {
        if self.next >= self.ds.len() {
            return Ok(None);
        }
        let i = self.next;
        self.next += 1;
        load(py, &self.ds, i).map(Some)
    }
}

/// Reads one scenario: an Argoverse 2 scenario parquet or scenario folder (its log map beside
/// it), or with ``av1_map`` an Argoverse 1 CSV. Raises :class:`JalmtpError` naming the file
/// and field when it cannot be read.
#[pyfunction]
#[pyo3(signature = (path, av1_map = None))]
fn load_scenario(py: Python<'_>, path: PathBuf, av1_map: Option<PathBuf>) -> PyResult<PyScenario> {
    let s = py
        .detach(move || -> Result<Scenario, Error> {
            let ds = PyDataset::open(path.clone(), av1_map)?;
            if ds.inner.len() != 1 {
                return Err(Error::Invalid(format!(
                    "{}: holds {} scenarios; open it with jalmtp.Dataset",
                    path.display(),
                    ds.inner.len()
                )));
            }
            Ok(ds.inner.load(0)?)
        })
        .map_err(to_py)?;
    Ok(PyScenario { inner: Arc::new(s) })
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyScenario>()?;
    m.add_class::<PyDataset>()?;
    m.add_class::<DatasetIter>()?;
    m.add_function(wrap_pyfunction!(load_scenario, m)?)?;
    Ok(())
}
