//! `humomo._core`: the PyO3 face of `humomo-core`. This crate only converts
//! arrays, checks arguments, releases the GIL around the kernels and maps
//! errors; the work lives in `humomo-core`.

mod capture;
mod cli;
mod cluster;
mod convert;
mod error;
mod infer;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyList;

use humomo_core as core;

use convert::{band as band_arg, frames, frames_list, frames_list_lazy, seqs, Scratch};
use error::CoreErr;

fn array2<'py>(py: Python<'py>, rows: usize, cols: usize, v: Vec<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Array2::from_shape_vec((rows, cols), v)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| PyValueError::new_err(format!("internal shape error: {e}")))
}

/// Exact DTW cost between x (n, d) and y (m, d): the accumulated squared
/// Euclidean cost of the optimal warping path (no square root).
#[pyfunction]
#[pyo3(signature = (x, y, *, band=None))]
fn dtw(py: Python<'_>, x: &Bound<'_, PyAny>, y: &Bound<'_, PyAny>, band: Option<i64>) -> PyResult<f64> {
    let (hx, hy) = (frames(x, "x")?, frames(y, "y")?);
    let (sx, sy, r) = (hx.seq()?, hy.seq()?, band_arg(band)?);
    Ok(py.detach(|| core::dtw(&sx, &sy, r)).map_err(CoreErr)?)
}

/// Exact DTW cost and optimal path, an (L, 2) int64 array from (0, 0) to (n-1, m-1).
#[pyfunction]
#[pyo3(signature = (x, y, *, band=None))]
fn dtw_path<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    band: Option<i64>,
) -> PyResult<(f64, Bound<'py, PyArray2<i64>>)> {
    let (hx, hy) = (frames(x, "x")?, frames(y, "y")?);
    let (sx, sy, r) = (hx.seq()?, hy.seq()?, band_arg(band)?);
    let (cost, path) = py.detach(|| core::dtw_path(&sx, &sy, r)).map_err(CoreErr)?;
    let flat: Vec<i64> = path.iter().flat_map(|p| [p[0] as i64, p[1] as i64]).collect();
    let arr = Array2::from_shape_vec((path.len(), 2), flat)
        .map_err(|e| PyValueError::new_err(format!("internal shape error: {e}")))?;
    Ok((cost, arr.into_pyarray(py)))
}

/// DTW costs of the pairs (xs[k], ys[k]), computed in parallel.
#[pyfunction]
#[pyo3(signature = (xs, ys, *, band=None))]
fn dtw_batch<'py>(
    py: Python<'py>,
    xs: &Bound<'py, PyAny>,
    ys: &Bound<'py, PyAny>,
    band: Option<i64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    // Strided / float32 sequences are copied pair by pair on the worker that
    // uses them (cache-hot), not all up front (see convert::LazyList).
    let (lx, ly) = (frames_list_lazy(xs, "xs")?, frames_list_lazy(ys, "ys")?);
    let (ix, iy, r) = (lx.items(), ly.items(), band_arg(band)?);
    if ix.len() != iy.len() {
        return Err(CoreErr(core::Error::Shape { arg: "ys".into(), msg: format!("has {} sequences but xs has {}", iy.len(), ix.len()) }).into());
    }
    for (k, (a, b)) in ix.iter().zip(&iy).enumerate() {
        if a.features() != b.features() {
            return Err(CoreErr(core::Error::Shape {
                arg: format!("ys[{k}]"),
                msg: format!("has {} features per frame but xs[{k}] has {}; both must be (frames, features) with equal features", b.features(), a.features()),
            })
            .into());
        }
    }
    // Workers take whole groups of a grouped (Fortran-ordered) batch, so one
    // copy serves the group; a worker's scratch lives as long as its job.
    let g = lx.chunk().max(ly.chunk());
    let v = py
        .detach(|| {
            use rayon::prelude::*;
            ix.par_chunks(g)
                .zip(iy.par_chunks(g))
                .enumerate()
                .map_init(
                    || (Scratch::default(), Scratch::default()),
                    |(bx, by), (c, (ca, cb))| {
                        ca.iter()
                            .zip(cb)
                            .enumerate()
                            .map(|(o, (a, b))| {
                                let k = c * g + o;
                                a.with_seq(bx, |x| b.with_seq(by, |y| core::dtw(x, y, r))).map_err(|e| {
                                    if matches!(e, core::Error::Overflow { .. }) { e.with_arg(&format!("xs[{k}], ys[{k}]")) } else { e }
                                })
                            })
                            .collect::<core::Result<Vec<f64>>>()
                    },
                )
                .collect::<core::Result<Vec<Vec<f64>>>>()
        })
        .map_err(CoreErr)?;
    Ok(v.concat().into_pyarray(py))
}

