//! humomo-infer against the real ONNX Runtime, on the fixtures in `tests/fixtures`
//! (`make_fixtures.py` regenerates them). Without a libonnxruntime these tests skip, unless
//! `CI` is set: then a missing library fails them.

use std::path::PathBuf;

use humomo_infer::{runtime, Error, Model, ModelOptions, Predictor};
use ndarray::{s, Array4};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name)
}

/// Load the runtime; `false` (skip) when it is absent and `CI` is unset.
fn runtime_ready() -> bool {
    match runtime::init(&[]) {
        Ok(p) => {
            eprintln!("ONNX Runtime: {}", p.display());
            true
        }
        Err(e @ Error::LibraryNotFound { .. }) => {
            if std::env::var_os("CI").is_some_and(|v| !v.is_empty()) {
                panic!("CI is set but ONNX Runtime is missing: {e}");
            }
            eprintln!("skipping: {e}");
            false
        }
        Err(e) => panic!("ONNX Runtime failed to load: {e}"),
    }
}

macro_rules! need_runtime {
    () => {
        if !runtime_ready() {
            return;
        }
    };
}

fn constvel() -> Predictor {
    Predictor::load(fixture("constvel.onnx"), &ModelOptions::default()).expect("constvel.onnx loads")
}

/// Reproducible pseudo-random poses in mm (a small LCG; no rand dependency).
fn poses(b: usize, t: usize, j: usize, seed: u64) -> Array4<f32> {
    let mut x = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    Array4::from_shape_fn((b, t, j, 3), |_| {
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((x >> 33) as f64 / (1u64 << 31) as f64 * 2000.0 - 1000.0) as f32
    })
}

/// Constant velocity from the last two frames, in f64: the exact answer of constvel.onnx.
fn expected(past: &Array4<f32>, horizon: usize) -> Array4<f64> {
    let (b, t, j, _) = past.dim();
    Array4::from_shape_fn((b, horizon, j, 3), |(k, s, jj, c)| {
        let last = past[[k, t - 1, jj, c]] as f64;
        let prev = past[[k, t - 2, jj, c]] as f64;
        last + (s + 1) as f64 * (last - prev)
    })
}

fn max_abs(a: &Array4<f32>, b: &Array4<f64>) -> f64 {
    assert_eq!(a.dim(), b.dim());
    a.iter().zip(b).map(|(&x, &y)| (x as f64 - y).abs()).fold(0.0, f64::max)
}

#[test]
fn reads_the_contract() {
    need_runtime!();
    let p = constvel();
    let i = p.info();
    assert_eq!((i.name.as_str(), i.input_frames, i.output_frames, i.joints, i.fixed_batch), ("constvel", 10, 5, 2, None));
    let m = p.model();
    assert_eq!(m.inputs().len(), 1);
    assert_eq!(m.inputs()[0].name, "past");
    assert_eq!(m.inputs()[0].shape, vec![None, Some(10), Some(6)]);
    assert_eq!(m.outputs()[0].shape_text(), "(?, 5, 6)");
    assert_eq!(m.metadata().get("humomo.joints").map(String::as_str), Some("2"));
    assert_eq!(m.intra_threads(), 1);
    assert!(runtime::loaded_library().is_some());
}

#[test]
fn one_call_truncation_and_rollout() {
    need_runtime!();
    let p = constvel();
    let past = poses(3, 10, 2, 1);
    // Values up to ~1e5 mm after 23 frames of a velocity up to 2000 mm/frame: allow f32 rounding.
    for horizon in [1, 3, 5, 6, 23] {
        let out = p.predict(past.view(), horizon).unwrap();
        assert_eq!(out.dim(), (3, horizon, 2, 3));
        let err = max_abs(&out, &expected(&past, horizon));
        assert!(err < 0.05, "horizon {horizon}: max abs error {err} mm");
    }
    // Rollout must equal one model call where they overlap, bit for bit.
    let long = p.predict(past.view(), 23).unwrap();
    let short = p.predict(past.view(), 5).unwrap();
    assert_eq!(long.slice(s![.., ..5, .., ..]), short);
}

#[test]
fn batch_1_and_256_agree_with_per_sequence_calls() {
    need_runtime!();
    let p = constvel();
    let past = poses(256, 10, 2, 7);
    let all = p.predict(past.view(), 12).unwrap();
    assert!(max_abs(&all, &expected(&past, 12)) < 0.05);
    for k in [0, 100, 255] {
        let one = p.predict_one(past.index_axis(ndarray::Axis(0), k), 12).unwrap();
        assert_eq!(one.dim(), (12, 2, 3));
        assert_eq!(one, all.index_axis(ndarray::Axis(0), k));
    }
}

