//! Marker families behind one trait.
//!
//! A family knows its geometry in the marker frame (metres, see [`crate::geometry::transform`]),
//! how to draw itself, and three detection stages: [`MarkerFamily::candidates`] (shapes in the
//! frame that could be the marker), [`MarkerFamily::identify`] (verify one and fix its
//! orientation) and [`MarkerFamily::keypoints`] (ordered, refined image points paired with marker
//! points). Everything after keypoints — pose, filtering, output — is shared code
//! ([`crate::pose`], [`crate::tracking`], [`crate::detector`]).
//!
//! A family is one folder (`markers/<family>/`, or one file): its parameters, its candidate
//! type ([`MarkerFamily::Candidate`]), its own buffers and per-frame state
//! ([`MarkerFamily::Scratch`]), its stages, its notes and its tests. Adding one touches that
//! folder and the [`Family`] registry below, nothing else.
//!
//! The seam: a family implements [`MarkerFamily`], a trait with associated candidate and
//! scratch types, so its stages work on its own types without a shared enum; [`plug`] wraps it
//! with its buffers into an [`AnyFamily`], the small object-safe trait the detector and the
//! renderer hold (the detector names candidates by index). Why this and not a family instance
//! that owns everything behind `&mut self`: the stages stay pure functions of (the family's
//! parameters, the frame, the lent buffers), callable on their own in tests and benchmarks
//! with a [`Scratch`] of their own, and the one generic adaptor is written once.
//!
//! What the family is lent: a [`Scratch`] holding the shared work buffers (binary image,
//! contours, blur, Canny, integral band, point lists), the frame's [`FrameContext`] (external
//! altitude, focal length, "up"), and its own `S` in [`Scratch::own`]. What it gives back: its
//! candidates, keypoints paired with marker points, optionally a pose of its own, and its
//! per-frame [`Notes`], flattened into the output line.

pub mod balls;
pub mod concentric;
pub mod dots;
pub mod helipad;
pub mod leds;
pub mod quartet;
pub mod sectors;
pub mod square;

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::geometry::{Camera, MarkerToCamera};
use crate::image::{FrameView, GrayImage, ImageView, RgbImage};
use crate::imgproc::contours::Contours;
use crate::imgproc::integral::RowBand;
use crate::pose::{Correspondence, PoseEstimate};

pub use balls::{BallMarker, BallParams};
pub use concentric::{ConcentricMarker, ConcentricParams};
pub use dots::{DotMarker, DotParams};
pub use helipad::{HelipadMarker, HelipadParams};
pub use leds::{LedMarker, LedParams};
pub use sectors::{SectorMarker, SectorParams};
pub use square::{SquareMarker, SquareParams};

/// The marker families this build can detect. New families add a variant here.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Family {
    /// A black square with a white margin and one white orientation square inside: the border
    /// geometry of ArUco and AprilTag tags.
    Square,
    /// Paper 000's concentric circles with four asymmetric inner circles and a nested,
    /// colour-inverted replica.
    Concentric,
    /// The international landing pad: a block letter "H" in a circle (papers 002 and 003).
    Helipad,
    /// Paper 002's four infrared LEDs on a black board: an isosceles triangle and a fourth
    /// for the confidence.
    Leds,
    /// Paper 002's four orange table-tennis balls on black cardboard, read from colour or
    /// the raw Bayer mosaic.
    Balls,
    /// Paper 004's red, green, blue and yellow circles on white paper, read from colour.
    Dots,
    /// Paper 001's fan-shaped black and white sectors in three zones, read by the profile
    /// checker and tracked by adaptive template matching.
    Sectors,
}

impl Family {
    /// Every family, in the order the command line lists them.
    pub const ALL: [Family; 7] = [
        Family::Square,
        Family::Concentric,
        Family::Helipad,
        Family::Leds,
        Family::Balls,
        Family::Dots,
        Family::Sectors,
    ];

    /// The family named `name` in the `detect` contract ([`Self::name`]).
    pub fn from_name(name: &str) -> Option<Family> {
        Self::ALL.into_iter().find(|f| f.name() == name)
    }

    /// The family's name in the `detect` contract.
    pub fn name(&self) -> &'static str {
        match self {
            Family::Square => "square",
            Family::Concentric => "concentric",
            Family::Helipad => "helipad",
            Family::Leds => "leds",
            Family::Balls => "balls",
            Family::Dots => "dots",
            Family::Sectors => "sectors",
        }
    }

    /// The family with default parameters for a marker of side `side_m` metres.
    pub fn build(&self, side_m: f64) -> Result<Box<dyn AnyFamily>, MarkerError> {
        self.build_with(side_m, &FamilyOptions::default())
    }

    /// The family for a marker of side `side_m` metres with the options a user can set on the
    /// command line (each family takes those that concern it).
    pub fn build_with(
        &self,
        side_m: f64,
        options: &FamilyOptions,
    ) -> Result<Box<dyn AnyFamily>, MarkerError> {
        Ok(match self {
            Family::Square => plug(SquareMarker::new(side_m, SquareParams::default())?),
            Family::Concentric => plug(ConcentricMarker::new(side_m, ConcentricParams::default())?),
            Family::Helipad => plug(HelipadMarker::new(
                side_m,
                HelipadParams {
                    mode: options.light,
                    delta_m: options.delta_m,
                    ..HelipadParams::default()
                },
            )?),
            Family::Leds => plug(LedMarker::new(side_m, LedParams::default())?),
            Family::Balls => plug(BallMarker::new(
                side_m,
                BallParams {
                    hsv: options.ball_hsv,
                    ..BallParams::default()
                },
            )?),
            Family::Dots => plug(DotMarker::new(
                side_m,
                DotParams {
                    colours: options.dot_colours,
                    ..DotParams::default()
                },
            )?),
            Family::Sectors => plug(SectorMarker::new(
                side_m,
                SectorParams {
                    mode: options.light,
                    night_hours: options.night_hours,
                    clock: options.clock,
                    ..SectorParams::default()
                },
            )?),
        })
    }
}

