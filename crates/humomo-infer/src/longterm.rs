//! Long-term prediction with keyposes (thesis chapter 5): sample many 5-second futures of a
//! pose stream with an exported KP-GRU step (`humomo.export.export_kp_gru_onnx`).
//!
//! The ONNX graph is one step of the three-cell GRU: inputs `labels (B, K)` (soft cluster
//! distribution of the current keypose), `durations (B, 5)` (soft duration vector of the frames
//! since the previous keypose) and `hidden (3, B, H)`; outputs `label_logits (B, K)`,
//! `duration_logits (B, 5)` and `hidden_out (3, B, H)`. Everything else is done here, as the
//! original's test loop does it (`senakicir/keypose-prediction` `utils/run_value.py` `run` /
//! `model_iter`, `utils/interpolator/interpolator_utils.py::linearly_interpolate_values`):
//!
//! 1. **Tokens of the past** ([`KeyposeSampler::observe`]): keyposes of all frames but the last
//!    ([`humomo_core::keyposes`] at the model's threshold; or, for the Table 5.6 ablations of
//!    [`TokenScheme`], a 15-frame grid or every frame), the last frame appended as a keypose
//!    (`final_frame_kp`), nearest-centre labels, pruning ([`humomo_core::prune_keyposes`]),
//!    durations (the first: 10 frames), the last `observed` (7) kept, the first repeated in front
//!    when there are fewer. A keypose is read as `softmax(s / 0.03)`, `s_j = -d_j / (max_j d_j +
//!    1e-7)` of its distances `d_j` to the centres.
//! 2. **Sampling** ([`KeyposeSampler::sample`]): the observed tokens run once (batch 1), the state
//!    is copied to the `n` samples; then each step draws the next label from
//!    `softmax(label_logits / temperature)` and the duration class from
//!    `softmax(duration_logits / temperature)` (inverse CDF of one uniform each, label first),
//!    feeds back the label's centre as its soft distribution and the class as the soft vector of
//!    its decoded duration (class 4 decodes to 25 frames, which is fed back as class 3's vector,
//!    the original's quirk), until every sample's durations cover the horizon.
//! 3. **Synthesis**: frame 0 is the last observed pose; each predicted keypose with duration `d`
//!    adds `d` frames `prev + i (c - prev) / (d + 1)`, `i = 1..d` (the next keypose is never
//!    reached exactly), `c` its centre. The durations used are the model's `synth_frames`: the
//!    original interpolates with the argmax of the fed-back vector, so a class 4 becomes 16
//!    frames there (`humomo.synth_frames = 3,6,12,16,16`); an export may choose 25. Frames
//!    `1..=frames` are returned.
//!
//! Random numbers: sample `i` of seed `s` draws from its own SplitMix64 stream, so a sample does
//! not depend on how many others are drawn with it; [`Futures::uniforms`] returns every draw,
//! so another implementation (the torch sampler of the tests) can replay them.

use std::path::Path;

use humomo_core::Seq;

use crate::error::{Error, Result};
use crate::model::{Model, ModelOptions};

/// The graph's inputs.
pub const INPUTS: [&str; 3] = ["labels", "durations", "hidden"];
/// The graph's outputs.
pub const OUTPUTS: [&str; 3] = ["label_logits", "duration_logits", "hidden_out"];
/// Duration classes.
pub const DURATION_CLASSES: usize = 5;
/// Longest past accepted (frames): 100,000 frames are 67 minutes at 25 fps.
pub const MAX_PAST_FRAMES: usize = 100_000;
/// Most samples per call.
pub const MAX_SAMPLES: usize = 100_000;
/// Longest horizon (frames).
pub const MAX_FRAMES: usize = 100_000;
/// Duration of the first keypose of a past (the original's placeholder).
pub const FIRST_DURATION: usize = 10;
/// Upper edges (inclusive, frames) of duration classes 0-3; class 4 is above.
pub const DURATION_EDGES: [usize; 4] = [5, 10, 14, 25];
const SOFT: [[f32; 5]; 5] = [
    [0.9, 0.1, 0.0, 0.0, 0.0],
    [0.1, 0.8, 0.1, 0.0, 0.0],
    [0.0, 0.1, 0.8, 0.1, 0.0],
    [0.0, 0.0, 0.1, 0.8, 0.1],
    [0.0, 0.0, 0.0, 0.1, 0.9],
];
const MAX_SCALE_EPS: f64 = 1e-7;

