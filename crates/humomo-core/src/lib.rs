//! # humomo-core
//!
//! Pure-Rust kernels of humomo, with no Python dependency:
//!
//! * [`dtw`]: exact DTW (squared Euclidean cost), Sakoe-Chiba bands, paths,
//!   batched pairs and all-pairs matrices;
//! * [`soft_dtw`]: soft-DTW values, gradients, expected alignments and
//!   divergences, single and batched;
//! * [`dct`]: the orthonormal DCT-II matrix;
//! * [`kinematics`]: exp-map forward kinematics (Human3.6M, CMU);
//! * [`keypose`]: keypose extraction, interpolation, pruning;
//! * [`cluster`]: k-means++ / Lloyd and nearest-centre assignment;
//! * [`examples`]: synthetic example motions for demos.
//!
//! Sequences are `(frames, features)` row-major `f64` buffers wrapped in a
//! validated [`Seq`]. Errors are the one typed [`Error`].

pub mod bvh;
pub mod cluster;
pub mod cost;
pub mod simd;
pub mod dataset;
pub mod dct;
pub mod dtw;
pub mod error;
pub mod examples;
pub mod keypose;
pub mod kinematics;
pub mod memory;
pub mod npy;
pub mod scratch;
pub mod seq;
pub mod soft_dtw;

pub use cluster::{assign, kmeans, KMeans};
pub use dct::{dct_matrix, dct_rows};
pub use dtw::{dtw, dtw_cdist, dtw_pairs, dtw_path, Band};
pub use error::{Error, Result};
pub use examples::{example_motion, EXAMPLE_JOINTS, EXAMPLE_MOTIONS};
pub use keypose::{interpolate, keyposes, keyposes_batch, keyposes_filled, prune_keyposes};
pub use seq::Seq;
pub use soft_dtw::{
    soft_dtw, soft_dtw_alignment, soft_dtw_batch, soft_dtw_divergence, soft_dtw_eval, soft_dtw_grad, SoftDtw, Want,
};

