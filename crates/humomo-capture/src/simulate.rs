//! The active-capture simulation: a drone films a moving subject, estimates the 3D
//! pose over a sliding window, and picks its next viewpoint by a [`Policy`].
//!
//! Each step (one decision, `1/rate` s, default 0.2 s):
//! 1. the drone's camera, aimed at the forecast root, measures the true pose
//!    (2D detections + lifted pose, [`crate::measure`]);
//! 2. the measured frames of the window are reconstructed by LM ([`crate::solver`]);
//! 3. the future frames are forecast at constant velocity under the bone term;
//! 4. every candidate viewpoint gets virtual measurements of the forecast and its
//!    uncertainty score, the trace of (a block of) the inverse Hessian;
//! 5. the policy picks a candidate and the drone teleports there or flies toward it
//!    (Rapier, [`crate::drone`]).
//!
//! The error of a step is the mean per-joint error (m) of the middle frame of the window.
//! Bone lengths come from a calibration capture of the first pose from several views.
//! No ground truth enters the estimate: frame 0 is initialised from its lifted pose
//! placed in the first view. Motions shorter than the run are played forward and back.

use std::time::Instant;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::camera::{Camera, Intrinsics};
use crate::drone::{Command, Drone, DroneConfig};
use crate::decision::{candidate_uncertainty, reconstruct_window_with, window_energy, Smoothness};
use crate::energy::{scale_lift_debiased, FrameObs, HessianKind, View, Weights};
use crate::estimator::{calibrate, place_relative};
use crate::flight_model::FlightModel;
use crate::measure::{detect, lift, NoiseModel};
use crate::planner::{flight_goal, ring, Mode, Policy, FLIGHT_DIRECTIONS};
use crate::skeleton::{mpjpe, Pose, ROOT};
use crate::solver::SolverOptions;
use crate::uncertainty::Part;
use crate::{Error, Result};

/// Decisions a simulated run may make at most (about 5.5 hours of capture at 5 Hz).
pub const MAX_STEPS: usize = 100_000;

/// Everything a run depends on.
#[derive(Debug, Clone)]
pub struct SimConfig {
    pub mode: Mode,
    pub policy: Policy,
    pub seed: u64,
    /// Decisions to simulate.
    pub steps: usize,
    /// Decisions per second (Hz).
    pub rate: f64,
    pub noise: NoiseModel,
    /// Biased noise (`(pixel px, lift m)` magnitudes): each run draws its per-joint mean
    /// errors from its own `seed` when it starts ([`NoiseModel::with_random_bias`], replacing
    /// `noise`'s means), so the seeds of a table each get their own bias pattern, as the
    /// same seed does in a single run. `None`: `noise` as given.
    pub noise_bias: Option<(f64, f64)>,
    /// Weights of the reconstruction energy.
    pub recon: Weights,
    /// Weights of the decision energy.
    pub decision: Weights,
    pub hessian: HessianKind,
    pub part: Part,
    /// Distance of the drone to the subject (m).
    pub radius: f64,
    /// Teleport candidates on the ring.
    pub ring_size: usize,
    /// Camera height above the subject's root in teleport mode (m).
    pub height: f64,
    /// Measured frames in the window (past + current); `None`: 2 teleport, 6 flight.
    pub past: Option<usize>,
    /// Future frames in the window; `None`: 1 teleport, 3 flight.
    pub future: Option<usize>,
    pub intrinsics: Intrinsics,
    /// Flight mode: tangential speed of the candidate directions (m/s).
    pub speed: f64,
    /// Flight mode: altitude limits (m).
    pub altitude: (f64, f64),
    /// Flight mode: the model forecasting candidate trajectories; `None` assumes the
    /// drone reaches each goal exactly (no flight model).
    pub flight_model: Option<FlightModel>,
    pub drone: DroneConfig,
    /// Noise trials per candidate of the oracle.
    pub oracle_trials: usize,
    /// Views of the calibration capture.
    pub calibration_views: usize,
    pub solver: SolverOptions,
    /// Smoothness term of the reconstruction (the decision's Hessian does not depend on it).
    pub smoothness: Smoothness,
    /// Rescale each lifted pose to the calibrated bones correcting for the lift noise's
    /// lengthening of bones ([`scale_lift_debiased`] with the noise model's `lift_std`);
    /// `false`: the original's plain rescale ([`crate::energy::scale_lift`]).
    pub lift_debias: bool,
    /// Record the scores of every candidate at every step (also for non-active policies).
    pub record_scores: bool,
}

