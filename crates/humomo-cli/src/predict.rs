//! `humomo predict`: run an exported ONNX motion predictor on poses stored as .npy.

use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use ndarray::{ArrayD, Ix3, Ix4};
use ndarray_npy::WriteNpyExt;
use serde_json::json;

use humomo_infer::{runtime, ModelOptions, Predictor};

/// Arguments of `humomo predict`.
#[derive(Args)]
pub struct PredictArgs {
    /// The predictor model: an .onnx file (input `past` (B, T_in, J*3), output `future`, mm),
    /// or the name of a committed model (e.g. tim-gcn-h36m-long), looked up in
    /// $HUMOMO_MODELS_DIR (set by the Python package's `humomo` command).
    #[arg(long)]
    model: PathBuf,
    /// Past poses (.npy, float32 or float64, mm): (T, J, 3) or (B, T, J, 3). Only the last
    /// T_in frames are used.
    #[arg(long)]
    input: PathBuf,
    /// Future frames to predict (rolled out autoregressively beyond the model's T_out).
    #[arg(long, default_value_t = 25)]
    horizon: usize,
    /// Where to write the prediction (.npy, float32, mm): (horizon, J, 3) or (B, horizon, J, 3),
    /// the rank of the input.
    #[arg(long)]
    out: PathBuf,
    /// ONNX Runtime threads per operator (1: run on the calling thread, lowest latency).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// The ONNX Runtime library (libonnxruntime.so*). Default: ORT_DYLIB_PATH, else found in
    /// the Python environment's onnxruntime package (active venv, ./.venv, python3 on PATH).
    #[arg(long, value_name = "FILE")]
    ort_lib: Option<PathBuf>,
}

/// Read a float .npy array as float32, by the checked reader of
/// `humomo_core::npy` (the header is checked against the payload first).
fn read_poses(path: &Path) -> Result<ArrayD<f32>, String> {
    let (vals, shape) = humomo_core::npy::read_npy(path).map_err(|e| e.to_string())?;
    ArrayD::from_shape_vec(ndarray::IxDyn(&shape), vals.into_iter().map(|v| v as f32).collect())
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// The model file: `model` itself if it exists or looks like a path, else
/// `$HUMOMO_MODELS_DIR/<model>.onnx` (predictors) or `$HUMOMO_MODELS_DIR/keypose/<model>.onnx`
/// (keypose models) for a bare committed-model name.
pub(crate) fn resolve_model(model: &Path) -> Result<PathBuf, String> {
    let bare = model.extension().is_none() && model.components().count() == 1;
    if model.exists() || !bare {
        return Ok(model.to_path_buf());
    }
    match std::env::var_os("HUMOMO_MODELS_DIR") {
        Some(dir) => {
            // Predictors lie in the folder itself, keypose models in its keypose/ subfolder.
            let dir = Path::new(&dir);
            let file = model.with_extension("onnx");
            match [dir.join(&file), dir.join("keypose").join(&file)].into_iter().find(|p| p.is_file()) {
                Some(p) => Ok(p),
                None => Err(format!("--model: no file {} and no committed model {} in {}", model.display(), model.display(), dir.display())),
            }
        }
        None => Err(format!(
            "--model: no file {}; to use a committed model by name, run the Python package's `humomo` (or set HUMOMO_MODELS_DIR)",
            model.display()
        )),
    }
}

/// Write `out` through a temporary file in the same folder, renamed into
/// place when complete: an error leaves no half-written file behind.
pub(crate) fn write_atomic(out: &Path, write: impl FnOnce(&mut BufWriter<std::fs::File>) -> Result<(), String>) -> Result<(), String> {
    let name = out.file_name().ok_or_else(|| format!("{}: not a file name", out.display()))?;
    let tmp = out.with_file_name(format!(".{}.tmp{}", name.to_string_lossy(), std::process::id()));
    let res = (|| {
        let file = std::fs::File::create(&tmp).map_err(|e| e.to_string())?;
        let mut w = BufWriter::new(file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| e.to_string())?;
        file.sync_all().map_err(|e| e.to_string())?;
        std::fs::rename(&tmp, out).map_err(|e| e.to_string())
    })();
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res.map_err(|e| format!("{}: {e}", out.display()))
}

/// Run `humomo predict`: prints a JSON summary on success.
pub fn run(a: PredictArgs) -> Result<(), String> {
    let lib = match &a.ort_lib {
        Some(p) => runtime::init_from(p),
        None => runtime::init(&[]),
    }
    .map_err(|e| e.to_string())?;
    let opts = ModelOptions { intra_threads: a.threads, ..Default::default() };
    let model = resolve_model(&a.model)?;
    let t0 = Instant::now();
    let p = Predictor::load(&model, &opts).map_err(|e| e.to_string())?;
    let load_s = t0.elapsed().as_secs_f64();
    let past = read_poses(&a.input)?;
    let in_shape = past.shape().to_vec();
    let err = |e: humomo_infer::Error| match e {
        humomo_infer::Error::InputShape { .. } | humomo_infer::Error::NonFinite { .. } => format!("{}: {e}", a.input.display()),
        e => e.to_string(),
    };
    let t1 = Instant::now();
    let out: ArrayD<f32> = match past.ndim() {
        3 => p.predict_one(past.view().into_dimensionality::<Ix3>().expect("ndim checked"), a.horizon).map_err(err)?.into_dyn(),
        4 => p.predict(past.view().into_dimensionality::<Ix4>().expect("ndim checked"), a.horizon).map_err(err)?.into_dyn(),
        n => {
            return Err(format!(
                "{}: expected poses of shape (frames, joints, 3) or (batch, frames, joints, 3), got {n}-D with shape {in_shape:?}",
                a.input.display()
            ))
        }
    };
    let predict_s = t1.elapsed().as_secs_f64();
    write_atomic(&a.out, |w| out.write_npy(w).map_err(|e| e.to_string()))?;
    let info = p.info();
    let summary = json!({
        "model": model.display().to_string(),
        "name": info.name,
        "input_frames": info.input_frames,
        "output_frames": info.output_frames,
        "joints": info.joints,
        "input": a.input.display().to_string(),
        "input_shape": in_shape,
        "horizon": a.horizon,
        "out": a.out.display().to_string(),
        "output_shape": out.shape(),
        "threads": a.threads,
        "onnxruntime": lib.display().to_string(),
        "load_s": load_s,
        "predict_s": predict_s,
    });
    println!("{summary}");
    Ok(())
}
