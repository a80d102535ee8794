//! numpy -> Rust conversion with argument-naming checks.

use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyAnyMethods, PyModule};

use std::rc::Rc;

use humomo_core::Seq;

use crate::error::CoreErr;

/// A `(frames, features)` float64 buffer taken from Python: borrowed when the
/// input already is a C-contiguous float64 array, copied otherwise (alone, or
/// as a range of one copy shared by a whole list).
pub enum Frames<'py> {
    Borrowed(numpy::PyReadonlyArrayDyn<'py, f64>),
    Owned(Vec<f64>),
    Shared(Rc<Vec<f64>>, usize, usize),
    /// Kept alive (borrowed) for a lazy copy ([`LazyList`]); not readable as a slice.
    #[allow(dead_code)]
    Kept64(numpy::PyReadonlyArrayDyn<'py, f64>),
    #[allow(dead_code)]
    Kept32(numpy::PyReadonlyArrayDyn<'py, f32>),
}

pub struct Held<'py> {
    pub arg: String,
    pub frames: usize,
    pub features: usize,
    buf: Frames<'py>,
}

impl<'py> Held<'py> {
    pub fn data(&self) -> &[f64] {
        match &self.buf {
            Frames::Borrowed(a) => a.as_slice().expect("checked contiguous"),
            Frames::Owned(v) => v,
            Frames::Shared(v, start, len) => &v[*start..start + len],
            Frames::Kept64(_) | Frames::Kept32(_) => unreachable!("lazy items are read through LazyItem::with_seq"),
        }
    }
    /// The validated view (emptiness and finiteness are checked here).
    pub fn seq(&self) -> PyResult<Seq<'_>> {
        Seq::new(&self.arg, self.data(), self.frames, self.features).map_err(|e| CoreErr(e).into())
    }
}

fn shape2(arg: &str, shape: &[usize]) -> PyResult<(usize, usize)> {
    if shape.len() != 2 {
        return Err(PyValueError::new_err(format!(
            "{arg}: expected a 2-D array of shape (frames, features), got {}-D with shape {:?}",
            shape.len(),
            shape
        )));
    }
    Ok((shape[0], shape[1]))
}

/// A row-major float64 copy of any 2-D view (any strides, negative ones
/// included), in one pass: rows with unit stride are copied as runs; a
/// column-major view is copied in tiles of 64 rows, so that both the reads
/// (down a column) and the writes (64 rows of the output) stay in cache.
pub fn copy_rows<T: Float>(a: numpy::ndarray::ArrayView2<'_, T>) -> PyResult<Vec<f64>> {
    let mut out: Vec<f64> = humomo_core::memory::fresh_vec(a.len(), "a row-major float64 copy of the input").map_err(CoreErr)?;
    append_rows(a, &mut out);
    Ok(out)
}

/// Append the row-major float64 copy of `a` to `out`, which must have room
/// for `a.len()` more values (see [`copy_rows`]).
fn append_rows<T: Float>(a: numpy::ndarray::ArrayView2<'_, T>, out: &mut Vec<f64>) {
    let base = out.len();
    assert!(out.capacity() - base >= a.len(), "append_rows: room reserved by the caller");
    if let Some(s) = a.as_slice() {
        out.extend(s.iter().map(|&v| v.into()));
        return;
    }
    out.resize(base + a.len(), 0.0);
    Strided::of(a).copy_into_par(&mut out[base..]);
}

/// Convert `obj` (a numpy array or anything `numpy.asarray` accepts) to a
/// `(frames, features)` float64 buffer: borrowed for a C-contiguous float64
/// array, otherwise one row-major copy ([`copy_rows`]). Non-numeric input is a
/// `TypeError`, a wrong rank a `ValueError`; both name `arg`.
pub fn frames<'py>(obj: &Bound<'py, PyAny>, arg: &str) -> PyResult<Held<'py>> {
    // Fast path: float64 array, C-contiguous or not.
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        let (n, d) = shape2(arg, a.shape())?;
        let ro = a.readonly();
        let buf = if ro.is_c_contiguous() {
            Frames::Borrowed(ro)
        } else {
            Frames::Owned(copy_rows(view2(&ro))?)
        };
        return Ok(Held { arg: arg.into(), frames: n, features: d, buf });
    }
    if let Ok(a) = obj.cast::<PyArrayDyn<f32>>() {
        let (n, d) = shape2(arg, a.shape())?;
        let ro = a.readonly();
        let v = copy_rows(view2(&ro))?;
        return Ok(Held { arg: arg.into(), frames: n, features: d, buf: Frames::Owned(v) });
    }
    // Anything else goes through numpy.asarray and a dtype check.
    let py = obj.py();
    let np = PyModule::import(py, "numpy")?;
    let arr = np.call_method1("asarray", (obj,)).map_err(|e| {
        PyTypeError::new_err(format!("{arg}: expected a numeric array of shape (frames, features); numpy could not convert it: {e}"))
    })?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "i" | "u" | "f") {
        let dt = arr.getattr("dtype")?.str()?.to_string();
        return Err(PyTypeError::new_err(format!(
            "{arg}: expected a numeric (integer or floating) array, got dtype {dt}"
        )));
    }
    // One C-ordered float64 copy, then borrowed.
    let arr = np.call_method1("ascontiguousarray", (arr, np.getattr("float64")?))?;
    let a = arr.cast::<PyArrayDyn<f64>>()?;
    let (n, d) = shape2(arg, a.shape())?;
    Ok(Held { arg: arg.into(), frames: n, features: d, buf: Frames::Borrowed(a.readonly()) })
}

