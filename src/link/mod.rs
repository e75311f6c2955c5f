//! The autopilot link: what touchdown tells ArduPilot or PX4 about the landing target, over
//! MAVLink 2 ([`connection`]).
//!
//! The two autopilots read `LANDING_TARGET` (id 149) differently:
//!
//! **ArduPilot** (`AC_PrecLand`, `PLND_TYPE = 1`) takes `frame = MAV_FRAME_BODY_FRD`,
//! `position_valid = 1` and `x, y, z` = the target in the vehicle's body axes (forward, right,
//! down, metres), and uses (x, y, z)/`distance` as the line of sight, so `distance` must be
//! |(x, y, z)| > 0. When `position_valid = 0` it falls back to
//! (−tan `angle_y`, tan `angle_x`, 1) normalised, so touchdown also fills
//! `angle_x = atan2(y, z)`, `angle_y = atan2(−x, z)` and the target's angular size `size_x`,
//! `size_y` = 2·atan(S/2 / distance), consistent with x, y, z. It drops the target 2 s after the
//! last message.
//!
//! Worked example (default mount: camera looking straight down, image top toward the nose, at
//! the body origin): the vehicle hovers level 5 m above the marker, the marker 1 m ahead of it
//! and 0.5 m to its right. In camera axes (x right, y down the image, z forward = down) the
//! marker is at (0.5, −1, 5); body forward = −y_cam, right = x_cam, down = z_cam gives
//! x = 1, y = 0.5, z = 5, distance = 5.12, angle_x = atan2(0.5, 5) = 0.0997 rad,
//! angle_y = atan2(−1, 5) = −0.197 rad (the target is toward the image top).
//!
//! **PX4** (`landing_target_estimator`) takes `frame = MAV_FRAME_LOCAL_NED`,
//! `position_valid = 1` and `x, y, z` = the target's *absolute* position in the vehicle's local
//! NED frame: the vehicle's `LOCAL_POSITION_NED` plus R_ned_from_body(`ATTITUDE`)·(body vector).
//! `time_usec` is converted by PX4 from the companion's clock with `TIMESYNC`, so touchdown
//! answers PX4's TIMESYNC requests with its own clock and stamps `time_usec` in that clock
//! (see [`connection`]). For the newer vision target estimator touchdown can also send
//! `TARGET_RELATIVE` (id 511): the target in body FRD with its position standard deviation and
//! the sensor's attitude quaternion.
//!
//! Worked example: the same hover with the vehicle at local (north 10, east −2, down −5) and
//! heading 90° (nose east): body forward = east, right = south, so the target is at
//! north 10 − 0.5 = 9.5, east −2 + 1 = −1, down −5 + 5 = 0.

pub mod connection;
pub mod transport;

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use crate::geometry::{rotation_from_rpy, CameraMount, MarkerToCamera};

/// Which autopilot reads the messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Autopilot {
    /// ArduPilot: LANDING_TARGET in body forward-right-down axes.
    Ardupilot,
    /// PX4: LANDING_TARGET in the local NED frame (needs the vehicle's position and attitude
    /// from the link), plus TARGET_RELATIVE.
    Px4,
}

/// One vision measurement of the target, ready to encode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetObservation {
    /// Marker-to-camera pose.
    pub pose: MarkerToCamera,
    /// Covariance of the marker origin in camera axes (m²), when known.
    pub position_cov_camera: Option<Matrix3<f64>>,
    /// Side of the marker, metres.
    pub side_m: f64,
}

/// The vehicle's state as the autopilot reports it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleState {
    /// LOCAL_POSITION_NED x, y, z (metres).
    pub position_ned: Vector3<f64>,
    /// ATTITUDE roll, pitch, yaw (radians, Z-Y-X).
    pub roll_pitch_yaw: (f64, f64, f64),
}

/// The fields of a LANDING_TARGET message, independent of the wire library.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LandingTargetFields {
    /// Frame: body FRD (ArduPilot) or local NED (PX4).
    pub frame_local_ned: bool,
    /// Target position in that frame, metres.
    pub position: Vector3<f64>,
    /// Straight-line distance from the vehicle (the camera) to the target, metres.
    pub distance: f64,
    /// Angular offsets (rad), see the module documentation.
    pub angle_x: f64,
    /// Angular offsets (rad).
    pub angle_y: f64,
    /// Angular size of the target (rad).
    pub size_x: f64,
    /// Angular size of the target (rad).
    pub size_y: f64,
    /// Target orientation in the message's frame (w, x, y, z).
    pub q: [f64; 4],
}

/// The target (marker origin) in body forward-right-down axes, metres, and the marker's
/// orientation in body axes (R_body_from_marker).
pub fn target_in_body(
    obs: &TargetObservation,
    mount: &CameraMount,
) -> (Vector3<f64>, Rotation3<f64>) {
    let body_from_camera = mount.camera_from_body.inverse();
    let p = body_from_camera * obs.pose.translation + mount.camera_offset_body_m;
    (p, body_from_camera * obs.pose.rotation)
}

fn quaternion(r: &Rotation3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(r);
    [q.w, q.i, q.j, q.k]
}

