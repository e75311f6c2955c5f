//! Levenberg–Marquardt refinement of a pose on SE(3).
//!
//! Paper 004 (Konomura & Hori) minimises the reprojection error J = Σ‖uᵢ − φ(R, Xᵢ, T)‖² over
//! ξ = [t_x, t_y, t_z, ω_x, ω_y, ω_z], linearising the rotation with a small rotation
//! dR = [ω]× (their eq. 3) and updating T ← T + δT, R ← exp([ω]×)·R (eq. 4–5). We do exactly that
//! in the marker-to-camera form X_cam = R·X + t: the residual of point i is uᵢ − π(R·Xᵢ + t),
//! with π the full camera model (distortion included), and its Jacobian with respect to ξ is
//! ∂π/∂P · [I₃ | −[R·Xᵢ]×]. The damping is Marquardt's, λ·diag(JᵀJ), in
//! [`levenberg_marquardt`], the loop the calibration's bundle adjustment runs too (generic over
//! the parameters' dimension: a fixed 6 here, allocation-free).
//!
//! Covariance: Σ = σ²(JᵀJ)⁻¹ at the optimum, with σ² the residual variance SSE/(2n − 6), floored
//! at [`LmParams::min_sigma_px`]² so that exact data does not claim zero uncertainty.

use nalgebra::allocator::Allocator;
use nalgebra::{
    DefaultAllocator, Dim, Matrix2x6, Matrix3, Matrix6, OMatrix, OVector, Rotation3, Vector2,
    Vector3, Vector6,
};

use super::{reprojection_rms_px, Correspondence, PoseEstimate};
use crate::geometry::{Camera, MarkerToCamera};

/// A step that lowers the squared error by less than this fraction of it ends the refinement.
const RELATIVE_TOLERANCE: f64 = 1e-12;

/// The default floor on the pixel noise of a covariance ([`LmParams::min_sigma_px`]).
pub const DEFAULT_MIN_SIGMA_PX: f64 = 0.05;

/// Parameters of [`refine_lm`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LmParams {
    /// Most iterations (default 30); each costs one pass over the points.
    pub max_iterations: usize,
    /// Stop when the update's norm falls below this (default 1e-10, metres/radians: a tenth
    /// of a nanometre, a nanopixel at any range a camera sees).
    pub min_step: f64,
    /// Floor on the pixel noise σ used for the covariance (default 0.05 px).
    pub min_sigma_px: f64,
}

impl Default for LmParams {
    fn default() -> Self {
        Self {
            max_iterations: 30,
            min_step: 1e-10,
            min_sigma_px: DEFAULT_MIN_SIGMA_PX,
        }
    }
}

/// Where marker point `marker_m` projects under the pose X ↦ R·X + t, and the two rows of the
/// projection's Jacobian with respect to the pose update [δt; δω]: ∂π/∂P · [I₃ | −[R·X]×].
/// Written out, since every pose's refinement runs it per point and iteration: row i is the
/// projection's row Jₚᵢ, then (R·X) × Jₚᵢ (which is Jₚᵢ · (−[R·X]×)). `None` behind the
/// camera.
#[inline(always)]
fn point_rows(
    camera: &Camera,
    r: &Matrix3<f64>,
    t: &Vector3<f64>,
    marker_m: &Vector3<f64>,
) -> Option<(Vector2<f64>, [[f64; 6]; 2])> {
    let rx = r * marker_m;
    let (uv, jp) = camera.project_with_jacobian(&(rx + t))?;
    let row = |i: usize| {
        let (a, b, c) = (jp[(i, 0)], jp[(i, 1)], jp[(i, 2)]);
        [
            a,
            b,
            c,
            rx.y * c - rx.z * b,
            rx.z * a - rx.x * c,
            rx.x * b - rx.y * a,
        ]
    };
    Some((uv, [row(0), row(1)]))
}

