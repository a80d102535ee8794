//! Keypose extraction by recursive linear-interpolation error (the thesis'
//! keypose chapter, 3DV'22).
//!
//! A motion is summarised by the frames that linear interpolation cannot skip:
//! start from the first and last frames; for a segment `[a, b]` with interior
//! frames, find the frame `t` in `(a, b)` farthest from the straight line
//! between frames `a` and `b` at `t`, i.e. with the largest
//!
//! ```text
//! | x_t - (x_a + w (x_b - x_a)) |,   w = (t - a) / (b - a),
//! ```
//!
//! (the Euclidean norm of the whole pose vector, not per joint). If that
//! distance exceeds the threshold (strictly), `t` is a keypose and both halves
//! `[a, t]` and `[t, b]` are split again. The interpolated value is one fused
//! multiply-add, `fma(w, x_b - x_a, x_a)`. By construction, [`interpolate`] of
//! the keyposes reconstructs every frame within the threshold: it uses the
//! same formula, so each frame's residual is exactly the one the extraction
//! measured (only the order of the final sum of squares may differ).
//!
//! Ties between interior frames go to the earliest frame.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::seq::Seq;

/// The keyposes of `seq` at `threshold` (finite, >= 0): frame indices,
/// strictly increasing, always with the first (`0`) and the last (`T - 1`)
/// frame (`[0]` for a one-frame sequence).
pub fn keyposes(seq: &Seq, threshold: f64) -> Result<Vec<usize>> {
    check_threshold(threshold)?;
    let mut scratch = vec![0.0; seq.features()];
    Ok(extract(seq, threshold, &mut scratch))
}

/// [`keyposes`] of every sequence, in parallel (rayon); one index list per
/// sequence, in input order.
pub fn keyposes_batch(seqs: &[Seq], threshold: f64) -> Result<Vec<Vec<usize>>> {
    check_threshold(threshold)?;
    Ok(seqs
        .par_iter()
        .map_init(Vec::new, |scratch, s| {
            scratch.clear();
            scratch.resize(s.features(), 0.0);
            extract(s, threshold, scratch)
        })
        .collect())
}

/// [`keyposes`] of a sequence that is not in memory yet: `fill(first, rows)`
/// writes frames `first ..` (whole frames, row-major, `features` values each)
/// into `rows` and may refuse them (an error is returned as is). The frames are
/// filled into `buf` (`frames * features` values) block by block while the
/// first split of the extraction (the farthest frame of the whole sequence)
/// is computed, so a copy of a strided input and that pass share one read of
/// the source: the block is still in L1 when it is measured. The result is the
/// same as [`keyposes`] of the filled buffer, to the index. `arg` names the
/// input in errors; `fill` is expected to check finiteness (the buffer is not
/// checked again).
pub fn keyposes_filled(
    arg: &str,
    frames: usize,
    features: usize,
    threshold: f64,
    buf: &mut [f64],
    mut fill: impl FnMut(usize, &mut [f64]) -> Result<()>,
) -> Result<Vec<usize>> {
    check_threshold(threshold)?;
    let (n, d) = (frames, features);
    Seq::new_finite(arg, buf, n, d)?; // shape and emptiness, before any fill
    let mut diff = vec![0.0; d];
    if n <= 2 {
        fill(0, buf)?;
        return Ok(extract(&Seq::new_finite(arg, buf, n, d)?, threshold, &mut diff));
    }
    fill(0, &mut buf[..d])?;
    fill(n - 1, &mut buf[(n - 1) * d..])?;
    set_diff(buf, d, 0, n - 1, &mut diff);
    let block = (4096 / d).max(2);
    let (mut best_t, mut best) = (1, -1.0f64);
    let mut lo = 1;
    while lo < n - 1 {
        let hi = (lo + block).min(n - 1);
        fill(lo, &mut buf[lo * d..hi * d])?;
        let (t, s) = farthest_in(buf, d, 0, n - 1, lo..hi, &diff);
        if s > best {
            (best_t, best) = (t, s);
        }
        lo = hi;
    }
    let seq = Seq::new_finite(arg, buf, n, d)?;
    Ok(extract_from(&seq, threshold, &mut diff, Some((best_t, best))))
}

