//! Exact dynamic time warping with squared Euclidean local cost.
//!
//! `dtw(x, y)` is the accumulated cost of the optimal warping path (no square
//! root), which equals `tslearn.metrics.dtw(x, y) ** 2`. The optional
//! Sakoe-Chiba band follows tslearn's convention: cell `(i, j)` is admissible
//! when `-r <= j - i <= r` widened by `|n - m|` along the longer sequence,
//! i.e. `lo <= j - i <= hi` with `lo = -r - max(0, n - m)` and
//! `hi = r + max(0, m - n)`.

use rayon::prelude::*;

use crate::cost::Costs;
use crate::scratch::Buf;
#[cfg(test)]
use crate::cost::sq_dist;
use crate::error::{Error, Result};
use crate::memory;
use crate::seq::{same_features, Seq};

/// Admissible diagonal offsets `lo <= j - i <= hi` of a Sakoe-Chiba band.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Band {
    pub lo: isize,
    pub hi: isize,
}

impl Band {
    /// The band of radius `radius` for an `n x m` problem (tslearn's
    /// convention), or the whole matrix for `None`.
    pub fn new(n: usize, m: usize, radius: Option<usize>) -> Band {
        let (n, m) = (n as isize, m as isize);
        match radius {
            None => Band { lo: -(n - 1), hi: m - 1 },
            Some(r) => {
                let r = r.min((n.max(m)) as usize) as isize;
                Band { lo: (-r - (n - m).max(0)).max(-(n - 1)), hi: (r + (m - n).max(0)).min(m - 1) }
            }
        }
    }
    /// Columns `[start, end)` of row `i` inside the band, clipped to `0..m`.
    #[inline]
    pub fn row(&self, i: usize, m: usize) -> (usize, usize) {
        let i = i as isize;
        let start = (i + self.lo).max(0) as usize;
        let end = ((i + self.hi + 1).max(0) as usize).min(m);
        (start, end.max(start))
    }
    #[inline]
    pub fn width(&self) -> usize {
        (self.hi - self.lo + 1) as usize
    }
    fn is_full(&self, n: usize, m: usize) -> bool {
        self.lo <= -(n as isize - 1) && self.hi >= m as isize - 1
    }
}

/// The accumulated-cost matrix of one problem, in one of two layouts: the full
/// matrix padded with a row and a column of `inf` (cell `(i, j)` at
/// `(i + 1) * (m + 1) + j + 1`), or a banded one that stores only the
/// admissible cells of each row, padded likewise (`width + 2` slots a row,
/// cell `(i, j)` at `(i + 1) * (width + 2) + (j - i - lo) + 1`).
struct Acc {
    n: usize,
    m: usize,
    band: Band,
    banded: bool,
    d: Buf,
}

impl Acc {
    /// Accumulated cost at `(i, j)`, `inf` outside the band.
    #[inline]
    fn get(&self, i: usize, j: usize) -> f64 {
        let k = j as isize - i as isize;
        if k < self.band.lo || k > self.band.hi {
            return f64::INFINITY;
        }
        if self.banded {
            self.d[(i + 1) * (self.band.width() + 2) + (k - self.band.lo) as usize + 1]
        } else {
            self.d[(i + 1) * (self.m + 1) + j + 1]
        }
    }
}

/// `min` that compiles to one instruction (inputs are never NaN here).
#[inline(always)]
fn min2(a: f64, b: f64) -> f64 {
    if a < b {
        a
    } else {
        b
    }
}

