//! [`Model`]: one ONNX Runtime session over a float32 model, safe to share between threads.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ort::session::builder::GraphOptimizationLevel;
use ort::session::Session;
use ort::value::{TensorElementType, TensorRef, ValueType};

use crate::error::{Error, Result};
use crate::runtime;

/// How to build a session.
#[derive(Debug, Clone)]
pub struct ModelOptions {
    /// Threads inside one operator (ONNX Runtime's intra-op pool). 1 (the default) runs on the
    /// calling thread with no pool, the lowest latency for one small window.
    pub intra_threads: usize,
    /// Apply all of ONNX Runtime's graph optimisations (default true); false keeps the graph
    /// as exported (level "disable"), for debugging numerical differences.
    pub optimize: bool,
    /// Folders searched for the runtime library right after `ORT_DYLIB_PATH` (see
    /// [`runtime::init`]); only the first model loaded in a process uses them.
    pub library_hints: Vec<PathBuf>,
}

impl Default for ModelOptions {
    fn default() -> Self {
        ModelOptions { intra_threads: 1, optimize: true, library_hints: Vec::new() }
    }
}

/// One input or output of a model: its name, element type and shape (`None`: dynamic axis).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TensorInfo {
    /// The graph's name for it.
    pub name: String,
    /// The element type as ONNX Runtime names it ("Float32", ...), or the value kind.
    pub element_type: String,
    /// True when it is a float32 tensor.
    pub is_f32: bool,
    /// The declared shape; `None` for a symbolic or unknown dimension.
    pub shape: Vec<Option<usize>>,
}

impl TensorInfo {
    fn from_outlet(name: &str, ty: &ValueType) -> Self {
        match ty {
            ValueType::Tensor { ty, shape, .. } => TensorInfo {
                name: name.to_string(),
                element_type: format!("{ty:?}"),
                is_f32: *ty == TensorElementType::Float32,
                shape: shape.iter().map(|&d| (d >= 0).then_some(d as usize)).collect(),
            },
            other => TensorInfo { name: name.to_string(), element_type: format!("{other:?}"), is_f32: false, shape: Vec::new() },
        }
    }

    /// The shape as text, dynamic axes written `?`: `(?, 50, 66)`.
    pub fn shape_text(&self) -> String {
        let dims: Vec<String> = self.shape.iter().map(|d| d.map_or("?".into(), |v| v.to_string())).collect();
        format!("({})", dims.join(", "))
    }
}

/// An ONNX model loaded into an ONNX Runtime session.
///
/// `Session::run` needs exclusive access, so the session sits behind a mutex: a `Model` is
/// `Send + Sync` and concurrent [`Model::run_f32`] calls on one model take turns.
pub struct Model {
    session: Mutex<Session>,
    path: PathBuf,
    inputs: Vec<TensorInfo>,
    outputs: Vec<TensorInfo>,
    metadata: BTreeMap<String, String>,
    intra_threads: usize,
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Model")
            .field("path", &self.path)
            .field("inputs", &self.inputs)
            .field("outputs", &self.outputs)
            .field("metadata", &self.metadata)
            .finish()
    }
}

fn ort_msg<R>(e: ort::Error<R>) -> String {
    e.message().to_string()
}

impl Model {
    /// Load the ONNX runtime (once per process, see [`runtime`]) and build a session from `path`.
    pub fn load(path: impl AsRef<Path>, opts: &ModelOptions) -> Result<Model> {
        let path = path.as_ref().to_path_buf();
        if opts.intra_threads == 0 {
            return Err(Error::Argument { arg: "intra_threads".into(), message: "must be >= 1".into() });
        }
        runtime::init(&opts.library_hints)?;
        if !path.exists() {
            return Err(Error::ModelNotFound(path));
        }
        if !path.is_file() {
            return Err(Error::BadModel { path, message: "is a directory, not a file".into() });
        }
        let bad = |message: String| Error::BadModel { path: path.clone(), message };
        let level = if opts.optimize { GraphOptimizationLevel::All } else { GraphOptimizationLevel::Disable };
        let session = Session::builder()
            .map_err(|e| bad(ort_msg(e)))?
            .with_intra_threads(opts.intra_threads)
            .map_err(|e| bad(ort_msg(e)))?
            .with_optimization_level(level)
            .map_err(|e| bad(ort_msg(e)))?
            .commit_from_file(&path)
            .map_err(|e| bad(ort_msg(e)))?;
        let inputs = session.inputs().iter().map(|o| TensorInfo::from_outlet(o.name(), o.dtype())).collect();
        let outputs = session.outputs().iter().map(|o| TensorInfo::from_outlet(o.name(), o.dtype())).collect();
        let mut metadata = BTreeMap::new();
        if let Ok(md) = session.metadata() {
            for key in md.custom_keys().unwrap_or_default() {
                if let Some(v) = md.custom(&key) {
                    metadata.insert(key, v);
                }
            }
        }
        Ok(Model { session: Mutex::new(session), path, inputs, outputs, metadata, intra_threads: opts.intra_threads })
    }

    /// The model file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The graph inputs, in order.
    pub fn inputs(&self) -> &[TensorInfo] {
        &self.inputs
    }