/// How the frames of a past become tokens (thesis Table 5.6; metadata `humomo.tokens`, default
/// `keyposes`; `humomo.data.keypose_tokens.candidate_frames` is the Python twin).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TokenScheme {
    /// Keyposes at the model's threshold, pruned (the thesis' method).
    Keyposes,
    /// Every `step`-th frame, counted back from the last one; not pruned.
    Naive { step: usize },
    /// The same grid, pruned.
    NaivePruned { step: usize },
    /// Every frame, pruned (a run of one label keeps its two ends).
    EveryPose,
}

impl TokenScheme {
    /// The metadata name (`keyposes`, `naive`, `naive-pruned`, `every-pose`).
    pub fn name(&self) -> &'static str {
        match self {
            TokenScheme::Keyposes => "keyposes",
            TokenScheme::Naive { .. } => "naive",
            TokenScheme::NaivePruned { .. } => "naive-pruned",
            TokenScheme::EveryPose => "every-pose",
        }
    }

    /// Whether labels are pruned after the frames are chosen.
    pub fn pruned(&self) -> bool {
        !matches!(self, TokenScheme::Naive { .. })
    }

    fn from_model(model: &Model) -> Result<TokenScheme> {
        let Some(name) = model.metadata().get("humomo.tokens") else { return Ok(TokenScheme::Keyposes) };
        let step = || meta_usize(model, "humomo.token_step", MAX_PAST_FRAMES);
        match name.as_str() {
            "keyposes" => Ok(TokenScheme::Keyposes),
            "naive" => Ok(TokenScheme::Naive { step: step()? }),
            "naive-pruned" => Ok(TokenScheme::NaivePruned { step: step()? }),
            "every-pose" => Ok(TokenScheme::EveryPose),
            other => Err(sig(model, format!("metadata humomo.tokens = {other:?}; expected keyposes, naive, naive-pruned or every-pose"))),
        }
    }
}

/// What an exported keypose model works with (from its metadata, checked against the graph).
#[derive(Debug, Clone, PartialEq)]
pub struct KeyposeInfo {
    /// `humomo.name`, else the file stem.
    pub name: String,
    /// `h36m` or `cmu`.
    pub dataset: String,
    /// Clusters (K).
    pub clusters: usize,
    /// GRU width (H).
    pub hidden: usize,
    /// Cells (3).
    pub layers: usize,
    /// Values per pose vector (D = 3 x used joints).
    pub dims: usize,
    /// Joints of the full skeleton kept in the pose vector, in order.
    pub joints: Vec<usize>,
    /// Joints of the full skeleton (32 Human3.6M, 38 CMU).
    pub skeleton_joints: usize,
    /// Frame rate of the durations (frames per second).
    pub fps: f64,
    /// Keypose threshold (mm, norm of the whole pose-vector difference).
    pub threshold: f64,
    /// Token temperature (0.03).
    pub token_temperature: f64,
    /// Observed keyposes read (7).
    pub observed: usize,
    /// Frames each duration class decodes to for the fed-back vector (3, 6, 12, 16, 25).
    pub duration_frames: [usize; 5],
    /// Frames each duration class spans in the synthesised motion.
    pub synth_frames: [usize; 5],
    /// How a past's frames become tokens.
    pub tokens: TokenScheme,
}

/// The tokens of one past (step 1 of the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Observed {
    /// Labels of the `observed` keyposes.
    pub labels: Vec<usize>,
    /// Their durations (frames since the previous keypose).
    pub durations: Vec<usize>,
    /// Their frame indices in the past.
    pub frames: Vec<usize>,
    /// Soft distributions, `(observed, K)` row-major.
    pub distributions: Vec<f32>,
    /// The pose vector of the last observed frame (mm).
    pub last_pose: Vec<f64>,
    /// How many leading tokens repeat the first keypose.
    pub padded: usize,
}

/// How to sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleOptions {
    /// Futures to draw (n >= 1).
    pub samples: usize,
    /// Frames after the last observed one (>= 1).
    pub frames: usize,
    /// Sampling temperature (> 0; the original's 0.3).
    pub temperature: f64,
    /// Seed of the random streams.
    pub seed: u64,
}

