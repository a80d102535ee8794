//! The simulation loop: determinism, calibration, policies, degenerate input, and the
//! real CMU motions of the thesis (when ../shared/data is present).

use std::path::PathBuf;

use humomo_capture::camera::{Camera, Intrinsics};
use humomo_capture::estimator::{calibrate, triangulate};
use humomo_capture::measure::{detect, NoiseModel};
use humomo_capture::motion::{load_bvh_mpi15, resolve_motion, NAMED_MOTIONS};
use humomo_capture::planner::{ring, Mode, Policy};
use humomo_capture::simulate::{playback_index, simulate, SimConfig};
use humomo_capture::skeleton::{bone_lengths, example_pose, Pose, BONES};
use humomo_capture::Error;
use rand::SeedableRng;

/// A person walking along +y at 1.2 m/s with swinging legs and arms, 30 fps.
fn walk(frames: usize) -> Vec<Pose> {
    (0..frames)
        .map(|t| {
            let time = t as f64 / 30.0;
            let mut p = example_pose();
            let swing = 0.25 * (std::f64::consts::TAU * time).sin();
            for j in [9, 10] {
                p[j][0] += swing * (j as f64 - 8.0) / 2.0;
            }
            for j in [12, 13] {
                p[j][0] -= swing * (j as f64 - 11.0) / 2.0;
            }
            p[4][0] -= swing * 0.5;
            p[7][0] += swing * 0.5;
            for q in p.iter_mut() {
                q[1] += 1.2 * time;
            }
            p
        })
        .collect()
}

fn data() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    p.join("cmu_raw_mocap").is_dir().then_some(p)
}

#[test]
fn runs_are_deterministic_for_a_seed_and_differ_across_seeds() {
    let m = walk(300);
    for mode in [Mode::Teleport, Mode::Flight] {
        let mut cfg = SimConfig::new(mode, Policy::Active, 7);
        cfg.steps = 15;
        let a = simulate(&m, 30.0, &cfg).unwrap();
        let b = simulate(&m, 30.0, &cfg).unwrap();
        assert_eq!(a.mean_error, b.mean_error);
        assert_eq!(a.steps.iter().map(|s| s.chosen).collect::<Vec<_>>(), b.steps.iter().map(|s| s.chosen).collect::<Vec<_>>());
        assert_eq!(a.steps.iter().map(|s| s.drone).collect::<Vec<_>>(), b.steps.iter().map(|s| s.drone).collect::<Vec<_>>());
        cfg.seed = 8;
        let c = simulate(&m, 30.0, &cfg).unwrap();
        assert_ne!(a.mean_error, c.mean_error);
        assert!(a.mean_error.is_finite() && a.mean_error < 1.0, "{mode:?}: {}", a.mean_error);
    }
}

#[test]
fn every_policy_runs_and_the_oracle_records_candidate_errors() {
    let m = walk(200);
    for policy in [Policy::Active, Policy::ConstantRotation, Policy::Random, Policy::ConstantAngle, Policy::Oracle] {
        let mut cfg = SimConfig::new(Mode::Teleport, policy, 1);
        cfg.steps = 6;
        cfg.record_scores = true;
        let r = simulate(&m, 30.0, &cfg).unwrap();
        assert_eq!(r.steps.len(), 6);
        for s in &r.steps {
            assert_eq!(s.candidates.len(), 18);
            assert_eq!(s.scores.len(), 18);
            assert!(s.chosen < 18);
            if policy == Policy::Active {
                let best = s.scores.iter().cloned().fold(f64::INFINITY, f64::min);
                assert_eq!(s.scores[s.chosen], best);
            }
            if policy == Policy::Oracle {
                let best = s.oracle_errors.iter().cloned().fold(f64::INFINITY, f64::min);
                assert_eq!(s.oracle_errors[s.chosen], best);
            }
        }
        if policy == Policy::ConstantRotation {
            let c: Vec<usize> = r.steps.iter().map(|s| s.chosen).collect();
            for w in c.windows(2) {
                assert_eq!(w[1], (w[0] + 1) % 18);
            }
        }
    }
}

