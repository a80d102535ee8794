//! Soft-DTW (Cuturi & Blondel, 2017) with squared Euclidean local cost, its
//! gradients, expected alignment and divergence.
//!
//! `R[i][j] = C[i][j] + softmin_g(R[i-1][j-1], R[i-1][j], R[i][j-1])` with
//! `softmin_g(a) = -g log sum exp(-a / g)`; the value is `R[n-1][m-1]` and
//! equals `tslearn.metrics.soft_dtw`. Everything accumulates in `f64`.
//!
//! The forward pass stores, for every cell, the softmin weights of its three
//! predecessors. Those are exactly the factors of the backward recursion of
//! the paper (Algorithm 2), so the backward pass needs no exponentials:
//! `E[i][j] = E[i+1][j] wu[i+1][j] + E[i][j+1] wl[i][j+1] + E[i+1][j+1] wd[i+1][j+1]`.
//! Both recursions sweep anti-diagonals, whose cells are independent, four
//! cells at a time with AVX2 when the CPU has it.

use rayon::prelude::*;

use crate::cost::{centred_padded, Costs};
use crate::scratch::Buf;
use crate::simd::dot_supported;
use crate::simd::{exp_neg, ln_1_3};
use crate::error::{Error, Result};
use crate::memory;
use crate::seq::{same_features, Seq};

fn check_gamma(gamma: f64) -> Result<()> {
    if gamma.is_nan() || gamma <= 0.0 || !gamma.is_finite() {
        return Err(Error::param("gamma", format!("must be a finite number > 0, got {gamma}")));
    }
    Ok(())
}

/// Diagonal-major layout of an `n x m` grid. Anti-diagonal `d` holds the
/// cells `(i, d - i)` for `i in lo(d)..=hi(d)`, stored contiguously with one
/// padding slot on each side; two extra all-padding diagonals follow the last
/// one. Cells on one anti-diagonal do not depend on each other, so the
/// recursions run over them with SIMD.
struct Diag {
    n: usize,
    m: usize,
    off: Vec<usize>,
}

impl Diag {
    fn new(n: usize, m: usize) -> Diag {
        let nd = n + m - 1;
        let mut off = Vec::with_capacity(nd + 3);
        let mut acc = 0;
        for d in 0..nd + 2 {
            off.push(acc);
            acc += if d < nd { Self::hi_of(n, d) + 3 - Self::lo_of(m, d) } else { 3 };
        }
        off.push(acc);
        Diag { n, m, off }
    }
    #[inline]
    fn lo_of(m: usize, d: usize) -> usize {
        d.saturating_sub(m - 1)
    }
    #[inline]
    fn hi_of(n: usize, d: usize) -> usize {
        d.min(n - 1)
    }
    #[inline]
    fn lo(&self, d: usize) -> usize {
        Self::lo_of(self.m, d)
    }
    #[inline]
    fn hi(&self, d: usize) -> usize {
        Self::hi_of(self.n, d)
    }
    /// Storage index of cell `(i, d - i)`; `i` may be `lo(d) - 1` or `hi(d) + 1`
    /// (padding).
    #[inline]
    fn slot(&self, d: usize, i: usize) -> usize {
        self.off[d] + i + 1 - self.lo(d)
    }
    fn len(&self) -> usize {
        *self.off.last().unwrap()
    }
    /// Zero the padding slots of a diagonal-major buffer (the two around each
    /// diagonal and the trailing all-padding diagonals).
    fn zero_padding(&self, b: &mut [f64]) {
        let nd = self.diagonals();
        for d in 0..nd {
            b[self.off[d]] = 0.0;
            b[self.off[d + 1] - 1] = 0.0;
        }
        b[self.off[nd]..].fill(0.0);
    }
    fn diagonals(&self) -> usize {
        self.n + self.m - 1
    }
}

/// Predecessor weights of every cell, diagonal-major (see [`Diag`]): `wd` for
/// `(i-1, j-1)`, `wu` for `(i-1, j)`, `wl` for `(i, j-1)`; padding 0.
struct Weights {
    wd: Buf,
    wu: Buf,
    wl: Buf,
}

impl Weights {
    /// Weights for the grid of `lay`: every cell is written by the forward
    /// pass, so only the padding is zeroed here.
    fn for_grid(lay: &Diag) -> Weights {
        let len = lay.len();
        let mut w = Weights { wd: Buf::reused(len), wu: Buf::reused(len), wl: Buf::reused(len) };
        for b in [&mut w.wd, &mut w.wu, &mut w.wl] {
            lay.zero_padding(b);
        }
        w
    }
    #[cfg(test)]
    fn new(len: usize) -> Weights {
        Weights { wd: Buf::zeroed(len), wu: Buf::zeroed(len), wl: Buf::zeroed(len) }
    }
    fn none() -> Weights {
        Weights { wd: Buf::zeroed(0), wu: Buf::zeroed(0), wl: Buf::zeroed(0) }
    }
}

