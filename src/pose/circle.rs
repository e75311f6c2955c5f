//! Pose of a circle of known radius from its image conic (paper 002, section 4.3.3, eq. 5–8,
//! after Chen, Wu & Wada 2004 and Kanatani): five degrees of freedom — the centre and the
//! plane's normal — with two solutions; the yaw about the normal needs something else (the
//! helipad's "H").
//!
//! The conic is given on normalised image coordinates (x, y, 1) (lens distortion removed, focal
//! length 1), so paper 002's eq. 6 is the conic matrix itself. Scaled so that its signature is
//! (2, 1), with eigenvalues λ3 < 0 < λ1 ≤ λ2 and unit eigenvectors u2, u3,
//!   n = S1·√((λ2−λ1)/(λ2−λ3))·u2 + S2·√((λ1−λ3)/(λ2−λ3))·u3,
//!   C = z0·(S1·(λ3/λ1)·√((λ2−λ1)/(λ2−λ3))·u2 + S2·(λ2/λ1)·√((λ1−λ3)/(λ2−λ3))·u3),
//!   z0 = S3·λ1·r/√(−λ2·λ3).
//! Of the eight sign choices, the centre in front of the camera (C_z > 0) and the normal facing
//! it (n·C < 0) leave two; [`choose_by_gravity`] picks the one whose normal is closer to a
//! known "up" direction (paper 002 uses the IMU's gravity), otherwise both are returned.

use nalgebra::{Matrix3, Rotation3, SymmetricEigen, Vector2, Vector3};

use crate::geometry::MarkerToCamera;

/// One solution: the circle's centre and unit normal in camera coordinates (the normal points
/// toward the camera, out of the printed side).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CirclePose {
    /// Centre, metres.
    pub center: Vector3<f64>,
    /// Unit normal.
    pub normal: Vector3<f64>,
}

/// At most two [`CirclePose`]s, held without allocating (the solver runs per frame); reads as a
/// slice.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CirclePoses {
    poses: [CirclePose; 2],
    len: usize,
}

impl CirclePoses {
    fn push(&mut self, p: CirclePose) {
        if self.len < 2 {
            self.poses[self.len] = p;
            self.len += 1;
        }
    }
}

impl std::ops::Deref for CirclePoses {
    type Target = [CirclePose];
    fn deref(&self) -> &[CirclePose] {
        &self.poses[..self.len]
    }
}