/// The 2-D view of a readonly array whose rank was checked to be 2.
fn view2<'a, T: numpy::Element>(ro: &'a numpy::PyReadonlyArrayDyn<'_, T>) -> numpy::ndarray::ArrayView2<'a, T> {
    ro.as_array().into_dimensionality().expect("rank checked by shape2")
}

fn list_iter<'py>(obj: &Bound<'py, PyAny>, arg: &str) -> PyResult<Bound<'py, pyo3::types::PyIterator>> {
    if obj.is_instance_of::<pyo3::types::PyString>() || obj.is_instance_of::<pyo3::types::PyBytes>() {
        return Err(PyTypeError::new_err(format!("{arg}: expected a list of (frames, features) arrays, got a string")));
    }
    obj.try_iter().map_err(|_| {
        PyTypeError::new_err(format!(
            "{arg}: expected a list of (frames, features) arrays or a (batch, frames, features) array, got {}",
            obj.get_type().name().map(|s| s.to_string()).unwrap_or_default()
        ))
    })
}

/// Convert a list/tuple of sequences, or a 3-D array (batch, frames,
/// features), into buffers named `arg[k]`.
pub fn frames_list<'py>(obj: &Bound<'py, PyAny>, arg: &str) -> PyResult<Vec<Held<'py>>> {
    if let Some(v) = batch_fastest(obj, arg)? {
        return Ok(v);
    }
    let it = list_iter(obj, arg)?;
    // Float arrays that need a copy (strided float64, any float32) are copied
    // into ONE buffer for the whole list, so a batch of many sequences costs
    // one allocation (a fresh buffer per sequence would be faulted in page by
    // page on every call); everything else is borrowed or converted alone.
    enum Plan<'py> {
        Done(Held<'py>),
        F64(numpy::PyReadonlyArrayDyn<'py, f64>, String, usize, usize),
        F32(numpy::PyReadonlyArrayDyn<'py, f32>, String, usize, usize),
    }
    let mut plans = Vec::new();
    let mut total = 0usize;
    for (k, item) in it.enumerate() {
        let item = item?;
        let name = format!("{arg}[{k}]");
        if let Ok(a) = item.cast::<PyArrayDyn<f64>>() {
            let (n, d) = shape2(&name, a.shape())?;
            let ro = a.readonly();
            if ro.is_c_contiguous() {
                plans.push(Plan::Done(Held { arg: name, frames: n, features: d, buf: Frames::Borrowed(ro) }));
            } else {
                total += n * d;
                plans.push(Plan::F64(ro, name, n, d));
            }
        } else if let Ok(a) = item.cast::<PyArrayDyn<f32>>() {
            let (n, d) = shape2(&name, a.shape())?;
            total += n * d;
            plans.push(Plan::F32(a.readonly(), name, n, d));
        } else {
            plans.push(Plan::Done(frames(&item, &name)?));
        }
    }
    let mut arena: Vec<f64> = humomo_core::memory::fresh_vec(total, &format!("{arg}: a row-major float64 copy of the inputs")).map_err(CoreErr)?;
    arena.resize(total, 0.0); // touched once, here; then overwritten in parallel
    let mut spans = Vec::with_capacity(plans.len());
    let mut jobs: Vec<(Strided, &mut [f64])> = Vec::new();
    let mut rest: &mut [f64] = &mut arena;
    let mut start = 0;
    for p in &plans {
        let (src, len) = match p {
            Plan::Done(_) => (None, 0),
            Plan::F64(ro, ..) => (Some(Strided::of(view2(ro))), ro.len()),
            Plan::F32(ro, ..) => (Some(Strided::of(view2(ro))), ro.len()),
        };
        spans.push((start, len));
        start += len;
        let (head, tail) = std::mem::take(&mut rest).split_at_mut(len);
        rest = tail;
        if let Some(src) = src {
            jobs.push((src, head));
        }
    }
    // The copies are independent: spread them over rayon's threads.
    use rayon::prelude::*;
    jobs.into_par_iter().for_each(|(src, out)| src.copy_into(out));
    let arena = Rc::new(arena);
    let out = plans
        .into_iter()
        .zip(spans)
        .map(|(p, (start, len))| match p {
            Plan::Done(h) => h,
            Plan::F64(_, arg, frames, features) | Plan::F32(_, arg, frames, features) => {
                Held { arg, frames, features, buf: Frames::Shared(Rc::clone(&arena), start, len) }
            }
        })
        .collect();
    Ok(out)
}

/// A float 3-D array whose batch axis varies fastest (Fortran order, for one)
/// is copied as a whole ([`batch_inner`]) for the kernels that take the whole
/// list at once (`dtw_batch` and `keyposes_batch` copy it a group at a time on
/// their workers instead: [`LazyList`]): per sequence, each value would sit
/// on a cache line shared with its neighbours in the batch, read again for
/// every sequence, and every sequence would be one more numpy borrow of the
/// same overlapping memory (the borrow checker compares each with the others).
fn batch_fastest<'py>(obj: &Bound<'py, PyAny>, arg: &str) -> PyResult<Option<Vec<Held<'py>>>> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        return batch_inner(&a.readonly(), arg);
    }
    if let Ok(a) = obj.cast::<PyArrayDyn<f32>>() {
        return batch_inner(&a.readonly(), arg);
    }
    Ok(None)
}

