//! `humomo activemocap ...`: thin front end of humomo-capture.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;

use humomo_capture::decision::Smoothness;
use humomo_capture::energy::HessianKind;
use humomo_capture::experiments::{markdown, run_grid, variants, SEEDS};
use humomo_capture::flight_model::{fit_flight_model, random_flights};
use humomo_capture::motion::{load_bvh_mpi15, resolve_motion, NAMED_MOTIONS};
use humomo_capture::measure::NoiseModel;
use humomo_capture::planner::{Mode, Policy};
use humomo_capture::simulate::{simulate_with_progress, SimConfig};
use humomo_capture::solver::Method;
use humomo_capture::skeleton::Pose;
use humomo_capture::uncertainty::Part;

/// Options shared by every simulation.
#[derive(Args, Clone)]
pub struct SimArgs {
    /// Decisions per run (5 Hz).
    #[arg(long, default_value_t = 120)]
    steps: usize,
    /// Standard deviation of the 2D detections (px).
    #[arg(long)]
    pixel_noise: Option<f64>,
    /// Standard deviation of the lifted pose (m).
    #[arg(long)]
    lift_noise: Option<f64>,
    /// Biased 2D noise: each joint gets a fixed mean detection error drawn once per run
    /// from N(0, PX^2) per image coordinate (the thesis used the real detector's per-joint
    /// means, never released). Default 0.
    #[arg(long, value_name = "PX")]
    pixel_bias: Option<f64>,
    /// Biased lift noise: each joint gets a fixed mean error in the camera frame, drawn
    /// once per run from N(0, M^2) per coordinate. Default 0.
    #[arg(long, value_name = "M")]
    lift_bias: Option<f64>,
    /// Smoothness weight of the reconstruction and decision energies (default: the
    /// simulation default, see `docs/ACTIVEMOCAP.md`); `--thesis-weights` sets all four
    /// weights of the thesis.
    #[arg(long)]
    smooth: Option<f64>,
    /// Bone-length weight (reconstruction and decision).
    #[arg(long)]
    bone: Option<f64>,
    /// Lift weight (reconstruction and decision).
    #[arg(long)]
    lift: Option<f64>,
    /// Use exactly the thesis' weights (w_p 1e-4 / 1e-3, w_s 1, w_l 0.1, w_b 1).
    #[arg(long)]
    thesis_weights: bool,
    /// Hessian of the uncertainty: gauss-newton (default) or exact.
    #[arg(long, default_value = "gauss-newton")]
    hessian: String,
    /// Covariance block scored: whole (default), future or middle.
    #[arg(long, default_value = "whole")]
    part: String,
    /// Smoothness of the reconstruction: position (the thesis': |X_{f+1} - X_f|^2),
    /// motion (|X_{f+1} - X_f - M_f|^2, M the motion of the previous estimate) or relative
    /// (the root-relative pose only: |(X_{f+1} - R_{f+1}) - (X_f - R_f)|^2, R the root).
    #[arg(long, default_value = "position")]
    smoothness: String,
    /// Rescale lifted poses to the calibrated total bone length as the original does,
    /// without correcting for the lift noise's lengthening of bones (the default corrects).
    #[arg(long)]
    no_lift_debias: bool,
    /// Use the thesis' decision weights (w_p 1e-3, w_s 1, w_l 0.1, w_b 1) for the decision
    /// energy only (after --smooth / --bone / --lift).
    #[arg(long)]
    thesis_decision_weights: bool,
    /// Smoothness weight of the decision energy only (after --smooth / --thesis-weights).
    #[arg(long)]
    decision_smooth: Option<f64>,
    /// Reconstruction solver: lm (Levenberg-Marquardt to convergence, the default) or
    /// original (the original's scipy trust-region on the scalar energy, which stops short
    /// of the minimum; docs/ACTIVEMOCAP.md, H8).
    #[arg(long, default_value = "lm")]
    solver: String,
}

