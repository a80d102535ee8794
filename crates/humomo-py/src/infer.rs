//! Bindings of `humomo_infer`: ONNX motion predictors run by ONNX Runtime from Rust.
//! [`register`] adds `OnnxPredictor` and `onnxruntime_library` to `_core`;
//! `humomo.predict` wraps them.

use std::path::PathBuf;
use std::sync::Arc;

use numpy::ndarray::{Ix3, Ix4};
use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyFileNotFoundError, PyImportError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use humomo_infer as hi;

/// An inference error on its way to Python.
struct InferErr(hi::Error);

impl From<InferErr> for PyErr {
    fn from(e: InferErr) -> PyErr {
        let msg = e.0.to_string();
        match e.0 {
            hi::Error::LibraryNotFound { .. } | hi::Error::LibraryLoad { .. } => PyImportError::new_err(msg),
            hi::Error::ModelNotFound(_) => PyFileNotFoundError::new_err(msg),
            hi::Error::Runtime { .. } => PyRuntimeError::new_err(msg),
            _ => PyValueError::new_err(msg),
        }
    }
}

/// Folders of the running interpreter where the `onnxruntime` wheel may be: the package
/// itself (found without importing it), then `sys.path`, site-packages and the prefixes.
fn library_hints(py: Python<'_>) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = Vec::new();
    let mut push = |p: PathBuf| {
        if !p.as_os_str().is_empty() && !out.contains(&p) {
            out.push(p);
        }
    };
    let spec = PyModule::import(py, "importlib.util").and_then(|u| u.call_method1("find_spec", ("onnxruntime",)));
    if let Ok(spec) = spec {
        if let Ok(locs) = spec.getattr("submodule_search_locations").and_then(|l| l.extract::<Vec<String>>()) {
            locs.into_iter().for_each(|l| push(l.into()));
        }
    }
    if let Ok(sys) = PyModule::import(py, "sys") {
        if let Ok(path) = sys.getattr("path").and_then(|p| p.extract::<Vec<String>>()) {
            path.into_iter().for_each(|l| push(l.into()));
        }
        if let Ok(site) = PyModule::import(py, "site") {
            if let Ok(sp) = site.call_method0("getsitepackages").and_then(|p| p.extract::<Vec<String>>()) {
                sp.into_iter().for_each(|l| push(l.into()));
            }
        }
        for attr in ["prefix", "exec_prefix", "base_prefix"] {
            if let Ok(p) = sys.getattr(attr).and_then(|p| p.extract::<String>()) {
                push(p.into());
            }
        }
    }
    out
}

/// Load ONNX Runtime (once per process) and return the library file in use. With `path`,
/// load that file; without, discover it: `ORT_DYLIB_PATH`, this interpreter's `onnxruntime`
/// package, then the virtualenvs and `python3` on PATH. ImportError when none is found.
#[pyfunction]
#[pyo3(signature = (path=None))]
fn onnxruntime_library(py: Python<'_>, path: Option<PathBuf>) -> PyResult<String> {
    let loaded = match path {
        Some(p) => py.detach(|| hi::runtime::init_from(p)),
        None => {
            let hints = library_hints(py);
            py.detach(|| hi::runtime::init(&hints))
        }
    }
    .map_err(InferErr)?;
    Ok(loaded.display().to_string())
}

/// `obj` as a float32 numpy array (a view when it is one, else `numpy.asarray(obj, float32)`).
fn f32_array<'py>(py: Python<'py>, obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
    if let Ok(a) = obj.cast::<PyArrayDyn<f32>>() {
        return Ok(a.clone());
    }
    let np = PyModule::import(py, "numpy")?;
    let conv = np
        .call_method1("asarray", (obj, "float32"))
        .map_err(|e| PyTypeError::new_err(format!("{what}: expected a numeric array of poses: {e}")))?;
    conv.cast_into::<PyArrayDyn<f32>>().map_err(|_| PyTypeError::new_err(format!("{what}: expected a numeric array of poses")))
}

/// Session options: `intra_threads`, and where to look for ONNX Runtime while it is not loaded yet.
fn model_options(py: Python<'_>, intra_threads: usize) -> hi::ModelOptions {
    let hints = if hi::runtime::loaded_library().is_none() { library_hints(py) } else { Vec::new() };
    hi::ModelOptions { intra_threads, library_hints: hints, ..Default::default() }
}

/// A model's ONNX metadata_props as a dict of strings.
fn metadata_dict<'py>(py: Python<'py>, model: &hi::Model) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in model.metadata() {
        d.set_item(k, v)?;
    }
    Ok(d)
}