fn check_threshold(threshold: f64) -> Result<()> {
    if !threshold.is_finite() || threshold < 0.0 {
        return Err(Error::param("threshold", format!("must be a finite number >= 0, got {threshold}")));
    }
    Ok(())
}

/// Interpolation weight of frame `t` in segment `[a, b]`; the one formula
/// shared by the extraction and the reconstruction.
#[inline(always)]
fn weight(t: usize, a: usize, b: usize) -> f64 {
    (t - a) as f64 / (b - a) as f64
}

/// The interpolated value `xa + w (xb - xa)` as one fused multiply-add
/// `fma(w, diff, xa)`, `diff = xb - xa` (one rounding; the AVX2 kernels
/// compute exactly the same with `vfmadd`).
#[inline(always)]
fn lerp(xa: f64, diff: f64, w: f64) -> f64 {
    w.mul_add(diff, xa)
}

/// The extraction with an explicit stack (no recursion, so any length works).
/// `diff` is scratch of `features` values.
fn extract(seq: &Seq, threshold: f64, diff: &mut [f64]) -> Vec<usize> {
    extract_from(seq, threshold, diff, None)
}

/// [`extract`], with the farthest frame of the whole sequence `[0, n - 1]`
/// already known (`first`, as [`farthest`] gives it) when the caller computed it.
fn extract_from(seq: &Seq, threshold: f64, diff: &mut [f64], mut first: Option<(usize, f64)>) -> Vec<usize> {
    let n = seq.frames();
    if n == 1 {
        return vec![0];
    }
    let mut out = vec![0, n - 1];
    let mut stack = vec![(0usize, n - 1)];
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let (t, d2) = match first.take() {
            Some(f) => f,
            None => farthest(seq, a, b, diff),
        };
        if d2.sqrt() > threshold {
            out.push(t);
            // Push the right half first so the left one is split first (the
            // order does not change the result).
            stack.push((t, b));
            stack.push((a, t));
        }
    }
    out.sort_unstable();
    out
}

/// The interior frame of `[a, b]` (`b > a + 1`) farthest from the
/// interpolation, and its squared distance.
fn farthest(seq: &Seq, a: usize, b: usize, diff: &mut [f64]) -> (usize, f64) {
    set_diff(seq.data(), seq.features(), a, b, diff);
    farthest_in(seq.data(), seq.features(), a, b, a + 1..b, diff)
}

/// `diff = x_b - x_a` (frames of `x`, `d` values each).
fn set_diff(x: &[f64], d: usize, a: usize, b: usize, diff: &mut [f64]) {
    let (xa, xb) = (&x[a * d..(a + 1) * d], &x[b * d..(b + 1) * d]);
    for ((o, u), v) in diff.iter_mut().zip(xa).zip(xb) {
        *o = v - u;
    }
}

/// The frame of `frames` (a non-empty part of `a + 1 .. b`) farthest from the
/// interpolation of segment `[a, b]`, and its squared distance; `diff` is
/// `x_b - x_a`. Each frame's distance does not depend on the range it is
/// computed in, so the best of consecutive ranges, merged with a strict `>`,
/// is the whole segment's (ties: the earliest frame).
fn farthest_in(x: &[f64], d: usize, a: usize, b: usize, frames: std::ops::Range<usize>, diff: &[f64]) -> (usize, f64) {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::has_avx2_fma() {
        // SAFETY: the CPU has AVX2 and FMA.
        return unsafe { farthest_avx2(x, d, a, b, frames, diff) };
    }
    farthest_generic(x, d, a, b, frames, diff)
}

/// Lanes of the partial sums of squares: 16 independent sums (four AVX2
/// registers), so the loop has short dependency chains.
const L: usize = 16;

