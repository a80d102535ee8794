//! k-means clustering (k-means++ seeding, Lloyd iterations, Hartigan
//! refinement), multithreaded and deterministic for a given seed whatever the
//! number of threads.
//!
//! * **Seeding**: greedy k-means++ as in scikit-learn: the first centre is a
//!   uniformly drawn point; each further centre is the best, by resulting
//!   potential (sum of squared distances to the nearest centre), of
//!   `2 + floor(ln k)` candidates drawn with probability proportional to the
//!   current squared distance. Distances to the candidates are exact
//!   (`sum_p (x_p - c_p)^2`, 4 x 8 SIMD blocks), computed in parallel. The
//!   `n_init` seedings run in lockstep (one pass over the data per step
//!   serves all of them); each is exactly what it would be alone.
//! * **Lloyd**: assign every point to its nearest centre, move every centre to
//!   the mean of its points; stop when the labels no longer change, when the
//!   total squared centre shift `sum_j |c_j' - c_j|^2` is at most
//!   `tol = 1e-4 * mean_p var(x_p)` (scikit-learn's default relative
//!   tolerance), or after `max_iter` iterations. Unless the labels settled,
//!   a final assignment makes the labels match the returned centres.
//! * **Empty clusters**: a centre left without points is moved onto the point
//!   farthest from its own centre (ties: lowest index) whose cluster has more
//!   than one point; that point leaves its old cluster.
//! * **Restarts**: `n_init` seedings + Lloyd runs with independent random
//!   streams; the lowest inertia wins (ties: the earliest). Up to here this is
//!   scikit-learn's `KMeans` (same algorithm, different random numbers).
//! * **Refinement** of the winner (Hartigan's method): a point leaves its
//!   cluster `a` for cluster `b` whenever that lowers the inertia, i.e. when
//!   `n_b / (n_b + 1) |x - c_b|^2 < n_a / (n_a - 1) |x - c_a|^2`, both means
//!   being updated at once; candidates `b` are each point's 16 nearest means,
//!   recomputed until a set of fresh lists allows no move. Lloyd's fixed
//!   points with small clusters (here ~10 points each) are rarely stable
//!   under such moves, while every Hartigan-stable partition is a Lloyd fixed
//!   point; Lloyd then runs again from the refined partition (usually one
//!   step confirms it). So the result has a lower inertia than Lloyd's
//!   (several percent for keypose clustering) with the same guarantees.
//! * **Assignment** (`|x|^2 - 2 x.c + |c|^2` by 4 x 8 dot-product blocks on
//!   data centred on its mean): rows whose best two candidates lie within the
//!   expansion's rounding error are re-decided with exact distances, so labels
//!   are those of exact distances (ties: lowest centre index). Returned
//!   squared distances and the inertia are recomputed exactly. From the
//!   second Lloyd iteration on, a point keeps its centre without comparison
//!   when a lower bound on its distance to the other centres (kept from the
//!   last comparison, lowered by their largest shift since) exceeds its
//!   distance to its own (Hamerly's test); failing that, a point whose centre
//!   did not move is compared only with the centres that moved (the others
//!   are where they were when its label was decided), so late iterations,
//!   where few centres move, are cheap; the labels are the same as with a
//!   full comparison.
//!
//! Determinism: all parallel work is split into fixed chunks of points and
//! partial sums are added in chunk order; the Hartigan sweeps are sequential;
//! the random streams come from the seed alone (SplitMix64 seeding
//! xoshiro256**).

use rayon::prelude::*;

use crate::cost::sq_dist;
use crate::error::{Error, Result};
use crate::scratch::Buf;
use crate::seq::{same_features, Seq};
use crate::simd::{block_sums, padded_cols, Kind};

/// Points per parallel work item (fixed, so results do not depend on threads).
const CHUNK: usize = 256;
/// scikit-learn's default relative tolerance on the centre shift.
const REL_TOL: f64 = 1e-4;
/// Memory for the distance buffers of the seedings run in lockstep, at most
/// (one seeding always runs).
const LOCKSTEP_BYTES: usize = 64 << 20;

/// The result of [`kmeans`].
#[derive(Debug, Clone, PartialEq)]
pub struct KMeans {
    /// `(k, d)` row-major cluster centres.
    pub centers: Vec<f64>,
    /// The nearest centre of every point.
    pub labels: Vec<usize>,
    /// Sum of squared distances of the points to their centres (computed
    /// exactly from `centers` and `labels`).
    pub inertia: f64,
    /// Lloyd iterations (assignment steps, counting the one that found the
    /// labels unchanged) of the winning restart, as scikit-learn's `n_iter_`.
    pub n_iter: usize,
}

// ---------------------------------------------------------------------------
// Random numbers: SplitMix64 (seeding) and xoshiro256** (streams).

struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

/// xoshiro256** (Blackman & Vigna), seeded from SplitMix64.
pub(crate) struct Rng([u64; 4]);

impl Rng {
    pub(crate) fn new(seed: u64) -> Rng {
        let mut sm = SplitMix64(seed);
        Rng([sm.next(), sm.next(), sm.next(), sm.next()])
    }
    pub(crate) fn next_u64(&mut self) -> u64 {
        let s = &mut self.0;
        let r = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        r
    }
    /// Uniform in `[0, 1)` (53 random bits).
    pub(crate) fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform in `0..n` (`n >= 1`), by multiply-shift.
    pub(crate) fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }
}

// ---------------------------------------------------------------------------
// Helpers.

fn column_mean(x: &[f64], n: usize, d: usize) -> Vec<f64> {
    let mut m = vec![0.0; d];
    for row in x.chunks_exact(d) {
        for (a, v) in m.iter_mut().zip(row) {
            *a += v;
        }
    }
    m.iter_mut().for_each(|a| *a /= n as f64);
    m
}

fn centred(x: &[f64], mean: &[f64]) -> Vec<f64> {
    let d = mean.len();
    let mut out = x.to_vec();
    for row in out.chunks_exact_mut(d) {
        for (a, m) in row.iter_mut().zip(mean) {
            *a -= m;
        }
    }
    out
}

/// Exact `sum_i |x_i - c_{labels_i}|^2`, in fixed chunks added in order.
fn inertia(x: &[f64], centers: &[f64], labels: &[usize], d: usize) -> f64 {
    let parts: Vec<f64> = x
        .par_chunks(CHUNK * d)
        .zip(labels.par_chunks(CHUNK))
        .map(|(xs, ls)| xs.chunks_exact(d).zip(ls).map(|(r, &l)| sq_dist(r, &centers[l * d..(l + 1) * d])).sum())
        .collect();
    parts.iter().sum()
}