/// The sequences `arg[k]` of a `(batch, frames, features)` array whose batch
/// stride is the smallest of the three (in absolute value), as one row-major
/// float64 copy; `None` for every other array (rank not 3, fewer than two
/// sequences, an empty axis, or another axis varying fastest), which the
/// per-sequence path handles as well as this one would.
fn batch_inner<'py, T: Float + numpy::Element>(ro: &numpy::PyReadonlyArrayDyn<'py, T>, arg: &str) -> PyResult<Option<Vec<Held<'py>>>> {
    let v = ro.as_array();
    if v.ndim() != 3 {
        return Ok(None);
    }
    let v = v.into_dimensionality::<numpy::ndarray::Ix3>().expect("rank checked");
    let (b, t, d) = v.dim();
    if b < 2 || t == 0 || d == 0 || !batch_varies_fastest(&v) {
        return Ok(None);
    }
    let per = t * d;
    let arena = Rc::new(copy3(v, arg)?);
    Ok(Some(
        (0..b)
            .map(|k| Held { arg: format!("{arg}[{k}]"), frames: t, features: d, buf: Frames::Shared(Rc::clone(&arena), k * per, per) })
            .collect(),
    ))
}

/// Whether the batch axis of a 3-D view has the smallest stride (absolute value).
fn batch_varies_fastest<T>(v: &numpy::ndarray::ArrayView3<'_, T>) -> bool {
    let s = v.strides();
    s[0].unsigned_abs() < s[1].unsigned_abs() && s[0].unsigned_abs() < s[2].unsigned_abs()
}

/// A row-major float64 copy of a `(batch, frames, features)` view of any strides, in
/// one buffer: a view whose batch axis varies fastest is copied as a whole
/// ([`Batch3`]); any other sequence by sequence ([`Strided`]). `arg` names the
/// input when the buffer exceeds the memory budget.
pub fn copy3<T: Float>(v: numpy::ndarray::ArrayView3<'_, T>, arg: &str) -> PyResult<Vec<f64>> {
    let (b, t, d) = v.dim();
    let (per, n) = (t * d, v.len()); // no overflow: the array holds these elements
    let mut arena: Vec<f64> = humomo_core::memory::fresh_vec(n, &format!("{arg}: a row-major float64 copy of the inputs")).map_err(CoreErr)?;
    if n == 0 {
        return Ok(arena);
    }
    use rayon::prelude::*;
    if !batch_varies_fastest(&v) {
        for item in v.outer_iter() {
            append_rows(item, &mut arena);
        }
        return Ok(arena);
    }
    let st = v.strides();
    let src = Batch3 { ptr: v.as_ptr() as *const u8, f32: T::IS_F32, t, d, s: [st[0], st[1], st[2]] };
    // Sequences in groups of at least 64 (their values for one (frame,
    // feature) are a contiguous run of the source), spread over rayon's threads,
    // written straight into the fresh buffer (no zero-filling pass first: its
    // pages are faulted in once, by the copy).
    let group = b.div_ceil(2 * rayon::current_num_threads()).max(64);
    arena.spare_capacity_mut()[..n].par_chunks_mut(group * per).enumerate().for_each(|(g, o)| src.copy_into(g * group, o));
    // SAFETY: the copy wrote every one of the b * per values (each chunk holds
    // whole sequences, and `copy_as` writes all t * d values of each).
    unsafe { arena.set_len(n) };
    Ok(arena)
}

/// The row-major float64 values of a `(batch, frames, features)` array: borrowed when it
/// is C-contiguous, else one copy ([`copy3`]). (numpy's `as_slice` also accepts a
/// Fortran-ordered array, whose memory order is not the row-major one: only C order is
/// borrowed.)
pub fn rows3<'a>(a: &'a numpy::PyReadonlyArray3<'_, f64>, arg: &str) -> PyResult<std::borrow::Cow<'a, [f64]>> {
    use numpy::PyUntypedArrayMethods;
    match a.as_slice() {
        Ok(s) if a.is_c_contiguous() => Ok(std::borrow::Cow::Borrowed(s)),
        _ => Ok(std::borrow::Cow::Owned(copy3(a.as_array(), arg)?)),
    }
}

/// A 3-D float32 / float64 view `(batch, frames, features)` as a raw pointer
/// and element strides `s`, for [`batch_inner`]. Built from a readonly borrow
/// that outlives the copy, so the memory stays valid and unchanged.
#[derive(Clone, Copy)]
pub struct Batch3 {
    ptr: *const u8,
    f32: bool,
    t: usize,
    d: usize,
    s: [isize; 3],
}

// SAFETY: see the type's comment (a plain read of a borrowed, readonly array).
unsafe impl Send for Batch3 {}
unsafe impl Sync for Batch3 {}

