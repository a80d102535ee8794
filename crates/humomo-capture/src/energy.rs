//! The space-time pose energy of ActiveMoCap as a residual vector with analytic
//! derivatives.
//!
//! Unknowns: `F` poses of 15 joints (world positions, m), flat and frame-major
//! (`x[f * 45 + 3 j + k]`), ordered **oldest first** (the original orders future first).
//! The energy is `E(x) = sum_i r_i(x)^2` with the terms (each a mean, as in the original):
//!
//! * `proj`: `w_p / N_p * sum |pi(X_fj) - u_fj|^2 * s^2`, pixels, `s = 1024 / image width`;
//! * `lift`: `w_l / N_l * sum |(X_fj - X_f,root) - L_fj|^2`, `L` the lifted root-relative pose
//!   rescaled to the calibrated bone lengths ([`scale_lift`]);
//! * `smooth`: `w_s / N_s * sum |X_{f+1,j} - X_fj - M_fj|^2`; `M = 0` is the original's
//!   "position" mode, a given motion `M` ([`Energy::with_motion`]) penalises the change of
//!   the window's motion from it instead. `M` is a constant, so the Jacobian and both
//!   Hessians do not depend on it: the uncertainty of a window is the same in both modes;
//!   only the minimiser moves (see `docs/ACTIVEMOCAP.md`, hypothesis H1). The
//!   root-relative mode ([`Energy::with_relative_smoothness`]) measures every non-root
//!   joint's displacement relative to the root's, `|(X_{f+1,j} - X_{f+1,r}) - (X_fj -
//!   X_fr)|^2` (`N_s = (F - 1) 14`), and leaves the root's own path free: a window slid
//!   along the camera rays with its bones kept has the same smoothness (H7);
//! * `bone`: `w_b / N_b * sum (|X_fa - X_fb| - l_ab)^2` against calibrated lengths;
//! * `prior` (optional, per frame): `w / 15 * sum |X_fj - P_fj|^2`, used by forecasting.
//!
//! [`Energy::evaluate`] returns `E`, its gradient and its Hessian as a
//! [`BlockTridiag`]: the Gauss-Newton `2 J^T J` or the exact `2 (J^T J + sum r_i grad^2 r_i)`.

use crate::blocktri::BlockTridiag;
use crate::camera::Camera;
use crate::skeleton::{Pose, BONES, JOINTS, POSE_DIM, ROOT};
use crate::{Error, Result};

/// Term weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    pub proj: f64,
    pub smooth: f64,
    pub lift: f64,
    pub bone: f64,
}

impl Weights {
    /// The thesis' reconstruction weights: `w_p = 1e-4, w_s = 1, w_l = 0.1, w_b = 1`.
    pub const RECONSTRUCTION: Weights = Weights { proj: 1e-4, smooth: 1.0, lift: 0.1, bone: 1.0 };
    /// The thesis' decision weights (uncertainty): `w_p = 1e-3`, the rest as for reconstruction.
    pub const DECISION: Weights = Weights { proj: 1e-3, smooth: 1.0, lift: 0.1, bone: 1.0 };

    pub fn validate(&self) -> Result<()> {
        for (n, v) in [("proj", self.proj), ("smooth", self.smooth), ("lift", self.lift), ("bone", self.bone)] {
            if !v.is_finite() || v < 0.0 {
                return Err(Error::param("weights", format!("{n} must be finite and >= 0, got {v}")));
            }
        }
        Ok(())
    }
}

impl Default for Weights {
    fn default() -> Self {
        Weights::RECONSTRUCTION
    }
}

/// One camera's 2D detections of the 15 joints (pixels).
#[derive(Debug, Clone)]
pub struct View {
    pub camera: Camera,
    pub keypoints: [[f64; 2]; JOINTS],
}

/// What is known about one frame of the window.
#[derive(Debug, Clone, Default)]
pub struct FrameObs {
    /// 2D detections (real, or virtual for a candidate viewpoint).
    pub views: Vec<View>,
    /// Root-relative lifted pose (m), already rescaled with [`scale_lift`].
    pub lift: Option<Pose>,
    /// Optional target pose and its weight (forecasting).
    pub prior: Option<(Pose, f64)>,
}

/// Which Hessian [`Energy::evaluate`] returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HessianKind {
    /// `2 J^T J`: always positive semi-definite.
    GaussNewton,
    /// The full second derivative, including the curvature of projection and bone lengths.
    Exact,
}

/// Energy value, gradient and Hessian at a point.
pub struct Evaluation {
    pub energy: f64,
    pub grad: Vec<f64>,
    pub hessian: BlockTridiag,
}

