//! The one typed error of `humomo-core`.

use thiserror::Error;

/// Every fallible kernel returns `Result<T, Error>`. Each variant names the
/// argument (`arg`) it is about, so front ends can turn it into a message such
/// as ``x: expected 2-D (frames, features), got 3-D``.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// A shape that does not fit: wrong rank, a buffer that does not match
    /// `frames * features`, mismatched feature sizes, ...
    #[error("{arg}: {msg}")]
    Shape { arg: String, msg: String },
    /// A sequence with zero frames or zero features.
    #[error("{arg}: empty sequence (shape {frames}x{features}); need at least one frame and one feature")]
    Empty { arg: String, frames: usize, features: usize },
    /// A NaN or an infinity in the input.
    #[error("{arg}: contains NaN or infinity at frame {frame}, feature {feature}")]
    NonFinite { arg: String, frame: usize, feature: usize },
    /// An option outside its domain (gamma <= 0, a negative band, ...).
    #[error("{arg}: {msg}")]
    Param { arg: String, msg: String },
    /// A malformed file: `file`, 1-based `line`, what is wrong.
    #[error("{file}:{line}: {msg}")]
    Parse { file: String, line: usize, msg: String },
    /// Finite inputs whose accumulated cost overflows `f64` (values near 1e154
    /// or beyond).
    #[error("{arg}: the accumulated cost overflows float64 (values too large); rescale the inputs")]
    Overflow { arg: String },
    /// A request for more memory than the budget allows (see [`crate::memory`]),
    /// refused before anything was allocated.
    #[error("{what}: needs {bytes} bytes ({human}), more than {limit_text} ({origin}); use a band, shorter or fewer sequences, or raise the limit", human = crate::memory::human(*bytes), limit_text = match limit { Some(l) => format!("the limit of {l} bytes ({})", crate::memory::human(*l)), None => "what can be allocated".to_string() })]
    Memory { what: String, bytes: u64, limit: Option<u64>, origin: &'static str },
}

/// Convenience alias.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub(crate) fn shape(arg: impl Into<String>, msg: impl Into<String>) -> Self {
        Error::Shape { arg: arg.into(), msg: msg.into() }
    }
    pub(crate) fn param(arg: impl Into<String>, msg: impl Into<String>) -> Self {
        Error::Param { arg: arg.into(), msg: msg.into() }
    }
    /// Prefix the argument name, e.g. `x` becomes `xs[3]`.
    pub fn with_arg(self, arg: &str) -> Self {
        match self {
            Error::Shape { msg, .. } => Error::Shape { arg: arg.into(), msg },
            Error::Empty { frames, features, .. } => Error::Empty { arg: arg.into(), frames, features },
            Error::NonFinite { frame, feature, .. } => Error::NonFinite { arg: arg.into(), frame, feature },
            Error::Param { msg, .. } => Error::Param { arg: arg.into(), msg },
            Error::Overflow { .. } => Error::Overflow { arg: arg.into() },
            e @ (Error::Parse { .. } | Error::Memory { .. }) => e,
        }
    }
}
