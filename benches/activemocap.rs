//! Speed of the active-capture engine on one thread: one teleport decision (3 frames,
//! 135 unknowns, 18 candidates), one flight decision (9 frames, 405 unknowns,
//! 9 candidates), and whole 120-step runs. Targets: < 5 ms, < 20 ms, < 2 s.
//!
//! The problems come from a real simulation state (CMU 02_01 when `../shared/data`
//! is beside the repository, else a synthetic walk).
//! Run: `cargo bench --bench activemocap`.

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion};
use humomo_capture::camera::{Camera, Intrinsics};
use humomo_capture::decision::{decide, DecisionConfig};
use humomo_capture::energy::{scale_lift, FrameObs};
use humomo_capture::measure::{detect, lift, NoiseModel};
use humomo_capture::motion::{load_bvh_mpi15, resolve_motion};
use humomo_capture::planner::{ring, Mode, Policy};
use humomo_capture::simulate::{simulate, SimConfig};
use humomo_capture::skeleton::{bone_lengths, example_pose, Pose};
use rand::SeedableRng;

fn motion() -> (Vec<Pose>, f64) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    if let Ok(p) = resolve_motion("cmu-walk", Some(&root)) {
        return load_bvh_mpi15(&p).expect("02_01.bvh parses");
    }
    let m = (0..600)
        .map(|t| {
            let mut p = example_pose();
            for q in p.iter_mut() {
                q[1] += 1.2 * t as f64 / 120.0;
            }
            p
        })
        .collect();
    (m, 120.0)
}

/// A decision problem: `past` measured frames 0.2 s apart from cameras on the ring,
/// `fut` future frames, candidates on the ring (teleport) or 9 short arcs (flight).
fn problem(m: &[Pose], past: usize, fut: usize, n_cand: usize, mode: Mode) -> (Vec<FrameObs>, Vec<Pose>, [f64; 14], DecisionConfig, Vec<Vec<Camera>>) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let k = Intrinsics::default();
    let bones = bone_lengths(&m[0]);
    let frames: Vec<Pose> = (0..past).map(|i| m[i * 24]).collect();
    let obs: Vec<FrameObs> = frames
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let eye = ring(p[14], 7.0, 18, 0.5)[i % 18];
            let cam = Camera::look_at(k, eye, p[14]).unwrap();
            let noise = NoiseModel::default();
            FrameObs {
                views: vec![detect(p, &cam, &noise, &mut rng).unwrap()],
                lift: Some(scale_lift(&lift(p, &cam, &noise, &mut rng).unwrap(), &bones)),
                prior: None,
            }
        })
        .collect();
    let target = frames[past - 1][14];
    let cands: Vec<Vec<Camera>> = (0..n_cand)
        .map(|c| {
            (0..fut)
                .map(|f| {
                    let a = std::f64::consts::TAU * (c as f64 / n_cand as f64) + 0.1 * f as f64;
                    let eye = [target[0] + 7.0 * a.cos(), target[1] + 7.0 * a.sin(), target[2] + 0.5];
                    Camera::look_at(k, eye, target).unwrap()
                })
                .collect()
        })
        .collect();
    let (recon, decision) = SimConfig::tuned_weights(mode);
    let base = SimConfig::new(mode, Policy::Active, 0);
    let cfg = DecisionConfig { recon, decision, hessian: base.hessian, part: base.part, future: fut, solver: base.solver };
    (obs, frames, bones, cfg, cands)
}

fn bench(c: &mut Criterion) {
    let (m, fps) = motion();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let mut g = c.benchmark_group("activemocap");
    g.sample_size(20);
    for (name, past, fut, n, mode) in [("teleport_decision", 2, 1, 18, Mode::Teleport), ("flight_decision", 6, 3, 9, Mode::Flight)] {
        let (obs, x0, bones, cfg, cands) = problem(&m, past, fut, n, mode);
        g.bench_function(name, |b| b.iter(|| decide(&obs, &x0, None, &bones, &cfg, &cands).unwrap()));
    }
    g.sample_size(10);
    for (name, mode) in [("teleport_run_120", Mode::Teleport), ("flight_run_120", Mode::Flight)] {
        let cfg = SimConfig::new(mode, Policy::Active, 5);
        g.bench_function(name, |b| b.iter(|| pool.install(|| simulate(&m, fps, &cfg).unwrap())));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