/// [`farthest_generic`] with AVX2+FMA, two frames at a time (independent
/// dependency chains, shared loads of `xa` and `diff`); the same operations
/// in the same order, so the same result to the bit.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn farthest_avx2(x: &[f64], d: usize, a: usize, b: usize, frames: std::ops::Range<usize>, diff: &[f64]) -> (usize, f64) {
    use std::arch::x86_64::*;
    let n16 = d / L * L;
    let rem = d - n16;
    let tail = rem.div_ceil(4); // registers of the tail with live lanes
    let (pa, pd) = (x.as_ptr().add(a * d), diff.as_ptr());
    // Masks of the tail: lane l of register q is live when 4 q + l < rem.
    let mask: [__m256i; 4] = std::array::from_fn(|q| {
        let m = |l: usize| if 4 * q + l < rem { -1i64 } else { 0 };
        _mm256_setr_epi64x(m(0), m(1), m(2), m(3))
    });
    let (lo, hi) = (frames.start, frames.end);
    let (mut best_t, mut best) = (lo, -1.0f64);
    let mut t = lo;
    while t < hi {
        let two = t + 1 < hi;
        let t1 = if two { t + 1 } else { t };
        let (p0, p1) = (x.as_ptr().add(t * d), x.as_ptr().add(t1 * d));
        let (wv0, wv1) = (_mm256_set1_pd(weight(t, a, b)), _mm256_set1_pd(weight(t1, a, b)));
        let mut acc0 = [_mm256_setzero_pd(); 4];
        let mut acc1 = [_mm256_setzero_pd(); 4];
        // r = x_t - fma(w, diff, xa); acc = fma(r, r, acc). Masked-off lanes
        // load 0 and add an exact +0 (registers with no live lane are skipped,
        // which is the same).
        macro_rules! step {
            ($q:expr, $ua:expr, $ud:expr, $x0:expr, $x1:expr) => {{
                let (ua, ud) = ($ua, $ud);
                let r0 = _mm256_sub_pd($x0, _mm256_fmadd_pd(wv0, ud, ua));
                let r1 = _mm256_sub_pd($x1, _mm256_fmadd_pd(wv1, ud, ua));
                acc0[$q] = _mm256_fmadd_pd(r0, r0, acc0[$q]);
                acc1[$q] = _mm256_fmadd_pd(r1, r1, acc1[$q]);
            }};
        }
        let mut p = 0;
        while p < n16 {
            for q in 0..4 {
                let o = p + 4 * q;
                step!(
                    q,
                    _mm256_loadu_pd(pa.add(o)),
                    _mm256_loadu_pd(pd.add(o)),
                    _mm256_loadu_pd(p0.add(o)),
                    _mm256_loadu_pd(p1.add(o))
                );
            }
            p += L;
        }
        for q in 0..tail {
            let (o, m) = (n16 + 4 * q, mask[q]);
            step!(
                q,
                _mm256_maskload_pd(pa.add(o), m),
                _mm256_maskload_pd(pd.add(o), m),
                _mm256_maskload_pd(p0.add(o), m),
                _mm256_maskload_pd(p1.add(o), m)
            );
        }
        for (tt, acc) in [(t, &acc0), (t1, &acc1)].into_iter().take(if two { 2 } else { 1 }) {
            // c_j = (a_j + a_{j+8}) + (a_{j+4} + a_{j+12}), then (c0 + c1) + (c2 + c3).
            let c = _mm256_add_pd(_mm256_add_pd(acc[0], acc[2]), _mm256_add_pd(acc[1], acc[3]));
            let lo = _mm256_castpd256_pd128(c);
            let hi = _mm256_extractf128_pd(c, 1);
            let s01 = _mm_add_sd(lo, _mm_unpackhi_pd(lo, lo));
            let s23 = _mm_add_sd(hi, _mm_unpackhi_pd(hi, hi));
            let s = _mm_cvtsd_f64(_mm_add_sd(s01, s23));
            if s > best {
                best = s;
                best_t = tt;
            }
        }
        t += 2;
    }
    (best_t, best)
}