/// All-pairs DTW costs (N, M) between the sequences xs and ys (or xs and
/// itself, filled symmetrically once), computed in parallel.
#[pyfunction]
#[pyo3(signature = (xs, ys=None, *, band=None))]
fn dtw_cdist<'py>(
    py: Python<'py>,
    xs: &Bound<'py, PyAny>,
    ys: Option<&Bound<'py, PyAny>>,
    band: Option<i64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let hx = frames_list(xs, "xs")?;
    let hy = ys.map(|ys| frames_list(ys, "ys")).transpose()?;
    let sx = seqs(&hx)?;
    let sy = hy.as_deref().map(seqs).transpose()?;
    let r = band_arg(band)?;
    let cols = sy.as_ref().map_or(sx.len(), |s| s.len());
    let v = py.detach(|| core::dtw_cdist(&sx, sy.as_deref(), r)).map_err(CoreErr)?;
    array2(py, sx.len(), cols, v)
}

/// Soft-DTW value (Cuturi & Blondel 2017, squared Euclidean cost).
#[pyfunction]
#[pyo3(signature = (x, y, *, gamma))]
fn soft_dtw(py: Python<'_>, x: &Bound<'_, PyAny>, y: &Bound<'_, PyAny>, gamma: f64) -> PyResult<f64> {
    let (hx, hy) = (frames(x, "x")?, frames(y, "y")?);
    let (sx, sy) = (hx.seq()?, hy.seq()?);
    Ok(py.detach(|| core::soft_dtw(&sx, &sy, gamma)).map_err(CoreErr)?)
}

fn one<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    gamma: f64,
    divergence: bool,
    want: core::Want,
) -> PyResult<(core::SoftDtw, usize, usize, usize)> {
    let (hx, hy) = (frames(x, "x")?, frames(y, "y")?);
    let (sx, sy) = (hx.seq()?, hy.seq()?);
    let r = py.detach(|| core::soft_dtw_eval(&sx, &sy, gamma, divergence, want)).map_err(CoreErr)?;
    Ok((r, sx.frames(), sy.frames(), sx.features()))
}

/// Soft-DTW value and its gradient with respect to x, shape (n, d), float64.
#[pyfunction]
#[pyo3(signature = (x, y, *, gamma))]
fn soft_dtw_grad<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    gamma: f64,
) -> PyResult<(f64, Bound<'py, PyArray2<f64>>)> {
    let want = core::Want { grad_x: true, ..Default::default() };
    let (r, n, _, d) = one(py, x, y, gamma, false, want)?;
    Ok((r.value, array2(py, n, d, r.grad_x.unwrap_or_default())?))
}

/// Soft-DTW value and expected alignment E, shape (n, m).
#[pyfunction]
#[pyo3(signature = (x, y, *, gamma))]
fn soft_dtw_alignment<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    gamma: f64,
) -> PyResult<(f64, Bound<'py, PyArray2<f64>>)> {
    let want = core::Want { alignment: true, ..Default::default() };
    let (r, n, m, _) = one(py, x, y, gamma, false, want)?;
    Ok((r.value, array2(py, n, m, r.alignment.unwrap_or_default())?))
}

/// Soft-DTW divergence D(x, y) - (D(x, x) + D(y, y)) / 2.
#[pyfunction]
#[pyo3(signature = (x, y, *, gamma))]
fn soft_dtw_divergence(py: Python<'_>, x: &Bound<'_, PyAny>, y: &Bound<'_, PyAny>, gamma: f64) -> PyResult<f64> {
    Ok(one(py, x, y, gamma, true, core::Want::default())?.0.value)
}

/// Soft-DTW divergence and its gradient with respect to x, shape (n, d).
#[pyfunction]
#[pyo3(signature = (x, y, *, gamma))]
fn soft_dtw_divergence_grad<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    gamma: f64,
) -> PyResult<(f64, Bound<'py, PyArray2<f64>>)> {
    let want = core::Want { grad_x: true, ..Default::default() };
    let (r, n, _, d) = one(py, x, y, gamma, true, want)?;
    Ok((r.value, array2(py, n, d, r.grad_x.unwrap_or_default())?))
}

