//! The GCN refiner of keypose futures (thesis chapter 5; the original's optional
//! `KP_Interpolator`): the sampler's piecewise-linear futures ([`crate::longterm`]) mapped to
//! motion that looks captured, by an exported `humomo.models.kp_refiner.KPRefiner`
//! (`humomo.export.export_kp_refiner_onnx`).
//!
//! The graph maps `frames (B, F, D)` (a window of `F` = 125 frames, the last observed pose first,
//! mm) to `refined (B, F, D)`. A future longer than `F - 1` frames is refined in consecutive
//! windows of `F - 1` frames, as the original's test loop does it (`run_value.py`,
//! `num_run_interp`): window `c` starts with the pose before it (the last observed pose, then the
//! last refined frame of window `c - 1`), and a last window shorter than `F - 1` frames is padded
//! with its last frame repeated; only the frames that belong to the future are written back.

use std::path::Path;

use crate::error::{Error, Result};
use crate::longterm::{meta, meta_usize, sig, Futures};
use crate::model::{Model, ModelOptions};

/// The graph's input.
pub const INPUT: &str = "frames";
/// The graph's output.
pub const OUTPUT: &str = "refined";
/// Rows per ONNX call (bounds the memory of a large `n`).
pub const BATCH: usize = 128;

/// What an exported refiner works with (from its metadata, checked against the graph).
#[derive(Debug, Clone, PartialEq)]
pub struct RefinerInfo {
    /// `humomo.name`, else the file stem.
    pub name: String,
    /// `h36m` or `cmu`.
    pub dataset: String,
    /// Frames of a window (F, 125), the start pose included.
    pub frames: usize,
    /// Values per pose vector (D).
    pub dims: usize,
}

/// A loaded refiner.
#[derive(Debug)]
pub struct KeyposeRefiner {
    model: Model,
    info: RefinerInfo,
}

impl KeyposeRefiner {
    /// Load an exported refiner.
    pub fn load(path: impl AsRef<Path>, opts: &ModelOptions) -> Result<KeyposeRefiner> {
        KeyposeRefiner::from_model(Model::load(path, opts)?)
    }

    /// Check a loaded model against the contract (module docs).
    pub fn from_model(model: Model) -> Result<KeyposeRefiner> {
        let task = model
            .metadata()
            .get("humomo.task")
            .map(|s| s.as_str())
            .unwrap_or("");
        if task != "keypose-refiner" {
            return Err(sig(
                &model,
                format!("metadata humomo.task = {task:?}; expected \"keypose-refiner\""),
            ));
        }
        let frames = meta_usize(&model, "humomo.frames", 100_000)?;
        if frames < 2 {
            return Err(sig(&model, "metadata humomo.frames = 1: a window needs the start pose and one frame".into()));
        }
        let dims = meta_usize(&model, "humomo.dims", 100_000)?;
        let dataset = meta(&model, "humomo.dataset")?.to_string();
        if model.inputs().len() != 1 {
            return Err(sig(
                &model,
                format!(
                    "a refiner has one input {INPUT:?}; this one has {}",
                    model.inputs().len()
                ),
            ));
        }
        for (name, input) in [(INPUT, true), (OUTPUT, false)] {
            let t = if input {
                model.input(name)?
            } else {
                model.output(name)?
            };
            let ok = t.is_f32
                && t.shape.len() == 3
                && t.shape[1].is_none_or(|v| v == frames)
                && t.shape[2].is_none_or(|v| v == dims);
            if !ok {
                return Err(sig(
                    &model,
                    format!(
                        "{name:?} is {} {}, expected Float32 (batch, {frames}, {dims})",
                        t.element_type,
                        t.shape_text()
                    ),
                ));
            }
        }
        let name = model
            .metadata()
            .get("humomo.name")
            .cloned()
            .unwrap_or_else(|| {
                model
                    .path()
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default()
            });
        Ok(KeyposeRefiner {
            info: RefinerInfo {
                name,
                dataset,
                frames,
                dims,
            },
            model,
        })
    }

    /// The sizes the refiner works with.
    pub fn info(&self) -> &RefinerInfo {
        &self.info
    }

    /// The underlying ONNX model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Refine `poses (n, frames, D)` row-major mm in place: the frames after `start (D)`, the
    /// last observed pose (module docs). Errors: sizes that do not match, non-finite values in or
    /// out.
    pub fn refine(&self, start: &[f64], poses: &mut [f32], n: usize, frames: usize) -> Result<()> {
        let (f, d) = (self.info.frames, self.info.dims);
        if start.len() != d {
            return Err(Error::Argument {
                arg: "last_pose".into(),
                message: format!("{} values, the refiner expects {d}", start.len()),
            });
        }
        if n == 0 || frames == 0 || poses.len() != n * frames * d {
            return Err(Error::InputShape {
                arg: "poses".into(),
                message: format!(
                    "{} values for {n} futures x {frames} frames x {d}",
                    poses.len()
                ),
            });
        }
        if let Some(v) = start.iter().find(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                arg: "last_pose".into(),
                value: *v as f32,
                at: "the start pose".into(),
            });
        }
        if let Some((at, v)) = poses.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::NonFinite {
                arg: "poses".into(),
                value: *v,
                at: format!("future {}, frame {}", at / (frames * d), (at / d) % frames),
            });
        }
        let step = f - 1;
        let mut window = Vec::with_capacity(BATCH * f * d);
        let mut c0 = 0;
        while c0 < frames {
            let len = step.min(frames - c0);
            for b0 in (0..n).step_by(BATCH) {
                let m = BATCH.min(n - b0);
                window.clear();
                for b in b0..b0 + m {
                    let fut = &poses[b * frames * d..(b + 1) * frames * d];
                    if c0 == 0 {
                        window.extend(start.iter().map(|&v| v as f32));
                    } else {
                        window.extend_from_slice(&fut[(c0 - 1) * d..c0 * d]);
                    }
                    window.extend_from_slice(&fut[c0 * d..(c0 + len) * d]);
                    for _ in len..step {
                        window.extend_from_slice(&fut[(c0 + len - 1) * d..(c0 + len) * d]);
                    }
                }
                let (_, out) = self.model.run_f32(INPUT, &[m, f, d], &window, OUTPUT)?;
                if out.len() != m * f * d {
                    return Err(Error::Runtime {
                        path: self.model.path().to_path_buf(),
                        message: "the refiner returned an output of unexpected size".into(),
                    });
                }
                if out.iter().any(|v| !v.is_finite()) {
                    return Err(Error::Runtime {
                        path: self.model.path().to_path_buf(),
                        message: "the refiner returned NaN or infinite values".into(),
                    });
                }
                for (r, b) in (b0..b0 + m).enumerate() {
                    let src = &out[(r * f + 1) * d..(r * f + 1 + len) * d];
                    poses[(b * frames + c0) * d..(b * frames + c0 + len) * d].copy_from_slice(src);
                }
            }
            c0 += len;
        }
        Ok(())
    }

    /// Refine sampled futures in place (`start`: the observed tokens' `last_pose`); the
    /// refiner must have the futures' pose size.
    pub fn refine_futures(&self, start: &[f64], futures: &mut Futures) -> Result<()> {
        if futures.dims != self.info.dims {
            return Err(Error::Argument {
                arg: "refiner".into(),
                message: format!(
                    "the refiner works on {} values a pose, the futures have {}",
                    self.info.dims, futures.dims
                ),
            });
        }
        let (n, frames) = (futures.samples, futures.frames);
        self.refine(start, &mut futures.poses, n, frames)
    }
}
