//! The options every command that detects shares, one definition for `detect`, `run` and
//! `demo`: what reaches the family ([`FamilyOptionArgs`]) and the form frames come in
//! ([`FrameArgs`]).

use clap::Args;

use std::path::PathBuf;

use crate::error::Error;
use crate::geometry::Camera;
use crate::image::{BayerPattern, FrameFormat};
use crate::io::frames::{expand_inputs, is_v4l2_device, video_creation_time, InputItem};
use crate::markers::balls::colour::HsvRange;
use crate::markers::dots::{self, DotColours};
use crate::markers::{parse_clock, AnyFamily, Clock, Family, FamilyOptions, LightMode, NightHours};

/// The family's options.
#[derive(Clone, Debug, Args)]
pub(crate) struct FamilyOptionArgs {
    /// Day or night processing (`helipad`, `sectors`); auto chooses by brightness with
    /// hysteresis, and for `sectors` only where the clock says night too (paper 001).
    #[arg(long, value_enum, default_value_t = LightMode::Auto)]
    pub(crate) mode: LightMode,
    /// The hours the clock calls night (`sectors`, with --mode auto): START-END, 24-hour, as
    /// `19-6` or `18:30-05:45` (through midnight when END is earlier).
    #[arg(long, value_name = "START-END", default_value = "19-6")]
    pub(crate) night_hours: String,
    /// The time of day the frames were captured, HH:MM (`sectors`, with --mode auto): for
    /// replayed recordings; the system's local clock when not given.
    #[arg(long, value_name = "HH:MM")]
    pub(crate) clock: Option<String>,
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
    /// The options, checked, for `family` on frames from `inputs`: for a family that reads
    /// the clock (`sectors`), without `--clock`, a video file's creation time (where ffmpeg
    /// reports one) stands for the capture time of the first frame.
    pub(crate) fn options_for(
        &self,
        family: Family,
        inputs: &[PathBuf],
    ) -> Result<FamilyOptions, Error> {
        let mut options = self.options()?;
        if family == Family::Sectors && self.clock.is_none() && self.mode == LightMode::Auto {
            let video = expand_inputs(inputs).into_iter().find_map(|i| match i {
                InputItem::Video(p) if !is_v4l2_device(&p) => Some(p),
                _ => None,
            });
            if let Some(minute) = video
                .and_then(|p| video_creation_time(&p))
                .and_then(|t| local_minute_of(&t))
            {
                options.clock = Clock::At(minute);
            }
        }
        Ok(options)
    }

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
        let dot_colours = DotColours::default()
            .with_overrides(self.dot_hsv.iter().map(String::as_str))
            .map_err(|text| {
                Error::Usage(format!(
                    "--dot-hsv must be COLOUR=H0,H1,S,V with COLOUR one of {}, hues in [0, 360] and S, V in [0, 1], got {text:?}",
                    dots::NAMES.join(", ")
                ))
            })?;
        let night_hours = NightHours::parse(&self.night_hours).ok_or_else(|| {
            Error::Usage(format!(
                "--night-hours must be START-END in hours (19-6) or HH:MM-HH:MM, two different times, got {:?}",
                self.night_hours
            ))
        })?;
        let clock = match &self.clock {
            None => Clock::System,
            Some(text) => Clock::At(parse_clock(text).ok_or_else(|| {
                Error::Usage(format!(
                    "--clock must be a 24-hour time HH:MM, got {text:?}"
                ))
            })?),
        };
        Ok(FamilyOptions {
            night_hours,
            clock,
            light: self.mode,
            delta_m: super::positive("delta-m", self.delta_m)?,
            ball_hsv,
            dot_colours,
        })
    }
}

/// An ISO 8601 time (`2026-12-24T23:30:00.000000Z`, or with an offset; one with neither is
/// taken for UTC, as containers store it) in the local time zone, minutes after midnight.
fn local_minute_of(text: &str) -> Option<u16> {
    use chrono::{DateTime, Local, NaiveDateTime, Timelike};
    let utc = DateTime::parse_from_rfc3339(text)
        .map(|t| t.to_utc())
        .or_else(|_| NaiveDateTime::parse_from_str(text, "%Y-%m-%d %H:%M:%S").map(|t| t.and_utc()))
        .ok()?;
    let local = utc.with_timezone(&Local);
    Some((local.hour() * 60 + local.minute()) as u16)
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
    /// How to read frames for `family` through `camera`: colour kept where it reads colour,
    /// a file bigger than the camera's frames refused before it is decoded.
    pub(crate) fn format(&self, family: &dyn AnyFamily, camera: &Camera) -> FrameFormat {
        FrameFormat {
            colour: family.reads().colour(),
            bayer: self.bayer,
            max_size: Some((camera.width(), camera.height())),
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