/// Family options a user can set on the command line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FamilyOptions {
    /// Day, night or automatic processing (`helipad`, `sectors`).
    pub light: LightMode,
    /// Paper 003's altitude unit Δ in metres (`helipad`).
    pub delta_m: f64,
    /// The balls' colours (`balls`).
    pub ball_hsv: balls::colour::HsvRange,
    /// The dots' colours (`dots`).
    pub dot_colours: dots::DotColours,
    /// The clock's night (`sectors`, with `light` auto).
    pub night_hours: NightHours,
    /// What tells the time of day (`sectors`, with `light` auto).
    pub clock: Clock,
}

impl Default for FamilyOptions {
    fn default() -> Self {
        Self {
            light: LightMode::Auto,
            delta_m: 1.0,
            ball_hsv: balls::colour::HsvRange::default(),
            dot_colours: dots::DotColours::default(),
            night_hours: NightHours::default(),
            clock: Clock::System,
        }
    }
}

/// Errors in marker parameters.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MarkerError {
    /// A parameter is out of range.
    #[error("marker parameter {name} is {value}, it must be {must}")]
    Invalid {
        /// Parameter name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        must: &'static str,
    },
}

/// Checks that a parameter is finite and positive.
pub(crate) fn check_positive(name: &'static str, value: f64) -> Result<(), MarkerError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(MarkerError::Invalid {
            name,
            value,
            must: "positive and finite",
        })
    }
}

/// Renders a printed marker of side `side_m` as an N×N image from `is_white(x, y)` (marker-frame
/// metres), with 4×4 samples per texel so that edges get their exact coverage for any N.
pub(crate) fn render_print(
    px: usize,
    side_m: f64,
    is_white: impl Fn(f64, f64) -> bool,
) -> GrayImage {
    render_print_levels(px, side_m, 0, 255, is_white)
}

/// [`render_print`] with the ink at gray level `dark` and the pattern at `bright`.
pub(crate) fn render_print_levels(
    px: usize,
    side_m: f64,
    dark: u8,
    bright: u8,
    is_bright: impl Fn(f64, f64) -> bool,
) -> GrayImage {
    let span = usize::from(bright.saturating_sub(dark));
    GrayImage::from_fn(px, px, |c, r| {
        let on = print_cover(px, side_m, c, r, &is_bright);
        dark + ((on * span + PRINT_SS * PRINT_SS / 2) / (PRINT_SS * PRINT_SS)) as u8
    })
}

/// [`render_print_levels`] in colour: `dark` where `is_bright` is false, `bright` where it is
/// true, mixed by cover at the edges.
pub(crate) fn render_print_colours(
    px: usize,
    side_m: f64,
    dark: [u8; 3],
    bright: [u8; 3],
    is_bright: impl Fn(f64, f64) -> bool,
) -> RgbImage {
    let n = PRINT_SS * PRINT_SS;
    RgbImage::from_fn(px, px, |c, r| {
        let on = print_cover(px, side_m, c, r, &is_bright);
        [0, 1, 2].map(|k| {
            let (d, b) = (usize::from(dark[k]), usize::from(bright[k]));
            ((d * (n - on) + b * on + n / 2) / n) as u8
        })
    })
}

/// Supersampling of a print's texels, per axis.
pub(crate) const PRINT_SS: usize = 4;

/// Of texel (`c`, `r`)'s [`PRINT_SS`]² samples, how many `is_bright` takes (texel convention
/// as [`MarkerFamily::texture`]).
pub(crate) fn print_cover(
    px: usize,
    side_m: f64,
    c: usize,
    r: usize,
    is_bright: &impl Fn(f64, f64) -> bool,
) -> usize {
    let n = px as f64;
    let mut on = 0;
    for sy in 0..PRINT_SS {
        for sx in 0..PRINT_SS {
            let u = c as f64 + (sx as f64 + 0.5) / PRINT_SS as f64;
            let v = r as f64 + (sy as f64 + 0.5) / PRINT_SS as f64;
            on += usize::from(is_bright(
                u / n * side_m - side_m / 2.0,
                side_m / 2.0 - v / n * side_m,
            ));
        }
    }
    on
}

