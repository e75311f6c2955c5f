//! Geometry: the camera model, rigid transforms and their conventions.
//!
//! All geometry is `f64`. Pixel convention: see [`crate::image`]. Frames: see [`transform`].

pub mod camera;
pub mod conic;
pub mod transform;

pub use camera::{Camera, CameraError, Distortion};
pub use transform::{
    rotation_from_rpy, rotation_from_rvec, rpy_from_rotation, rvec_from_rotation, skew, BodyNed,
    CameraMount, MarkerToCamera,
};

/// Paper 003's altitude phases (section 5.2.1), in units of Δ: a fact about the camera's
/// height that families (the helipad's thresholds) and the landing logic both use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AltitudePhase {
    /// Above 8Δ.
    Approaching,
    /// 3Δ to 8Δ.
    Hovering,
    /// 1Δ to 3Δ.
    Descending,
    /// Below 1Δ.
    TouchDown,
}

impl AltitudePhase {
    /// The phase of a camera `altitude_m` above the marker, with Δ = `delta_m`.
    pub fn of(altitude_m: f64, delta_m: f64) -> Self {
        let a = altitude_m / delta_m;
        if a > 8.0 {
            AltitudePhase::Approaching
        } else if a > 3.0 {
            AltitudePhase::Hovering
        } else if a > 1.0 {
            AltitudePhase::Descending
        } else {
            AltitudePhase::TouchDown
        }
    }

    /// The phase's name in the output (`approaching`, `hovering`, `descending`, `touch_down`).
    pub fn name(&self) -> &'static str {
        match self {
            AltitudePhase::Approaching => "approaching",
            AltitudePhase::Hovering => "hovering",
            AltitudePhase::Descending => "descending",
            AltitudePhase::TouchDown => "touch_down",
        }
    }
}

/// `center_px` and `direction_deg` of a pose as the `detect` contract defines them (see
/// [`crate::detector`]): the projection of the marker origin, and the angle of the image vector
/// from it to the projection of the marker point (0.25·S, 0, 0), counter-clockwise from +u as
/// seen on screen, in [0, 360); `None` when the origin or the direction point is behind the
/// camera. The detector and the renderer's ground truth both use it.
pub fn center_and_direction(
    camera: &Camera,
    pose: &MarkerToCamera,
    side_m: f64,
) -> Option<(nalgebra::Vector2<f64>, f64)> {
    let c = camera.project(&pose.translation)?;
    let d = camera.project(&pose.apply(&nalgebra::Vector3::new(0.25 * side_m, 0.0, 0.0)))?;
    let deg = (-(d.y - c.y))
        .atan2(d.x - c.x)
        .to_degrees()
        .rem_euclid(360.0);
    // rem_euclid can return 360.0 for tiny negative inputs.
    Some((c, if deg >= 360.0 { 0.0 } else { deg }))
}