impl Batch3 {
    /// Write sequences `first ..` (as many as `out` holds, `t * d` values each)
    /// row-major into `out`.
    fn copy_into(&self, first: usize, out: &mut [std::mem::MaybeUninit<f64>]) {
        // SAFETY: `out` holds out.len() writable f64 slots.
        unsafe { self.copy_raw(first, out.as_mut_ptr() as *mut f64, out.len()) }
    }
    /// [`Batch3::copy_into`] over initialised memory (a reused scratch buffer).
    fn copy_into_f64(&self, first: usize, out: &mut [f64]) {
        // SAFETY: `out` holds out.len() writable f64 slots.
        unsafe { self.copy_raw(first, out.as_mut_ptr(), out.len()) }
    }
    /// # Safety
    /// `out` must be valid for `len` writes of f64; `len / (t d)` sequences from
    /// `first` must lie inside the view.
    unsafe fn copy_raw(&self, first: usize, out: *mut f64, len: usize) {
        if self.f32 {
            self.copy_as::<f32>(first, out, len)
        } else {
            self.copy_as::<f64>(first, out, len)
        }
    }
    unsafe fn copy_as<T: Float>(&self, first: usize, out: *mut f64, len: usize) {
        let (t, d, [sb, st, sf]) = (self.t, self.d, self.s);
        let per = t * d;
        let count = len / per;
        let p = self.ptr as *const T;
        // SAFETY: sequence first + k < batch (out holds whole sequences of the
        // view), frame i < t and feature j < d address an element of the
        // borrowed view; the writes stay inside `out` (k < count, i * d + j < per).
        // For one (frame, feature) the sequences' values are one run of the
        // source, each read once. Frame by frame: one frame's writes (count rows of d values) are whole
        // lines that stay in cache until the frame is done; visiting the runs
        // feature-major instead (a 2 KB source stride in Fortran order) scatters
        // writes over the whole group, which was slower (benches/strided_inputs.py).
        unsafe {
            let p = p.offset(first as isize * sb);
            let run = |i: usize, j: usize| {
                let c = p.offset(i as isize * st + j as isize * sf);
                let o = out.add(i * d + j);
                for k in 0..count {
                    o.add(k * per).write((*c.offset(k as isize * sb)).into());
                }
            };
            // The runs of one frame are a page or more apart in Fortran order:
            // the one PF runs ahead is prefetched, so each is not one memory
            // latency (and page walk) after the last.
            const PF: usize = 16;
            let prefetch = |i: usize, j: usize| {
                #[cfg(target_arch = "x86_64")]
                std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                    p.offset(i as isize * st + j as isize * sf) as *const i8,
                );
            };
            #[cfg(target_arch = "x86_64")]
            if !T::IS_F32 && sb == 1 && std::is_x86_feature_detected!("avx2") {
                // float64 with the sequences adjacent: each frame is a (count x d)
                // block whose columns (one feature of every sequence) are
                // contiguous, transposed in 4 x 4 register blocks into the
                // sequences' rows (a row stride of t * d).
                for i in 0..t {
                    transpose_avx2(p.offset(i as isize * st) as *const f64, sf, 0, count, d, out.add(i * d), per);
                }
                return;
            }
            for i in 0..t {
                for j in 0..d {
                    if j + PF < d {
                        prefetch(i, j + PF);
                    }
                    run(i, j);
                }
            }
        }
    }
}

/// A 2-D float32 / float64 view as a raw pointer and element strides, to be
/// copied on another thread. Only built from a readonly borrow that outlives
/// the copy (`frames_list` holds it), so the memory stays valid and unchanged.
#[derive(Clone, Copy)]
pub struct Strided {
    ptr: *const u8,
    f32: bool,
    n: usize,
    d: usize,
    s0: isize,
    s1: isize,
}

// SAFETY: see the type's comment: the pointee is a borrowed, readonly array
// that outlives the copy; reading it from another thread is a plain read.
unsafe impl Send for Strided {}
unsafe impl Sync for Strided {}

pub trait Float: Copy + Into<f64> + 'static {
    const IS_F32: bool;
}
impl Float for f32 {
    const IS_F32: bool = true;
}
impl Float for f64 {
    const IS_F32: bool = false;
}

