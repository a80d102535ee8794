//! `humomo-infer`: run exported ONNX motion predictors from Rust through ONNX Runtime.
//!
//! ONNX Runtime comes from the PyPI `onnxruntime` wheel's `libonnxruntime.so*`, found and
//! loaded at run time ([`runtime`]; `ORT_DYLIB_PATH` overrides). Nothing is linked or
//! downloaded at build time.
//!
//! - [`Model`]: any float32 ONNX model, one session, `Send + Sync`.
//! - [`Predictor`]: the motion-prediction contract on top (`past (B, T_in, J*3)` ->
//!   `future (B, T_out, J*3)`, mm, metadata `humomo.*`), with autoregressive rollout to
//!   any horizon and input validation.
//! - [`FeedbackModel`]: exercise feedback (thesis chapter 6): one repetition in, class scores
//!   and the corrected repetition out, the time DCT done here around the exported network.
//! - [`KeyposeSampler`]: long-term prediction with keyposes (thesis chapter 5): the tokens of a
//!   past, many sampled futures from an exported KP-GRU step, synthesised to frames.
//!
//! ```no_run
//! use humomo_infer::{ModelOptions, Predictor};
//! let p = Predictor::load("model.onnx", &ModelOptions::default())?;
//! let past = ndarray::Array4::<f32>::zeros((1, p.info().input_frames, p.info().joints, 3));
//! let future = p.predict(past.view(), 25)?; // (1, 25, J, 3) mm
//! # Ok::<(), humomo_infer::Error>(())
//! ```

mod error;
pub mod feedback;
pub mod longterm;
pub mod model;
pub mod predictor;
pub mod refiner;
pub mod runtime;

pub use error::{Error, Result};
pub use feedback::{Assessment, FeedbackInfo, FeedbackModel};
pub use longterm::{Futures, KeyposeInfo, KeyposeSampler, Observed, SampleOptions, TokenScheme};
pub use model::{Model, ModelOptions, TensorInfo};
pub use predictor::{rollout, Predictor, PredictorInfo};
pub use refiner::{KeyposeRefiner, RefinerInfo};
