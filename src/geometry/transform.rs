//! Rigid transforms, Rodrigues vectors and roll/pitch/yaw helpers.
//!
//! Frames: the marker frame has its origin at the centre of the marker's square, +x toward the
//! texture's right edge, +y toward its top edge, +z out of the printed surface toward the viewer.
//! The camera frame is x right, y down, z forward. [`MarkerToCamera`] maps marker points into the
//! camera: X_cam = R·X_marker + t.
//!
//! NED (paper 000, Fig. 12): the landing site's frame has North = marker +y, East = marker +x,
//! Down = −marker z. The vehicle body is forward-right-down; by default the camera looks straight
//! down with the image top toward the nose (body forward = −y_cam, right = +x_cam, down = +z_cam).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector2, Vector3};

/// Rotation of a Rodrigues vector (axis × angle in radians).
pub fn rotation_from_rvec(rvec: &Vector3<f64>) -> Rotation3<f64> {
    Rotation3::from_scaled_axis(*rvec)
}

/// Rodrigues vector of a rotation, angle in [0, π]; accurate near 0 and near π.
pub fn rvec_from_rotation(r: &Rotation3<f64>) -> Vector3<f64> {
    let q = UnitQuaternion::from_rotation_matrix(r);
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let s = v.norm();
    if s < 1e-12 {
        // angle ≈ 2·s/w; the vector is 2·v/w to first order.
        return v * (2.0 / w);
    }
    let angle = 2.0 * s.atan2(w);
    v * (angle / s)
}

/// The skew matrix [ω]× with [ω]×·v = ω × v.
pub fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// Angle of a rotation in radians, in [0, π].
pub fn rotation_angle(r: &Rotation3<f64>) -> f64 {
    rvec_from_rotation(r).norm()
}

/// Roll, pitch, yaw (radians) of R = Rz(yaw)·Ry(pitch)·Rx(roll), the aerospace Z-Y-X convention.
pub fn rpy_from_rotation(r: &Rotation3<f64>) -> (f64, f64, f64) {
    let m = r.matrix();
    let pitch = (-m[(2, 0)]).clamp(-1.0, 1.0).asin();
    let roll = m[(2, 1)].atan2(m[(2, 2)]);
    let yaw = m[(1, 0)].atan2(m[(0, 0)]);
    (roll, pitch, yaw)
}

/// R = Rz(yaw)·Ry(pitch)·Rx(roll), angles in radians.
pub fn rotation_from_rpy(roll: f64, pitch: f64, yaw: f64) -> Rotation3<f64> {
    Rotation3::from_euler_angles(roll, pitch, yaw)
}

/// The pose of the marker in the camera: X_cam = R·X_marker + t.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkerToCamera {
    /// R, marker axes to camera axes.
    pub rotation: Rotation3<f64>,
    /// t in metres: the marker origin in camera coordinates.
    pub translation: Vector3<f64>,
}

impl MarkerToCamera {
    /// Builds the transform from a Rodrigues vector and a translation in metres.
    pub fn from_rvec_tvec(rvec: &Vector3<f64>, tvec: &Vector3<f64>) -> Self {
        Self {
            rotation: rotation_from_rvec(rvec),
            translation: *tvec,
        }
    }

    /// The camera at `position_m` (marker frame) looking at the marker point `target_m`, with the
    /// image's up direction as close as possible to `up_m` (marker frame).
    /// `None` when the view direction is zero or parallel to `up_m`.
    pub fn look_at(
        position_m: &Vector3<f64>,
        target_m: &Vector3<f64>,
        up_m: &Vector3<f64>,
    ) -> Option<Self> {
        let z = (target_m - position_m).try_normalize(1e-12)?;
        // Camera y points down in the image, opposite to `up`: x = y × z = z × up.
        let x = z.cross(up_m).try_normalize(1e-12)?;
        let y = z.cross(&x);
        // Columns are the camera axes in marker coordinates: R_marker_from_camera.
        let marker_from_camera =
            Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
        let rotation = marker_from_camera.inverse();
        Some(Self {
            rotation,
            translation: -(rotation * position_m),
        })
    }

    /// The Rodrigues vector of R.
    pub fn rvec(&self) -> Vector3<f64> {
        rvec_from_rotation(&self.rotation)
    }

    /// Maps a marker point into camera coordinates.
    pub fn apply(&self, p_marker: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p_marker + self.translation
    }

    /// Where the ray through normalised image point `n` meets the marker plane z = 0, in marker
    /// coordinates (metres); `None` when the ray runs along the plane.
    pub fn marker_plane_point(&self, n: &Vector2<f64>) -> Option<Vector2<f64>> {
        let r = self.rotation.matrix();
        let normal = r.column(2);
        let ray = Vector3::new(n.x, n.y, 1.0);
        let denom = normal.dot(&ray);
        if denom.abs() < 1e-9 {
            return None;
        }
        let hit = ray * (normal.dot(&self.translation) / denom);
        let local = r.transpose() * (hit - self.translation);
        Some(Vector2::new(local.x, local.y))
    }

