//! Image operations on 8-bit gray views, each a stage the marker families compose:
//! [`integral`] images, [`threshold`] (adaptive mean, Otsu), [`canny`] edges and a binomial
//! blur, [`contours`] (Suzuki–Abe border
//! following with a two-level hierarchy), and [`polygon`] (Douglas–Peucker).
//!
//! Every operation writes into a buffer the caller owns and reuses, so a detector runs without
//! allocating once its buffers have grown to the frame size.

pub mod canny;
pub mod contours;
pub mod edges;
pub mod integral;
pub mod polygon;
pub mod threshold;
