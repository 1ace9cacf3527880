//! The extension module `jalmtp._jalmtp`: one submodule per concern (scenarios and datasets,
//! features, evaluation, forecasting, simulation, plots), registered here.

mod data;
mod eval;
mod features;
mod forecast;
mod plot;
mod sim;

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

use crate::core::Error;

create_exception!(
    jalmtp,
    JalmtpError,
    PyException,
    "An error from jalmtp's Rust code; the message names the file, scenario or field at fault."
);

/// The Rust error as a Python [`JalmtpError`], with its whole chain of causes in the message.
pub(crate) fn to_py(e: Error) -> PyErr {
    let mut msg = e.to_string();
    let mut source = std::error::Error::source(&e);
    while let Some(s) = source {
        let part = s.to_string();
        // thiserror's messages often repeat their source's; keep the chain readable.
        if !msg.contains(&part) {
            msg.push_str(": ");
            msg.push_str(&part);
        }
        source = s.source();
    }
    JalmtpError::new_err(msg)
}

/// A config argument as JSON text: `None`, a dict (serialised with Python's `json`), or a JSON
/// string.
pub(crate) fn config_json(config: Option<&Bound<'_, PyAny>>) -> PyResult<Option<String>> {
    let Some(c) = config else {
        return Ok(None);
    };
    if c.is_none() {
        return Ok(None);
    }
    if let Ok(s) = c.extract::<String>() {
        return Ok(Some(s));
    }
    let json = c.py().import("json")?;
    Ok(Some(json.call_method1("dumps", (c,))?.extract::<String>()?))
}

/// A serde value as the Python object `json.loads` makes of its JSON text.
pub(crate) fn to_python<'py>(
    py: Python<'py>,
    value: &impl serde::Serialize,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value)
        .map_err(|e| JalmtpError::new_err(format!("cannot serialise the result: {e}")))?;
    py.import("json")?.call_method1("loads", (text,))
}

#[pymodule]
fn _jalmtp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("JalmtpError", m.py().get_type::<JalmtpError>())?;
    data::register(m)?;
    features::register(m)?;
    eval::register(m)?;
    forecast::register(m)?;
    sim::register(m)?;
    plot::register(m)?;
    Ok(())
}