/// Rescale a root-relative lifted pose so that its total bone length equals that of `bones`.
pub fn scale_lift(lift: &Pose, bones: &[f64; 14]) -> Pose {
    scale_lift_debiased(lift, bones, 0.0)
}

/// [`scale_lift`] for a lifted pose whose coordinates carry independent noise of standard
/// deviation `noise_std` (m). Such noise lengthens every bone on average
/// (`E |b + n|^2 = |b|^2 + 6 sigma^2` for the difference of two noisy joints, `3 sigma^2` for a
/// bone ending at the root, which a root-relative lift has exactly at 0), so rescaling to
/// the calibrated total shrinks the pose (by about 10 % at 0.055 m, the simulation's
/// LiftNet noise), and the lift term then pulls the estimate toward the camera, where a
/// smaller skeleton makes the same image (`docs/ACTIVEMOCAP.md`, H3). Here the scale matches
/// sums of *squared* lengths, whose noise is additive and known:
/// `s^2 = sum l^2 / max(sum |b|^2 - sum_bones c_b sigma^2, sum |b|^2 / 4)`, `c_b` 6 or 3.
/// `noise_std = 0` is [`scale_lift`] (the total-length rescale of the original).
pub fn scale_lift_debiased(lift: &Pose, bones: &[f64; 14], noise_std: f64) -> Pose {
    let lengths = crate::skeleton::bone_lengths(lift);
    let s = if noise_std > 0.0 {
        let sq: f64 = lengths.iter().map(|l| l * l).sum();
        let target: f64 = bones.iter().map(|l| l * l).sum();
        let c: f64 = BONES.iter().map(|&(a, b)| if a == ROOT || b == ROOT { 3.0 } else { 6.0 }).sum();
        let clean = (sq - c * noise_std * noise_std).max(0.25 * sq);
        if clean > 1e-18 { (target / clean).sqrt() } else { 1.0 }
    } else {
        let total: f64 = lengths.iter().sum();
        let target: f64 = bones.iter().sum();
        if total > 1e-9 { target / total } else { 1.0 }
    };
    let root = lift[ROOT];
    let mut out = *lift;
    for p in out.iter_mut() {
        for k in 0..3 {
            p[k] = (p[k] - root[k]) * s;
        }
    }
    out
}

/// The energy of one window.
#[derive(Debug, Clone)]
pub struct Energy {
    pub frames: Vec<FrameObs>,
    /// Calibrated bone lengths (m), [`BONES`] order.
    pub bones: [f64; 14],
    pub weights: Weights,
    /// Expected displacement `X_{f+1} - X_f` of each joint, one pose per consecutive pair
    /// of frames (`frames - 1`); `None`: zero (the original's position smoothness).
    pub motion: Option<Vec<Pose>>,
    /// Smoothness of the root-relative pose only (the root's path is not smoothed);
    /// [`Energy::with_relative_smoothness`].
    pub relative: bool,
}

/// One residual block: up to 6 unknowns, up to 3 residuals.
struct Block {
    vars: [usize; 6],
    nv: usize,
    r: [f64; 3],
    nr: usize,
    /// `j[k][a]`: d r_k / d x_{vars[a]}.
    j: [[f64; 6]; 3],
}

impl Energy {
    /// A window energy; checks shapes and finiteness of every observation.
    pub fn new(frames: Vec<FrameObs>, bones: [f64; 14], weights: Weights) -> Result<Energy> {
        if frames.is_empty() {
            return Err(Error::shape("frames", "a window needs at least one frame"));
        }
        weights.validate()?;
        if bones.iter().any(|b| !b.is_finite() || *b < 0.0) {
            return Err(Error::param("bones", format!("bone lengths must be finite and >= 0, got {bones:?}")));
        }
        for (f, fr) in frames.iter().enumerate() {
            for (v, view) in fr.views.iter().enumerate() {
                if view.keypoints.iter().flatten().any(|x| !x.is_finite()) {
                    return Err(Error::non_finite("measurements", format!("2D detections of frame {f}, view {v}")));
                }
            }
            if let Some(l) = &fr.lift {
                if l.iter().flatten().any(|x| !x.is_finite()) {
                    return Err(Error::non_finite("measurements", format!("lifted pose of frame {f}")));
                }
            }
            if let Some((p, w)) = &fr.prior {
                if p.iter().flatten().any(|x| !x.is_finite()) || !w.is_finite() || *w < 0.0 {
                    return Err(Error::non_finite("measurements", format!("prior of frame {f}")));
                }
            }
        }
        Ok(Energy { frames, bones, weights, motion: None, relative: false })
    }