#[test]
fn extra_frames_are_ignored_and_strided_views_work() {
    need_runtime!();
    let p = constvel();
    let past = poses(2, 10, 2, 3);
    let mut longer = poses(2, 40, 2, 4);
    longer.slice_mut(s![.., 30.., .., ..]).assign(&past);
    // NaN in a frame that is not used is fine.
    longer[[0, 0, 0, 0]] = f32::NAN;
    assert_eq!(p.predict(longer.view(), 7).unwrap(), p.predict(past.view(), 7).unwrap());
    // A non-contiguous view: every other frame of a 20-frame array.
    let mut wide = Array4::<f32>::zeros((2, 20, 2, 3));
    wide.slice_mut(s![.., ..;2, .., ..]).assign(&past);
    assert_eq!(p.predict(wide.slice(s![.., ..;2, .., ..]), 7).unwrap(), p.predict(past.view(), 7).unwrap());
}

#[test]
fn threads_and_sharing() {
    need_runtime!();
    let opts = ModelOptions { intra_threads: 2, ..Default::default() };
    let p2 = Predictor::load(fixture("constvel.onnx"), &opts).unwrap();
    let p1 = constvel();
    let past = poses(8, 10, 2, 9);
    assert_eq!(p1.predict(past.view(), 9).unwrap(), p2.predict(past.view(), 9).unwrap());
    // One predictor shared by several threads.
    let want = p1.predict(past.view(), 9).unwrap();
    std::thread::scope(|sc| {
        for _ in 0..4 {
            sc.spawn(|| assert_eq!(p1.predict(past.view(), 9).unwrap(), want));
        }
    });
}

#[test]
fn bad_inputs() {
    need_runtime!();
    let p = constvel();
    let msg = |e: Error| e.to_string();
    let e = p.predict(poses(1, 10, 3, 0).view(), 5).unwrap_err();
    assert!(matches!(e, Error::InputShape { .. }) && msg(e).contains("wrong joint count: model \"constvel\" expects 2 joints, got 3"));
    let e = p.predict(poses(1, 9, 2, 0).view(), 5).unwrap_err();
    assert!(msg(e).contains("too few input frames: model \"constvel\" needs at least 10 past frames, got 9"));
    let e = p.predict(Array4::<f32>::zeros((1, 10, 2, 2)).view(), 5).unwrap_err();
    assert!(msg(e).contains("last axis 2"));
    let e = p.predict(Array4::<f32>::zeros((0, 10, 2, 3)).view(), 5).unwrap_err();
    assert!(msg(e).contains("empty batch"));
    let e = p.predict(poses(1, 10, 2, 0).view(), 0).unwrap_err();
    assert!(matches!(e, Error::Argument { .. }) && msg(e).contains("horizon"));
    for (v, text) in [(f32::NAN, "NaN"), (f32::INFINITY, "inf"), (f32::NEG_INFINITY, "-inf")] {
        let mut x = poses(2, 12, 2, 0);
        x[[1, 11, 1, 2]] = v;
        let e = p.predict(x.view(), 5).unwrap_err();
        assert!(matches!(e, Error::NonFinite { .. }), "{e}");
        assert_eq!(msg(e), format!("past: contains {text} at batch 1, frame 11, joint 1, coordinate 2"));
    }
    // The generic runner checks shapes against the graph too.
    let e = p.model().run_f32("past", &[1, 9, 6], &[0.0; 54], "future").unwrap_err();
    assert!(matches!(e, Error::InputShape { .. }) && msg(e).contains("expected shape (?, 10, 6)"));
    let e = p.model().run_f32("nope", &[1, 10, 6], &[0.0; 60], "future").unwrap_err();
    assert!(msg(e).contains("has no input named \"nope\"; its inputs are [\"past\"]"));
}

#[test]
fn bad_model_files() {
    need_runtime!();
    let opts = ModelOptions::default();
    let e = Predictor::load(fixture("does_not_exist.onnx"), &opts).unwrap_err();
    assert!(matches!(e, Error::ModelNotFound(_)) && e.to_string().contains("no such model file"), "{e}");
    let junk = std::env::temp_dir().join(format!("humomo-infer-junk-{}.onnx", std::process::id()));
    std::fs::write(&junk, b"this is not a protobuf, just text\n").unwrap();
    let e = Predictor::load(&junk, &opts).unwrap_err();
    std::fs::remove_file(&junk).unwrap();
    assert!(matches!(e, Error::BadModel { .. }) && e.to_string().contains("not a usable ONNX model"), "{e}");
    let e = Predictor::load(fixture(""), &opts).unwrap_err();
    assert!(matches!(e, Error::BadModel { .. }), "{e}");
    // Loads as a Model, but is not a predictor: named x/y.
    let m = Model::load(fixture("wrong_io.onnx"), &opts).unwrap();
    assert_eq!(m.run_f32("x", &[1, 10, 6], &[1.0; 60], "y").unwrap().0, vec![1, 5, 6]);
    let e = Predictor::from_model(m).unwrap_err();
    assert!(matches!(e, Error::Signature { .. }) && e.to_string().contains("has no input named \"past\"; its inputs are [\"x\"]"), "{e}");
    let e = Model::load(fixture("constvel.onnx"), &ModelOptions { intra_threads: 0, ..Default::default() }).unwrap_err();
    assert!(matches!(e, Error::Argument { .. }));
}