impl SimConfig {
    /// The simulation defaults for a mode and policy: the thesis' protocol, and energy
    /// weights tuned on the validation motion (CMU 06_13, `docs/ACTIVEMOCAP.md`).
    /// [`Weights::RECONSTRUCTION`] / [`Weights::DECISION`] are the thesis' weights.
    pub fn new(mode: Mode, policy: Policy, seed: u64) -> SimConfig {
        let (recon, decision) = Self::tuned_weights(mode);
        SimConfig {
            mode,
            policy,
            seed,
            steps: 120,
            rate: 5.0,
            noise: NoiseModel::default(),
            noise_bias: None,
            recon,
            decision,
            hessian: HessianKind::GaussNewton,
            part: Part::Whole,
            radius: 7.0,
            ring_size: 18,
            height: 0.5,
            past: None,
            future: None,
            intrinsics: Intrinsics::default(),
            speed: 4.0,
            altitude: (0.25, 3.5),
            flight_model: Some(FlightModel::fitted_default()),
            drone: DroneConfig::default(),
            oracle_trials: 3,
            calibration_views: 18,
            solver: SolverOptions { max_iterations: 30, rel_tol: 1e-6, step_tol: 1e-6, ..Default::default() },
            smoothness: Smoothness::Position,
            lift_debias: true,
            record_scores: false,
        }
    }

    /// The simulation's energy weights (`docs/ACTIVEMOCAP.md`, issue 13 findings).
    /// Reconstruction: tuned on CMU 06_13 (grid over smoothness, bone and lift weights,
    /// 5 seeds) with the thesis' projection weight 1e-4: with the thesis' `w_s = 1` the
    /// *converged* minimiser of the position-smoothness energy is pulled toward the camera
    /// even on noise-free measurements (H1: the energy at the truth is above the energy at
    /// the estimate on every step, so it is the energy, not the solver), and flight runs
    /// collapse. Decision: the thesis' smoothness `w_s = 1` and projection 1e-3 (the decision
    /// energy is never minimised, so H1 does not apply; with the reconstruction's `w_s` the
    /// window's frames are decoupled in the Hessian and the score cannot see the benefit of
    /// a new viewpoint, H4), with the reconstruction's bone and lift weights.
    pub fn tuned_weights(mode: Mode) -> (Weights, Weights) {
        let (smooth, bone, lift) = match mode {
            Mode::Teleport => (0.01, 10.0, 0.4),
            Mode::Flight => (0.003, 10.0, 1.0),
        };
        let recon = Weights { proj: Weights::RECONSTRUCTION.proj, smooth, lift, bone };
        (recon, Weights { proj: Weights::DECISION.proj, smooth: Weights::DECISION.smooth, ..recon })
    }

    fn lift_debias_std(&self) -> f64 {
        if self.lift_debias {
            self.noise.lift_std
        } else {
            0.0
        }
    }

    fn window(&self) -> (usize, usize) {
        let (p, f) = match self.mode {
            Mode::Teleport => (2, 1),
            Mode::Flight => (6, 3),
        };
        (self.past.unwrap_or(p), self.future.unwrap_or(f))
    }

    pub fn validate(&self) -> Result<()> {
        let (p, f) = self.window();
        if p == 0 || f == 0 {
            return Err(Error::param("window", "need at least one measured and one future frame"));
        }
        if self.steps == 0 {
            return Err(Error::param("frames", "need at least one step"));
        }
        if self.steps > MAX_STEPS {
            // Each step is a whole decision (milliseconds); more would be a hang, and the
            // records are reserved up front.
            return Err(Error::param("frames", format!("at most {MAX_STEPS} steps (decisions) a run, got {}", self.steps)));
        }
        if !(self.rate > 0.0 && self.rate.is_finite()) || !(self.radius > 0.0) || !(self.speed >= 0.0) {
            return Err(Error::param("config", "rate, radius must be > 0 and speed >= 0"));
        }
        if self.mode == Mode::Teleport && self.ring_size < 2 {
            return Err(Error::param("ring_size", "need at least 2 teleport candidates"));
        }
        if self.calibration_views < 2 {
            return Err(Error::param("calibration_views", "need at least 2"));
        }
        self.noise.validate()?;
        if let Some((pb, lb)) = self.noise_bias {
            NoiseModel::check_bias(pb, lb)?;
        }
        self.recon.validate()?;
        self.decision.validate()?;
        self.intrinsics.validate()?;
        self.drone.validate()?;
        Ok(())
    }
}

