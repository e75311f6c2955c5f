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
