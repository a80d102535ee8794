//! The pose energy: derivatives against finite differences, recovery of the true
//! pose, and the uncertainty ordering of viewpoints.

use humomo_capture::camera::{Camera, Intrinsics};
use humomo_capture::energy::{scale_lift, Energy, FrameObs, HessianKind, View, Weights};
use humomo_capture::measure::{detect, lift, NoiseModel};
use humomo_capture::skeleton::{bone_lengths, example_pose, pose_from_slice, pose_to_slice, Pose, POSE_DIM};
use humomo_capture::solver::{solve, SolverOptions};
use humomo_capture::uncertainty::{eigenvalues_of_inverse, Covariance, Part};
use humomo_capture::Error;
use rand::SeedableRng;

fn moved(p: &Pose, dx: [f64; 3]) -> Pose {
    let mut q = *p;
    for j in q.iter_mut() {
        for k in 0..3 {
            j[k] += dx[k];
        }
    }
    q
}

fn ring_camera(angle_deg: f64, target: [f64; 3]) -> Camera {
    let a = angle_deg.to_radians();
    Camera::look_at(Intrinsics::default(), [target[0] + 7.0 * a.cos(), target[1] + 7.0 * a.sin(), 1.5], target).unwrap()
}

/// A 3-frame window of a walking-ish motion seen from the given angles, noisy.
fn window(angles: &[f64], noise: NoiseModel, seed: u64) -> (Energy, Vec<f64>) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let truth: Vec<Pose> = (0..angles.len()).map(|f| moved(&example_pose(), [0.25 * f as f64, 0.0, 0.0])).collect();
    let bones = bone_lengths(&example_pose());
    let frames = truth
        .iter()
        .zip(angles)
        .map(|(p, &a)| {
            let cam = ring_camera(a, p[14]);
            FrameObs { views: vec![detect(p, &cam, &noise, &mut rng).unwrap()], lift: Some(scale_lift(&lift(p, &cam, &noise, &mut rng).unwrap(), &bones)), prior: None }
        })
        .collect();
    let mut x = vec![0.0; angles.len() * POSE_DIM];
    for (f, p) in truth.iter().enumerate() {
        pose_to_slice(p, &mut x[f * POSE_DIM..(f + 1) * POSE_DIM]);
    }
    (Energy::new(frames, bones, Weights::RECONSTRUCTION).unwrap(), x)
}

fn perturb(x: &[f64], amp: f64) -> Vec<f64> {
    x.iter().enumerate().map(|(i, v)| v + amp * ((i as f64 * 1.618).sin())).collect()
}

/// The gradient and the exact Hessian of `e` at `x` against central differences, every
/// `step`-th unknown.
fn check_derivatives(e: &Energy, x: &[f64], step: usize) {
    let ev = e.evaluate(x, HessianKind::Exact).unwrap();
    let h = ev.hessian.to_dense();
    let eps = 1e-6;
    for i in (0..x.len()).step_by(step) {
        let (mut a, mut b) = (x.to_vec(), x.to_vec());
        a[i] += eps;
        b[i] -= eps;
        let fd = (e.value(&a).unwrap() - e.value(&b).unwrap()) / (2.0 * eps);
        assert!((fd - ev.grad[i]).abs() < 1e-6 * (1.0 + fd.abs()), "grad[{i}]: fd {fd} vs {}", ev.grad[i]);
        let ga = e.evaluate(&a, HessianKind::Exact).unwrap().grad;
        let gb = e.evaluate(&b, HessianKind::Exact).unwrap().grad;
        for k in 0..x.len() {
            let fd2 = (ga[k] - gb[k]) / (2.0 * eps);
            assert!((fd2 - h[(k, i)]).abs() < 1e-5 * (1.0 + fd2.abs()), "H[{k},{i}]: fd {fd2} vs {}", h[(k, i)]);
        }
    }
}