/// Sampled futures.
#[derive(Debug, Clone)]
pub struct Futures {
    /// `(samples, frames, dims)` row-major, mm.
    pub poses: Vec<f32>,
    /// Futures.
    pub samples: usize,
    /// Frames per future.
    pub frames: usize,
    /// Values per pose vector.
    pub dims: usize,
    /// Per sample: the sampled labels of its future keyposes.
    pub labels: Vec<Vec<usize>>,
    /// Per sample: the sampled duration classes.
    pub classes: Vec<Vec<usize>>,
    /// Per sample: the durations used in the synthesis (frames).
    pub durations: Vec<Vec<usize>>,
    /// Per sample: the uniforms drawn, `(label, duration)` per keypose.
    pub uniforms: Vec<Vec<[f64; 2]>>,
}

/// A loaded keypose model.
#[derive(Debug)]
pub struct KeyposeSampler {
    model: Model,
    info: KeyposeInfo,
    /// `(K, D)` centres, mm.
    centres: Vec<f64>,
    /// `(K, K)` soft distribution each label is fed back as.
    fed: Vec<f32>,
}

pub(crate) fn sig(model: &Model, message: String) -> Error {
    Error::Signature { path: model.path().to_path_buf(), message }
}

pub(crate) fn meta<'a>(model: &'a Model, key: &str) -> Result<&'a str> {
    model
        .metadata()
        .get(key)
        .map(|s| s.as_str())
        .ok_or_else(|| sig(model, format!("no metadata {key}: not an exported humomo keypose model")))
}

pub(crate) fn meta_usize(model: &Model, key: &str, max: usize) -> Result<usize> {
    let v = meta(model, key)?;
    match v.trim().parse::<usize>() {
        Ok(n) if n >= 1 && n <= max => Ok(n),
        _ => Err(sig(model, format!("metadata {key} = {v:?} is not an integer in 1..={max}"))),
    }
}

fn meta_f64(model: &Model, key: &str) -> Result<f64> {
    let v = meta(model, key)?;
    match v.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(sig(model, format!("metadata {key} = {v:?} is not a positive number"))),
    }
}

fn meta_list(model: &Model, key: &str, max: usize) -> Result<Vec<usize>> {
    meta(model, key)?
        .split(',')
        .map(|s| match s.trim().parse::<usize>() {
            Ok(n) if n <= max => Ok(n),
            _ => Err(sig(model, format!("metadata {key}: {s:?} is not an integer in 0..={max}"))),
        })
        .collect()
}

fn five(model: &Model, key: &str) -> Result<[usize; 5]> {
    let v = meta_list(model, key, 10_000)?;
    if v.len() != 5 || v.contains(&0) {
        return Err(sig(model, format!("metadata {key}: expected 5 positive frame counts, got {v:?}")));
    }
    Ok([v[0], v[1], v[2], v[3], v[4]])
}

/// Centres from the hex text of little-endian float32 values.
fn parse_centres(model: &Model, k: usize, d: usize) -> Result<Vec<f64>> {
    let hex = meta(model, "humomo.centres_f32le")?.trim().as_bytes();
    if hex.len() != 8 * k * d {
        return Err(sig(model, format!("metadata humomo.centres_f32le: {} hex digits, expected {} ({k} x {d} float32)", hex.len(), 8 * k * d)));
    }
    let nib = |c: u8| -> Option<u8> {
        match c {
            b'0'..=b'9' => Some(c - b'0'),
            b'a'..=b'f' => Some(c - b'a' + 10),
            b'A'..=b'F' => Some(c - b'A' + 10),
            _ => None,
        }
    };
    let mut out = Vec::with_capacity(k * d);
    for chunk in hex.chunks_exact(8) {
        let mut b = [0u8; 4];
        for (i, slot) in b.iter_mut().enumerate() {
            match (nib(chunk[2 * i]), nib(chunk[2 * i + 1])) {
                (Some(h), Some(l)) => *slot = (h << 4) | l,
                _ => return Err(sig(model, "metadata humomo.centres_f32le is not hexadecimal".into())),
            }
        }
        let v = f32::from_le_bytes(b);
        if !v.is_finite() {
            return Err(sig(model, "metadata humomo.centres_f32le holds a NaN or infinite centre value".into()));
        }
        out.push(v as f64);
    }
    Ok(out)
}

/// The duration class of `frames` (0-4).
pub fn duration_class(frames: usize) -> usize {
    DURATION_EDGES.iter().position(|&e| frames <= e).unwrap_or(4)
}

