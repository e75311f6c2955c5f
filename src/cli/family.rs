//! The options every command that detects shares, one definition for `detect`, `run` and
//! `demo`: what reaches the family ([`FamilyOptionArgs`]) and the form frames come in
//! ([`FrameArgs`]).

use clap::Args;

use crate::error::Error;
use crate::image::{BayerPattern, FrameFormat};
use crate::markers::{AnyFamily, FamilyOptions, LightMode};

/// The family's options.
#[derive(Clone, Debug, Args)]
pub(crate) struct FamilyOptionArgs {
    /// Day or night processing (`helipad`); auto chooses by brightness with hysteresis.
    #[arg(long, value_enum, default_value_t = LightMode::Auto)]
    pub(crate) mode: LightMode,
    /// Paper 003's altitude unit Δ in metres: the helipad's altitude phases, and `run
    /// --landing paper003`'s phases.
    #[arg(long, default_value_t = 1.0)]
    pub(crate) delta_m: f64,
}

impl FamilyOptionArgs {
    /// The options, checked.
    pub(crate) fn options(&self) -> Result<FamilyOptions, Error> {
        Ok(FamilyOptions {
            light: self.mode,
            delta_m: super::positive("delta-m", self.delta_m)?,
        })
    }
}

/// The form of the input frames.
#[derive(Clone, Debug, Args)]
pub(crate) struct FrameArgs {
    /// Single-channel frames are raw Bayer mosaics of this pattern (RGGB, BGGR, GRBG or GBRG):
    /// colour families read the mosaic as it is, the others its gray view (R/4 + G/2 + B/4 of
    /// the colours round each photosite, in linear light).
    #[arg(long, value_name = "PATTERN")]
    pub(crate) bayer: Option<BayerPattern>,
}

impl FrameArgs {
    /// How to read frames for `family`: colour kept where it reads colour.
    pub(crate) fn format(&self, family: &dyn AnyFamily) -> FrameFormat {
        FrameFormat {
            colour: family.reads().colour(),
            bayer: self.bayer,
        }
    }
}

/// `a`, `b` or `c`: the names of `variants`, for help texts and messages built from the list
/// they describe.
pub(crate) fn one_of<T: clap::ValueEnum>(variants: &[T]) -> String {
    let names: Vec<String> = variants
        .iter()
        .filter_map(|v| v.to_possible_value().map(|p| p.get_name().to_string()))
        .collect();
    match names.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        Some((last, _)) => last.clone(),
        None => String::new(),
    }
}