/// [`point_rows`] under `pose`, as a matrix.
fn point_jacobian(
    camera: &Camera,
    pose: &MarkerToCamera,
    marker_m: &Vector3<f64>,
) -> Option<(Vector2<f64>, Matrix2x6<f64>)> {
    let (uv, rows) = point_rows(camera, pose.rotation.matrix(), &pose.translation, marker_m)?;
    Some((uv, Matrix2x6::from_fn(|i, k| rows[i][k])))
}

/// Sum of squared residuals, JᵀJ and Jᵀr at `pose`; `None` when a point is behind the camera.
/// JᵀJ is accumulated on its upper triangle only (21 of 36 entries), mirrored at the end.
fn linearize(
    corrs: &[Correspondence],
    camera: &Camera,
    pose: &MarkerToCamera,
) -> Option<(f64, Matrix6<f64>, Vector6<f64>)> {
    let (r, t) = (pose.rotation.matrix(), &pose.translation);
    let mut upper = [0.0; 21];
    let mut jtr = [0.0; 6];
    let mut sse = 0.0;
    for c in corrs {
        let (uv, rows) = point_rows(camera, r, t, &c.marker_m)?;
        let res = c.image_px - uv;
        sse += res.norm_squared();
        for (j, e) in rows.iter().zip([res.x, res.y]) {
            let mut k = 0;
            for a in 0..6 {
                jtr[a] += j[a] * e;
                for b in a..6 {
                    upper[k] += j[a] * j[b];
                    k += 1;
                }
            }
        }
    }
    let mut jtj = Matrix6::zeros();
    let mut k = 0;
    for a in 0..6 {
        for b in a..6 {
            jtj[(a, b)] = upper[k];
            jtj[(b, a)] = upper[k];
            k += 1;
        }
    }
    Some((sse, jtj, Vector6::from(jtr)))
}

/// The information matrix Σ⁻¹ = Σᵢ JᵢᵀJᵢ / σ² that image measurements of noise `sigma_px`
/// give about `pose` (in the tangent space of [`PoseEstimate::covariance`]), added to `info`.
/// With `normals`, measurement i is the residual along the unit image direction `normals[i]`
/// only: a point found on a curve (an edge) fixes the pose across the curve, not along it.
/// False when a point does not project or the lengths differ.
pub fn add_information(
    info: &mut Matrix6<f64>,
    corrs: &[Correspondence],
    normals: Option<&[Vector2<f64>]>,
    camera: &Camera,
    pose: &MarkerToCamera,
    sigma_px: f64,
) -> bool {
    if normals.is_some_and(|n| n.len() != corrs.len()) || !(sigma_px > 0.0) {
        return false;
    }
    let w = 1.0 / (sigma_px * sigma_px);
    for (i, c) in corrs.iter().enumerate() {
        let Some((_, j)) = point_jacobian(camera, pose, &c.marker_m) else {
            return false;
        };
        match normals {
            Some(n) => {
                let jn = n[i].transpose() * j;
                *info += jn.transpose() * jn * w;
            }
            None => *info += j.transpose() * j * w,
        }
    }
    true
}