// ---------------------------------------------------------------------------
// Assignment.

/// Rows of points per call of the dot-product kernel: their `(rows, k)`
/// products stay in L2 while the panels stream through L1.
const ROWS: usize = 32;

/// A set of centres packed for the dot-product kernel: panels of 8 centres,
/// each `(d, 8)` contiguous (zero padded), with their squared norms and, for
/// a subset, the global index of each.
struct Panels {
    rows: Vec<f64>,
    k: usize,
    d: usize,
    panels: Vec<f64>,
    ld: usize,
    norms: Vec<f64>,
    ids: Option<Vec<usize>>,
}

impl Panels {
    /// All `k` centres of `c` (`ids == None`) or the subset `ids`.
    fn new(c: &[f64], d: usize, ids: Option<Vec<usize>>) -> Self {
        let rows: Vec<f64> = match &ids {
            None => c.to_vec(),
            Some(ids) => ids.iter().flat_map(|&j| c[j * d..(j + 1) * d].iter().copied()).collect(),
        };
        let k = rows.len() / d;
        let ld = padded_cols(k);
        let mut panels = vec![0.0; ld * d];
        for (j, row) in rows.chunks_exact(d).enumerate() {
            let panel = &mut panels[(j / 8) * 8 * d..];
            for (p, v) in row.iter().enumerate() {
                panel[p * 8 + j % 8] = *v;
            }
        }
        let norms = rows.chunks_exact(d).map(|r| r.iter().map(|v| v * v).sum()).collect();
        Panels { rows, k, d, panels, ld, norms, ids }
    }

    fn row(&self, j: usize) -> &[f64] {
        &self.rows[j * self.d..(j + 1) * self.d]
    }

    fn global(&self, j: usize) -> usize {
        self.ids.as_ref().map_or(j, |ids| ids[j])
    }

    /// `out[q * ld + j] = x_q . c_j` for the `r` rows of `xs`.
    fn dots(&self, xs: &[f64], r: usize, out: &mut [f64]) {
        let d = self.d;
        for (b, panel) in self.panels.chunks_exact(8 * d).enumerate() {
            let cols = (self.k - 8 * b).min(8);
            block_sums(Kind::Dot, xs, panel, d, 8, 0..r, 0..cols, &mut out[8 * b..], self.ld);
        }
    }

    /// The nearest of these centres to `xi` given its products `o` (`k`
    /// values), and optionally a known candidate `(global index, exact squared
    /// distance)`: `(global index, exact squared distance, lower bound on the
    /// squared distance to every other candidate)`. `margin` bounds the
    /// rounding error of `|c|^2 - 2 x.c`; candidates closer than that to the
    /// best are compared by exact distances (ties: lowest global index).
    fn decide(&self, xi: &[f64], o: &[f64], xn: f64, margin: f64, known: Option<(usize, f64)>) -> (usize, f64, f64) {
        let (mut best, mut second, mut bj) = (f64::INFINITY, f64::INFINITY, usize::MAX);
        for (j, (&dot, &cn)) in o.iter().zip(&self.norms).enumerate() {
            let v = cn - 2.0 * dot;
            if v < best {
                second = best;
                best = v;
                bj = j;
            } else if v < second {
                second = v;
            }
        }
        // The known candidate on the same scale (|x - c|^2 - |x|^2).
        let kv = known.map_or(f64::INFINITY, |(_, e)| e - xn);
        if bj == usize::MAX {
            let (g, e) = known.expect("a candidate");
            return (g, e, f64::INFINITY);
        }
        // The others are at least the second best (the winner is the best)
        // or the best (it is not), and the known one if it lost.
        let rest = |g: usize| {
            let panel = if g == self.global(bj) { second } else { best };
            let other = match known {
                Some((kg, _)) if kg != g => panel.min(kv),
                _ => panel,
            };
            (other + xn - margin).max(0.0)
        };
        let close = second - best <= margin || (kv - best).abs() <= margin;
        if !close {
            let (g, e) = if best < kv { (self.global(bj), sq_dist(xi, self.row(bj))) } else { known.unwrap() };
            return (g, e, rest(g));
        }
        // Too close to call: exact distances of every candidate within the margin.
        let lim = best.min(kv) + margin;
        let mut win = known.filter(|_| kv <= lim).unwrap_or((usize::MAX, f64::INFINITY));
        for (j, (&dot, &cn)) in o.iter().zip(&self.norms).enumerate() {
            if cn - 2.0 * dot <= lim {
                let (g, e) = (self.global(j), sq_dist(xi, self.row(j)));
                if e < win.1 || (e == win.1 && g < win.0) {
                    win = (g, e);
                }
            }
        }
        (win.0, win.1, rest(win.0))
    }
}

/// The previous assignment step, for an incremental one: its labels, exact
/// squared distances and distance bounds, which centres moved since (and by
/// how much), and those centres.
struct Prev<'a> {
    labels: &'a [usize],
    dist: &'a [f64],
    /// Lower bounds on each point's distance (not squared) to every centre
    /// but its own, before the move.
    bound: &'a [f64],
    moved: &'a [bool],
    /// The largest centre shift (distance), its centre, and the second largest.
    top_shift: (f64, usize, f64),
    subset: &'a Panels,
}

/// Relative slack of the distance-bound test of [`assign_step`] (far above
/// the rounding of the bounds, shifts and distances it compares).
const BOUND_SLACK: f64 = 1e-9;