/// A motion predictor exported to ONNX (input `past` (B, T_in, J*3), output `future`
/// (B, T_out, J*3), mm, metadata `humomo.*`), run by ONNX Runtime from Rust.
#[pyclass(name = "OnnxPredictor", module = "humomo._core", frozen)]
struct OnnxPredictor {
    inner: Arc<hi::Predictor>,
}

#[pymethods]
impl OnnxPredictor {
    /// Load the model at `path`; `intra_threads` threads per operator (1: no thread pool).
    #[new]
    #[pyo3(signature = (path, *, intra_threads=1))]
    fn new(py: Python<'_>, path: PathBuf, intra_threads: usize) -> PyResult<Self> {
        let opts = model_options(py, intra_threads);
        let p = py.detach(|| hi::Predictor::load(&path, &opts)).map_err(InferErr)?;
        Ok(OnnxPredictor { inner: Arc::new(p) })
    }

    /// `humomo.name` from the metadata, else the file stem.
    #[getter]
    fn name(&self) -> String {
        self.inner.info().name.clone()
    }

    /// Past frames one model call reads (T_in).
    #[getter]
    fn input_frames(&self) -> usize {
        self.inner.info().input_frames
    }

    /// Future frames one model call returns (T_out).
    #[getter]
    fn output_frames(&self) -> usize {
        self.inner.info().output_frames
    }

    /// Joints per pose (J).
    #[getter]
    fn joints(&self) -> usize {
        self.inner.info().joints
    }

    /// The model file.
    #[getter]
    fn path(&self) -> String {
        self.inner.model().path().display().to_string()
    }

    /// Intra-op threads of the session.
    #[getter]
    fn intra_threads(&self) -> usize {
        self.inner.model().intra_threads()
    }

    /// The model's ONNX metadata_props as a dict of strings.
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        metadata_dict(py, self.inner.model())
    }

    /// Predict `horizon` frames after `past`, (T, J, 3) or (B, T, J, 3) poses in mm (float32,
    /// or anything numpy converts; only the last T_in frames are used). Returns float32
    /// (horizon, J, 3) or (B, horizon, J, 3), rolled out autoregressively beyond T_out.
    /// The GIL is released while the model runs.
    #[pyo3(signature = (past, horizon))]
    fn predict<'py>(&self, py: Python<'py>, past: &Bound<'py, PyAny>, horizon: i64) -> PyResult<Bound<'py, PyAny>> {
        if horizon < 1 {
            return Err(PyValueError::new_err(format!("horizon: must be an integer >= 1, got {horizon}")));
        }
        let horizon = horizon as usize;
        let arr = f32_array(py, past, "past")?;
        let ro = arr.readonly();
        let view = ro.as_array();
        let inner = &self.inner;
        match ro.ndim() {
            3 => {
                let v = view.into_dimensionality::<Ix3>().expect("ndim checked");
                let out = py.detach(|| inner.predict_one(v, horizon)).map_err(InferErr)?;
                Ok(out.into_pyarray(py).into_any())
            }
            4 => {
                let v = view.into_dimensionality::<Ix4>().expect("ndim checked");
                let out = py.detach(|| inner.predict(v, horizon)).map_err(InferErr)?;
                Ok(out.into_pyarray(py).into_any())
            }
            n => Err(PyValueError::new_err(format!(
                "past: expected poses of shape (frames, joints, 3) or (batch, frames, joints, 3), got {n}-D with shape {:?}",
                ro.shape()
            ))),
        }
    }

    fn __repr__(&self) -> String {
        let i = self.inner.info();
        format!(
            "OnnxPredictor(name={:?}, input_frames={}, output_frames={}, joints={}, path={:?})",
            i.name,
            i.input_frames,
            i.output_frames,
            i.joints,
            self.inner.model().path().display().to_string()
        )
    }
}

/// An exercise-feedback model exported to ONNX (`humomo.export.export_feedback_onnx`), run by
/// ONNX Runtime from Rust with the time DCT done in Rust (`humomo_infer::feedback`).
#[pyclass(name = "OnnxFeedback", module = "humomo._core", frozen)]
struct OnnxFeedback {
    inner: Arc<hi::FeedbackModel>,
}

#[pymethods]
impl OnnxFeedback {
    /// Load the model at `path`; `intra_threads` threads per operator (1: no thread pool).
    #[new]
    #[pyo3(signature = (path, *, intra_threads=1))]
    fn new(py: Python<'_>, path: PathBuf, intra_threads: usize) -> PyResult<Self> {
        let opts = model_options(py, intra_threads);
        let m = py.detach(|| hi::FeedbackModel::load(&path, &opts)).map_err(InferErr)?;
        Ok(OnnxFeedback { inner: Arc::new(m) })
    }