/// The covariance of a pose solved from `corrs`: the first `n_points` are points (full image
/// residuals), the rest lie on curves of the marker (circles' edges), each counting only along
/// the curve's image normal, since a point found on an edge fixes the pose across the edge and
/// not along it. `outward(m)` is the curve's outward direction in the marker plane at marker
/// point m (for a circle of centre c, m − c). Each group's noise is its RMS residual under
/// `pose` (along the normal for the curve points), floored at `floors_px` (points, curve
/// points). `normals` is a work list. `None` when there are no curve points, a point
/// does not project, or the information is singular.
pub fn covariance_with_curve_points(
    camera: &Camera,
    corrs: &[Correspondence],
    n_points: usize,
    pose: &MarkerToCamera,
    floors_px: (f64, f64),
    outward: impl Fn(&nalgebra::Vector3<f64>) -> Option<nalgebra::Vector3<f64>>,
    normals: &mut Vec<Vector2<f64>>,
) -> Option<Matrix6<f64>> {
    if corrs.len() <= n_points {
        return None;
    }
    let (points, curve) = corrs.split_at(n_points);
    let mut point_sse = 0.0;
    for c in points {
        point_sse += (camera.project(&pose.apply(&c.marker_m))? - c.image_px).norm_squared();
    }
    normals.clear();
    let mut curve_sse = 0.0;
    for c in curve {
        let out = outward(&c.marker_m)?.try_normalize(1e-12)?;
        let q = camera.project(&pose.apply(&c.marker_m))?;
        // A step of a micrometre per metre of range along the outward direction.
        let step = 1e-6 * pose.translation.norm().max(1e-3);
        let q_out = camera.project(&pose.apply(&(c.marker_m + out * step)))?;
        let normal = (q_out - q).try_normalize(1e-12)?;
        curve_sse += normal.dot(&(c.image_px - q)).powi(2);
        normals.push(normal);
    }
    let (point_floor_px, curve_floor_px) = floors_px;
    let point_sigma = if points.is_empty() {
        point_floor_px
    } else {
        (point_sse / points.len() as f64).sqrt().max(point_floor_px)
    };
    let curve_sigma = (curve_sse / curve.len() as f64).sqrt().max(curve_floor_px);
    let mut info = Matrix6::zeros();
    let informed = add_information(&mut info, curve, Some(normals), camera, pose, curve_sigma)
        && add_information(&mut info, points, None, camera, pose, point_sigma);
    if !informed {
        return None;
    }
    info.try_inverse()
        .filter(|c| c.iter().all(|v| v.is_finite()) && (0..6).all(|i| c[(i, i)] > 0.0))
}

fn apply_update(pose: &MarkerToCamera, delta: &Vector6<f64>) -> MarkerToCamera {
    let dt = delta.fixed_rows::<3>(0).into_owned();
    let w = delta.fixed_rows::<3>(3).into_owned();
    MarkerToCamera {
        rotation: Rotation3::from_scaled_axis(w) * pose.rotation,
        translation: pose.translation + dt,
    }
}

/// The stopping rules of [`levenberg_marquardt`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LmLoop {
    /// Most iterations (a failed factorisation counts as one).
    pub max_iterations: usize,
    /// A step whose norm is under this ends the loop, not taken.
    pub min_step: f64,
    /// An accepted step that lowers the squared error by at most this fraction of it ends the
    /// loop.
    pub relative_tolerance: f64,
}

/// Where [`levenberg_marquardt`] stopped: the state, and its squared error and normal
/// equations (for a covariance).
#[derive(Clone, Debug)]
pub struct LmOutcome<S, D: Dim>
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    /// The refined state.
    pub state: S,
    /// Its sum of squared residuals.
    pub sse: f64,
    /// Its JᵀJ.
    pub normal: OMatrix<f64, D, D>,
    /// Its Jᵀr.
    pub rhs: OVector<f64, D>,
    /// Iterations run.
    pub iterations: usize,
}

