//! The options every command that detects shares, one definition for `detect`, `run` and
//! `demo`: what reaches the family ([`FamilyOptionArgs`]) and the form frames come in
//! ([`FrameArgs`]).

use clap::Args;

use crate::error::Error;
use crate::image::{BayerPattern, FrameFormat};
use crate::markers::balls::colour::HsvRange;
use crate::markers::dots::{self, DotColours};
use crate::markers::{AnyFamily, Family, FamilyOptions, LightMode};
use crate::sim::PointPattern;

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
    /// The balls' colours (`balls`): hue from, hue to (degrees, may wrap through 0), least
    /// saturation and least value (0–1), e.g. `8,45,0.45,0.12` (the default: orange
    /// table-tennis balls in sun and shade).
    #[arg(long, value_name = "H0,H1,S,V")]
    pub(crate) ball_hsv: Option<String>,
    /// One of the dots' colours (`dots`), repeated for several: red, green, blue or yellow,
    /// then its range as for --ball-hsv, e.g. `green=80,170,0.35,0.15`. The defaults: red
    /// 340,18,0.4,0.15; green 90,170,0.4,0.15; blue 195,260,0.4,0.15; yellow 38,70,0.4,0.15,
    /// for a neutral white (the ranges follow the sheet's paper when the white balance is off).
    #[arg(long, value_name = "COLOUR=H0,H1,S,V")]
    pub(crate) dot_hsv: Vec<String>,
}

impl FamilyOptionArgs {
    /// The options, checked.
    pub(crate) fn options(&self) -> Result<FamilyOptions, Error> {
        let ball_hsv = match &self.ball_hsv {
            None => HsvRange::default(),
            Some(text) => HsvRange::parse(text).ok_or_else(|| {
                Error::Usage(format!(
                    "--ball-hsv must be H0,H1,S,V with hues in [0, 360] and S, V in [0, 1], got {text:?}"
                ))
            })?,
        };
        let mut dot_colours = DotColours::default();
        for text in &self.dot_hsv {
            let bad = || {
                Error::Usage(format!(
                    "--dot-hsv must be COLOUR=H0,H1,S,V with COLOUR one of {}, hues in [0, 360] and S, V in [0, 1], got {text:?}",
                    dots::NAMES.join(", ")
                ))
            };
            let (name, range) = text.split_once('=').ok_or_else(bad)?;
            let k = dots::NAMES
                .iter()
                .position(|n| n.eq_ignore_ascii_case(name.trim()))
                .ok_or_else(bad)?;
            dot_colours.0[k] = HsvRange::parse(range).ok_or_else(bad)?;
        }
        Ok(FamilyOptions {
            light: self.mode,
            delta_m: super::positive("delta-m", self.delta_m)?,
            ball_hsv,
            dot_colours,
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

/// The point pattern a point family is rendered as (`sim` and `demo`: the family's own
/// objects, not a printed marker), `None` for the printed families.
pub(crate) fn family_points(family: Family) -> Option<PointPattern> {
    match family {
        Family::Leds => Some(PointPattern::IrLeds),
        Family::Balls => Some(PointPattern::Balls),
        Family::Dots => Some(PointPattern::Dots),
        _ => None,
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