type BatchOut<'py> = (Bound<'py, PyArray1<f64>>, Option<Bound<'py, PyList>>, Option<Bound<'py, PyList>>);

/// Which gradients a batched call computes: True/"both", "x", "y", or False.
fn grad_sides(grad: &Bound<'_, PyAny>) -> PyResult<(bool, bool)> {
    if let Ok(b) = grad.cast::<pyo3::types::PyBool>() {
        let b = b.is_true();
        return Ok((b, b));
    }
    match grad.extract::<String>().as_deref() {
        Ok("both") => Ok((true, true)),
        Ok("x") => Ok((true, false)),
        Ok("y") => Ok((false, true)),
        _ => Err(PyValueError::new_err(format!("grad: must be True, False, 'x', 'y' or 'both', got {grad}"))),
    }
}

/// Batched soft-DTW (or divergence) over the pairs (xs[k], ys[k]), in parallel.
/// Returns (values (B,), grads_x, grads_y): lists of float64 arrays shaped like
/// xs[k] and ys[k], or None for a side not asked for (grad=False, "x" or "y").
#[pyfunction]
#[pyo3(signature = (xs, ys, *, gamma, divergence=false, grad=None))]
fn soft_dtw_batch<'py>(
    py: Python<'py>,
    xs: &Bound<'py, PyAny>,
    ys: &Bound<'py, PyAny>,
    gamma: f64,
    divergence: bool,
    grad: Option<&Bound<'py, PyAny>>,
) -> PyResult<BatchOut<'py>> {
    let (gx_on, gy_on) = match grad {
        None => (true, true),
        Some(g) => grad_sides(g)?,
    };
    let (hx, hy) = (frames_list(xs, "xs")?, frames_list(ys, "ys")?);
    let (sx, sy) = (seqs(&hx)?, seqs(&hy)?);
    let want = core::Want { grad_x: gx_on, grad_y: gy_on, alignment: false };
    let rs = py.detach(|| core::soft_dtw_batch(&sx, &sy, gamma, divergence, want)).map_err(CoreErr)?;
    let values: Vec<f64> = rs.iter().map(|r| r.value).collect();
    let gx = if gx_on { Some(PyList::empty(py)) } else { None };
    let gy = if gy_on { Some(PyList::empty(py)) } else { None };
    for ((r, x), y) in rs.into_iter().zip(&sx).zip(&sy) {
        if let Some(l) = &gx {
            l.append(array2(py, x.frames(), x.features(), r.grad_x.unwrap_or_default())?)?;
        }
        if let Some(l) = &gy {
            l.append(array2(py, y.frames(), y.features(), r.grad_y.unwrap_or_default())?)?;
        }
    }
    Ok((values.into_pyarray(py), gx, gy))
}

type PaddedOut<'py> = (
    Bound<'py, PyArray1<f64>>,
    Option<Bound<'py, numpy::PyArray3<f64>>>,
    Option<Bound<'py, numpy::PyArray3<f64>>>,
);

/// A padded batch (B, T, d) as sequences `arr[k, :len[k]]`.
fn padded_seqs<'a>(data: &'a [f64], shape: &[usize], lens: &[i64], arg: &str) -> PyResult<Vec<core::Seq<'a>>> {
    let (b, t, d) = (shape[0], shape[1], shape[2]);
    if lens.len() != b {
        return Err(PyValueError::new_err(format!("{arg}_lengths: {} lengths for a batch of {b}", lens.len())));
    }
    lens.iter()
        .enumerate()
        .map(|(k, &n)| {
            if n < 1 || n as usize > t {
                return Err(PyValueError::new_err(format!("{arg}_lengths[{k}]: must be in 1..{t}, got {n}")));
            }
            let n = n as usize;
            core::Seq::new(&format!("{arg}[{k}]"), &data[k * t * d..k * t * d + n * d], n, d).map_err(|e| CoreErr(e).into())
        })
        .collect()
}

fn padded_grads<'py>(
    py: Python<'py>,
    shape: &[usize],
    grads: impl Iterator<Item = Option<Vec<f64>>>,
) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
    let (b, t, d) = (shape[0], shape[1], shape[2]);
    let mut out = vec![0.0; b * t * d];
    for (k, g) in grads.enumerate() {
        let g = g.unwrap_or_default();
        out[k * t * d..k * t * d + g.len()].copy_from_slice(&g);
    }
    numpy::ndarray::Array3::from_shape_vec((b, t, d), out)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| PyValueError::new_err(format!("internal shape error: {e}")))
}