/// A candidate that passed identification, with its orientation fixed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Identified<C> {
    /// The family's candidate, its points reordered to match the family's keypoints.
    pub candidate: C,
    /// How sure the family is, higher is better (family-specific scale).
    pub score: f64,
}

/// What a family reads of a frame ([`MarkerFamily::reads`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reads {
    /// The gray view only (made once per frame from a colour frame or a mosaic).
    Gray,
    /// The colour frame only (RGB, or a raw mosaic as it came); a gray frame is an error.
    Colour,
    /// Both.
    GrayAndColour,
    /// The gray view, except that a raw Bayer mosaic is read as it came, one photosite a
    /// pixel, without the gray view's filter (`leds`: an LED saturates every photosite, and
    /// one that is a pixel wide far away keeps its peak in the mosaic; the gray view's 5-tap
    /// filter spreads it to 0.39 of it in linear light, below the frame's bright ground).
    GrayOrMosaic,
}

impl Reads {
    /// Whether the family reads the gray view.
    pub fn gray(&self) -> bool {
        !matches!(self, Reads::Colour)
    }

    /// Whether the family reads colour.
    pub fn colour(&self) -> bool {
        matches!(self, Reads::Colour | Reads::GrayAndColour)
    }
}

/// A frame as a family's stages see it.
#[derive(Clone, Copy, Debug)]
pub struct Input<'a> {
    /// The gray view: the frame itself when it is gray, else made from it once per frame
    /// ([`FrameView::gray_into`]); empty (0×0) for a family that reads colour only.
    pub gray: ImageView<'a, u8>,
    /// The colour frame (RGB, or the mosaic as it came, without a copy) for a family that reads
    /// colour; `None` for one that does not.
    pub colour: Option<FrameView<'a>>,
}

impl<'a> Input<'a> {
    /// The input of a gray family for the gray frame `gray`.
    pub fn gray(gray: ImageView<'a, u8>) -> Self {
        Self { gray, colour: None }
    }

    /// Width, pixels.
    pub fn width(&self) -> usize {
        self.colour.map_or(self.gray.width(), |c| c.width())
    }

    /// Height, pixels.
    pub fn height(&self) -> usize {
        self.colour.map_or(self.gray.height(), |c| c.height())
    }

    /// A region of it, without a copy; `None` when it is not inside.
    pub fn roi(&self, col: usize, row: usize, width: usize, height: usize) -> Option<Input<'a>> {
        let gray = if self.gray.width() == 0 {
            self.gray
        } else {
            self.gray.roi(col, row, width, height).ok()?
        };
        let colour = match self.colour {
            Some(c) => Some(c.roi(col, row, width, height).ok()?),
            None => None,
        };
        Some(Input { gray, colour })
    }
}

/// Buffers and frame facts a detector lends to its family's stages, generic over the family's
/// own buffers `S` ([`MarkerFamily::Scratch`]). The shared fields are the image and geometry
/// work areas any family may use (binary image, contours, blur, Canny, integral band, the
/// pose's work lists); whatever only one family knows about lives in its `own`.
#[derive(Clone, Debug, Default)]
pub struct Scratch<S = ()> {
    /// The adaptive threshold's box sums (a band of the frame's integral image).
    pub threshold_band: RowBand,
    /// A binary image (255 = foreground).
    pub binary: GrayImage,
    /// Traced contours.
    pub contours: Contours,
    /// Work stack of the polygon approximation.
    pub polygon_stack: Vec<(usize, usize)>,
    /// Polygon vertices (indices into a contour).
    pub polygon: Vec<usize>,
    /// A blurred copy of the frame.
    pub blurred: GrayImage,
    /// Work row of the blur.
    pub blur_tmp: Vec<u16>,
    /// Branch points removed from an edge map.
    pub junctions: Vec<u32>,
    /// Canny's buffers.
    pub canny: crate::imgproc::canny::CannyScratch,
    /// Work list of points.
    pub points: Vec<Vector2<f64>>,
    /// Edge points for sub-pixel fitting.
    pub edge_points: Vec<Vector2<f64>>,
    /// Work list of residuals (for medians).
    pub residuals: Vec<f64>,
    /// A low-light-enhanced copy of the frame.
    pub enhanced: GrayImage,
    /// Work rows of the separable filters.
    pub filter_tmp: Vec<u32>,
    /// An eroded copy of `binary`.
    pub eroded: GrayImage,
    /// Work image of the erosion.
    pub morph_tmp: GrayImage,
    /// The frame at half resolution.
    pub half: GrayImage,
    /// What the detector knows about this frame beyond its pixels.
    pub context: FrameContext,
    /// The family's own buffers and per-frame state.
    pub own: S,
}

/// What the detector knows about a frame beyond its pixels, for families that adapt to it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameContext {
    /// Camera height above the marker plane from an external source (`--altitude-m`, the
    /// autopilot), metres.
    pub altitude_hint_m: Option<f64>,
    /// Focal length of the camera the frame comes from, pixels (the smaller of fx, fy).
    pub focal_px: f64,
    /// The marker plane's expected normal in camera coordinates (a unit vector toward the
    /// camera, out of the printed side): "up" from the vehicle's attitude and the camera's
    /// mount, for a marker lying level. It settles the two-fold ambiguities of a plane's pose
    /// (paper 002 takes gravity from the IMU for the circle's).
    pub up_camera: Option<Vector3<f64>>,
    /// The camera the frame (or the region of it a family is given) comes from, for a family
    /// whose identification needs the pose (`leds`: the fourth point confirms the P3P of the
    /// other three). Set by the detector before every frame.
    pub camera: Option<Camera>,
}