/// One soft-min cell: returns `R` and the three predecessor weights. With
/// `mn <= md <= mx` the sorted predecessors, the soft-min is
/// `mn - g ln(1 + e1 + e2)`, `e1 = exp((mn - md) / g)`, `e2 = exp((mn - mx) / g)`:
/// two exponentials instead of three. A predecessor's weight is `1`, `e1` or
/// `e2` (by which of `mn`, `md`, `mx` it equals) over the sum.
#[inline(always)]
fn cell(cost: f64, a: f64, b: f64, l: f64, gamma: f64, ig: f64) -> (f64, f64, f64, f64) {
    let (lo, hi) = (min2(a, b), max2(a, b));
    let mn = min2(lo, l);
    let mx = max2(hi, l);
    let md = max2(lo, min2(hi, l));
    let e1 = exp_neg((mn - md) * ig);
    let e2 = exp_neg((mn - mx) * ig);
    let s = 1.0 + e1 + e2;
    let is = 1.0 / s;
    let wt = |p: f64| (if p == mn { 1.0 } else if p == md { e1 } else { e2 }) * is;
    ((-gamma).mul_add(ln_1_3(s), cost + mn), wt(a), wt(b), wt(l))
}

#[inline(always)]
fn max2(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else {
        b
    }
}

#[inline(always)]
fn min2(a: f64, b: f64) -> f64 {
    if a < b {
        a
    } else {
        b
    }
}

/// Forward recursion over the row-major cost matrix `c` (n x m). Returns the
/// soft-DTW value; fills `w` when given.
fn forward(c: &[f64], lay: &Diag, gamma: f64, w: Option<&mut Weights>) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::has_avx512() && crate::simd::has_avx2_fma() {
        // SAFETY: AVX-512F is present; all indices are in range (see forward_scalar).
        return unsafe {
            match w {
                Some(w) => forward_avx512::<true>(c, lay, gamma, w),
                None => forward_avx512::<false>(c, lay, gamma, &mut Weights::none()),
            }
        };
    }
    #[cfg(target_arch = "x86_64")]
    if crate::simd::has_avx2_fma() {
        // SAFETY: AVX2 and FMA are present; all indices are in range (see forward_scalar).
        return unsafe {
            match w {
                Some(w) => forward_avx2::<true>(c, lay, gamma, w),
                None => forward_avx2::<false>(c, lay, gamma, &mut Weights::none()),
            }
        };
    }
    match w {
        Some(w) => forward_scalar::<true>(c, lay, gamma, w),
        None => forward_scalar::<false>(c, lay, gamma, &mut Weights::none()),
    }
}

/// Rolling R diagonals: slot `i + 1` holds cell `i`; slot 0 is row -1.
fn r_buffers(n: usize) -> [Buf; 3] {
    let inf = f64::INFINITY;
    let mut r2 = Buf::filled(n + 2, inf);
    r2[0] = 0.0; // the virtual cell (-1, -1)
    [r2, Buf::filled(n + 2, inf), Buf::filled(n + 2, inf)]
}

