//! Simulated "noisy ground truth" measurements of a pose seen by a camera.
//!
//! The original drew OpenPose and LiftNet errors from per-joint statistics it never
//! released. Here both are isotropic Gaussians with documented defaults, and both are
//! parameters:
//! * 2D detections: projection of the true joints + `N(0, pixel_std^2)` per coordinate;
//!   default 2.5 px, about 2 % of the ~125 px image height of a person 7 m from the
//!   512 px focal-length camera: an assumption (the original's statistics are
//!   unreleased), to be varied with `pixel_std`;
//! * lifted 3D: root-relative true pose + `N(0, lift_std^2)` per coordinate; default
//!   0.055 m, so the mean per-joint error is `0.055 * 2 sqrt(2/pi) = 88 mm`, the H3.6M
//!   MPJPE published for LiftNet (Tome et al., "Lifting from the Deep", CVPR 2017).
//!
//! A *biased* noise, as the thesis' (per-joint means as well as standard deviations), is
//! available through [`NoiseModel::with_random_bias`]: each joint gets a fixed mean error,
//! in pixels for the detections and in the **camera frame** for the lift (a network errs
//! in its own view: x right, y down, z forward), drawn once per run. Such an error does not
//! average out over the frames of one viewpoint, only over different viewpoints. Both means
//! are zero by default.

use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

use crate::camera::Camera;
use crate::energy::View;
use crate::skeleton::{Pose, JOINTS, ROOT};
use crate::{Error, Result};

/// Measurement noise: per coordinate `mean + N(0, std^2)`, the means per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseModel {
    /// Standard deviation of each 2D coordinate (px).
    pub pixel_std: f64,
    /// Standard deviation of each lifted 3D coordinate (m).
    pub lift_std: f64,
    /// Mean error of each joint's detection (px, image u / v); zero by default.
    pub pixel_mean: [[f64; 2]; JOINTS],
    /// Mean error of each joint's lifted position in the camera frame (m; x right, y down,
    /// z forward); zero by default, and always zero for the root.
    pub lift_mean: [[f64; 3]; JOINTS],
}

impl Default for NoiseModel {
    fn default() -> Self {
        NoiseModel { pixel_std: 2.5, lift_std: 0.055, ..NoiseModel::NONE }
    }
}

impl NoiseModel {
    /// No noise at all.
    pub const NONE: NoiseModel =
        NoiseModel { pixel_std: 0.0, lift_std: 0.0, pixel_mean: [[0.0; 2]; JOINTS], lift_mean: [[0.0; 3]; JOINTS] };

    /// This model with per-joint mean errors drawn once from `N(0, pixel_bias^2)` (px, per
    /// image coordinate) and `N(0, lift_bias^2)` (m, per camera-frame coordinate; none for
    /// the root), from their own stream seeded by `seed` (so the zero-mean draws of a run
    /// do not change). The thesis used the real networks' per-joint means, which were never
    /// released; this draws a pattern of the same kind at a chosen magnitude.
    pub fn with_random_bias(mut self, pixel_bias: f64, lift_bias: f64, seed: u64) -> Result<NoiseModel> {
        Self::check_bias(pixel_bias, lift_bias)?;
        use rand::SeedableRng;
        let mut rng = StdRng::seed_from_u64(seed ^ 0x6269_6173_6564_6e6f); // "biasedno"
        let (p, l) = (normal(pixel_bias), normal(lift_bias));
        for j in 0..JOINTS {
            self.pixel_mean[j] = [p.sample(&mut rng), p.sample(&mut rng)];
            let m = [l.sample(&mut rng), l.sample(&mut rng), l.sample(&mut rng)];
            self.lift_mean[j] = if j == ROOT { [0.0; 3] } else { m };
        }
        Ok(self)
    }

    /// The check of [`NoiseModel::with_random_bias`]'s magnitudes, without drawing anything.
    pub fn check_bias(pixel_bias: f64, lift_bias: f64) -> Result<()> {
        if !(pixel_bias >= 0.0 && pixel_bias.is_finite() && lift_bias >= 0.0 && lift_bias.is_finite()) {
            return Err(Error::param("noise", format!("bias magnitudes must be finite and >= 0, got {pixel_bias} px, {lift_bias} m")));
        }
        Ok(())
    }

    /// Whether any joint has a non-zero mean error.
    pub fn is_biased(&self) -> bool {
        self.pixel_mean.iter().flatten().chain(self.lift_mean.iter().flatten()).any(|&v| v != 0.0)
    }

    pub fn validate(&self) -> Result<()> {
        if !(self.pixel_std >= 0.0 && self.pixel_std.is_finite() && self.lift_std >= 0.0 && self.lift_std.is_finite()) {
            return Err(Error::param("noise", format!("standard deviations must be finite and >= 0, got {self:?}")));
        }
        if self.pixel_mean.iter().flatten().chain(self.lift_mean.iter().flatten()).any(|v| !v.is_finite()) {
            return Err(Error::param("noise", "per-joint means must be finite"));
        }
        if self.lift_mean[ROOT] != [0.0; 3] {
            return Err(Error::param("noise", "the lift is root-relative: the root's lift mean must be zero"));
        }
        Ok(())
    }
}

fn normal(std: f64) -> Normal<f64> {
    Normal::new(0.0, std).expect("validated std")
}

/// 2D detections of `pose` by `camera`; an error when a joint is behind the camera.
pub fn detect(pose: &Pose, camera: &Camera, noise: &NoiseModel, rng: &mut StdRng) -> Result<View> {
    noise.validate()?;
    let n = normal(noise.pixel_std);
    let mut kp = [[0.0; 2]; JOINTS];
    for j in 0..JOINTS {
        let uv = camera.project(&pose[j])?;
        let m = noise.pixel_mean[j];
        kp[j] = [uv[0] + m[0] + n.sample(rng), uv[1] + m[1] + n.sample(rng)];
    }
    Ok(View { camera: *camera, keypoints: kp })
}

/// A lifted root-relative pose (world axes) as a network looking through `camera` would
/// give it: the true one plus each joint's camera-frame mean error (turned into world
/// axes) plus zero-mean noise; the root stays at the origin.
pub fn lift(pose: &Pose, camera: &Camera, noise: &NoiseModel, rng: &mut StdRng) -> Result<Pose> {
    noise.validate()?;
    let n = normal(noise.lift_std);
    let root = pose[ROOT];
    let mut out = [[0.0; 3]; JOINTS];
    for j in 0..JOINTS {
        // x_cam = R (x_world - c), so a camera-frame offset m is R^T m in the world.
        let bias = camera.r.transpose() * nalgebra::Vector3::from(noise.lift_mean[j]);
        for k in 0..3 {
            out[j][k] = pose[j][k] - root[k] + if j == ROOT { 0.0 } else { bias[k] + n.sample(rng) };
        }
    }
    Ok(out)
}