    /// The graph outputs, in order.
    pub fn outputs(&self) -> &[TensorInfo] {
        &self.outputs
    }

    /// The intra-op thread count the session was built with.
    pub fn intra_threads(&self) -> usize {
        self.intra_threads
    }

    /// The model's custom metadata (ONNX `metadata_props`).
    pub fn metadata(&self) -> &BTreeMap<String, String> {
        &self.metadata
    }

    fn signature_err(&self, message: String) -> Error {
        Error::Signature { path: self.path.clone(), message }
    }

    /// The input named `name`, or a [`Error::Signature`] listing the inputs there are.
    pub fn input(&self, name: &str) -> Result<&TensorInfo> {
        self.inputs.iter().find(|t| t.name == name).ok_or_else(|| {
            let names: Vec<&str> = self.inputs.iter().map(|t| t.name.as_str()).collect();
            self.signature_err(format!("has no input named {name:?}; its inputs are {names:?}"))
        })
    }

    /// The output named `name`, or a [`Error::Signature`] listing the outputs there are.
    pub fn output(&self, name: &str) -> Result<&TensorInfo> {
        self.outputs.iter().find(|t| t.name == name).ok_or_else(|| {
            let names: Vec<&str> = self.outputs.iter().map(|t| t.name.as_str()).collect();
            self.signature_err(format!("has no output named {name:?}; its outputs are {names:?}"))
        })
    }

    /// Run the model on one float32 input (row-major `data` of `shape`) and return the float32
    /// output `output` as (shape, row-major values). The model must have exactly one input;
    /// the shape is checked against its declared one first.
    pub fn run_f32(&self, input: &str, shape: &[usize], data: &[f32], output: &str) -> Result<(Vec<usize>, Vec<f32>)> {
        let mut outs = self.run_f32_outputs(input, shape, data, &[output])?;
        Ok(outs.pop().expect("one output asked, one returned"))
    }

    /// As [`Model::run_f32`], returning several float32 outputs, in the order of `outputs`.
    pub fn run_f32_outputs(&self, input: &str, shape: &[usize], data: &[f32], outputs: &[&str]) -> Result<Vec<(Vec<usize>, Vec<f32>)>> {
        if self.inputs.len() != 1 {
            return Err(self.signature_err(format!("has {} inputs; only single-input models are supported", self.inputs.len())));
        }
        self.run_f32_inputs(&[(input, shape, data)], outputs)
    }

    /// Run the model on several float32 inputs `(name, shape, row-major data)` (every input of
    /// the graph, each once) and return the float32 `outputs` as (shape, row-major values), in
    /// their order. Shapes are checked against the declared ones first.
    pub fn run_f32_inputs(&self, inputs: &[(&str, &[usize], &[f32])], outputs: &[&str]) -> Result<Vec<(Vec<usize>, Vec<f32>)>> {
        for output in outputs {
            self.output(output)?;
        }
        if inputs.len() != self.inputs.len() {
            let names: Vec<&str> = self.inputs.iter().map(|t| t.name.as_str()).collect();
            return Err(self.signature_err(format!("needs its {} inputs {names:?}; {} given", names.len(), inputs.len())));
        }
        let runtime_err = |message: String| Error::Runtime { path: self.path.clone(), message };
        let mut values: Vec<(String, ort::session::SessionInputValue<'_>)> = Vec::with_capacity(inputs.len());
        for (k, &(input, shape, data)) in inputs.iter().enumerate() {
            let info = self.input(input)?;
            if inputs[..k].iter().any(|(other, _, _)| *other == input) {
                return Err(self.signature_err(format!("input {input:?} given twice")));
            }
            if !info.is_f32 {
                return Err(self.signature_err(format!("input {input:?} is {}, expected Float32", info.element_type)));
            }
            let n: usize = shape.iter().product();
            let shape_ok = shape.len() == info.shape.len() && shape.iter().zip(&info.shape).all(|(g, w)| w.is_none_or(|w| w == *g));
            if !shape_ok || n != data.len() {
                return Err(Error::InputShape {
                    arg: input.to_string(),
                    message: format!("expected shape {}, got {shape:?} ({} values)", info.shape_text(), data.len()),
                });
            }
            let tensor = TensorRef::from_array_view((shape.to_vec(), data)).map_err(|e| runtime_err(ort_msg(e)))?;
            values.push((input.to_string(), tensor.into()));
        }
        let mut session = self.session.lock().unwrap_or_else(|e| e.into_inner());
        let results = session.run(values).map_err(|e| runtime_err(ort_msg(e)))?;
        let mut out = Vec::with_capacity(outputs.len());
        for output in outputs {
            let value = results.get(output).ok_or_else(|| runtime_err(format!("no output {output:?} in the results")))?;
            let (oshape, values) = value.try_extract_tensor::<f32>().map_err(|e| runtime_err(ort_msg(e)))?;
            let oshape: Vec<usize> = oshape.iter().map(|&d| d.max(0) as usize).collect();
            out.push((oshape, values.to_vec()));
        }
        Ok(out)
    }
}