/// One assignment step over the rows of `x` (n, d), which also writes to
/// `bound` a lower bound on each point's distance (not squared) to every
/// centre but its own. Without `prev`, every point is compared with all
/// centres (`full`). With `prev`:
///
/// * a point whose bound, lowered by the largest shift of the other centres,
///   still exceeds its distance to its own (possibly moved) centre keeps it
///   without any comparison (Hamerly's test);
/// * otherwise a point whose centre did not move keeps it unless a moved
///   centre is nearer (the unmoved centres are where they were when its label
///   was decided), and a point whose centre moved is compared with all
///   centres.
///
/// Either way the labels and distances are exactly those of a full comparison.
fn assign_step(x: &[f64], full: &Panels, prev: Option<&Prev>, labels: &mut [usize], dist: &mut [f64], bound: &mut [f64]) {
    let d = full.d;
    // Bound on the rounding error of |c|^2 - 2 x.c relative to |x|^2 +
    // max |c|^2 (d products summed, then two more operations), times 4.
    let rel = 4.0 * (d as f64 + 2.0) * f64::EPSILON;
    let max_norm = full.norms.iter().copied().fold(0.0, f64::max);
    x.par_chunks(CHUNK * d)
        .zip(labels.par_chunks_mut(CHUNK))
        .zip(dist.par_chunks_mut(CHUNK))
        .zip(bound.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(ch, (((xs, ls), ds), bs))| {
            let base = ch * CHUNK;
            // Rows compared with all centres, and rows compared with the moved ones.
            let (mut all, mut some) = (Vec::with_capacity(ls.len()), Vec::new());
            match prev {
                None => all.extend(0..ls.len()),
                Some(pv) => {
                    let (m1, j1, m2) = pv.top_shift;
                    for q in 0..ls.len() {
                        let (i, a) = (base + q, pv.labels[base + q]);
                        let da = if pv.moved[a] { sq_dist(&xs[q * d..(q + 1) * d], full.row(a)) } else { pv.dist[i] };
                        let m = if a == j1 { m2 } else { m1 };
                        let lb = pv.bound[i] - m;
                        if lb - BOUND_SLACK * (pv.bound[i] + m) > da.sqrt() {
                            (ls[q], ds[q], bs[q]) = (a, da, lb);
                        } else if pv.moved[a] {
                            all.push(q);
                        } else {
                            some.push(q);
                        }
                    }
                }
            }
            let mut g = Buf::reused(ROWS * d);
            let mut out = Buf::reused(ROWS * full.ld);
            let mut run = |list: &[usize], panels: &Panels, pv: Option<&Prev>| {
                for group in list.chunks(ROWS) {
                    for (t, &q) in group.iter().enumerate() {
                        g[t * d..(t + 1) * d].copy_from_slice(&xs[q * d..(q + 1) * d]);
                    }
                    panels.dots(&g, group.len(), &mut out);
                    for (t, &q) in group.iter().enumerate() {
                        let xi = &xs[q * d..(q + 1) * d];
                        let xn: f64 = xi.iter().map(|v| v * v).sum();
                        let known = pv.map(|p| (p.labels[base + q], p.dist[base + q]));
                        let o = &out[t * panels.ld..t * panels.ld + panels.k];
                        let (l, e, rest) = panels.decide(xi, o, xn, rel * (xn + max_norm), known);
                        // With a subset, the unmoved centres other than the old
                        // label are still beyond the old bound.
                        let b = rest.sqrt();
                        (ls[q], ds[q], bs[q]) = (l, e, pv.map_or(b, |p| b.min(p.bound[base + q])));
                    }
                }
            };
            run(&all, full, None);
            if let Some(pv) = prev {
                if pv.subset.k == 0 {
                    // No centre moved: every such point keeps its centre.
                    for &q in &some {
                        (ls[q], ds[q], bs[q]) = (pv.labels[base + q], pv.dist[base + q], pv.bound[base + q]);
                    }
                } else {
                    run(&some, pv.subset, Some(pv));
                }
            }
        });
}

/// Restarts of k-means at most (each is a whole k-means++ seeding and Lloyd
/// run; more would be a hang, not a better clustering).
pub const MAX_N_INIT: usize = 10_000;

/// Finite values whose squared distances could overflow `f64` (any |value|
/// above `sqrt(f64::MAX / (4 d))`, about 1e153) are an error, as in DTW: the
/// nearest-centre search compares squared distances, which would be `inf`.
fn no_overflow(s: &Seq, arg: &str) -> Result<()> {
    let lim = (f64::MAX / (4.0 * s.features() as f64)).sqrt();
    if s.data().iter().any(|v| v.abs() > lim) {
        return Err(Error::Overflow { arg: arg.into() });
    }
    Ok(())
}

/// The nearest centre of every point and its squared Euclidean distance.
/// Labels are those of exact distances (ties: lowest centre index); the
/// distances are computed exactly.
pub fn assign(points: &Seq, centers: &Seq) -> Result<(Vec<usize>, Vec<f64>)> {
    same_features(points, centers, "points", "centers")?;
    no_overflow(points, "points")?;
    no_overflow(centers, "centers")?;
    let (n, d) = (points.frames(), points.features());
    let mean = column_mean(points.data(), n, d);
    let (x, c) = (centred(points.data(), &mean), centred(centers.data(), &mean));
    let mut labels = vec![0; n];
    let mut dist = vec![0.0; n];
    let mut bound = vec![0.0; n];
    assign_step(&x, &Panels::new(&c, d, None), None, &mut labels, &mut dist, &mut bound);
    // Distances on the inputs as given (not the centred copies).
    dist.par_chunks_mut(CHUNK).zip(labels.par_chunks(CHUNK)).enumerate().for_each(|(ch, (ds, ls))| {
        for (q, (o, &l)) in ds.iter_mut().zip(ls).enumerate() {
            *o = sq_dist(points.frame(ch * CHUNK + q), centers.frame(l));
        }
    });
    Ok((labels, dist))
}

// ---------------------------------------------------------------------------
// k-means++.

/// Index of the point where the cumulative weight first exceeds `r`, using
/// per-chunk sums to skip whole chunks; `weight(i)` is the weight of point
/// `i` of `n`. Points of weight 0 are never chosen (unless every weight is 0,
/// which the caller handles).
fn sample(weight: impl Fn(usize) -> f64, n: usize, chunk_sums: &[f64], r: f64) -> usize {
    let mut acc = 0.0;
    for (ch, &s) in chunk_sums.iter().enumerate() {
        if acc + s > r {
            let range = ch * CHUNK..(ch * CHUNK + CHUNK).min(n);
            let mut a = acc;
            for i in range.clone() {
                a += weight(i);
                if a > r {
                    return i;
                }
            }
            // Rounding: the in-chunk sum fell short of the chunk sum.
            if let Some(i) = range.rev().find(|&i| weight(i) > 0.0) {
                return i;
            }
        }
        acc += s;
    }
    // Rounding: r at or beyond the total.
    (0..n).rev().find(|&i| weight(i) > 0.0).unwrap_or(n - 1)
}

/// Greedy k-means++ seeding of `k` centres from the rows of `x` (n, d).
#[cfg(test)]
fn kmeans_pp(x: &[f64], n: usize, d: usize, k: usize, rng: &mut Rng) -> Vec<f64> {
    kmeans_pp_many(x, n, d, k, std::slice::from_mut(rng)).pop().expect("one seeding")
}