/// In-place DTW recursion over a padded `(n + 1) x (m + 1)` matrix whose
/// interior holds the local costs, row 0 and column 0 `inf` but `d[0] = 0`.
/// Four rows are swept together, skewed by one column each, so the four
/// dependency chains overlap in the pipeline.
fn recurse_full(d: &mut [f64], n: usize, m: usize) {
    let w = m + 1;
    let mut i0 = 0;
    while i0 + 4 <= n {
        // Rows i0 + 1 .. i0 + 4 of the padded matrix; lane k is row i0 + 1 + k.
        let base = (i0 + 1) * w;
        // last[k]: the most recent value of lane k; its column is t - k - 1.
        let mut last = [f64::INFINITY; 4];
        let mut prev_up = [f64::INFINITY; 4];
        for t in 0..m + 3 {
            for k in (0..4).rev() {
                if t < k || t - k >= m {
                    continue;
                }
                let j = t - k + 1; // padded column
                let row = base + k * w;
                let (up, diag) = if k == 0 {
                    (d[row - w + j], d[row - w + j - 1])
                } else {
                    (last[k - 1], prev_up[k])
                };
                let left = if j == 1 { f64::INFINITY } else { last[k] };
                let v = d[row + j] + min2(min2(up, diag), left);
                d[row + j] = v;
                prev_up[k] = up;
                last[k] = v;
            }
        }
        i0 += 4;
    }
    for i in i0..n {
        let row = (i + 1) * w;
        let mut left = f64::INFINITY;
        for j in 1..w {
            let v = d[row + j] + min2(min2(d[row - w + j - 1], d[row - w + j]), left);
            d[row + j] = v;
            left = v;
        }
    }
}

/// Bytes of the accumulated-cost matrix that [`accumulate`] stores for an
/// `n x m` problem under `band` (the full padded matrix, or the band).
fn matrix_bytes(n: usize, m: usize, band: &Band) -> u128 {
    let w = if band.is_full(n, m) { m + 1 } else { band.width() + 2 };
    (n as u128 + 1) * w as u128 * 8
}

/// Fill the accumulated cost, choosing the layout: the padded full matrix
/// when the band covers much of it, the banded layout otherwise. Needs
/// [`matrix_bytes`] of memory, checked against the budget first (only the
/// warping path needs the whole matrix; values use [`value`]).
fn accumulate(x: &Seq, y: &Seq, radius: Option<usize>, what: &str) -> Result<Acc> {
    let (n, m) = (x.frames(), y.frames());
    let band = Band::new(n, m, radius);
    let layout = if band.is_full(n, m) { "full" } else { "banded" };
    memory::check(
        memory::bytes_of(matrix_bytes(n, m, &band), 1, what)?,
        &format!("{what}: the {n} x {m} accumulated-cost matrix of the warping path ({layout} layout)"),
    )?;
    let inf = f64::INFINITY;
    let costs = Costs::new(x, y);
    if band.is_full(n, m) {
        let w = m + 1;
        let mut d = Buf::filled((n + 1) * w, inf);
        d[0] = 0.0;
        costs.fill(0..n, 0..m, &mut d[w + 1..], w);
        recurse_full(&mut d, n, m);
        return Ok(Acc { n, m, band, banded: false, d });
    }
    // Banded layout: costs of a block of up to 4 rows over the union of their
    // band columns, then the recursion row by row. In row i, cell (i, j) sits
    // at slot k + 1, k = j - i - lo; its neighbours (i-1, j-1), (i-1, j) and
    // (i, j-1) are slots k + 1 and k + 2 of row i - 1 and slot k of row i.
    // Cells outside the matrix are never written and stay inf; the virtual
    // cell (-1, -1) is 0.
    let bw = band.width();
    let w = bw + 2;
    let mut d = Buf::filled((n + 1) * w, inf);
    d[(-band.lo) as usize + 1] = 0.0;
    banded_rows(&costs, &band, n, m, |i| i + 1, |i| i, false, &mut d);
    Ok(Acc { n, m, band, banded: true, d })
}