/// One decision step.
#[derive(Debug, Clone)]
pub struct StepRecord {
    /// Index into the motion of the frame measured at this step.
    pub frame: usize,
    /// Drone (camera) position when measuring (m).
    pub drone: [f64; 3],
    /// The candidate chosen for the next step.
    pub chosen: usize,
    /// Positions of the candidates (their first forecast position).
    pub candidates: Vec<[f64; 3]>,
    /// Uncertainty score of every candidate (empty unless computed); `inf` = invalid.
    pub scores: Vec<f64>,
    /// Oracle policy only: the mean middle-frame error (m) each candidate would give.
    pub oracle_errors: Vec<f64>,
    /// Error (m) of the middle frame of the window and of the current frame.
    pub error_middle: f64,
    pub error_current: f64,
    /// The middle-frame estimate and its truth.
    pub estimate: Pose,
    pub truth: Pose,
    /// Wall time of the decision (reconstruction + candidates + choice), seconds.
    pub seconds: f64,
    /// Reconstruction energy of the measured window at the estimate and at the ground
    /// truth (a diagnostic: truth below estimate means the solver stopped short, truth
    /// above means the energy's minimum is not at the truth).
    pub energy_estimate: f64,
    pub energy_truth: f64,
}

/// A whole run.
#[derive(Debug, Clone)]
pub struct SimResult {
    pub steps: Vec<StepRecord>,
    /// Mean middle-frame error (m).
    pub mean_error: f64,
    /// Mean current-frame error (m).
    pub mean_error_current: f64,
    /// Calibrated bone lengths (m).
    pub bones: [f64; 14],
}

/// Motion index of step `s` for a clip of `len` frames at `fps`, played forward and back.
pub fn playback_index(s: usize, fps: f64, rate: f64, len: usize) -> usize {
    let i = (s as f64 * fps / rate).round() as usize;
    if len <= 1 {
        return 0;
    }
    let period = 2 * (len - 1);
    let k = i % period;
    if k < len {
        k
    } else {
        period - k
    }
}

struct Candidate {
    /// Camera centres for each future frame.
    positions: Vec<[f64; 3]>,
    /// Flight: the velocity command.
    command: Option<Command>,
    valid: bool,
}

struct State {
    obs: Vec<FrameObs>,
    est: Vec<Pose>,
    future: Vec<Pose>,
}

fn root(p: &Pose) -> [f64; 3] {
    p[ROOT]
}

/// Run the simulation on `motion` (world positions, m, z up) recorded at `fps`.
pub fn simulate(motion: &[Pose], fps: f64, cfg: &SimConfig) -> Result<SimResult> {
    simulate_with_progress(motion, fps, cfg, &mut |_| {})
}

