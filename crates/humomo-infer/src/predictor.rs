//! [`Predictor`]: short-term motion prediction with an exported ONNX model.
//!
//! The model contract (what `python/humomo/models` exports):
//! - one float32 input `past`, shape `(B, T_in, J*3)`, batch axis dynamic;
//! - one float32 output `future`, shape `(B, T_out, J*3)`;
//! - poses are joint positions in **mm**, each frame laid out joint-major `[x0, y0, z0, x1, ...]`;
//! - ONNX `metadata_props`: `humomo.input_frames` (T_in), `humomo.output_frames` (T_out),
//!   `humomo.joints` (J) and `humomo.name`. Without them, fixed axes of the declared shapes
//!   stand in; when both exist they must agree.

use std::path::Path;

use ndarray::{Array3, Array4, ArrayView3, ArrayView4, Axis};

use crate::error::{Error, Result};
use crate::model::{Model, ModelOptions};

/// The graph input's name.
pub const INPUT: &str = "past";
/// The graph output's name.
pub const OUTPUT: &str = "future";
/// Metadata key: past frames the model reads (T_in).
pub const META_INPUT_FRAMES: &str = "humomo.input_frames";
/// Metadata key: future frames one model call returns (T_out).
pub const META_OUTPUT_FRAMES: &str = "humomo.output_frames";
/// Metadata key: joints per pose (J).
pub const META_JOINTS: &str = "humomo.joints";
/// Metadata key: the model's name.
pub const META_NAME: &str = "humomo.name";

/// What a predictor model reads and writes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PredictorInfo {
    /// `humomo.name`, else the file stem.
    pub name: String,
    /// Past frames one call reads (T_in).
    pub input_frames: usize,
    /// Future frames one call returns (T_out).
    pub output_frames: usize,
    /// Joints per pose (J); a frame has J*3 values.
    pub joints: usize,
    /// The batch size when the model's batch axis is fixed, `None` when dynamic.
    pub fixed_batch: Option<usize>,
}

/// A loaded motion predictor: past poses `(B, T, J, 3)` mm -> future poses `(B, horizon, J, 3)` mm.
#[derive(Debug)]
pub struct Predictor {
    model: Model,
    info: PredictorInfo,
}

fn meta_usize(model: &Model, key: &str) -> Result<Option<usize>> {
    match model.metadata().get(key) {
        None => Ok(None),
        Some(v) => match v.trim().parse::<usize>() {
            Ok(n) if n > 0 => Ok(Some(n)),
            _ => Err(Error::Signature {
                path: model.path().to_path_buf(),
                message: format!("metadata {key} = {v:?} is not a positive integer"),
            }),
        },
    }
}

impl Predictor {
    /// Load a predictor model (see the module docs for the contract it must meet).
    pub fn load(path: impl AsRef<Path>, opts: &ModelOptions) -> Result<Predictor> {
        Predictor::from_model(Model::load(path, opts)?)
    }

    /// Check that a loaded model meets the predictor contract and read its sizes.
    pub fn from_model(model: Model) -> Result<Predictor> {
        let sig = |message: String| Error::Signature { path: model.path().to_path_buf(), message };
        if model.inputs().len() != 1 {
            let names: Vec<&str> = model.inputs().iter().map(|t| t.name.as_str()).collect();
            return Err(sig(format!("a predictor has exactly one input {INPUT:?}; this model has {names:?}")));
        }
        let inp = model.input(INPUT)?;
        let out = model.output(OUTPUT)?;
        for t in [inp, out] {
            if !t.is_f32 {
                return Err(sig(format!("{:?} is {}, expected Float32", t.name, t.element_type)));
            }
            if t.shape.len() != 3 {
                return Err(sig(format!("{:?} has shape {}, expected (batch, frames, joints*3)", t.name, t.shape_text())));
            }
        }
        // Each size from metadata and/or a fixed axis; both present must agree.
        let pick = |key: &str, axis: Option<usize>, what: &str| -> Result<usize> {
            match (meta_usize(&model, key)?, axis) {
                (Some(m), Some(a)) if m != a => {
                    Err(sig(format!("metadata {key} = {m} but the graph's {what} axis is {a}")))
                }
                (Some(m), _) => Ok(m),
                (None, Some(a)) => Ok(a),
                (None, None) => Err(sig(format!("no metadata {key} and the graph's {what} axis is dynamic"))),
            }
        };
        let features = |t: &crate::model::TensorInfo| -> Result<Option<usize>> {
            match t.shape[2] {
                Some(f) if f % 3 != 0 => Err(sig(format!("{:?} has {f} features per frame, not a multiple of 3", t.name))),
                f => Ok(f.map(|f| f / 3)),
            }
        };
        let input_frames = pick(META_INPUT_FRAMES, inp.shape[1], "past time")?;
        let output_frames = pick(META_OUTPUT_FRAMES, out.shape[1], "future time")?;
        let joints = pick(META_JOINTS, features(inp)?.or(features(out)?), "joint (features / 3)")?;
        if let Some(j) = features(out)? {
            if j != joints {
                return Err(sig(format!("{OUTPUT:?} has {} features per frame but the model has {joints} joints", j * 3)));
            }
        }
        let name = model.metadata().get(META_NAME).cloned().unwrap_or_else(|| {
            model.path().file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
        });
        let fixed_batch = inp.shape[0];
        let info = PredictorInfo { name, input_frames, output_frames, joints, fixed_batch };
        Ok(Predictor { model, info })
    }

