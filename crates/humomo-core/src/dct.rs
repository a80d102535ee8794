//! The orthonormal DCT-II basis used by the GCN motion models.

use crate::error::{Error, Result};

/// The `n x n` orthonormal DCT-II matrix, row-major:
/// `D[k][t] = s_k cos(pi (t + 1/2) k / n)` with `s_0 = sqrt(1/n)` and
/// `s_k = sqrt(2/n)`. `D x` gives the coefficients of a length-`n` signal
/// `x`; `D^T` is its inverse.
pub fn dct_matrix(n: usize) -> Result<Vec<f64>> {
    if n == 0 {
        return Err(Error::param("n", "must be at least 1"));
    }
    let nf = n as f64;
    let mut out = crate::memory::try_vec((n as u128 * n as u128).min(usize::MAX as u128) as usize, &format!("dct_matrix({n}): the {n} x {n} matrix"))?;
    for k in 0..n {
        let s = if k == 0 { (1.0 / nf).sqrt() } else { (2.0 / nf).sqrt() };
        for t in 0..n {
            out.push(s * (std::f64::consts::PI * (t as f64 + 0.5) * k as f64 / nf).cos());
        }
    }
    Ok(out)
}

/// The first `min(k, n)` rows of [`dct_matrix`]`(n)`, row-major (`min(k, n) x n`), without
/// building the whole matrix: the time-DCT basis of a length-`n` repetition that keeps `k`
/// coefficients (exercise feedback, thesis chapter 6). The cosine's argument `k (2t + 1)` is
/// reduced modulo its period `4n` in integers first, so long signals keep full precision.
pub fn dct_rows(n: usize, k: usize) -> Result<Vec<f64>> {
    if n == 0 {
        return Err(Error::param("n", "must be at least 1"));
    }
    if k == 0 {
        return Err(Error::param("k", "must be at least 1"));
    }
    let kept = k.min(n);
    let len = kept.checked_mul(n).ok_or_else(|| Error::param("n", "n x k overflows"))?;
    let mut out = crate::memory::try_vec(len, &format!("dct_rows({n}, {k}): the {kept} x {n} basis"))?;
    let nf = n as f64;
    let period = 4 * n as u128;
    for r in 0..kept {
        let s = if r == 0 { (1.0 / nf).sqrt() } else { (2.0 / nf).sqrt() };
        for t in 0..n {
            let m = (r as u128 * (2 * t as u128 + 1)) % period;
            out.push(s * (std::f64::consts::PI * m as f64 / (2.0 * nf)).cos());
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_match_the_matrix() {
        for (n, k) in [(1, 1), (7, 3), (7, 25), (72, 25), (301, 25)] {
            let d = dct_matrix(n).unwrap();
            let r = dct_rows(n, k).unwrap();
            assert_eq!(r.len(), k.min(n) * n);
            for (a, b) in r.iter().zip(&d) {
                assert!((a - b).abs() < 1e-12, "n={n} k={k}");
            }
        }
        assert!(dct_rows(0, 3).is_err());
        assert!(dct_rows(3, 0).is_err());
    }

    #[test]
    fn is_orthonormal() {
        for n in [1, 2, 7, 35] {
            let d = dct_matrix(n).unwrap();
            for a in 0..n {
                for b in 0..n {
                    let dot: f64 = (0..n).map(|t| d[a * n + t] * d[b * n + t]).sum();
                    let want = if a == b { 1.0 } else { 0.0 };
                    assert!((dot - want).abs() < 1e-12, "n={n} ({a},{b}) {dot}");
                }
            }
        }
        assert!(dct_matrix(0).is_err());
    }
}
