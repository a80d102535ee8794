//! Bindings of the active-capture engine (`humomo_capture`). [`register`] adds the
//! functions to `_core`; `humomo.activemocap` wraps them.

use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyFileNotFoundError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{IntoPyDict, PyDict};

use humomo_capture as hc;
use hc::camera::{Camera, Intrinsics};
use hc::energy::{Energy, FrameObs, HessianKind, View, Weights};
use hc::skeleton::{Pose, JOINTS};

/// A capture error on its way to Python (always about a value the caller passed).
struct CapErr(hc::Error);

impl From<CapErr> for PyErr {
    fn from(e: CapErr) -> PyErr {
        PyValueError::new_err(e.0.to_string())
    }
}

/// A float64 array of the given shape (`None` = any size), as a flat row-major Vec.
fn array(obj: &Bound<'_, PyAny>, arg: &str, shape: &[Option<usize>]) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let np = PyModule::import(obj.py(), "numpy")?;
    let arr = np
        .call_method1("asarray", (obj,))
        .and_then(|a| a.call_method("astype", ("float64",), Some(&[("copy", false)].into_py_dict(obj.py())?)))
        .map_err(|e| PyTypeError::new_err(format!("{arg}: expected a numeric array: {e}")))?;
    let a = arr.cast::<PyArrayDyn<f64>>().map_err(|_| PyTypeError::new_err(format!("{arg}: expected a numeric array")))?;
    let got = a.shape().to_vec();
    let ok = got.len() == shape.len() && got.iter().zip(shape).all(|(g, s)| s.is_none_or(|s| s == *g));
    if !ok {
        let want: Vec<String> = shape.iter().map(|s| s.map_or("N".to_string(), |v| v.to_string())).collect();
        return Err(PyValueError::new_err(format!("{arg}: expected shape ({}), got {:?}", want.join(", "), got)));
    }
    let v: Vec<f64> = a.readonly().as_array().iter().copied().collect();
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!("{arg}: contains NaN or infinity at flat index {i}")));
    }
    Ok((v, got))
}

fn poses(v: &[f64]) -> Vec<Pose> {
    v.chunks(JOINTS * 3).map(hc::skeleton::pose_from_slice).collect()
}

fn poses_array<'py>(py: Python<'py>, p: &[Pose]) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
    let v: Vec<f64> = p.iter().flatten().flatten().copied().collect();
    numpy::ndarray::Array3::from_shape_vec((p.len(), JOINTS, 3), v)
        .map(|a| a.into_pyarray(py))
        .map_err(|e| PyValueError::new_err(format!("internal shape error: {e}")))
}

fn weights(w: (f64, f64, f64, f64)) -> Weights {
    Weights { proj: w.0, smooth: w.1, lift: w.2, bone: w.3 }
}

fn hessian_kind(s: &str) -> PyResult<HessianKind> {
    match s {
        "gauss-newton" | "gn" => Ok(HessianKind::GaussNewton),
        "exact" => Ok(HessianKind::Exact),
        _ => Err(PyValueError::new_err(format!("hessian: expected 'gauss-newton' or 'exact', got {s:?}"))),
    }
}

/// Simulate an active-capture run on `motion` (T, 15, 3) world positions (m, z up)
/// recorded at `fps`. Returns a dict of per-step arrays and summary values.
#[pyfunction]
#[pyo3(signature = (motion, *, fps, mode, policy, seed, steps, pixel_noise=None, lift_noise=None,
                    pixel_bias=0.0, lift_bias=0.0, hessian="gauss-newton", part="whole", weights=None, decision_weights=None,
                    flight_model=true, record_scores=false, smoothness="position", lift_debias=true, solver="lm"))]
