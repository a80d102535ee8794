//! Bindings of the keypose and k-means kernels (`humomo_core::keypose`,
//! `humomo_core::cluster`). [`register`] adds the functions to `_core`.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyList, PyString};

use humomo_core as hc;

use crate::convert::{frames, frames_list_lazy, Scratch};
use crate::error::CoreErr;

fn array2<'py>(py: Python<'py>, rows: usize, cols: usize, v: Vec<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Array2::from_shape_vec((rows, cols), v)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| PyValueError::new_err(format!("internal shape error: {e}")))
}

fn int64<'py>(py: Python<'py>, v: &[usize]) -> Bound<'py, PyArray1<i64>> {
    v.iter().map(|&i| i as i64).collect::<Vec<_>>().into_pyarray(py)
}

/// An integer argument that must be at least `min`.
fn at_least(v: i64, min: i64, arg: &str) -> PyResult<usize> {
    if v < min {
        return Err(PyValueError::new_err(format!("{arg}: must be an integer >= {min}, got {v}")));
    }
    Ok(v as usize)
}

/// A 1-D array of non-negative integers (frame indices, labels) from a numpy
/// integer array or a list of ints. Floats, booleans and other dtypes are a
/// `TypeError`, a wrong rank or a negative value a `ValueError`; all name
/// `arg`. An empty list is an empty array.
fn index_array(obj: &Bound<'_, PyAny>, arg: &str) -> PyResult<Vec<usize>> {
    if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBytes>() {
        return Err(PyTypeError::new_err(format!("{arg}: expected a 1-D array of non-negative integers, got a string")));
    }
    if let Ok(a) = obj.cast::<PyArrayDyn<i64>>() {
        if a.ndim() == 1 {
            return non_negative(a.readonly().as_array().iter().copied(), arg);
        }
    }
    let py = obj.py();
    let np = PyModule::import(py, "numpy")?;
    let arr = np.call_method1("asarray", (obj,)).map_err(|e| {
        PyTypeError::new_err(format!("{arg}: expected a 1-D array of non-negative integers; numpy could not convert it: {e}"))
    })?;
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    if shape.len() != 1 {
        return Err(PyValueError::new_err(format!(
            "{arg}: expected a 1-D array of non-negative integers, got {}-D with shape {shape:?}",
            shape.len()
        )));
    }
    if shape[0] == 0 {
        return Ok(Vec::new());
    }
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    match kind.as_str() {
        "i" => {
            let a = arr.call_method1("astype", (np.getattr("int64")?,))?;
            let a = a.cast::<PyArrayDyn<i64>>()?;
            non_negative(a.readonly().as_array().iter().copied(), arg)
        }
        "u" => {
            let a = arr.call_method1("astype", (np.getattr("uint64")?,))?;
            let a = a.cast::<PyArrayDyn<u64>>()?;
            a.readonly()
                .as_array()
                .iter()
                .map(|&v| usize::try_from(v).map_err(|_| PyValueError::new_err(format!("{arg}: value {v} is too large"))))
                .collect()
        }
        _ => {
            let dt = arr.getattr("dtype")?.str()?.to_string();
            Err(PyTypeError::new_err(format!("{arg}: expected an array of non-negative integers, got dtype {dt}")))
        }
    }
}

fn non_negative(it: impl Iterator<Item = i64>, arg: &str) -> PyResult<Vec<usize>> {
    it.enumerate()
        .map(|(k, v)| {
            usize::try_from(v)
                .map_err(|_| PyValueError::new_err(format!("{arg}: must be non-negative, got {v} at position {k}")))
        })
        .collect()
}

/// A seed: any integer in [0, 2**64).
fn seed_arg(obj: &Bound<'_, PyAny>) -> PyResult<u64> {
    let idx = obj.call_method0("__index__").map_err(|_| {
        let ty = obj.get_type().name().map(|s| s.to_string()).unwrap_or_default();
        PyTypeError::new_err(format!("seed: expected an integer, got {ty}"))
    })?;
    idx.extract::<u64>()
        .map_err(|_| PyValueError::new_err(format!("seed: must be an integer in [0, 2**64), got {idx}")))
}

/// Keyposes of seq (T, d) by recursive linear-interpolation error: frame
/// indices (int64, strictly increasing, with 0 and T-1) such that linear
/// interpolation between them is within `threshold` (Euclidean norm of the
/// whole pose vector) of every frame.
#[pyfunction]
#[pyo3(signature = (seq, *, threshold))]
fn keyposes<'py>(py: Python<'py>, seq: &Bound<'py, PyAny>, threshold: f64) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let h = frames(seq, "seq")?;
    let s = h.seq()?;
    let idx = py.detach(|| hc::keyposes(&s, threshold)).map_err(CoreErr)?;
    Ok(int64(py, &idx))
}