/// One value of a family's per-frame notes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NoteValue {
    /// A name (an enum's snake_case variant, written as a JSON string).
    Text(&'static str),
    /// A number (non-finite ones are written as null).
    Number(f64),
    /// A flag.
    Flag(bool),
}

/// Most notes a family may write per frame.
pub const MAX_NOTES: usize = 8;

/// What a family reports about how it processed a frame (`altitude_phase`, `light`,
/// `marker_level`, …): named values in the order the family wrote them, flattened into the
/// `detect` output line. Held without a heap allocation, like the rest of a frame's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Notes {
    fields: [(&'static str, NoteValue); MAX_NOTES],
    len: usize,
}

impl Default for Notes {
    fn default() -> Self {
        Self {
            fields: [("", NoteValue::Flag(false)); MAX_NOTES],
            len: 0,
        }
    }
}

impl Notes {
    /// Sets `key` to `value`: in place where it is already set, else after the others. Past
    /// [`MAX_NOTES`] keys the note is dropped (a family has a handful).
    pub fn set(&mut self, key: &'static str, value: NoteValue) {
        if let Some(f) = self.fields[..self.len].iter_mut().find(|f| f.0 == key) {
            f.1 = value;
        } else if self.len < MAX_NOTES {
            self.fields[self.len] = (key, value);
            self.len += 1;
        } else {
            debug_assert!(false, "more than {MAX_NOTES} notes");
        }
    }

    /// Sets `key` to the name `text` where it is `Some`.
    pub fn set_text(&mut self, key: &'static str, text: Option<&'static str>) {
        if let Some(t) = text {
            self.set(key, NoteValue::Text(t));
        }
    }

    /// The value of `key`.
    pub fn get(&self, key: &str) -> Option<NoteValue> {
        self.iter().find(|(k, _)| *k == key).map(|(_, v)| v)
    }

    /// The name `key` is set to, when it is a name.
    pub fn text(&self, key: &str) -> Option<&'static str> {
        match self.get(key) {
            Some(NoteValue::Text(t)) => Some(t),
            _ => None,
        }
    }

    /// The notes, in the order they were first set.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, NoteValue)> + '_ {
        self.fields[..self.len].iter().copied()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl Serialize for Notes {
    fn serialize<Ser: serde::Serializer>(&self, s: Ser) -> Result<Ser::Ok, Ser::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(self.len))?;
        for (k, v) in self.iter() {
            match v {
                NoteValue::Text(t) => m.serialize_entry(k, t)?,
                NoteValue::Number(x) => m.serialize_entry(k, &Some(x).filter(|x| x.is_finite()))?,
                NoteValue::Flag(b) => m.serialize_entry(k, &b)?,
            }
        }
        m.end()
    }
}

/// Day or night processing (a family option: `helipad`, `sectors`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum LightMode {
    /// Daylight: the frame as it is.
    Day,
    /// Night: low-light enhancement and noise filtering first.
    Night,
    /// Chosen per frame from the image brightness, with hysteresis.
    Auto,
}

impl LightMode {
    /// The mode's name in the output (`day`, `night`, `auto`).
    pub fn name(&self) -> &'static str {
        match self {
            LightMode::Day => "day",
            LightMode::Night => "night",
            LightMode::Auto => "auto",
        }
    }
}

/// Day (false) or night (true) from the mean gray level of a sparse grid of pixels (every 8th
/// of every 8th row), with hysteresis: night below `night_below`, day above `day_above`,
/// otherwise as before.
pub fn choose_light(
    frame: &ImageView<'_, u8>,
    was_night: bool,
    night_below: f64,
    day_above: f64,
) -> bool {
    let (mut sum, mut n) = (0u64, 0u64);
    for r in (0..frame.height()).step_by(8) {
        for &v in frame.row(r).iter().step_by(8) {
            sum += u64::from(v);
            n += 1;
        }
    }
    if n == 0 {
        return was_night;
    }
    let mean = sum as f64 / n as f64;
    if mean < night_below {
        true
    } else if mean > day_above {
        false
    } else {
        was_night
    }
}

/// The span of the day that the clock calls night (paper 001, section 3.1), minutes after
/// midnight: from `start_min` up to `end_min`, through midnight when it ends earlier than it
/// starts (`--night-hours 19-6`: 19:00 to 06:00).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NightHours {
    /// Where night starts, minutes after midnight (0–1439).
    pub start_min: u16,
    /// Where it ends, minutes after midnight (0–1439).
    pub end_min: u16,
}

impl Default for NightHours {
    fn default() -> Self {
        Self {
            start_min: 19 * 60,
            end_min: 6 * 60,
        }
    }
}

