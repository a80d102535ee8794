//! Levenberg-Marquardt on the block-tridiagonal normal equations of an [`Energy`].
//!
//! Each iteration solves `(H + lambda diag(H)) dx = -g` by the block factorisation of
//! [`crate::blocktri`] (dense faer blocks of 45 x 45), with `H` the exact Hessian where
//! the damped matrix is positive definite (Newton: quadratic convergence near the
//! optimum, where Gauss-Newton converges only linearly on noisy data), else the
//! Gauss-Newton `2 J^T J` (also tried when the Newton step does not lower the energy).
//! A step is kept when it lowers the energy; `lambda` starts at
//! 0.1 (the depth of a monocular pose is a weak direction where full steps overshoot),
//! shrinks x1/10 after a kept step and grows x4 after a rejected one.
//!
//! [`Method::OriginalScalar`] emulates the original's solver instead (`docs/ACTIVEMOCAP.md`,
//! H8): scipy's trust-region least squares on the one-element residual `r = E(x)`.

use crate::blocktri::BlockTridiag;
use crate::energy::Energy;
use crate::{Error, Result};

/// How [`solve`] minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// Damped Newton / Gauss-Newton on the block-tridiagonal system (module docs).
    #[default]
    LevenbergMarquardt,
    /// The original's `scipy.optimize.least_squares(method="trf", ftol=1e-4, xtol=1e-8)`
    /// with the **scalar energy** returned as the only residual (ORIGINALS.md §1): a
    /// rank-1 model, so every step runs along the gradient, and `ftol` stops it once a step
    /// lowers `E^2 / 2` by less than 0.01 %. Kept to test whether the thesis' weights only
    /// work with a solver that stops short of the minimum (H8); not for use.
    OriginalScalar,
}

impl std::str::FromStr for Method {
    type Err = Error;
    fn from_str(s: &str) -> Result<Method> {
        match s {
            "lm" => Ok(Method::LevenbergMarquardt),
            "original" => Ok(Method::OriginalScalar),
            _ => Err(Error::param("solver", format!("expected 'lm' or 'original', got {s:?}"))),
        }
    }
}

/// Stopping rules.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    pub max_iterations: usize,
    /// Stop when the relative decrease of the energy falls below this.
    pub rel_tol: f64,
    /// Stop when the largest step component (m) falls below this.
    pub step_tol: f64,
    /// Initial damping.
    pub lambda: f64,
    /// The minimiser.
    pub method: Method,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions { max_iterations: 50, rel_tol: 1e-10, step_tol: 1e-9, lambda: 1e-1, method: Method::LevenbergMarquardt }
    }
}

/// The result of a solve.
#[derive(Debug, Clone)]
pub struct Solution {
    pub x: Vec<f64>,
    pub energy: f64,
    pub initial_energy: f64,
    pub iterations: usize,
    pub converged: bool,
}

fn damped_step(h: &BlockTridiag, neg_g: &[f64], lambda: f64) -> Option<Vec<f64>> {
    let mut d = h.clone();
    for i in 0..neg_g.len() {
        d.add_diag(i, lambda * h.diag_entry(i).max(1e-9) + 1e-12);
    }
    let s = d.factor().ok()?.solve(neg_g);
    s.iter().all(|v| v.is_finite()).then_some(s)
}

/// Minimise `energy` from `x0`. Each iteration tries the damped Newton step (exact
/// Hessian) and, if it cannot be factored or does not lower the energy, the damped
/// Gauss-Newton step; only when both fail does the damping grow.
pub fn solve(energy: &Energy, x0: &[f64], opt: &SolverOptions) -> Result<Solution> {
    if opt.max_iterations == 0 || !(opt.lambda > 0.0) {
        return Err(Error::param("options", "need max_iterations >= 1 and lambda > 0"));
    }
    if opt.method == Method::OriginalScalar {
        return solve_original_scalar(energy, x0);
    }
    let mut x = x0.to_vec();
    let (mut ev, mut exact) = energy.evaluate_both(&x, true)?;
    let initial = ev.energy;
    let mut lambda = opt.lambda;
    let mut converged = false;
    let mut it = 0;
    while it < opt.max_iterations {
        it += 1;
        let neg_g: Vec<f64> = ev.grad.iter().map(|g| -g).collect();
        let mut accepted = None;
        let mut largest = 0.0f64;
        for h in [exact.as_ref(), Some(&ev.hessian)].into_iter().flatten() {
            let Some(step) = damped_step(h, &neg_g, lambda) else { continue };
            let cand: Vec<f64> = x.iter().zip(&step).map(|(a, b)| a + b).collect();
            let e_new = match energy.value(&cand) {
                Ok(e) => e,
                Err(Error::BehindCamera { .. }) | Err(Error::Solver { .. }) => f64::INFINITY,
                Err(e) => return Err(e),
            };
            let max_step = step.iter().fold(0.0f64, |m, s| m.max(s.abs()));
            largest = largest.max(max_step);
            if e_new < ev.energy {
                accepted = Some((cand, e_new, max_step));
                break;
            }
        }
        match accepted {
            Some((cand, e_new, max_step)) => {
                let rel = (ev.energy - e_new) / ev.energy.max(1e-300);
                x = cand;
                (ev, exact) = energy.evaluate_both(&x, true)?;
                lambda = (lambda / 10.0).max(1e-12);
                if rel < opt.rel_tol || max_step < opt.step_tol {
                    converged = true;
                    break;
                }
            }
            None => {
                lambda *= 4.0;
                if largest < opt.step_tol || lambda > 1e12 {
                    converged = true;
                    break;
                }
            }
        }
    }
    Ok(Solution { energy: ev.energy, x, initial_energy: initial, iterations: it, converged })
}