/// `softmax(s / t)` of the scaled negative distances of `x (D)` to the centres `(K, D)`, f64.
fn soft_distribution(x: &[f64], centres: &[f64], d: usize, t: f64, out: &mut [f64]) {
    let mut max = 0f64;
    for (o, c) in out.iter_mut().zip(centres.chunks_exact(d)) {
        let s: f64 = x.iter().zip(c).map(|(a, b)| (a - b) * (a - b)).sum();
        *o = s.sqrt();
        max = max.max(*o);
    }
    let scale = 1.0 / (max + MAX_SCALE_EPS);
    let mut zmax = f64::NEG_INFINITY;
    for o in out.iter_mut() {
        *o = -*o * scale / t;
        zmax = zmax.max(*o);
    }
    let mut sum = 0.0;
    for o in out.iter_mut() {
        *o = (*o - zmax).exp();
        sum += *o;
    }
    for o in out.iter_mut() {
        *o /= sum;
    }
}

/// SplitMix64: one stream per sample.
#[derive(Debug, Clone)]
struct SplitMix(u64);

impl SplitMix {
    fn new(seed: u64, sample: u64) -> SplitMix {
        let mut s = SplitMix(seed ^ 0x6a09_e667_f3bc_c909);
        s.0 = s.next_u64().wrapping_add(sample.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        s
    }
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1), 53 bits.
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// Index drawn from `softmax(logits / t)` by the inverse CDF of `u` (f64 arithmetic).
pub fn draw(logits: &[f32], t: f64, u: f64, work: &mut Vec<f64>) -> usize {
    work.clear();
    let zmax = logits.iter().fold(f64::NEG_INFINITY, |m, &v| m.max(v as f64 / t));
    let mut sum = 0.0;
    for &v in logits {
        let p = (v as f64 / t - zmax).exp();
        sum += p;
        work.push(sum);
    }
    let target = u * sum;
    work.iter().position(|&c| c > target).unwrap_or(logits.len() - 1)
}

impl KeyposeSampler {
    /// Load an exported keypose model.
    pub fn load(path: impl AsRef<Path>, opts: &ModelOptions) -> Result<KeyposeSampler> {
        KeyposeSampler::from_model(Model::load(path, opts)?)
    }

    /// Check a loaded model against the contract (module docs) and read its sizes and centres.
    pub fn from_model(model: Model) -> Result<KeyposeSampler> {
        let task = meta(&model, "humomo.task")?;
        if task != "keypose-sampler" {
            return Err(sig(&model, format!("metadata humomo.task = {task:?}; expected \"keypose-sampler\"")));
        }
        let clusters = meta_usize(&model, "humomo.clusters", 100_000)?;
        let hidden = meta_usize(&model, "humomo.hidden", 100_000)?;
        let layers = meta_usize(&model, "humomo.layers", 100)?;
        let skeleton_joints = meta_usize(&model, "humomo.skeleton_joints", 10_000)?;
        let joints = meta_list(&model, "humomo.joints", skeleton_joints - 1)?;
        if joints.is_empty() {
            return Err(sig(&model, "metadata humomo.joints is empty".into()));
        }
        let dims = 3 * joints.len();
        if clusters < 2 {
            return Err(sig(&model, "metadata humomo.clusters must be >= 2".into()));
        }
        let info = KeyposeInfo {
            name: model.metadata().get("humomo.name").cloned().unwrap_or_else(|| {
                model.path().file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
            }),
            dataset: meta(&model, "humomo.dataset")?.to_string(),
            clusters,
            hidden,
            layers,
            dims,
            joints,
            skeleton_joints,
            fps: meta_f64(&model, "humomo.fps")?,
            threshold: meta_f64(&model, "humomo.threshold")?,
            token_temperature: meta_f64(&model, "humomo.token_temperature")?,
            observed: meta_usize(&model, "humomo.observed", 10_000)?,
            duration_frames: five(&model, "humomo.duration_frames")?,
            synth_frames: five(&model, "humomo.synth_frames")?,
            tokens: TokenScheme::from_model(&model)?,
        };
        if model.inputs().len() != 3 {
            return Err(sig(&model, format!("a keypose model has the inputs {INPUTS:?}; this one has {}", model.inputs().len())));
        }
        let check = |name: &str, input: bool, want: &[Option<usize>]| -> Result<()> {
            let t = if input { model.input(name)? } else { model.output(name)? };
            if !t.is_f32 {
                return Err(sig(&model, format!("{name:?} is {}, expected Float32", t.element_type)));
            }
            let ok = t.shape.len() == want.len()
                && t.shape.iter().zip(want).all(|(g, w)| match (g, w) {
                    (Some(g), Some(w)) => g == w,
                    _ => true,
                });
            if !ok {
                return Err(sig(&model, format!("{name:?} has shape {}, expected {want:?} (None: any)", t.shape_text())));
            }
            Ok(())
        };
        let (k, h, l) = (clusters, hidden, layers);
        check(INPUTS[0], true, &[None, Some(k)])?;
        check(INPUTS[1], true, &[None, Some(DURATION_CLASSES)])?;
        check(INPUTS[2], true, &[Some(l), None, Some(h)])?;
        check(OUTPUTS[0], false, &[None, Some(k)])?;
        check(OUTPUTS[1], false, &[None, Some(DURATION_CLASSES)])?;
        check(OUTPUTS[2], false, &[Some(l), None, Some(h)])?;
        let centres = parse_centres(&model, k, dims)?;
        let mut fed = vec![0f32; k * k];
        let mut row = vec![0f64; k];
        for i in 0..k {
            soft_distribution(&centres[i * dims..(i + 1) * dims], &centres, dims, info.token_temperature, &mut row);
            for (o, &v) in fed[i * k..(i + 1) * k].iter_mut().zip(&row) {
                *o = v as f32;
            }
        }
        Ok(KeyposeSampler { model, info, centres, fed })
    }