/// keyposes of every sequence, in parallel: a list of int64 arrays.
#[pyfunction]
#[pyo3(signature = (seqs, *, threshold))]
fn keyposes_batch<'py>(py: Python<'py>, seqs: &Bound<'py, PyAny>, threshold: f64) -> PyResult<Bound<'py, PyList>> {
    // Strided / float32 sequences are copied one at a time on the worker that
    // extracts them (cache-hot), not all up front.
    let lazy = frames_list_lazy(seqs, "seqs")?;
    let items = lazy.items();
    let g = lazy.chunk();
    let all = py
        .detach(|| {
            use rayon::prelude::*;
            items
                .par_chunks(g)
                .map_init(Scratch::default, |scratch, chunk| {
                    chunk
                        .iter()
                        .map(|it| match it.row_strided() {
                            // A strided sequence is copied block by block during the
                            // extraction's first pass (one read of the source).
                            Some((arg, src)) => {
                                let (n, d) = (src.frames(), src.features());
                                let buf = scratch.take(n * d, &format!("{arg}: a row-major float64 copy"))?;
                                hc::keyposes_filled(arg, n, d, threshold, buf, |first, rows| src.fill_checked(arg, first, rows))
                            }
                            None => it.with_seq(scratch, |s| hc::keyposes(s, threshold)),
                        })
                        .collect::<hc::Result<Vec<_>>>()
                })
                .collect::<hc::Result<Vec<_>>>()
        })
        .map_err(CoreErr)?;
    let all = all.concat();
    let out = PyList::empty(py);
    for idx in all {
        out.append(int64(py, &idx))?;
    }
    Ok(out)
}

/// Linear reconstruction (length, d) float64 from keyposes: values[k] is the
/// pose at frame indices[k]; indices strictly increasing from 0 to length-1.
#[pyfunction]
fn interpolate<'py>(
    py: Python<'py>,
    values: &Bound<'py, PyAny>,
    indices: &Bound<'py, PyAny>,
    length: i64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let h = frames(values, "values")?;
    let idx = index_array(indices, "indices")?;
    let length = at_least(length, 1, "length")?;
    let s = h.seq()?;
    let d = s.features();
    let v = py.detach(|| hc::interpolate(&s, &idx, length)).map_err(CoreErr)?;
    array2(py, length, d, v)
}

/// Pruning of labelled keyposes: the positions (int64, into the input arrays)
/// of the keyposes kept. Interior keyposes whose label equals both original
/// neighbours' labels, or whose locations are not strictly increasing, are
/// dropped; the first and the last are always kept.
#[pyfunction]
fn prune_keyposes<'py>(
    py: Python<'py>,
    indices: &Bound<'py, PyAny>,
    labels: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let idx = index_array(indices, "indices")?;
    let lab = index_array(labels, "labels")?;
    let kept = hc::prune_keyposes(&idx, &lab).map_err(CoreErr)?;
    Ok(int64(py, &kept))
}

type KMeansOut<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<i64>>, f64);
type AssignOut<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>);

/// k-means (greedy k-means++ seeding, Lloyd iterations, best of n_init by
/// inertia, then Hartigan's single-point moves and Lloyd again from that
/// partition), multithreaded and deterministic for a seed (an integer in
/// [0, 2**64); None means 0). Returns
/// (centers (k, d) float64, labels (N,) int64, inertia float).
#[pyfunction]
#[pyo3(
    signature = (points, k, *, seed=None, n_init=5, max_iter=300),
    text_signature = "(points, k, *, seed=0, n_init=5, max_iter=300)"
)]
fn kmeans<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    k: i64,
    seed: Option<&Bound<'py, PyAny>>,
    n_init: i64,
    max_iter: i64,
) -> PyResult<KMeansOut<'py>> {
    let h = frames(points, "points")?;
    let k = at_least(k, 1, "k")?;
    let n_init = at_least(n_init, 1, "n_init")?;
    let max_iter = at_least(max_iter, 1, "max_iter")?;
    let seed = seed.map(seed_arg).transpose()?.unwrap_or(0);
    let s = h.seq()?;
    let d = s.features();
    let r = py.detach(|| hc::kmeans(&s, k, seed, n_init, max_iter)).map_err(CoreErr)?;
    Ok((array2(py, k, d, r.centers)?, int64(py, &r.labels), r.inertia))
}

/// Nearest centre of every point: (labels (N,) int64, squared distances (N,)
/// float64), multithreaded.
#[pyfunction]
fn assign<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    centers: &Bound<'py, PyAny>,
) -> PyResult<AssignOut<'py>> {
    let (hp, hc_) = (frames(points, "points")?, frames(centers, "centers")?);
    let (sp, sc) = (hp.seq()?, hc_.seq()?);
    let (labels, dist) = py.detach(|| hc::assign(&sp, &sc)).map_err(CoreErr)?;
    Ok((int64(py, &labels), dist.into_pyarray(py)))
}

/// Add the keypose and k-means functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(keyposes, m)?)?;
    m.add_function(wrap_pyfunction!(keyposes_batch, m)?)?;
    m.add_function(wrap_pyfunction!(interpolate, m)?)?;
    m.add_function(wrap_pyfunction!(prune_keyposes, m)?)?;
    m.add_function(wrap_pyfunction!(kmeans, m)?)?;
    m.add_function(wrap_pyfunction!(assign, m)?)?;
    Ok(())
}
