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

#[cfg(test)]
mod tests {
    use super::*;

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
