//! Forward kinematics of exp-map (axis-angle) skeletons: the 32-joint
//! Human3.6M and the 38-joint CMU-Mocap skeletons of the motion-prediction
//! releases.
//!
//! Conventions (as in the papers' evaluation code, see `SKELETON.md` of the
//! data): a frame is `3 + 3 J` values, root translation then one exp-map
//! triple per joint. The root translation and root rotation are zeroed, so
//! poses are root-centred. Row vectors: `p_j = offset_j R_parent + p_parent`,
//! `R_j = R(r_j) R_parent`, with `R(r)` from Rodrigues' formula. Output axes
//! are reordered to `(x, z, y)`. Units: millimetres for Human3.6M; for CMU the
//! offsets are the ASF values times 70 (roughly mm), as in LTD/convSeq2Seq.

use std::mem::MaybeUninit;

use rayon::prelude::*;

use crate::error::{Error, Result};

/// A kinematic tree with fixed bone offsets.
#[derive(Debug, Clone)]
pub struct Skeleton {
    /// Short name used in messages ("h36m", "cmu").
    pub name: &'static str,
    /// Parent of each joint, `-1` for the root; parents precede children.
    pub parents: Vec<i32>,
    /// Offset of each joint from its parent, in the parent's frame (mm).
    pub offsets: Vec<[f64; 3]>,
}