/// Soft-DTW (or divergence) over padded batches: x (B, N, d) and y (B, M, d),
/// float64, pair k being x[k, :x_lengths[k]] and y[k, :y_lengths[k]]. Returns
/// (values (B,), grad_x (B, N, d) or None, grad_y (B, M, d) or None) with zero
/// gradient beyond each length; `grad` as in soft_dtw_batch.
#[pyfunction]
#[pyo3(signature = (x, y, x_lengths, y_lengths, *, gamma, divergence=false, grad=None))]
#[allow(clippy::too_many_arguments)]
fn soft_dtw_batch_padded<'py>(
    py: Python<'py>,
    x: numpy::PyReadonlyArray3<'py, f64>,
    y: numpy::PyReadonlyArray3<'py, f64>,
    x_lengths: Vec<i64>,
    y_lengths: Vec<i64>,
    gamma: f64,
    divergence: bool,
    grad: Option<&Bound<'py, PyAny>>,
) -> PyResult<PaddedOut<'py>> {
    let (gx_on, gy_on) = match grad {
        None => (true, true),
        Some(g) => grad_sides(g)?,
    };
    use numpy::PyUntypedArrayMethods;
    let (xs_shape, ys_shape) = (x.shape().to_vec(), y.shape().to_vec());
    if xs_shape[0] != ys_shape[0] {
        return Err(PyValueError::new_err(format!("y: batch of {} sequences but x has {}", ys_shape[0], xs_shape[0])));
    }
    if xs_shape[2] != ys_shape[2] {
        return Err(PyValueError::new_err(format!("y: {} features per frame but x has {}", ys_shape[2], xs_shape[2])));
    }
    let (xd, yd) = (convert::rows3(&x, "x")?, convert::rows3(&y, "y")?);
    let sx = padded_seqs(&xd, &xs_shape, &x_lengths, "x")?;
    let sy = padded_seqs(&yd, &ys_shape, &y_lengths, "y")?;
    let want = core::Want { grad_x: gx_on, grad_y: gy_on, alignment: false };
    let rs = py.detach(|| core::soft_dtw_batch(&sx, &sy, gamma, divergence, want)).map_err(CoreErr)?;
    let values: Vec<f64> = rs.iter().map(|r| r.value).collect();
    let mut rs = rs;
    let gx = if gx_on { Some(padded_grads(py, &xs_shape, rs.iter_mut().map(|r| r.grad_x.take()))?) } else { None };
    let gy = if gy_on { Some(padded_grads(py, &ys_shape, rs.iter_mut().map(|r| r.grad_y.take()))?) } else { None };
    Ok((values.into_pyarray(py), gx, gy))
}

/// The orthonormal DCT-II matrix (n, n), float64; its transpose inverts it.
#[pyfunction]
fn dct_matrix(py: Python<'_>, n: i64) -> PyResult<Bound<'_, PyArray2<f64>>> {
    if n < 1 {
        return Err(PyValueError::new_err(format!("n: must be an integer >= 1, got {n}")));
    }
    let n = n as usize;
    let v = core::dct_matrix(n).map_err(CoreErr)?;
    array2(py, n, n, v)
}

/// Forward kinematics of exp-map frames (T, 3 + 3J) for the named skeleton
/// ("h36m": J = 32, "cmu": J = 38): root-centred positions (T, J, 3), float64.
#[pyfunction]
#[pyo3(signature = (expmap, *, skeleton))]
fn forward_kinematics<'py>(
    py: Python<'py>,
    expmap: &Bound<'py, PyAny>,
    skeleton: &str,
) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
    let skel = match skeleton {
        "h36m" => core::kinematics::Skeleton::h36m(),
        "cmu" => core::kinematics::Skeleton::cmu(),
        other => return Err(PyValueError::new_err(format!("skeleton: expected 'h36m' or 'cmu', got {other:?}"))),
    };
    use numpy::{PyArrayMethods, PyUntypedArrayMethods};
    // C-contiguous float32 / float64 (frames, channels) arrays are read in
    // place; anything else is converted to float64 first.
    if let Ok(a) = expmap.cast::<numpy::PyArray2<f32>>() {
        if a.is_c_contiguous() {
            return fk_into(py, &skel, skeleton, &a.readonly());
        }
    }
    if let Ok(a) = expmap.cast::<numpy::PyArray2<f64>>() {
        if a.is_c_contiguous() {
            return fk_into(py, &skel, skeleton, &a.readonly());
        }
        let ro = a.readonly();
        return fk_strided(py, &skel, skeleton, convert::Strided::of(ro.as_array()));
    }
    if let Ok(a) = expmap.cast::<numpy::PyArray2<f32>>() {
        let ro = a.readonly();
        return fk_strided(py, &skel, skeleton, convert::Strided::of(ro.as_array()));
    }
    let h = frames(expmap, "expmap")?;
    check_channels(&skel, skeleton, h.features)?;
    let s = h.seq()?;
    fk_write(py, &skel, s.data(), s.frames())
}

