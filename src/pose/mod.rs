//! Pose from 2D–3D correspondences, shared by every marker family.
//!
//! Input: [`Correspondence`]s — a marker point in metres (marker frame) and where it was seen in
//! the image (pixels, distortion included). Output: a [`PoseEstimate`] holding a
//! [`MarkerToCamera`], its RMS reprojection error in pixels and its covariance.
//!
//! Solvers:
//! - [`ippe`]: planar pose (all marker points on Z = 0) from the homography, both solutions of
//!   the planar ambiguity (Collins & Bartoli, "Infinitesimal Plane-based Pose Estimation", IJCV 2014);
//! - [`p3p`]: the minimal three-point solver (Grunert 1841, in the form of Haralick et al., "Review
//!   and analysis of solutions of the three point perspective pose estimation problem", IJCV 1994),
//!   and [`ransac`] around it for outliers;
//! - [`lm`]: Levenberg–Marquardt refinement on SE(3) with the small-rotation update of paper 004
//!   (Konomura & Hori), and the covariance from its Jacobian.
//!
//! [`solve_planar`] is what marker families normally call: IPPE, then LM on each solution, then
//! the one with the smaller reprojection error.

pub mod circle;
pub mod homography;
pub mod ippe;
pub mod isosceles;
pub mod lm;
pub mod p3p;
pub mod ransac;

use nalgebra::{Matrix6, Vector2, Vector3};

use crate::geometry::{Camera, MarkerToCamera};

pub use ippe::TwoPoses;
pub use lm::{refine_lm, refine_lm_with_prior, LmParams, NormalPrior};
pub use ransac::{solve_ransac, RansacParams};

/// A marker point and where it was seen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Correspondence {
    /// The point in the marker frame, metres.
    pub marker_m: Vector3<f64>,
    /// Its image position in pixels, lens distortion included.
    pub image_px: Vector2<f64>,
}

/// Errors from the pose solvers.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum PoseError {
    /// Too few correspondences for the solver.
    #[error("pose needs at least {needed} correspondences, got {got}")]
    TooFewPoints {
        /// Minimum for this solver.
        needed: usize,
        /// Given.
        got: usize,
    },
    /// A planar solver was given marker points off the plane Z = 0.
    #[error("planar pose needs marker points on Z = 0")]
    NotPlanar,
}

/// A solved pose with its quality.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseEstimate {
    /// The pose.
    pub marker_to_camera: MarkerToCamera,
    /// RMS distance in pixels between observed and reprojected points.
    pub reproj_err_px: f64,
    /// Covariance of the pose in the tangent space [δt (m); δω (rad)], with the update
    /// t ← t + δt, R ← exp([δω]×)·R. `None` when the Jacobian is rank deficient.
    pub covariance: Option<Matrix6<f64>>,
    /// Correspondences used in the final fit.
    pub inliers: usize,
}

/// RMS reprojection error in pixels of `pose` over `corrs`; infinite when a point falls behind
/// the camera. Zero for no points.
pub fn reprojection_rms_px(
    corrs: &[Correspondence],
    camera: &Camera,
    pose: &MarkerToCamera,
) -> f64 {
    if corrs.is_empty() {
        return 0.0;
    }
    let mut sum = 0.0;
    for c in corrs {
        match camera.project(&pose.apply(&c.marker_m)) {
            Some(uv) => sum += (uv - c.image_px).norm_squared(),
            None => return f64::INFINITY,
        }
    }
    (sum / corrs.len() as f64).sqrt()
}