    /// The same energy with the smoothness term measured against `motion` (m per frame,
    /// one pose of joint displacements per consecutive pair of frames).
    pub fn with_motion(mut self, motion: Vec<Pose>) -> Result<Energy> {
        if self.relative {
            return Err(Error::param("motion", "the root-relative smoothness does not take a motion"));
        }
        if motion.len() + 1 != self.frames.len() {
            return Err(Error::shape(
                "motion",
                format!("{} displacements for {} frames (need one per consecutive pair)", motion.len(), self.frames.len()),
            ));
        }
        if let Some(f) = motion.iter().position(|m| m.iter().flatten().any(|v| !v.is_finite())) {
            return Err(Error::non_finite("motion", format!("displacement {f}")));
        }
        self.motion = Some(motion);
        Ok(self)
    }

    /// The same energy with the root-relative smoothness (module docs; `docs/ACTIVEMOCAP.md`,
    /// H7): `w_s / N_s * sum_{j != root} |(X_{f+1,j} - X_{f+1,root}) - (X_fj - X_f,root)|^2`.
    /// Not combined with a motion ([`Energy::with_motion`]): an error if one is set.
    pub fn with_relative_smoothness(mut self) -> Result<Energy> {
        if self.motion.is_some() {
            return Err(Error::param("smoothness", "the root-relative smoothness does not take a motion"));
        }
        self.relative = true;
        Ok(self)
    }

    /// Number of unknowns (`frames * 45`).
    pub fn dim(&self) -> usize {
        self.frames.len() * POSE_DIM
    }

    fn coefficients(&self) -> (f64, f64, f64, f64) {
        let nf = self.frames.len();
        let n_proj: usize = self.frames.iter().map(|f| f.views.len() * JOINTS).sum();
        let n_lift: usize = self.frames.iter().filter(|f| f.lift.is_some()).count() * JOINTS;
        let n_smooth = (nf - 1) * if self.relative { JOINTS - 1 } else { JOINTS };
        let n_bone = nf * BONES.len();
        let c = |w: f64, n: usize| if n > 0 { (w / n as f64).sqrt() } else { 0.0 };
        (c(self.weights.proj, n_proj), c(self.weights.lift, n_lift), c(self.weights.smooth, n_smooth), c(self.weights.bone, n_bone))
    }

    fn check_x(&self, x: &[f64]) -> Result<()> {
        if x.len() != self.dim() {
            return Err(Error::shape("x", format!("expected {} values ({} frames x 45), got {}", self.dim(), self.frames.len(), x.len())));
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(Error::non_finite("x", format!("unknown {i}")));
        }
        Ok(())
    }

