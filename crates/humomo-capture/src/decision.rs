//! One decision of the planner, as a standalone function: reconstruct the measured
//! frames of the window, forecast the future frames, and score candidate cameras.
//!
//! [`crate::simulate`] calls these; benchmarks and the Python front end call
//! [`decide`] on problems they build themselves.

use crate::camera::Camera;
use crate::energy::{Energy, FrameObs, HessianKind, View, Weights};
use crate::estimator::forecast;
use crate::skeleton::{pose_from_slice, pose_to_slice, Pose, JOINTS, POSE_DIM, ROOT};
use crate::solver::{solve, SolverOptions};
use crate::uncertainty::{Covariance, Part};
use crate::{Error, Result};

/// Settings of a decision.
#[derive(Debug, Clone, Copy)]
pub struct DecisionConfig {
    pub recon: Weights,
    pub decision: Weights,
    pub hessian: HessianKind,
    pub part: Part,
    /// Future frames in the window.
    pub future: usize,
    pub solver: SolverOptions,
}

/// The outcome of [`decide`].
#[derive(Debug, Clone)]
pub struct Decision {
    /// Reconstructed measured frames (oldest first).
    pub estimate: Vec<Pose>,
    /// Forecast future frames.
    pub future: Vec<Pose>,
    /// One score per candidate (`inf` where the candidate cannot see the forecast).
    pub scores: Vec<f64>,
    /// Per candidate, the 3 x 3 covariance of each joint of the immediate-future frame.
    pub future_joint_cov: Vec<Vec<[[f64; 3]; 3]>>,
    /// LM iterations of the reconstruction.
    pub iterations: usize,
}

fn flat(poses: &[Pose]) -> Vec<f64> {
    let mut x = vec![0.0; poses.len() * POSE_DIM];
    for (f, p) in poses.iter().enumerate() {
        pose_to_slice(p, &mut x[f * POSE_DIM..(f + 1) * POSE_DIM]);
    }
    x
}

/// Reconstruct the measured frames `obs` from `x0`, then forecast `future` frames at
/// constant velocity (from `prev`, the estimate before the window, when the window
/// has a single frame). Returns (estimates, forecast, LM iterations).
pub fn reconstruct_window(
    obs: &[FrameObs],
    x0: &[Pose],
    prev: Option<&Pose>,
    bones: &[f64; 14],
    recon: Weights,
    future: usize,
    solver: &SolverOptions,
) -> Result<(Vec<Pose>, Vec<Pose>, usize)> {
    reconstruct_window_with(obs, x0, prev, bones, recon, future, solver, Smoothness::Position)
}

/// What the smoothness term of the reconstruction compares consecutive frames with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Smoothness {
    /// `|X_{f+1} - X_f|^2`: the original's "position" mode (the thesis).
    #[default]
    Position,
    /// `|X_{f+1} - X_f - M_f|^2` with `M` the motion of the starting point `x0` (the
    /// previous step's estimates and the constant-velocity forecast of the new frame):
    /// penalises changes of the motion instead of motion itself, so that a moving
    /// subject is not pulled toward the camera, where the same image motion is fewer
    /// metres (`docs/ACTIVEMOCAP.md`, H1). Same Hessian, so the same uncertainty.
    Motion,
    /// `|(X_{f+1,j} - X_{f+1,root}) - (X_fj - X_f,root)|^2` over the non-root joints: the
    /// root-relative pose is smoothed and the root's path is left to the other terms, so
    /// that sliding the window along the camera rays (bones kept) gains nothing
    /// (`docs/ACTIVEMOCAP.md`, H7). A different Hessian from the other two modes.
    Relative,
}

impl std::str::FromStr for Smoothness {
    type Err = Error;
    fn from_str(s: &str) -> Result<Smoothness> {
        match s {
            "position" => Ok(Smoothness::Position),
            "motion" => Ok(Smoothness::Motion),
            "relative" => Ok(Smoothness::Relative),
            _ => Err(Error::param("smoothness", format!("expected 'position', 'motion' or 'relative', got {s:?}"))),
        }
    }
}

/// The reconstruction energy of the measured frames `obs`, whose smoothness term (for
/// [`Smoothness::Motion`]) compares against the motion of the starting point `x0`.
pub fn window_energy(obs: &[FrameObs], x0: &[Pose], bones: &[f64; 14], recon: Weights, smoothness: Smoothness) -> Result<Energy> {
    if obs.len() != x0.len() {
        return Err(Error::shape("x0", format!("{} initial poses for {} measured frames", x0.len(), obs.len())));
    }
    let energy = Energy::new(obs.to_vec(), *bones, recon)?;
    if smoothness == Smoothness::Relative {
        return energy.with_relative_smoothness();
    }
    if smoothness != Smoothness::Motion || x0.len() < 2 {
        return Ok(energy);
    }
    let motion = x0
        .windows(2)
        .map(|w| {
            let mut d = [[0.0; 3]; JOINTS];
            for j in 0..JOINTS {
                for k in 0..3 {
                    d[j][k] = w[1][j][k] - w[0][j][k];
                }
            }
            d
        })
        .collect();
    energy.with_motion(motion)
}