    /// The camera centre in marker coordinates, −Rᵀt.
    pub fn camera_position_m(&self) -> Vector3<f64> {
        -(self.rotation.inverse() * self.translation)
    }

    /// Distance from the camera centre to the marker origin, metres.
    pub fn range_m(&self) -> f64 {
        self.translation.norm()
    }

    /// Angle in radians between this rotation and another.
    pub fn rotation_error(&self, other: &MarkerToCamera) -> f64 {
        rotation_angle(&(self.rotation * other.rotation.inverse()))
    }

    /// The same pose with the marker frame turned by k/n of a full turn about its normal
    /// (R·Rz(2πk/n)): the equivalent poses of a marker with an n-fold rotational symmetry.
    pub fn turned(&self, k: usize, n: usize) -> MarkerToCamera {
        let angle = std::f64::consts::TAU * k as f64 / n.max(1) as f64;
        MarkerToCamera {
            rotation: self.rotation * Rotation3::from_axis_angle(&Vector3::z_axis(), angle),
            translation: self.translation,
        }
    }

    /// The turn k in 0..n for which [`Self::turned`] is nearest `other` in rotation.
    pub fn nearest_turn(&self, other: &MarkerToCamera, n: usize) -> usize {
        (0..n.max(1))
            .map(|k| (k, self.turned(k, n).rotation_error(other)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map_or(0, |(k, _)| k)
    }

    /// Rotation error to `other` of a marker that looks the same after turns of 360°/n about
    /// its normal: the smallest over those turns, radians.
    pub fn symmetric_rotation_error(&self, other: &MarkerToCamera, n: usize) -> f64 {
        self.turned(self.nearest_turn(other, n), n)
            .rotation_error(other)
    }

    /// Roll, pitch, yaw (radians, Z-Y-X) of the camera axes in the marker frame,
    /// i.e. of R_marker_from_camera = Rᵀ.
    pub fn camera_rpy(&self) -> (f64, f64, f64) {
        rpy_from_rotation(&self.rotation.inverse())
    }

    /// The vehicle's pose in the landing site's NED frame, with the camera mounted as given.
    pub fn body_ned(&self, mount: &CameraMount) -> BodyNed {
        let ned_from_marker = ned_from_marker();
        let marker_from_body = self.rotation.inverse() * mount.camera_from_body;
        let ned_from_body = ned_from_marker * marker_from_body;
        // Body origin = camera centre − R_marker_from_body · offset.
        let body_in_marker =
            self.camera_position_m() - marker_from_body * mount.camera_offset_body_m;
        let p = ned_from_marker * body_in_marker;
        let (roll, pitch, yaw) = rpy_from_rotation(&ned_from_body);
        BodyNed {
            north_m: p.x,
            east_m: p.y,
            down_m: p.z,
            roll,
            pitch,
            yaw,
        }
    }
}

/// R_ned_from_marker: North = marker +y, East = marker +x, Down = −marker z.
pub fn ned_from_marker() -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::new(
        0.0, 1.0, 0.0, //
        1.0, 0.0, 0.0, //
        0.0, 0.0, -1.0,
    ))
}

/// How the camera sits on the vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraMount {
    /// R_camera_from_body: body forward-right-down axes to camera axes.
    pub camera_from_body: Rotation3<f64>,
    /// The camera centre in body axes, metres, from the body origin.
    pub camera_offset_body_m: Vector3<f64>,
}

impl Default for CameraMount {
    /// Looking straight down, image top toward the nose, at the body origin.
    fn default() -> Self {
        // Body forward = −y_cam, right = +x_cam, down = +z_cam; rows are body axes in camera axes.
        let body_from_camera = Matrix3::new(
            0.0, -1.0, 0.0, //
            1.0, 0.0, 0.0, //
            0.0, 0.0, 1.0,
        );
        Self {
            camera_from_body: Rotation3::from_matrix_unchecked(body_from_camera.transpose()),
            camera_offset_body_m: Vector3::zeros(),
        }
    }
}

impl CameraMount {
    /// "Up" (NED −Down) in camera coordinates for the vehicle's Z-Y-X roll, pitch, yaw in
    /// radians: the normal of a level marker, pointing out of its printed side, as the camera
    /// should see it (see [`MarkerToCamera`]'s +z). Yaw does not change it.
    pub fn up_in_camera(&self, roll: f64, pitch: f64, yaw: f64) -> Vector3<f64> {
        let body_from_ned = rotation_from_rpy(roll, pitch, yaw).inverse();
        self.camera_from_body * (body_from_ned * Vector3::new(0.0, 0.0, -1.0))
    }
}