#[allow(clippy::too_many_arguments)]
fn activemocap_simulate<'py>(
    py: Python<'py>,
    motion: &Bound<'py, PyAny>,
    fps: f64,
    mode: &str,
    policy: &str,
    seed: u64,
    steps: i64,
    pixel_noise: Option<f64>,
    lift_noise: Option<f64>,
    pixel_bias: f64,
    lift_bias: f64,
    hessian: &str,
    part: &str,
    weights: Option<(f64, f64, f64, f64)>,
    decision_weights: Option<(f64, f64, f64, f64)>,
    flight_model: bool,
    record_scores: bool,
    smoothness: &str,
    lift_debias: bool,
    solver: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let (m, shape) = array(motion, "motion", &[None, Some(JOINTS), Some(3)])?;
    if shape[0] == 0 {
        return Err(PyValueError::new_err("motion: zero frames; need a (T, 15, 3) motion with T >= 1"));
    }
    if steps < 1 {
        return Err(PyValueError::new_err(format!("frames: must be >= 1, got {steps}")));
    }
    let mode: hc::planner::Mode = mode.parse().map_err(CapErr)?;
    let policy: hc::planner::Policy = policy.parse().map_err(CapErr)?;
    let mut cfg = hc::simulate::SimConfig::new(mode, policy, seed);
    cfg.steps = steps as usize;
    if let Some(p) = pixel_noise {
        cfg.noise.pixel_std = p;
    }
    if let Some(l) = lift_noise {
        cfg.noise.lift_std = l;
    }
    if pixel_bias != 0.0 || lift_bias != 0.0 {
        hc::measure::NoiseModel::check_bias(pixel_bias, lift_bias).map_err(CapErr)?;
        cfg.noise_bias = Some((pixel_bias, lift_bias));
    }
    cfg.hessian = hessian_kind(hessian)?;
    cfg.part = part.parse().map_err(CapErr)?;
    if let Some(w) = weights {
        cfg.recon = self::weights(w);
    }
    if let Some(w) = decision_weights {
        cfg.decision = self::weights(w);
    }
    if !flight_model {
        cfg.flight_model = None;
    }
    cfg.record_scores = record_scores;
    cfg.smoothness = smoothness.parse().map_err(CapErr)?;
    cfg.lift_debias = lift_debias;
    cfg.solver.method = solver.parse().map_err(CapErr)?;
    let motion = poses(&m);
    let r = py.detach(|| hc::simulate::simulate(&motion, fps, &cfg)).map_err(CapErr)?;
    let d = PyDict::new(py);
    let n = r.steps.len();
    let nc = r.steps.first().map_or(0, |s| s.candidates.len());
    d.set_item("estimates", poses_array(py, &r.steps.iter().map(|s| s.estimate).collect::<Vec<_>>())?)?;
    d.set_item("truths", poses_array(py, &r.steps.iter().map(|s| s.truth).collect::<Vec<_>>())?)?;
    let flat3 = |f: &dyn Fn(&hc::simulate::StepRecord) -> Vec<[f64; 3]>| -> Vec<f64> {
        r.steps.iter().flat_map(|s| f(s).into_iter().flatten()).collect()
    };
    d.set_item("drone", numpy::ndarray::Array2::from_shape_vec((n, 3), flat3(&|s| vec![s.drone])).unwrap().into_pyarray(py))?;
    d.set_item(
        "candidates",
        numpy::ndarray::Array3::from_shape_vec((n, nc, 3), flat3(&|s| s.candidates.clone())).unwrap().into_pyarray(py),
    )?;
    let scores: Vec<f64> = r.steps.iter().flat_map(|s| if s.scores.is_empty() { vec![f64::NAN; nc] } else { s.scores.clone() }).collect();
    d.set_item("scores", numpy::ndarray::Array2::from_shape_vec((n, nc), scores).unwrap().into_pyarray(py))?;
    let oracle: Vec<f64> =
        r.steps.iter().flat_map(|s| if s.oracle_errors.is_empty() { vec![f64::NAN; nc] } else { s.oracle_errors.clone() }).collect();
    d.set_item("oracle_errors", numpy::ndarray::Array2::from_shape_vec((n, nc), oracle).unwrap().into_pyarray(py))?;
    d.set_item("chosen", r.steps.iter().map(|s| s.chosen as i64).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("frames", r.steps.iter().map(|s| s.frame as i64).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("errors", r.steps.iter().map(|s| s.error_middle).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("errors_current", r.steps.iter().map(|s| s.error_current).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("seconds", r.steps.iter().map(|s| s.seconds).collect::<Vec<_>>().into_pyarray(py))?;
    d.set_item("mean_error", r.mean_error)?;
    d.set_item("mean_error_current", r.mean_error_current)?;
    d.set_item("bones", r.bones.to_vec().into_pyarray(py))?;
    Ok(d)
}

/// A CMU BVH file as 15-joint poses (T, 15, 3) in metres, z up, and its frame rate.
#[pyfunction]
fn activemocap_bvh<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<(Bound<'py, numpy::PyArray3<f64>>, f64)> {
    if !path.is_file() {
        return Err(PyFileNotFoundError::new_err(format!("{}: no such file", path.display())));
    }
    let (p, fps) = py.detach(|| hc::motion::load_bvh_mpi15(&path)).map_err(CapErr)?;
    Ok((poses_array(py, &p)?, fps))
}

/// Cameras from (K, 3, 3) world-to-camera rotations and (K, 3) centres.
fn cameras(k: Intrinsics, r: &[f64], c: &[f64]) -> Vec<Camera> {
    r.chunks(9)
        .zip(c.chunks(3))
        .map(|(r, c)| Camera {
            k,
            r: nalgebra::Matrix3::from_row_slice(r),
            centre: nalgebra::Vector3::new(c[0], c[1], c[2]),
        })
        .collect()
}

fn intrinsics(v: (f64, f64, f64, f64, f64)) -> PyResult<Intrinsics> {
    let k = Intrinsics { f: v.0, cx: v.1, cy: v.2, width: v.3, height: v.4 };
    k.validate().map_err(CapErr)?;
    Ok(k)
}

/// Frames with one view and one lifted pose each.
fn observations(cams: Vec<Camera>, kp: &[f64], lifts: &[f64]) -> Vec<FrameObs> {
    cams.into_iter()
        .enumerate()
        .map(|(f, camera)| {
            let mut keypoints = [[0.0; 2]; JOINTS];
            for j in 0..JOINTS {
                keypoints[j] = [kp[(f * JOINTS + j) * 2], kp[(f * JOINTS + j) * 2 + 1]];
            }
            let lift = hc::skeleton::pose_from_slice(&lifts[f * JOINTS * 3..(f + 1) * JOINTS * 3]);
            FrameObs { views: vec![View { camera, keypoints }], lift: Some(lift), prior: None }
        })
        .collect()
}

/// The measured frames of a window (one view and one lift each) from numpy arrays:
/// `rotations` (F, 3, 3), `centres` (F, 3), `keypoints` (F, 15, 2), `lifts` (F, 15, 3),
/// `bones` (14,).
fn window(
    f: usize,
    rotations: &Bound<'_, PyAny>,
    centres: &Bound<'_, PyAny>,
    keypoints: &Bound<'_, PyAny>,
    lifts: &Bound<'_, PyAny>,
    bones: &Bound<'_, PyAny>,
    k: Intrinsics,
) -> PyResult<(Vec<FrameObs>, [f64; 14])> {
    let (rv, _) = array(rotations, "rotations", &[Some(f), Some(3), Some(3)])?;
    let (cv, _) = array(centres, "centres", &[Some(f), Some(3)])?;
    let (kv, _) = array(keypoints, "keypoints", &[Some(f), Some(JOINTS), Some(2)])?;
    let (lv, _) = array(lifts, "lifts", &[Some(f), Some(JOINTS), Some(3)])?;
    let (bv, _) = array(bones, "bones", &[Some(14)])?;
    let b: [f64; 14] = bv.try_into().expect("shape checked");
    Ok((observations(cameras(k, &rv, &cv), &kv, &lv), b))
}

/// The pose energy of a window where each frame has one view and one lifted pose:
/// value, gradient (F*45,) and dense Hessian (F*45, F*45) at `x` (F, 15, 3).
#[pyfunction]
#[pyo3(signature = (x, *, rotations, centres, keypoints, lifts, bones, weights, intrinsics, hessian="exact"))]
#[allow(clippy::too_many_arguments)]
fn activemocap_energy<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    rotations: &Bound<'py, PyAny>,
    centres: &Bound<'py, PyAny>,
    keypoints: &Bound<'py, PyAny>,
    lifts: &Bound<'py, PyAny>,
    bones: &Bound<'py, PyAny>,
    weights: (f64, f64, f64, f64),
    intrinsics: (f64, f64, f64, f64, f64),
    hessian: &str,
) -> PyResult<(f64, Bound<'py, numpy::PyArray1<f64>>, Bound<'py, numpy::PyArray2<f64>>)> {
    let (xv, xs) = array(x, "x", &[None, Some(JOINTS), Some(3)])?;
    let kind = hessian_kind(hessian)?;
    let k = self::intrinsics(intrinsics)?;
    let (obs, b) = window(xs[0], rotations, centres, keypoints, lifts, bones, k)?;
    let (e, g, h) = py
        .detach(|| {
            let en = Energy::new(obs, b, self::weights(weights))?;
            let ev = en.evaluate(&xv, kind)?;
            let dense = ev.hessian.to_dense();
            let n = dense.nrows();
            let hv: Vec<f64> = (0..n).flat_map(|i| (0..n).map(move |j| (i, j))).map(|(i, j)| dense[(i, j)]).collect();
            Ok::<_, hc::Error>((ev.energy, ev.grad, hv))
        })
        .map_err(CapErr)?;
    let n = g.len();
    Ok((e, g.into_pyarray(py), numpy::ndarray::Array2::from_shape_vec((n, n), h).unwrap().into_pyarray(py)))
}

/// One planner decision on a given problem: reconstruct the M measured frames from
/// `x0`, forecast `future` frames, score the C candidates (cameras per future frame:
/// `candidate_rotations` (C, future, 3, 3), `candidate_centres` (C, future, 3)).
/// `repeat` > 1 repeats the decision and reports the median wall time.
#[pyfunction]
#[pyo3(signature = (x0, *, rotations, centres, keypoints, lifts, bones, candidate_rotations, candidate_centres,
                    intrinsics, weights, decision_weights, future=1, hessian="gauss-newton", part="whole", repeat=1))]