    /// Visit every residual block; `second(block, k)` callbacks give the second-order terms.
    fn visit(
        &self,
        x: &[f64],
        mut on_block: impl FnMut(&Block),
        mut on_second: impl FnMut(&[usize], f64, &[[f64; 6]; 6]),
    ) -> Result<()> {
        let (cp, cl, cs, cb) = self.coefficients();
        let p = |f: usize, j: usize| -> [f64; 3] {
            let o = f * POSE_DIM + 3 * j;
            [x[o], x[o + 1], x[o + 2]]
        };
        let var = |f: usize, j: usize, k: usize| f * POSE_DIM + 3 * j + k;
        for (f, fr) in self.frames.iter().enumerate() {
            // Projection.
            for view in &fr.views {
                let s = cp * 1024.0 / view.camera.k.width;
                for j in 0..JOINTS {
                    let (uv, jac, hess) = view.camera.project_derivatives(&p(f, j))?;
                    let mut b = Block { vars: [0; 6], nv: 3, r: [0.0; 3], nr: 2, j: [[0.0; 6]; 3] };
                    for k in 0..3 {
                        b.vars[k] = var(f, j, k);
                    }
                    for r in 0..2 {
                        b.r[r] = s * (uv[r] - view.keypoints[j][r]);
                        for k in 0..3 {
                            b.j[r][k] = s * jac[r][k];
                        }
                        let mut h = [[0.0; 6]; 6];
                        for a in 0..3 {
                            for c in 0..3 {
                                h[a][c] = s * hess[r][(a, c)];
                            }
                        }
                        on_second(&b.vars[..3], b.r[r], &h);
                    }
                    on_block(&b);
                }
            }
            // Lift: root-relative.
            if let Some(l) = &fr.lift {
                let root = p(f, ROOT);
                for j in 0..JOINTS {
                    if j == ROOT {
                        continue;
                    }
                    let q = p(f, j);
                    let mut b = Block { vars: [0; 6], nv: 6, r: [0.0; 3], nr: 3, j: [[0.0; 6]; 3] };
                    for k in 0..3 {
                        b.vars[k] = var(f, j, k);
                        b.vars[3 + k] = var(f, ROOT, k);
                        b.r[k] = cl * ((q[k] - root[k]) - l[j][k]);
                        b.j[k][k] = cl;
                        b.j[k][3 + k] = -cl;
                    }
                    on_block(&b);
                }
            }
            // Prior.
            if let Some((target, w)) = &fr.prior {
                let c = (w / JOINTS as f64).sqrt();
                for j in 0..JOINTS {
                    let q = p(f, j);
                    let mut b = Block { vars: [0; 6], nv: 3, r: [0.0; 3], nr: 3, j: [[0.0; 6]; 3] };
                    for k in 0..3 {
                        b.vars[k] = var(f, j, k);
                        b.r[k] = c * (q[k] - target[j][k]);
                        b.j[k][k] = c;
                    }
                    on_block(&b);
                }
            }
            // Smoothness with the next frame, root-relative: one residual per coordinate
            // over the joint and the root in both frames (4 unknowns).
            if f + 1 < self.frames.len() && self.relative {
                let (ra, rn) = (p(f, ROOT), p(f + 1, ROOT));
                for j in (0..JOINTS).filter(|&j| j != ROOT) {
                    let (a, n) = (p(f, j), p(f + 1, j));
                    for k in 0..3 {
                        let mut b = Block { vars: [0; 6], nv: 4, r: [0.0; 3], nr: 1, j: [[0.0; 6]; 3] };
                        b.vars[..4].copy_from_slice(&[var(f + 1, j, k), var(f + 1, ROOT, k), var(f, j, k), var(f, ROOT, k)]);
                        b.r[0] = cs * ((n[k] - rn[k]) - (a[k] - ra[k]));
                        b.j[0][..4].copy_from_slice(&[cs, -cs, -cs, cs]);
                        on_block(&b);
                    }
                }
            } else if f + 1 < self.frames.len() {
                for j in 0..JOINTS {
                    let (a, n) = (p(f, j), p(f + 1, j));
                    let m = self.motion.as_ref().map_or([0.0; 3], |m| m[f][j]);
                    let mut b = Block { vars: [0; 6], nv: 6, r: [0.0; 3], nr: 3, j: [[0.0; 6]; 3] };
                    for k in 0..3 {
                        b.vars[k] = var(f + 1, j, k);
                        b.vars[3 + k] = var(f, j, k);
                        b.r[k] = cs * (n[k] - a[k] - m[k]);
                        b.j[k][k] = cs;
                        b.j[k][3 + k] = -cs;
                    }
                    on_block(&b);
                }
            }
            // Bone lengths.
            for (bi, &(ja, jb)) in BONES.iter().enumerate() {
                let (a, c) = (p(f, ja), p(f, jb));
                let d = [a[0] - c[0], a[1] - c[1], a[2] - c[2]];
                let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let mut b = Block { vars: [0; 6], nv: 6, r: [0.0; 3], nr: 1, j: [[0.0; 6]; 3] };
                for k in 0..3 {
                    b.vars[k] = var(f, ja, k);
                    b.vars[3 + k] = var(f, jb, k);
                }
                b.r[0] = cb * (len - self.bones[bi]);
                if len > 1e-12 {
                    let u = [d[0] / len, d[1] / len, d[2] / len];
                    for k in 0..3 {
                        b.j[0][k] = cb * u[k];
                        b.j[0][3 + k] = -cb * u[k];
                    }
                    // grad^2 |d| = (I - u u^T) / |d|, as [[M, -M], [-M, M]].
                    let mut h = [[0.0; 6]; 6];
                    for r in 0..3 {
                        for s in 0..3 {
                            let m = cb * ((r == s) as u8 as f64 - u[r] * u[s]) / len;
                            h[r][s] = m;
                            h[3 + r][3 + s] = m;
                            h[r][3 + s] = -m;
                            h[3 + r][s] = -m;
                        }
                    }
                    on_second(&b.vars[..6], b.r[0], &h);
                }
                on_block(&b);
            }
        }
        Ok(())
    }

    /// The energy `E(x) = sum r_i^2`.
    pub fn value(&self, x: &[f64]) -> Result<f64> {
        self.check_x(x)?;
        let mut e = 0.0;
        self.visit(x, |b| e += b.r[..b.nr].iter().map(|r| r * r).sum::<f64>(), |_, _, _| {})?;
        Ok(e)
    }

