//! Exercise feedback (thesis chapter 6): classify one repetition and correct it, with an
//! exported `humomo.models.feedback.FeedbackGCN` (`humomo.export.export_feedback_onnx`).
//!
//! The ONNX graph is the length-free network (`FeedbackGCN.core`): input `coef`
//! `(batch, 3J, K)`, outputs `log_probs (batch, C)`, `delta (batch, 3J, K)` and `feedback
//! (batch,)`. This module does what depends on the repetition's length `T` around it, as the
//! torch model does:
//!
//! - analysis: node `n = c * J + j` (xyz-major) of frame `t` is `x[t][n] = p[t][j][c] / 1000`
//!   (metres); `coef[n][k] = sum_t D_T[k][t] x[t][n] / sqrt(T)` for `k < min(K, T)`, zero for
//!   `k >= T` (`D_T`: the orthonormal DCT-II of size `T`, [`humomo_core::dct_rows`]);
//! - synthesis: `corrected[t][j][c] = p[t][j][c] + 1000 sqrt(T) sum_k D_T[k][t] delta[n][k]`.
//!
//! Positions must already be preprocessed (root at 0, template bones, facing +z: the Python
//! `humomo.data.skeletons.preprocess_repetition`, the function the model was trained on).

use std::path::Path;

use ndarray::{Array3, ArrayView3};

use crate::error::{Error, Result};
use crate::model::{Model, ModelOptions};

/// The graph's input.
pub const INPUT: &str = "coef";
/// The graph's outputs.
pub const OUTPUTS: [&str; 3] = ["log_probs", "delta", "feedback"];
/// Longest repetition accepted (frames): 100,000 frames are 55 minutes at 30 fps.
pub const MAX_FRAMES: usize = 100_000;

/// What an exported feedback model works with (from its metadata, checked against the graph).
#[derive(Debug, Clone, PartialEq)]
pub struct FeedbackInfo {
    /// `humomo.name`, else the file stem.
    pub name: String,
    /// Joints per pose (J).
    pub joints: usize,
    /// Classes (C); `class_names[c]` names each.
    pub classes: usize,
    /// Time-DCT coefficients the network reads (K).
    pub dct_n: usize,
    /// `humomo.class_names`, `|`-separated in the file.
    pub class_names: Vec<String>,
    /// Shortest repetition accepted (frames).
    pub min_frames: usize,
    /// Frame rate the model was trained at (frames per second).
    pub fps: f64,
    /// The joint layout (`kinect`: UI-PRMD's 22 joints).
    pub skeleton: String,
}

/// The result for one repetition.
#[derive(Debug, Clone)]
pub struct Assessment {
    /// Log-softmax class scores (C).
    pub log_probs: Vec<f32>,
    /// The most probable class.
    pub predicted: usize,
    /// The class the feedback module passed to the corrector.
    pub fed: usize,
    /// The corrected repetition, `(T, J, 3)` mm, same frame as the input.
    pub corrected: Array3<f32>,
}

/// A loaded exercise-feedback model.
#[derive(Debug)]
pub struct FeedbackModel {
    model: Model,
    info: FeedbackInfo,
}

fn meta<'a>(model: &'a Model, key: &str) -> Result<&'a str> {
    model.metadata().get(key).map(|s| s.as_str()).ok_or_else(|| Error::Signature {
        path: model.path().to_path_buf(),
        message: format!("no metadata {key}: not an exported humomo feedback model"),
    })
}

fn meta_count(model: &Model, key: &str, max: usize) -> Result<usize> {
    let v = meta(model, key)?;
    match v.trim().parse::<usize>() {
        Ok(n) if n >= 1 && n <= max => Ok(n),
        _ => Err(Error::Signature {
            path: model.path().to_path_buf(),
            message: format!("metadata {key} = {v:?} is not an integer in 1..={max}"),
        }),
    }
}

impl FeedbackModel {
    /// Load an exported feedback model.
    pub fn load(path: impl AsRef<Path>, opts: &ModelOptions) -> Result<FeedbackModel> {
        FeedbackModel::from_model(Model::load(path, opts)?)
    }

    /// Check a loaded model against the feedback contract (module docs) and read its sizes.
    pub fn from_model(model: Model) -> Result<FeedbackModel> {
        let sig = |message: String| Error::Signature { path: model.path().to_path_buf(), message };
        let task = meta(&model, "humomo.task")?;
        if task != "feedback" {
            return Err(sig(format!("metadata humomo.task = {task:?}; expected \"feedback\"")));
        }
        let joints = meta_count(&model, "humomo.joints", 1000)?;
        let classes = meta_count(&model, "humomo.classes", 10_000)?;
        let dct_n = meta_count(&model, "humomo.dct_n", 10_000)?;
        let min_frames = meta_count(&model, "humomo.min_frames", MAX_FRAMES)?;
        let class_names: Vec<String> = meta(&model, "humomo.class_names")?.split('|').map(str::to_string).collect();
        if class_names.len() != classes {
            return Err(sig(format!("metadata humomo.class_names has {} names for {classes} classes", class_names.len())));
        }
        let fps = match meta(&model, "humomo.fps")?.trim().parse::<f64>() {
            Ok(f) if f.is_finite() && f > 0.0 => f,
            _ => return Err(sig("metadata humomo.fps is not a positive number".into())),
        };
        let skeleton = meta(&model, "humomo.skeleton")?.to_string();
        if model.inputs().len() != 1 {
            return Err(sig(format!("a feedback model has one input {INPUT:?}; this one has {}", model.inputs().len())));
        }
        let check = |name: &str, want: &[usize]| -> Result<()> {
            let t = if name == INPUT { model.input(name)? } else { model.output(name)? };
            if !t.is_f32 {
                return Err(sig(format!("{name:?} is {}, expected Float32", t.element_type)));
            }
            let ok = t.shape.len() == want.len() + 1
                && t.shape[1..].iter().zip(want).all(|(g, w)| g.is_none_or(|g| g == *w));
            if !ok {
                return Err(sig(format!("{name:?} has shape {}, expected (batch, {want:?})", t.shape_text())));
            }
            Ok(())
        };
        let nodes = 3 * joints;
        check(INPUT, &[nodes, dct_n])?;
        check(OUTPUTS[0], &[classes])?;
        check(OUTPUTS[1], &[nodes, dct_n])?;
        check(OUTPUTS[2], &[])?;
        let name = model.metadata().get("humomo.name").cloned().unwrap_or_else(|| {
            model.path().file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
        });
        let info = FeedbackInfo { name, joints, classes, dct_n, class_names, min_frames, fps, skeleton };
        Ok(FeedbackModel { model, info })
    }