/// [`reconstruct_window`] with a choice of smoothness term.
#[allow(clippy::too_many_arguments)]
pub fn reconstruct_window_with(
    obs: &[FrameObs],
    x0: &[Pose],
    prev: Option<&Pose>,
    bones: &[f64; 14],
    recon: Weights,
    future: usize,
    solver: &SolverOptions,
    smoothness: Smoothness,
) -> Result<(Vec<Pose>, Vec<Pose>, usize)> {
    let energy = window_energy(obs, x0, bones, recon, smoothness)?;
    let sol = solve(&energy, &flat(x0), solver)?;
    let est: Vec<Pose> = (0..obs.len()).map(|k| pose_from_slice(&sol.x[k * POSE_DIM..(k + 1) * POSE_DIM])).collect();
    let last = est[est.len() - 1];
    let before = if est.len() >= 2 { est[est.len() - 2] } else { *prev.unwrap_or(&last) };
    let fut = forecast(&before, &last, future, bones)?;
    Ok((est, fut, sol.iterations))
}

/// The uncertainty of one candidate: its score and the 3 x 3 covariance of every joint
/// of the immediate-future frame (empty when the score is `inf`).
#[derive(Debug, Clone)]
pub struct CandidateUncertainty {
    pub score: f64,
    pub future_joint_cov: Vec<[[f64; 3]; 3]>,
}

/// Uncertainty of one candidate: virtual 2D measurements of each forecast frame
/// by `cameras[k]` and virtual lift targets from the forecast, added to the measured
/// frames; the trace of the chosen part of the inverse Hessian of the decision energy
/// at (estimates, forecast). `inf` when a forecast joint is behind a camera or the
/// Hessian is not positive definite.
#[allow(clippy::too_many_arguments)]
pub fn candidate_uncertainty(
    obs: &[FrameObs],
    est: &[Pose],
    future: &[Pose],
    cameras: &[Camera],
    bones: &[f64; 14],
    weights: Weights,
    kind: HessianKind,
    part: Part,
) -> Result<CandidateUncertainty> {
    let invalid = CandidateUncertainty { score: f64::INFINITY, future_joint_cov: vec![] };
    if cameras.len() != future.len() {
        return Err(Error::shape("cameras", format!("{} cameras for {} future frames", cameras.len(), future.len())));
    }
    let mut frames = obs.to_vec();
    for (pose, cam) in future.iter().zip(cameras) {
        let mut kp = [[0.0; 2]; JOINTS];
        for j in 0..JOINTS {
            match cam.project(&pose[j]) {
                Ok(uv) => kp[j] = uv,
                Err(Error::BehindCamera { .. }) => return Ok(invalid),
                Err(e) => return Err(e),
            }
        }
        let mut rel = *pose;
        for p in rel.iter_mut() {
            for i in 0..3 {
                p[i] -= pose[ROOT][i];
            }
        }
        frames.push(FrameObs { views: vec![View { camera: *cam, keypoints: kp }], lift: Some(rel), prior: None });
    }
    let energy = Energy::new(frames, *bones, weights)?;
    let mut all = est.to_vec();
    all.extend_from_slice(future);
    let h = energy.evaluate(&flat(&all), kind)?.hessian;
    match Covariance::from_hessian(&h) {
        Ok(cov) => Ok(CandidateUncertainty {
            score: cov.score(part, est.len()),
            future_joint_cov: (0..JOINTS).map(|j| cov.joint(est.len(), j)).collect(),
        }),
        Err(Error::Singular { .. }) => Ok(invalid),
        Err(e) => Err(e),
    }
}

/// One decision: reconstruct, forecast, and score every candidate (a camera per
/// future frame).
pub fn decide(
    obs: &[FrameObs],
    x0: &[Pose],
    prev: Option<&Pose>,
    bones: &[f64; 14],
    cfg: &DecisionConfig,
    candidates: &[Vec<Camera>],
) -> Result<Decision> {
    let (estimate, future, iterations) = reconstruct_window(obs, x0, prev, bones, cfg.recon, cfg.future, &cfg.solver)?;
    let unc = candidates
        .iter()
        .map(|cams| candidate_uncertainty(obs, &estimate, &future, cams, bones, cfg.decision, cfg.hessian, cfg.part))
        .collect::<Result<Vec<_>>>()?;
    Ok(Decision {
        estimate,
        future,
        scores: unc.iter().map(|u| u.score).collect(),
        future_joint_cov: unc.into_iter().map(|u| u.future_joint_cov).collect(),
        iterations,
    })
}