/// [`simulate`], calling `on_step` after every decision (progress bars, live plots).
pub fn simulate_with_progress(
    motion: &[Pose],
    fps: f64,
    cfg: &SimConfig,
    on_step: &mut dyn FnMut(&StepRecord),
) -> Result<SimResult> {
    cfg.validate()?;
    let seeded;
    let cfg = match cfg.noise_bias {
        Some((pb, lb)) => {
            seeded = SimConfig { noise: cfg.noise.with_random_bias(pb, lb, cfg.seed)?, noise_bias: None, ..cfg.clone() };
            &seeded
        }
        None => cfg,
    };
    if motion.is_empty() {
        return Err(Error::shape("motion", "zero frames"));
    }
    if !(fps > 0.0 && fps.is_finite()) {
        return Err(Error::param("fps", format!("must be > 0, got {fps}")));
    }
    if let Some((t, _)) = motion.iter().enumerate().find(|(_, p)| p.iter().flatten().any(|v| !v.is_finite())) {
        return Err(Error::non_finite("motion", format!("frame {t}")));
    }
    let (past, fut) = cfg.window();
    let dt = 1.0 / cfg.rate;
    let truth_at = |s: usize| motion[playback_index(s, fps, cfg.rate, motion.len())];
    let mut noise_rng = StdRng::seed_from_u64(cfg.seed);
    let mut policy_rng = StdRng::seed_from_u64(cfg.seed ^ 0x9E37_79B9_7F4A_7C15);

    // Calibration capture of the first pose.
    let t0 = truth_at(0);
    let cal_views: Vec<View> = ring(root(&t0), cfg.radius, cfg.calibration_views, cfg.height)
        .iter()
        .map(|c| Camera::look_at(cfg.intrinsics, *c, root(&t0)).and_then(|cam| detect(&t0, &cam, &cfg.noise, &mut noise_rng)))
        .collect::<Result<_>>()?;
    let bones = calibrate(&cal_views, 1.0)?;

    // Initial viewpoint (the drone starts on the ring around the subject).
    let start = match cfg.mode {
        Mode::Teleport => policy_rng.random_range(0..cfg.ring_size),
        Mode::Flight => policy_rng.random_range(0..8),
    };
    let start_ring = ring(root(&t0), cfg.radius, if cfg.mode == Mode::Teleport { cfg.ring_size } else { 8 }, cfg.height);
    let mut drone_pos = start_ring[start];
    let mut last_choice = start;
    let mut drone = match cfg.mode {
        Mode::Flight => {
            let mut c = cfg.drone.clone();
            c.seed = cfg.seed;
            Some(Drone::new(c, drone_pos, 0.0)?)
        }
        Mode::Teleport => None,
    };
    let mut aim = root(&t0);
    let mut st = State { obs: Vec::new(), est: Vec::new(), future: Vec::new() };
    let mut records = Vec::with_capacity(cfg.steps);

    for s in 0..cfg.steps {
        let clock = Instant::now();
        let truth = truth_at(s);
        let cam = Camera::look_at(cfg.intrinsics, drone_pos, aim)?;
        let view = detect(&truth, &cam, &cfg.noise, &mut noise_rng).map_err(|e| match e {
            Error::BehindCamera { msg } => Error::BehindCamera {
                msg: format!("tracking lost at step {s}: the subject is not in front of the drone's camera ({msg})"),
            },
            e => e,
        })?;
        let lifted = scale_lift_debiased(&lift(&truth, &cam, &cfg.noise, &mut noise_rng)?, &bones, cfg.lift_debias_std());
        // Start the new frame from the forecast, unless the forecast is not in front of
        // the camera that measured it (the estimate has drifted): then from its lift,
        // placed in the view, as at frame 0.
        let in_front = s > 0 && st.future[0].iter().all(|p| cam.to_camera(p).z > crate::camera::MIN_DEPTH);
        let init = if in_front { st.future[0] } else { place_relative(&lifted, &view)? };
        st.obs.push(FrameObs { views: vec![view], lift: Some(lifted), prior: None });
        st.est.push(init);
        let win0 = (s + 1).saturating_sub(past);
        let x0: Vec<Pose> = st.est[win0..=s].to_vec();
        reconstruct(&mut st, s, past, &bones, cfg)?;
        let (w0, mid_frame, mid_est) = middle(&st, s, past, fut);
        let mid_truth = truth_at(mid_frame);
        let error_middle = mpjpe(&mid_est, &mid_truth);
        let error_current = mpjpe(&st.est[s], &truth);
        let _ = w0;

        // Candidates for the next step.
        let target = root(&st.future[0]);
        let cands = candidates(cfg, drone_pos, drone.as_ref(), target, &st.future, fut, dt)?;
        let need_scores = cfg.policy == Policy::Active || cfg.record_scores;
        let scores: Vec<f64> = if need_scores {
            cands.iter().map(|c| score(&st, s, past, &bones, c, cfg)).collect::<Result<_>>()?
        } else {
            vec![]
        };
        let valid: Vec<usize> = (0..cands.len()).filter(|&i| cands[i].valid).collect();
        let pool: Vec<usize> = if valid.is_empty() { (0..cands.len()).collect() } else { valid };
        let mut oracle_errors = Vec::new();
        let chosen = match cfg.policy {
            Policy::Active => *pool
                .iter()
                .min_by(|&&a, &&b| scores[a].total_cmp(&scores[b]))
                .expect("at least one candidate"),
            Policy::Random => pool[policy_rng.random_range(0..pool.len())],
            Policy::ConstantRotation => match cfg.mode {
                Mode::Teleport => (last_choice + 1) % cfg.ring_size,
                Mode::Flight => if pool.contains(&2) { 2 } else { pool[0] },
            },
            Policy::ConstantAngle => match cfg.mode {
                Mode::Teleport => last_choice,
                Mode::Flight => 0,
            },
            Policy::Oracle => {
                let (best, errs) = oracle(&st, s, past, fut, &bones, &cands, &pool, cfg, &truth_at, &mut noise_rng)?;
                oracle_errors = errs;
                best
            }
        };
        let seconds = clock.elapsed().as_secs_f64();
        // The diagnostic, outside the timed decision.
        let (energy_estimate, energy_truth) = {
            let e = window_energy(&st.obs[win0..=s], &x0, &bones, cfg.recon, cfg.smoothness)?;
            let flat = |ps: &[Pose]| ps.iter().flat_map(|p| p.iter().flatten().copied()).collect::<Vec<f64>>();
            let truths: Vec<Pose> = (win0..=s).map(truth_at).collect();
            (e.value(&flat(&st.est[win0..=s]))?, e.value(&flat(&truths))?)
        };
        records.push(StepRecord {
            frame: playback_index(s, fps, cfg.rate, motion.len()),
            drone: drone_pos,
            chosen,
            candidates: cands.iter().map(|c| c.positions[0]).collect(),
            scores,
            oracle_errors,
            error_middle,
            error_current,
            estimate: mid_est,
            truth: mid_truth,
            seconds,
            energy_estimate,
            energy_truth,
        });
        on_step(records.last().expect("just pushed"));
        // Move.
        match (&mut drone, cfg.mode) {
            (Some(d), Mode::Flight) => {
                let cmd = cands[chosen].command.expect("flight candidates carry a command");
                drone_pos = d.step(cmd)?.position;
            }
            _ => drone_pos = cands[chosen].positions[0],
        }
        last_choice = chosen;
        aim = target;
    }
    let n = records.len() as f64;
    Ok(SimResult {
        mean_error: records.iter().map(|r| r.error_middle).sum::<f64>() / n,
        mean_error_current: records.iter().map(|r| r.error_current).sum::<f64>() / n,
        steps: records,
        bones,
    })
}