#[test]
fn gradient_and_hessians_match_finite_differences() {
    let (e, truth) = window(&[0.0, 40.0, 80.0], NoiseModel::default(), 3);
    let x = perturb(&truth, 0.03);
    check_derivatives(&e, &x, 7);
    let ev = e.evaluate(&x, HessianKind::Exact).unwrap();
    // Gauss-Newton = 2 J^T J of the residual Jacobian.
    let gn = e.evaluate(&x, HessianKind::GaussNewton).unwrap().hessian.to_dense();
    let (r, jac) = e.residuals_and_jacobian(&x).unwrap();
    assert!((r.iter().map(|v| v * v).sum::<f64>() - ev.energy).abs() < 1e-12 * ev.energy.max(1.0));
    for a in (0..x.len()).step_by(11) {
        for b in 0..x.len() {
            let s: f64 = jac.iter().map(|row| row[a] * row[b]).sum();
            assert!((2.0 * s - gn[(a, b)]).abs() < 1e-9 * (1.0 + s.abs()));
        }
    }
}

#[test]
fn noise_free_multiview_recovers_the_true_pose() {
    let truth = moved(&example_pose(), [0.4, -0.3, 0.0]);
    let bones = bone_lengths(&truth);
    let mut rng = rand::rngs::StdRng::seed_from_u64(0);
    let views: Vec<View> =
        [0.0, 120.0, 240.0].iter().map(|&a| detect(&truth, &ring_camera(a, truth[14]), &NoiseModel::NONE, &mut rng).unwrap()).collect();
    let e = Energy::new(vec![FrameObs { views, lift: None, prior: None }], bones, Weights::RECONSTRUCTION).unwrap();
    let mut x0 = vec![0.0; POSE_DIM];
    pose_to_slice(&moved(&example_pose(), [0.0, 0.0, 0.1]), &mut x0);
    let x0 = perturb(&x0, 0.05);
    let sol = solve(&e, &x0, &SolverOptions { max_iterations: 200, ..Default::default() }).unwrap();
    let est = pose_from_slice(&sol.x);
    for j in 0..15 {
        for k in 0..3 {
            assert!((est[j][k] - truth[j][k]).abs() < 1e-6, "joint {j}: {:?} vs {:?}", est[j], truth[j]);
        }
    }
    assert!(sol.energy < 1e-16 && sol.energy < sol.initial_energy);
}

#[test]
fn an_orthogonal_second_view_is_less_uncertain_than_the_same_view_again() {
    let truth = example_pose();
    let bones = bone_lengths(&truth);
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let first = detect(&truth, &ring_camera(0.0, truth[14]), &NoiseModel::NONE, &mut rng).unwrap();
    let same = detect(&truth, &ring_camera(0.0, truth[14]), &NoiseModel::NONE, &mut rng).unwrap();
    let ortho = detect(&truth, &ring_camera(90.0, truth[14]), &NoiseModel::NONE, &mut rng).unwrap();
    let lifted = scale_lift(&lift(&truth, &ring_camera(0.0, truth[14]), &NoiseModel::NONE, &mut rng).unwrap(), &bones);
    let mut x = vec![0.0; POSE_DIM];
    pose_to_slice(&truth, &mut x);
    let score = |second: &View, kind| {
        let e = Energy::new(
            vec![FrameObs { views: vec![first.clone(), second.clone()], lift: Some(lifted), prior: None }],
            bones,
            Weights::DECISION,
        )
        .unwrap();
        let h = e.evaluate(&x, kind).unwrap().hessian;
        let cov = Covariance::from_hessian(&h).unwrap();
        let s = cov.score(Part::Whole, 0);
        // The trace equals the sum of eigenvalues of the dense inverse.
        let eig: f64 = eigenvalues_of_inverse(&h).unwrap().iter().sum();
        assert!((s - eig).abs() < 1e-8 * s, "trace {s} vs eigen-sum {eig}");
        s
    };
    for kind in [HessianKind::GaussNewton, HessianKind::Exact] {
        let (s_same, s_ortho) = (score(&same, kind), score(&ortho, kind));
        assert!(s_ortho < 0.5 * s_same, "{kind:?}: orthogonal {s_ortho} vs same {s_same}");
    }
}