#[test]
fn calibration_recovers_bone_lengths_from_a_stationary_subject() {
    let truth = example_pose();
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let views: Vec<_> = ring(truth[14], 7.0, 18, 0.5)
        .iter()
        .map(|c| detect(&truth, &Camera::look_at(Intrinsics::default(), *c, truth[14]).unwrap(), &NoiseModel::default(), &mut rng).unwrap())
        .collect();
    let exact = bone_lengths(&truth);
    let est = calibrate(&views, 1.0).unwrap();
    for k in 0..BONES.len() {
        assert!((est[k] - exact[k]).abs() < 0.03, "bone {k}: {} vs {}", est[k], exact[k]);
    }
    // Noise-free views triangulate exactly.
    let clean: Vec<_> = ring(truth[14], 7.0, 4, 0.5)
        .iter()
        .map(|c| detect(&truth, &Camera::look_at(Intrinsics::default(), *c, truth[14]).unwrap(), &NoiseModel::NONE, &mut rng).unwrap())
        .collect();
    for j in 0..15 {
        let p = triangulate(&clean, j).unwrap();
        for k in 0..3 {
            assert!((p[k] - truth[j][k]).abs() < 1e-9);
        }
    }
    assert!(matches!(calibrate(&views[..1], 1.0), Err(Error::Shape { .. })));
}

#[test]
fn bad_input_is_a_clear_error() {
    let m = walk(50);
    let cfg = SimConfig::new(Mode::Teleport, Policy::Active, 0);
    assert!(matches!(simulate(&[], 30.0, &cfg), Err(Error::Shape { .. })));
    assert!(matches!(simulate(&m, 0.0, &cfg), Err(Error::Param { .. })));
    let mut bad = m.clone();
    bad[3][2][1] = f64::NAN;
    assert!(matches!(simulate(&bad, 30.0, &cfg), Err(Error::NonFinite { .. })));
    let mut c = cfg.clone();
    c.steps = 0;
    assert!(matches!(simulate(&m, 30.0, &c), Err(Error::Param { .. })));
    c = cfg.clone();
    c.noise.pixel_std = -1.0;
    assert!(matches!(simulate(&m, 30.0, &c), Err(Error::Param { .. })));
    assert!("hover".parse::<Policy>().is_err() && "orbit".parse::<Mode>().is_err());
}

#[test]
fn short_clips_play_forward_and_back() {
    let idx: Vec<usize> = (0..8).map(|s| playback_index(s, 10.0, 5.0, 5)).collect();
    assert_eq!(idx, vec![0, 2, 4, 2, 0, 2, 4, 2]);
    assert_eq!(playback_index(3, 120.0, 5.0, 1), 0);
}

#[test]
fn the_thesis_motions_load_in_metres_and_active_beats_constant_rotation_on_the_walk() {
    let Some(root) = data() else {
        assert!(std::env::var("CI").is_err(), "CI: shared data missing");
        return;
    };
    for (name, _) in NAMED_MOTIONS {
        let path = resolve_motion(name, Some(&root)).unwrap();
        let (poses, fps) = load_bvh_mpi15(&path).unwrap();
        assert!((fps - 120.0).abs() < 0.1);
        assert!(poses.len() > 300, "{name}: {} frames", poses.len());
        // An adult: at its most upright the head is 1.3-1.9 m above the lower ankle; thigh 0.3-0.5 m.
        let height = poses.iter().map(|p| p[0][2] - p[10][2].min(p[13][2])).fold(f64::MIN, f64::max);
        assert!((1.3..1.9).contains(&height), "{name}: head height {height}");
        let thigh = bone_lengths(&poses[poses.len() / 2])[9];
        assert!((0.3..0.5).contains(&thigh), "{name}: thigh {thigh}");
    }
    let (walk, fps) = load_bvh_mpi15(&resolve_motion("cmu-walk", Some(&root)).unwrap()).unwrap();
    let run = |policy| {
        let mut cfg = SimConfig::new(Mode::Teleport, policy, 5);
        cfg.steps = 40;
        simulate(&walk, fps, &cfg).unwrap().mean_error
    };
    let (active, rotation) = (run(Policy::Active), run(Policy::ConstantRotation));
    assert!(active < rotation, "active {active} vs constant rotation {rotation}");
    assert!(matches!(resolve_motion("cmu-swim", Some(&root)), Err(Error::Param { .. })));
}

