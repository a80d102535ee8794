//! Core errors as Python exceptions, through a newtype (the orphan rule forbids
//! `impl From<humomo_core::Error> for PyErr` here).

use pyo3::exceptions::{PyMemoryError, PyValueError};
use pyo3::PyErr;

/// A `humomo_core::Error` on its way to Python.
pub struct CoreErr(pub humomo_core::Error);

impl From<humomo_core::Error> for CoreErr {
    fn from(e: humomo_core::Error) -> Self {
        CoreErr(e)
    }
}

impl From<CoreErr> for PyErr {
    fn from(e: CoreErr) -> PyErr {
        // Every core error is about a value the caller passed; a request over the
        // memory budget is a MemoryError that says how many bytes it needed.
        match e.0 {
            humomo_core::Error::Memory { .. } => PyMemoryError::new_err(e.0.to_string()),
            _ => PyValueError::new_err(e.0.to_string()),
        }
    }
}