fn forward_scalar<const W: bool>(c: &[f64], lay: &Diag, gamma: f64, w: &mut Weights) -> f64 {
    let (n, m) = (lay.n, lay.m);
    let ig = 1.0 / gamma;
    let [mut r2, mut r1, mut r0] = r_buffers(n);
    for d in 0..lay.diagonals() {
        let (lo, hi) = (lay.lo(d), lay.hi(d));
        r0[lo] = f64::INFINITY;
        r0[hi + 2] = f64::INFINITY;
        for i in lo..=hi {
            let (v, a, b, l) = cell(c[i * m + d - i], r2[i], r1[i], r1[i + 1], gamma, ig);
            r0[i + 1] = v;
            if W {
                let k = lay.slot(d, i);
                (w.wd[k], w.wu[k], w.wl[k]) = (a, b, l);
            }
        }
        std::mem::swap(&mut r2, &mut r1);
        std::mem::swap(&mut r1, &mut r0);
    }
    r1[n]
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn forward_avx2<const W: bool>(c: &[f64], lay: &Diag, gamma: f64, w: &mut Weights) -> f64 {
    use crate::simd::{exp_neg_avx2, ln_1_3_avx2};
    use std::arch::x86_64::*;
    let (n, m) = (lay.n, lay.m);
    let ig = 1.0 / gamma;
    let (vg, vig, one) = (_mm256_set1_pd(gamma), _mm256_set1_pd(ig), _mm256_set1_pd(1.0));
    let [mut r2, mut r1, mut r0] = r_buffers(n);
    let cp = c.as_ptr();
    let step = m - 1; // c[i * m + d - i] = c[i * (m - 1) + d]
    for d in 0..lay.diagonals() {
        let (lo, hi) = (lay.lo(d), lay.hi(d));
        r0[lo] = f64::INFINITY;
        r0[hi + 2] = f64::INFINITY;
        let mut i = lo;
        let base = if W { lay.slot(d, lo) } else { 0 };
        while i + 4 <= hi + 1 {
            let a = _mm256_loadu_pd(r2.as_ptr().add(i));
            let b = _mm256_loadu_pd(r1.as_ptr().add(i));
            let l = _mm256_loadu_pd(r1.as_ptr().add(i + 1));
            let q = cp.add(i * step + d);
            let cost = _mm256_set_pd(*q.add(3 * step), *q.add(2 * step), *q.add(step), *q);
            let (lo2, hi2) = (_mm256_min_pd(a, b), _mm256_max_pd(a, b));
            let mn = _mm256_min_pd(lo2, l);
            let mx = _mm256_max_pd(hi2, l);
            let md = _mm256_max_pd(lo2, _mm256_min_pd(hi2, l));
            let e1 = exp_neg_avx2(_mm256_mul_pd(_mm256_sub_pd(mn, md), vig));
            let e2 = exp_neg_avx2(_mm256_mul_pd(_mm256_sub_pd(mn, mx), vig));
            let s = _mm256_add_pd(_mm256_add_pd(one, e1), e2);
            let v = _mm256_fnmadd_pd(vg, ln_1_3_avx2(s), _mm256_add_pd(cost, mn));
            _mm256_storeu_pd(r0.as_mut_ptr().add(i + 1), v);
            if W {
                let is = _mm256_div_pd(one, s);
                // 1 where p == mn, else e1 where p == md, else e2.
                let wt = |p: __m256d| {
                    let t = _mm256_blendv_pd(e2, e1, _mm256_cmp_pd(p, md, _CMP_EQ_OQ));
                    _mm256_mul_pd(_mm256_blendv_pd(t, one, _mm256_cmp_pd(p, mn, _CMP_EQ_OQ)), is)
                };
                let k = base + (i - lo);
                _mm256_storeu_pd(w.wd.as_mut_ptr().add(k), wt(a));
                _mm256_storeu_pd(w.wu.as_mut_ptr().add(k), wt(b));
                _mm256_storeu_pd(w.wl.as_mut_ptr().add(k), wt(l));
            }
            i += 4;
        }
        while i <= hi {
            let (v, a, b, l) = cell(c[i * m + d - i], r2[i], r1[i], r1[i + 1], gamma, ig);
            r0[i + 1] = v;
            if W {
                let k = base + (i - lo);
                (w.wd[k], w.wu[k], w.wl[k]) = (a, b, l);
            }
            i += 1;
        }
        std::mem::swap(&mut r2, &mut r1);
        std::mem::swap(&mut r1, &mut r0);
    }
    r1[n]
}

/// [`forward_avx2`] with 8 lanes; the last partial vector of each diagonal is
/// masked instead of finished in scalar code.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn forward_avx512<const W: bool>(c: &[f64], lay: &Diag, gamma: f64, w: &mut Weights) -> f64 {
    use crate::simd::{exp_neg_avx512, ln_1_3_avx512};
    use std::arch::x86_64::*;
    let (n, m) = (lay.n, lay.m);
    let ig = 1.0 / gamma;
    let (vg, vig, one) = (_mm512_set1_pd(gamma), _mm512_set1_pd(ig), _mm512_set1_pd(1.0));
    let [mut r2, mut r1, mut r0] = r_buffers(n);
    let cp = c.as_ptr();
    let step = (m - 1) as i64; // c[i * m + d - i] = c[i * (m - 1) + d]
    let lanes = _mm512_mul_epi32(_mm512_set_epi64(7, 6, 5, 4, 3, 2, 1, 0), _mm512_set1_epi64(step));
    for d in 0..lay.diagonals() {
        let (lo, hi) = (lay.lo(d), lay.hi(d));
        r0[lo] = f64::INFINITY;
        r0[hi + 2] = f64::INFINITY;
        let base = if W { lay.slot(d, lo) } else { 0 };
        let mut i = lo;
        while i <= hi {
            let k: __mmask8 = if hi + 1 - i >= 8 { 0xff } else { (1u8 << (hi + 1 - i)) - 1 };
            let a = _mm512_mask_loadu_pd(_mm512_set1_pd(f64::INFINITY), k, r2.as_ptr().add(i));
            let b = _mm512_mask_loadu_pd(_mm512_set1_pd(f64::INFINITY), k, r1.as_ptr().add(i));
            let l = _mm512_mask_loadu_pd(_mm512_set1_pd(f64::INFINITY), k, r1.as_ptr().add(i + 1));
            let idx = _mm512_add_epi64(lanes, _mm512_set1_epi64(i as i64 * step + d as i64));
            let cost = _mm512_mask_i64gather_pd::<8>(_mm512_setzero_pd(), k, idx, cp);
            let (lo2, hi2) = (_mm512_min_pd(a, b), _mm512_max_pd(a, b));
            let mn = _mm512_min_pd(lo2, l);
            let mx = _mm512_max_pd(hi2, l);
            let md = _mm512_max_pd(lo2, _mm512_min_pd(hi2, l));
            // Masked-off lanes hold inf everywhere; keep them finite-free of NaN.
            let mn = _mm512_mask_mov_pd(_mm512_setzero_pd(), k, mn);
            let md = _mm512_mask_mov_pd(_mm512_setzero_pd(), k, md);
            let mx = _mm512_mask_mov_pd(_mm512_setzero_pd(), k, mx);
            let e1 = exp_neg_avx512(_mm512_mul_pd(_mm512_sub_pd(mn, md), vig));
            let e2 = exp_neg_avx512(_mm512_mul_pd(_mm512_sub_pd(mn, mx), vig));
            let s = _mm512_add_pd(_mm512_add_pd(one, e1), e2);
            let v = _mm512_fnmadd_pd(vg, ln_1_3_avx512(s), _mm512_add_pd(cost, mn));
            _mm512_mask_storeu_pd(r0.as_mut_ptr().add(i + 1), k, v);
            if W {
                let is = _mm512_div_pd(one, s);
                // 1 where p == mn, else e1 where p == md, else e2.
                let wt = |p: __m512d| {
                    let t = _mm512_mask_blend_pd(_mm512_cmp_pd_mask(p, md, _CMP_EQ_OQ), e2, e1);
                    _mm512_mul_pd(_mm512_mask_blend_pd(_mm512_cmp_pd_mask(p, mn, _CMP_EQ_OQ), t, one), is)
                };
                let o = base + (i - lo);
                _mm512_mask_storeu_pd(w.wd.as_mut_ptr().add(o), k, wt(a));
                _mm512_mask_storeu_pd(w.wu.as_mut_ptr().add(o), k, wt(b));
                _mm512_mask_storeu_pd(w.wl.as_mut_ptr().add(o), k, wt(l));
            }
            i += 8;
        }
        std::mem::swap(&mut r2, &mut r1);
        std::mem::swap(&mut r1, &mut r0);
    }
    r1[n]
}

