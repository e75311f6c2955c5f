//! touchdown: precision landing on printed markers from a downward camera.
#![warn(missing_docs)]
// `!(x > 0.0)` is deliberately true for NaN: it is how inputs are checked throughout.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod cli;
pub mod detector;
pub mod error;
pub mod eval;
pub mod geometry;
pub mod image;
pub mod imgproc;
pub mod io;
pub mod markers;
pub mod pose;
pub mod random;
pub mod sim;
pub mod tracking;