impl Strided {
    pub fn of<T: Float>(a: numpy::ndarray::ArrayView2<'_, T>) -> Strided {
        let (n, d) = a.dim();
        Strided { ptr: a.as_ptr() as *const u8, f32: T::IS_F32, n, d, s0: a.strides()[0], s1: a.strides()[1] }
    }
    /// Write the `n x d` values row-major into `out` (length `n * d`).
    pub fn copy_into(&self, out: &mut [f64]) {
        assert_eq!(out.len(), self.n * self.d);
        if self.f32 {
            self.copy_as::<f32>(out)
        } else {
            self.copy_as::<f64>(out)
        }
    }
    /// [`Strided::copy_into`], checking the values as they are written: band by
    /// band of rows, each band while it is still in cache (so the finiteness
    /// check of [`Seq::new`] needs no second pass over the copy). Returns the
    /// row-major position of the first NaN or infinity (the copy stops there).
    pub fn copy_into_checked(&self, out: &mut [f64]) -> Option<usize> {
        assert_eq!(out.len(), self.n * self.d);
        if self.n == 0 || self.d == 0 {
            return None; // nothing to check; empty input is reported later
        }
        // Row-like layouts in bands of ~32 KB; column-major ones in the long
        // bands their copy streams down (see copy_as).
        let band = if self.s1.unsigned_abs() <= self.s0.unsigned_abs() || self.n == 1 { (4096 / self.d).max(1) } else { 2048 };
        for (b, o) in out.chunks_mut(band * self.d).enumerate() {
            self.rows(b * band, o.len() / self.d).copy_into(o);
            if let Some(k) = humomo_core::seq::first_non_finite(o) {
                return Some(b * band * self.d + k);
            }
        }
        None
    }
    /// Frames `first ..` of the view (as many as `rows` holds, whole frames)
    /// written row-major into `rows`, refused with [`humomo_core::Error::NonFinite`]
    /// (naming `arg`, the frame and the feature) if one is NaN or infinite: the
    /// `fill` of [`humomo_core::keyposes_filled`].
    pub fn fill_checked(&self, arg: &str, first: usize, rows: &mut [f64]) -> humomo_core::Result<()> {
        let n = rows.len() / self.d.max(1);
        self.rows(first, n).copy_into(rows);
        match humomo_core::seq::first_non_finite(rows) {
            Some(k) => Err(humomo_core::Error::NonFinite { arg: arg.into(), frame: first + k / self.d, feature: k % self.d }),
            None => Ok(()),
        }
    }
    /// [`Strided::copy_into`] spread over rayon's threads in blocks of rows
    /// (for one large array; a list is spread over its sequences instead).
    fn copy_into_par(&self, out: &mut [f64]) {
        const BLOCK: usize = 2048;
        if self.n <= BLOCK || self.d == 0 {
            return self.copy_into(out);
        }
        use rayon::prelude::*;
        out.par_chunks_mut(BLOCK * self.d).enumerate().for_each(|(b, o)| {
            self.rows(b * BLOCK, o.len() / self.d).copy_into(o);
        });
    }
    /// Rows `first .. first + n` of the view.
    pub fn rows(&self, first: usize, n: usize) -> Strided {
        assert!(first + n <= self.n, "rows within the view");
        let elem = if self.f32 { 4isize } else { 8 };
        // SAFETY: row `first` lies inside the view (asserted), so the offset
        // stays inside the borrowed array.
        let ptr = unsafe { self.ptr.offset(first as isize * self.s0 * elem) };
        Strided { ptr, n, ..*self }
    }
    /// Frames per the view.
    pub fn frames(&self) -> usize {
        self.n
    }
    /// Features per frame.
    pub fn features(&self) -> usize {
        self.d
    }
    fn copy_as<T: Float>(&self, out: &mut [f64]) {
        let (n, d, s0, s1) = (self.n, self.d, self.s0, self.s1);
        if n == 0 || d == 0 {
            return; // nothing to copy (and no rows to chunk); empty input is checked later
        }
        let p = self.ptr as *const T;
        // SAFETY: every offset i * s0 + j * s1 with i < n, j < d addresses an
        // element of the borrowed view (that is what its shape and strides
        // mean); `out` has n * d slots (asserted by the caller).
        unsafe {
            // Row by row when a row's elements are closer together than rows
            // are (C-like layouts, column slices); tiles otherwise (F-like).
            if s1.unsigned_abs() <= s0.unsigned_abs() || n == 1 {
                #[cfg(target_arch = "x86_64")]
                if !T::IS_F32 && s1 == 2 && d > 4 && std::is_x86_feature_detected!("avx2") {
                    // every other float64 of each row (a `[..., ::2]` view): pairs
                    // of registers deinterleaved with AVX2 shuffles.
                    for (i, row) in out.chunks_exact_mut(d).enumerate() {
                        every_other_avx2(p.offset(i as isize * s0) as *const f64, row);
                    }
                    return;
                }
                for (i, row) in out.chunks_exact_mut(d).enumerate() {
                    let r = p.offset(i as isize * s0);
                    if s1 == 1 {
                        // rows with unit stride (a row slice, float32): a plain,
                        // vectorised conversion of the run.
                        for (o, v) in row.iter_mut().zip(std::slice::from_raw_parts(r, d)) {
                            *o = (*v).into();
                        }
                    } else {
                        for (j, o) in row.iter_mut().enumerate() {
                            *o = (*r.offset(j as isize * s1)).into();
                        }
                    }
                }
            } else {
                // Column-major-like: eight columns at a time, down a band of
                // rows. The eight reads each stream along their column (long
                // runs, which the prefetcher follows, unlike the short runs of
                // the former 64-row tiles; benches/strided_inputs.py), and every
                // row gets eight consecutive writes. Bands of ROWS bound the
                // output touched per pass for very long views.
                const W: usize = 8;
                const ROWS: usize = 2048;
                #[cfg(target_arch = "x86_64")]
                if !T::IS_F32 && s0 == 1 && std::is_x86_feature_detected!("avx2") {
                    // float64 columns with unit stride: 4 x 4 blocks transposed in
                    // registers (the stores of a row are then 8 values wide, too).
                    for i0 in (0..n).step_by(ROWS) {
                        let i1 = (i0 + ROWS).min(n);
                        transpose_avx2(p as *const f64, s1, i0, i1, d, out.as_mut_ptr(), d);
                    }
                    return;
                }
                for i0 in (0..n).step_by(ROWS) {
                    let i1 = (i0 + ROWS).min(n);
                    let mut j0 = 0;
                    while j0 < d {
                        let w = W.min(d - j0);
                        let c = p.offset(j0 as isize * s1);
                        if w == W {
                            for i in i0..i1 {
                                let r = c.offset(i as isize * s0);
                                let o = out.as_mut_ptr().add(i * d + j0);
                                for k in 0..W {
                                    *o.add(k) = (*r.offset(k as isize * s1)).into();
                                }
                            }
                        } else {
                            for i in i0..i1 {
                                let r = c.offset(i as isize * s0);
                                for k in 0..w {
                                    *out.get_unchecked_mut(i * d + j0 + k) = (*r.offset(k as isize * s1)).into();
                                }
                            }
                        }
                        j0 += w;
                    }
                }
            }
        }
    }
}