impl NightHours {
    /// Whether `minute` (after midnight, 0–1439) is night.
    pub fn contains(&self, minute: u16) -> bool {
        let (s, e) = (self.start_min, self.end_min);
        if s <= e {
            (s..e).contains(&minute)
        } else {
            minute >= s || minute < e
        }
    }

    /// `H-H` or `HH:MM-HH:MM` (`19-6`, `18:30-05:45`); `None` for anything else, or a span
    /// that starts where it ends.
    pub fn parse(text: &str) -> Option<Self> {
        let (a, b) = text.trim().split_once('-')?;
        let (start_min, end_min) = (parse_clock(a)?, parse_clock(b)?);
        (start_min != end_min).then_some(Self { start_min, end_min })
    }
}

/// `H`, `HH`, `H:MM` or `HH:MM` (24-hour) as minutes after midnight; `None` for anything else.
pub fn parse_clock(text: &str) -> Option<u16> {
    let text = text.trim();
    let (h, m) = match text.split_once(':') {
        Some((h, m)) if m.len() == 2 => (h, m),
        Some(_) => return None,
        None => (text, "0"),
    };
    let ok = |s: &str| !s.is_empty() && s.len() <= 2 && s.bytes().all(|b| b.is_ascii_digit());
    if !ok(h) || !ok(m) {
        return None;
    }
    let (h, m): (u16, u16) = (h.parse().ok()?, m.parse().ok()?);
    (h < 24 && m < 60).then_some(h * 60 + m)
}

/// What tells the time of day for the clock's half of the day/night choice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Clock {
    /// The system's clock, in its local time zone (the offset from UTC taken when the family is
    /// built).
    System,
    /// A fixed time of day, minutes after midnight: the capture time of a replayed recording
    /// (`--clock HH:MM`).
    At(u16),
}

impl Clock {
    /// Its reading now, minutes after midnight; `utc_offset_s` is the local zone's offset for
    /// [`Clock::System`].
    pub fn minute_of_day(&self, utc_offset_s: i64) -> u16 {
        match *self {
            Clock::At(m) => m,
            Clock::System => {
                let secs = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map(|d| d.as_secs() as i64)
                    .unwrap_or(0);
                ((secs + utc_offset_s).rem_euclid(86_400) / 60) as u16
            }
        }
    }
}

/// The local time zone's offset from UTC now, seconds (0 where the system has no zone set).
pub fn local_utc_offset_s() -> i64 {
    i64::from(chrono::Local::now().offset().local_minus_utc())
}