/// Both planar solutions, each refined by LM, best (smallest reprojection error) first; one
/// when LM takes both to the same pose (within [`SAME_POSE_TOL`]), as it does where they start
/// close together (a marker seen nearly face-on): the families' refinement of a pose would
/// only run twice on it.
/// Marker points must lie on Z = 0 and be at least 4, not all collinear.
/// `Ok(vec![])` when the geometry is degenerate or the points cannot be undistorted.
pub fn solve_planar(
    corrs: &[Correspondence],
    camera: &Camera,
    lm_params: &LmParams,
) -> Result<TwoPoses<PoseEstimate>, PoseError> {
    if corrs.len() < 4 {
        return Err(PoseError::TooFewPoints {
            needed: 4,
            got: corrs.len(),
        });
    }
    if corrs.iter().any(|c| c.marker_m.z.abs() > 1e-12) {
        return Err(PoseError::NotPlanar);
    }
    // On the stack for the keypoint counts of the families (a frame allocates nothing), on the
    // heap beyond.
    const ON_STACK: usize = 64;
    let mut model_buf = [Vector2::zeros(); ON_STACK];
    let mut normalized_buf = [Vector2::zeros(); ON_STACK];
    let (mut model_vec, mut normalized_vec) = (Vec::new(), Vec::new());
    let (model, normalized): (&mut [Vector2<f64>], &mut [Vector2<f64>]) = if corrs.len() <= ON_STACK
    {
        (
            &mut model_buf[..corrs.len()],
            &mut normalized_buf[..corrs.len()],
        )
    } else {
        model_vec.resize(corrs.len(), Vector2::zeros());
        normalized_vec.resize(corrs.len(), Vector2::zeros());
        (&mut model_vec[..], &mut normalized_vec[..])
    };
    for (k, c) in corrs.iter().enumerate() {
        let Some(n) = camera.normalized_from_pixel(c.image_px) else {
            return Ok(TwoPoses::default());
        };
        model[k] = Vector2::new(c.marker_m.x, c.marker_m.y);
        normalized[k] = n;
    }
    let mut out = TwoPoses::default();
    for pose in ippe::solve_ippe(model, normalized).iter() {
        let refined = refine_lm(corrs, camera, pose, lm_params);
        if !out
            .iter()
            .any(|e: &PoseEstimate| same_pose(&e.marker_to_camera, &refined.marker_to_camera))
        {
            out.push(refined);
        }
    }
    Ok(out.sorted_by(|e| e.reproj_err_px))
}

/// Two poses are the same when their rotations differ by less than this many radians and their
/// translations by less than this fraction of the range (a micrometre per metre, 0.00006°:
/// far below what a pixel resolves, where LM's stopping rule leaves two runs to the same
/// minimum; the two poses of a real ambiguity are degrees apart).
pub const SAME_POSE_TOL: f64 = 1e-6;

fn same_pose(a: &MarkerToCamera, b: &MarkerToCamera) -> bool {
    a.rotation_error(b) < SAME_POSE_TOL
        && (a.translation - b.translation).norm() < SAME_POSE_TOL * a.translation.norm()
}

/// Two poses of a plane whose reprojection errors are within this factor of each other are
/// taken as the plane's two-fold ambiguity (a small or distant marker seen nearly face-on),
/// which the image alone does not settle.
pub const AMBIGUITY_RATIO: f64 = 2.0;

/// Whether `a` is a better pose of a planar marker than `b`: the smaller reprojection error;
/// but when `up` (the plane's expected normal in camera coordinates, from the vehicle's
/// attitude) is given and both errors are at most `max_err_px` and within [`AMBIGUITY_RATIO`]
/// of each other, the one whose normal (the marker's +Z) is nearer `up`.
pub fn better_planar_pose(
    a: &PoseEstimate,
    b: &PoseEstimate,
    up: Option<&Vector3<f64>>,
    max_err_px: f64,
) -> bool {
    let (ea, eb) = (a.reproj_err_px, b.reproj_err_px);
    if let Some(up) = up {
        let both_pass = ea <= max_err_px && eb <= max_err_px;
        if both_pass && ea.max(eb) <= AMBIGUITY_RATIO * ea.min(eb) {
            let normal = |e: &PoseEstimate| e.marker_to_camera.rotation * Vector3::z();
            let (da, db) = (normal(a).dot(up), normal(b).dot(up));
            if da != db {
                return da > db;
            }
        }
    }
    ea < eb
}

/// Least-squares translation for a known rotation from normalised image points:
/// for each point, (R·P + t) must be parallel to (x, y, 1). `None` when degenerate.
pub(crate) fn translation_for_rotation(
    rotation: &nalgebra::Rotation3<f64>,
    marker_m: impl Iterator<Item = Vector3<f64>>,
    normalized: impl Iterator<Item = Vector2<f64>>,
) -> Option<Vector3<f64>> {
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = Vector3::<f64>::zeros();
    for (p, n) in marker_m.zip(normalized) {
        let q = rotation * p;
        let rows = [
            (Vector3::new(1.0, 0.0, -n.x), n.x * q.z - q.x),
            (Vector3::new(0.0, 1.0, -n.y), n.y * q.z - q.y),
        ];
        for (a, b) in rows {
            ata += a * a.transpose();
            atb += a * b;
        }
    }
    ata.try_inverse().map(|inv| inv * atb)
}

#[cfg(test)]
pub(crate) mod test_support {
    use super::*;

