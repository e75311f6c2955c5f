//! Image operations on 8-bit gray views, each a stage the marker families compose:
//! [`integral`] images, [`threshold`] (adaptive mean, Otsu), [`canny`] edges and a binomial
//! blur, separable smoothing [`filter`]s, paper 003's low-light [`enhance`]ment, [`contours`] (Suzuki–Abe border
//! following with a two-level hierarchy), [`polygon`] (Douglas–Peucker), binary
//! [`morphology`] and sub-pixel chessboard [`corners`].
//!
//! Every operation writes into a buffer the caller owns and reuses, so a detector runs without
//! allocating once its buffers have grown to the frame size.

pub mod canny;
pub mod contours;
pub mod corners;
pub mod edges;
pub mod enhance;
pub mod filter;
pub mod integral;
pub mod morphology;
pub mod polygon;
pub mod threshold;