    /// The sizes the model works with.
    pub fn info(&self) -> &PredictorInfo {
        &self.info
    }

    /// The underlying session.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// One model call: `window` is `(batch, T_in, J*3)` row-major (mm), the result
    /// `(batch, T_out, J*3)`. Fails on a non-finite output.
    pub fn step(&self, window: &[f32], batch: usize) -> Result<Vec<f32>> {
        let (t_in, t_out, d) = (self.info.input_frames, self.info.output_frames, self.info.joints * 3);
        let (shape, out) = self.model.run_f32(INPUT, &[batch, t_in, d], window, OUTPUT)?;
        let rt = |message: String| Error::Runtime { path: self.model.path().to_path_buf(), message };
        if shape != [batch, t_out, d] {
            return Err(rt(format!("{OUTPUT:?} came back with shape {shape:?}, expected {:?}", [batch, t_out, d])));
        }
        if let Some(i) = out.iter().position(|v| !v.is_finite()) {
            let (k, t, f) = (i / (t_out * d), i / d % t_out, i % d);
            return Err(rt(format!("the model produced {} at batch {k}, frame {t}, feature {f}", out[i])));
        }
        Ok(out)
    }

    /// Predict `horizon` future frames from the past poses `past` `(B, T, J, 3)` (mm) of each
    /// batch element; returns `(B, horizon, J, 3)` (mm). Only the last T_in frames are used
    /// (and checked for NaN/inf); T < T_in is an error. A horizon beyond T_out is rolled out
    /// autoregressively: the last T_in frames of `[past, predicted]` are fed back in; a shorter
    /// one is truncated.
    pub fn predict(&self, past: ArrayView4<'_, f32>, horizon: usize) -> Result<Array4<f32>> {
        let (b, t, j, c) = past.dim();
        let info = &self.info;
        let shape_err = |message: String| Error::InputShape { arg: "past".into(), message };
        if c != 3 {
            return Err(shape_err(format!("expected poses (batch, frames, joints, 3), got last axis {c} (shape {:?})", past.shape())));
        }
        if j != info.joints {
            return Err(shape_err(format!("wrong joint count: model {:?} expects {} joints, got {j}", info.name, info.joints)));
        }
        if t < info.input_frames {
            return Err(shape_err(format!(
                "too few input frames: model {:?} needs at least {} past frames, got {t}",
                info.name, info.input_frames
            )));
        }
        if b == 0 {
            return Err(shape_err("empty batch (B = 0)".into()));
        }
        if let Some(fb) = info.fixed_batch {
            if fb != b {
                return Err(shape_err(format!("model {:?} was exported with a fixed batch of {fb}, got {b}", info.name)));
            }
        }
        if horizon == 0 {
            return Err(Error::Argument { arg: "horizon".into(), message: "must be >= 1 frame".into() });
        }
        // The output (and the rollout's window) is sized by `horizon`: check it first.
        let cells = (b as u128) * (horizon as u128 + info.input_frames as u128) * (j as u128 * 3);
        humomo_core::memory::bytes_of(cells, 4, "horizon")
            .and_then(|bytes| humomo_core::memory::check(bytes, &format!("horizon: {horizon} frames x {b} sequences x {j} joints")))
            .map_err(|e| Error::Argument { arg: "horizon".into(), message: e.to_string() })?;
        let t0 = t - info.input_frames;
        let used = past.slice(ndarray::s![.., t0.., .., ..]);
        // Borrow the window when it is one contiguous row-major block, else copy it.
        let copied: Vec<f32>;
        let window: &[f32] = match used.as_slice() {
            Some(w) => w,
            None => {
                copied = used.iter().copied().collect();
                &copied
            }
        };
        let d = j * 3;
        if let Some(i) = window.iter().position(|v| !v.is_finite()) {
            let (k, f, jj, cc) = (i / (info.input_frames * d), i / d % info.input_frames, i % d / 3, i % 3);
            return Err(Error::NonFinite {
                arg: "past".into(),
                value: window[i],
                at: format!("batch {k}, frame {}, joint {jj}, coordinate {cc}", t0 + f),
            });
        }
        let out = rollout(window, b, info.input_frames, info.output_frames, d, horizon, |w| self.step(w, b))?;
        Ok(Array4::from_shape_vec((b, horizon, j, 3), out).expect("rollout returns b * horizon * d values"))
    }

    /// [`Predictor::predict`] for one sequence `(T, J, 3)` -> `(horizon, J, 3)`.
    pub fn predict_one(&self, past: ArrayView3<'_, f32>, horizon: usize) -> Result<Array3<f32>> {
        let out = self.predict(past.insert_axis(Axis(0)), horizon)?;
        Ok(out.index_axis_move(Axis(0), 0))
    }
}