impl SimArgs {
    pub fn config(&self, mode: Mode, policy: Policy, seed: u64) -> Result<SimConfig, String> {
        let mut c = SimConfig::new(mode, policy, seed);
        c.steps = self.steps;
        if self.thesis_weights {
            c.recon = humomo_capture::energy::Weights::RECONSTRUCTION;
            c.decision = humomo_capture::energy::Weights::DECISION;
        }
        if let Some(w) = self.smooth {
            c.recon.smooth = w;
            c.decision.smooth = w;
        }
        if let Some(w) = self.bone {
            c.recon.bone = w;
            c.decision.bone = w;
        }
        if let Some(w) = self.lift {
            c.recon.lift = w;
            c.decision.lift = w;
        }
        if self.no_lift_debias {
            c.lift_debias = false;
        }
        if self.thesis_decision_weights {
            c.decision = humomo_capture::energy::Weights::DECISION;
        }
        if let Some(w) = self.decision_smooth {
            c.decision.smooth = w;
        }
        c.smoothness = self.smoothness.parse::<Smoothness>().map_err(|e| e.to_string())?;
        c.solver.method = self.solver.parse::<Method>().map_err(|e| e.to_string())?;
        if let Some(p) = self.pixel_noise {
            c.noise.pixel_std = p;
        }
        if let Some(l) = self.lift_noise {
            c.noise.lift_std = l;
        }
        if self.pixel_bias.is_some() || self.lift_bias.is_some() {
            let (pb, lb) = (self.pixel_bias.unwrap_or(0.0), self.lift_bias.unwrap_or(0.0));
            NoiseModel::check_bias(pb, lb).map_err(|e| format!("--pixel-bias / --lift-bias: {e}"))?;
            // Drawn from each run's own seed when it starts (a table's seeds differ).
            c.noise_bias = Some((pb, lb));
        }
        c.hessian = match self.hessian.as_str() {
            "gauss-newton" | "gn" => HessianKind::GaussNewton,
            "exact" => HessianKind::Exact,
            h => return Err(format!("--hessian: expected gauss-newton or exact, got {h:?}")),
        };
        c.part = self.part.parse::<Part>().map_err(|e| e.to_string())?;
        c.validate().map_err(|e| e.to_string())?;
        Ok(c)
    }
}

#[derive(Subcommand)]
pub enum ActiveCmd {
    /// Simulate one run and write per-step estimates, drone poses, choices and errors as JSON.
    Run {
        /// A .bvh file, or a named motion (cmu-walk, cmu-dance, cmu-run, cmu-basketball) under --data.
        #[arg(long)]
        motion: String,
        /// Folder holding cmu_raw_mocap/ (e.g. ../shared/data).
        #[arg(long)]
        data: Option<PathBuf>,
        #[arg(long, default_value = "teleport")]
        mode: String,
        /// active, constant_rotation, random, constant_angle or oracle.
        #[arg(long, default_value = "active")]
        policy: String,
        #[arg(long, default_value_t = 5)]
        seed: u64,
        /// Output JSON file.
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        sim: SimArgs,
    },
    /// Reproduce a table of the thesis over the named motions and seeds (Markdown to stdout).
    Table {
        /// teleport (Table 3.1), flight (3.2) or flight-model (3.3).
        #[arg(long)]
        experiment: String,
        #[arg(long)]
        data: PathBuf,
        /// Motions (names); default: cmu-walk, cmu-dance, cmu-run.
        #[arg(long, value_delimiter = ',')]
        motions: Option<Vec<String>>,
        /// Seeds; default: 5,41,3,10,12.
        #[arg(long, value_delimiter = ',')]
        seeds: Option<Vec<u64>>,
        /// Also write the cells as JSON.
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        sim: SimArgs,
    },
    /// Fit the closed-form flight model to Rapier flights and report the fit.
    FitFlight {
        #[arg(long, default_value_t = 16)]
        flights: usize,
        #[arg(long, default_value_t = 60)]
        steps: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Held-out flights are drawn with this seed.
        #[arg(long, default_value_t = 2)]
        test_seed: u64,
    },
}

fn load(name: &str, data: Option<&Path>) -> Result<(String, Vec<Pose>, f64), String> {
    let path = resolve_motion(name, data).map_err(|e| e.to_string())?;
    let (poses, fps) = load_bvh_mpi15(&path).map_err(|e| e.to_string())?;
    Ok((name.to_string(), poses, fps))
}

fn pose_json(p: &Pose) -> serde_json::Value {
    json!(p.iter().map(|j| j.to_vec()).collect::<Vec<_>>())
}