/// Backward recursion (Cuturi & Blondel, Algorithm 2, with the stored
/// weights): the expected alignment `E`, diagonal-major.
#[inline(always)]
fn backward_body(w: &Weights, lay: &Diag) -> Buf {
    let (n, nd) = (lay.n, lay.diagonals());
    // Every real slot is written below (the last diagonal's one cell here).
    let mut e = Buf::reused(lay.len());
    lay.zero_padding(&mut e);
    e[lay.slot(nd - 1, n - 1)] = 1.0;
    for d in (0..nd - 1).rev() {
        let (lo, hi) = (lay.lo(d), lay.hi(d));
        let len = hi + 1 - lo;
        // Successors of (i, j): (i+1, j) and (i, j+1) on d+1, (i+1, j+1) on d+2.
        let (k_down, k_right, k_diag) = (lay.slot(d + 1, lo + 1), lay.slot(d + 1, lo), lay.slot(d + 2, lo + 1));
        let k0 = lay.slot(d, lo);
        let (head, tail) = e.split_at_mut(k0 + len);
        let out = &mut head[k0..];
        let base = k0 + len;
        let ed = &tail[k_down - base..][..len];
        let er = &tail[k_right - base..][..len];
        let eg = &tail[k_diag - base..][..len];
        let wu = &w.wu[k_down..][..len];
        let wl = &w.wl[k_right..][..len];
        let wd = &w.wd[k_diag..][..len];
        for t in 0..len {
            out[t] = ed[t] * wu[t] + er[t] * wl[t] + eg[t] * wd[t];
        }
    }
    e
}