/// `out[j] = r[2 j]` for `j < out.len()`: 4 values at a time from two loads of
/// 4 (`unpacklo` takes elements 0 and 2 of each, a lane permute orders them),
/// the last ones one by one. A load of 8 starting at `2 j` reads up to `r[2 j +
/// 7]`, which lies before `r[2 (j + 4)]`; the loop runs while that element
/// belongs to the view (`j + 4 < out.len()`), so nothing outside it is read.
///
/// # Safety
/// AVX2 must be available; `r[2 j]` must be an element of the borrowed view for
/// every `j < out.len()` (and the view's memory contiguous between them).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn every_other_avx2(r: *const f64, out: &mut [f64]) {
    use std::arch::x86_64::*;
    let d = out.len();
    let o = out.as_mut_ptr();
    let mut j = 0;
    while j + 4 < d {
        let a = _mm256_loadu_pd(r.add(2 * j));
        let b = _mm256_loadu_pd(r.add(2 * j + 4));
        // unpacklo: (a0, b0, a2, b2); the permute (0, 2, 1, 3): (a0, a2, b0, b2).
        let v = _mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_unpacklo_pd(a, b));
        _mm256_storeu_pd(o.add(j), v);
        j += 4;
    }
    while j < d {
        *o.add(j) = *r.add(2 * j);
        j += 1;
    }
}

/// Rows `i0 .. i1` of a float64 view whose columns are contiguous (element
/// `(i, j)` at `p + i + j * s1`) written row-major into `o` (element `(i, j)` at
/// `o + i * os + j`: `os = d` for a packed copy, more for one block of a longer
/// row): 8 columns at a time, in 4 x 4 blocks transposed with AVX2 shuffles;
/// the ragged edges element by element.
///
/// # Safety
/// AVX2 must be available; every `(i, j)` with `i < i1`, `j < d` must address an
/// element of the borrowed view, and `o + i * os + j` a writable f64 slot.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn transpose_avx2(p: *const f64, s1: isize, i0: usize, i1: usize, d: usize, o: *mut f64, os: usize) {
    use std::arch::x86_64::*;
    let at = |i: usize, j: usize| p.offset(i as isize + j as isize * s1);
    let ib = i0 + (i1 - i0) / 4 * 4;
    let jb = d / 4 * 4;
    let mut j = 0;
    while j < jb {
        let w = if j + 8 <= jb { 8 } else { 4 };
        let mut i = i0;
        while i < ib {
            let mut k = 0;
            while k < w {
                let c0 = _mm256_loadu_pd(at(i, j + k));
                let c1 = _mm256_loadu_pd(at(i, j + k + 1));
                let c2 = _mm256_loadu_pd(at(i, j + k + 2));
                let c3 = _mm256_loadu_pd(at(i, j + k + 3));
                let (t0, t1) = (_mm256_unpacklo_pd(c0, c1), _mm256_unpackhi_pd(c0, c1));
                let (t2, t3) = (_mm256_unpacklo_pd(c2, c3), _mm256_unpackhi_pd(c2, c3));
                let r = o.add(i * os + j + k);
                _mm256_storeu_pd(r, _mm256_permute2f128_pd(t0, t2, 0x20));
                _mm256_storeu_pd(r.add(os), _mm256_permute2f128_pd(t1, t3, 0x20));
                _mm256_storeu_pd(r.add(2 * os), _mm256_permute2f128_pd(t0, t2, 0x31));
                _mm256_storeu_pd(r.add(3 * os), _mm256_permute2f128_pd(t1, t3, 0x31));
                k += 4;
            }
            i += 4;
        }
        for i in ib..i1 {
            for k in 0..w {
                *o.add(i * os + j + k) = *at(i, j + k);
            }
        }
        j += w;
    }
    for j in jb..d {
        for i in i0..i1 {
            *o.add(i * os + j) = *at(i, j);
        }
    }
}

/// A list of sequences whose copies (strided float64, float32) are made
/// lazily, one sequence at a time on the worker thread that uses it, into
/// that thread's [`Scratch`]: the copy is then still in cache when the kernel
/// reads it, so a strided batch costs about what a contiguous one does. A 3-D
/// batch whose batch axis varies fastest (Fortran order) is copied a group of
/// sequences at a time instead (the group's values for one (frame, feature)
/// share a cache line of the source, read once for all of them).
pub struct LazyList<'py> {
    items: Vec<(Held<'py>, Option<Strided>)>,
    grouped: Option<Grouped<'py>>,
}