    /// The energy of each term: `[proj, lift, prior, smooth, bone]`.
    pub fn term_values(&self, x: &[f64]) -> Result<[f64; 5]> {
        self.check_x(x)?;
        let mut t = [0.0; 5];
        // Blocks arrive per frame in the order proj, lift, prior, smooth, bone; classify by shape
        // (the root-relative smoothness: one residual over 4 unknowns).
        self.visit(
            x,
            |b| {
                let e: f64 = b.r[..b.nr].iter().map(|r| r * r).sum();
                let k = match (b.nr, b.nv) {
                    (2, 3) => 0,
                    (3, 6) if b.vars[0] / POSE_DIM == b.vars[3] / POSE_DIM => 1,
                    (3, 3) => 2,
                    (3, 6) | (1, 4) => 3,
                    _ => 4,
                };
                t[k] += e;
            },
            |_, _, _| {},
        )?;
        Ok(t)
    }

    /// The residual vector and its dense Jacobian (rows x unknowns), for tests and peers.
    pub fn residuals_and_jacobian(&self, x: &[f64]) -> Result<(Vec<f64>, Vec<Vec<f64>>)> {
        self.check_x(x)?;
        let n = self.dim();
        let mut r = Vec::new();
        let mut jac = Vec::new();
        self.visit(
            x,
            |b| {
                for k in 0..b.nr {
                    r.push(b.r[k]);
                    let mut row = vec![0.0; n];
                    for a in 0..b.nv {
                        row[b.vars[a]] += b.j[k][a];
                    }
                    jac.push(row);
                }
            },
            |_, _, _| {},
        )?;
        Ok((r, jac))
    }

    /// Energy, gradient and Hessian (`kind`) at `x`.
    pub fn evaluate(&self, x: &[f64], kind: HessianKind) -> Result<Evaluation> {
        let (ev, exact) = self.evaluate_both(x, kind == HessianKind::Exact)?;
        Ok(match exact {
            Some(h) => Evaluation { hessian: h, ..ev },
            None => ev,
        })
    }

    /// Energy, gradient and the Gauss-Newton Hessian at `x`, plus the exact Hessian when
    /// `exact` is set (one pass over the residuals).
    pub fn evaluate_both(&self, x: &[f64], exact: bool) -> Result<(Evaluation, Option<BlockTridiag>)> {
        let kind = if exact { HessianKind::Exact } else { HessianKind::GaussNewton };
        self.check_x(x)?;
        let n = self.dim();
        let mut energy = 0.0;
        let mut grad = vec![0.0; n];
        let mut h = BlockTridiag::zeros(self.frames.len(), POSE_DIM);
        let mut second: Vec<([usize; 6], usize, f64, [[f64; 6]; 6])> = Vec::new();
        self.visit(
            x,
            |b| {
                for k in 0..b.nr {
                    energy += b.r[k] * b.r[k];
                    for a in 0..b.nv {
                        grad[b.vars[a]] += 2.0 * b.r[k] * b.j[k][a];
                    }
                }
                for a in 0..b.nv {
                    for c in a..b.nv {
                        let mut s = 0.0;
                        for k in 0..b.nr {
                            s += b.j[k][a] * b.j[k][c];
                        }
                        if s != 0.0 {
                            if b.vars[a] == b.vars[c] {
                                h.add_diag(b.vars[a], 2.0 * s);
                            } else {
                                h.add_sym(b.vars[a], b.vars[c], 2.0 * s);
                            }
                        }
                    }
                }
            },
            |vars, r, hm| {
                if kind == HessianKind::Exact && r != 0.0 {
                    let mut v = [0usize; 6];
                    v[..vars.len()].copy_from_slice(vars);
                    second.push((v, vars.len(), r, *hm));
                }
            },
        )?;
        if !energy.is_finite() {
            return Err(Error::Solver { msg: format!("the energy is not finite ({energy})") });
        }
        if !exact {
            return Ok((Evaluation { energy, grad, hessian: h }, None));
        }
        let mut he = h.clone();
        for (v, nv, r, hm) in second {
            for a in 0..nv {
                for c in a..nv {
                    let val = 2.0 * r * hm[a][c];
                    if val == 0.0 {
                        continue;
                    }
                    if v[a] == v[c] {
                        he.add_diag(v[a], val);
                    } else {
                        he.add_sym(v[a], v[c], val);
                    }
                }
            }
        }
        Ok((Evaluation { energy, grad, hessian: h }, Some(he)))
    }
}