/// Greedy k-means++ seedings of `k` centres from the rows of `x` (n, d), one
/// per random stream of `rngs`, run in lockstep: each step of every seeding
/// reads the same chunk of points while it is in cache, so the passes over
/// the data are shared. Each seeding is exactly what it would be alone.
///
/// For one seeding, `closest[i]` is the squared distance of point `i` to its
/// nearest centre so far. After choosing a candidate, its distances stay in
/// `dbuf` and the update of `closest` is folded into the next step's parallel
/// pass (the sampling walk applies it on the fly), so each step is one
/// parallel pass. The per-seeding arrays are stored chunk by chunk
/// (`[chunk][seeding][point in chunk]`, chunks padded to `CHUNK` points) so
/// one parallel pass over the chunks serves all seedings.
fn kmeans_pp_many(x: &[f64], n: usize, d: usize, k: usize, rngs: &mut [Rng]) -> Vec<Vec<f64>> {
    let runs = rngs.len();
    let trials = 2 + (k as f64).ln() as usize;
    let ldc = padded_cols(trials);
    let nchunks = n.div_ceil(CHUNK);
    let slot = |ch: usize, r: usize| ch * runs + r;
    let mut centres = vec![vec![0.0; k * d]; runs];
    let mut closest = vec![0.0; nchunks * runs * CHUNK];
    let mut dbuf = vec![0.0; nchunks * runs * CHUNK * ldc];
    let mut parts = vec![0.0; nchunks * runs * trials];
    let mut chunk_sums = vec![vec![0.0; nchunks]; runs];
    let firsts: Vec<usize> = rngs.iter_mut().map(|rng| rng.below(n)).collect();
    for (cr, &f) in centres.iter_mut().zip(&firsts) {
        cr[..d].copy_from_slice(&x[f * d..(f + 1) * d]);
    }
    let sums: Vec<f64> = closest
        .par_chunks_mut(CHUNK)
        .enumerate()
        .map(|(s, cs)| {
            let (ch, r) = (s / runs, s % runs);
            let c0 = &x[firsts[r] * d..(firsts[r] + 1) * d];
            let rows = CHUNK.min(n - ch * CHUNK);
            let mut t = 0.0;
            for (q, o) in cs[..rows].iter_mut().enumerate() {
                let i = ch * CHUNK + q;
                *o = sq_dist(&x[i * d..(i + 1) * d], c0);
                t += *o;
            }
            t
        })
        .collect();
    for (s, &v) in sums.iter().enumerate() {
        chunk_sums[s % runs][s / runs] = v;
    }
    let mut cand = vec![vec![0usize; trials]; runs];
    let mut cand_t = vec![vec![0.0; d * ldc]; runs];
    // Column of dbuf still to fold into closest (the previous step's choice).
    let mut pending: Vec<Option<usize>> = vec![None; runs];
    for c in 1..k {
        for r in 0..runs {
            let pot: f64 = chunk_sums[r].iter().sum();
            let weight = |i: usize| {
                let at = slot(i / CHUNK, r) * CHUNK + i % CHUNK;
                match pending[r] {
                    Some(b) => closest[at].min(dbuf[at * ldc + b]),
                    None => closest[at],
                }
            };
            for t in cand[r].iter_mut() {
                let u = rngs[r].uniform();
                *t = if pot > 0.0 { sample(weight, n, &chunk_sums[r], u * pot) } else { rngs[r].below(n) };
            }
            for (t, &i) in cand[r].iter().enumerate() {
                for (p, v) in x[i * d..(i + 1) * d].iter().enumerate() {
                    cand_t[r][p * ldc + t] = *v;
                }
            }
        }
        // Fold the pending updates, then exact squared distances to the
        // candidates and, per chunk, the potential each would leave.
        dbuf.par_chunks_mut(runs * CHUNK * ldc)
            .zip(closest.par_chunks_mut(runs * CHUNK))
            .zip(parts.par_chunks_mut(runs * trials))
            .enumerate()
            .for_each(|(ch, ((dbs, css), ps))| {
                let r0 = ch * CHUNK;
                let rows = CHUNK.min(n - r0);
                for r in 0..runs {
                    let db = &mut dbs[r * CHUNK * ldc..(r + 1) * CHUNK * ldc];
                    let cs = &mut css[r * CHUNK..r * CHUNK + rows];
                    let p = &mut ps[r * trials..(r + 1) * trials];
                    if let Some(b) = pending[r] {
                        for (q, o) in cs.iter_mut().enumerate() {
                            let v = db[q * ldc + b];
                            if v < *o {
                                *o = v;
                            }
                        }
                    }
                    block_sums(Kind::SqDist, &x[r0 * d..(r0 + rows) * d], &cand_t[r], d, ldc, 0..rows, 0..trials, db, ldc);
                    p.iter_mut().for_each(|a| *a = 0.0);
                    for (q, &cv) in cs.iter().enumerate() {
                        let row = &db[q * ldc..q * ldc + trials];
                        for (a, &v) in p.iter_mut().zip(row) {
                            *a += if v < cv { v } else { cv };
                        }
                    }
                }
            });
        for r in 0..runs {
            let mut best = 0;
            let mut best_pot = f64::INFINITY;
            for t in 0..trials {
                let s: f64 = (0..nchunks).map(|ch| parts[slot(ch, r) * trials + t]).sum();
                if s < best_pot {
                    best_pot = s;
                    best = t;
                }
            }
            for (ch, s) in chunk_sums[r].iter_mut().enumerate() {
                *s = parts[slot(ch, r) * trials + best];
            }
            pending[r] = Some(best);
            let i = cand[r][best];
            centres[r][c * d..(c + 1) * d].copy_from_slice(&x[i * d..(i + 1) * d]);
        }
    }
    centres
}

// ---------------------------------------------------------------------------
// Lloyd.

/// New centres as the means of their points; empty clusters are re-seeded on
/// the farthest points (see the module notes), which updates `labels`.
/// Returns the centres and the re-seeded `(cluster, point)` pairs.
fn update(x: &[f64], d: usize, k: usize, labels: &mut [usize], dist: &[f64]) -> (Vec<f64>, Vec<(usize, usize)>) {
    let mut sums = vec![0.0; k * d];
    let mut counts = vec![0usize; k];
    for (row, &l) in x.chunks_exact(d).zip(labels.iter()) {
        counts[l] += 1;
        for (a, v) in sums[l * d..(l + 1) * d].iter_mut().zip(row) {
            *a += v;
        }
    }
    let empty: Vec<usize> = (0..k).filter(|&j| counts[j] == 0).collect();
    let mut reseeded = Vec::new();
    if !empty.is_empty() {
        let mut order: Vec<usize> = (0..labels.len()).collect();
        order.sort_by(|&a, &b| dist[b].total_cmp(&dist[a]).then(a.cmp(&b)));
        let mut far = order.into_iter();
        for &e in &empty {
            // The farthest point whose cluster keeps at least one point.
            let Some(i) = far.by_ref().find(|&i| counts[labels[i]] > 1) else { break };
            let (old, row) = (labels[i], &x[i * d..(i + 1) * d]);
            counts[old] -= 1;
            for (a, v) in sums[old * d..(old + 1) * d].iter_mut().zip(row) {
                *a -= v;
            }
            counts[e] = 1;
            sums[e * d..(e + 1) * d].copy_from_slice(row);
            labels[i] = e;
            reseeded.push((e, i));
        }
    }
    for (row, &c) in sums.chunks_exact_mut(d).zip(&counts) {
        if c > 0 {
            let inv = 1.0 / c as f64;
            row.iter_mut().for_each(|v| *v *= inv);
        }
    }
    (sums, reseeded)
}