#[test]
fn degenerate_input_is_a_clear_error() {
    let truth = example_pose();
    let bones = bone_lengths(&truth);
    let mut rng = rand::rngs::StdRng::seed_from_u64(2);
    // A subject behind the camera.
    let cam = Camera::look_at(Intrinsics::default(), [7.0, 0.0, 1.0], [14.0, 0.0, 1.0]).unwrap();
    assert!(matches!(detect(&truth, &cam, &NoiseModel::NONE, &mut rng), Err(Error::BehindCamera { .. })));
    // Zero frames.
    assert!(matches!(Energy::new(vec![], bones, Weights::RECONSTRUCTION), Err(Error::Shape { .. })));
    // NaN measurements.
    let mut v = detect(&truth, &ring_camera(0.0, truth[14]), &NoiseModel::NONE, &mut rng).unwrap();
    v.keypoints[3][1] = f64::NAN;
    let r = Energy::new(vec![FrameObs { views: vec![v], lift: None, prior: None }], bones, Weights::RECONSTRUCTION);
    assert!(matches!(r, Err(Error::NonFinite { .. })), "{r:?}");
    // A rank-deficient Hessian: one view, no lift, no bones -> depth unobservable.
    let v = detect(&truth, &ring_camera(0.0, truth[14]), &NoiseModel::NONE, &mut rng).unwrap();
    let w = Weights { bone: 0.0, ..Weights::RECONSTRUCTION };
    let e = Energy::new(vec![FrameObs { views: vec![v], lift: None, prior: None }], bones, w).unwrap();
    let mut x = vec![0.0; POSE_DIM];
    pose_to_slice(&truth, &mut x);
    let h = e.evaluate(&x, HessianKind::GaussNewton).unwrap().hessian;
    assert!(matches!(Covariance::from_hessian(&h), Err(Error::Singular { .. })));
    // NaN unknowns.
    x[0] = f64::NAN;
    assert!(matches!(e.value(&x), Err(Error::NonFinite { .. })));
}

#[test]
fn motion_smoothness_moves_the_minimiser_not_the_hessian() {
    // M = 0 is the position mode bit for bit; any M leaves both Hessians unchanged (the
    // smoothness residual is linear with the same Jacobian), so the uncertainty is the same.
    let (e, truth) = window(&[0.0, 30.0, 60.0], NoiseModel::default(), 11);
    let x = perturb(&truth, 0.02);
    let zero = e.clone().with_motion(vec![[[0.0; 3]; 15]; 2]).unwrap();
    assert_eq!(e.value(&x).unwrap(), zero.value(&x).unwrap());
    let mut m = [[0.0; 3]; 15];
    for j in m.iter_mut() {
        *j = [0.25, 0.0, 0.0];
    }
    let moving = e.clone().with_motion(vec![m, m]).unwrap();
    assert!(moving.value(&x).unwrap() != e.value(&x).unwrap());
    for kind in [HessianKind::GaussNewton, HessianKind::Exact] {
        let a = e.evaluate(&x, kind).unwrap().hessian.to_dense();
        let b = moving.evaluate(&x, kind).unwrap().hessian.to_dense();
        assert_eq!(a, b, "{kind:?}");
    }
    // The truth walks +0.25 m in x a frame: measured against that motion, its smoothness is 0.
    let t_pos = e.term_values(&truth).unwrap()[3];
    let t_mot = moving.term_values(&truth).unwrap()[3];
    assert!(t_pos > 0.0 && t_mot < 1e-12 * t_pos, "{t_pos} {t_mot}");
    assert!(matches!(e.clone().with_motion(vec![m]), Err(Error::Shape { .. })));
    let mut bad = m;
    bad[3][1] = f64::NAN;
    assert!(matches!(e.with_motion(vec![m, bad]), Err(Error::NonFinite { .. })));
}