/// Reconstruct the measured frames of the window ending at step `s`, then forecast.
fn reconstruct(st: &mut State, s: usize, past: usize, bones: &[f64; 14], cfg: &SimConfig) -> Result<()> {
    let w0 = (s + 1).saturating_sub(past);
    let prev = if w0 > 0 { Some(st.est[w0 - 1]) } else { None };
    let (_, fut) = cfg.window();
    let (est, future, _) =
        reconstruct_window_with(&st.obs[w0..=s], &st.est[w0..=s], prev.as_ref(), bones, cfg.recon, fut, &cfg.solver, cfg.smoothness)?;
    st.est[w0..=s].copy_from_slice(&est);
    st.future = future;
    Ok(())
}

/// The middle frame of the window (measured frames then future frames): its first
/// measured index, motion step and estimate.
fn middle(st: &State, s: usize, past: usize, fut: usize) -> (usize, usize, Pose) {
    let w0 = (s + 1).saturating_sub(past);
    let measured = s + 1 - w0;
    let len = measured + fut;
    let m = (len - 1) / 2;
    if m < measured {
        (w0, w0 + m, st.est[w0 + m])
    } else {
        (w0, s + 1 + (m - measured), st.future[m - measured])
    }
}

#[allow(clippy::too_many_arguments)]
fn candidates(
    cfg: &SimConfig,
    drone_pos: [f64; 3],
    drone: Option<&Drone>,
    target: [f64; 3],
    future: &[Pose],
    fut: usize,
    dt: f64,
) -> Result<Vec<Candidate>> {
    match cfg.mode {
        Mode::Teleport => Ok(ring(target, cfg.radius, cfg.ring_size, cfg.height)
            .into_iter()
            .map(|p| Candidate { positions: vec![p; fut], command: None, valid: true })
            .collect()),
        Mode::Flight => {
            let d = drone.expect("flight mode has a drone");
            let state = d.state();
            let max_speed = d.config().max_speed;
            FLIGHT_DIRECTIONS
                .iter()
                .map(|&dir| {
                    let speed = if dir == (0.0, 0.0) { 0.1 } else { cfg.speed };
                    let goal = flight_goal(drone_pos, target, dir, speed, dt, cfg.radius, cfg.altitude);
                    let mut v: [f64; 3] = std::array::from_fn(|i| (goal[i] - drone_pos[i]) / dt);
                    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                    if n > max_speed {
                        v = v.map(|c| c * max_speed / n);
                    }
                    let dx = target[0] - goal[0];
                    let dy = target[1] - goal[1];
                    let yaw_err = wrap(dy.atan2(dx) - state.yaw);
                    let cmd = Command::new(v, yaw_err / dt);
                    let positions = match &cfg.flight_model {
                        Some(m) => m.predict(state.position, state.velocity, state.acceleration, v, fut, dt)?.positions,
                        None => (1..=fut).map(|k| std::array::from_fn(|i| drone_pos[i] + v[i] * dt * k as f64)).collect(),
                    };
                    let valid = positions.iter().all(|p| p[2] >= cfg.altitude.0 - 1e-9 && p[2] <= cfg.altitude.1 + 1e-9);
                    let _ = future;
                    Ok(Candidate { positions, command: Some(cmd), valid })
                })
                .collect()
        }
    }
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut x = a % t;
    if x > std::f64::consts::PI {
        x -= t;
    } else if x < -std::f64::consts::PI {
        x += t;
    }
    x
}