/// LANDING_TARGET as ArduPilot reads it (body FRD).
pub fn ardupilot_fields(obs: &TargetObservation, mount: &CameraMount) -> LandingTargetFields {
    let (p, r) = target_in_body(obs, mount);
    body_fields(obs, p, &r)
}

/// The body-frame fields from the target `p` in body axes and R_body_from_marker `r`.
fn body_fields(
    obs: &TargetObservation,
    p: Vector3<f64>,
    r: &Rotation3<f64>,
) -> LandingTargetFields {
    let distance = p.norm();
    let size = 2.0 * (0.5 * obs.side_m / distance.max(1e-6)).atan();
    LandingTargetFields {
        frame_local_ned: false,
        position: p,
        distance,
        angle_x: p.y.atan2(p.z),
        angle_y: (-p.x).atan2(p.z),
        size_x: size,
        size_y: size,
        q: quaternion(r),
    }
}

/// R_ned_from_body for a Z-Y-X roll, pitch, yaw.
pub fn ned_from_body(roll: f64, pitch: f64, yaw: f64) -> Rotation3<f64> {
    rotation_from_rpy(roll, pitch, yaw)
}

/// LANDING_TARGET as PX4 reads it: the target's absolute position in the local NED frame.
pub fn px4_fields(
    obs: &TargetObservation,
    mount: &CameraMount,
    vehicle: &VehicleState,
) -> LandingTargetFields {
    let (roll, pitch, yaw) = vehicle.roll_pitch_yaw;
    let r = ned_from_body(roll, pitch, yaw);
    let (p, body_from_marker) = target_in_body(obs, mount);
    LandingTargetFields {
        frame_local_ned: true,
        position: vehicle.position_ned + r * p,
        q: quaternion(&(r * body_from_marker)),
        ..body_fields(obs, p, &body_from_marker)
    }
}

/// TARGET_RELATIVE fields: the target in body FRD, its position standard deviation per body
/// axis (from the pose covariance, rotated), and the sensor's attitude in the body frame.
pub fn target_relative(
    obs: &TargetObservation,
    mount: &CameraMount,
) -> (Vector3<f64>, [f64; 3], [f64; 4], [f64; 4]) {
    let (p, r) = target_in_body(obs, mount);
    let body_from_camera = mount.camera_from_body.inverse();
    let std = obs.position_cov_camera.map_or([0.0; 3], |c| {
        let b = body_from_camera.matrix() * c * body_from_camera.matrix().transpose();
        [
            b[(0, 0)].max(0.0).sqrt(),
            b[(1, 1)].max(0.0).sqrt(),
            b[(2, 2)].max(0.0).sqrt(),
        ]
    });
    (p, std, quaternion(&r), quaternion(&body_from_camera))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The module documentation's worked example.
    fn hover() -> TargetObservation {
        TargetObservation {
            pose: MarkerToCamera {
                rotation: Rotation3::identity(),
                translation: Vector3::new(0.5, -1.0, 5.0),
            },
            position_cov_camera: Some(Matrix3::from_diagonal(&Vector3::new(1e-4, 4e-4, 9e-4))),
            side_m: 1.0,
        }
    }

    #[test]
    fn ardupilot_worked_example() {
        let f = ardupilot_fields(&hover(), &CameraMount::default());
        assert!((f.position - Vector3::new(1.0, 0.5, 5.0)).norm() < 1e-12);
        assert!((f.distance - 26.25f64.sqrt()).abs() < 1e-12);
        assert!((f.angle_x - 0.5f64.atan2(5.0)).abs() < 1e-12);
        assert!((f.angle_y - (-1.0f64).atan2(5.0)).abs() < 1e-12);
        // ArduPilot's fallback line of sight (−tan angle_y, tan angle_x, 1) points at the target.
        let los = Vector3::new(-f.angle_y.tan(), f.angle_x.tan(), 1.0).normalize();
        assert!((los - f.position / f.distance).norm() < 1e-12);
        assert!((f.size_x - 2.0 * (0.5 / f.distance).atan()).abs() < 1e-12);
    }

    #[test]
    fn px4_worked_example() {
        let vehicle = VehicleState {
            position_ned: Vector3::new(10.0, -2.0, -5.0),
            roll_pitch_yaw: (0.0, 0.0, std::f64::consts::FRAC_PI_2),
        };
        let f = px4_fields(&hover(), &CameraMount::default(), &vehicle);
        assert!(f.frame_local_ned);
        assert!(
            (f.position - Vector3::new(9.5, -1.0, 0.0)).norm() < 1e-12,
            "{}",
            f.position
        );
    }

    #[test]
    fn target_relative_rotates_the_covariance_into_body_axes() {
        let (p, std, _, q_sensor) = target_relative(&hover(), &CameraMount::default());
        assert!((p - Vector3::new(1.0, 0.5, 5.0)).norm() < 1e-12);
        // Body x is camera −y (σ 0.02), body y is camera x (σ 0.01), body z camera z (σ 0.03).
        assert!((std[0] - 0.02).abs() < 1e-12 && (std[1] - 0.01).abs() < 1e-12);
        assert!((std[2] - 0.03).abs() < 1e-12);
        let n = q_sensor.iter().map(|v| v * v).sum::<f64>();
        assert!((n - 1.0).abs() < 1e-12);
    }
}