/// The original's tolerances (`pose3d_optimizer.py`): `ftol`, `xtol`.
const ORIGINAL_FTOL: f64 = 1e-4;
const ORIGINAL_XTOL: f64 = 1e-8;
/// An evaluation cap (scipy's default for trf is `100 n`, 40,500 for a flight window; the
/// tolerances stop it long before on these energies).
const ORIGINAL_MAX_EVALUATIONS: usize = 2000;

/// [`Method::OriginalScalar`]: scipy's `trf` on the residual `r(x) = E(x)` with Jacobian
/// `g^T = grad E`, no bounds, `x_scale = 1`. The trust-region subproblem of a rank-1 model
/// has the closed form `p = -sign(r) min(|r| / |g|, Delta) g / |g|`; `F = r^2 / 2`, predicted
/// reduction `F - (r + g^T p)^2 / 2`; a step is kept when `F` decreases; `Delta` starts at
/// `|x0|`, becomes `|p| / 4` when the reduction ratio is below 0.25 and doubles when it is
/// above 0.75 with the step on the boundary (`update_tr_radius`); stop when a kept step has
/// `dF < ftol F` with ratio > 0.25, or `|p| < xtol (xtol + |x|)`.
fn solve_original_scalar(energy: &Energy, x0: &[f64]) -> Result<Solution> {
    let mut x = x0.to_vec();
    let mut ev = energy.evaluate(&x, crate::energy::HessianKind::GaussNewton)?;
    let initial = ev.energy;
    let norm = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>().sqrt();
    let mut delta = match norm(&x) {
        n if n > 0.0 => n,
        _ => 1.0,
    };
    let (mut evals, mut it, mut converged) = (1usize, 0usize, false);
    while evals < ORIGINAL_MAX_EVALUATIONS {
        it += 1;
        let (r, gn) = (ev.energy, norm(&ev.grad));
        if !(gn > 0.0) {
            converged = true;
            break;
        }
        let f = 0.5 * r * r;
        loop {
            let len = (r.abs() / gn).min(delta);
            let p: Vec<f64> = ev.grad.iter().map(|g| -r.signum() * len * g / gn).collect();
            let lin = r - r.signum() * len * gn; // r + g^T p
            let predicted = f - 0.5 * lin * lin;
            let cand: Vec<f64> = x.iter().zip(&p).map(|(a, b)| a + b).collect();
            evals += 1;
            let r_new = match energy.value(&cand) {
                Ok(e) => e,
                Err(Error::BehindCamera { .. }) | Err(Error::Solver { .. }) => f64::INFINITY,
                Err(e) => return Err(e),
            };
            let actual = f - 0.5 * r_new * r_new;
            let ratio = if predicted > 0.0 { actual / predicted } else { 0.0 };
            if ratio < 0.25 {
                delta = 0.25 * len;
            } else if ratio > 0.75 && len >= delta * (1.0 - 1e-12) {
                delta *= 2.0;
            }
            let small_step = len < ORIGINAL_XTOL * (ORIGINAL_XTOL + norm(&x));
            if actual > 0.0 {
                x = cand;
                ev = energy.evaluate(&x, crate::energy::HessianKind::GaussNewton)?;
                if (actual < ORIGINAL_FTOL * f && ratio > 0.25) || small_step {
                    converged = true;
                }
                break;
            }
            if small_step || evals >= ORIGINAL_MAX_EVALUATIONS {
                converged = small_step;
                break;
            }
        }
        if converged || evals >= ORIGINAL_MAX_EVALUATIONS {
            break;
        }
    }
    Ok(Solution { energy: ev.energy, x, initial_energy: initial, iterations: it, converged })
}