impl Skeleton {
    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.parents.len()
    }
    /// Values per exp-map frame: 3 (root translation) + 3 per joint.
    pub fn channels(&self) -> usize {
        3 + 3 * self.joints()
    }

    /// The 32-joint Human3.6M skeleton (mm).
    pub fn h36m() -> Skeleton {
        let parents = vec![
            -1, 0, 1, 2, 3, 4, 0, 6, 7, 8, 9, 0, 11, 12, 13, 14, 12, 16, 17, 18, 19, 20, 19, 22, 12, 24, 25, 26, 27,
            28, 27, 30,
        ];
        let offsets = vec![
            [0.0, 0.0, 0.0],
            [-132.948591, 0.0, 0.0],
            [0.0, -442.894612, 0.0],
            [0.0, -454.206447, 0.0],
            [0.0, 0.0, 162.767078],
            [0.0, 0.0, 74.999437],
            [132.948826, 0.0, 0.0],
            [0.0, -442.894413, 0.0],
            [0.0, -454.206590, 0.0],
            [0.0, 0.0, 162.767426],
            [0.0, 0.0, 74.999948],
            [0.0, 0.1, 0.0],
            [0.0, 233.383263, 0.0],
            [0.0, 257.077681, 0.0],
            [0.0, 121.134938, 0.0],
            [0.0, 115.002227, 0.0],
            [0.0, 257.077681, 0.0],
            [0.0, 151.034226, 0.0],
            [0.0, 278.882773, 0.0],
            [0.0, 251.733451, 0.0],
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 99.999627],
            [0.0, 100.000188, 0.0],
            [0.0, 0.0, 0.0],
            [0.0, 257.077681, 0.0],
            [0.0, 151.031437, 0.0],
            [0.0, 278.892924, 0.0],
            [0.0, 251.728680, 0.0],
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 99.999888],
            [0.0, 137.499922, 0.0],
            [0.0, 0.0, 0.0],
        ];
        Skeleton { name: "h36m", parents, offsets }
    }

    /// The 38-joint CMU-Mocap skeleton (ASF offsets x 70).
    pub fn cmu() -> Skeleton {
        let parents = vec![
            -1, 0, 1, 2, 3, 4, 5, 0, 7, 8, 9, 10, 11, 0, 13, 14, 15, 16, 17, 18, 15, 20, 21, 22, 23, 24, 25, 23, 27, 15,
            29, 30, 31, 32, 33, 34, 32, 36,
        ];
        let raw: [[f64; 3]; 38] = [
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [1.65674, -1.80282, 0.62477],
            [2.5972, -7.13576, 0.0],
            [2.49236, -6.8477, 0.0],
            [0.19704, -0.54136, 2.14581],
            [0.0, 0.0, 1.11249],
            [0.0, 0.0, 0.0],
            [-1.6107, -1.80282, 0.62476],
            [-2.59502, -7.12977, 0.0],
            [-2.4678, -6.78024, 0.0],
            [-0.23024, -0.63258, 2.13368],
            [0.0, 0.0, 1.11569],
            [0.0, 0.0, 0.0],
            [0.01961, 2.0545, -0.14112],
            [0.01021, 2.06436, -0.05921],
            [0.0, 0.0, 0.0],
            [0.00713, 1.56711, 0.14968],
            [0.03429, 1.56041, -0.10006],
            [0.01305, 1.6256, -0.05265],
            [0.0, 0.0, 0.0],
            [3.54205, 0.90436, -0.17364],
            [4.86513, 0.0, 0.0],
            [3.35554, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [0.66117, 0.0, 0.0],
            [0.53306, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [0.5412, 0.0, 0.5412],
            [0.0, 0.0, 0.0],
            [-3.49802, 0.75994, -0.32616],
            [-5.02649, 0.0, 0.0],
            [-3.36431, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [-0.73041, 0.0, 0.0],
            [-0.58887, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [-0.59786, 0.0, 0.59786],
        ];
        let offsets = raw.iter().map(|o| [o[0] * 70.0, o[1] * 70.0, o[2] * 70.0]).collect();
        Skeleton { name: "cmu", parents, offsets }
    }
}

type M3 = [[f64; 3]; 3];

/// Rotation matrix of the exp-map (axis-angle) `r` (radians), by Rodrigues'
/// formula `I + sin(t) K + (1 - cos(t)) K^2`, with `K` the cross-product
/// matrix of the unit axis. Exactly the identity for `r = 0`.
pub fn expmap_to_rotmat(r: [f64; 3]) -> M3 {
    let t = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    if t == 0.0 {
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    }
    let (x, y, z) = (r[0] / t, r[1] / t, r[2] / t);
    let (s, c) = t.sin_cos();
    let v = 1.0 - c;
    // K = [[0, -z, y], [z, 0, -x], [-y, x, 0]]; K^2 = a a^T - I.
    [
        [1.0 + v * (x * x - 1.0), -s * z + v * x * y, s * y + v * x * z],
        [s * z + v * x * y, 1.0 + v * (y * y - 1.0), -s * x + v * y * z],
        [-s * y + v * x * z, s * x + v * y * z, 1.0 + v * (z * z - 1.0)],
    ]
}

#[cfg(test)]
#[inline]
fn mat_mul(a: &M3, b: &M3) -> M3 {
    let mut o = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            o[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    o
}

#[cfg(test)]
#[inline]
fn row_mul(v: &[f64; 3], m: &M3) -> [f64; 3] {
    [
        v[0] * m[0][0] + v[1] * m[1][0] + v[2] * m[2][0],
        v[0] * m[0][1] + v[1] * m[1][1] + v[2] * m[2][1],
        v[0] * m[0][2] + v[1] * m[1][2] + v[2] * m[2][2],
    ]
}

// ---------------------------------------------------------------------------
// The batched kernel.
//
// Frames are processed in groups of `L` (one frame per SIMD lane, the same
// arithmetic in every lane), so the Rodrigues formula, the sine and cosine and
// the chain products vectorise over frames. `sin_cos` is a branch-free
// polynomial (fdlibm's kernels after a Cody-Waite reduction by pi/2, within
// an ulp or so of the libm values for the angles of motion data); the matrix
// products and the order of their sums are those of `mat_mul`, the Rodrigues
// entries those of `expmap_to_rotmat` (but for one reciprocal instead of
// three divisions), so positions agree with the per-frame formulas to about
// 1e-12 mm. Bones along one axis (most of them) cost a scaled row instead of
// a vector-matrix product; joints without children get no rotation; a joint
// whose exp-map is zero in all lanes inherits its parent's rotation. No fused
// multiply-adds are emitted, so the AVX2 build and the portable build give
// the same bits.

/// Frames per SIMD group.
const L: usize = 4;
/// Frames per parallel work item (a multiple of `L`).
const CHUNK_FRAMES: usize = 128;
/// Above this angle (radians) the pi/2 reduction loses accuracy: libm is used.
const FAST_TRIG_MAX: f64 = 1.0e5;

type V = [f64; L];

/// Where a joint sits: its parent, its offset (one non-zero axis for most
/// bones, which turns `offset R_parent` into a scaled row) and whether its own
/// rotation is needed (it has children).
#[derive(Clone, Copy)]
enum Offset {
    Zero,
    Axis(usize, f64),
    General([f64; 3]),
}

struct Plan {
    /// `(parent, offset, rotates)` of joints `1..J`; joint 0 is the root.
    joints: Vec<(usize, Offset, bool)>,
    root: [f64; 3],
}

impl Plan {
    fn new(skel: &Skeleton) -> Plan {
        let j = skel.joints();
        let mut has_children = vec![false; j];
        for &p in &skel.parents {
            if p >= 0 {
                has_children[p as usize] = true;
            }
        }
        let joints = (1..j)
            .map(|k| {
                let o = skel.offsets[k];
                let nz: Vec<usize> = (0..3).filter(|&a| o[a] != 0.0).collect();
                let off = match nz.as_slice() {
                    [] => Offset::Zero,
                    [a] => Offset::Axis(*a, o[*a]),
                    _ => Offset::General(o),
                };
                (skel.parents[k] as usize, off, has_children[k])
            })
            .collect();
        Plan { joints, root: skel.offsets[0] }
    }
}

/// fdlibm's `__kernel_sin` / `__kernel_cos` coefficients (`|y| <= pi/4`) and
/// its two-part pi/2, with fdlibm's digits.
#[allow(clippy::excessive_precision)]
mod fdlibm {
    pub const S1: f64 = -1.666_666_666_666_663_243_48e-01;
    pub const S2: f64 = 8.333_333_333_322_489_461_24e-03;
    pub const S3: f64 = -1.984_126_982_985_794_931_34e-04;
    pub const S4: f64 = 2.755_731_370_707_006_767_89e-06;
    pub const S5: f64 = -2.505_076_025_340_686_341_95e-08;
    pub const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    pub const C1: f64 = 4.166_666_666_666_660_190_37e-02;
    pub const C2: f64 = -1.388_888_888_887_410_957_49e-03;
    pub const C3: f64 = 2.480_158_728_947_672_941_78e-05;
    pub const C4: f64 = -2.755_731_435_139_066_330_35e-07;
    pub const C5: f64 = 2.087_572_321_298_174_827_90e-09;
    pub const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    pub const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
    pub const PIO2_1T: f64 = 6.077_100_506_506_192_249_32e-11;
}
use fdlibm::*;
use std::f64::consts::FRAC_2_PI as INV_PIO2;
/// 1.5 * 2^52: adding it rounds to an integer, kept in the low mantissa bits.
const TOINT: f64 = 6_755_399_441_055_744.0;

/// `(sin x, cos x)` for `0 <= x <= FAST_TRIG_MAX`, branch free.
#[inline(always)]
fn sin_cos(x: f64) -> (f64, f64) {
    let t = x * INV_PIO2 + TOINT;
    let q = t.to_bits() & 3;
    let n = t - TOINT;
    let y = (x - n * PIO2_1) - n * PIO2_1T;
    let z = y * y;
    let r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    let s = y + z * y * (S1 + z * r);
    let rc = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let c = w + (((1.0 - w) - hz) + z * rc);
    // Quadrant q: sin = s, c, -s, -c; cos = c, -s, -c, s.
    let (sv, cv) = if q & 1 == 0 { (s, c) } else { (c, s) };
    let sign = |v: f64, neg: bool| f64::from_bits(v.to_bits() ^ ((neg as u64) << 63));
    (sign(sv, q & 2 != 0), sign(cv, (q + 1) & 2 != 0))
}

/// Rodrigues' rotation of `L` exp-maps, entry `[3 i + k][lane]`; exactly the
/// identity where `r = 0`, and the entries of [`expmap_to_rotmat`] (the axis
/// by one reciprocal instead of three divisions).
#[inline(always)]
fn rodrigues(r: &[V; 3]) -> [V; 9] {
    let mut m = [[0.0; L]; 9];
    for l in 0..L {
        let (r0, r1, r2) = (r[0][l], r[1][l], r[2][l]);
        let t = (r0 * r0 + r1 * r1 + r2 * r2).sqrt();
        let inv = if t == 0.0 { 0.0 } else { 1.0 / t };
        let (x, y, z) = (r0 * inv, r1 * inv, r2 * inv);
        let (s, c) = sin_cos(t);
        let v = 1.0 - c;
        m[0][l] = 1.0 + v * (x * x - 1.0);
        m[1][l] = -s * z + v * x * y;
        m[2][l] = s * y + v * x * z;
        m[3][l] = s * z + v * x * y;
        m[4][l] = 1.0 + v * (y * y - 1.0);
        m[5][l] = -s * x + v * y * z;
        m[6][l] = -s * y + v * x * z;
        m[7][l] = s * x + v * y * z;
        m[8][l] = 1.0 + v * (z * z - 1.0);
    }
    // Large angles (not met in motion data): libm, lane by lane.
    for l in 0..L {
        let (r0, r1, r2) = (r[0][l], r[1][l], r[2][l]);
        if (r0 * r0 + r1 * r1 + r2 * r2).sqrt() > FAST_TRIG_MAX {
            let e = expmap_to_rotmat([r0, r1, r2]);
            for (i, row) in e.iter().enumerate() {
                for (k, &v) in row.iter().enumerate() {
                    m[3 * i + k][l] = v;
                }
            }
        }
    }
    m
}

/// `a b` for `L` pairs of 3x3 matrices (row-major entries), the sums of [`mat_mul`].
#[inline(always)]
fn mat_mul_v(a: &[V; 9], b: &[V; 9]) -> [V; 9] {
    let mut o = [[0.0; L]; 9];
    for i in 0..3 {
        for j in 0..3 {
            for l in 0..L {
                o[3 * i + j][l] = a[3 * i][l] * b[j][l] + a[3 * i + 1][l] * b[3 + j][l] + a[3 * i + 2][l] * b[6 + j][l];
            }
        }
    }
    o
}

/// Values the kernel reads (the exp-map releases store float32 or float64).
pub trait Channel: Copy + Send + Sync + Default {
    /// The value as `f64`.
    fn get(self) -> f64;
}
impl Channel for f64 {
    #[inline(always)]
    fn get(self) -> f64 {
        self
    }
}
impl Channel for f32 {
    #[inline(always)]
    fn get(self) -> f64 {
        self as f64
    }
}

/// FK of a chunk of frames: `e` holds `frames` frames of `c` values, `o`
/// receives `frames` frames of `3 J` positions. `rot` and `pos` are scratch
/// of `J` entries.
#[inline(always)]
fn chunk_portable<T: Channel>(plan: &Plan, c: usize, e: &[T], o: &mut [MaybeUninit<f64>], rot: &mut [[V; 9]], pos: &mut [[V; 3]]) {
    let j = plan.joints.len() + 1;
    let frames = e.len() / c;
    let one = [1.0; L];
    let zero = [0.0; L];
    rot[0] = [one, zero, zero, zero, one, zero, zero, zero, one];
    pos[0] = [[plan.root[0]; L], [plan.root[1]; L], [plan.root[2]; L]];
    for g in (0..frames).step_by(L) {
        // Lanes past the last frame repeat it (computed, not written).
        let fr: [usize; L] = std::array::from_fn(|l| (g + l).min(frames - 1) * c);
        for (k, &(p, off, rotates)) in plan.joints.iter().enumerate() {
            let jt = k + 1;
            let rp = rot[p];
            let pp = pos[p];
            let mut pj = pp;
            match off {
                Offset::Zero => {}
                Offset::Axis(a, v) => {
                    for (i, q) in pj.iter_mut().enumerate() {
                        for l in 0..L {
                            q[l] = v * rp[3 * a + i][l] + pp[i][l];
                        }
                    }
                }
                Offset::General(v) => {
                    for (i, q) in pj.iter_mut().enumerate() {
                        for l in 0..L {
                            q[l] = (v[0] * rp[i][l] + v[1] * rp[3 + i][l] + v[2] * rp[6 + i][l]) + pp[i][l];
                        }
                    }
                }
            }
            pos[jt] = pj;
            if rotates {
                let b = 3 + 3 * jt;
                let r: [V; 3] = std::array::from_fn(|i| std::array::from_fn(|l| e[fr[l] + b + i].get()));
                rot[jt] = if r.iter().all(|a| a.iter().all(|&v| v == 0.0)) { rp } else { mat_mul_v(&rodrigues(&r), &rp) };
            }
        }
        // (x, y, z) -> (x, z, y)
        for l in 0..L.min(frames - g) {
            let of = &mut o[(g + l) * 3 * j..(g + l + 1) * 3 * j];
            for (jt, p) in pos[..j].iter().enumerate() {
                of[3 * jt].write(p[0][l]);
                of[3 * jt + 1].write(p[2][l]);
                of[3 * jt + 2].write(p[1][l]);
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn chunk_avx2<T: Channel>(plan: &Plan, c: usize, e: &[T], o: &mut [MaybeUninit<f64>], rot: &mut [[V; 9]], pos: &mut [[V; 3]]) {
    chunk_portable(plan, c, e, o, rot, pos)
}

/// Forward kinematics of `frames` exp-map frames (row-major, `channels()`
/// values each, `f64` or `f32`) into `out`, `(frames, J, 3)` root-centred
/// positions, row-major. `arg` names the input in errors; on error `out` is
/// left partly written. Frames run in parallel; the result does not depend on
/// the number of threads or on the CPU's instruction set.
pub fn forward_kinematics_into<T: Channel>(
    skel: &Skeleton,
    expmap: &[T],
    frames: usize,
    arg: &str,
    out: &mut [MaybeUninit<f64>],
) -> Result<()> {
    let c = skel.channels();
    if expmap.len() != frames * c {
        return Err(Error::Shape {
            arg: arg.into(),
            msg: format!("expected (frames, {c}) exp-map values for the {} skeleton, got {} values for {frames} frames", skel.name, expmap.len()),
        });
    }
    run_chunks(skel, frames, arg, out, Source::Slice(expmap))
}

/// [`forward_kinematics_into`] for input that is not one row-major slice (a
/// strided array): `fill(first_frame, rows, buf)` writes frames
/// `first_frame .. first_frame + rows` row-major into `buf` (resized to
/// `rows * channels()`). Each chunk of frames is copied on the thread that
/// computes it, just before it is used, so the copy is still in cache.
pub fn forward_kinematics_with<T: Channel>(
    skel: &Skeleton,
    frames: usize,
    arg: &str,
    out: &mut [MaybeUninit<f64>],
    fill: impl Fn(usize, usize, &mut [T]) + Sync,
) -> Result<()> {
    run_chunks(skel, frames, arg, out, Source::Fill(&fill))
}

/// Where [`run_chunks`] reads the exp-map rows from.
enum Source<'s, T> {
    Slice(&'s [T]),
    Fill(&'s (dyn Fn(usize, usize, &mut [T]) + Sync)),
}

/// The chunked parallel FK loop over chunks of `CHUNK_FRAMES` frames, whose
/// exp-map rows are borrowed from a slice or copied into the thread's scratch.
fn run_chunks<T: Channel>(skel: &Skeleton, frames: usize, arg: &str, out: &mut [MaybeUninit<f64>], src: Source<'_, T>) -> Result<()> {
    let c = skel.channels();
    let j = skel.joints();
    assert_eq!(out.len(), frames * j * 3, "output of (frames, J, 3) values");
    let plan = Plan::new(skel);
    #[cfg(target_arch = "x86_64")]
    let simd = crate::simd::has_avx2_fma();
    // (global index of the first bad value, that value)
    let first_bad = out
        .par_chunks_mut(j * 3 * CHUNK_FRAMES)
        .enumerate()
        .map_init(Vec::new, |buf, (ch, o)| {
            let first = ch * CHUNK_FRAMES;
            let rows = CHUNK_FRAMES.min(frames - first);
            let e: &[T] = match &src {
                Source::Slice(s) => &s[first * c..(first + rows) * c],
                Source::Fill(fill) => {
                    buf.clear();
                    buf.resize(rows * c, T::default());
                    fill(first, rows, buf);
                    &buf[..]
                }
            };
            // Finiteness and range are checked here, chunk by chunk, beside the
            // work (a branch-free pass first; the position only on failure).
            // Values beyond MAX_CHANNEL are no pose (their squares can overflow
            // inside the rotation formulas and give NaN positions).
            let ok = |v: f64| v.abs() <= MAX_CHANNEL; // false for NaN too
            if !e.iter().fold(true, |acc, v| acc & ok(v.get())) {
                return e.iter().position(|v| !ok(v.get())).map(|k| (ch * CHUNK_FRAMES * c + k, e[k].get()));
            }
            let mut rot = vec![[[0.0; L]; 9]; j];
            let mut pos = vec![[[0.0; L]; 3]; j];
            #[cfg(target_arch = "x86_64")]
            if simd {
                // SAFETY: the CPU has AVX2 and FMA.
                unsafe { chunk_avx2(&plan, c, e, o, &mut rot, &mut pos) };
                return None;
            }
            chunk_portable(&plan, c, e, o, &mut rot, &mut pos);
            None
        })
        .flatten()
        .min_by(|a, b| a.0.cmp(&b.0));
    match first_bad {
        Some((k, v)) if v.is_finite() => Err(Error::Param {
            arg: arg.into(),
            msg: format!(
                "value {v} at frame {}, feature {} is beyond +-{MAX_CHANNEL:e} (exp-map radians / root translation); not a pose",
                k / c,
                k % c
            ),
        }),
        Some((k, _)) => Err(Error::NonFinite { arg: arg.into(), frame: k / c, feature: k % c }),
        None => Ok(()),
    }
}

/// The largest magnitude an exp-map channel may have: far beyond any rotation
/// (radians) or root translation (mm) of a real pose, far below where the
/// rotation formulas overflow.
pub const MAX_CHANNEL: f64 = 1e12;

/// Forward kinematics of `frames` exp-map frames (row-major, `channels()`
/// values each): returns `(frames, J, 3)` root-centred positions, row-major.
/// `arg` names the input in errors. Frames run in parallel.
pub fn forward_kinematics(skel: &Skeleton, expmap: &[f64], frames: usize, arg: &str) -> Result<Vec<f64>> {
    let n = frames * skel.joints() * 3;
    let mut out = Vec::with_capacity(n);
    forward_kinematics_into(skel, expmap, frames, arg, &mut out.spare_capacity_mut()[..n])?;
    // SAFETY: forward_kinematics_into wrote all n values (it returned Ok).
    unsafe { out.set_len(n) };
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rodrigues_is_a_rotation() {
        for r in [[0.3, -1.2, 0.7], [1e-9, 0.0, 0.0], [3.0, 0.1, -0.2]] {
            let m = expmap_to_rotmat(r);
            let mt = [[m[0][0], m[1][0], m[2][0]], [m[0][1], m[1][1], m[2][1]], [m[0][2], m[1][2], m[2][2]]];
            let p = mat_mul(&m, &mt);
            for (i, row) in p.iter().enumerate() {
                for (k, v) in row.iter().enumerate() {
                    assert!((v - if i == k { 1.0 } else { 0.0 }).abs() < 1e-12);
                }
            }
            // The axis is fixed.
            let a = row_mul(&r, &mt);
            for k in 0..3 {
                assert!((a[k] - r[k]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn rest_pose_is_the_offsets_chain() {
        let s = Skeleton::h36m();
        let zero = vec![0.0; 2 * s.channels()];
        let p = forward_kinematics(&s, &zero, 2, "x").unwrap();
        // Joint 3 = offsets 1 + 2 + 3 in (x, z, y).
        assert!((p[9] - (-132.948591)).abs() < 1e-9);
        assert!((p[11] - (-442.894612 - 454.206447)).abs() < 1e-9);
        assert!(forward_kinematics(&s, &zero[..10], 1, "x").is_err());
        let c = Skeleton::cmu();
        assert_eq!(c.channels(), 117);
    }

    #[test]
    fn fast_sin_cos_matches_libm() {
        let mut worst: f64 = 0.0;
        for i in 0..200_000 {
            let x = i as f64 * 1e-4 + (i % 7) as f64 * 1e-9;
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        for x in [0.0, 1e-300, 1e-9, std::f64::consts::FRAC_PI_4, std::f64::consts::FRAC_PI_2, std::f64::consts::PI, 7.0e4] {
            let ((s, c), (s0, c0)) = (sin_cos(x), x.sin_cos());
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        assert!(worst <= 3e-16, "{worst}");
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
    }

    /// The per-frame FK of the conventions, with libm and `expmap_to_rotmat`.
    fn reference(skel: &Skeleton, frame: &[f64]) -> Vec<f64> {
        let j = skel.joints();
        let mut rot = vec![[[0.0; 3]; 3]; j];
        let mut pos = vec![[0.0; 3]; j];
        let mut out = vec![0.0; 3 * j];
        for k in 0..j {
            let p = skel.parents[k];
            if p < 0 {
                rot[k] = expmap_to_rotmat([0.0; 3]);
                pos[k] = skel.offsets[k];
            } else {
                let p = p as usize;
                let o = row_mul(&skel.offsets[k], &rot[p]);
                pos[k] = [o[0] + pos[p][0], o[1] + pos[p][1], o[2] + pos[p][2]];
                rot[k] = mat_mul(&expmap_to_rotmat([frame[3 + 3 * k], frame[4 + 3 * k], frame[5 + 3 * k]]), &rot[p]);
            }
            out[3 * k..3 * k + 3].copy_from_slice(&[pos[k][0], pos[k][2], pos[k][1]]);
        }
        out
    }

    #[test]
    fn batched_kernel_matches_the_per_frame_formulas() {
        let mut state = 12345u64;
        let mut next = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for skel in [Skeleton::h36m(), Skeleton::cmu()] {
            let c = skel.channels();
            // Frame counts around the SIMD group and the parallel chunk sizes.
            for frames in [1, 3, 4, 5, 127, 128, 129, 300] {
                let mut e: Vec<f64> = (0..frames * c).map(|_| 6.0 * next() - 3.0).collect();
                // Some exact zeros (whole joints, and a whole group of frames),
                // and a large angle (the libm path).
                for f in 0..frames {
                    e[f * c + 3 + 3 * 5..f * c + 6 + 3 * 5].fill(0.0);
                }
                for f in 0..frames.min(4) {
                    e[f * c + 3 + 3 * 2..f * c + 6 + 3 * 2].fill(0.0);
                }
                e[(frames - 1) * c + 3 + 3 * 3] = 2.0e5;
                let out = forward_kinematics(&skel, &e, frames, "x").unwrap();
                for f in 0..frames {
                    let r = reference(&skel, &e[f * c..(f + 1) * c]);
                    for (a, b) in out[f * 3 * skel.joints()..(f + 1) * 3 * skel.joints()].iter().zip(&r) {
                        assert!((a - b).abs() <= 1e-9, "{} frames, frame {f}: {a} vs {b}", frames);
                    }
                }
                // float32 input: the same as its float64 conversion.
                let e32: Vec<f32> = e.iter().map(|&v| v as f32).collect();
                let e64: Vec<f64> = e32.iter().map(|&v| v as f64).collect();
                let mut o32 = vec![MaybeUninit::uninit(); frames * 3 * skel.joints()];
                forward_kinematics_into(&skel, &e32, frames, "x", &mut o32).unwrap();
                let o32: Vec<f64> = o32.iter().map(|v| unsafe { v.assume_init() }).collect();
                assert_eq!(o32, forward_kinematics(&skel, &e64, frames, "x").unwrap());
            }
        }
    }

    #[test]
    fn first_non_finite_value_is_reported() {
        let s = Skeleton::h36m();
        let c = s.channels();
        let mut e = vec![0.1; 700 * c];
        e[650 * c + 17] = f64::INFINITY;
        e[300 * c + 40] = f64::NAN;
        e[300 * c + 41] = f64::NAN;
        match forward_kinematics(&s, &e, 700, "expmap") {
            Err(Error::NonFinite { arg, frame, feature }) => assert_eq!((arg.as_str(), frame, feature), ("expmap", 300, 40)),
            r => panic!("{r:?}"),
        }
    }
}