/// A 3-D batch whose batch axis varies fastest, borrowed (`_keep`) for lazy
/// group copies.
struct Grouped<'py> {
    _keep: Frames<'py>,
    src: Batch3,
    names: Vec<String>,
    group: usize,
}

/// A worker's buffer for [`LazyItem::with_seq`]: the last copy, and which
/// group of a grouped batch it holds (source address, group index). Its
/// memory comes from, and goes back to, a small per-thread pool: rayon makes
/// a scratch per job, and a fresh buffer per job would be faulted in page by
/// page every time (benches/strided_inputs.py).
pub struct Scratch {
    buf: Vec<f64>,
    group: Option<(usize, usize)>,
}

/// Buffers kept per thread for the next [`Scratch`], and the largest one kept.
const POOL_BUFFERS: usize = 4;
const POOL_KEEP_BYTES: usize = 16 << 20;

thread_local! {
    static POOL: std::cell::RefCell<Vec<Vec<f64>>> = const { std::cell::RefCell::new(Vec::new()) };
}

impl Default for Scratch {
    fn default() -> Self {
        let buf = POOL.with(|p| p.borrow_mut().pop()).unwrap_or_default();
        Scratch { buf, group: None }
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let buf = std::mem::take(&mut self.buf);
        if buf.capacity() > 0 && buf.capacity() * 8 <= POOL_KEEP_BYTES {
            POOL.with(|p| {
                let mut p = p.borrow_mut();
                if p.len() < POOL_BUFFERS {
                    p.push(buf);
                }
            });
        }
    }
}

impl Scratch {
    /// The first `need` values of the buffer, grown (checked against the memory
    /// budget, zero-filled once) when it is shorter; its contents are stale.
    pub fn take(&mut self, need: usize, what: &str) -> humomo_core::Result<&mut [f64]> {
        self.group = None;
        if self.buf.len() < need {
            self.buf = humomo_core::memory::try_filled(need, 0.0, what)?;
        }
        Ok(&mut self.buf[..need])
    }
}

/// One sequence of a [`LazyList`], shareable across threads.
pub enum LazyItem<'a> {
    Slice { arg: &'a str, data: &'a [f64], frames: usize, features: usize },
    Copy { arg: &'a str, src: &'a Strided },
    /// Sequence `k` of a grouped batch of `batch` sequences, copied with its
    /// group (sequences `k / group * group ..`, `group` of them or the rest).
    Grouped { arg: &'a str, src: &'a Batch3, k: usize, batch: usize, group: usize },
}

impl LazyItem<'_> {
    /// A strided item whose rows are copied a row at a time (a row's elements
    /// closer together than rows are: column slices, float32), with its name,
    /// for a kernel that fills its own copy in short blocks of rows
    /// ([`Strided::fill_checked`]); `None` for every other item (column-major
    /// views are copied in long bands, which short blocks would break up).
    pub fn row_strided(&self) -> Option<(&str, &Strided)> {
        match self {
            LazyItem::Copy { arg, src } if src.s1.unsigned_abs() <= src.s0.unsigned_abs() || src.n == 1 => Some((arg, src)),
            _ => None,
        }
    }
    /// Features per frame.
    pub fn features(&self) -> usize {
        match self {
            LazyItem::Slice { features, .. } => *features,
            LazyItem::Copy { src, .. } => src.d,
            LazyItem::Grouped { src, .. } => src.d,
        }
    }
    /// Run `f` on the validated view of this sequence (copied into `scratch`
    /// first if it must be; a grouped item reuses its group's copy when the
    /// scratch still holds it, which is the case for consecutive items on one
    /// worker).
    pub fn with_seq<R>(&self, scratch: &mut Scratch, f: impl FnOnce(&Seq) -> humomo_core::Result<R>) -> humomo_core::Result<R> {
        match self {
            LazyItem::Slice { arg, data, frames, features } => f(&Seq::new(arg, data, *frames, *features)?),
            LazyItem::Copy { arg, src } => {
                // The scratch only grows: the copy overwrites the first n * d
                // values, so there is no per-sequence fill pass.
                let buf = scratch.take(src.n * src.d, &format!("{arg}: a row-major float64 copy"))?;
                if let Some(k) = src.copy_into_checked(buf) {
                    return Err(humomo_core::Error::NonFinite { arg: arg.to_string(), frame: k / src.d, feature: k % src.d });
                }
                f(&Seq::new_finite(arg, buf, src.n, src.d)?)
            }
            LazyItem::Grouped { arg, src, k, batch, group } => {
                let per = src.t * src.d;
                let (g, first) = (k / group, k / group * group);
                let key = (src.ptr as usize, g);
                if scratch.group != Some(key) {
                    let count = (*group).min(batch - first);
                    src.copy_into_f64(first, scratch.take(count * per, &format!("{arg}: a row-major float64 copy of its group"))?);
                    scratch.group = Some(key);
                }
                let off = (k - first) * per;
                // The finiteness check reads the sequence from cache (it was just copied).
                f(&Seq::new(arg, &scratch.buf[off..off + per], src.t, src.d)?)
            }
        }
    }
}

