//! `humomo longterm`: sample many long-term futures of a past with an exported keypose model
//! (thesis chapter 5; `humomo_infer::longterm`).

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use ndarray::Array4;
use ndarray_npy::WriteNpyExt;
use serde_json::json;

use humomo_infer::{runtime, KeyposeRefiner, KeyposeSampler, ModelOptions, SampleOptions};

use crate::predict::{resolve_model, write_atomic};

/// Arguments of `humomo longterm`.
#[derive(Args)]
pub struct LongtermArgs {
    /// The keypose model: an .onnx file exported by `humomo.export.export_kp_gru_onnx`, or the
    /// name of a committed one (keypose-h36m, keypose-cmu), looked up in $HUMOMO_MODELS_DIR.
    #[arg(long)]
    model: PathBuf,
    /// The past (.npy, mm): (T, J, 3) full-skeleton positions (32 joints Human3.6M, 38 CMU), or
    /// (T, J_used, 3) / (T, 3 J_used) in the model's joints; its last frame is "now".
    #[arg(long)]
    input: PathBuf,
    /// Futures to sample.
    #[arg(long, default_value_t = 100)]
    samples: usize,
    /// Seconds to predict (frames = round(seconds x the model's fps)).
    #[arg(long, default_value_t = 5.0)]
    seconds: f64,
    /// Sampling temperature of labels and durations (> 0; the thesis' 0.3).
    #[arg(long, default_value_t = 0.3)]
    temperature: f64,
    /// Seed of the random streams (the same seed gives the same futures).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Where to write the futures (.npy, float32, mm): (samples, frames, J_used, 3), the frames
    /// after the last observed one.
    #[arg(long)]
    out: PathBuf,
    /// Refine the interpolated futures with a GCN refiner: an .onnx exported by
    /// `humomo.export.export_kp_refiner_onnx`, or a committed name (keypose-h36m-refiner).
    #[arg(long, value_name = "MODEL")]
    refiner: Option<PathBuf>,
    /// Also write the sampled keyposes (labels, duration classes, frames) as JSON here.
    #[arg(long, value_name = "FILE")]
    keyposes: Option<PathBuf>,
    /// ONNX Runtime threads per operator (1: run on the calling thread).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// The ONNX Runtime library (libonnxruntime.so*). Default: ORT_DYLIB_PATH, else found in
    /// the Python environment's onnxruntime package.
    #[arg(long, value_name = "FILE")]
    ort_lib: Option<PathBuf>,
}

/// Run `humomo longterm`: prints a JSON summary on success.
pub fn run(a: LongtermArgs) -> Result<(), String> {
    if !(a.seconds.is_finite() && a.seconds > 0.0) {
        return Err(format!("--seconds: must be a positive number, got {}", a.seconds));
    }
    let lib = match &a.ort_lib {
        Some(p) => runtime::init_from(p),
        None => runtime::init(&[]),
    }
    .map_err(|e| e.to_string())?;
    let model = resolve_model(&a.model)?;
    let t0 = Instant::now();
    let s = KeyposeSampler::load(&model, &ModelOptions { intra_threads: a.threads, ..Default::default() }).map_err(|e| e.to_string())?;
    let refiner = match &a.refiner {
        Some(r) => {
            let path = resolve_model(r).map_err(|e| e.replacen("--model", "--refiner", 1))?;
            let r = KeyposeRefiner::load(&path, &ModelOptions { intra_threads: a.threads, ..Default::default() }).map_err(|e| e.to_string())?;
            if r.info().dims != s.info().dims || r.info().dataset != s.info().dataset {
                return Err(format!(
                    "--refiner: {} refines {} poses of {} values; the model {} samples {} poses of {}",
                    path.display(),
                    r.info().dataset,
                    r.info().dims,
                    s.info().name,
                    s.info().dataset,
                    s.info().dims
                ));
            }
            Some(r)
        }
        None => None,
    };
    let load_s = t0.elapsed().as_secs_f64();
    let info = s.info().clone();
    let (vals, shape) = humomo_core::npy::read_npy(&a.input).map_err(|e| e.to_string())?;
    let (frames, features) = match shape.as_slice() {
        [t, j, 3] => (*t, j * 3),
        [t, f] => (*t, *f),
        _ => return Err(format!("{}: expected a past of shape (frames, joints, 3) or (frames, features), got {shape:?}", a.input.display())),
    };
    let horizon = (a.seconds * info.fps).round() as usize;
    if horizon == 0 {
        return Err(format!("--seconds: {} s is less than one frame at {} fps", a.seconds, info.fps));
    }
    let err = |e: humomo_infer::Error| match e {
        humomo_infer::Error::InputShape { .. } | humomo_infer::Error::NonFinite { .. } => format!("{}: {e}", a.input.display()),
        humomo_infer::Error::Argument { ref arg, .. } if arg == "n" => format!("--samples: {e}"),
        humomo_infer::Error::Argument { ref arg, .. } if arg == "temperature" => format!("--temperature: {e}"),
        e => e.to_string(),
    };
    let t1 = Instant::now();
    let obs = s.observe(&vals, frames, features).map_err(err)?;
    let mut fut = s
        .sample(&obs, &SampleOptions { samples: a.samples, frames: horizon, temperature: a.temperature, seed: a.seed })
        .map_err(err)?;
    if let Some(r) = &refiner {
        r.refine_futures(&obs.last_pose, &mut fut).map_err(|e| e.to_string())?;
    }
    let sample_s = t1.elapsed().as_secs_f64();
    let j = info.dims / 3;
    let out = Array4::from_shape_vec((fut.samples, fut.frames, j, 3), fut.poses).map_err(|e| e.to_string())?;
    write_atomic(&a.out, |w| out.write_npy(w).map_err(|e| e.to_string()))?;
    if let Some(path) = &a.keyposes {
        let doc = json!({
            "observed": {"labels": obs.labels, "durations": obs.durations, "frames": obs.frames, "padded": obs.padded},
            "samples": (0..fut.samples).map(|b| json!({
                "labels": fut.labels[b], "classes": fut.classes[b], "frames": fut.durations[b],
            })).collect::<Vec<_>>(),
        });
        write_atomic(path, |w| serde_json::to_writer(w, &doc).map_err(|e| e.to_string()))?;
    }
    let keyposes: Vec<usize> = fut.labels.iter().map(|l| l.len()).collect();
    println!(
        "{}",
        json!({
            "model": model.display().to_string(),
            "name": info.name,
            "dataset": info.dataset,
            "input": a.input.display().to_string(),
            "input_shape": shape,
            "samples": fut.samples,
            "frames": fut.frames,
            "fps": info.fps,
            "out": a.out.display().to_string(),
            "output_shape": out.shape(),
            "observed_labels": obs.labels,
            "future_keyposes_mean": keyposes.iter().sum::<usize>() as f64 / keyposes.len() as f64,
            "refiner": refiner.as_ref().map(|r| r.info().name.clone()),
            "threads": a.threads,
            "onnxruntime": lib.display().to_string(),
            "load_s": load_s,
            "sample_s": sample_s,
        })
    );
    Ok(())
}