fn backward(w: &Weights, lay: &Diag) -> Buf {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::has_avx2_fma() {
        #[target_feature(enable = "avx2,fma")]
        unsafe fn avx2(w: &Weights, lay: &Diag) -> Buf {
            backward_body(w, lay)
        }
        // SAFETY: AVX2 and FMA are present.
        return unsafe { avx2(w, lay) };
    }
    backward_body(w, lay)
}

/// Diagonal-major `E` to row-major `(n, m)`, and on request also its
/// transpose `(m, n)`, in one pass.
fn to_rows(e: &[f64], lay: &Diag, transpose: bool) -> (Buf, Option<Buf>) {
    let (n, m) = (lay.n, lay.m);
    let mut out = Buf::reused(n * m); // every cell is written
    let mut outt = transpose.then(|| Buf::reused(n * m));
    for d in 0..lay.diagonals() {
        let (lo, hi) = (lay.lo(d), lay.hi(d));
        let k = lay.slot(d, lo);
        let src = &e[k..k + hi + 1 - lo];
        for (t, v) in src.iter().enumerate() {
            let (i, j) = (lo + t, d - lo - t);
            out[i * m + j] = *v;
        }
        if let Some(ot) = outt.as_deref_mut() {
            for (t, v) in src.iter().enumerate() {
                let (i, j) = (lo + t, d - lo - t);
                ot[j * n + i] = *v;
            }
        }
    }
    (out, outt)
}

/// What one soft-DTW evaluation computes besides the value.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Want {
    /// Gradient with respect to `x`, shape of `x`.
    pub grad_x: bool,
    /// Gradient with respect to `y`, shape of `y`.
    pub grad_y: bool,
    /// Expected alignment `E`, `(n, m)`.
    pub alignment: bool,
}

/// Value and, on request, gradients and alignment of one soft-DTW evaluation.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SoftDtw {
    pub value: f64,
    /// Row-major, shape of `x`.
    pub grad_x: Option<Vec<f64>>,
    /// Row-major, shape of `y`.
    pub grad_y: Option<Vec<f64>>,
    /// Row-major `(n, m)`.
    pub alignment: Option<Vec<f64>>,
}

/// Soft-DTW with whatever `want` asks for. Inputs must be validated and of
/// equal feature size.
fn evaluate(x: &Seq, y: &Seq, gamma: f64, want: Want) -> Result<SoftDtw> {
    let (n, m, d) = (x.frames(), y.frames(), x.features());
    memory::check(need_bytes(n, m, want), &format!("soft-DTW of a {n} x {m} pair"))?;
    let mut c = Buf::reused(n * m); // written in full
    Costs::new(x, y).fill(0..n, 0..m, &mut c, m);
    let lay = Diag::new(n, m);
    if !(want.grad_x || want.grad_y || want.alignment) {
        return finite(SoftDtw { value: forward(&c, &lay, gamma, None), ..Default::default() });
    }
    let mut w = Weights::for_grid(&lay);
    let value = forward(&c, &lay, gamma, Some(&mut w));
    if !value.is_finite() {
        return Err(Error::Overflow { arg: "x, y".into() });
    }
    drop(c);
    let ed = backward(&w, &lay);
    drop(w);
    let (e, et) = to_rows(&ed, &lay, want.grad_y);
    let mut out = SoftDtw { value, ..Default::default() };
    if want.grad_x || want.grad_y {
        // dC_ij/dx_i = 2 (x_i - y_j), dC_ij/dy_j = 2 (y_j - x_i), on centred
        // copies (translation invariant) so that little cancels.
        // Centring must not overflow (values near 1e154 and beyond): an error, not NaN.
        let lim = (f64::MAX / (8.0 * d as f64)).sqrt();
        if x.data().iter().chain(y.data()).any(|v| v.abs() > lim) {
            return Err(Error::Overflow { arg: "x, y".into() });
        }
        let (xc, yc, ld) = centred_padded(x, y);
        if want.grad_x {
            // gx = 2 (rowsum(E) * x - E y)
            out.grad_x = Some(grad(&e, n, m, &xc, &yc, d, ld));
        }
        if let Some(et) = et {
            // gy = 2 (colsum(E) * y - E^T x)
            out.grad_y = Some(grad(&et, m, n, &yc, &xc, d, ld));
        }
    }
    if want.alignment {
        out.alignment = Some(e.into_vec());
    }
    Ok(out)
}