pub fn run(cmd: ActiveCmd) -> Result<(), String> {
    match cmd {
        ActiveCmd::Run { motion, data, mode, policy, seed, out, sim } => {
            let (name, poses, fps) = load(&motion, data.as_deref())?;
            let mode: Mode = mode.parse().map_err(|e: humomo_capture::Error| e.to_string())?;
            let policy: Policy = policy.parse().map_err(|e: humomo_capture::Error| e.to_string())?;
            let cfg = sim.config(mode, policy, seed)?;
            let bar = ProgressBar::new(cfg.steps as u64).with_style(
                ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} steps [{elapsed_precise}]").map_err(|e| e.to_string())?,
            );
            bar.set_message(name.clone());
            let t = std::time::Instant::now();
            let r = simulate_with_progress(&poses, fps, &cfg, &mut |s| {
                bar.inc(1);
                bar.set_message(format!("{name}: error {:.3} m", s.error_middle));
            })
            .map_err(|e| e.to_string())?;
            bar.finish_and_clear();
            let steps: Vec<_> = r
                .steps
                .iter()
                .map(|s| {
                    json!({"frame": s.frame, "drone": s.drone, "chosen": s.chosen, "candidates": s.candidates,
                           "scores": s.scores.iter().map(|v| if v.is_finite() { json!(v) } else { json!(null) }).collect::<Vec<_>>(),
                           "error_middle": s.error_middle, "error_current": s.error_current,
                           "estimate": pose_json(&s.estimate), "truth": pose_json(&s.truth), "seconds": s.seconds,
                           "energy_estimate": s.energy_estimate, "energy_truth": s.energy_truth})
                })
                .collect();
            let summary = json!({"motion": name, "mode": format!("{mode:?}").to_lowercase(), "policy": format!("{policy:?}"),
                "seed": seed, "steps": cfg.steps, "mean_error": r.mean_error, "mean_error_current": r.mean_error_current,
                "bones": r.bones, "run_seconds": t.elapsed().as_secs_f64()});
            if let Some(o) = out {
                let mut full = summary.clone();
                full["per_step"] = json!(steps);
                std::fs::write(&o, serde_json::to_string(&full).map_err(|e| e.to_string())?)
                    .map_err(|e| format!("{}: {e}", o.display()))?;
            }
            println!("{summary}");
            Ok(())
        }
        ActiveCmd::Table { experiment, data, motions, seeds, out, sim } => {
            let names = motions.unwrap_or_else(|| NAMED_MOTIONS[..3].iter().map(|(n, _)| n.to_string()).collect());
            let seeds = seeds.unwrap_or_else(|| SEEDS.to_vec());
            let loaded: Vec<_> = names.iter().map(|n| load(n, Some(&data))).collect::<Result<_, _>>()?;
            sim.config(Mode::Teleport, Policy::Active, 0)?; // validates the options
            let make = |m: Mode, p: Policy| sim.config(m, p, 0).expect("validated options");
            let vars = variants(&experiment, &make).map_err(|e| e.to_string())?;
            let total = (loaded.len() * vars.len() * seeds.len()) as u64;
            let bar = ProgressBar::new(total).with_style(
                ProgressStyle::with_template("{bar:40} {pos}/{len} runs [{elapsed_precise} < {eta_precise}]")
                    .map_err(|e| e.to_string())?,
            );
            let t = std::time::Instant::now();
            let cells = run_grid(&loaded, &vars, &seeds, &|| bar.inc(1)).map_err(|e| e.to_string())?;
            bar.finish_and_clear();
            println!("{}", markdown(&cells));
            println!(
                "mean decision time per step (s): {}",
                cells.iter().map(|c| format!("{}/{}: {:.4}", c.motion, c.variant, c.decision_seconds)).collect::<Vec<_>>().join(", ")
            );
            println!("{} runs in {:.1} s", total, t.elapsed().as_secs_f64());
            if let Some(o) = out {
                let j: Vec<_> = cells
                    .iter()
                    .map(|c| json!({"motion": c.motion, "variant": c.variant, "errors": c.errors, "lost": c.lost.iter().map(|(s, m)| json!({"seed": s, "error": m})).collect::<Vec<_>>(),
                                    "mean": if c.errors.is_empty() { json!(null) } else { json!(c.mean()) }, "std": if c.errors.is_empty() { json!(null) } else { json!(c.std()) },
                                    "decision_seconds": c.decision_seconds, "run_seconds": c.run_seconds}))
                    .collect();
                std::fs::write(&o, serde_json::to_string_pretty(&j).map_err(|e| e.to_string())?)
                    .map_err(|e| format!("{}: {e}", o.display()))?;
            }
            Ok(())
        }
        ActiveCmd::FitFlight { flights, steps, seed, test_seed } => {
            let cfg = humomo_capture::drone::DroneConfig::default();
            let train = random_flights(&cfg, flights, steps, seed).map_err(|e| e.to_string())?;
            let test = random_flights(&cfg, flights, steps, test_seed).map_err(|e| e.to_string())?;
            let fit = fit_flight_model(&train).map_err(|e| e.to_string())?;
            let held = humomo_capture::flight_model::evaluate(&fit.model, &test).map_err(|e| e.to_string())?;
            let thesis =
                humomo_capture::flight_model::evaluate(&humomo_capture::flight_model::FlightModel::thesis(), &test)
                    .map_err(|e| e.to_string())?;
            println!("{fit}");
            println!("held-out (seed {test_seed}): fitted rmse 1/2/3-step = {:.4} / {:.4} / {:.4} m, max {:.4} m; thesis constants {:.4} / {:.4} / {:.4} m, max {:.4} m",
                held.rmse[0], held.rmse[1], held.rmse[2], held.max_error, thesis.rmse[0], thesis.rmse[1], thesis.rmse[2], thesis.max_error);
            Ok(())
        }
    }
}