#[allow(clippy::too_many_arguments)]
fn activemocap_decide<'py>(
    py: Python<'py>,
    x0: &Bound<'py, PyAny>,
    rotations: &Bound<'py, PyAny>,
    centres: &Bound<'py, PyAny>,
    keypoints: &Bound<'py, PyAny>,
    lifts: &Bound<'py, PyAny>,
    bones: &Bound<'py, PyAny>,
    candidate_rotations: &Bound<'py, PyAny>,
    candidate_centres: &Bound<'py, PyAny>,
    intrinsics: (f64, f64, f64, f64, f64),
    weights: (f64, f64, f64, f64),
    decision_weights: (f64, f64, f64, f64),
    future: i64,
    hessian: &str,
    part: &str,
    repeat: i64,
) -> PyResult<Bound<'py, PyDict>> {
    if future < 1 || repeat < 1 {
        return Err(PyValueError::new_err("future and repeat must be >= 1"));
    }
    let fu = future as usize;
    let (xv, xs) = array(x0, "x0", &[None, Some(JOINTS), Some(3)])?;
    let m = xs[0];
    if m == 0 {
        return Err(PyValueError::new_err("x0: zero frames"));
    }
    let k = self::intrinsics(intrinsics)?;
    let (obs, b) = window(m, rotations, centres, keypoints, lifts, bones, k)?;
    let (crv, crs) = array(candidate_rotations, "candidate_rotations", &[None, Some(fu), Some(3), Some(3)])?;
    let (ccv, _) = array(candidate_centres, "candidate_centres", &[Some(crs[0]), Some(fu), Some(3)])?;
    let cands: Vec<Vec<Camera>> =
        crv.chunks(fu * 9).zip(ccv.chunks(fu * 3)).map(|(r, c)| cameras(k, r, c)).collect();
    let cfg = hc::decision::DecisionConfig {
        recon: self::weights(weights),
        decision: self::weights(decision_weights),
        hessian: hessian_kind(hessian)?,
        part: part.parse().map_err(CapErr)?,
        future: fu,
        solver: hc::solver::SolverOptions { max_iterations: 30, rel_tol: 1e-8, ..Default::default() },
    };
    let x0p = poses(&xv);
    let (dec, secs) = py
        .detach(|| {
            let mut times = Vec::with_capacity(repeat as usize);
            let mut last = None;
            for _ in 0..repeat {
                let t = std::time::Instant::now();
                last = Some(hc::decision::decide(&obs, &x0p, None, &b, &cfg, &cands)?);
                times.push(t.elapsed().as_secs_f64());
            }
            times.sort_by(f64::total_cmp);
            Ok::<_, hc::Error>((last.expect("repeat >= 1"), times[times.len() / 2]))
        })
        .map_err(CapErr)?;
    let d = PyDict::new(py);
    d.set_item("estimate", poses_array(py, &dec.estimate)?)?;
    d.set_item("future", poses_array(py, &dec.future)?)?;
    let nc = dec.scores.len();
    let cov: Vec<f64> = dec
        .future_joint_cov
        .iter()
        .flat_map(|c| if c.is_empty() { vec![f64::NAN; JOINTS * 9] } else { c.iter().flatten().flatten().copied().collect() })
        .collect();
    d.set_item(
        "covariances",
        numpy::ndarray::Array4::from_shape_vec((nc, JOINTS, 3, 3), cov).unwrap().into_pyarray(py),
    )?;
    d.set_item("scores", dec.scores.into_pyarray(py))?;
    d.set_item("iterations", dec.iterations)?;
    d.set_item("seconds", secs)?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(activemocap_simulate, m)?)?;
    m.add_function(wrap_pyfunction!(activemocap_bvh, m)?)?;
    m.add_function(wrap_pyfunction!(activemocap_energy, m)?)?;
    m.add_function(wrap_pyfunction!(activemocap_decide, m)?)?;
    m.add("ACTIVEMOCAP_BONES", hc::skeleton::BONES.iter().map(|&(a, b)| (a as i64, b as i64)).collect::<Vec<_>>())?;
    Ok(())
}