/// Uncertainty of a candidate: cameras at its positions aimed at each forecast root.
fn score(st: &State, s: usize, past: usize, bones: &[f64; 14], c: &Candidate, cfg: &SimConfig) -> Result<f64> {
    let w0 = (s + 1).saturating_sub(past);
    let mut cams = Vec::with_capacity(st.future.len());
    for (k, pose) in st.future.iter().enumerate() {
        match Camera::look_at(cfg.intrinsics, c.positions[k], root(pose)) {
            Ok(cam) => cams.push(cam),
            Err(_) => return Ok(f64::INFINITY),
        }
    }
    Ok(candidate_uncertainty(&st.obs[w0..=s], &st.est[w0..=s], &st.future, &cams, bones, cfg.decision, cfg.hessian, cfg.part)?
        .score)
}

/// The oracle: for each candidate, measure the true next pose from its first position
/// (`oracle_trials` noise draws), reconstruct, and keep the lowest mean middle error.
#[allow(clippy::too_many_arguments)]
fn oracle(
    st: &State,
    s: usize,
    past: usize,
    fut: usize,
    bones: &[f64; 14],
    cands: &[Candidate],
    pool: &[usize],
    cfg: &SimConfig,
    truth_at: &dyn Fn(usize) -> Pose,
    rng: &mut StdRng,
) -> Result<(usize, Vec<f64>)> {
    let next = truth_at(s + 1);
    let aim = root(&st.future[0]);
    let mut best = (f64::INFINITY, pool[0]);
    let mut errors = vec![f64::INFINITY; cands.len()];
    for &i in pool {
        let cam = Camera::look_at(cfg.intrinsics, cands[i].positions[0], aim)?;
        let mut total = 0.0;
        for _ in 0..cfg.oracle_trials.max(1) {
            let view = match detect(&next, &cam, &cfg.noise, rng) {
                Ok(v) => v,
                Err(Error::BehindCamera { .. }) => {
                    total = f64::INFINITY;
                    break;
                }
                Err(e) => return Err(e),
            };
            let lifted = scale_lift_debiased(&lift(&next, &cam, &cfg.noise, rng)?, bones, cfg.lift_debias_std());
            let mut trial = State { obs: st.obs.clone(), est: st.est.clone(), future: st.future.clone() };
            trial.obs.push(FrameObs { views: vec![view], lift: Some(lifted), prior: None });
            trial.est.push(st.future[0]);
            reconstruct(&mut trial, s + 1, past, bones, cfg)?;
            let (_, mf, me) = middle(&trial, s + 1, past, fut);
            total += mpjpe(&me, &truth_at(mf));
        }
        errors[i] = total / cfg.oracle_trials.max(1) as f64;
        if total < best.0 {
            best = (total, i);
        }
    }
    Ok((best.1, errors))
}
