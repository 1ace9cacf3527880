//! `simulate`: the built-in traffic simulator writing an Argoverse 2 layout dataset.

use std::path::PathBuf;
use std::sync::Arc;

use jalmtp_sim::{SimMap, write_dataset};
use pyo3::prelude::*;

use super::{config_json, to_py, to_python};
use crate::core::{self, Error};

/// Simulates ``scenarios`` scenarios of dataset ``seed`` and writes them under ``out`` in the
/// Argoverse 2 layout (``<id>/scenario_<id>.parquet`` + ``<id>/log_map_archive_<id>.json``,
/// plus ``simulate_config.json``), as ``jalmtp simulate`` does; open the result with
/// :class:`Dataset`. Output is identical whatever the thread count.
///
/// ``preset``: ``"default"`` (20 observed + 30 future steps, the Argoverse 1 horizon) or
/// ``"argoverse2"`` (50 + 60); ``config``: a dict (or JSON string) of ``SimConfig`` fields
/// replacing the preset's; ``map``: an AV2 log-map JSON to drive on instead of procedural
/// maps. Returns the counts of the written dataset (``scenarios``, ``tracks``,
/// ``focal_branch``, ``focal_turn``, ``focal_decel_*``).
#[pyfunction]
#[pyo3(signature = (out, scenarios, seed = 0, preset = None, config = None, map = None))]
fn simulate<'py>(
    py: Python<'py>,
    out: PathBuf,
    scenarios: u64,
    seed: u64,
    preset: Option<String>,
    config: Option<&Bound<'py, PyAny>>,
    map: Option<PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    let json = config_json(config)?;
    let summary = py
        .detach(move || -> Result<_, Error> {
            let cfg = core::sim_config(preset.as_deref(), json.as_deref())?;
            let user = match &map {
                Some(p) => {
                    let m = jalmtp_data::formats::av2_map::read_log_map(p)?;
                    Some((
                        SimMap::from_vector_map(&cfg, Arc::new(m))?,
                        p.display().to_string(),
                    ))
                }
                None => None,
            };
            Ok(write_dataset(
                &cfg,
                &out,
                seed,
                scenarios,
                user.as_ref().map(|(m, l)| (m, l.as_str())),
                &|| {},
            )?)
        })
        .map_err(to_py)?;
    to_python(py, &summary)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    Ok(())
}