    /// `humomo.name` from the metadata, else the file stem.
    #[getter]
    fn name(&self) -> String {
        self.inner.info().name.clone()
    }

    /// Joints per pose (J).
    #[getter]
    fn joints(&self) -> usize {
        self.inner.info().joints
    }

    /// The class names, in class order.
    #[getter]
    fn class_names(&self) -> Vec<String> {
        self.inner.info().class_names.clone()
    }

    /// Time-DCT coefficients the network reads.
    #[getter]
    fn dct_n(&self) -> usize {
        self.inner.info().dct_n
    }

    /// Shortest repetition accepted (frames).
    #[getter]
    fn min_frames(&self) -> usize {
        self.inner.info().min_frames
    }

    /// Frame rate the model was trained at (frames per second).
    #[getter]
    fn fps(&self) -> f64 {
        self.inner.info().fps
    }

    /// The joint layout the model reads (`kinect`: UI-PRMD's 22 joints).
    #[getter]
    fn skeleton(&self) -> String {
        self.inner.info().skeleton.clone()
    }

    /// The model file.
    #[getter]
    fn path(&self) -> String {
        self.inner.model().path().display().to_string()
    }

    /// The model's ONNX metadata_props as a dict of strings.
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        metadata_dict(py, self.inner.model())
    }

    /// Classify and correct one preprocessed repetition `positions (T, J, 3)` mm (float32, or
    /// anything numpy converts). Returns `(log_probs (C,) float32, predicted, fed, corrected
    /// (T, J, 3) float32 mm)`. The GIL is released while the model runs.
    fn assess<'py>(&self, py: Python<'py>, positions: &Bound<'py, PyAny>) -> PyResult<(Bound<'py, PyAny>, usize, usize, Bound<'py, PyAny>)> {
        let arr = f32_array(py, positions, "positions")?;
        let ro = arr.readonly();
        if ro.ndim() != 3 {
            return Err(PyValueError::new_err(format!(
                "positions: expected one repetition of shape (frames, joints, 3), got {}-D with shape {:?}",
                ro.ndim(),
                ro.shape()
            )));
        }
        let view = ro.as_array().into_dimensionality::<Ix3>().expect("ndim checked");
        let inner = &self.inner;
        let a = py.detach(|| inner.assess(view)).map_err(InferErr)?;
        let lp = numpy::ndarray::Array1::from(a.log_probs).into_pyarray(py).into_any();
        Ok((lp, a.predicted, a.fed, a.corrected.into_pyarray(py).into_any()))
    }

    fn __repr__(&self) -> String {
        let i = self.inner.info();
        format!(
            "OnnxFeedback(name={:?}, joints={}, classes={}, dct_n={}, path={:?})",
            i.name,
            i.joints,
            i.classes,
            i.dct_n,
            self.inner.model().path().display().to_string()
        )
    }
}

/// A keypose long-term model exported to ONNX (one KP-GRU step, `humomo.task` =
/// `keypose-sampler`): the tokens of a past and many sampled futures, run from Rust.
#[pyclass(name = "OnnxKeyposeSampler", module = "humomo._core", frozen)]
struct OnnxKeyposeSampler {
    inner: Arc<hi::KeyposeSampler>,
}

fn observed_dict<'py>(py: Python<'py>, o: &hi::Observed, k: usize) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = o.labels.len();
    d.set_item("labels", numpy::ndarray::Array1::from(o.labels.iter().map(|&v| v as i64).collect::<Vec<_>>()).into_pyarray(py))?;
    d.set_item("durations", numpy::ndarray::Array1::from(o.durations.iter().map(|&v| v as i64).collect::<Vec<_>>()).into_pyarray(py))?;
    d.set_item("frames", numpy::ndarray::Array1::from(o.frames.iter().map(|&v| v as i64).collect::<Vec<_>>()).into_pyarray(py))?;
    let dist = numpy::ndarray::Array2::from_shape_vec((n, k), o.distributions.clone()).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    d.set_item("distributions", dist.into_pyarray(py))?;
    d.set_item("last_pose", numpy::ndarray::Array1::from(o.last_pose.clone()).into_pyarray(py))?;
    d.set_item("padded", o.padded)?;
    Ok(d)
}