/// Which centres moved at an update, and the largest shifts (see [`Prev`]).
type Moved = (Vec<bool>, (f64, usize, f64));

/// Lloyd iterations from `centres`; returns (centres, labels, iterations).
/// After the first step, only the centres that moved are compared with the
/// points of unmoved centres (see [`assign_step`]), so late iterations, where
/// few centres move, cost little.
fn lloyd(x: &[f64], n: usize, d: usize, k: usize, mut centres: Vec<f64>, max_iter: usize, tol: f64) -> (Vec<f64>, Vec<usize>, usize) {
    let mut labels = vec![usize::MAX; n];
    let mut dist = vec![0.0; n];
    let mut bound = vec![0.0; n];
    let mut fresh = vec![0usize; n];
    let mut fresh_dist = vec![0.0; n];
    let mut fresh_bound = vec![0.0; n];
    // Which centres moved at the last update, and the largest shifts.
    let mut moved: Option<Moved> = None;
    let mut settled = false;
    let mut n_iter = 0;
    let step = |centres: &[f64], moved: &Option<Moved>, labels: &[usize], dist: &[f64], bound: &[f64], fl: &mut [usize], fd: &mut [f64], fb: &mut [f64]| {
        let full = Panels::new(centres, d, None);
        match moved {
            None => assign_step(x, &full, None, fl, fd, fb),
            Some((m, top_shift)) => {
                let subset = Panels::new(centres, d, Some((0..k).filter(|&j| m[j]).collect()));
                let pv = Prev { labels, dist, bound, moved: m, top_shift: *top_shift, subset: &subset };
                assign_step(x, &full, Some(&pv), fl, fd, fb)
            }
        }
    };
    for it in 0..max_iter {
        step(&centres, &moved, &labels, &dist, &bound, &mut fresh, &mut fresh_dist, &mut fresh_bound);
        n_iter = it + 1;
        if fresh == labels {
            settled = true;
            break;
        }
        std::mem::swap(&mut labels, &mut fresh);
        std::mem::swap(&mut dist, &mut fresh_dist);
        std::mem::swap(&mut bound, &mut fresh_bound);
        let (next, reseeded) = update(x, d, k, &mut labels, &dist);
        let mut shift = 0.0;
        let mut m = vec![false; k];
        let mut top = (0.0, usize::MAX, 0.0);
        for (j, (a, b)) in next.chunks_exact(d).zip(centres.chunks_exact(d)).enumerate() {
            let s: f64 = a.iter().zip(b).map(|(u, v)| (u - v) * (u - v)).sum();
            m[j] = a != b;
            shift += s;
            let r = s.sqrt();
            if r > top.0 {
                top = (r, j, top.0);
            } else if r > top.2 {
                top.2 = r;
            }
        }
        // A re-seeded centre counts as moved even if it lands where it was,
        // and its new point is compared with every centre: that point's
        // distance and bound refer to its old centre.
        for &(e, i) in &reseeded {
            m[e] = true;
            bound[i] = 0.0;
        }
        centres = next;
        moved = Some((m, top));
        if shift <= tol {
            break;
        }
    }
    if !settled {
        step(&centres, &moved, &labels, &dist, &bound, &mut fresh, &mut fresh_dist, &mut fresh_bound);
        labels = fresh;
    }
    (centres, labels, n_iter)
}

// ---------------------------------------------------------------------------
// Hartigan refinement.

/// Candidate centres per point in the Hartigan pass.
const CANDIDATES: usize = 16;
/// A move must lower the objective by more than this fraction of the point's
/// removal cost (rounding-level gains could otherwise cycle).
const MOVE_GAIN: f64 = 1e-12;
/// Sweeps over the points with one set of candidate lists, at most.
const MAX_SWEEPS: usize = 100;
/// Sets of candidate lists (computed afresh from the current means), at most.
const MAX_ROUNDS: usize = 10;

/// The `m` nearest centres of every point (by the dot-product expansion;
/// near-ties in any deterministic order), `n x m` row-major.
fn nearest_lists(x: &[f64], full: &Panels, m: usize) -> Vec<u32> {
    let d = full.d;
    let n = x.len() / d;
    let mut lists = vec![0u32; n * m];
    x.par_chunks(CHUNK * d).zip(lists.par_chunks_mut(CHUNK * m)).for_each(|(xs, ls)| {
        let rows = xs.len() / d;
        let mut out = Buf::reused(ROWS * full.ld);
        let mut top: Vec<(f64, u32)> = Vec::with_capacity(m + 1);
        for r0 in (0..rows).step_by(ROWS) {
            let r = ROWS.min(rows - r0);
            full.dots(&xs[r0 * d..(r0 + r) * d], r, &mut out);
            for t in 0..r {
                let o = &out[t * full.ld..t * full.ld + full.k];
                top.clear();
                for (j, (&dot, &cn)) in o.iter().zip(&full.norms).enumerate() {
                    let v = cn - 2.0 * dot;
                    if top.len() == m {
                        if v >= top[m - 1].0 {
                            continue;
                        }
                        top.pop();
                    }
                    let at = top.partition_point(|&(u, _)| u <= v);
                    top.insert(at, (v, j as u32));
                }
                for (slot, &(_, j)) in ls[(r0 + t) * m..(r0 + t + 1) * m].iter_mut().zip(&top) {
                    *slot = j;
                }
            }
        }
    });
    lists
}