/// Both poses of a circle of radius `radius_m` whose image is `conic` (on normalised
/// coordinates); empty when the conic is not a real ellipse (wrong signature) or the radius is
/// not positive. When the circle is seen face-on the two solutions coincide and one is given.
pub fn circle_poses(conic: &Matrix3<f64>, radius_m: f64) -> CirclePoses {
    let mut out = CirclePoses::default();
    if !(radius_m > 0.0 && radius_m.is_finite()) || conic.iter().any(|v| !v.is_finite()) {
        return out;
    }
    let sym = (conic + conic.transpose()) * 0.5;
    let scale = sym.abs().max();
    if scale <= 0.0 {
        return out;
    }
    let eig = SymmetricEigen::new(sym / scale);
    let mut pairs: [(f64, Vector3<f64>); 3] =
        std::array::from_fn(|i| (eig.eigenvalues[i], eig.eigenvectors.column(i).into_owned()));
    // Signature (2, 1): two positive eigenvalues and one negative; flip the sign otherwise.
    let positive = pairs.iter().filter(|(l, _)| *l > 0.0).count();
    if positive == 1 {
        for p in &mut pairs {
            p.0 = -p.0;
        }
    } else if positive != 2 {
        return out;
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (l3, u3) = pairs[0];
    let (l1, l2, u2) = (pairs[1].0, pairs[2].0, pairs[2].1);
    if !(l3 < 0.0 && l1 > 0.0 && l2 >= l1) {
        return out;
    }
    let a = ((l2 - l1) / (l2 - l3)).max(0.0).sqrt();
    let b = ((l1 - l3) / (l2 - l3)).max(0.0).sqrt();
    let z0 = l1 * radius_m / (-l2 * l3).sqrt();
    for s1 in [1.0, -1.0] {
        for s2 in [1.0, -1.0] {
            for s3 in [1.0, -1.0] {
                let normal = u2 * (s1 * a) + u3 * (s2 * b);
                let center = (u2 * (s1 * (l3 / l1) * a) + u3 * (s2 * (l2 / l1) * b)) * (s3 * z0);
                if center.z > 0.0 && normal.dot(&center) < 0.0 {
                    let n = normal.normalize();
                    // Face-on: a = 0 and both sign choices of S1 give the same solution.
                    if !out
                        .iter()
                        .any(|p: &CirclePose| (p.center - center).norm() < 1e-9 * z0.abs())
                    {
                        out.push(CirclePose { center, normal: n });
                    }
                }
            }
        }
    }
    out
}

/// The solution whose normal is closest to `up` (the marker plane's normal expected from the
/// vehicle's attitude, in camera coordinates).
pub fn choose_by_gravity(poses: &[CirclePose], up: &Vector3<f64>) -> Option<CirclePose> {
    poses
        .iter()
        .copied()
        .max_by(|a, b| a.normal.dot(up).total_cmp(&b.normal.dot(up)))
}

/// The full pose of a circle-centred marker from a [`CirclePose`] and the image of one more
/// point on the marker's +X axis (normalised coordinates): that point's ray meets the plane,
/// and the marker's X axis points from the centre to it. `None` when the ray misses the plane
/// in front of the camera or lands on the centre.
pub fn pose_with_axis(circle: &CirclePose, x_axis_point: &Vector2<f64>) -> Option<MarkerToCamera> {
    let ray = Vector3::new(x_axis_point.x, x_axis_point.y, 1.0);
    let denom = circle.normal.dot(&ray);
    if denom.abs() < 1e-12 {
        return None;
    }
    let s = circle.normal.dot(&circle.center) / denom;
    if s <= 0.0 {
        return None;
    }
    let x = ray * s - circle.center;
    let x = x - circle.normal * circle.normal.dot(&x);
    if x.norm() < 1e-12 {
        return None;
    }
    let x = x.normalize();
    let z = circle.normal;
    let y = z.cross(&x);
    let m = Matrix3::from_columns(&[x, y, z]);
    Some(MarkerToCamera {
        rotation: Rotation3::from_matrix_unchecked(m),
        translation: circle.center,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::transform::rotation_from_rpy;
    use proptest::prelude::*;

    /// The image conic (normalised coordinates) of a circle of radius r centred at the origin
    /// of the marker plane Z = 0, seen from `pose`: with H = [r1 r2 t], Q = H⁻ᵀ·diag(1, 1, −r²)·H⁻¹.
    fn image_conic(pose: &MarkerToCamera, r: f64) -> Matrix3<f64> {
        let rm = pose.rotation.matrix();
        let h = Matrix3::from_columns(&[
            rm.column(0).into_owned(),
            rm.column(1).into_owned(),
            pose.translation,
        ]);
        let hi = h.try_inverse().unwrap();
        hi.transpose() * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -r * r)) * hi
    }

    proptest! {
        #[test]
        fn one_solution_is_the_true_pose(
            roll in -0.8f64..0.8, pitch in -0.8f64..0.8, yaw in -3.0f64..3.0,
            x in -1.0f64..1.0, y in -1.0f64..1.0, z in 1.0f64..12.0, r in 0.05f64..1.0,
            scale in prop_oneof![Just(1.0), Just(-3.0), Just(1e-4)],
        ) {
            // A camera looking down at the marker: marker +Z toward the camera.
            let rot = rotation_from_rpy(std::f64::consts::PI + roll, pitch, yaw);
            let pose = MarkerToCamera { rotation: rot, translation: Vector3::new(x, y, z) };
            let n_true = rot * Vector3::z();
            prop_assume!(n_true.dot(&pose.translation) < -0.05 * z);
            let sols = circle_poses(&(image_conic(&pose, r) * scale), r);
            prop_assert!(!sols.is_empty() && sols.len() <= 2, "{} solutions", sols.len());
            let best = sols
                .iter()
                .min_by(|a, b| (a.center - pose.translation).norm()
                    .total_cmp(&(b.center - pose.translation).norm()))
                .unwrap();
            prop_assert!((best.center - pose.translation).norm() < 1e-6 * z);
            prop_assert!((best.normal - n_true).norm() < 1e-6);
            // Gravity picks it when "up" is the true normal.
            let g = choose_by_gravity(&sols, &n_true).unwrap();
            prop_assert!((g.normal - n_true).norm() < 1e-6);
            // With the image of a point on the marker's X axis the full pose comes back.
            let px = pose.apply(&Vector3::new(0.3, 0.0, 0.0));
            let full = pose_with_axis(best, &Vector2::new(px.x / px.z, px.y / px.z)).unwrap();
            prop_assert!(full.rotation_error(&pose) < 1e-6);
        }
    }

    #[test]
    fn not_an_ellipse_gives_nothing() {
        assert!(circle_poses(&Matrix3::identity(), 1.0).is_empty());
        assert!(circle_poses(&Matrix3::zeros(), 1.0).is_empty());
        let c = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -0.01));
        assert!(circle_poses(&c, 0.0).is_empty());
        assert!(circle_poses(&(c * f64::NAN), 1.0).is_empty());
        // Face-on at 10 m: one solution, straight ahead.
        let s = circle_poses(&c, 1.0);
        assert_eq!(s.len(), 1);
        assert!((s[0].center - Vector3::new(0.0, 0.0, 10.0)).norm() < 1e-9);
        assert!((s[0].normal + Vector3::z()).norm() < 1e-9);
    }
}