    /// The sizes and names the model works with.
    pub fn info(&self) -> &FeedbackInfo {
        &self.info
    }

    /// The underlying ONNX model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Classify and correct one preprocessed repetition `positions (T, J, 3)` mm.
    /// Errors: wrong joint count or coordinate axis, fewer than `min_frames` or more than
    /// [`MAX_FRAMES`] frames, a NaN or infinite value (naming frame and joint).
    pub fn assess(&self, positions: ArrayView3<'_, f32>) -> Result<Assessment> {
        let FeedbackInfo { joints, classes, dct_n, min_frames, .. } = self.info;
        let (t, j, c) = positions.dim();
        if j != joints || c != 3 {
            return Err(Error::InputShape {
                arg: "positions".into(),
                message: format!("expected (frames, {joints}, 3) joint positions in mm, got ({t}, {j}, {c})"),
            });
        }
        if t < min_frames || t > MAX_FRAMES {
            return Err(Error::InputShape {
                arg: "positions".into(),
                message: format!("{t} frames; a repetition has {min_frames} to {MAX_FRAMES} frames"),
            });
        }
        if let Some(((f, jj, cc), v)) = positions.indexed_iter().find(|(_, v)| !v.is_finite()) {
            return Err(Error::NonFinite {
                arg: "positions".into(),
                value: *v,
                at: format!("frame {f}, joint {jj}, coordinate {cc}"),
            });
        }
        let nodes = 3 * joints;
        let rows = humomo_core::dct_rows(t, dct_n).map_err(|e| Error::Argument { arg: "positions".into(), message: e.to_string() })?;
        let kept = dct_n.min(t);
        // Analysis, in f64: coef[n][k] = sum_t D[k][t] x[t][n] / sqrt(T), x in metres.
        let scale = 1e-3 / (t as f64).sqrt();
        let mut coef = vec![0f32; nodes * dct_n];
        let mut acc = vec![0f64; nodes * kept];
        for (f, pose) in positions.outer_iter().enumerate() {
            for (jj, joint) in pose.outer_iter().enumerate() {
                for (cc, &v) in joint.iter().enumerate() {
                    let n = cc * joints + jj;
                    let v = v as f64;
                    let a = &mut acc[n * kept..(n + 1) * kept];
                    for (k, slot) in a.iter_mut().enumerate() {
                        *slot += rows[k * t + f] * v;
                    }
                }
            }
        }
        for n in 0..nodes {
            for k in 0..kept {
                coef[n * dct_n + k] = (acc[n * kept + k] * scale) as f32;
            }
        }
        let mut outs = self.model.run_f32_outputs(INPUT, &[1, nodes, dct_n], &coef, &OUTPUTS)?;
        let runtime_err = |message: String| Error::Runtime { path: self.model.path().to_path_buf(), message };
        let (fshape, fed) = outs.pop().expect("three outputs");
        let (dshape, delta) = outs.pop().expect("three outputs");
        let (lshape, log_probs) = outs.pop().expect("three outputs");
        if lshape != [1, classes] || dshape != [1, nodes, dct_n] || fshape != [1] {
            return Err(runtime_err(format!("output shapes {lshape:?}, {dshape:?}, {fshape:?} do not match the model's sizes")));
        }
        if log_probs.iter().chain(&delta).any(|v| !v.is_finite()) {
            return Err(runtime_err("the model returned NaN or infinite values".into()));
        }
        let fed_f = fed[0];
        if !(fed_f >= 0.0 && (fed_f as usize) < classes && fed_f.fract() == 0.0) {
            return Err(runtime_err(format!("feedback class {fed_f} is not one of 0..{classes}")));
        }
        let predicted = log_probs
            .iter()
            .enumerate()
            .fold((0usize, f32::NEG_INFINITY), |(bi, bv), (i, &v)| if v > bv { (i, v) } else { (bi, bv) })
            .0;
        // Synthesis: corrected = positions + 1000 sqrt(T) sum_k D[k][t] delta[n][k].
        let back = 1e3 * (t as f64).sqrt();
        let mut corrected = positions.to_owned();
        for (f, mut pose) in corrected.outer_iter_mut().enumerate() {
            for (jj, mut joint) in pose.outer_iter_mut().enumerate() {
                for (cc, v) in joint.iter_mut().enumerate() {
                    let n = cc * joints + jj;
                    let s: f64 = (0..kept).map(|k| rows[k * t + f] * delta[n * dct_n + k] as f64).sum();
                    *v = (*v as f64 + back * s) as f32;
                }
            }
        }
        Ok(Assessment { log_probs, predicted, fed: fed_f as usize, corrected })
    }
}