#[pymethods]
impl OnnxKeyposeSampler {
    /// Load the model at `path`; `intra_threads` threads per operator (1: no thread pool).
    #[new]
    #[pyo3(signature = (path, *, intra_threads=1))]
    fn new(py: Python<'_>, path: PathBuf, intra_threads: usize) -> PyResult<Self> {
        let opts = model_options(py, intra_threads);
        let m = py.detach(|| hi::KeyposeSampler::load(&path, &opts)).map_err(InferErr)?;
        Ok(OnnxKeyposeSampler { inner: Arc::new(m) })
    }

    /// The model's settings: name, dataset, clusters, hidden, layers, dims, joints,
    /// skeleton_joints, fps, threshold, tokens, token_step (naive schemes), token_temperature,
    /// observed, duration_frames, synth_frames.
    #[getter]
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let i = self.inner.info();
        let d = PyDict::new(py);
        d.set_item("name", &i.name)?;
        d.set_item("dataset", &i.dataset)?;
        d.set_item("clusters", i.clusters)?;
        d.set_item("hidden", i.hidden)?;
        d.set_item("layers", i.layers)?;
        d.set_item("dims", i.dims)?;
        d.set_item("joints", i.joints.clone())?;
        d.set_item("skeleton_joints", i.skeleton_joints)?;
        d.set_item("fps", i.fps)?;
        d.set_item("threshold", i.threshold)?;
        d.set_item("tokens", i.tokens.name())?;
        if let hi::TokenScheme::Naive { step } | hi::TokenScheme::NaivePruned { step } = i.tokens {
            d.set_item("token_step", step)?;
        }
        d.set_item("token_temperature", i.token_temperature)?;
        d.set_item("observed", i.observed)?;
        d.set_item("duration_frames", i.duration_frames.to_vec())?;
        d.set_item("synth_frames", i.synth_frames.to_vec())?;
        Ok(d)
    }

    /// The cluster centres `(K, D)` float64, mm.
    #[getter]
    fn centres<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let i = self.inner.info();
        let a = numpy::ndarray::Array2::from_shape_vec((i.clusters, i.dims), self.inner.centres().to_vec())
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(a.into_pyarray(py).into_any())
    }

    /// The model file.
    #[getter]
    fn path(&self) -> String {
        self.inner.model().path().display().to_string()
    }

    /// The model's ONNX metadata_props as a dict of strings.
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        metadata_dict(py, self.inner.model())
    }

    /// The tokens of `past` `(frames, features)` mm (full-skeleton positions flattened, or pose
    /// vectors): a dict of labels, durations, frames, distributions `(observed, K)`, last_pose,
    /// padded.
    fn observe<'py>(&self, py: Python<'py>, past: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        let held = crate::convert::frames(past, "past")?;
        let (t, f) = (held.frames, held.features);
        let data = held.data();
        let inner = &self.inner;
        let o = py.detach(|| inner.observe(data, t, f)).map_err(InferErr)?;
        observed_dict(py, &o, inner.info().clusters)
    }

    /// Sample `n` futures of `frames` frames after `past` (as [`observe`]). Returns a dict:
    /// poses `(n, frames, D)` float32 mm, labels / classes / durations (lists of int64 arrays, one
    /// per sample), uniforms (list of `(m, 2)` float64 arrays), observed (the tokens' dict). The
    /// GIL is released while it runs.
    #[pyo3(signature = (past, *, n, frames, temperature, seed))]
    fn sample<'py>(&self, py: Python<'py>, past: &Bound<'py, PyAny>, n: usize, frames: usize, temperature: f64, seed: u64) -> PyResult<Bound<'py, PyDict>> {
        let held = crate::convert::frames(past, "past")?;
        let (t, f) = (held.frames, held.features);
        let data = held.data();
        let inner = &self.inner;
        let opts = hi::SampleOptions { samples: n, frames, temperature, seed };
        let (o, fut) = py
            .detach(|| -> hi::Result<(hi::Observed, hi::Futures)> {
                let o = inner.observe(data, t, f)?;
                let fut = inner.sample(&o, &opts)?;
                Ok((o, fut))
            })
            .map_err(InferErr)?;
        let d = PyDict::new(py);
        let poses = numpy::ndarray::Array3::from_shape_vec((fut.samples, fut.frames, fut.dims), fut.poses)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        d.set_item("poses", poses.into_pyarray(py))?;
        let ints = |v: &Vec<Vec<usize>>| -> Vec<Bound<'py, PyAny>> {
            v.iter().map(|s| numpy::ndarray::Array1::from(s.iter().map(|&x| x as i64).collect::<Vec<_>>()).into_pyarray(py).into_any()).collect()
        };
        d.set_item("labels", ints(&fut.labels))?;
        d.set_item("classes", ints(&fut.classes))?;
        d.set_item("durations", ints(&fut.durations))?;
        let unis: Vec<Bound<'py, PyAny>> = fut
            .uniforms
            .iter()
            .map(|s| {
                let flat: Vec<f64> = s.iter().flat_map(|p| p.iter().copied()).collect();
                numpy::ndarray::Array2::from_shape_vec((s.len(), 2), flat).expect("m x 2").into_pyarray(py).into_any()
            })
            .collect();
        d.set_item("uniforms", unis)?;
        d.set_item("observed", observed_dict(py, &o, inner.info().clusters)?)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let i = self.inner.info();
        format!(
            "OnnxKeyposeSampler(name={:?}, dataset={:?}, clusters={}, hidden={}, path={:?})",
            i.name,
            i.dataset,
            i.clusters,
            i.hidden,
            self.inner.model().path().display().to_string()
        )
    }
}

