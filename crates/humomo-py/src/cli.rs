//! The command line and the memory budget, for Python: `cli_main` runs the
//! one `humomo` argument parser of `humomo-cli` (the console script calls it),
//! `set_memory_limit` / `memory_limit` expose `humomo_core::memory`.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use humomo_cli::{run, Host, Outcome};

/// Run the `humomo` command line on `argv` (without the program name).
///
/// Returns the exit status (int) of a command that ran in Rust, or a tuple
/// `(command, args)` for a subcommand that the Python package runs (`plot`,
/// `train`, `eval`, `demo`). The GIL is released while the command runs.
#[pyfunction]
#[pyo3(signature = (argv, prog = "humomo"))]
fn cli_main<'py>(py: Python<'py>, argv: Vec<String>, prog: &str) -> PyResult<Bound<'py, PyAny>> {
    let full: Vec<String> = std::iter::once(prog.to_string()).chain(argv).collect();
    match py.detach(|| run(full, Host::Python)) {
        Outcome::Exit(code) => Ok(code.into_pyobject(py)?.into_any()),
        Outcome::Python { command, args } => Ok(PyTuple::new(py, [command.into_pyobject(py)?.into_any(), args.into_pyobject(py)?.into_any()])?.into_any()),
    }
}

/// Set the memory budget of the kernels and parsers in bytes (``None``: back to
/// ``HUMOMO_MAX_MEMORY`` or the memory available). Requests over it raise
/// ``MemoryError`` with the bytes needed, before anything is allocated.
#[pyfunction]
#[pyo3(signature = (nbytes))]
fn set_memory_limit(nbytes: Option<i64>) -> PyResult<()> {
    match nbytes {
        None => humomo_core::memory::set_limit(None),
        Some(b) if b > 0 => humomo_core::memory::set_limit(Some(b as u64)),
        Some(b) => return Err(PyValueError::new_err(format!("nbytes: must be None or a positive integer, got {b}"))),
    }
    Ok(())
}

/// The memory budget now, in bytes (``None`` when the system does not say).
#[pyfunction]
fn memory_limit() -> Option<u64> {
    humomo_core::memory::limit()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(cli_main, m)?)?;
    m.add_function(wrap_pyfunction!(set_memory_limit, m)?)?;
    m.add_function(wrap_pyfunction!(memory_limit, m)?)?;
    Ok(())
}