/// Autoregressive rollout: `window` is `(b, t_in, d)` row-major; `step` maps such a window to
/// `(b, t_out, d)`. Calls `step` ceil(horizon / t_out) times, each time on the last `t_in`
/// frames of `[window, predictions so far]`, and returns `(b, horizon, d)`.
pub fn rollout(
    window: &[f32],
    b: usize,
    t_in: usize,
    t_out: usize,
    d: usize,
    horizon: usize,
    mut step: impl FnMut(&[f32]) -> Result<Vec<f32>>,
) -> Result<Vec<f32>> {
    assert_eq!(window.len(), b * t_in * d, "rollout: window must be (b, t_in, d)");
    assert!(t_in > 0 && t_out > 0, "rollout: t_in and t_out must be >= 1");
    let first = step(window)?;
    assert_eq!(first.len(), b * t_out * d, "rollout: step must return (b, t_out, d)");
    if horizon == t_out {
        return Ok(first); // one call, nothing to cut or feed back
    }
    let mut out = vec![0.0f32; b * horizon * d];
    let mut done = 0;
    let mut window: Vec<f32> = window.to_vec();
    let mut pred = first;
    loop {
        let take = t_out.min(horizon - done);
        for k in 0..b {
            let src = &pred[k * t_out * d..(k * t_out + take) * d];
            out[(k * horizon + done) * d..(k * horizon + done + take) * d].copy_from_slice(src);
        }
        done += take;
        if done >= horizon {
            break;
        }
        let mut next = Vec::with_capacity(window.len());
        for k in 0..b {
            let w = &window[k * t_in * d..(k + 1) * t_in * d];
            let p = &pred[k * t_out * d..(k + 1) * t_out * d];
            if t_out >= t_in {
                next.extend_from_slice(&p[(t_out - t_in) * d..]);
            } else {
                next.extend_from_slice(&w[t_out * d..]);
                next.extend_from_slice(p);
            }
        }
        window = next;
        pred = step(&window)?;
        assert_eq!(pred.len(), b * t_out * d, "rollout: step must return (b, t_out, d)");
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fake model: every output frame is the window's last frame plus (frame index + 1).
    fn fake_step(b: usize, t_in: usize, t_out: usize, d: usize) -> impl FnMut(&[f32]) -> Result<Vec<f32>> {
        move |w: &[f32]| {
            let mut out = Vec::new();
            for k in 0..b {
                let last = &w[(k * t_in + t_in - 1) * d..(k * t_in + t_in) * d];
                for s in 0..t_out {
                    out.extend(last.iter().map(|v| v + (s + 1) as f32));
                }
            }
            Ok(out)
        }
    }

    #[test]
    fn rollout_counts_up_across_calls() {
        // The fake model adds 1 per frame, so the rollout must produce 1, 2, 3, ... horizon
        // whatever the split into calls: truncation and feeding back both checked.
        for (t_in, t_out, horizon) in [(4, 3, 10), (3, 5, 12), (5, 5, 5), (2, 10, 4), (6, 1, 7)] {
            let (b, d) = (2, 3);
            let window: Vec<f32> = (0..b).flat_map(|k| std::iter::repeat_n(100.0 * k as f32, t_in * d)).collect();
            let mut calls = 0;
            let mut inner = fake_step(b, t_in, t_out, d);
            let out = rollout(&window, b, t_in, t_out, d, horizon, |w| {
                calls += 1;
                inner(w)
            })
            .unwrap();
            assert_eq!(calls, horizon.div_ceil(t_out), "t_in {t_in} t_out {t_out} horizon {horizon}");
            for k in 0..b {
                for s in 0..horizon {
                    for f in 0..d {
                        assert_eq!(out[(k * horizon + s) * d + f], 100.0 * k as f32 + (s + 1) as f32);
                    }
                }
            }
        }
    }

    #[test]
    fn rollout_feeds_back_the_last_frames() {
        // t_in 4, t_out 2: the second call must see [w2, w3, p0, p1].
        let (b, t_in, t_out, d) = (1, 4, 2, 1);
        let mut seen = Vec::new();
        let out = rollout(&[0.0, 1.0, 2.0, 3.0], b, t_in, t_out, d, 4, |w| {
            seen.push(w.to_vec());
            Ok(vec![w[3] + 10.0, w[3] + 20.0])
        })
        .unwrap();
        assert_eq!(seen, vec![vec![0.0, 1.0, 2.0, 3.0], vec![2.0, 3.0, 13.0, 23.0]]);
        assert_eq!(out, vec![13.0, 23.0, 33.0, 43.0]);
    }

    #[test]
    fn rollout_passes_step_errors_on() {
        let err = rollout(&[0.0; 3], 1, 3, 1, 1, 5, |_| Err(Error::Argument { arg: "x".into(), message: "boom".into() }));
        assert!(matches!(err, Err(Error::Argument { .. })));
    }
}