/// A vehicle pose in the landing site's NED frame (paper 000): position in metres, attitude as
/// Z-Y-X roll, pitch, yaw in radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyNed {
    /// North of the marker centre, metres.
    pub north_m: f64,
    /// East of the marker centre, metres.
    pub east_m: f64,
    /// Down from the marker surface, metres (negative above it).
    pub down_m: f64,
    /// Roll, radians.
    pub roll: f64,
    /// Pitch, radians.
    pub pitch: f64,
    /// Yaw (heading from north), radians.
    pub yaw: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    proptest! {
        #[test]
        fn rodrigues_round_trip(ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in -1.0f64..1.0,
                                angle in 0.0f64..PI) {
            let axis = Vector3::new(ax, ay, az);
            prop_assume!(axis.norm() > 1e-3);
            let rvec = axis.normalize() * angle;
            let back = rvec_from_rotation(&rotation_from_rvec(&rvec));
            let same = (back - rvec).norm() < 1e-9
                || (angle > PI - 1e-6 && (back + rvec).norm() < 1e-6);
            prop_assert!(same, "{rvec} -> {back}");
        }

        #[test]
        fn rpy_round_trip(roll in -3.1f64..3.1, pitch in -1.5f64..1.5, yaw in -3.1f64..3.1) {
            let (r, p, y) = rpy_from_rotation(&rotation_from_rpy(roll, pitch, yaw));
            prop_assert!((r - roll).abs() < 1e-9 && (p - pitch).abs() < 1e-9 && (y - yaw).abs() < 1e-9);
        }
    }

    proptest! {
        #[test]
        fn up_from_the_attitude_is_the_level_markers_normal(
            rx in -0.8f64..0.8, ry in -0.8f64..0.8, rz in -3.0f64..3.0,
            mx in -0.5f64..0.5, my in -0.5f64..0.5, mz in -3.0f64..3.0,
        ) {
            // A camera over the level marker at any attitude, on a mount tilted off straight
            // down: the attitude the vehicle reports gives back the marker's +z in the camera.
            let mount = CameraMount {
                camera_from_body: rotation_from_rpy(mx, my, mz)
                    * CameraMount::default().camera_from_body,
                camera_offset_body_m: Vector3::new(0.1, 0.0, 0.05),
            };
            let pose = MarkerToCamera {
                rotation: rotation_from_rpy(PI + rx, ry, rz),
                translation: Vector3::new(0.2, -0.1, 4.0),
            };
            let ned = pose.body_ned(&mount);
            let up = mount.up_in_camera(ned.roll, ned.pitch, ned.yaw);
            prop_assert!((up - pose.rotation * Vector3::z()).norm() < 1e-9);
        }
    }

    #[test]
    fn rodrigues_near_pi_and_zero() {
        let v = Vector3::new(0.0, 0.0, PI - 1e-9);
        assert!((rvec_from_rotation(&rotation_from_rvec(&v)) - v).norm() < 1e-6);
        let small = Vector3::new(1e-14, -2e-14, 3e-14);
        assert!((rvec_from_rotation(&rotation_from_rvec(&small)) - small).norm() < 1e-20);
    }

    #[test]
    fn hovering_level_over_the_marker_is_level_in_ned() {
        let pose = MarkerToCamera::look_at(
            &Vector3::new(0.5, -0.25, 2.0),
            &Vector3::new(0.5, -0.25, 0.0),
            &Vector3::y(),
        )
        .unwrap();
        let ned = pose.body_ned(&CameraMount::default());
        assert!((ned.north_m + 0.25).abs() < 1e-12);
        assert!((ned.east_m - 0.5).abs() < 1e-12);
        assert!((ned.down_m + 2.0).abs() < 1e-12);
        assert!(
            ned.roll.abs() < 1e-12 && ned.pitch.abs() < 1e-12 && ned.yaw.abs() < 1e-12,
            "{ned:?}"
        );
        // The image top points to marker +y: the marker origin projects below-left of centre.
        let p = pose.apply(&Vector3::zeros());
        assert!(p.x < 0.0 && p.y < 0.0 && (p.z - 2.0).abs() < 1e-12);
    }

    #[test]
    fn heading_east_is_yaw_of_90_degrees() {
        // Image top toward marker +x (east).
        let pose = MarkerToCamera::look_at(
            &Vector3::new(0.0, 0.0, 3.0),
            &Vector3::zeros(),
            &Vector3::x(),
        )
        .unwrap();
        let ned = pose.body_ned(&CameraMount::default());
        assert!((ned.yaw - PI / 2.0).abs() < 1e-12, "{}", ned.yaw);
    }

    #[test]
    fn camera_position_inverts_the_transform() {
        let pose = MarkerToCamera::from_rvec_tvec(
            &Vector3::new(0.1, -0.2, 0.3),
            &Vector3::new(0.4, 0.5, 3.0),
        );
        let c = pose.camera_position_m();
        assert!(pose.apply(&c).norm() < 1e-12);
    }
}