/// The banded recursion over rows `0..n`, with row `i` of the accumulated
/// cost at slot row `cur(i)` of `d` and row `i - 1` at `prev(i)` (rows of
/// `band.width() + 2` slots; see [`accumulate`]). A rolling caller maps rows
/// onto two slot rows and sets `reset`, so that each slot row is set to `inf`
/// before its new row is written (unwritten slots must read as `inf`).
#[allow(clippy::too_many_arguments)]
fn banded_rows(
    costs: &Costs,
    band: &Band,
    n: usize,
    m: usize,
    cur: impl Fn(usize) -> usize,
    prev: impl Fn(usize) -> usize,
    reset: bool,
    d: &mut [f64],
) {
    let bw = band.width();
    let w = bw + 2;
    let stride = bw + 3;
    let mut tmp = Buf::zeroed(4 * stride);
    let mut i0 = 0;
    while i0 < n {
        let i1 = (i0 + 4).min(n);
        let (cs, _) = band.row(i0, m);
        let (_, ce) = band.row(i1 - 1, m);
        costs.fill(i0..i1, cs..ce, &mut tmp, stride);
        for i in i0..i1 {
            let (s, e) = band.row(i, m);
            let src = &tmp[(i - i0) * stride + (s - cs)..][..e - s];
            let (ci, pi) = (cur(i), prev(i));
            // Two distinct slot rows of d: split so one is mutable.
            let (prev_row, cur_row): (&[f64], &mut [f64]) = if pi < ci {
                let (a, b) = d.split_at_mut(ci * w);
                (&a[pi * w..pi * w + w], &mut b[..w])
            } else {
                let (a, b) = d.split_at_mut(pi * w);
                (&b[..w], &mut a[ci * w..ci * w + w])
            };
            if reset {
                cur_row.fill(f64::INFINITY);
            }
            let k0 = (s as isize - i as isize - band.lo) as usize;
            let mut left = cur_row[k0];
            for (t, c) in src.iter().enumerate() {
                let k = k0 + t;
                left = c + min2(min2(prev_row[k + 1], prev_row[k + 2]), left);
                cur_row[k + 1] = left;
            }
        }
        i0 = i1;
    }
}

/// The DTW value alone, in `O(m)` memory (full band: five rows of the padded
/// matrix, four of costs and the last finished row; banded: two rows of the
/// band). The recursion and the costs are those of [`accumulate`], so the
/// value is bit-identical to the one [`dtw_path`] returns.
fn value(x: &Seq, y: &Seq, radius: Option<usize>, arg: &str) -> Result<f64> {
    let (n, m) = (x.frames(), y.frames());
    let band = Band::new(n, m, radius);
    let inf = f64::INFINITY;
    let costs = Costs::new(x, y);
    let v = if band.is_full(n, m) {
        let w = m + 1;
        // Row 0: the last finished row (initially the padding row, d[0] = 0).
        let mut d = Buf::filled(5 * w, inf);
        d[0] = 0.0;
        let mut i0 = 0;
        while i0 < n {
            let k = (n - i0).min(4);
            costs.fill(i0..i0 + k, 0..m, &mut d[w + 1..], w);
            for r in 1..=k {
                d[r * w] = inf;
            }
            recurse_full(&mut d[..(k + 1) * w], k, m);
            d.copy_within(k * w..(k + 1) * w, 0);
            i0 += k;
        }
        d[m]
    } else {
        let w = band.width() + 2;
        let mut d = Buf::filled(2 * w, inf);
        // Slot row 0 stands for matrix row -1, whose only finite cell is (-1, -1).
        d[(-band.lo) as usize + 1] = 0.0;
        // Row i lives in slot row (i + 1) % 2; before row i is written its slot
        // row (which held row i - 2) is reset to inf.
        banded_rows(&costs, &band, n, m, |i| (i + 1) % 2, |i| i % 2, true, &mut d);
        let k = (m as isize - 1) - (n as isize - 1) - band.lo;
        d[(n % 2) * w + k as usize + 1]
    };
    if !v.is_finite() {
        return Err(Error::Overflow { arg: arg.into() });
    }
    Ok(v)
}
fn check(x: &Seq, y: &Seq, xa: &str, ya: &str) -> Result<()> {
    same_features(x, y, xa, ya)
}

/// The cost at the end cell. Every Sakoe-Chiba band in tslearn's convention
/// admits a path, so a non-finite value can only come from overflow.
fn final_cost(acc: &Acc, arg: &str) -> Result<f64> {
    let v = acc.get(acc.n - 1, acc.m - 1);
    if !v.is_finite() {
        return Err(Error::Overflow { arg: arg.into() });
    }
    Ok(v)
}

/// Exact DTW cost between `x` (n, d) and `y` (m, d), optionally restricted to a
/// Sakoe-Chiba band of radius `band` (frames).
/// Memory: `O(m)` (two to five rows), whatever the band; time `O(n m)`, or
/// `O(n w)` within a band of width `w`.
pub fn dtw(x: &Seq, y: &Seq, band: Option<usize>) -> Result<f64> {
    check(x, y, "x", "y")?;
    value(x, y, band, "x, y")
}

