//! Built-in example motions for demos and smoke tests.
//!
//! These are *synthetic*, procedurally generated 15-joint stick figures (not
//! recorded data): a sagittal-plane walk, a squat and a one-arm wave, driven by
//! smooth periodic joint angles with anatomically plausible segment lengths.
//! They let the demo run with no data download. Positions are millimetres,
//! z up, y forward, x to the figure's left; the pelvis stays above the origin.

use crate::error::{Error, Result};

/// Joint names of the example skeleton (the 15-joint set of the active-capture
/// chapter), in output order.
pub const EXAMPLE_JOINTS: [&str; 15] = [
    "head", "neck", "spine", "l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist",
    "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle",
];

/// Names accepted by [`example_motion`].
pub const EXAMPLE_MOTIONS: [&str; 3] = ["walk", "squat", "wave"];

const THIGH: f64 = 450.0;
const SHIN: f64 = 430.0;
const UPPER_ARM: f64 = 300.0;
const FOREARM: f64 = 270.0;
const HIP_HALF: f64 = 100.0;
const SHOULDER_HALF: f64 = 180.0;

type V3 = [f64; 3];

fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// A segment of length `len` hanging down, rotated forward by `angle` (rad)
/// about the x axis.
fn seg(len: f64, angle: f64) -> V3 {
    [0.0, len * angle.sin(), -len * angle.cos()]
}

/// Pose from joint angles (rad). `legs` and `arms` hold (flexion, bend) of the
/// left and right limbs; `lift` raises the right arm sideways.
fn pose(pelvis_z: f64, legs: [(f64, f64); 2], arms: [(f64, f64); 2], lift: f64, out: &mut Vec<f64>) {
    let pelvis = [0.0, 0.0, pelvis_z];
    let spine = add(pelvis, [0.0, 0.0, 250.0]);
    let neck = add(spine, [0.0, 0.0, 250.0]);
    let head = add(neck, [0.0, 20.0, 160.0]);
    let mut joints: Vec<V3> = vec![head, neck, spine];
    for (side, &(flex, bend)) in arms.iter().enumerate() {
        let x = if side == 0 { SHOULDER_HALF } else { -SHOULDER_HALF };
        let sh = add(neck, [x, 0.0, -40.0]);
        let (el, wr) = if side == 1 && lift > 0.0 {
            // Abduct the right arm by `lift` in the frontal plane, forearm up.
            let upper = [-UPPER_ARM * lift.sin(), 0.0, -UPPER_ARM * lift.cos()];
            let el = add(sh, upper);
            let fore = [-FOREARM * (lift - bend).sin() * 0.3, FOREARM * 0.2, FOREARM * (bend.cos()).abs()];
            (el, add(el, fore))
        } else {
            let el = add(sh, seg(UPPER_ARM, flex));
            (el, add(el, seg(FOREARM, flex + bend)))
        };
        joints.extend([sh, el, wr]);
    }
    for (side, &(flex, bend)) in legs.iter().enumerate() {
        let x = if side == 0 { HIP_HALF } else { -HIP_HALF };
        let hip = add(pelvis, [x, 0.0, 0.0]);
        let knee = add(hip, seg(THIGH, flex));
        let ankle = add(knee, seg(SHIN, flex - bend));
        joints.extend([hip, knee, ankle]);
    }
    for j in joints {
        out.extend_from_slice(&j);
    }
}

/// `frames` frames of the example motion `name` ("walk", "squat" or "wave")
/// sampled at `fps`, with the motion's natural cadence scaled by `tempo` (2.0
/// is twice as fast). Returns `(frames, 45)` row-major positions in mm.
pub fn example_motion(name: &str, frames: usize, fps: f64, tempo: f64) -> Result<Vec<f64>> {
    if frames == 0 {
        return Err(Error::param("frames", "must be at least 1"));
    }
    // Bounded so that the phase (seconds x tempo) stays where sin / cos are
    // meaningful: found by the entry-point fuzzer (fps 1e-300 gave NaN poses).
    if !(1e-3..=1e6).contains(&fps) {
        return Err(Error::param("fps", format!("must be between 0.001 and 1e6 frames per second, got {fps}")));
    }
    if !(tempo > 0.0 && tempo <= 100.0) {
        return Err(Error::param("tempo", format!("must be a number in (0, 100], got {tempo}")));
    }
    if frames as f64 / fps * tempo > 1e9 {
        return Err(Error::param("frames", format!("{frames} frames at {fps} fps and tempo {tempo} span more than 1e9 seconds of motion")));
    }
    let tau = std::f64::consts::TAU;
    let deg = std::f64::consts::PI / 180.0;
    let mut out = crate::memory::try_vec(frames.saturating_mul(45), &format!("example_motion: {frames} frames of 45 values"))?;
    for f in 0..frames {
        let t = f as f64 / fps;
        match name {
            "walk" => {
                // A gait cycle of 1.1 s.
                let ph = tau * t * tempo / 1.1;
                let leg = |p: f64| (25.0 * deg * p.sin(), (5.0 + 55.0 * (p + 1.3).sin().max(0.0)) * deg);
                let arm = |p: f64| (-20.0 * deg * p.sin(), 15.0 * deg);
                let z = THIGH + SHIN - 20.0 + 12.0 * (2.0 * ph).cos();
                pose(z, [leg(ph), leg(ph + std::f64::consts::PI)], [arm(ph), arm(ph + std::f64::consts::PI)], 0.0, &mut out);
            }
            "squat" => {
                // One squat every 2.5 s; the feet stay on the floor.
                let depth = 0.5 * (1.0 - (tau * t * tempo / 2.5).cos());
                let flex = 80.0 * deg * depth;
                let bend = 110.0 * deg * depth;
                let drop = THIGH * flex.cos() + SHIN * (flex - bend).cos();
                let arms = (70.0 * deg * depth, 10.0 * deg);
                pose(drop, [(flex, bend); 2], [arms; 2], 0.0, &mut out);
            }
            "wave" => {
                let ph = tau * t * tempo / 1.2;
                let bend = (60.0 + 35.0 * ph.sin()) * deg;
                pose(THIGH + SHIN - 20.0, [(0.0, 5.0 * deg); 2], [(0.0, 10.0 * deg), (0.0, bend)], 100.0 * deg, &mut out);
            }
            other => {
                return Err(Error::param("name", format!("unknown example motion {other:?}; choose one of {EXAMPLE_MOTIONS:?}")));
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_and_bone_lengths() {
        for name in EXAMPLE_MOTIONS {
            let m = example_motion(name, 50, 25.0, 1.0).unwrap();
            assert_eq!(m.len(), 50 * 45);
            assert!(m.iter().all(|v| v.is_finite()));
            for f in 0..50 {
                let j = |k: usize| &m[f * 45 + 3 * k..f * 45 + 3 * k + 3];
                let len = |a: usize, b: usize| crate::cost::sq_dist(j(a), j(b)).sqrt();
                assert!((len(9, 10) - THIGH).abs() < 1e-9 && (len(13, 14) - SHIN).abs() < 1e-9);
            }
        }
        assert!(example_motion("jog", 5, 25.0, 1.0).is_err());
    }
}