/// A landing-marker family: what a family implements (see the module docs). The detector
/// holds it through [`AnyFamily`], made by [`plug`].
pub trait MarkerFamily: Send + Sync + 'static {
    /// Something in the frame that may be the marker (stage 1's output), and, identified, the
    /// marker with its orientation fixed (stage 2's).
    type Candidate: Clone + std::fmt::Debug + Send + Sync + 'static;
    /// The family's own buffers and per-frame state, lent back to it in [`Scratch::own`] on
    /// every call; one per detector.
    type Scratch: Clone + std::fmt::Debug + Default + Send + Sync + 'static;

    /// The family's name in the `detect` contract.
    fn name(&self) -> &'static str;

    /// Side of the marker's square, metres: the printed texture covers [−S/2, S/2]².
    fn side_m(&self) -> f64;

    /// The printable marker as an N×N image covering the whole square (see the contract in
    /// [`crate::detector`]): texel (c, r) covers X = (c + 0.5)/N·S − S/2, Y = S/2 − (r + 0.5)/N·S.
    fn texture(&self, px: usize) -> GrayImage;

    /// The marker as an SVG document, in millimetres.
    fn svg(&self) -> String;

    /// The printable marker in colour (the same texels as [`Self::texture`]), for a family
    /// whose print is coloured; `None` (the default) where the gray texture is the print.
    fn texture_rgb(&self, _px: usize) -> Option<RgbImage> {
        None
    }

    /// The 3D keypoints in the marker frame, metres, in the order [`Self::keypoints`] returns them.
    fn keypoints_m(&self) -> &[Vector3<f64>];

    /// n when the marker looks the same after a turn of 360°/n about its normal (the pose is then
    /// ambiguous by those turns); 1, the default, for a marker whose yaw is unambiguous.
    fn rotational_symmetry(&self) -> usize {
        1
    }

    /// What the family reads of a frame; the default: the gray view only.
    fn reads(&self) -> Reads {
        Reads::Gray
    }

    /// Called at the start of every frame, before stage 1: a family clears its per-frame
    /// notes here. The default does nothing.
    fn start_frame(&self, _scratch: &mut Scratch<Self::Scratch>) {}

    /// Stage 1: candidate shapes in the frame, appended to `out` (cleared by the caller).
    fn candidates(
        &self,
        frame: &Input<'_>,
        scratch: &mut Scratch<Self::Scratch>,
        out: &mut Vec<Self::Candidate>,
    );

    /// Stage 2: verifies a candidate and fixes its orientation; `None` when it is not the marker.
    /// `scratch` holds what stage 1 left in it (for example a preprocessed copy of the frame).
    fn identify(
        &self,
        frame: &Input<'_>,
        scratch: &mut Scratch<Self::Scratch>,
        candidate: &Self::Candidate,
    ) -> Option<Identified<Self::Candidate>>;

    /// Stage 3: refined keypoints paired with marker points, appended to `out` (cleared first).
    /// Returns false when refinement fails.
    fn keypoints(
        &self,
        frame: &Input<'_>,
        camera: &Camera,
        identified: &Identified<Self::Candidate>,
        scratch: &mut Scratch<Self::Scratch>,
        out: &mut Vec<Correspondence>,
    ) -> bool;

    /// Called once per frame after the pose stage with the detection's pose, if any; a family may
    /// record what it learned in its own scratch. The default does nothing.
    fn frame_done(&self, _pose: Option<&MarkerToCamera>, _scratch: &mut Scratch<Self::Scratch>) {}

    /// Called when stages 1–4 found no marker: whether the family searched only part of the
    /// frame for candidates (a coarse search first, then regions one by one) and would search
    /// on, as the next [`Self::candidates`] call of this frame then does (at most
    /// [`crate::detector::MAX_SEARCH_ROUNDS`] rounds a frame). The default: no.
    fn widen_search(&self, _scratch: &mut Scratch<Self::Scratch>) -> bool {
        false
    }

    /// The reprojection check's limit for the `identified` candidate's pose, pixels, given the
    /// detector's own (`DetectorParams::max_reproj_err_px`): a family whose identification
    /// already excludes look-alikes may allow more where its keypoints are known to shift (the
    /// `sectors` fans' ends under motion blur). The default: the detector's.
    fn max_reproj_err_px(
        &self,
        _identified: &Identified<Self::Candidate>,
        _scratch: &Scratch<Self::Scratch>,
        detector_px: f64,
    ) -> f64 {
        detector_px
    }

    /// Whether the family gives its pose through [`Self::direct_pose`] alone: the detector then
    /// skips the planar solver (for keypoints off one plane, or a family with a minimal solver
    /// of its own, as `leds`' isosceles P3P). The default: no.
    fn solves_own_pose(&self) -> bool {
        false
    }

    /// Instead of stages 3–4, optional: a pose measured without PnP on the keypoints (the
    /// helipad's, from its ring's conic), tried for a candidate whose keypoints failed or whose
    /// keypoint pose failed the reprojection check. The keypoints as the family saw them go into `out`
    /// (cleared first; the detection reports them); the estimate's `reproj_err_px` is the RMS
    /// image residual of the evidence the pose was measured from, which the detector's
    /// reprojection check applies to. The default has none.
    fn direct_pose(
        &self,
        _frame: &Input<'_>,
        _camera: &Camera,
        _identified: &Identified<Self::Candidate>,
        _scratch: &mut Scratch<Self::Scratch>,
        _out: &mut Vec<Correspondence>,
    ) -> Option<PoseEstimate> {
        None
    }

    /// The covariance of the final pose `estimate`, solved from `corrs` (the keypoints, then
    /// any outline points the family added); the default keeps the solver's, which counts
    /// every point's full image residual. A family whose outline points lie on curves, and so
    /// fix the pose only across them, gives its own.
    fn covariance(
        &self,
        _camera: &Camera,
        _corrs: &[Correspondence],
        estimate: &PoseEstimate,
        _scratch: &mut Scratch<Self::Scratch>,
    ) -> Option<nalgebra::Matrix6<f64>> {
        estimate.covariance
    }

    /// Stage 3b, optional: improves the keypoints in `out` once a pose is known (for example the
    /// perspective bias of circle centres) and returns true when it changed them, so that the
    /// pose is solved again. The default changes nothing.
    fn refine_keypoints(
        &self,
        _camera: &Camera,
        _identified: &Identified<Self::Candidate>,
        _pose: &MarkerToCamera,
        _scratch: &mut Scratch<Self::Scratch>,
        _out: &mut Vec<Correspondence>,
    ) -> bool {
        false
    }

    /// What the family reports about the frame just processed, into `out` (empty), in the
    /// order the output line shows them. The default reports nothing.
    fn notes(&self, _scratch: &Scratch<Self::Scratch>, _out: &mut Notes) {}
}