/// Levenberg–Marquardt with Marquardt's damping λ·diag(JᵀJ), the one loop of the pose
/// ([`refine_lm`]) and the calibration's bundle adjustment. `evaluate` gives a state's (SSE,
/// JᵀJ, Jᵀr), r the residual the step removes, so the step δ solves (JᵀJ + λ·diag(JᵀJ))·δ = Jᵀr,
/// and `apply` moves a state by δ. λ starts at 1e-3; a step that does not raise the error is
/// taken and λ divided by 10 (down to 1e-12), any other (or a failed factorisation) multiplies
/// it by 10. The loop ends after [`LmLoop::max_iterations`], at a step under
/// [`LmLoop::min_step`], after a taken step that lowered the error by at most
/// [`LmLoop::relative_tolerance`] of it, or when λ passes 1e12. `None` when the start cannot be
/// evaluated. `D` is the parameters' dimension: fixed for the pose (no allocation), dynamic for
/// the bundle.
pub fn levenberg_marquardt<S, D>(
    start: S,
    evaluate: impl Fn(&S) -> Option<(f64, OMatrix<f64, D, D>, OVector<f64, D>)>,
    apply: impl Fn(&S, &OVector<f64, D>) -> S,
    rules: &LmLoop,
) -> Option<LmOutcome<S, D>>
where
    D: Dim,
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let (mut sse, mut normal, mut rhs) = evaluate(&start)?;
    let mut state = start;
    let mut lambda = 1e-3;
    let mut iterations = 0;
    while iterations < rules.max_iterations {
        iterations += 1;
        let mut damped = normal.clone();
        for i in 0..normal.nrows() {
            damped[(i, i)] += lambda * normal[(i, i)].max(1e-12);
        }
        let Some(delta) = damped.cholesky().map(|c| c.solve(&rhs)) else {
            lambda *= 10.0;
            continue;
        };
        if delta.norm() < rules.min_step {
            // Converged: a step this small changes nothing measurable (whether or not it would
            // lower the error, which at this point is rounding).
            break;
        }
        let candidate = apply(&state, &delta);
        match evaluate(&candidate) {
            Some((new_sse, new_normal, new_rhs)) if new_sse <= sse => {
                let converged = sse - new_sse <= rules.relative_tolerance * sse;
                state = candidate;
                sse = new_sse;
                normal = new_normal;
                rhs = new_rhs;
                lambda = (lambda * 0.1).max(1e-12);
                if converged {
                    break;
                }
            }
            _ => {
                lambda *= 10.0;
                if lambda > 1e12 {
                    break;
                }
            }
        }
    }
    Some(LmOutcome {
        state,
        sse,
        normal,
        rhs,
        iterations,
    })
}

/// A soft prior on a level marker's normal: the marker's +Z in camera coordinates should be
/// `up_camera` (from the vehicle's attitude and the camera's mount), within `sigma_rad`. Far
/// or small, a plane's tilt is nearly invisible to the image (a tilt δθ moves four points
/// 0.46 m apart, 5 m away, by about f·(0.23 m)²/Z²·δθ: 0.02 px a degree at f = 500 px), while
/// an autopilot knows its roll and pitch to a fraction of a degree; the prior lets each
/// source fix what it sees (the image the yaw and the position, the attitude the tilt), as a
/// MAP estimate with both noises.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NormalPrior {
    /// The expected normal, a unit vector in camera coordinates.
    pub up_camera: Vector3<f64>,
    /// Its uncertainty, radians.
    pub sigma_rad: f64,
    /// The image points' noise, pixels (the prior's weight is `sigma_px / sigma_rad` pixels a
    /// radian).
    pub sigma_px: f64,
}

impl NormalPrior {
    /// The prior's weight, pixels a radian.
    fn weight(&self) -> f64 {
        self.sigma_px / self.sigma_rad.max(1e-9)
    }

    /// Its share of the squared error at `pose`, px².
    pub fn cost(&self, pose: &MarkerToCamera) -> f64 {
        let n = pose.rotation * Vector3::z();
        (self.weight() * (self.up_camera - n)).norm_squared()
    }

    /// Adds its residual and rows to (SSE, JᵀJ, Jᵀr): the residual w·(u − n) with n = R·ẑ,
    /// whose Jacobian under R ← exp([ω]×)·R is w·[0 | −[n]×].
    fn add_to(&self, pose: &MarkerToCamera, lin: &mut (f64, Matrix6<f64>, Vector6<f64>)) {
        let w = self.weight();
        let n = pose.rotation * Vector3::z();
        let res = w * (self.up_camera - n);
        let j = -w * crate::geometry::skew(&n);
        lin.0 += res.norm_squared();
        let jtj = j.transpose() * j;
        let jtr = j.transpose() * res;
        for a in 0..3 {
            lin.2[3 + a] += jtr[a];
            for b in 0..3 {
                lin.1[(3 + a, 3 + b)] += jtj[(a, b)];
            }
        }
    }
}

/// Refines `initial` to a local minimum of the pixel reprojection error over `corrs`.
/// Never returns a pose worse than `initial`. With fewer than 3 points the pose is returned
/// unrefined, without covariance.
pub fn refine_lm(
    corrs: &[Correspondence],
    camera: &Camera,
    initial: &MarkerToCamera,
    params: &LmParams,
) -> PoseEstimate {
    refine_lm_with_prior(corrs, camera, initial, params, None)
}