#[test]
fn send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<Predictor>();
    check::<Model>();
}

// --- exercise feedback (feedback_lowpass.onnx: delta = -coef, see make_fixtures.py) ----------

const FB_W: [[f64; 3]; 4] = [[1.0, 0.0, -1.0], [0.0, 2.0, 0.0], [0.5, -0.5, 1.0], [0.0, 0.0, 3.0]];

fn lowpass() -> humomo_infer::FeedbackModel {
    humomo_infer::FeedbackModel::load(fixture("feedback_lowpass.onnx"), &ModelOptions::default()).unwrap()
}

/// Row `k` of the orthonormal DCT-II of size `n` at frame `t`.
fn dct(n: usize, k: usize, t: usize) -> f64 {
    let s = if k == 0 { (1.0 / n as f64).sqrt() } else { (2.0 / n as f64).sqrt() };
    s * (std::f64::consts::PI * (t as f64 + 0.5) * k as f64 / n as f64).cos()
}

#[test]
fn feedback_contract_lowpass_and_classes() {
    need_runtime!();
    let m = lowpass();
    let i = m.info();
    assert_eq!((i.joints, i.classes, i.dct_n, i.min_frames), (2, 3, 4, 2));
    assert_eq!(i.class_names, ["a", "b", "c"]);
    assert_eq!((i.fps, i.skeleton.as_str(), i.name.as_str()), (30.0, "test", "lowpass"));
    // T = 3 < K = 4: every coefficient is kept, so removing them all leaves zero.
    let x = ndarray::Array3::from_shape_fn((3, 2, 3), |(t, j, c)| (100 * t + 10 * j + c) as f32 - 40.0);
    let a = m.assess(x.view()).unwrap();
    assert!(a.corrected.iter().all(|v| v.abs() < 1e-3), "{:?}", a.corrected);
    // T = 40: components 0..3 are removed, component 7 stays.
    let n = 40;
    let amp = |j: usize, c: usize| (1.0 + j as f64, 50.0 * (c as f64 - 1.0), 30.0 + 10.0 * c as f64, 200.0 - 30.0 * j as f64);
    let x = ndarray::Array3::from_shape_fn((n, 2, 3), |(t, j, c)| {
        let (a0, a3, _, a7) = amp(j, c);
        (1000.0 * a0 * dct(n, 0, t) + a3 * dct(n, 3, t) + a7 * dct(n, 7, t)) as f32
    });
    let a = m.assess(x.view()).unwrap();
    for ((t, j, c), v) in a.corrected.indexed_iter() {
        let want = amp(j, c).3 * dct(n, 7, t);
        assert!((*v as f64 - want).abs() < 1e-3, "frame {t} joint {j} coord {c}: {v} vs {want}");
    }
    // log_probs = LogSoftmax(pooled @ W), pooled[k] = sum over nodes of coef[n][k], coef in metres / sqrt(T).
    let mut pooled = [0f64; 4];
    for (k, p) in pooled.iter_mut().enumerate() {
        for j in 0..2 {
            for c in 0..3 {
                let s: f64 = (0..n).map(|t| dct(n, k, t) * x[[t, j, c]] as f64).sum();
                *p += s * 1e-3 / (n as f64).sqrt();
            }
        }
    }
    let logits: Vec<f64> = (0..3).map(|c| (0..4).map(|k| pooled[k] * FB_W[k][c]).sum()).collect();
    let lse = logits.iter().map(|v| v.exp()).sum::<f64>().ln();
    for c in 0..3 {
        assert!((a.log_probs[c] as f64 - (logits[c] - lse)).abs() < 1e-5, "{:?} vs {logits:?}", a.log_probs);
    }
    let best = (0..3).max_by(|&p, &q| logits[p].total_cmp(&logits[q])).unwrap();
    assert_eq!((a.predicted, a.fed), (best, best));
}

#[test]
fn feedback_refuses_bad_models_and_input() {
    need_runtime!();
    let e = humomo_infer::FeedbackModel::load(fixture("constvel.onnx"), &ModelOptions::default()).unwrap_err();
    assert!(matches!(e, Error::Signature { .. }) && e.to_string().contains("humomo.task"), "{e}");
    let m = lowpass();
    let e = m.assess(ndarray::Array3::<f32>::zeros((10, 3, 3)).view()).unwrap_err();
    assert!(matches!(e, Error::InputShape { .. }) && e.to_string().contains("(frames, 2, 3)"), "{e}");
    let e = m.assess(ndarray::Array3::<f32>::zeros((1, 2, 3)).view()).unwrap_err();
    assert!(e.to_string().contains("1 frames"), "{e}");
    let mut x = ndarray::Array3::<f32>::zeros((10, 2, 3));
    x[[4, 1, 2]] = f32::NAN;
    let e = m.assess(x.view()).unwrap_err();
    assert!(matches!(e, Error::NonFinite { .. }) && e.to_string().contains("frame 4, joint 1, coordinate 2"), "{e}");
}