/// Peak bytes of one [`evaluate`] call: the cost matrix for a value; with
/// gradients or the alignment, the soft-min weights (three values a cell),
/// then the backward pass and the row-major alignments (about four matrices
/// alive at once).
pub(crate) fn need_bytes(n: usize, m: usize, want: Want) -> u64 {
    let cells = (n as u128 + 2) * (m as u128 + 2);
    let mats: u128 = if want.grad_x || want.grad_y || want.alignment { 4 } else { 1 };
    u64::try_from(cells * mats * 8).unwrap_or(u64::MAX)
}

/// `2 (rowsum(E) * a - E b)` for `E` (r x s), `a` (r x d), `b` (s x d), with
/// `a` and `b` in rows padded to `ld`. Only the nonzero span of each row of
/// `E` is visited (alignments are banded around the optimal path; far cells
/// underflow to exactly 0).
fn grad(e: &[f64], r: usize, s: usize, a: &[f64], b: &[f64], d: usize, ld: usize) -> Vec<f64> {
    let support: Vec<(usize, usize)> = e
        .chunks_exact(s)
        .map(|row| match row.iter().position(|v| *v != 0.0) {
            None => (0, 0),
            Some(p0) => (p0, s - row.iter().rev().position(|v| *v != 0.0).unwrap_or(0)),
        })
        .collect();
    let mut g = vec![0.0; r * d];
    dot_supported(e, b, s, ld, &support, d, &mut g);
    for (((grow, arow), erow), &(p0, p1)) in g.chunks_exact_mut(d).zip(a.chunks_exact(ld)).zip(e.chunks_exact(s)).zip(&support) {
        let rs: f64 = erow[p0..p1].iter().sum();
        for (gv, av) in grow.iter_mut().zip(arow) {
            *gv = 2.0 * (rs * av - *gv);
        }
    }
    g
}

/// Finite inputs can still overflow the cost; that is an error, not an inf.
fn finite(r: SoftDtw) -> Result<SoftDtw> {
    if r.value.is_finite() {
        Ok(r)
    } else {
        Err(Error::Overflow { arg: "x, y".into() })
    }
}

/// Soft-DTW divergence `D(x, y) - (D(x, x) + D(y, y)) / 2` and, on request,
/// its gradients (`want.alignment` is ignored).
fn evaluate_divergence(x: &Seq, y: &Seq, gamma: f64, want: Want) -> Result<SoftDtw> {
    let want = Want { alignment: false, ..want };
    let xy = evaluate(x, y, gamma, want)?;
    let xx = evaluate(x, x, gamma, Want { grad_x: want.grad_x, grad_y: want.grad_x, alignment: false })?;
    let yy = evaluate(y, y, gamma, Want { grad_x: want.grad_y, grad_y: want.grad_y, alignment: false })?;
    let value = xy.value - 0.5 * (xx.value + yy.value);
    // d/dx [D(x, x) / 2] = (g1 + g2) / 2 with g1, g2 the gradients in the first
    // and second argument.
    let combine = |g: Option<Vec<f64>>, s: &SoftDtw| -> Option<Vec<f64>> {
        g.map(|mut g| {
            let (a, b) = (s.grad_x.as_ref().unwrap(), s.grad_y.as_ref().unwrap());
            for ((gv, av), bv) in g.iter_mut().zip(a).zip(b) {
                *gv -= 0.5 * (av + bv);
            }
            g
        })
    };
    finite(SoftDtw { value, grad_x: combine(xy.grad_x, &xx), grad_y: combine(xy.grad_y, &yy), alignment: None })
}

fn check_pair(x: &Seq, y: &Seq, gamma: f64) -> Result<()> {
    check_gamma(gamma)?;
    same_features(x, y, "x", "y")
}

/// Soft-DTW value between `x` (n, d) and `y` (m, d).
pub fn soft_dtw(x: &Seq, y: &Seq, gamma: f64) -> Result<f64> {
    check_pair(x, y, gamma)?;
    Ok(evaluate(x, y, gamma, Want::default())?.value)
}

/// Soft-DTW value and its gradient with respect to `x` (row-major, (n, d)).
pub fn soft_dtw_grad(x: &Seq, y: &Seq, gamma: f64) -> Result<(f64, Vec<f64>)> {
    check_pair(x, y, gamma)?;
    let r = evaluate(x, y, gamma, Want { grad_x: true, ..Default::default() })?;
    Ok((r.value, r.grad_x.unwrap()))
}

