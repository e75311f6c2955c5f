//! touchdown: precision landing on printed markers from a downward camera.
//!
//! It finds a landing marker in each frame, estimates the camera's 6-DoF pose relative to it,
//! filters that pose over time and writes it out.
//!
//! ```text
//!  frame ──► preprocess ──► candidates ──► identify ──► keypoints ──► pose ──► filter ──► output
//!  image      gray (BT.601)  markers::*     markers::*   markers::*    pose     tracking   io::jsonl
//!             detector       (per family, behind the MarkerFamily trait)  (shared by every family)
//! ```
//!
//! Module map, bottom layer first (a module imports only from the layers before it):
//! - [`image`], [`geometry`], [`random`], [`cpu`]: buffers and views, camera model and
//!   transforms, deterministic random numbers, the hot loops' dispatch to AVX2;
//! - [`imgproc`], [`pose`], [`tracking`]: image operations, pose solvers, the pose filter;
//! - [`markers`]: the marker families;
//! - [`detector`], [`sim`]: the per-frame pipeline; the renderer with ground truth (which takes
//!   a family's texture, never its detector);
//! - [`training`]: the helipad's training samples (renderer and family both) and trainers;
//! - [`calibration`]: camera calibration from chessboard photos (corners, Zhang, bundle adjustment);
//! - [`eval`], [`io`]: metrics; camera files, frame sources, JSON lines;
//! - [`pipeline`]: one frame through the `detect` contract (the detector, the tracker, the
//!   frame's JSON line), as `detect`, `demo`, `run`, the Python bindings and the fuzz targets
//!   drive it;
//! - [`link`]: the MAVLink link to ArduPilot or PX4 (LANDING_TARGET encodings, heartbeat, time sync);
//! - `cli` (the `cli` feature, on by default), [`error`]: the command line. The library builds
//!   without it and without clap (`--no-default-features`); its enums a user picks on the
//!   command line derive clap's `ValueEnum` only under that feature.
//!
//! Conventions (stated once, in [`geometry::transform`] and [`image`]): pixel centres at integer
//! coordinates, u right, v down; marker frame origin at the marker centre, +x right, +y toward
//! the texture's top edge, +z toward the viewer; camera frame x right, y down, z forward;
//! `MarkerToCamera` maps X_cam = R·X_marker + t.
//!
//! Detecting the `square` marker in a rendered frame:
//! ```
//! use nalgebra::Vector3;
//! use touchdown::detector::{Detector, DetectorParams};
//! use touchdown::geometry::{Camera, MarkerToCamera};
//! use touchdown::markers::Family;
//! use touchdown::sim::{Ground, Renderer, Scene, SensorParams};
//!
//! let camera = Camera::from_hfov(320, 240, 70.0)?;
//! let family = Family::Square.build(1.0)?;
//! let truth = MarkerToCamera::look_at(&Vector3::new(0.3, 0.2, 2.5), &Vector3::zeros(), &Vector3::y())
//!     .expect("valid view");
//! let scene = Scene::with_marker(family.as_ref(), 512, Ground::Concrete, 1);
//! let frame = Renderer::new(camera.clone(), 2).render(&scene, &truth, &SensorParams::default(), 7);
//!
//! let mut detector = Detector::new(family, camera, DetectorParams::default())?;
//! let found = detector.detect(&frame.view())?.detection.expect("marker found");
//! let error_m = (found.estimate.marker_to_camera.translation - truth.translation).norm();
//! assert!(error_m < 0.02, "{error_m}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]
// `!(x > 0.0)` is deliberately true for NaN: it is how inputs are checked throughout.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod calibration;
#[cfg(feature = "cli")]
pub mod cli;
pub mod cpu;
pub mod detector;
pub mod error;
pub mod eval;
pub mod fuzzing;
pub mod geometry;
pub mod image;
pub mod imgproc;
pub mod io;
pub mod link;
pub mod markers;
pub mod pipeline;
pub mod pose;
pub mod random;
pub mod sim;
pub mod tracking;
pub mod training;