/// FK of a strided float32 / float64 array: each chunk of frames is copied on
/// the thread that computes it (cache-hot), not the whole array up front.
/// The borrow of the array (the caller's `ro`) outlives this call.
fn fk_strided<'py>(
    py: Python<'py>,
    skel: &core::kinematics::Skeleton,
    skeleton: &str,
    src: convert::Strided,
) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
    use numpy::PyArrayMethods;
    let (t, c) = (src.frames(), src.features());
    check_channels(skel, skeleton, c)?;
    if t == 0 {
        return Err(CoreErr(core::Error::Empty { arg: "expmap".into(), frames: t, features: c }).into());
    }
    let n = t * skel.joints() * 3;
    // SAFETY: the kernel writes every element before the array is returned;
    // on error the array is dropped unread.
    let out = unsafe { numpy::PyArray3::<f64>::new(py, [t, skel.joints(), 3], false) };
    let buf = unsafe { std::slice::from_raw_parts_mut(out.data() as *mut std::mem::MaybeUninit<f64>, n) };
    py.detach(|| {
        core::kinematics::forward_kinematics_with::<f64>(skel, t, "expmap", buf, |first, rows, dst| src.rows(first, rows).copy_into(dst))
    })
    .map_err(CoreErr)?;
    Ok(out)
}

fn check_channels(skel: &core::kinematics::Skeleton, skeleton: &str, features: usize) -> PyResult<()> {
    if features != skel.channels() {
        return Err(PyValueError::new_err(format!(
            "expmap: the {skeleton} skeleton needs (frames, {}) exp-map rows, got (frames, {features})",
            skel.channels(),
        )));
    }
    Ok(())
}

/// FK of a borrowed C-contiguous array, with the checks of `Seq` (emptiness
/// here, finiteness in the kernel).
fn fk_into<'py, T: core::kinematics::Channel + numpy::Element>(
    py: Python<'py>,
    skel: &core::kinematics::Skeleton,
    skeleton: &str,
    a: &numpy::PyReadonlyArray2<'py, T>,
) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
    use numpy::PyUntypedArrayMethods;
    let (t, c) = (a.shape()[0], a.shape()[1]);
    check_channels(skel, skeleton, c)?;
    if t == 0 {
        return Err(CoreErr(core::Error::Empty { arg: "expmap".into(), frames: t, features: c }).into());
    }
    let data = a.as_slice().map_err(|e| PyValueError::new_err(format!("expmap: {e}")))?;
    fk_write(py, skel, data, t)
}

/// Run the kernel without the GIL, writing straight into a new numpy array.
fn fk_write<'py, T: core::kinematics::Channel>(
    py: Python<'py>,
    skel: &core::kinematics::Skeleton,
    data: &[T],
    t: usize,
) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
    use numpy::PyArrayMethods;
    let n = t * skel.joints() * 3;
    // SAFETY: the kernel writes every element before the array is returned;
    // on error the array is dropped unread.
    let out = unsafe { numpy::PyArray3::<f64>::new(py, [t, skel.joints(), 3], false) };
    let buf = unsafe { std::slice::from_raw_parts_mut(out.data() as *mut std::mem::MaybeUninit<f64>, n) };
    py.detach(|| core::kinematics::forward_kinematics_into(skel, data, t, "expmap", buf)).map_err(CoreErr)?;
    Ok(out)
}