/// The drone's azimuth around the true subject root at each step (radians, unwrapped).
fn azimuths(r: &humomo_capture::simulate::SimResult) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(r.steps.len());
    for s in &r.steps {
        let root = s.truth[14];
        let mut a = (s.drone[1] - root[1]).atan2(s.drone[0] - root[0]);
        if let Some(&prev) = out.last() {
            while a - prev > std::f64::consts::PI {
                a -= std::f64::consts::TAU;
            }
            while a - prev < -std::f64::consts::PI {
                a += std::f64::consts::TAU;
            }
        }
        out.push(a);
    }
    out
}

#[test]
fn active_flight_discovers_a_rotation_around_the_subject_on_the_walk() {
    // Thesis Table 3.2: the active planner discovers constant rotation. Over a 120-step
    // active flight on CMU 02_01 the drone's angle around the subject advances in one
    // direction by at least 270 degrees, and never goes back by more than 5 degrees (the
    // tolerance covers a hovering step's jitter, not a reversal).
    let Some(root) = data() else {
        assert!(std::env::var("CI").is_err(), "CI: shared data missing");
        return;
    };
    let (walk, fps) = load_bvh_mpi15(&resolve_motion("cmu-walk", Some(&root)).unwrap()).unwrap();
    let cfg = SimConfig::new(Mode::Flight, Policy::Active, 5);
    assert_eq!(cfg.steps, 120);
    let r = simulate(&walk, fps, &cfg).unwrap();
    let az = azimuths(&r);
    let total = (az[az.len() - 1] - az[0]).to_degrees();
    let sign = total.signum();
    let mut best = az[0] * sign;
    let mut worst_back: f64 = 0.0;
    for &a in &az {
        best = best.max(a * sign);
        worst_back = worst_back.max((best - a * sign).to_degrees());
    }
    assert!(total.abs() >= 270.0, "the drone turned {total:.0} degrees around the subject");
    assert!(worst_back <= 5.0, "the rotation went back by {worst_back:.1} degrees");
    // Without the thesis' decision smoothness (frames decoupled in the Hessian, H4) it does not.
    let mut weak = cfg.clone();
    weak.decision.smooth = weak.recon.smooth;
    let az = azimuths(&simulate(&walk, fps, &weak).unwrap());
    let total_weak = (az[az.len() - 1] - az[0]).to_degrees();
    assert!(total_weak.abs() < 180.0, "decoupled decision energy turned {total_weak:.0} degrees");
}

#[test]
fn a_table_draws_each_seeds_noise_bias_as_a_single_run_of_that_seed_does() {
    use humomo_capture::experiments::{run_grid, Variant};
    let m = walk(200);
    let mut cfg = SimConfig::new(Mode::Teleport, Policy::ConstantAngle, 0);
    cfg.steps = 12;
    cfg.noise_bias = Some((1.5, 0.035));
    let seeds = [5u64, 41];
    let cells = run_grid(&[("walk".into(), m.clone(), 30.0)], &[Variant { name: "biased".into(), config: cfg.clone() }], &seeds, &|| {})
        .unwrap();
    let single: Vec<f64> = seeds
        .iter()
        .map(|&s| {
            let mut c = cfg.clone();
            c.seed = s;
            simulate(&m, 30.0, &c).unwrap().mean_error
        })
        .collect();
    assert_eq!(cells[0].errors, single);
    // The same as drawing the bias into the noise model by hand for that seed.
    let mut by_hand = SimConfig::new(Mode::Teleport, Policy::ConstantAngle, 41);
    by_hand.steps = 12;
    by_hand.noise = by_hand.noise.with_random_bias(1.5, 0.035, 41).unwrap();
    assert_eq!(simulate(&m, 30.0, &by_hand).unwrap().mean_error, single[1]);
    // ... and not the bias of another seed (what a table did when its configs were built at seed 0).
    let mut other = by_hand.clone();
    other.noise = SimConfig::new(Mode::Teleport, Policy::ConstantAngle, 0).noise.with_random_bias(1.5, 0.035, 0).unwrap();
    assert_ne!(simulate(&m, 30.0, &other).unwrap().mean_error, single[1]);
    // A bad magnitude is a parameter error before anything runs.
    cfg.noise_bias = Some((-1.0, 0.0));
    assert!(matches!(simulate(&m, 30.0, &cfg), Err(Error::Param { .. })));
}