#[test]
fn debiased_lift_scale_undoes_the_shrink_of_noisy_lifts() {
    // Independent noise lengthens bones, so the plain total-length rescale shrinks the
    // lifted pose; the squared-length rescale with the known noise level does not.
    use humomo_capture::energy::scale_lift_debiased;
    let p = example_pose();
    let bones = bone_lengths(&p);
    let exact = scale_lift(&p, &bones);
    assert_eq!(scale_lift_debiased(&p, &bones, 0.0), exact);
    let noise = NoiseModel { pixel_std: 0.0, lift_std: 0.055, ..NoiseModel::NONE };
    let mut rng = rand::rngs::StdRng::seed_from_u64(4);
    // The scale a rescale applied: |out_head - out_root| / |in_head - in_root| (the output is
    // the root-relative input times one factor); the noise-free lift needs exactly 1.
    let norm = |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    let scale = |inp: &Pose, out: &Pose| norm(out[0], out[14]) / norm(inp[0], inp[14]);
    assert!((scale(&p, &exact) - 1.0).abs() < 1e-12);
    let (mut plain, mut debiased) = (0.0, 0.0);
    let n = 400;
    for _ in 0..n {
        let l = lift(&p, &ring_camera(0.0, p[14]), &noise, &mut rng).unwrap();
        plain += scale(&l, &scale_lift(&l, &bones));
        debiased += scale(&l, &scale_lift_debiased(&l, &bones, noise.lift_std));
    }
    let (plain, debiased) = (plain / n as f64, debiased / n as f64);
    assert!(plain < 0.95, "plain rescale: mean scale {plain}");
    assert!((debiased - 1.0).abs() < 0.02, "debiased rescale: mean scale {debiased}");
}


#[test]
fn a_biased_noise_model_errs_by_its_per_joint_means_in_the_camera_frame() {
    let truth = example_pose();
    let base = NoiseModel::NONE;
    let biased = base.with_random_bias(3.0, 0.05, 11).unwrap();
    assert!(biased.is_biased() && !NoiseModel::default().is_biased());
    assert_eq!(biased.lift_mean[14], [0.0; 3]);
    assert_eq!(biased, base.with_random_bias(3.0, 0.05, 11).unwrap(), "seeded");
    assert_ne!(biased.pixel_mean, base.with_random_bias(3.0, 0.05, 12).unwrap().pixel_mean);
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    for angle in [0.0, 90.0, 200.0] {
        let cam = ring_camera(angle, truth[14]);
        let clean = detect(&truth, &cam, &base, &mut rng).unwrap();
        let seen = detect(&truth, &cam, &biased, &mut rng).unwrap();
        for j in 0..15 {
            for k in 0..2 {
                assert!((seen.keypoints[j][k] - clean.keypoints[j][k] - biased.pixel_mean[j][k]).abs() < 1e-9);
            }
        }
        // The lift's error, turned into this camera's frame, is the joint's mean.
        let l = lift(&truth, &cam, &biased, &mut rng).unwrap();
        for j in 0..15 {
            let err: Vec<f64> = (0..3).map(|k| l[j][k] - (truth[j][k] - truth[14][k])).collect();
            let in_cam = cam.r * nalgebra::Vector3::new(err[0], err[1], err[2]);
            for k in 0..3 {
                assert!((in_cam[k] - biased.lift_mean[j][k]).abs() < 1e-12, "joint {j} axis {k} at {angle} deg");
            }
        }
    }
    // Bad magnitudes and means are parameter errors.
    assert!(base.with_random_bias(-1.0, 0.0, 0).is_err() && base.with_random_bias(0.0, f64::NAN, 0).is_err());
    let mut bad = biased;
    bad.lift_mean[14] = [0.1, 0.0, 0.0];
    assert!(bad.validate().is_err());
    bad = biased;
    bad.pixel_mean[3][1] = f64::INFINITY;
    assert!(bad.validate().is_err());
}