    /// The sizes and settings the model works with.
    pub fn info(&self) -> &KeyposeInfo {
        &self.info
    }

    /// The underlying ONNX model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The cluster centres, `(K, D)` row-major, mm.
    pub fn centres(&self) -> &[f64] {
        &self.centres
    }

    /// Pose vectors `(T, D)` of a past given as full-skeleton positions (`features = 3 x
    /// skeleton_joints`, the joints of `info.joints` kept; Human3.6M frames whose head (joint 14)
    /// is below the right foot (joint 3) get their vertical coordinate, index 2, negated first) or
    /// as pose vectors already (`features = D`).
    fn pose_vectors(&self, past: &[f64], frames: usize, features: usize) -> Result<Vec<f64>> {
        let i = &self.info;
        if features == i.dims {
            return Ok(past.to_vec());
        }
        if features != 3 * i.skeleton_joints {
            return Err(Error::InputShape {
                arg: "past".into(),
                message: format!(
                    "expected (frames, {}, 3) full-skeleton positions or (frames, {}) pose vectors of the {} joints {:?}, got {features} values per frame",
                    i.skeleton_joints, i.dims, i.dims / 3, i.joints
                ),
            });
        }
        let mut out = Vec::with_capacity(frames * i.dims);
        let flip_rule = i.dataset == "h36m" && i.skeleton_joints > 14;
        for f in 0..frames {
            let p = &past[f * features..(f + 1) * features];
            let flip = flip_rule && p[14 * 3 + 2] < p[3 * 3 + 2];
            for &j in &i.joints {
                out.push(p[3 * j]);
                out.push(p[3 * j + 1]);
                out.push(if flip { -p[3 * j + 2] } else { p[3 * j + 2] });
            }
        }
        Ok(out)
    }

