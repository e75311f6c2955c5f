//! touchdown: precision landing on printed markers from a downward camera.
//! (Crate docs are completed below as modules land.)
#![warn(missing_docs)]

pub mod geometry;
pub mod imgproc;
pub mod io;
pub mod image;
pub mod pose;
pub mod random;