#[test]
fn relative_smoothness_ignores_the_roots_path_and_has_exact_derivatives() {
    // H7: sliding each frame's whole pose by its own offset (the root's path) leaves the
    // root-relative smoothness unchanged, while the position smoothness changes; a
    // change of shape between frames is penalised; derivatives against finite differences.
    let (e, truth) = window(&[0.0, 30.0, 60.0], NoiseModel::default(), 13);
    let rel = e.clone().with_relative_smoothness().unwrap();
    let slid: Vec<f64> = (0..3)
        .flat_map(|f| {
            let p = pose_from_slice(&truth[f * POSE_DIM..(f + 1) * POSE_DIM]);
            let q = moved(&p, [0.3 * (f * f) as f64, -0.2 * f as f64, 0.1 * f as f64]);
            let mut s = vec![0.0; POSE_DIM];
            pose_to_slice(&q, &mut s);
            s
        })
        .collect();
    let (s_truth, s_slid) = (rel.term_values(&truth).unwrap()[3], rel.term_values(&slid).unwrap()[3]);
    assert!((s_truth - s_slid).abs() < 1e-12 * (1.0 + s_truth), "{s_truth} vs {s_slid}");
    assert!(e.term_values(&slid).unwrap()[3] > 1.5 * e.term_values(&truth).unwrap()[3]);
    // The truth's shape is constant (the window walks rigidly): its relative smoothness is 0;
    // bending one joint of the middle frame is not.
    assert!(s_truth < 1e-20, "{s_truth}");
    let mut bent = truth.clone();
    bent[POSE_DIM + 3 * 4] += 0.1;
    assert!(rel.term_values(&bent).unwrap()[3] > 0.0);
    // The term weights: w_s / ((F - 1) * 14) per squared residual.
    let w = Weights::RECONSTRUCTION.smooth / (2.0 * 14.0);
    let expect = w * 0.1f64.powi(2) * 2.0; // the bent joint moves in two consecutive pairs
    let got = rel.term_values(&bent).unwrap()[3];
    assert!((got - expect).abs() < 1e-12, "{got} vs {expect}");
    // Exact derivatives.
    let x = perturb(&truth, 0.03);
    check_derivatives(&rel, &x, 5);
    let total: f64 = rel.term_values(&x).unwrap().iter().sum();
    assert!((total - rel.value(&x).unwrap()).abs() < 1e-12 * total.max(1.0));
    // Not combined with a motion, in either order.
    assert!(matches!(rel.clone().with_motion(vec![[[0.0; 3]; 15]; 2]), Err(Error::Param { .. })));
    assert!(matches!(e.with_motion(vec![[[0.0; 3]; 15]; 2]).unwrap().with_relative_smoothness(), Err(Error::Param { .. })));
}

#[test]
fn the_original_scalar_solver_descends_but_stops_short_of_the_minimum() {
    // H8: scipy's trust region on the one-element residual E(x) (ORIGINALS.md §1) only ever
    // steps along the gradient and stops on ftol: from the same start it moves most of the
    // way to Levenberg-Marquardt's minimiser and stops above its energy.
    use humomo_capture::solver::Method;
    let (e, truth) = window(&[0.0, 30.0, 60.0], NoiseModel::default(), 17);
    let x0 = perturb(&truth, 0.05);
    let lm = solve(&e, &x0, &SolverOptions { max_iterations: 200, ..Default::default() }).unwrap();
    let orig = solve(&e, &x0, &SolverOptions { method: Method::OriginalScalar, ..Default::default() }).unwrap();
    let dist = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| (p - q).powi(2)).sum::<f64>().sqrt();
    assert!(orig.energy < 0.1 * orig.initial_energy, "{} vs {}", orig.energy, orig.initial_energy);
    assert!(orig.energy > lm.energy * (1.0 + 1e-4), "original {} vs LM {}", orig.energy, lm.energy);
    let (d0, d) = (dist(&x0, &lm.x), dist(&orig.x, &lm.x));
    assert!(d < 0.2 * d0 && d > 1e-4, "|x - x_LM| {d} from {d0}");
    assert!(orig.x.iter().all(|v| v.is_finite()));
    // Deterministic.
    let again = solve(&e, &x0, &SolverOptions { method: Method::OriginalScalar, ..Default::default() }).unwrap();
    assert_eq!(orig.x, again.x);
}