    /// The tokens of a past, `(frames, features)` row-major mm (module docs, step 1; `features`
    /// as [`KeyposeSampler::pose_vectors`]). Errors: fewer than 2 or more than
    /// [`MAX_PAST_FRAMES`] frames, a wrong width, a NaN or infinite value.
    pub fn observe(&self, past: &[f64], frames: usize, features: usize) -> Result<Observed> {
        let i = &self.info;
        if !(2..=MAX_PAST_FRAMES).contains(&frames) {
            return Err(Error::InputShape {
                arg: "past".into(),
                message: format!("{frames} frames; a past has 2 to {MAX_PAST_FRAMES} frames (its keyposes, and the last frame)"),
            });
        }
        if features == 0 || past.len() != frames * features {
            return Err(Error::InputShape { arg: "past".into(), message: format!("{} values for {frames} frames x {features}", past.len()) });
        }
        if let Some((at, v)) = past.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::NonFinite { arg: "past".into(), value: *v as f32, at: format!("frame {}, value {}", at / features, at % features) });
        }
        let x = self.pose_vectors(past, frames, features)?;
        let d = i.dims;
        let core = |e: humomo_core::Error| Error::Argument { arg: "past".into(), message: e.to_string() };
        let last = frames - 1;
        let mut idx = match i.tokens {
            TokenScheme::Keyposes => {
                let head = Seq::new("past", &x[..last * d], last, d).map_err(core)?;
                humomo_core::keyposes(&head, i.threshold).map_err(core)?
            }
            // The grid runs through the last frame: last - step, last - 2 step, ... >= 0.
            TokenScheme::Naive { step } | TokenScheme::NaivePruned { step } => {
                (1..=last / step).rev().map(|k| last - k * step).collect()
            }
            TokenScheme::EveryPose => (0..last).collect(),
        };
        idx.push(last);
        let mut kp = Vec::with_capacity(idx.len() * d);
        for &f in &idx {
            kp.extend_from_slice(&x[f * d..(f + 1) * d]);
        }
        let points = Seq::new("keyposes", &kp, idx.len(), d).map_err(core)?;
        let cents = Seq::new("centres", &self.centres, i.clusters, d).map_err(core)?;
        let (labels, _) = humomo_core::assign(&points, &cents).map_err(core)?;
        let keep = if i.tokens.pruned() { humomo_core::prune_keyposes(&idx, &labels).map_err(core)? } else { (0..idx.len()).collect() };
        let n = keep.len();
        let take: Vec<usize> = (n.saturating_sub(i.observed)..n).collect();
        let padded = i.observed - take.len();
        let rows: Vec<usize> = std::iter::repeat_n(0, padded).chain(take).collect();
        let mut out = Observed {
            labels: Vec::with_capacity(i.observed),
            durations: Vec::with_capacity(i.observed),
            frames: Vec::with_capacity(i.observed),
            distributions: Vec::with_capacity(i.observed * i.clusters),
            last_pose: x[(frames - 1) * d..].to_vec(),
            padded,
        };
        let mut dist = vec![0f64; i.clusters];
        for &r in &rows {
            let p = keep[r];
            out.labels.push(labels[p]);
            out.frames.push(idx[p]);
            out.durations.push(if r == 0 { FIRST_DURATION } else { idx[p] - idx[keep[r - 1]] });
            soft_distribution(&kp[p * d..(p + 1) * d], &self.centres, d, i.token_temperature, &mut dist);
            out.distributions.extend(dist.iter().map(|&v| v as f32));
        }
        Ok(out)
    }

    fn step(&self, labels: &[f32], durations: &[f32], hidden: &[f32], batch: usize) -> Result<(Vec<f32>, Vec<f32>, Vec<f32>)> {
        let i = &self.info;
        let mut out = self.model.run_f32_inputs(
            &[
                (INPUTS[0], &[batch, i.clusters], labels),
                (INPUTS[1], &[batch, DURATION_CLASSES], durations),
                (INPUTS[2], &[i.layers, batch, i.hidden], hidden),
            ],
            &OUTPUTS,
        )?;
        let h = out.pop().expect("3 outputs").1;
        let d = out.pop().expect("3 outputs").1;
        let l = out.pop().expect("3 outputs").1;
        if l.len() != batch * i.clusters || d.len() != batch * DURATION_CLASSES || h.len() != i.layers * batch * i.hidden {
            return Err(Error::Runtime { path: self.model.path().to_path_buf(), message: "the step returned outputs of unexpected sizes".into() });
        }
        if l.iter().chain(&d).chain(&h).any(|v| !v.is_finite()) {
            return Err(Error::Runtime { path: self.model.path().to_path_buf(), message: "the step returned NaN or infinite values".into() });
        }
        Ok((l, d, h))
    }

    /// Draw futures after the observed tokens (module docs, steps 2-3).
    pub fn sample(&self, obs: &Observed, opts: &SampleOptions) -> Result<Futures> {
        let i = &self.info;
        let (k, d, hsz, layers) = (i.clusters, i.dims, i.hidden, i.layers);
        let n = opts.samples;
        if n == 0 || n > MAX_SAMPLES {
            return Err(Error::Argument { arg: "n".into(), message: format!("must be in 1..={MAX_SAMPLES}, got {n}") });
        }
        if opts.frames == 0 || opts.frames > MAX_FRAMES {
            return Err(Error::Argument { arg: "frames".into(), message: format!("must be in 1..={MAX_FRAMES}, got {}", opts.frames) });
        }
        if !(opts.temperature.is_finite() && opts.temperature > 0.0) {
            return Err(Error::Argument { arg: "temperature".into(), message: format!("must be finite and > 0, got {}", opts.temperature) });
        }
        if obs.labels.len() != i.observed || obs.distributions.len() != i.observed * k || obs.last_pose.len() != d {
            return Err(Error::Argument { arg: "observed".into(), message: format!("tokens of another model (expected {} keyposes of {k} clusters)", i.observed) });
        }
        // Observed tokens, batch 1.
        let mut hidden = vec![0f32; layers * hsz];
        let mut logits = (Vec::new(), Vec::new());
        for s in 0..i.observed {
            let dv = SOFT[duration_class(obs.durations[s])];
            let (l, dl, h) = self.step(&obs.distributions[s * k..(s + 1) * k], &dv, &hidden, 1)?;
            hidden = h;
            logits = (l, dl);
        }
        // Copy the state to the n samples: (layers, 1, H) -> (layers, n, H).
        let mut h = vec![0f32; layers * n * hsz];
        for l in 0..layers {
            for b in 0..n {
                h[(l * n + b) * hsz..(l * n + b + 1) * hsz].copy_from_slice(&hidden[l * hsz..(l + 1) * hsz]);
            }
        }
        let mut label_logits: Vec<f32> = (0..n).flat_map(|_| logits.0.iter().copied()).collect();
        let mut dur_logits: Vec<f32> = (0..n).flat_map(|_| logits.1.iter().copied()).collect();
        let mut rng: Vec<SplitMix> = (0..n as u64).map(|b| SplitMix::new(opts.seed, b)).collect();
        let mut f = Futures {
            poses: vec![0f32; n * opts.frames * d],
            samples: n,
            frames: opts.frames,
            dims: d,
            labels: vec![Vec::new(); n],
            classes: vec![Vec::new(); n],
            durations: vec![Vec::new(); n],
            uniforms: vec![Vec::new(); n],
        };
        let mut covered = vec![0usize; n];
        let mut work = Vec::with_capacity(k);
        let min_synth = *i.synth_frames.iter().min().expect("5 classes");
        let max_steps = opts.frames / min_synth + 2;
        // Only the samples that still need frames run the next step (rows gathered, then
        // scattered back), so the batch shrinks as samples finish.
        let mut active: Vec<usize> = Vec::with_capacity(n);
        let (mut in_l, mut in_d, mut h_act) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..max_steps {
            active.clear();
            for b in 0..n {
                if covered[b] >= opts.frames {
                    continue;
                }
                let (ul, ud) = (rng[b].uniform(), rng[b].uniform());
                let lab = draw(&label_logits[b * k..(b + 1) * k], opts.temperature, ul, &mut work);
                let cls = draw(&dur_logits[b * DURATION_CLASSES..(b + 1) * DURATION_CLASSES], opts.temperature, ud, &mut work);
                f.labels[b].push(lab);
                f.classes[b].push(cls);
                f.durations[b].push(i.synth_frames[cls]);
                f.uniforms[b].push([ul, ud]);
                covered[b] += i.synth_frames[cls];
                if covered[b] < opts.frames {
                    active.push(b);
                }
            }
            let m = active.len();
            if m == 0 {
                break;
            }
            in_l.clear();
            in_d.clear();
            h_act.clear();
            for &b in &active {
                let (lab, cls) = (*f.labels[b].last().expect("drawn"), *f.classes[b].last().expect("drawn"));
                in_l.extend_from_slice(&self.fed[lab * k..(lab + 1) * k]);
                in_d.extend_from_slice(&SOFT[duration_class(i.duration_frames[cls])]);
            }
            for l in 0..layers {
                for &b in &active {
                    h_act.extend_from_slice(&h[(l * n + b) * hsz..(l * n + b + 1) * hsz]);
                }
            }
            let (lo, dl, hh) = self.step(&in_l, &in_d, &h_act, m)?;
            for (r, &b) in active.iter().enumerate() {
                label_logits[b * k..(b + 1) * k].copy_from_slice(&lo[r * k..(r + 1) * k]);
                dur_logits[b * DURATION_CLASSES..(b + 1) * DURATION_CLASSES]
                    .copy_from_slice(&dl[r * DURATION_CLASSES..(r + 1) * DURATION_CLASSES]);
                for l in 0..layers {
                    h[(l * n + b) * hsz..(l * n + b + 1) * hsz].copy_from_slice(&hh[(l * m + r) * hsz..(l * m + r + 1) * hsz]);
                }
            }
        }
        // Synthesis: linear interpolation between the last observed pose and the centres.
        let mut prev = vec![0f64; d];
        for b in 0..n {
            prev.copy_from_slice(&obs.last_pose);
            let out = &mut f.poses[b * opts.frames * d..(b + 1) * opts.frames * d];
            let mut t = 0usize;
            'keyposes: for (&lab, &dur) in f.labels[b].iter().zip(&f.durations[b]) {
                let c = &self.centres[lab * d..(lab + 1) * d];
                for s in 1..=dur {
                    if t == opts.frames {
                        break 'keyposes;
                    }
                    let w = s as f64 / (dur + 1) as f64;
                    for (o, (&p, &cv)) in out[t * d..(t + 1) * d].iter_mut().zip(prev.iter().zip(c)) {
                        *o = (p + w * (cv - p)) as f32;
                    }
                    t += 1;
                }
                prev.copy_from_slice(c);
            }
            debug_assert_eq!(t, opts.frames);
        }
        Ok(f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_match_the_original_edges() {
        let want = [(0, 0), (5, 0), (6, 1), (10, 1), (11, 2), (14, 2), (15, 3), (25, 3), (26, 4), (280, 4)];
        for (frames, cls) in want {
            assert_eq!(duration_class(frames), cls, "{frames} frames");
        }
        // class 4 decodes to 25 frames, which is class 3 again (the original's quirk)
        assert_eq!(duration_class(25), 3);
    }

    #[test]
    fn draw_is_the_inverse_cdf() {
        let mut w = Vec::new();
        let logits = [0.0f32, (3.0f32).ln(), 0.0];
        // probabilities 0.2, 0.6, 0.2 at t = 1
        assert_eq!(draw(&logits, 1.0, 0.0, &mut w), 0);
        assert_eq!(draw(&logits, 1.0, 0.199, &mut w), 0);
        assert_eq!(draw(&logits, 1.0, 0.201, &mut w), 1);
        assert_eq!(draw(&logits, 1.0, 0.799, &mut w), 1);
        assert_eq!(draw(&logits, 1.0, 0.801, &mut w), 2);
        assert_eq!(draw(&logits, 1.0, 0.999_999, &mut w), 2);
        // a low temperature sharpens towards the argmax
        assert_eq!(draw(&logits, 0.01, 0.01, &mut w), 1);
        assert_eq!(draw(&logits, 0.01, 0.99, &mut w), 1);
    }

    #[test]
    fn streams_are_seeded_and_independent() {
        let a: Vec<f64> = (0..5).map(|_| 0.0).scan(SplitMix::new(7, 0), |r, _| Some(r.uniform())).collect();
        let b: Vec<f64> = (0..5).map(|_| 0.0).scan(SplitMix::new(7, 0), |r, _| Some(r.uniform())).collect();
        let c: Vec<f64> = (0..5).map(|_| 0.0).scan(SplitMix::new(7, 1), |r, _| Some(r.uniform())).collect();
        let e: Vec<f64> = (0..5).map(|_| 0.0).scan(SplitMix::new(8, 0), |r, _| Some(r.uniform())).collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, e);
        assert!(a.iter().chain(&c).all(|&u| (0.0..1.0).contains(&u)));
        // mean of many draws near 1/2
        let mut r = SplitMix::new(1, 2);
        let m: f64 = (0..100_000).map(|_| r.uniform()).sum::<f64>() / 100_000.0;
        assert!((m - 0.5).abs() < 0.005, "{m}");
    }

    #[test]
    fn soft_distribution_peaks_at_the_own_centre() {
        let centres = [0.0, 0.0, 3.0, 4.0, 6.0, 8.0]; // 3 centres in 2-D
        let mut out = [0.0; 3];
        soft_distribution(&[0.0, 0.0], &centres, 2, 0.03, &mut out);
        // s = -(0, 5, 10) / 10 -> softmax((0, -0.5, -1) / 0.03)
        let z = [0.0f64, -0.5 / 0.03, -1.0 / 0.03];
        let sum: f64 = z.iter().map(|v| v.exp()).sum();
        for (o, v) in out.iter().zip(z) {
            assert!((o - v.exp() / sum).abs() < 1e-12);
        }
    }
}