impl<'py> LazyList<'py> {
    /// How many consecutive items a worker should take at a time: a grouped
    /// batch's group (so that one copy serves the whole group), else 1.
    pub fn chunk(&self) -> usize {
        self.grouped.as_ref().map_or(1, |g| g.group)
    }
    pub fn items(&self) -> Vec<LazyItem<'_>> {
        if let Some(gr) = &self.grouped {
            let batch = gr.names.len();
            return gr
                .names
                .iter()
                .enumerate()
                .map(|(k, arg)| LazyItem::Grouped { arg, src: &gr.src, k, batch, group: gr.group })
                .collect();
        }
        self.items
            .iter()
            .map(|(h, s)| match s {
                Some(src) => LazyItem::Copy { arg: &h.arg, src },
                None => LazyItem::Slice { arg: &h.arg, data: h.data(), frames: h.frames, features: h.features },
            })
            .collect()
    }
}

/// A float 3-D array whose batch axis varies fastest, borrowed for group copies
/// ([`LazyList`]); `None` for any other input (as [`batch_fastest`]).
fn grouped<'py>(obj: &Bound<'py, PyAny>, arg: &str) -> Option<Grouped<'py>> {
    fn of<T: Float + numpy::Element>(ro: &numpy::PyReadonlyArrayDyn<'_, T>) -> Option<(Batch3, usize)> {
        let v = ro.as_array().into_dimensionality::<numpy::ndarray::Ix3>().ok()?;
        let (b, t, d) = v.dim();
        if b < 2 || t == 0 || d == 0 || !batch_varies_fastest(&v) {
            return None;
        }
        let st = v.strides();
        Some((Batch3 { ptr: v.as_ptr() as *const u8, f32: T::IS_F32, t, d, s: [st[0], st[1], st[2]] }, b))
    }
    // Eight cache lines of the batch axis (64 float64 / 128 float32 values: runs
    // of 512 bytes, which the prefetcher follows and which amortise a page walk
    // over 8 lines; one line a run was 1.3x slower), fewer when a group's copy
    // would pass 16 MB.
    let group = |line: usize, per: usize| (8 * line).min((16 << 20) / (8 * per)).max(1);
    let names = |b: usize| (0..b).map(|k| format!("{arg}[{k}]")).collect();
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        let ro = a.readonly();
        let (src, b) = of(&ro)?;
        let group = group(8, src.t * src.d);
        return Some(Grouped { _keep: Frames::Kept64(ro), src, names: names(b), group });
    }
    if let Ok(a) = obj.cast::<PyArrayDyn<f32>>() {
        let ro = a.readonly();
        let (src, b) = of(&ro)?;
        let group = group(16, src.t * src.d);
        return Some(Grouped { _keep: Frames::Kept32(ro), src, names: names(b), group });
    }
    None
}

/// Like [`frames_list`], but float arrays that need a copy are copied later,
/// per sequence (or per group of a 3-D batch), by [`LazyItem::with_seq`].
pub fn frames_list_lazy<'py>(obj: &Bound<'py, PyAny>, arg: &str) -> PyResult<LazyList<'py>> {
    if let Some(gr) = grouped(obj, arg) {
        return Ok(LazyList { items: Vec::new(), grouped: Some(gr) });
    }
    let it = list_iter(obj, arg)?;
    let mut items = Vec::new();
    for (k, item) in it.enumerate() {
        let item = item?;
        let name = format!("{arg}[{k}]");
        let lazy = |h: Held<'py>, s: Strided| (h, Some(s));
        if let Ok(a) = item.cast::<PyArrayDyn<f64>>() {
            let (n, d) = shape2(&name, a.shape())?;
            let ro = a.readonly();
            if ro.is_c_contiguous() {
                items.push((Held { arg: name, frames: n, features: d, buf: Frames::Borrowed(ro) }, None));
            } else {
                let src = Strided::of(view2(&ro));
                items.push(lazy(Held { arg: name, frames: n, features: d, buf: Frames::Kept64(ro) }, src));
            }
        } else if let Ok(a) = item.cast::<PyArrayDyn<f32>>() {
            let (n, d) = shape2(&name, a.shape())?;
            let ro = a.readonly();
            let src = Strided::of(view2(&ro));
            items.push(lazy(Held { arg: name, frames: n, features: d, buf: Frames::Kept32(ro) }, src));
        } else {
            items.push((frames(&item, &name)?, None));
        }
    }
    Ok(LazyList { items, grouped: None })
}

/// Validated views of a list of buffers.
pub fn seqs<'a>(held: &'a [Held<'_>]) -> PyResult<Vec<Seq<'a>>> {
    held.iter().map(|h| h.seq()).collect()
}

/// A Sakoe-Chiba radius from Python: `None` or an integer >= 0.
pub fn band(band: Option<i64>) -> PyResult<Option<usize>> {
    match band {
        None => Ok(None),
        Some(r) if r >= 0 => Ok(Some(r as usize)),
        Some(r) => Err(PyValueError::new_err(format!("band: must be None or an integer >= 0, got {r}"))),
    }
}