/// [`refine_lm`] with, when given, a [`NormalPrior`] on the marker's normal added to the
/// squared error (its two degrees of freedom count as two measurements in the covariance's
/// noise estimate). The estimate's `reproj_err_px` stays the image points' RMS alone.
pub fn refine_lm_with_prior(
    corrs: &[Correspondence],
    camera: &Camera,
    initial: &MarkerToCamera,
    params: &LmParams,
    prior: Option<&NormalPrior>,
) -> PoseEstimate {
    let unrefined = |pose: MarkerToCamera| PoseEstimate {
        marker_to_camera: pose,
        reproj_err_px: reprojection_rms_px(corrs, camera, &pose),
        covariance: None,
        inliers: corrs.len(),
    };
    if corrs.len() < 3 {
        return unrefined(*initial);
    }
    let rules = LmLoop {
        max_iterations: params.max_iterations,
        min_step: params.min_step,
        relative_tolerance: RELATIVE_TOLERANCE,
    };
    let evaluate = |pose: &MarkerToCamera| {
        let mut lin = linearize(corrs, camera, pose)?;
        if let Some(p) = prior {
            p.add_to(pose, &mut lin);
        }
        Some(lin)
    };
    let Some(out) = levenberg_marquardt(*initial, evaluate, apply_update, &rules) else {
        return unrefined(*initial);
    };
    let (pose, sse, jtj) = (out.state, out.sse, out.normal);
    let prior_rows = if prior.is_some() { 2 } else { 0 };
    let dof = 2 * corrs.len() as i64 + prior_rows - 6;
    let sigma2 = if dof > 0 { sse / dof as f64 } else { 0.0 };
    let sigma2 = sigma2.max(params.min_sigma_px * params.min_sigma_px);
    let covariance = jtj
        .try_inverse()
        .map(|inv| inv * sigma2)
        .filter(|c| c.iter().all(|v| v.is_finite()) && (0..6).all(|i| c[(i, i)] > 0.0));
    let reproj_err_px = match prior {
        None => (sse / corrs.len() as f64).sqrt(),
        Some(_) => reprojection_rms_px(corrs, camera, &pose),
    };
    PoseEstimate {
        marker_to_camera: pose,
        reproj_err_px,
        covariance,
        inliers: corrs.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::skew;
    use crate::pose::test_support::*;
    use nalgebra::{Vector2, Vector3};

    #[test]
    fn converges_from_a_perturbed_start() {
        let cam = Camera::from_hfov(1280, 720, 94.0).unwrap();
        let pts: Vec<_> = [
            (-0.3, 0.3, 0.0),
            (0.3, 0.3, 0.1),
            (0.3, -0.3, 0.0),
            (-0.3, -0.3, -0.05),
            (0.0, 0.1, 0.2),
        ]
        .iter()
        .map(|&(x, y, z)| Vector3::new(x, y, z))
        .collect();
        let truth = pose(4.0, 25.0, 70.0, Vector2::new(0.2, 0.1));
        let corrs = project_all(&pts, &cam, &truth);
        let start = MarkerToCamera {
            rotation: Rotation3::from_scaled_axis(Vector3::new(0.05, -0.04, 0.08)) * truth.rotation,
            translation: truth.translation + Vector3::new(0.2, -0.1, 0.5),
        };
        let est = refine_lm(&corrs, &cam, &start, &LmParams::default());
        assert!((est.marker_to_camera.translation - truth.translation).norm() < 1e-9);
        assert!(est.marker_to_camera.rotation_error(&truth) < 1e-9);
        assert!(est.reproj_err_px < 1e-9);
    }

    #[test]
    fn information_matches_the_refinements_covariance() {
        // The same points and noise: the information's inverse is LM's covariance; counted
        // along one image direction per point, a point gives less of it.
        let cam = Camera::from_hfov(640, 480, 60.0).unwrap();
        let pts: Vec<_> = [
            (-0.3, 0.3),
            (0.3, 0.3),
            (0.3, -0.3),
            (-0.3, -0.3),
            (0.1, 0.0),
        ]
        .iter()
        .map(|&(x, y)| Vector3::new(x, y, 0.0))
        .collect();
        let truth = pose(3.0, 20.0, 30.0, Vector2::new(0.1, -0.1));
        let corrs = project_all(&pts, &cam, &truth);
        let params = LmParams::default();
        let est = refine_lm(&corrs, &cam, &truth, &params);
        let mut info = Matrix6::zeros();
        assert!(add_information(
            &mut info,
            &corrs,
            None,
            &cam,
            &truth,
            params.min_sigma_px
        ));
        let cov = info.try_inverse().unwrap();
        let lm = est.covariance.unwrap();
        assert!((cov - lm).norm() < 1e-9 * lm.norm(), "{cov} vs {lm}");
        let mut along = Matrix6::zeros();
        let dirs = vec![Vector2::new(0.6, 0.8); corrs.len()];
        assert!(add_information(
            &mut along,
            &corrs,
            Some(&dirs),
            &cam,
            &truth,
            0.05
        ));
        assert!(along.trace() < info.trace());
        assert!(!add_information(
            &mut along,
            &corrs,
            Some(&dirs[1..]),
            &cam,
            &truth,
            0.05
        ));
    }

    #[test]
    fn points_on_a_circle_count_across_it_only() {
        // Four corners and 32 points of a circle round the marker's origin, each paired with
        // its own circle point: counted in full (the solver's covariance) the circle's points
        // pin the turn about the normal; counted across the circle they leave it to the
        // corners, and tell about the rest at most what the full residuals do.
        let cam = Camera::from_hfov(640, 480, 60.0).unwrap();
        let mut pts: Vec<_> = [(-0.1, 0.1), (0.1, 0.1), (0.1, -0.1), (-0.1, -0.1)]
            .iter()
            .map(|&(x, y)| Vector3::new(x, y, 0.0))
            .collect();
        pts.extend((0..32).map(|k| {
            let t = std::f64::consts::TAU * k as f64 / 32.0;
            Vector3::new(0.4 * t.cos(), 0.4 * t.sin(), 0.0)
        }));
        let truth = pose(4.0, 15.0, 30.0, Vector2::new(0.05, 0.0));
        let corrs = project_all(&pts, &cam, &truth);
        let full = refine_lm(&corrs, &cam, &truth, &LmParams::default())
            .covariance
            .unwrap();
        let mut normals = Vec::new();
        let curve = covariance_with_curve_points(
            &cam,
            &corrs,
            4,
            &truth,
            (0.05, 0.05),
            |m| Some(*m),
            &mut normals,
        )
        .unwrap();
        assert_eq!(normals.len(), 32);
        let n = truth.rotation * Vector3::z();
        let about_normal =
            |c: &Matrix6<f64>| (n.transpose() * c.fixed_view::<3, 3>(3, 3) * n)[(0, 0)];
        assert!(about_normal(&curve) > 4.0 * about_normal(&full));
        for i in 0..3 {
            assert!(curve[(i, i)] >= full[(i, i)] * (1.0 - 1e-9));
        }
        // Nothing on a curve: no such covariance.
        assert!(covariance_with_curve_points(
            &cam,
            &corrs[..4],
            4,
            &truth,
            (0.05, 0.05),
            |m| Some(*m),
            &mut normals
        )
        .is_none());
    }

    #[test]
    fn covariance_grows_with_distance() {
        let cam = Camera::from_hfov(640, 480, 60.0).unwrap();
        let pts: Vec<_> = [(-0.3, 0.3), (0.3, 0.3), (0.3, -0.3), (-0.3, -0.3)]
            .iter()
            .map(|&(x, y)| Vector3::new(x, y, 0.0))
            .collect();
        let depth_var = |d: f64| {
            let truth = pose(d, 10.0, 0.0, Vector2::zeros());
            let corrs = project_all(&pts, &cam, &truth);
            refine_lm(&corrs, &cam, &truth, &LmParams::default())
                .covariance
                .unwrap()[(2, 2)]
        };
        assert!(depth_var(8.0) > 10.0 * depth_var(2.0));
    }

    proptest::proptest! {
        /// The written-out linearisation is the matrix one: J = ∂π/∂P · [I | −[R·X]×] per
        /// point, JᵀJ and Jᵀr summed, through both lens models.
        #[test]
        fn linearize_matches_the_point_jacobians(
            d in 1.0f64..10.0,
            tilt in 0.0f64..60.0,
            yaw in -180.0f64..180.0,
            noise_seed in 0u64..1000,
            fisheye in proptest::bool::ANY,
        ) {
            let cam = if fisheye {
                crate::geometry::camera::tests::fisheye_camera()
            } else {
                crate::geometry::camera::tests::plumb_bob_camera()
            };
            let corners = [(-0.3, 0.3, 0.0), (0.3, 0.3, 0.1), (0.3, -0.3, 0.0), (-0.2, -0.3, 0.0)];
            let pts: Vec<_> = corners
                .iter()
                .map(|&(x, y, z)| Vector3::new(x, y, z))
                .collect();
            let truth = pose(d, tilt, yaw, Vector2::new(0.1, -0.05));
            let mut corrs = project_all(&pts, &cam, &truth);
            let noise = gaussian_noise(noise_seed, 2 * corrs.len(), 2.0);
            for (c, n) in corrs.iter_mut().zip(noise.chunks(2)) {
                c.image_px += Vector2::new(n[0], n[1]);
            }
            let (sse, jtj, jtr) = linearize(&corrs, &cam, &truth).unwrap();
            let (mut sse_ref, mut jtj_ref, mut jtr_ref) = (0.0, Matrix6::zeros(), Vector6::zeros());
            for c in &corrs {
                // The definition: J = ∂π/∂P · [I₃ | −[R·X]×].
                let rx = truth.rotation * c.marker_m;
                let (uv, jp) = cam.project_with_jacobian(&(rx + truth.translation)).unwrap();
                let mut dp = nalgebra::Matrix3x6::zeros();
                dp.fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&nalgebra::Matrix3::identity());
                dp.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(&rx)));
                let j = jp * dp;
                let r = c.image_px - uv;
                sse_ref += r.norm_squared();
                jtj_ref += j.transpose() * j;
                jtr_ref += j.transpose() * r;
            }
            let scale = jtj_ref.amax();
            proptest::prop_assert!((sse - sse_ref).abs() <= 1e-9 * sse_ref.max(1.0));
            proptest::prop_assert!((jtj - jtj_ref).amax() <= 1e-12 * scale);
            proptest::prop_assert!((jtr - jtr_ref).amax() <= 1e-9 * jtr_ref.amax().max(1.0));
        }
    }

    /// Four coplanar points 0.38 m across, 8 m under a 640-pixel camera, with 0.3 px noise.
    fn far_pattern(seed: u64) -> (Camera, MarkerToCamera, Vec<Correspondence>) {
        let cam = Camera::from_hfov(640, 480, 70.0).unwrap();
        let pts: Vec<_> = [(-0.19, -0.08), (0.0, 0.16), (0.19, -0.08), (0.06, 0.0)]
            .iter()
            .map(|&(x, y)| Vector3::new(x, y, 0.0))
            .collect();
        let truth = pose(8.0, 5.0, 40.0, Vector2::new(0.3, -0.2));
        let mut corrs = project_all(&pts, &cam, &truth);
        let noise = gaussian_noise(seed, 2 * corrs.len(), 0.3);
        for (c, n) in corrs.iter_mut().zip(noise.chunks(2)) {
            c.image_px += Vector2::new(n[0], n[1]);
        }
        (cam, truth, corrs)
    }

    #[test]
    fn a_normal_prior_fixes_the_tilt_the_image_barely_shows() {
        // Far away the image's tilt is noise; with the true "up" (within 1 degree) LM keeps
        // the tilt near it, and the points still fix the yaw and the position.
        let (mut without, mut with) = (Vec::new(), Vec::new());
        for seed in 0..20 {
            let (cam, truth, corrs) = far_pattern(seed);
            let prior = NormalPrior {
                up_camera: truth.rotation * Vector3::z(),
                sigma_rad: 1f64.to_radians(),
                sigma_px: 0.3,
            };
            let params = LmParams::default();
            let free = refine_lm(&corrs, &cam, &truth, &params);
            let held = refine_lm_with_prior(&corrs, &cam, &truth, &params, Some(&prior));
            // The tilt: the angle between the estimate's normal and the true one.
            let tilt = |e: &PoseEstimate| {
                let n = e.marker_to_camera.rotation * Vector3::z();
                n.angle(&(truth.rotation * Vector3::z())).to_degrees()
            };
            without.push(tilt(&free));
            with.push(tilt(&held));
            let off = (held.marker_to_camera.translation - truth.translation).norm();
            assert!(off < 0.3, "seed {seed}: position off by {off} m at 8 m");
            assert!(held.covariance.is_some());
            // The error reported is the points' alone.
            let rms = reprojection_rms_px(&corrs, &cam, &held.marker_to_camera);
            assert!((held.reproj_err_px - rms).abs() < 1e-12);
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (free, held) = (median(&mut without), median(&mut with));
        eprintln!("tilt medians: free {free} deg, with the prior {held} deg");
        assert!(held < 0.5, "tilt median with the prior {held} deg");
        assert!(free > 3.0 * held, "without {free} deg, with {held} deg");
    }

    #[test]
    fn a_normal_prior_agreeing_with_exact_points_changes_nothing() {
        let (cam, truth, mut corrs) = far_pattern(0);
        corrs = project_all(
            &corrs.iter().map(|c| c.marker_m).collect::<Vec<_>>(),
            &cam,
            &truth,
        );
        let prior = NormalPrior {
            up_camera: truth.rotation * Vector3::z(),
            sigma_rad: 0.01,
            sigma_px: 0.3,
        };
        let start = MarkerToCamera {
            rotation: Rotation3::from_scaled_axis(Vector3::new(0.02, -0.03, 0.05)) * truth.rotation,
            translation: truth.translation + Vector3::new(0.1, 0.05, -0.3),
        };
        let est = refine_lm_with_prior(&corrs, &cam, &start, &LmParams::default(), Some(&prior));
        assert!(est.marker_to_camera.rotation_error(&truth) < 1e-8);
        assert!((est.marker_to_camera.translation - truth.translation).norm() < 1e-8);
        assert!(prior.cost(&est.marker_to_camera) < 1e-12);
    }

    #[test]
    fn a_normal_priors_rows_are_its_residuals_derivative() {
        // Numerically: moving R by exp([ω]×) changes w·(u − R·ẑ) by J·ω to first order.
        let truth = pose(3.0, 20.0, 30.0, Vector2::new(0.1, -0.1));
        let prior = NormalPrior {
            up_camera: Vector3::new(0.1, -0.2, 1.0).normalize(),
            sigma_rad: 0.05,
            sigma_px: 0.5,
        };
        let mut lin = (0.0, Matrix6::zeros(), Vector6::zeros());
        prior.add_to(&truth, &mut lin);
        let w = prior.weight();
        let res = |p: &MarkerToCamera| w * (prior.up_camera - p.rotation * Vector3::z());
        let r0 = res(&truth);
        assert!((lin.0 - r0.norm_squared()).abs() < 1e-12);
        let h = 1e-6;
        let mut j = nalgebra::Matrix3x6::zeros();
        for k in 0..6 {
            let mut d = Vector6::zeros();
            d[k] = h;
            // The residual's Jacobian is minus the prediction's.
            j.set_column(k, &(-(res(&apply_update(&truth, &d)) - r0) / h));
        }
        assert!((j.transpose() * j - lin.1).amax() < 1e-3 * lin.1.amax());
        assert!((j.transpose() * r0 - lin.2).amax() < 1e-3 * lin.2.amax().max(1.0));
    }
}
