//! Training data and trainers: the layer above the families and the renderer, which it uses
//! both of (a family never imports the renderer).
//!
//! - [`helipad`]: samples for the helipad's validator and component classifier, rendered by
//!   [`crate::sim`] and preprocessed as [`crate::markers::helipad`] preprocesses frames;
//! - `candle` (the `train` feature): the trainers of those two networks.

#[cfg(feature = "train")]
pub mod candle;
pub mod helipad;