    /// A marker-to-camera pose looking at the marker from `distance_m` with the given tilt.
    pub fn pose(
        distance_m: f64,
        tilt_deg: f64,
        yaw_deg: f64,
        offset: Vector2<f64>,
    ) -> MarkerToCamera {
        let tilt = tilt_deg.to_radians();
        let yaw = yaw_deg.to_radians();
        let position = Vector3::new(
            offset.x + distance_m * tilt.sin() * yaw.cos(),
            offset.y + distance_m * tilt.sin() * yaw.sin(),
            distance_m * tilt.cos(),
        );
        let up = Vector3::new(-yaw.sin(), yaw.cos(), 0.3);
        MarkerToCamera::look_at(&position, &Vector3::new(offset.x, offset.y, 0.0), &up).unwrap()
    }

    /// Exact correspondences of `points` under `pose`.
    pub fn project_all(
        points: &[Vector3<f64>],
        camera: &Camera,
        pose: &MarkerToCamera,
    ) -> Vec<Correspondence> {
        points
            .iter()
            .map(|p| Correspondence {
                marker_m: *p,
                image_px: camera.project(&pose.apply(p)).unwrap(),
            })
            .collect()
    }

    /// Deterministic Gaussian noise (Box–Muller on a SplitMix64 stream).
    pub fn gaussian_noise(seed: u64, n: usize, sigma: f64) -> Vec<f64> {
        let mut rng = crate::random::SplitMix64::new(seed);
        (0..n).map(|_| rng.gaussian() * sigma).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::test_support::*;
    use super::*;
    use crate::geometry::Distortion;

    fn square(h: f64) -> Vec<Vector3<f64>> {
        vec![
            Vector3::new(-h, h, 0.0),
            Vector3::new(h, h, 0.0),
            Vector3::new(h, -h, 0.0),
            Vector3::new(-h, -h, 0.0),
        ]
    }

    fn camera() -> Camera {
        Camera::from_hfov(640, 480, 70.0)
            .unwrap()
            .with_distortion(Distortion::PlumbBob {
                k1: -0.1,
                k2: 0.02,
                p1: 0.0005,
                p2: -0.0003,
                k3: 0.0,
            })
            .unwrap()
    }

    #[test]
    fn planar_recovers_exact_pose_over_a_grid() {
        let cam = camera();
        let pts = square(0.2);
        let mut worst = (0.0, String::new());
        for d in [0.8, 2.0, 5.0] {
            for tilt in [0.0, 20.0, 45.0, 60.0] {
                for yaw in [0.0, 37.0, 160.0, 280.0] {
                    let truth = pose(d, tilt, yaw, Vector2::new(0.05, -0.02));
                    let corrs = project_all(&pts, &cam, &truth);
                    let best = solve_planar(&corrs, &cam, &LmParams::default()).unwrap()[0];
                    let err = (best.marker_to_camera.translation - truth.translation).norm()
                        + best.marker_to_camera.rotation_error(&truth);
                    if err > worst.0 {
                        worst = (err, format!("d={d} tilt={tilt} yaw={yaw}"));
                    }
                }
            }
        }
        assert!(worst.0 < 1e-9, "worst error {} at {}", worst.0, worst.1);
    }

    #[test]
    fn refined_pose_is_no_worse_than_truth_under_noise() {
        let cam = camera();
        let pts: Vec<_> = (0..12)
            .map(|i| {
                let a = i as f64 * 0.7;
                Vector3::new(0.3 * a.cos() * (1.0 + 0.1 * i as f64), 0.25 * a.sin(), 0.0)
            })
            .collect();
        for trial in 0..20u64 {
            let truth = pose(3.0, 35.0, trial as f64 * 17.0, Vector2::zeros());
            let noise = gaussian_noise(trial, 2 * pts.len(), 0.5);
            let corrs: Vec<_> = project_all(&pts, &cam, &truth)
                .into_iter()
                .enumerate()
                .map(|(i, mut c)| {
                    c.image_px += Vector2::new(noise[2 * i], noise[2 * i + 1]);
                    c
                })
                .collect();
            let best = solve_planar(&corrs, &cam, &LmParams::default()).unwrap()[0];
            let truth_err = reprojection_rms_px(&corrs, &cam, &truth);
            assert!(
                best.reproj_err_px <= truth_err + 1e-12,
                "trial {trial}: refined {} > truth {truth_err}",
                best.reproj_err_px
            );
            assert!((best.marker_to_camera.translation - truth.translation).norm() < 0.05);
            let cov = best.covariance.expect("full-rank Jacobian");
            assert!((0..6).all(|i| cov[(i, i)] > 0.0));
        }
    }

    #[test]
    fn both_planar_solutions_are_found_for_a_distant_tilted_marker() {
        let cam = Camera::from_hfov(640, 480, 60.0).unwrap();
        let truth = pose(12.0, 30.0, 10.0, Vector2::zeros());
        let corrs = project_all(&square(0.25), &cam, &truth);
        let sols = solve_planar(&corrs, &cam, &LmParams::default()).unwrap();
        assert_eq!(sols.len(), 2);
        assert!(sols[0].marker_to_camera.rotation_error(&truth) < 1e-9);
        // The flipped solution: a different tilt that still fits the points to within a pixel.
        let flipped = &sols[1];
        assert!(flipped.marker_to_camera.rotation_error(&truth).to_degrees() > 20.0);
        assert!(flipped.reproj_err_px < 1.0, "{}", flipped.reproj_err_px);
        assert!(flipped.marker_to_camera.translation.z > 0.0);
    }

    #[test]
    fn two_solutions_that_refine_to_one_pose_are_one() {
        // Seen nearly face-on, IPPE's two solutions start close together and LM takes both to
        // one minimum, which then comes once; tilted (0.8 m at 45°, 12 m at 30°) they stay two.
        // Any two that come are distinct poses.
        let cam = camera();
        let pts = square(0.2);
        let mut single = 0;
        for (d, tilt) in [(0.8, 45.0), (2.0, 3.0), (5.0, 5.0), (12.0, 30.0)] {
            let truth = pose(d, tilt, 37.0, Vector2::new(0.05, -0.02));
            let corrs = project_all(&pts, &cam, &truth);
            let sols = solve_planar(&corrs, &cam, &LmParams::default()).unwrap();
            assert!(sols[0].marker_to_camera.rotation_error(&truth) < 1e-9);
            if sols.len() == 1 {
                single += 1;
            } else {
                let (a, b) = (&sols[0].marker_to_camera, &sols[1].marker_to_camera);
                assert!(!same_pose(a, b), "d={d} tilt={tilt}: the same pose twice");
            }
        }
        assert!(single > 0, "no case gave one pose");
    }

    #[test]
    fn planar_rejects_bad_input() {
        let cam = camera();
        let c = Correspondence {
            marker_m: Vector3::new(0.0, 0.0, 0.1),
            image_px: Vector2::new(1.0, 1.0),
        };
        assert_eq!(
            solve_planar(&[c; 3], &cam, &LmParams::default()),
            Err(PoseError::TooFewPoints { needed: 4, got: 3 })
        );
        assert_eq!(
            solve_planar(&[c; 4], &cam, &LmParams::default()),
            Err(PoseError::NotPlanar)
        );
        // Collinear points give no pose, not NaN.
        let line: Vec<_> = (0..4)
            .map(|i| Correspondence {
                marker_m: Vector3::new(i as f64 * 0.1, 0.0, 0.0),
                image_px: Vector2::new(100.0 + i as f64 * 10.0, 200.0),
            })
            .collect();
        let sols = solve_planar(&line, &cam, &LmParams::default()).unwrap();
        assert!(sols.iter().all(|s| s.reproj_err_px.is_finite()));
    }

    #[test]
    fn gravity_picks_between_ambiguous_planar_poses_only() {
        let estimate = |tilt_deg: f64, err: f64| PoseEstimate {
            marker_to_camera: pose(8.0, tilt_deg, 0.0, Vector2::zeros()),
            reproj_err_px: err,
            covariance: None,
            inliers: 12,
        };
        let (a, b) = (estimate(5.0, 0.30), estimate(-15.0, 0.25));
        let up_a = a.marker_to_camera.rotation * Vector3::z();
        let up_b = b.marker_to_camera.rotation * Vector3::z();
        // Without "up", or when "up" agrees: the smaller error.
        assert!(!better_planar_pose(&a, &b, None, 1.5));
        assert!(better_planar_pose(&b, &a, Some(&up_b), 1.5));
        // Errors within the ambiguity ratio: the normal nearer "up" wins either way round.
        assert!(better_planar_pose(&a, &b, Some(&up_a), 1.5));
        assert!(!better_planar_pose(&b, &a, Some(&up_a), 1.5));
        // An error more than AMBIGUITY_RATIO times the other's, or over the check: the image.
        let clear = estimate(-15.0, 0.30 / (AMBIGUITY_RATIO + 0.5));
        assert!(!better_planar_pose(&a, &clear, Some(&up_a), 1.5));
        assert!(!better_planar_pose(&a, &b, Some(&up_a), 0.28));
    }
}