/// Hartigan's single-point moves from the partition `labels` of the rows of
/// `x`: a point leaves its cluster `a` (of `n_a >= 2` points) for cluster `b`
/// when `n_b / (n_b + 1) |x - c_b|^2 < n_a / (n_a - 1) |x - c_a|^2`, the
/// exact condition for the move to lower the sum of squared distances to
/// the means; both means are updated at once. Candidates `b` are each point's
/// `CANDIDATES` nearest means when the lists are made. Points are visited in
/// order, sweep after sweep, until a sweep moves none; a point is re-examined
/// only if its own or one of its candidates' clusters changed since it last
/// was. Then the lists are made afresh from the current means, until fresh
/// lists allow no move (at most `MAX_ROUNDS` sets). Returns the means of the
/// final partition (recomputed from scratch; empty clusters, which Lloyd may
/// leave and no move creates, keep their centre from `centres`) and updates
/// `labels`.
///
/// Every Lloyd fixed point that is not Hartigan-stable is improved, and a
/// Hartigan-stable partition is a Lloyd fixed point (`n_a / (n_a - 1) > 1 >
/// n_b / (n_b + 1)`), so this lowers the inertia of Lloyd's result and loses
/// none of its guarantees.
fn hartigan(x: &[f64], d: usize, k: usize, centres: &[f64], labels: &mut [usize]) -> Vec<f64> {
    let n = labels.len();
    let mut sums = vec![0.0; k * d];
    let mut counts = vec![0usize; k];
    for (row, &l) in x.chunks_exact(d).zip(labels.iter()) {
        counts[l] += 1;
        for (a, v) in sums[l * d..(l + 1) * d].iter_mut().zip(row) {
            *a += v;
        }
    }
    let mut means = centres.to_vec();
    let set_mean = |means: &mut [f64], sums: &[f64], counts: &[usize], j: usize| {
        if counts[j] > 0 {
            let inv = 1.0 / counts[j] as f64;
            for (m, s) in means[j * d..(j + 1) * d].iter_mut().zip(&sums[j * d..(j + 1) * d]) {
                *m = s * inv;
            }
        }
    };
    for j in 0..k {
        set_mean(&mut means, &sums, &counts, j);
    }
    let m = CANDIDATES.min(k);
    if m >= 2 {
        // Move counter at each cluster's last change.
        let mut changed = vec![0u64; k];
        let mut moves = 0u64;
        for _ in 0..MAX_ROUNDS {
            let start = moves;
            let lists = nearest_lists(x, &Panels::new(&means, d, None), m);
            // Move counter at each point's last examination (none yet with these lists).
            let mut seen = vec![u64::MAX; n];
            for _ in 0..MAX_SWEEPS {
                let before = moves;
                for i in 0..n {
                    let a = labels[i];
                    let cand = &lists[i * m..(i + 1) * m];
                    if seen[i] != u64::MAX && changed[a] <= seen[i] && cand.iter().all(|&b| changed[b as usize] <= seen[i]) {
                        continue;
                    }
                    seen[i] = moves;
                    let na = counts[a];
                    if na < 2 {
                        continue;
                    }
                    let xi = &x[i * d..(i + 1) * d];
                    let rem = na as f64 / (na - 1) as f64 * sq_dist(xi, &means[a * d..(a + 1) * d]);
                    let (mut best, mut to) = (rem * (1.0 - MOVE_GAIN), usize::MAX);
                    for &b in cand {
                        let b = b as usize;
                        let nb = counts[b];
                        if b == a || nb == 0 {
                            continue;
                        }
                        let v = nb as f64 / (nb + 1) as f64 * sq_dist(xi, &means[b * d..(b + 1) * d]);
                        if v < best {
                            (best, to) = (v, b);
                        }
                    }
                    if to == usize::MAX {
                        continue;
                    }
                    for (p, &v) in xi.iter().enumerate() {
                        sums[a * d + p] -= v;
                        sums[to * d + p] += v;
                    }
                    counts[a] -= 1;
                    counts[to] += 1;
                    set_mean(&mut means, &sums, &counts, a);
                    set_mean(&mut means, &sums, &counts, to);
                    labels[i] = to;
                    moves += 1;
                    changed[a] = moves;
                    changed[to] = moves;
                    seen[i] = moves;
                }
                if moves == before {
                    break;
                }
            }
            // Stable with respect to fresh candidate lists.
            if moves == start {
                break;
            }
        }
    }
    // Exact means of the final partition (the running sums carry rounding).
    sums.iter_mut().for_each(|v| *v = 0.0);
    for (row, &l) in x.chunks_exact(d).zip(labels.iter()) {
        for (a, v) in sums[l * d..(l + 1) * d].iter_mut().zip(row) {
            *a += v;
        }
    }
    for j in 0..k {
        set_mean(&mut means, &sums, &counts, j);
    }
    means
}

