//! The Python module `acinonyx._native`: NumPy in and out of the library facade (`acinonyx`). This crate
//! only converts types and calls the facade; the Python package around it (`python/acinonyx`) re-exports
//! it with keyword-only signatures, docstrings and type stubs. Built by maturin (`pip install .`).
//!
//! * [`solve`]: `reconstruct` (a trial folder) and `reconstruct_arrays` (points and cameras in memory),
//!   solved with the GIL released; an optional progress callback.
//! * [`reconstruction`]: the `Reconstruction` class (positions, states, summary, … as NumPy arrays and
//!   dicts; `write` renders the CLI's output folder through the facade's writer).
//! * [`tools`]: `train_prior` and the `Prior` class, `evaluate`, `track_sim`, `skeleton`.
//!
//! Every error of the library is raised as `acinonyx.AcinonyxError` (a `ValueError`) carrying the message
//! the CLI prints after `error: `.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

pub mod reconstruction;
pub mod solve;
pub mod tools;

pyo3::create_exception!(
    acinonyx,
    AcinonyxError,
    PyValueError,
    "An error of acinonyx: bad input (naming the file and line or the argument), or a solve that did not run. \
     The message is the one the command line prints."
);

/// An error of the library as `AcinonyxError`, with its whole context chain (what the CLI prints).
pub(crate) fn error(e: anyhow::Error) -> PyErr {
    AcinonyxError::new_err(format!("{e:#}"))
}

/// An `AcinonyxError` with this message.
pub(crate) fn bad(msg: impl Into<String>) -> PyErr {
    AcinonyxError::new_err(msg.into())
}

/// A JSON value as Python objects (dict, list, float, int, str, bool, None) through the standard
/// library's parser, so numbers arrive exactly as serde_json wrote them.
pub(crate) fn json_to_py<'py>(
    py: Python<'py>,
    value: &serde_json::Value,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| error(e.into()))?;
    py.import("json")?.call_method1("loads", (text,))
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("AcinonyxError", m.py().get_type::<AcinonyxError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<reconstruction::Reconstruction>()?;
    m.add_class::<tools::Prior>()?;
    m.add_function(wrap_pyfunction!(solve::reconstruct, m)?)?;
    m.add_function(wrap_pyfunction!(solve::reconstruct_arrays, m)?)?;
    m.add_function(wrap_pyfunction!(tools::train_prior, m)?)?;
    m.add_function(wrap_pyfunction!(tools::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(tools::track_sim, m)?)?;
    m.add_function(wrap_pyfunction!(tools::skeleton, m)?)?;
    Ok(())
}