/// Parse a BVH file and run its forward kinematics. Returns a dict with
/// `names` (J,), `parents` (J,) int64 (-1 for the root), `offsets` (J, 3),
/// `end_sites` (J, 3) (NaN where a joint has none), `channels` (list of lists
/// of channel names), `frame_time` (s), `motion` (T, C) and `positions`
/// (T, J, 3) in file units.
#[pyfunction]
fn load_bvh<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    let shown = path.display().to_string();
    let io_err = |e: std::io::Error| match e.kind() {
        std::io::ErrorKind::NotFound => pyo3::exceptions::PyFileNotFoundError::new_err(format!("{shown}: no such file")),
        std::io::ErrorKind::InvalidData => PyValueError::new_err(format!("{shown}: not UTF-8 text")),
        _ => pyo3::exceptions::PyOSError::new_err(format!("{shown}: {e}")),
    };
    // A regular file whose length fits the memory budget (not /dev/zero, not a FIFO).
    let meta = std::fs::metadata(&path).map_err(io_err)?;
    if !meta.is_file() {
        return Err(PyValueError::new_err(format!("{shown}: not a regular file")));
    }
    core::memory::check(meta.len(), &format!("{shown}: reading the file")).map_err(CoreErr)?;
    let text = std::fs::read_to_string(&path).map_err(io_err)?;
    let (bvh, pos) = py
        .detach(|| core::bvh::parse_bvh(&text, &shown).and_then(|b| b.try_positions().map(|p| (b, p))))
        .map_err(CoreErr)?;
    let (t, j, c) = (bvh.frames, bvh.joints.len(), bvh.channels());
    let d = pyo3::types::PyDict::new(py);
    d.set_item("names", bvh.joints.iter().map(|x| x.name.clone()).collect::<Vec<_>>())?;
    d.set_item("parents", bvh.joints.iter().map(|x| x.parent.map_or(-1, |p| p as i64)).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("offsets", array2(py, j, 3, bvh.joints.iter().flat_map(|x| x.offset).collect())?)?;
    d.set_item("end_sites", array2(py, j, 3, bvh.joints.iter().flat_map(|x| x.end_site.unwrap_or([f64::NAN; 3])).collect())?)?;
    d.set_item(
        "channels",
        bvh.joints.iter().map(|x| x.channels.iter().map(|c| format!("{c:?}")).collect::<Vec<_>>()).collect::<Vec<_>>(),
    )?;
    d.set_item("frame_time", bvh.frame_time)?;
    d.set_item("motion", array2(py, t, c, bvh.motion)?)?;
    let arr = numpy::ndarray::Array3::from_shape_vec((t, j, 3), pos)
        .map_err(|e| PyValueError::new_err(format!("internal shape error: {e}")))?;
    d.set_item("positions", arr.into_pyarray(py))?;
    Ok(d)
}

/// A built-in synthetic example motion, (frames, 15 * 3) positions in mm.
#[pyfunction]
#[pyo3(signature = (name, *, frames=100, fps=25.0, tempo=1.0))]
fn example_motion<'py>(py: Python<'py>, name: &str, frames: i64, fps: f64, tempo: f64) -> PyResult<Bound<'py, PyArray2<f64>>> {
    if frames < 1 {
        return Err(PyValueError::new_err(format!("frames: must be an integer >= 1, got {frames}")));
    }
    let v = core::example_motion(name, frames as usize, fps, tempo).map_err(CoreErr)?;
    array2(py, frames as usize, 45, v)
}

#[pymodule]
#[pyo3(name = "_core")]
fn humomo_core_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(dtw, m)?)?;
    m.add_function(wrap_pyfunction!(dtw_path, m)?)?;
    m.add_function(wrap_pyfunction!(dtw_batch, m)?)?;
    m.add_function(wrap_pyfunction!(dtw_cdist, m)?)?;
    m.add_function(wrap_pyfunction!(soft_dtw, m)?)?;
    m.add_function(wrap_pyfunction!(soft_dtw_grad, m)?)?;
    m.add_function(wrap_pyfunction!(soft_dtw_alignment, m)?)?;
    m.add_function(wrap_pyfunction!(soft_dtw_divergence, m)?)?;
    m.add_function(wrap_pyfunction!(soft_dtw_divergence_grad, m)?)?;
    m.add_function(wrap_pyfunction!(soft_dtw_batch, m)?)?;
    m.add_function(wrap_pyfunction!(soft_dtw_batch_padded, m)?)?;
    m.add_function(wrap_pyfunction!(dct_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(example_motion, m)?)?;
    m.add_function(wrap_pyfunction!(forward_kinematics, m)?)?;
    m.add_function(wrap_pyfunction!(load_bvh, m)?)?;
    m.add("EXAMPLE_MOTIONS", core::EXAMPLE_MOTIONS.to_vec())?;
    m.add("EXAMPLE_JOINTS", core::EXAMPLE_JOINTS.to_vec())?;
    cluster::register(m)?;
    capture::register(m)?;
    cli::register(m)?;
    infer::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