/// The GCN refiner of keypose futures exported to ONNX (`humomo.task` = `keypose-refiner`), run
/// from Rust: piecewise-linear futures in, refined futures out.
#[pyclass(name = "OnnxKeyposeRefiner", module = "humomo._core", frozen)]
struct OnnxKeyposeRefiner {
    inner: Arc<hi::KeyposeRefiner>,
}

#[pymethods]
impl OnnxKeyposeRefiner {
    /// Load the refiner at `path`; `intra_threads` threads per operator (1: no thread pool).
    #[new]
    #[pyo3(signature = (path, *, intra_threads=1))]
    fn new(py: Python<'_>, path: PathBuf, intra_threads: usize) -> PyResult<Self> {
        let opts = model_options(py, intra_threads);
        let m = py.detach(|| hi::KeyposeRefiner::load(&path, &opts)).map_err(InferErr)?;
        Ok(OnnxKeyposeRefiner { inner: Arc::new(m) })
    }

    /// name, dataset, frames (the window, start pose included), dims.
    #[getter]
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let i = self.inner.info();
        let d = PyDict::new(py);
        d.set_item("name", &i.name)?;
        d.set_item("dataset", &i.dataset)?;
        d.set_item("frames", i.frames)?;
        d.set_item("dims", i.dims)?;
        Ok(d)
    }

    /// The model file.
    #[getter]
    fn path(&self) -> String {
        self.inner.model().path().display().to_string()
    }

    /// The model's ONNX metadata_props as a dict of strings.
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        metadata_dict(py, self.inner.model())
    }

    /// Refine `poses (n, frames, D)` float32 (the frames after `last_pose (D,)` float64, mm): a
    /// new float32 array of the same shape. The GIL is released while it runs.
    fn refine<'py>(&self, py: Python<'py>, poses: &Bound<'py, PyAny>, last_pose: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let arr: numpy::PyReadonlyArray3<'py, f32> =
            poses.extract().map_err(|_| PyTypeError::new_err("poses: expected a float32 array (n, frames, D)"))?;
        let start: numpy::PyReadonlyArray1<'py, f64> =
            last_pose.extract().map_err(|_| PyTypeError::new_err("last_pose: expected a float64 array (D,)"))?;
        let (n, frames, d) = {
            let s = arr.shape();
            (s[0], s[1], s[2])
        };
        if d != self.inner.info().dims {
            return Err(PyValueError::new_err(format!("poses: {d} values a pose, the refiner expects {}", self.inner.info().dims)));
        }
        let mut data: Vec<f32> = arr.as_array().iter().copied().collect();
        let s: Vec<f64> = start.as_array().iter().copied().collect();
        let inner = &self.inner;
        py.detach(|| inner.refine(&s, &mut data, n, frames)).map_err(InferErr)?;
        let out = numpy::ndarray::Array3::from_shape_vec((n, frames, d), data).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(out.into_pyarray(py).into_any())
    }

    fn __repr__(&self) -> String {
        let i = self.inner.info();
        format!(
            "OnnxKeyposeRefiner(name={:?}, dataset={:?}, frames={}, dims={}, path={:?})",
            i.name,
            i.dataset,
            i.frames,
            i.dims,
            self.inner.model().path().display().to_string()
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(onnxruntime_library, m)?)?;
    m.add_class::<OnnxPredictor>()?;
    m.add_class::<OnnxFeedback>()?;
    m.add_class::<OnnxKeyposeSampler>()?;
    m.add_class::<OnnxKeyposeRefiner>()?;
    Ok(())
}