/// Exact DTW cost and the optimal warping path, a list of `[i, j]` index pairs
/// from `[0, 0]` to `[n-1, m-1]`. Ties are broken as tslearn does: diagonal,
/// then `(i-1, j)`, then `(i, j-1)`.
///
/// Memory: the whole accumulated-cost matrix (`8 (n + 1) (m + 1)` bytes, or
/// `8 (n + 1) (w + 2)` within a band of width `w`), checked against the
/// [`memory`] budget before it is allocated ([`Error::Memory`] if over).
pub fn dtw_path(x: &Seq, y: &Seq, band: Option<usize>) -> Result<(f64, Vec<[usize; 2]>)> {
    check(x, y, "x", "y")?;
    let acc = accumulate(x, y, band, "dtw_path(x, y)")?;
    let cost = final_cost(&acc, "x, y")?;
    let (mut i, mut j) = (acc.n - 1, acc.m - 1);
    let mut path = Vec::with_capacity(acc.n + acc.m);
    path.push([i, j]);
    while i > 0 || j > 0 {
        if i == 0 {
            j -= 1;
        } else if j == 0 {
            i -= 1;
        } else {
            let (a, b, c) = (acc.get(i - 1, j - 1), acc.get(i - 1, j), acc.get(i, j - 1));
            if a <= b && a <= c {
                i -= 1;
                j -= 1;
            } else if b <= c {
                i -= 1;
            } else {
                j -= 1;
            }
        }
        path.push([i, j]);
    }
    path.reverse();
    Ok((cost, path))
}

/// DTW costs of the pairs `(xs[k], ys[k])`, in parallel.
pub fn dtw_pairs(xs: &[Seq], ys: &[Seq], band: Option<usize>) -> Result<Vec<f64>> {
    if xs.len() != ys.len() {
        return Err(Error::shape("ys", format!("has {} sequences but xs has {}", ys.len(), xs.len())));
    }
    for (k, (x, y)) in xs.iter().zip(ys).enumerate() {
        check(x, y, &format!("xs[{k}]"), &format!("ys[{k}]"))?;
    }
    xs.par_iter()
        .zip(ys.par_iter())
        .enumerate()
        .map(|(k, (x, y))| value(x, y, band, &format!("xs[{k}], ys[{k}]")))
        .collect()
}