/// The portable version: frame by frame, the largest [`residual_sq`] (ties:
/// the earliest frame).
fn farthest_generic(x: &[f64], d: usize, a: usize, b: usize, frames: std::ops::Range<usize>, diff: &[f64]) -> (usize, f64) {
    let xa = &x[a * d..(a + 1) * d];
    let (mut best_t, mut best) = (frames.start, -1.0f64);
    for t in frames {
        let w = weight(t, a, b);
        let s = residual_sq(&x[t * d..(t + 1) * d], xa, diff, w);
        if s > best {
            best = s;
            best_t = t;
        }
    }
    (best_t, best)
}

/// `|xt - lerp(xa, diff, w)|^2` with `L` partial sums (lane `p % L`, each
/// updated by `fma(r, r, acc)`) added in a fixed order.
#[inline(always)]
fn residual_sq(xt: &[f64], xa: &[f64], diff: &[f64], w: f64) -> f64 {
    let mut acc = [0.0f64; L];
    for (p, ((t, u), v)) in xt.iter().zip(xa).zip(diff).enumerate() {
        let r = t - lerp(*u, *v, w);
        acc[p % L] = r.mul_add(r, acc[p % L]);
    }
    let c = |j: usize| (acc[j] + acc[j + 8]) + (acc[j + 4] + acc[j + 12]);
    (c(0) + c(1)) + (c(2) + c(3))
}

/// Linear reconstruction of a `(length, features)` motion from keyposes:
/// `values` holds one pose per index (`values[k]` is the pose at frame
/// `indices[k]`); `indices` must be strictly increasing from `0` to
/// `length - 1` (a single index `[0]` with `length == 1` is fine). Frames
/// between two keyposes are `x_a + w (x_b - x_a)`, `w = (t - a) / (b - a)`;
/// keyposes themselves are copied exactly. Row-major result.
pub fn interpolate(values: &Seq, indices: &[usize], length: usize) -> Result<Vec<f64>> {
    if length == 0 {
        return Err(Error::param("length", "must be >= 1"));
    }
    if indices.is_empty() {
        return Err(Error::shape("indices", "is empty; need at least the first and the last frame"));
    }
    if values.frames() != indices.len() {
        return Err(Error::shape(
            "values",
            format!("has {} rows but indices has {} entries; need one row per index", values.frames(), indices.len()),
        ));
    }
    if indices[0] != 0 {
        return Err(Error::param("indices", format!("must start at frame 0, got {}", indices[0])));
    }
    if let Some(k) = (1..indices.len()).find(|&k| indices[k] <= indices[k - 1]) {
        return Err(Error::param(
            "indices",
            format!("must be strictly increasing, but indices[{k}] = {} follows {}", indices[k], indices[k - 1]),
        ));
    }
    let last = *indices.last().unwrap();
    if last != length - 1 {
        return Err(Error::param("indices", format!("must end at the last frame length - 1 = {}, got {last}", length - 1)));
    }
    let count = length.saturating_mul(values.features());
    let mut out = crate::memory::try_filled(count, 0.0, &format!("interpolate: {length} frames of {} values", values.features()))?;
    #[cfg(target_arch = "x86_64")]
    if crate::simd::has_avx2_fma() {
        // SAFETY: the CPU has AVX2 and FMA.
        unsafe { fill_fma(values, indices, &mut out) };
        return Ok(out);
    }
    fill(values, indices, &mut out);
    Ok(out)
}

/// [`fill`] compiled with FMA, so `mul_add` is one instruction.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fill_fma(values: &Seq, indices: &[usize], out: &mut [f64]) {
    fill(values, indices, out)
}

#[inline(always)]
fn fill(values: &Seq, indices: &[usize], out: &mut [f64]) {
    let d = values.features();
    let mut diff = vec![0.0; d];
    for k in 0..indices.len() - 1 {
        let (a, b) = (indices[k], indices[k + 1]);
        let (xa, xb) = (values.frame(k), values.frame(k + 1));
        for ((o, u), v) in diff.iter_mut().zip(xa).zip(xb) {
            *o = v - u;
        }
        out[a * d..(a + 1) * d].copy_from_slice(xa);
        for t in a + 1..b {
            let w = weight(t, a, b);
            for ((o, u), v) in out[t * d..(t + 1) * d].iter_mut().zip(xa).zip(&diff) {
                *o = lerp(*u, *v, w);
            }
        }
    }
    let last = indices[indices.len() - 1];
    out[last * d..].copy_from_slice(values.frame(indices.len() - 1));
}

