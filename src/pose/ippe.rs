//! Infinitesimal Plane-based Pose Estimation (Collins & Bartoli, IJCV 2014, algorithm 1).
//!
//! A planar target's pose is read from the homography's first-order behaviour at one point: the
//! Jacobian J of the model-to-image homography at the model's centroid, and the image v of that
//! centroid. Undoing the rotation Rv that brings the optical axis onto v leaves a 2×2 matrix
//! A = B⁻¹J whose largest singular value γ is the inverse depth scale; A/γ is the top-left block of
//! the rotation, and the two completions of that block to a rotation are the two solutions of the
//! planar ambiguity. Translations then come from linear least squares over all points.

use nalgebra::{Matrix2, Matrix3, Rotation3, Vector2, Vector3};

use super::homography::fit_homography;
use super::translation_for_rotation;
use crate::geometry::MarkerToCamera;

/// The two rotations of IPPE from v (normalised image of the model origin) and the 2×2 Jacobian
/// of the homography there. The second equals the first when the view is fronto-parallel.
pub fn ippe_rotations(v: Vector2<f64>, j: Matrix2<f64>) -> Option<[Rotation3<f64>; 2]> {
    let t = v.norm();
    let rv = if t <= f64::EPSILON {
        Matrix3::identity()
    } else {
        let s = (v.norm_squared() + 1.0).sqrt();
        let cos_th = 1.0 / s;
        let sin_th = (1.0 - 1.0 / (s * s)).max(0.0).sqrt();
        let k = Matrix3::new(0.0, 0.0, v.x, 0.0, 0.0, v.y, -v.x, -v.y, 0.0) / t;
        Matrix3::identity() + k * sin_th + k * k * (1.0 - cos_th)
    };
    // B = [I₂ | −v]·Rv[:, 0..2]
    let mut b = Matrix2::zeros();
    for r in 0..2 {
        for c in 0..2 {
            b[(r, c)] = rv[(r, c)] - v[r] * rv[(2, c)];
        }
    }
    let a = b.try_inverse()? * j;
    let aat = a * a.transpose();
    let gamma = (0.5
        * (aat[(0, 0)]
            + aat[(1, 1)]
            + ((aat[(0, 0)] - aat[(1, 1)]).powi(2) + 4.0 * aat[(0, 1)].powi(2)).sqrt()))
    .sqrt();
    if !(gamma > 1e-15) {
        return None;
    }
    let r22 = a / gamma;
    let h = Matrix2::identity() - r22.transpose() * r22;
    let mut b0 = h[(0, 0)].max(0.0).sqrt();
    let mut b1 = h[(1, 1)].max(0.0).sqrt();
    if h[(0, 1)] < 0.0 {
        b1 = -b1;
    }
    let col0 = Vector3::new(r22[(0, 0)], r22[(1, 0)], b0);
    let col1 = Vector3::new(r22[(0, 1)], r22[(1, 1)], b1);
    let d = col0.cross(&col1);
    let build = |sign: f64, b0: f64, b1: f64| {
        let m = Matrix3::new(
            r22[(0, 0)],
            r22[(0, 1)],
            sign * d.x,
            r22[(1, 0)],
            r22[(1, 1)],
            sign * d.y,
            b0,
            b1,
            d.z,
        );
        // Re-orthonormalise against rounding.
        Rotation3::from_matrix_eps(&(rv * m), 1e-12, 20, Rotation3::identity())
    };
    let r1 = build(1.0, b0, b1);
    b0 = -b0;
    b1 = -b1;
    let r2 = build(-1.0, b0, b1);
    Some([r1, r2])
}

/// At most two poses (IPPE's two, or the two planar solutions), without a heap allocation;
/// iterated and indexed in order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoPoses<T: Copy> {
    /// Filled from the front.
    poses: [Option<T>; 2],
}

impl<T: Copy> Default for TwoPoses<T> {
    fn default() -> Self {
        Self { poses: [None; 2] }
    }
}

impl<T: Copy> TwoPoses<T> {
    /// Adds `pose` when there is room.
    pub fn push(&mut self, pose: T) {
        if let Some(slot) = self.poses.iter_mut().find(|p| p.is_none()) {
            *slot = Some(pose);
        }
    }

    /// The poses, in the order they were pushed.
    pub fn iter(&self) -> impl Iterator<Item = &T> {
        self.poses.iter().flatten()
    }

    /// How many there are.
    pub fn len(&self) -> usize {
        self.iter().count()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.poses[0].is_none()
    }

    /// The poses sorted by `key`, smallest first.
    pub fn sorted_by(mut self, key: impl Fn(&T) -> f64) -> Self {
        if let [Some(a), Some(b)] = self.poses {
            if key(&b) < key(&a) {
                self.poses = [Some(b), Some(a)];
            }
        }
        self
    }
}

impl<T: Copy> std::ops::Index<usize> for TwoPoses<T> {
    type Output = T;
    fn index(&self, i: usize) -> &T {
        self.poses
            .get(i)
            .and_then(Option::as_ref)
            .unwrap_or_else(|| panic!("pose {i} of {}", self.len()))
    }
}

/// Both IPPE poses from marker points on Z = 0 (`model_xy`, metres) and their undistorted
/// normalised image coordinates. Poses that put the marker behind the camera are dropped; the
/// result is empty when the homography is degenerate.
pub fn solve_ippe(
    model_xy: &[Vector2<f64>],
    normalized: &[Vector2<f64>],
) -> TwoPoses<MarkerToCamera> {
    let mut out = TwoPoses::default();
    if model_xy.len() < 4 || model_xy.len() != normalized.len() {
        return out;
    }
    let centroid = model_xy.iter().sum::<Vector2<f64>>() / model_xy.len() as f64;
    let Some(h) = fit_homography(model_xy, normalized) else {
        return out;
    };
    // The homography of the centred model: H · (p + centroid).
    let shift = Matrix3::new(1.0, 0.0, centroid.x, 0.0, 1.0, centroid.y, 0.0, 0.0, 1.0);
    let h = h * shift;
    if h[(2, 2)].abs() < 1e-12 {
        return out;
    }
    let hn = h / h[(2, 2)];
    let v = Vector2::new(hn[(0, 2)], hn[(1, 2)]);
    let j = Matrix2::new(
        hn[(0, 0)] - hn[(2, 0)] * v.x,
        hn[(0, 1)] - hn[(2, 1)] * v.x,
        hn[(1, 0)] - hn[(2, 0)] * v.y,
        hn[(1, 1)] - hn[(2, 1)] * v.y,
    );
    let Some(rotations) = ippe_rotations(v, j) else {
        return out;
    };
    for rotation in rotations {
        let Some(t) = translation_for_rotation(
            &rotation,
            model_xy.iter().map(|p| Vector3::new(p.x, p.y, 0.0)),
            normalized.iter().copied(),
        ) else {
            continue;
        };
        let pose = MarkerToCamera {
            rotation,
            translation: t,
        };
        let in_front = model_xy
            .iter()
            .all(|p| pose.apply(&Vector3::new(p.x, p.y, 0.0)).z > 0.0);
        if in_front && t.iter().all(|x| x.is_finite()) {
            out.push(pose);
        }
    }
    out
}