/// k-means of the rows of `points` (n, d) into `k` clusters: the best, by
/// inertia, of `n_init` runs of k-means++ seeding followed by at most
/// `max_iter` Lloyd iterations (see the module notes for the details).
/// Deterministic for a given `seed`, whatever the number of threads.
///
/// Errors: `k == 0` or `k > n` (argument `k`), `n_init == 0`, `max_iter == 0`.
pub fn kmeans(points: &Seq, k: usize, seed: u64, n_init: usize, max_iter: usize) -> Result<KMeans> {
    let (n, d) = (points.frames(), points.features());
    no_overflow(points, "points")?;
    if k == 0 || k > n {
        return Err(Error::param("k", format!("must be between 1 and the number of points ({n}), got {k}")));
    }
    if n_init == 0 || n_init > MAX_N_INIT {
        return Err(Error::param("n_init", format!("must be between 1 and {MAX_N_INIT}, got {n_init}")));
    }
    if max_iter == 0 {
        return Err(Error::param("max_iter", "must be >= 1"));
    }
    let mean = column_mean(points.data(), n, d);
    let x = centred(points.data(), &mean);
    let var: f64 = (0..d).map(|p| x.iter().skip(p).step_by(d).map(|v| v * v).sum::<f64>() / n as f64).sum::<f64>() / d as f64;
    let tol = REL_TOL * var;
    let mut streams = SplitMix64(seed);
    // The best restart by inertia: (centres on the centred data, labels, inertia, iterations).
    let mut best: Option<(Vec<f64>, Vec<usize>, f64, usize)> = None;
    let mut rngs: Vec<Rng> = (0..n_init).map(|_| Rng::new(streams.next())).collect();
    // Seedings run in lockstep, as many as keep their distance buffers small.
    let ldc = padded_cols(2 + (k as f64).ln() as usize);
    let group = (LOCKSTEP_BYTES / (n.div_ceil(CHUNK) * CHUNK * ldc * 8)).clamp(1, n_init);
    let seedings = rngs.chunks_mut(group).flat_map(|g| kmeans_pp_many(&x, n, d, k, g));
    for init in seedings {
        let (centres, labels, n_iter) = lloyd(&x, n, d, k, init, max_iter, tol);
        let inertia = inertia(&x, &centres, &labels, d);
        if best.as_ref().is_none_or(|b| inertia < b.2) {
            best = Some((centres, labels, inertia, n_iter));
        }
    }
    let (centres, mut labels, _, n_iter) = best.expect("n_init >= 1");
    // Hartigan's moves from the best partition, then Lloyd until it settles
    // (its labels and centres are mutually consistent).
    let refined = hartigan(&x, d, k, &centres, &mut labels);
    let (mut centres, labels, _) = lloyd(&x, n, d, k, refined, max_iter, tol);
    for row in centres.chunks_exact_mut(d) {
        for (a, m) in row.iter_mut().zip(&mean) {
            *a += m;
        }
    }
    let inertia = inertia(points.data(), &centres, &labels, d);
    Ok(KMeans { centers: centres, labels, inertia, n_iter })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gauss(rng: &mut Rng) -> f64 {
        // Box-Muller.
        let (u, v) = (1.0 - rng.uniform(), rng.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    fn random(n: usize, d: usize, seed: u64) -> Vec<f64> {
        let mut r = Rng::new(seed);
        (0..n * d).map(|_| gauss(&mut r)).collect()
    }

    /// `c` well-separated blobs of `m` points each; returns (points, truth).
    fn blobs(c: usize, m: usize, d: usize, seed: u64) -> (Vec<f64>, Vec<usize>) {
        let mut r = Rng::new(seed);
        let centres: Vec<f64> = (0..c * d).map(|_| 100.0 * gauss(&mut r)).collect();
        let mut x = Vec::new();
        let mut truth = Vec::new();
        for i in 0..c * m {
            let j = (i * 7919) % c;
            truth.push(j);
            x.extend((0..d).map(|p| centres[j * d + p] + gauss(&mut r)));
        }
        (x, truth)
    }

    fn brute(x: &[f64], c: &[f64], d: usize) -> (Vec<usize>, Vec<f64>) {
        x.chunks_exact(d)
            .map(|r| {
                let mut best = (0, f64::INFINITY);
                for (j, cr) in c.chunks_exact(d).enumerate() {
                    let e = sq_dist(r, cr);
                    if e < best.1 {
                        best = (j, e);
                    }
                }
                best
            })
            .unzip()
    }

    #[test]
    fn rng_is_uniform_enough() {
        let mut r = Rng::new(1);
        let m: f64 = (0..100_000).map(|_| r.uniform()).sum::<f64>() / 1e5;
        assert!((m - 0.5).abs() < 0.01);
        assert!((0..1000).all(|_| r.below(7) < 7));
    }

    #[test]
    fn overflowing_values_are_an_error_not_a_panic() {
        // Found by the Python entry-point fuzzer: |x|^2 = inf made every candidate NaN and
        // the nearest-centre search found none (a panic across the FFI).
        let v = [1e300, -1e300, 0.0, 2.0];
        let s = Seq::new("points", &v, 2, 2).unwrap();
        assert!(matches!(assign(&s, &s), Err(Error::Overflow { .. })));
        assert!(matches!(kmeans(&s, 1, 0, 1, 5), Err(Error::Overflow { .. })));
    }

    #[test]
    fn assign_matches_brute_force() {
        for &(n, k, d) in &[(1, 1, 1), (300, 17, 5), (1000, 60, 66), (9, 9, 3)] {
            let x = random(n, d, 3);
            let c: Vec<f64> = random(k, d, 4).iter().map(|v| v + 1000.0).collect();
            let (xs, cs) = (Seq::new("points", &x, n, d).unwrap(), Seq::new("centers", &c, k, d).unwrap());
            let (l, e) = assign(&xs, &cs).unwrap();
            let (bl, be) = brute(&x, &c, d);
            assert_eq!(l, bl);
            assert_eq!(e, be);
        }
        // Exact ties go to the lowest index, duplicates included.
        let x = [0.0, 0.0, 1.0, 1.0];
        let c = [1.0, 0.0, 0.0, 1.0, 1.0, 0.0];
        let (l, _) = assign(&Seq::new("p", &x, 2, 2).unwrap(), &Seq::new("c", &c, 3, 2).unwrap()).unwrap();
        assert_eq!(l, vec![0, 0]);
    }

    /// The bounds are lower bounds on the distance to every centre but the own.
    fn check_bounds(x: &[f64], c: &[f64], d: usize, labels: &[usize], bound: &[f64]) {
        for (i, r) in x.chunks_exact(d).enumerate() {
            let other = c.chunks_exact(d).enumerate().filter(|&(j, _)| j != labels[i]).map(|(_, cr)| sq_dist(r, cr).sqrt()).fold(f64::INFINITY, f64::min);
            assert!(bound[i] <= other, "point {i}: bound {} > {other}", bound[i]);
        }
    }

    /// The largest shift (distance), its centre, and the second largest.
    fn top_shift(a: &[f64], b: &[f64], d: usize) -> (f64, usize, f64) {
        let mut top = (0.0, usize::MAX, 0.0);
        for (j, (u, v)) in a.chunks_exact(d).zip(b.chunks_exact(d)).enumerate() {
            let r = sq_dist(u, v).sqrt();
            if r > top.0 {
                top = (r, j, top.0);
            } else if r > top.2 {
                top.2 = r;
            }
        }
        top
    }

    #[test]
    fn incremental_step_matches_full() {
        let (n, k, d) = (3000, 120, 7);
        let x = random(n, d, 11);
        let mut c = random(k, d, 12);
        let (mut l0, mut e0, mut b0) = (vec![0; n], vec![0.0; n], vec![0.0; n]);
        assign_step(&x, &Panels::new(&c, d, None), None, &mut l0, &mut e0, &mut b0);
        check_bounds(&x, &c, d, &l0, &b0);
        // Move a few centres (one onto a point, one far away, some a little).
        let c0 = c.clone();
        let mut moved = vec![false; k];
        for (j, f) in [(3, 0.3), (17, 5.0), (64, 0.01), (119, 1.0)] {
            moved[j] = true;
            for p in 0..d {
                c[j * d + p] += f * ((p + j) as f64).sin();
            }
        }
        c[5 * d..6 * d].copy_from_slice(&x[10 * d..11 * d]);
        moved[5] = true;
        let sub = Panels::new(&c, d, Some((0..k).filter(|&j| moved[j]).collect()));
        let (mut l1, mut e1, mut b1) = (vec![0; n], vec![0.0; n], vec![0.0; n]);
        let pv = Prev { labels: &l0, dist: &e0, bound: &b0, moved: &moved, top_shift: top_shift(&c, &c0, d), subset: &sub };
        assign_step(&x, &Panels::new(&c, d, None), Some(&pv), &mut l1, &mut e1, &mut b1);
        let (bl, be) = brute(&x, &c, d);
        assert_eq!(l1, bl);
        assert_eq!(e1, be);
        check_bounds(&x, &c, d, &l1, &b1);
        // Small moves of many centres: most points keep theirs by the bound test.
        let c1 = c.clone();
        let mut moved = vec![false; k];
        for j in (0..k).step_by(3) {
            moved[j] = true;
            for p in 0..d {
                c[j * d + p] += 1e-3 * ((3 * p + j) as f64).cos();
            }
        }
        let sub = Panels::new(&c, d, Some((0..k).filter(|&j| moved[j]).collect()));
        let (mut l2, mut e2, mut b2) = (vec![0; n], vec![0.0; n], vec![0.0; n]);
        let pv = Prev { labels: &l1, dist: &e1, bound: &b1, moved: &moved, top_shift: top_shift(&c, &c1, d), subset: &sub };
        assign_step(&x, &Panels::new(&c, d, None), Some(&pv), &mut l2, &mut e2, &mut b2);
        let (bl, be) = brute(&x, &c, d);
        assert_eq!(l2, bl);
        assert_eq!(e2, be);
        check_bounds(&x, &c, d, &l2, &b2);
        // Nothing moved: everything stays.
        let none = Panels::new(&c, d, Some(Vec::new()));
        let (mut l3, mut e3, mut b3) = (vec![0; n], vec![0.0; n], vec![0.0; n]);
        let still = vec![false; k];
        let pv = Prev { labels: &l2, dist: &e2, bound: &b2, moved: &still, top_shift: (0.0, usize::MAX, 0.0), subset: &none };
        assign_step(&x, &Panels::new(&c, d, None), Some(&pv), &mut l3, &mut e3, &mut b3);
        assert_eq!((l3, e3), (l2, e2));
    }

    #[test]
    fn deterministic_across_thread_counts() {
        let (n, d, k) = (1500, 8, 40);
        let x = random(n, d, 5);
        let s = Seq::new("points", &x, n, d).unwrap();
        let run = |t| {
            rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap().install(|| kmeans(&s, k, 42, 3, 100).unwrap())
        };
        let a = run(1);
        assert_eq!(a, run(2));
        assert_eq!(a, run(3));
        assert_eq!(a, kmeans(&s, k, 42, 3, 100).unwrap());
        assert_ne!(a.centers, kmeans(&s, k, 43, 3, 100).unwrap().centers);
    }

    #[test]
    fn never_worse_than_seeding_and_consistent() {
        let (n, d, k) = (2000, 6, 50);
        let x = random(n, d, 6);
        let s = Seq::new("points", &x, n, d).unwrap();
        let seed = 9;
        let km = kmeans(&s, k, seed, 1, 300).unwrap();
        // Re-create the seeding of the (only) restart on the centred data.
        let mean = column_mean(&x, n, d);
        let xc = centred(&x, &mean);
        let init = kmeans_pp(&xc, n, d, k, &mut Rng::new(SplitMix64(seed).next()));
        let (_, e0) = brute(&xc, &init, d);
        let init_inertia: f64 = e0.iter().sum();
        assert!(km.inertia <= init_inertia, "{} > {init_inertia}", km.inertia);
        // Labels are the nearest centres, and the inertia is theirs.
        let (bl, be) = brute(&x, &km.centers, d);
        assert_eq!(km.labels, bl);
        let tot: f64 = be.iter().sum();
        assert!((km.inertia - tot).abs() <= 1e-9 * tot);
        assert!(km.n_iter >= 1 && km.n_iter <= 300);
    }

    #[test]
    fn recovers_blobs() {
        let (c, m, d) = (12, 40, 5);
        let (x, truth) = blobs(c, m, d, 7);
        let s = Seq::new("points", &x, c * m, d).unwrap();
        let km = kmeans(&s, c, 0, 5, 300).unwrap();
        // Same partition up to relabelling.
        let mut map = vec![usize::MAX; c];
        for (&l, &t) in km.labels.iter().zip(&truth) {
            if map[t] == usize::MAX {
                map[t] = l;
            }
            assert_eq!(map[t], l);
        }
        let mut used = map.clone();
        used.sort_unstable();
        used.dedup();
        assert_eq!(used.len(), c);
        // Inertia about the noise level: n * d * 1.
        assert!(km.inertia < 1.3 * (c * m * d) as f64);
    }

    #[test]
    fn k_equals_n_and_duplicates() {
        let x = [1.0, 1.0, 1.0, 1.0, 5.0, 5.0, 1.0, 1.0];
        let s = Seq::new("points", &x, 4, 2).unwrap();
        let km = kmeans(&s, 4, 0, 2, 10).unwrap();
        assert_eq!(km.inertia, 0.0);
        let km = kmeans(&s, 2, 0, 2, 10).unwrap();
        assert_eq!(km.inertia, 0.0);
        let one = kmeans(&s, 1, 0, 1, 10).unwrap();
        assert_eq!(one.centers, vec![2.0, 2.0]);
    }

    #[test]
    fn duplicates_and_empty_clusters() {
        // 40 distinct points, each 6 times, in 60 clusters: seeding runs out
        // of distinct points, so Lloyd re-seeds empty clusters.
        let (m, rep, d) = (40, 6, 3);
        let base = random(m, d, 21);
        let x: Vec<f64> = (0..m * rep).flat_map(|i| base[(i % m) * d..(i % m + 1) * d].to_vec()).collect();
        let s = Seq::new("points", &x, m * rep, d).unwrap();
        for seed in 0..4 {
            let km = kmeans(&s, 60, seed, 2, 50).unwrap();
            let (bl, be) = brute(&x, &km.centers, d);
            assert_eq!(km.labels, bl);
            assert!(km.inertia <= 1e-20 && be.iter().sum::<f64>() <= 1e-20);
        }
    }

    #[test]
    fn bad_arguments() {
        let x = random(10, 2, 1);
        let s = Seq::new("points", &x, 10, 2).unwrap();
        let arg = |r: Result<KMeans>| match r {
            Err(Error::Param { arg, .. }) => arg,
            r => panic!("{r:?}"),
        };
        assert_eq!(arg(kmeans(&s, 0, 0, 1, 1)), "k");
        assert_eq!(arg(kmeans(&s, 11, 0, 1, 1)), "k");
        assert_eq!(arg(kmeans(&s, 2, 0, 0, 1)), "n_init");
        assert_eq!(arg(kmeans(&s, 2, 0, 1, 0)), "max_iter");
        let c = [0.0; 3];
        let cs = Seq::new("centers", &c, 1, 3).unwrap();
        assert!(matches!(assign(&s, &cs), Err(Error::Shape { arg, .. }) if arg == "centers"));
    }
}