/// All-pairs DTW costs, row-major `(xs.len(), ys.len())`. With `ys = None` the
/// symmetric matrix of `xs` against itself is filled once (upper triangle
/// computed, diagonal 0). Runs in parallel.
pub fn dtw_cdist(xs: &[Seq], ys: Option<&[Seq]>, band: Option<usize>) -> Result<Vec<f64>> {
    let d0 = xs.first().map(|s| s.features());
    let check_all = |ss: &[Seq], name: &str| -> Result<()> {
        for (k, s) in ss.iter().enumerate() {
            if Some(s.features()) != d0 {
                return Err(Error::shape(
                    format!("{name}[{k}]"),
                    format!("has {} features per frame but xs[0] has {}", s.features(), d0.unwrap_or(0)),
                ));
            }
        }
        Ok(())
    };
    check_all(xs, "xs")?;
    let nx = xs.len();
    let ny = ys.map_or(nx, |ys| ys.len());
    memory::check_elems::<f64>(nx as u128 * ny as u128 * if ys.is_none() { 3 } else { 1 }, &format!("dtw_cdist: the {nx} x {ny} result"))?;
    match ys {
        Some(ys) => {
            check_all(ys, "ys")?;
            let ny = ys.len();
            let vals: Result<Vec<f64>> = (0..nx * ny)
                .into_par_iter()
                .map(|p| {
                    let (i, j) = (p / ny, p % ny);
                    value(&xs[i], &ys[j], band, &format!("xs[{i}], ys[{j}]"))
                })
                .collect();
            vals
        }
        None => {
            let pairs: Vec<(usize, usize)> = (0..nx).flat_map(|i| (i + 1..nx).map(move |j| (i, j))).collect();
            let vals: Vec<f64> = pairs
                .par_iter()
                .map(|&(i, j)| value(&xs[i], &xs[j], band, &format!("xs[{i}], xs[{j}]")))
                .collect::<Result<_>>()?;
            let mut out = vec![0.0; nx * nx];
            for (&(i, j), v) in pairs.iter().zip(vals) {
                out[i * nx + j] = v;
                out[j * nx + i] = v;
            }
            Ok(out)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Textbook O(nm) DTW over the full matrix with an explicit mask.
    fn naive(x: &Seq, y: &Seq, radius: Option<usize>) -> f64 {
        let (n, m) = (x.frames(), y.frames());
        let band = Band::new(n, m, radius);
        let mut d = vec![vec![f64::INFINITY; m + 1]; n + 1];
        d[0][0] = 0.0;
        for i in 1..=n {
            for j in 1..=m {
                let k = j as isize - i as isize;
                if k < band.lo || k > band.hi {
                    continue;
                }
                let c = sq_dist(x.frame(i - 1), y.frame(j - 1));
                d[i][j] = c + d[i - 1][j - 1].min(d[i - 1][j]).min(d[i][j - 1]);
            }
        }
        d[n][m]
    }

    fn data(len: usize, seed: u64) -> Vec<f64> {
        let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (0..len)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
            })
            .collect()
    }

    #[test]
    fn matches_naive_full_and_banded() {
        for (n, m, d) in [(1, 1, 1), (1, 7, 3), (9, 4, 2), (30, 41, 5), (41, 30, 5), (60, 60, 3)] {
            let (a, b) = (data(n * d, n as u64), data(m * d, 7 + m as u64));
            let x = Seq::new("x", &a, n, d).unwrap();
            let y = Seq::new("y", &b, m, d).unwrap();
            for r in [None, Some(0), Some(1), Some(3), Some(10), Some(100)] {
                let want = naive(&x, &y, r);
                let got = dtw(&x, &y, r).unwrap();
                assert!((got - want).abs() <= 1e-10 * want.max(1.0), "{n}x{m} r={r:?}: {got} vs {want}");
                let (c, p) = dtw_path(&x, &y, r).unwrap();
                assert_eq!(c, got);
                assert_eq!(p[0], [0, 0]);
                assert_eq!(*p.last().unwrap(), [n - 1, m - 1]);
                let along: f64 = p.iter().map(|&[i, j]| sq_dist(x.frame(i), y.frame(j))).sum();
                assert!((along - got).abs() <= 1e-9 * got.max(1.0));
                for w in p.windows(2) {
                    let (di, dj) = (w[1][0] - w[0][0], w[1][1] - w[0][1]);
                    assert!(di <= 1 && dj <= 1 && di + dj >= 1);
                }
            }
        }
    }

    #[test]
    fn self_distance_is_zero_and_cdist_symmetric() {
        let seqs: Vec<Vec<f64>> = (0..5).map(|k| data((10 + 3 * k) * 4, k as u64)).collect();
        let views: Vec<Seq> = seqs.iter().map(|s| Seq::new("x", s, s.len() / 4, 4).unwrap()).collect();
        assert_eq!(dtw(&views[2], &views[2], None).unwrap(), 0.0);
        let full = dtw_cdist(&views, None, None).unwrap();
        let cross = dtw_cdist(&views, Some(&views), None).unwrap();
        for i in 0..5 {
            for j in 0..5 {
                assert!((full[i * 5 + j] - cross[i * 5 + j]).abs() <= 1e-10 * cross[i * 5 + j].max(1.0));
            }
        }
        let pairs = dtw_pairs(&views, &views[..].iter().rev().copied().collect::<Vec<_>>(), Some(2)).unwrap();
        assert_eq!(pairs.len(), 5);
    }

    #[test]
    fn mismatched_features_is_an_error() {
        let (a, b) = (data(12, 1), data(12, 2));
        let x = Seq::new("x", &a, 4, 3).unwrap();
        let y = Seq::new("y", &b, 3, 4).unwrap();
        assert!(matches!(dtw(&x, &y, None), Err(Error::Shape { .. })));
    }
}