/// A family as the detector and the renderer hold it: the family, its buffers and its
/// candidate lists, behind a trait object (made by [`plug`]). The detector speaks to its
/// candidates by index, so it never sees their type.
pub trait AnyFamily: Send + Sync {
    /// See [`MarkerFamily::name`].
    fn name(&self) -> &'static str;
    /// See [`MarkerFamily::side_m`].
    fn side_m(&self) -> f64;
    /// See [`MarkerFamily::texture`].
    fn texture(&self, px: usize) -> GrayImage;
    /// See [`MarkerFamily::svg`].
    fn svg(&self) -> String;
    /// See [`MarkerFamily::texture_rgb`].
    fn texture_rgb(&self, px: usize) -> Option<RgbImage>;
    /// See [`MarkerFamily::keypoints_m`].
    fn keypoints_m(&self) -> &[Vector3<f64>];
    /// See [`MarkerFamily::rotational_symmetry`].
    fn rotational_symmetry(&self) -> usize;
    /// See [`MarkerFamily::reads`].
    fn reads(&self) -> Reads;
    /// The frame's context, which the detector fills in.
    fn context_mut(&mut self) -> &mut FrameContext;
    /// The frame's context.
    fn context(&self) -> &FrameContext;
    /// See [`MarkerFamily::start_frame`].
    fn start_frame(&mut self);
    /// Stage 1 into the family's own list; how many candidates it found.
    fn candidates(&mut self, frame: &Input<'_>) -> usize;
    /// Stage 2 on every candidate, the identified ones sorted best first (ties in candidate
    /// order); how many passed.
    fn identify(&mut self, frame: &Input<'_>) -> usize;
    /// Stage 3 on the `k`-th identified candidate (best first).
    fn keypoints(
        &mut self,
        k: usize,
        frame: &Input<'_>,
        camera: &Camera,
        out: &mut Vec<Correspondence>,
    ) -> bool;
    /// See [`MarkerFamily::refine_keypoints`], for the `k`-th identified candidate.
    fn refine_keypoints(
        &mut self,
        k: usize,
        camera: &Camera,
        pose: &MarkerToCamera,
        out: &mut Vec<Correspondence>,
    ) -> bool;
    /// See [`MarkerFamily::max_reproj_err_px`], for the `k`-th identified candidate
    /// (`detector_px` where there is none).
    fn max_reproj_err_px(&self, k: usize, detector_px: f64) -> f64;
    /// See [`MarkerFamily::solves_own_pose`].
    fn solves_own_pose(&self) -> bool;
    /// See [`MarkerFamily::direct_pose`], for the `k`-th identified candidate.
    fn direct_pose(
        &mut self,
        k: usize,
        frame: &Input<'_>,
        camera: &Camera,
        out: &mut Vec<Correspondence>,
    ) -> Option<PoseEstimate>;
    /// See [`MarkerFamily::covariance`].
    fn covariance(
        &mut self,
        camera: &Camera,
        corrs: &[Correspondence],
        estimate: &PoseEstimate,
    ) -> Option<nalgebra::Matrix6<f64>>;
    /// See [`MarkerFamily::widen_search`].
    fn widen_search(&mut self) -> bool;
    /// See [`MarkerFamily::frame_done`].
    fn frame_done(&mut self, pose: Option<&MarkerToCamera>);
    /// See [`MarkerFamily::notes`].
    fn notes(&self) -> Notes;
    /// The family's own scratch ([`MarkerFamily::Scratch`]), to be downcast by code that knows
    /// the family (tests reading its typed per-frame state).
    fn own_scratch(&self) -> &dyn std::any::Any;
}

/// A family ready for a [`crate::detector::Detector`] (or the renderer): it gets its own
/// buffers and candidate lists.
pub fn plug<F: MarkerFamily>(family: F) -> Box<dyn AnyFamily> {
    Box::new(Plugged {
        family,
        scratch: Scratch::default(),
        candidates: Vec::new(),
        identified: Vec::new(),
    })
}

/// A family with its buffers: the [`AnyFamily`] made by [`plug`].
struct Plugged<F: MarkerFamily> {
    family: F,
    scratch: Scratch<F::Scratch>,
    candidates: Vec<F::Candidate>,
    identified: Vec<Identified<F::Candidate>>,
}

impl<F: MarkerFamily> AnyFamily for Plugged<F> {
    fn name(&self) -> &'static str {
        self.family.name()
    }

    fn side_m(&self) -> f64 {
        self.family.side_m()
    }

    fn texture(&self, px: usize) -> GrayImage {
        self.family.texture(px)
    }

    fn svg(&self) -> String {
        self.family.svg()
    }

    fn texture_rgb(&self, px: usize) -> Option<RgbImage> {
        self.family.texture_rgb(px)
    }

    fn keypoints_m(&self) -> &[Vector3<f64>] {
        self.family.keypoints_m()
    }

    fn rotational_symmetry(&self) -> usize {
        self.family.rotational_symmetry()
    }

    fn reads(&self) -> Reads {
        self.family.reads()
    }

    fn context_mut(&mut self) -> &mut FrameContext {
        &mut self.scratch.context
    }

    fn context(&self) -> &FrameContext {
        &self.scratch.context
    }

    fn start_frame(&mut self) {
        self.family.start_frame(&mut self.scratch);
    }

    fn candidates(&mut self, frame: &Input<'_>) -> usize {
        self.candidates.clear();
        self.family
            .candidates(frame, &mut self.scratch, &mut self.candidates);
        self.candidates.len()
    }

    fn identify(&mut self, frame: &Input<'_>) -> usize {
        self.identified.clear();
        for c in &self.candidates {
            if let Some(id) = self.family.identify(frame, &mut self.scratch, c) {
                self.identified.push(id);
            }
        }
        // Best first, ties in candidate order: an insertion sort (a handful of entries; the
        // library's stable sort may take a buffer from the heap).
        for i in 1..self.identified.len() {
            let mut j = i;
            while j > 0 && self.identified[j - 1].score < self.identified[j].score {
                self.identified.swap(j - 1, j);
                j -= 1;
            }
        }
        self.identified.len()
    }

    fn keypoints(
        &mut self,
        k: usize,
        frame: &Input<'_>,
        camera: &Camera,
        out: &mut Vec<Correspondence>,
    ) -> bool {
        out.clear();
        let Some(id) = self.identified.get(k) else {
            return false;
        };
        self.family
            .keypoints(frame, camera, id, &mut self.scratch, out)
    }

    fn refine_keypoints(
        &mut self,
        k: usize,
        camera: &Camera,
        pose: &MarkerToCamera,
        out: &mut Vec<Correspondence>,
    ) -> bool {
        let Some(id) = self.identified.get(k) else {
            return false;
        };
        self.family
            .refine_keypoints(camera, id, pose, &mut self.scratch, out)
    }

    fn max_reproj_err_px(&self, k: usize, detector_px: f64) -> f64 {
        match self.identified.get(k) {
            Some(id) => self
                .family
                .max_reproj_err_px(id, &self.scratch, detector_px),
            None => detector_px,
        }
    }

    fn solves_own_pose(&self) -> bool {
        self.family.solves_own_pose()
    }

    fn direct_pose(
        &mut self,
        k: usize,
        frame: &Input<'_>,
        camera: &Camera,
        out: &mut Vec<Correspondence>,
    ) -> Option<PoseEstimate> {
        out.clear();
        let id = self.identified.get(k)?;
        self.family
            .direct_pose(frame, camera, id, &mut self.scratch, out)
    }

    fn covariance(
        &mut self,
        camera: &Camera,
        corrs: &[Correspondence],
        estimate: &PoseEstimate,
    ) -> Option<nalgebra::Matrix6<f64>> {
        self.family
            .covariance(camera, corrs, estimate, &mut self.scratch)
    }

    fn widen_search(&mut self) -> bool {
        self.family.widen_search(&mut self.scratch)
    }

    fn frame_done(&mut self, pose: Option<&MarkerToCamera>) {
        self.family.frame_done(pose, &mut self.scratch);
    }

    fn notes(&self) -> Notes {
        let mut out = Notes::default();
        self.family.notes(&self.scratch, &mut out);
        out
    }

    fn own_scratch(&self) -> &dyn std::any::Any {
        &self.scratch.own
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn night_hours_and_clock_times_parse_and_wrap_through_midnight() {
        assert_eq!(parse_clock("7"), Some(420));
        assert_eq!(parse_clock("07:05"), Some(425));
        assert_eq!(parse_clock("23:59"), Some(1439));
        for bad in ["24", "12:60", "1:5", "", "ab", "-1", "12:5x", "123"] {
            assert_eq!(parse_clock(bad), None, "{bad:?}");
        }
        let night = NightHours::parse("19-6").unwrap();
        assert_eq!(night, NightHours::default());
        for (minute, is_night) in [
            (18 * 60 + 59, false),
            (19 * 60, true),
            (0, true),
            (359, true),
            (360, false),
            (720, false),
        ] {
            assert_eq!(night.contains(minute), is_night, "{minute}");
        }
        // A span within one day.
        let evening = NightHours::parse("18:30-23:15").unwrap();
        assert!(evening.contains(18 * 60 + 30) && !evening.contains(23 * 60 + 15));
        assert!(!evening.contains(60));
        for bad in ["19", "6-6", "19-25", "a-b", "19:00-"] {
            assert_eq!(NightHours::parse(bad), None, "{bad:?}");
        }
        assert_eq!(Clock::At(321).minute_of_day(0), 321);
        assert!(Clock::System.minute_of_day(local_utc_offset_s()) < 1440);
    }

    #[test]
    fn note_names_are_the_serde_names() {
        use crate::geometry::AltitudePhase;
        fn same<T: Serialize>(v: T, name: &str) {
            assert_eq!(serde_json::to_string(&v).unwrap(), format!("\"{name}\""));
        }
        for l in [LightMode::Day, LightMode::Night, LightMode::Auto] {
            same(l, l.name());
        }
        for p in [
            AltitudePhase::Approaching,
            AltitudePhase::Hovering,
            AltitudePhase::Descending,
            AltitudePhase::TouchDown,
        ] {
            same(p, p.name());
        }
        use concentric::MarkerLevel;
        for l in [MarkerLevel::Outer, MarkerLevel::Inner, MarkerLevel::Both] {
            same(l, l.name());
        }
        use helipad::PoseMethod;
        for m in [
            PoseMethod::Keypoints,
            PoseMethod::KeypointsAndConic,
            PoseMethod::Conic,
        ] {
            same(m, m.name());
        }
    }

    #[test]
    fn notes_keep_their_order_and_replace_in_place() {
        let mut n = Notes::default();
        n.set("b", NoteValue::Text("x"));
        n.set("a", NoteValue::Number(1.5));
        n.set("b", NoteValue::Text("y"));
        n.set_text("c", None);
        n.set("d", NoteValue::Number(f64::NAN));
        assert_eq!(n.text("b"), Some("y"));
        assert_eq!(n.get("a"), Some(NoteValue::Number(1.5)));
        assert_eq!(n.get("c"), None);
        assert_eq!(
            serde_json::to_string(&n).unwrap(),
            r#"{"b":"y","a":1.5,"d":null}"#
        );
    }
}