/// The pruning rule of the keypose chapter, applied to keyposes `indices`
/// (frame locations) with cluster `labels` (one per keypose). Returns the
/// **positions into the input arrays** of the keyposes kept (so
/// `indices[kept]`, `labels[kept]` are the pruned sequence), increasing.
///
/// * The first and the last keypose are always kept.
/// * An interior keypose is dropped when its label equals the labels of
///   *both* its neighbours in the input (the original, unpruned neighbours,
///   as in the original code: the rule is applied to all keyposes at once,
///   not iteratively, so a run `A A A A` keeps its two ends).
/// * An interior keypose is also dropped when its location is not strictly
///   after the last kept one, or not strictly before the last keypose, so the
///   kept locations are strictly increasing.
///
/// Errors: `labels` of another length than `indices`; more than one keypose
/// with the last location not after the first (both must be kept). An empty
/// input gives an empty result.
pub fn prune_keyposes(indices: &[usize], labels: &[usize]) -> Result<Vec<usize>> {
    let n = indices.len();
    if labels.len() != n {
        return Err(Error::shape(
            "labels",
            format!("has {} entries but indices has {n}; need one label per keypose", labels.len()),
        ));
    }
    match n {
        0 => return Ok(Vec::new()),
        1 => return Ok(vec![0]),
        _ => {}
    }
    if indices[n - 1] <= indices[0] {
        return Err(Error::param(
            "indices",
            format!(
                "the last keypose (frame {}) must come after the first (frame {}); both are always kept",
                indices[n - 1],
                indices[0]
            ),
        ));
    }
    let mut kept = vec![0];
    let mut last_loc = indices[0];
    for i in 1..n - 1 {
        let redundant = labels[i] == labels[i - 1] && labels[i] == labels[i + 1];
        if redundant || indices[i] <= last_loc || indices[i] >= indices[n - 1] {
            continue;
        }
        kept.push(i);
        last_loc = indices[i];
    }
    kept.push(n - 1);
    Ok(kept)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seq(data: &[f64], n: usize, d: usize) -> Seq<'_> {
        Seq::new("x", data, n, d).unwrap()
    }

    /// A deterministic non-linear motion.
    fn wavy(n: usize, d: usize) -> Vec<f64> {
        (0..n * d)
            .map(|k| {
                let (t, p) = ((k / d) as f64, (k % d) as f64);
                (0.07 * t * (1.0 + 0.3 * p)).sin() * (10.0 + p) + 0.01 * t * t / (1.0 + p)
            })
            .collect()
    }

    fn max_error(x: &Seq, idx: &[usize]) -> f64 {
        let vals: Vec<f64> = idx.iter().flat_map(|&i| x.frame(i).to_vec()).collect();
        let v = Seq::new("values", &vals, idx.len(), x.features()).unwrap();
        let r = interpolate(&v, idx, x.frames()).unwrap();
        (0..x.frames())
            .map(|t| {
                let row = &r[t * x.features()..(t + 1) * x.features()];
                row.iter().zip(x.frame(t)).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn reconstruction_within_threshold() {
        for &(n, d) in &[(1, 3), (2, 3), (3, 1), (50, 7), (400, 99), (1000, 66)] {
            let data = wavy(n, d);
            let x = seq(&data, n, d);
            for &thr in &[0.0, 0.5, 3.0, 20.0, 1e9] {
                let idx = keyposes(&x, thr).unwrap();
                assert_eq!(idx[0], 0);
                assert_eq!(*idx.last().unwrap(), n - 1);
                assert!(idx.windows(2).all(|w| w[0] < w[1]));
                let e = max_error(&x, &idx);
                assert!(e <= thr, "n={n} d={d} thr={thr}: error {e}");
            }
        }
    }

    /// The fused fill-and-first-split path gives exactly the keyposes of the
    /// filled buffer, for lengths around its block size (ties included: a
    /// motion with repeated frames), and refusals from `fill` come back as is.
    #[test]
    fn filled_equals_keyposes_and_passes_fill_errors_on() {
        for &(n, d) in &[(1, 3), (2, 3), (3, 1), (50, 7), (63, 66), (64, 66), (65, 66), (400, 99), (1000, 66), (3000, 1)] {
            let mut data = wavy(n, d);
            if n > 20 {
                // a plateau of identical frames: ties between interior frames
                let f: Vec<f64> = data[5 * d..6 * d].to_vec();
                for t in 6..12 {
                    data[t * d..(t + 1) * d].copy_from_slice(&f);
                }
            }
            let x = seq(&data, n, d);
            for &thr in &[0.0, 0.5, 3.0, 20.0, 1e9] {
                let mut buf = vec![f64::NAN; n * d];
                let mut seen = vec![false; n];
                let got = keyposes_filled("x", n, d, thr, &mut buf, |first, rows| {
                    assert_eq!(rows.len() % d, 0);
                    for k in 0..rows.len() / d {
                        assert!(!seen[first + k], "frame {} filled twice", first + k);
                        seen[first + k] = true;
                    }
                    rows.copy_from_slice(&data[first * d..first * d + rows.len()]);
                    Ok(())
                })
                .unwrap();
                assert!(seen.iter().all(|&s| s), "n={n}: every frame filled");
                assert_eq!(got, keyposes(&x, thr).unwrap(), "n={n} d={d} thr={thr}");
            }
        }
        let mut buf = vec![0.0; 100 * 4];
        let err = keyposes_filled("x", 100, 4, 1.0, &mut buf, |first, _| {
            if first > 50 { Err(Error::NonFinite { arg: "x".into(), frame: first, feature: 0 }) } else { Ok(()) }
        });
        assert!(matches!(err, Err(Error::NonFinite { .. })));
        assert!(matches!(keyposes_filled("x", 10, 4, 1.0, &mut buf, |_, _| Ok(())), Err(Error::Shape { .. })));
        assert!(matches!(keyposes_filled("x", 100, 4, -1.0, &mut buf, |_, _| Ok(())), Err(Error::Param { .. })));
    }

    #[test]
    fn straight_line_gives_the_ends() {
        let (n, d) = (100, 5);
        let data: Vec<f64> = (0..n * d).map(|k| ((k / d) as f64) * (1.0 + (k % d) as f64) - 3.0).collect();
        assert_eq!(keyposes(&seq(&data, n, d), 1e-9).unwrap(), vec![0, n - 1]);
        // A constant motion too, even at threshold 0.
        let c = vec![2.5; n * d];
        assert_eq!(keyposes(&seq(&c, n, d), 0.0).unwrap(), vec![0, n - 1]);
    }

    #[test]
    fn zero_threshold_on_a_curve_keeps_many() {
        let (n, d) = (200, 4);
        let data = wavy(n, d);
        let idx = keyposes(&seq(&data, n, d), 0.0).unwrap();
        assert!(idx.len() > n / 2, "{} keyposes", idx.len());
        assert!(max_error(&seq(&data, n, d), &idx) == 0.0);
    }

    #[test]
    fn single_frame_and_batch() {
        let one = [1.0, 2.0];
        assert_eq!(keyposes(&seq(&one, 1, 2), 0.0).unwrap(), vec![0]);
        let a = wavy(300, 9);
        let b = wavy(77, 9);
        let xs = [seq(&a, 300, 9), seq(&one, 1, 2), seq(&b, 77, 9)];
        let batch = keyposes_batch(&xs, 2.0).unwrap();
        for (x, k) in xs.iter().zip(&batch) {
            assert_eq!(*k, keyposes(x, 2.0).unwrap());
        }
        assert!(keyposes_batch(&[], 1.0).unwrap().is_empty());
    }

    #[test]
    fn simd_matches_portable() {
        for d in [1, 3, 15, 16, 17, 66, 99] {
            let n = 60;
            let data = wavy(n, d);
            let x = seq(&data, n, d);
            let mut diff = vec![0.0; d];
            let (a, b) = (3, n - 2);
            let fast = farthest(&x, a, b, &mut diff);
            assert_eq!(fast, farthest_generic(x.data(), d, a, b, a + 1..b, &diff));
            for t in a + 1..b {
                let r: Vec<f64> = (0..d).map(|p| data[t * d + p] - (data[a * d + p] + weight(t, a, b) * diff[p])).collect();
                // (the kernels use one fma for the interpolation: close to this)
                let e: f64 = r.iter().map(|v| v * v).sum();
                assert!((residual_sq(x.frame(t), x.frame(a), &diff, weight(t, a, b)) - e).abs() <= 1e-12 * e.max(1.0));
            }
        }
    }

    #[test]
    fn bad_threshold() {
        let x = [0.0; 6];
        for t in [-1.0, f64::NAN, f64::INFINITY] {
            match keyposes(&seq(&x, 3, 2), t) {
                Err(Error::Param { arg, .. }) => assert_eq!(arg, "threshold"),
                r => panic!("{r:?}"),
            }
            assert!(keyposes_batch(&[seq(&x, 3, 2)], t).is_err());
        }
    }

    #[test]
    fn interpolate_checks_and_values() {
        let v = [0.0, 10.0, 4.0, 2.0];
        let s = seq(&v, 2, 2);
        let r = interpolate(&s, &[0, 4], 5).unwrap();
        assert_eq!(r, vec![0.0, 10.0, 1.0, 8.0, 2.0, 6.0, 3.0, 4.0, 4.0, 2.0]);
        let one = seq(&v[..2], 1, 2);
        assert_eq!(interpolate(&one, &[0], 1).unwrap(), vec![0.0, 10.0]);
        let arg = |r: Result<Vec<f64>>| match r {
            Err(Error::Param { arg, .. } | Error::Shape { arg, .. }) => arg,
            r => panic!("{r:?}"),
        };
        assert_eq!(arg(interpolate(&s, &[1, 4], 5)), "indices");
        assert_eq!(arg(interpolate(&s, &[0, 3], 5)), "indices");
        assert_eq!(arg(interpolate(&s, &[0, 0], 1)), "indices");
        assert_eq!(arg(interpolate(&s, &[0, 2, 4], 5)), "values");
        assert_eq!(arg(interpolate(&s, &[0, 4], 0)), "length");
        assert_eq!(arg(interpolate(&one, &[0], 3)), "indices");
    }

    #[test]
    fn pruning() {
        // Labels A A A B B C C C: positions 1 and 6 are redundant.
        let idx = [0, 3, 5, 9, 12, 15, 20, 24];
        let lab = [0, 0, 0, 1, 1, 2, 2, 2];
        assert_eq!(prune_keyposes(&idx, &lab).unwrap(), vec![0, 2, 3, 4, 5, 7]);
        // Original neighbours: a run of four equal labels keeps only its ends.
        assert_eq!(prune_keyposes(&[0, 1, 2, 3], &[5, 5, 5, 5]).unwrap(), vec![0, 3]);
        // Locations not strictly increasing are dropped.
        assert_eq!(prune_keyposes(&[0, 4, 4, 2, 7, 9], &[0, 1, 2, 3, 4, 5]).unwrap(), vec![0, 1, 4, 5]);
        assert_eq!(prune_keyposes(&[0, 9, 5], &[0, 1, 2]).unwrap(), vec![0, 2]);
        assert_eq!(prune_keyposes(&[3], &[1]).unwrap(), vec![0]);
        assert!(prune_keyposes(&[], &[]).unwrap().is_empty());
        assert!(matches!(prune_keyposes(&[0, 1], &[0]), Err(Error::Shape { arg, .. }) if arg == "labels"));
        assert!(matches!(prune_keyposes(&[5, 5], &[0, 1]), Err(Error::Param { arg, .. }) if arg == "indices"));
    }
}