/// Soft-DTW value and expected alignment `E` (row-major, (n, m)), the gradient
/// of the value with respect to the cost matrix.
pub fn soft_dtw_alignment(x: &Seq, y: &Seq, gamma: f64) -> Result<(f64, Vec<f64>)> {
    check_pair(x, y, gamma)?;
    let r = evaluate(x, y, gamma, Want { alignment: true, ..Default::default() })?;
    Ok((r.value, r.alignment.unwrap()))
}

/// Soft-DTW divergence `D(x, y) - (D(x, x) + D(y, y)) / 2`.
pub fn soft_dtw_divergence(x: &Seq, y: &Seq, gamma: f64) -> Result<f64> {
    check_pair(x, y, gamma)?;
    Ok(evaluate_divergence(x, y, gamma, Want::default())?.value)
}

/// General single-pair entry point: value of soft-DTW or of its divergence,
/// with the gradients and alignment `want` asks for.
pub fn soft_dtw_eval(x: &Seq, y: &Seq, gamma: f64, divergence: bool, want: Want) -> Result<SoftDtw> {
    check_pair(x, y, gamma)?;
    if divergence {
        evaluate_divergence(x, y, gamma, want)
    } else {
        evaluate(x, y, gamma, want)
    }
}

/// Batched soft-DTW (or divergence) over the pairs `(xs[k], ys[k])`, in
/// parallel, with the gradients `want` asks for.
pub fn soft_dtw_batch(xs: &[Seq], ys: &[Seq], gamma: f64, divergence: bool, want: Want) -> Result<Vec<SoftDtw>> {
    check_gamma(gamma)?;
    if xs.len() != ys.len() {
        return Err(Error::shape("ys", format!("has {} sequences but xs has {}", ys.len(), xs.len())));
    }
    let mut peak: Vec<u64> = Vec::with_capacity(xs.len());
    for (k, (x, y)) in xs.iter().zip(ys).enumerate() {
        same_features(x, y, &format!("xs[{k}]"), &format!("ys[{k}]"))?;
        let one = need_bytes(x.frames(), y.frames(), want);
        // A divergence also evaluates (x, x) and (y, y), one after the other.
        peak.push(if divergence { one.max(need_bytes(x.frames(), x.frames(), want)).max(need_bytes(y.frames(), y.frames(), want)) } else { one });
    }
    // The pairs run on all of rayon's threads at once: the largest ones may
    // be alive together.
    peak.sort_unstable_by(|a, b| b.cmp(a));
    let together: u64 = peak.iter().take(rayon::current_num_threads()).fold(0u64, |a, &b| a.saturating_add(b));
    memory::check(together, &format!("soft_dtw_batch of {} pairs (the largest running together on {} threads)", xs.len(), rayon::current_num_threads()))?;
    xs.par_iter()
        .zip(ys.par_iter())
        .enumerate()
        .map(|(k, (x, y))| {
            let r = if divergence { evaluate_divergence(x, y, gamma, want) } else { evaluate(x, y, gamma, want) };
            r.map_err(|e| e.with_arg(&format!("xs[{k}], ys[{k}]")))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cost::sq_dist;

    fn data(len: usize, seed: u64) -> Vec<f64> {
        let mut s = seed.wrapping_mul(0x9E3779B97F4A7C15).wrapping_add(1);
        (0..len)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
            })
            .collect()
    }

    /// The textbook recursion with `(n+2) x (m+2)` R, as in the paper.
    fn naive(x: &Seq, y: &Seq, g: f64) -> f64 {
        let (n, m) = (x.frames(), y.frames());
        let mut r = vec![vec![f64::INFINITY; m + 1]; n + 1];
        r[0][0] = 0.0;
        for i in 1..=n {
            for j in 1..=m {
                let v = [r[i - 1][j - 1], r[i - 1][j], r[i][j - 1]];
                let mx = v.iter().map(|a| -a / g).fold(f64::NEG_INFINITY, f64::max);
                let s: f64 = v.iter().map(|a| (-a / g - mx).exp()).sum();
                r[i][j] = sq_dist(x.frame(i - 1), y.frame(j - 1)) - g * (s.ln() + mx);
            }
        }
        r[n][m]
    }

    #[test]
    fn value_matches_naive() {
        for (n, m, d) in [(1, 1, 2), (3, 8, 2), (12, 7, 3), (20, 20, 4)] {
            let (a, b) = (data(n * d, 1 + n as u64), data(m * d, 99 + m as u64));
            let x = Seq::new("x", &a, n, d).unwrap();
            let y = Seq::new("y", &b, m, d).unwrap();
            for g in [0.01, 0.1, 1.0, 10.0] {
                let want = naive(&x, &y, g);
                let got = soft_dtw(&x, &y, g).unwrap();
                assert!((got - want).abs() <= 1e-11 * want.abs().max(1.0), "{n}x{m} g={g}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn gradients_match_finite_differences() {
        let (n, m, d) = (6, 9, 3);
        let (a, b) = (data(n * d, 5), data(m * d, 6));
        for div in [false, true] {
            for g in [0.1, 1.0] {
                let x = Seq::new("x", &a, n, d).unwrap();
                let y = Seq::new("y", &b, m, d).unwrap();
                let r = soft_dtw_eval(&x, &y, g, div, Want { grad_x: true, grad_y: true, alignment: false }).unwrap();
                let f = |a: &[f64], b: &[f64]| {
                    let x = Seq::new("x", a, n, d).unwrap();
                    let y = Seq::new("y", b, m, d).unwrap();
                    soft_dtw_eval(&x, &y, g, div, Want::default()).unwrap().value
                };
                let h = 1e-6;
                for k in 0..n * d {
                    let (mut ap, mut am) = (a.clone(), a.clone());
                    ap[k] += h;
                    am[k] -= h;
                    let fd = (f(&ap, &b) - f(&am, &b)) / (2.0 * h);
                    let an = r.grad_x.as_ref().unwrap()[k];
                    assert!((fd - an).abs() <= 1e-6 * an.abs().max(1.0), "gx[{k}] {fd} vs {an}");
                }
                for k in 0..m * d {
                    let (mut bp, mut bm) = (b.clone(), b.clone());
                    bp[k] += h;
                    bm[k] -= h;
                    let fd = (f(&a, &bp) - f(&a, &bm)) / (2.0 * h);
                    let an = r.grad_y.as_ref().unwrap()[k];
                    assert!((fd - an).abs() <= 1e-6 * an.abs().max(1.0), "gy[{k}] {fd} vs {an}");
                }
            }
        }
    }

    #[test]
    fn alignment_rows_are_a_soft_path() {
        let (a, b) = (data(30, 3), data(40, 4));
        let x = Seq::new("x", &a, 10, 3).unwrap();
        let y = Seq::new("y", &b, 8, 5).unwrap();
        assert!(soft_dtw(&x, &y, 1.0).is_err());
        let y = Seq::new("y", &b[..24], 8, 3).unwrap();
        let (_, e) = soft_dtw_alignment(&x, &y, 0.5).unwrap();
        assert!((e[0] - 1.0).abs() < 1e-12 && (e[10 * 8 - 1] - 1.0).abs() < 1e-12);
        assert!(e.iter().all(|v| (0.0..=1.0 + 1e-12).contains(v)));
    }

    #[test]
    fn simd_and_scalar_recursions_agree() {
        for (n, m) in [(1, 1), (1, 9), (9, 1), (30, 17), (17, 30), (64, 64)] {
            let c: Vec<f64> = data(n * m, (n * 31 + m) as u64).iter().map(|v| v * v * 3.0).collect();
            let lay = Diag::new(n, m);
            for g in [0.01, 1.0] {
                let len = lay.len();
                let mut w1 = Weights::new(len);
                let mut w2 = Weights::new(len);
                let a = forward(&c, &lay, g, Some(&mut w1));
                let b = forward_scalar::<true>(&c, &lay, g, &mut w2);
                assert_eq!(a, b, "{n}x{m} g={g}");
                #[cfg(target_arch = "x86_64")]
                if crate::simd::has_avx2_fma() {
                    let mut w3 = Weights::new(len);
                    // SAFETY: AVX2 and FMA are present.
                    let v = unsafe { forward_avx2::<true>(&c, &lay, g, &mut w3) };
                    assert_eq!(v, b);
                    assert_eq!(*w3.wd, *w2.wd);
                }
                assert_eq!(*w1.wd, *w2.wd);
                assert_eq!(*w1.wu, *w2.wu);
                assert_eq!(*w1.wl, *w2.wl);
                assert_eq!(*backward(&w1, &lay), *backward_body(&w2, &lay));
            }
        }
    }

    #[test]
    fn divergence_is_zero_on_the_diagonal_and_gamma_is_checked() {
        let a = data(40, 8);
        let x = Seq::new("x", &a, 10, 4).unwrap();
        assert_eq!(soft_dtw_divergence(&x, &x, 0.3).unwrap(), 0.0);
        for g in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(soft_dtw(&x, &x, g), Err(Error::Param { .. })));
        }
    }
}
