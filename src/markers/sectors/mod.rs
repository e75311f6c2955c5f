//! The `sectors` marker (paper 001, issue 25): fan-shaped black and white areas in three
//! zones about the centre, read by adaptive template matching and the profile checker.
//!
//! The family ([`SectorMarker`], `--family sectors`): paper 001's day path and its night path,
//! the one or the other per frame as [`SectorParams::mode`] says (in `auto`, night where the
//! clock says night and the frame is dark: section 3.1, [`SectorMarker::is_night`]). By day a
//! frame is searched in one of two ways:
//!
//! - **Tracked** (after a frame whose pose was accepted): paper 001's adaptive template
//!   matching ([`atm`]) of the last accepted frame's quarter-frame template in a (w + 2m)²
//!   region about where the last pose puts the marker, then the profile checker
//!   ([`search::read_at`]) at the match over zone 2's radii as the pose sizes them. Seen more
//!   than 25° from square-on, the frame is first resampled square-on through the last pose
//!   ([`rectify`]); partly hidden or partly out of the frame, the fan edges are found there one
//!   by one ([`partial`]).
//! - **Acquired** (beyond the paper, which needs the GPS altitude): candidate centres where a
//!   ring crosses zone 1's eight fans ([`rings`], on the half and the quarter frame), then the
//!   profile checker over all radii at the best of them; where its circles do not read, the
//!   fans' edges voted for at full resolution about it ([`search::vote_centres`]) put it right
//!   first.
//!
//! At night ([`night`], section 3.3), tracked in a region about where the last pose puts the
//! marker, else over the whole frame: the region halved, thresholded (from its histogram, as
//! the paper; over the whole frame at a ratio to the local mean first, which a lamp's fall-off
//! does not move), its isolated noise points removed by the hit-and-miss transform, dilated and
//! cut into components; at the centroids of the squarest, the profile checker over the radii
//! their extents (or the last pose) allow, a reading kept where the direction from the arc AB
//! of the widest white sub-profile at 0.4 of the width (the paper's K) agrees with it. No
//! template and no Kalman filter at night (the paper's Figure 8); `run` reports the centre as
//! measured there.
//!
//! Identification: zone 1 about the found centre must cross its eight fans, and with the
//! altitude known the marker's size must agree with it (a smaller copy of the print reads like
//! the marker farther away). Of several, the largest first. Keypoints
//! ([`corners`]): the fourteen fan edges' lines from the circles across zone 2, the outer
//! circle's image from the black slices' outer arcs, and where each edge meets it, with the
//! centre: fifteen points of known marker coordinates for the shared planar pose.
//!
//! # The geometry (units of the side S; marker frame X right, Y up, the print's face +Z)
//!
//! Paper 001 (section 3.2.1, Figure 2): a 1 m × 1 m square holding three circles, the area
//! between them evenly divided into 8 fan-shaped areas with black and white evenly distributed;
//! about the centre 7 white fans and one black (the direction); a circle about the centre (the
//! profile) crosses 14 sub-profiles, 7 black of similar width and 7 white of which one (P2–P3)
//! is wider; its keypoints P2, P4, P9, P13 lie at (±0.175, ±0.35) m (Table 6). Our choice:
//!
//! - **Zone 0**, radius < [`R1`] = 0.15: 8 fans of 45° centred on 0°, 45°, …; the fan centred on
//!   +X (−22.5° to 22.5°) black, the other 7 white.
//! - **Zone 1**, [`R1`] to [`R2`] = 0.30: the same 8 fans, alternately white (the one on +X)
//!   and black: a black fan always between two white ones.
//! - **Zone 2**, [`R2`] to [`R3`] = 0.48, the profile's zone: the 8 fans whose edges run to the
//!   square's corners and the middles of its sides, each halved, black and white, by the ray
//!   to the middle of its stretch of the square's edge (the 16 rays meet the square's perimeter
//!   every S/4: slices of 26.6° and 18.4°); the 16 slices alternate black and white
//!   but for one black slice left white ([`WIDE_SLICE`]), which with its two white neighbours
//!   makes the wide white sub-profile. A circle in zone 2 crosses 14 sub-profiles: 7 black
//!   (18.4° and 26.6° wide in turn) and 7 white, one of them 71.6° wide, from 333.4° to 45°.
//! - Outside [`R3`], white to the square's edge.
//!
//! The four points of Table 6 are where the rays to (±0.25, ±0.5)·S cross the profile circle
//! of radius [`PROFILE_RADIUS`] = 0.7·|(0.25, 0.5)| ≈ 0.391: (±0.175, ±0.35) for S = 1 m. They
//! are the sub-profile boundaries at 63.4°, 116.6°, 243.4° and 296.6°. The paper's labels for
//! them (P2, P4, P9, P13) cannot all be boundaries of one 14-sub-profile circle numbered in
//! turn with blacks of similar width (their spacing, 2, 5, 4 and 3 sub-profiles over 53° and
//! 127° alternately, needs whites of negative width), so we keep the text's numbering: the
//! boundaries counter-clockwise with the wide white sub-profile from P2 (333.4°) to P3 (45°),
//! which puts Table 6's points at P4, P6, P12 and P14 (see [`SectorLayout::boundary_deg`]).

pub mod atm;
pub mod corners;
pub mod night;
pub mod partial;
pub mod profile;
pub mod rectify;
pub mod rings;
pub mod search;

use std::f64::consts::TAU;

use nalgebra::{Vector2, Vector3};

use self::atm::{reduce2, reduce4, Matcher};
use self::corners::{CornerScratch, Corners};
use self::night::{arc_direction, binarise, binarise_local, segment, threshold_of, NightScratch};
use self::partial::{Partial, PartialScratch};
use self::rectify::Rectifier;
use self::rings::{ring_centres, RingParams, RingScratch};
use self::search::{read_at, vote_centres, Found, Peak, ReadScratch, VoteParams, VoteScratch};
use super::{
    check_positive, choose_light, local_utc_offset_s, Clock, Identified, Input, LightMode,
    MarkerError, MarkerFamily, NightHours, NoteValue, Notes, Scratch,
};
use crate::geometry::{Camera, MarkerToCamera};
use crate::image::{GrayImage, ImageView};
use crate::pose::Correspondence;

/// Outer radius of zone 0 (the direction's black fan), units of S.
pub const R1: f64 = 0.15;
/// Outer radius of zone 1 (8 fans alternately white and black), units of S.
pub const R2: f64 = 0.30;
/// Outer radius of zone 2 (the profile's 16 slices), units of S.
pub const R3: f64 = 0.48;
/// The profile circle through Table 6's keypoints: 0.7 of the way to (0.25, 0.5), units of S.
pub const PROFILE_RADIUS: f64 = 0.391_311_896_062_463_2;
/// Zone 2's slice left white (slice k runs from ray k to ray k + 1, counter-clockwise; ray 0 on
/// +X): with slices 15 and 1 it makes the wide white sub-profile.
pub const WIDE_SLICE: usize = 0;
/// Sub-profiles a circle in zone 2 crosses.
pub const SUB_PROFILES: usize = 14;

/// The angle of zone 2's ray `k` (0..16), radians in [0, 2π): toward the point of the square's
/// perimeter S/4·k along it counter-clockwise from the middle of the right side.
pub fn ray_angle(k: usize) -> f64 {
    // The perimeter points, units of S, from (0.5, 0) counter-clockwise every 0.25.
    const P: [(f64, f64); 16] = [
        (0.5, 0.0),
        (0.5, 0.25),
        (0.5, 0.5),
        (0.25, 0.5),
        (0.0, 0.5),
        (-0.25, 0.5),
        (-0.5, 0.5),
        (-0.5, 0.25),
        (-0.5, 0.0),
        (-0.5, -0.25),
        (-0.5, -0.5),
        (-0.25, -0.5),
        (0.0, -0.5),
        (0.25, -0.5),
        (0.5, -0.5),
        (0.5, -0.25),
    ];
    let (x, y) = P[k % 16];
    y.atan2(x).rem_euclid(TAU)
}

/// The `sectors` marker of side S.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectorLayout {
    /// Side of the square, metres.
    pub side_m: f64,
}

impl SectorLayout {
    /// Whether the print is white at (`x`, `y`), metres in the marker frame.
    pub fn is_white(&self, x: f64, y: f64) -> bool {
        let (u, v) = (x / self.side_m, y / self.side_m);
        if u.abs() > 0.5 || v.abs() > 0.5 {
            return true;
        }
        let r = u.hypot(v);
        let a = v.atan2(u).rem_euclid(TAU);
        // The fan of zones 0 and 1: k = round(a / 45°), the one on +X is 0.
        let fan = ((a / (TAU / 8.0)).round() as usize) % 8;
        if r < R1 {
            fan != 0
        } else if r < R2 {
            fan.is_multiple_of(2)
        } else if r < R3 {
            let slice = zone2_slice(a);
            slice % 2 == 1 || slice == WIDE_SLICE
        } else {
            true
        }
    }

    /// The print as a `px`×`px` gray image (the texel convention of
    /// [`super::MarkerFamily::texture`]: texel (c, r) covers X = (c + 0.5)/N·S − S/2,
    /// Y = S/2 − (r + 0.5)/N·S), its edges anti-aliased.
    pub fn texture(&self, px: usize) -> GrayImage {
        super::render_print(px, self.side_m, |x, y| self.is_white(x, y))
    }

    /// The print as an SVG document, millimetres (y down: marker Y = +S/2 is the top).
    pub fn svg(&self) -> String {
        let s = self.side_m * 1000.0;
        let c = s / 2.0;
        let mut out = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{s}mm\" height=\"{s}mm\" \
             viewBox=\"0 0 {s} {s}\">\n<rect x=\"0\" y=\"0\" width=\"{s}\" height=\"{s}\" \
             fill=\"#fff\"/>\n"
        );
        // An annular sector from a0 to a1 (radians, counter-clockwise in the marker frame)
        // between radii r0 and r1 (mm): y is flipped, so the arcs sweep clockwise on the page.
        let sector = |out: &mut String, a0: f64, a1: f64, r0: f64, r1: f64| {
            let p = |r: f64, a: f64| (c + r * a.cos(), c - r * a.sin());
            let large = u8::from(a1 - a0 > std::f64::consts::PI);
            let (x0, y0) = p(r1, a0);
            let (x1, y1) = p(r1, a1);
            let (x2, y2) = p(r0, a1);
            let (x3, y3) = p(r0, a0);
            if r0 > 0.0 {
                out.push_str(&format!(
                    "<path d=\"M {x0:.4} {y0:.4} A {r1:.4} {r1:.4} 0 {large} 0 {x1:.4} {y1:.4} \
                     L {x2:.4} {y2:.4} A {r0:.4} {r0:.4} 0 {large} 1 {x3:.4} {y3:.4} Z\" \
                     fill=\"#000\"/>\n"
                ));
            } else {
                out.push_str(&format!(
                    "<path d=\"M {c:.4} {c:.4} L {x0:.4} {y0:.4} A {r1:.4} {r1:.4} 0 {large} 0 \
                     {x1:.4} {y1:.4} Z\" fill=\"#000\"/>\n"
                ));
            }
        };
        let eighth = TAU / 8.0;
        // Zone 0: the fan on +X.
        sector(&mut out, -eighth / 2.0, eighth / 2.0, 0.0, R1 * s);
        // Zone 1: the odd fans.
        for k in (1..8).step_by(2) {
            let mid = k as f64 * eighth;
            sector(
                &mut out,
                mid - eighth / 2.0,
                mid + eighth / 2.0,
                R1 * s,
                R2 * s,
            );
        }
        // Zone 2: the even slices but the wide one.
        for k in (0..16).step_by(2).filter(|&k| k != WIDE_SLICE) {
            let (a0, a1) = (ray_angle(k), ray_angle(k + 1));
            let a1 = if a1 <= a0 { a1 + TAU } else { a1 };
            sector(&mut out, a0, a1, R2 * s, R3 * s);
        }
        out.push_str("</svg>\n");
        out
    }

    /// The counter-clockwise angle of boundary Pₙ (`n` in 1..=14, see the module docs) on a
    /// circle in zone 2, degrees in [0, 360): the wide white sub-profile runs from P2 to P3.
    pub fn boundary_deg(n: usize) -> f64 {
        // The wide white spans slices 15, 0 and 1 (rays 0 and 1 lie inside it): P2 is ray 15,
        // P3 ray 2, and on from there; P1 is ray 14.
        let ray = match n.clamp(1, SUB_PROFILES) {
            1 => 14,
            2 => 15,
            n => n - 1,
        };
        ray_angle(ray).to_degrees()
    }

    /// Where boundary Pₙ crosses the profile circle ([`PROFILE_RADIUS`]), metres.
    pub fn profile_point_m(&self, n: usize) -> (f64, f64) {
        let a = Self::boundary_deg(n).to_radians();
        let r = PROFILE_RADIUS * self.side_m;
        (r * a.cos(), r * a.sin())
    }
}

/// Zone 2's slice holding the angle `a` (radians in [0, 2π)).
fn zone2_slice(a: f64) -> usize {
    (0..16)
        .find(|&k| {
            let (a0, a1) = (ray_angle(k), ray_angle(k + 1));
            if a1 > a0 {
                a >= a0 && a < a1
            } else {
                a >= a0 || a < a1
            }
        })
        .unwrap_or(0)
}

/// ATM's template is at most this many quarter-frame pixels wide (a marker over 660 px across
/// is matched by its middle).
pub const MAX_TEMPLATE_PX: usize = 160;

/// Zone 1's ring radii on the half frame, its pixels.
const HALF_RADII: [f64; 2] = [4.0, 6.4];
/// Zone 1's ring radii on the quarter frame, its pixels.
const QUARTER_RADII: [f64; 4] = [5.1, 8.2, 13.1, 21.0];

/// Of an acquisition's peaks, the first this many are voted on again at full resolution
/// when their circles do not read ([`SectorMarker::refine_and_read`]).
const REFINED_PEAKS: usize = 4;
/// The side of that vote's window, pixels: a reduced peak's error (a quarter pixel or so is 4
/// px) and the reach of a small marker's zone 0 and 1 edges about it.
const REFINE_WINDOW_PX: usize = 64;

/// With the altitude known, a candidate's side over the side the altitude gives a marker seen
/// from straight above must lie in this range: as small as 0.55 of it (a view 50° off the
/// nadir, and the candidate's side measured to ±10%), as large as 1.6 (the altitude a little
/// high, or the marker on a raised pad).
const ALTITUDE_SCALE: (f64, f64) = (0.55, 1.6);

/// A tracked marker seen more than this far from square-on (its normal against the line of
/// sight, degrees) is read in the frame resampled square-on through the last pose
/// ([`rectify`]).
const RECTIFY_TILT_DEG: f64 = 25.0;

/// The middle of zone 1's fan edges' offsets from where zone 2's edges put them must be
/// within this many degrees ([`SectorMarker::zone1_reads`]; on the flights 0.1–4.5° for the
/// marker, 13–15° for a chessboard that read as it).
const ZONE1_EDGE_DEG: f64 = 6.0;

/// A pose from a whole reading passes the reprojection check within this share of the
/// marker's width in the image (where that is over the detector's limit): 10–15 px of motion
/// blur across a 100 px marker (`blur-fast`) shift where its fan edges meet the outer circle by
/// 2–3 px, to either side along the circle in turn, for an RMS of 2.1–2.4 px.
const BLUR_REPROJ_SHARE: f64 = 0.03;

/// The square-on patch's side, pixels: about the marker's largest projected side, within these.
const RECTIFIED_PX: (usize, usize) = (96, 256);

/// The night path's components cover at least this many pixels of the frame.
const NIGHT_MIN_AREA_PX: usize = 96;
/// And extend this far at least, pixels (a marker of about 14 px).
const NIGHT_MIN_EXTENT_PX: f64 = 14.0;
/// The night path's local threshold: the window's side, pixels of the frame.
const NIGHT_WINDOW_PX: usize = 62;
/// And the least level of a white pixel (the dark sensor's floor).
const NIGHT_FLOOR: u8 = 6;
/// Paper 001's night profile: at this fraction of the marker's width.
const NIGHT_PROFILE: f64 = 0.4;

/// The night path's thresholds (each [`NightCut`] once a frame at most).
const NIGHT_CUTS: usize = 3;

/// How the night path binarises the region.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum NightCut {
    /// At Otsu's level of the region's histogram.
    Histogram,
    /// At Otsu's level of the histogram above the last.
    AboveHistogram,
    /// At a ratio to the local mean.
    Local,
}

/// Parameters of the `sectors` family.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectorParams {
    /// Acquisition's candidate centres: zone 1's rings.
    pub rings: RingParams,
    /// The vote for the fans' meeting point, at full resolution about a candidate whose
    /// circles did not read.
    pub vote: VoteParams,
    /// ATM's search margin, quarter-frame pixels: a (w + 2m)² region about the predicted
    /// centre is searched for the w×w template, m this plus w/8.
    pub atm_margin_px: usize,
    /// Least correlation coefficient for ATM's match to be the guess; below it the predicted
    /// centre is.
    pub min_atm_score: f64,
    /// Day, night or the choice per frame (paper 001, section 3.1: night where the clock says
    /// night and the frame is dark).
    pub mode: LightMode,
    /// The clock's night.
    pub night_hours: NightHours,
    /// What tells the time of day.
    pub clock: Clock,
    /// The frame is dark below this mean gray level, light above `day_above` (in between, as
    /// the frame before).
    pub night_below: f64,
    /// See `night_below`.
    pub day_above: f64,
    /// The night path's dilation, a (2·n + 1)² square on the reduced frame.
    pub night_dilate_px: usize,
    /// The night path's local threshold: white over this ratio to the local mean.
    pub night_ratio: f64,
    /// The night path reads at most this many of a threshold's largest components.
    pub night_blobs: usize,
    /// At night the direction from the arc AB (paper 001's, at 0.4 of the width) and the
    /// profile checker's must agree to this, degrees.
    pub max_arc_gap_deg: f64,
}

impl Default for SectorParams {
    fn default() -> Self {
        Self {
            rings: RingParams::default(),
            vote: VoteParams::default(),
            atm_margin_px: 8,
            min_atm_score: 0.5,
            mode: LightMode::Auto,
            night_hours: NightHours::default(),
            clock: Clock::System,
            night_below: 40.0,
            day_above: 60.0,
            night_dilate_px: 1,
            night_ratio: 1.3,
            night_blobs: 32,
            max_arc_gap_deg: 20.0,
        }
    }
}

/// A marker the profile checker read: where, and in which image (the frame, or the last pose's
/// square-on patch, [`rectify`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectorCandidate {
    /// The reading, in the pixels of the image it was read in.
    pub found: Found,
    /// Whether that image is the square-on patch (`SectorScratch`'s rectifier).
    pub rectified: bool,
    /// Whether it was read in part ([`partial`]): its keypoints are the scratch's.
    pub partial: bool,
}

/// How the marker was looked for in a frame (the `search` note).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SectorSearch {
    /// Not found.
    #[default]
    None,
    /// About where the last pose puts it: ATM with the last accepted frame's template, then the
    /// profile checker at its match.
    Tracked,
    /// About where the last pose puts it, seen steeply: the frame resampled square-on through
    /// that pose, then the profile checker there.
    TrackedSquareOn,
    /// About where the last pose puts it, partly hidden or partly out of the frame: the fan
    /// edges found square-on near where the layout puts them.
    TrackedPartial,
    /// Over the whole frame: where rings cross zone 1's fans, then the profile checker over
    /// radii.
    Acquired,
    /// At night, about where the last pose puts it: the region segmented (paper 001's night
    /// path), then the profile checker at its components' centroids.
    NightTracked,
    /// At night over the whole frame: segmented, then the profile checker at its components'
    /// centroids.
    NightAcquired,
}

impl SectorSearch {
    /// Its name in the notes.
    pub fn name(&self) -> &'static str {
        match self {
            SectorSearch::None => "none",
            SectorSearch::Tracked => "tracked",
            SectorSearch::TrackedSquareOn => "tracked_square_on",
            SectorSearch::TrackedPartial => "tracked_partial",
            SectorSearch::Acquired => "acquired",
            SectorSearch::NightTracked => "night_tracked",
            SectorSearch::NightAcquired => "night_acquired",
        }
    }
}

/// The family's buffers and what it keeps from frame to frame.
#[derive(Clone, Debug, Default)]
pub struct SectorScratch {
    small: GrayImage,
    half: GrayImage,
    rings: RingScratch,
    votes: VoteScratch,
    peaks: Vec<Peak>,
    fine_peaks: Vec<Peak>,
    read: ReadScratch,
    corners: CornerScratch,
    values: Vec<f64>,
    subs: Vec<profile::SubProfile>,
    matcher: Matcher,
    rect: Rectifier,
    partial: PartialScratch,
    partial_found: Option<Partial>,
    /// This frame's second round: the tracked reading gave no pose, so straight to the
    /// partial reading.
    only_partial: bool,
    /// ATM's template (the quarter frame about the marker in the last accepted frame; empty
    /// for none) and the marker centre's offset from its top-left corner, full pixels.
    template: GrayImage,
    template_offset: Vector2<f64>,
    /// The template cut from this frame's keypoints, kept when the frame's pose is accepted.
    pending: GrayImage,
    pending_offset: Vector2<f64>,
    /// The last accepted pose.
    last: Option<MarkerToCamera>,
    /// How far the marker moved (its translation in the camera's frame, metres) from the
    /// accepted frame before the last to the last one, where both were accepted.
    moved: Option<Vector3<f64>>,
    /// How this frame was searched.
    pub search: SectorSearch,
    /// ATM's best score this frame.
    pub atm_score: Option<f64>,
    /// The keypoints found last.
    pub corners_found: Option<Corners>,
    night: NightScratch,
    /// The night path's guesses read this frame, with the sides their components gave.
    night_tried: Vec<(Vector2<f64>, f64)>,
    /// Whether this frame (or the last, before the choice) is processed as night.
    pub is_night: bool,
}

/// Paper 001's fan marker as a detection family.
#[derive(Clone, Debug)]
pub struct SectorMarker {
    layout: SectorLayout,
    params: SectorParams,
    keypoints_m: [Vector3<f64>; SUB_PROFILES + 1],
    /// The local time zone's offset from UTC when the family was built, seconds (for
    /// [`Clock::System`]).
    utc_offset_s: i64,
}

impl SectorMarker {
    /// The family for a marker of side `side_m` metres.
    pub fn new(side_m: f64, params: SectorParams) -> Result<Self, MarkerError> {
        check_positive("side_m", side_m)?;
        if !(-1.0..=1.0).contains(&params.min_atm_score) {
            return Err(MarkerError::Invalid {
                name: "min_atm_score",
                value: params.min_atm_score,
                must: "a correlation coefficient, in [-1, 1]",
            });
        }
        for (name, value) in [
            ("night_below", params.night_below),
            ("day_above", params.day_above),
        ] {
            if !(0.0..=255.0).contains(&value) {
                return Err(MarkerError::Invalid {
                    name,
                    value,
                    must: "a gray level, in [0, 255]",
                });
            }
        }
        if params.day_above < params.night_below {
            return Err(MarkerError::Invalid {
                name: "day_above",
                value: params.day_above,
                must: "at least night_below",
            });
        }
        let layout = SectorLayout { side_m };
        Ok(Self {
            layout,
            params,
            keypoints_m: corners::marker_points(&layout),
            utc_offset_s: match params.clock {
                Clock::System => local_utc_offset_s(),
                Clock::At(_) => 0,
            },
        })
    }

    /// The marker's geometry.
    pub fn layout(&self) -> SectorLayout {
        self.layout
    }

    /// The marker near where `pose` puts it in `frame` (seen through `camera`): ATM's match
    /// about the projected centre, then the profile checker there (or at the projected centre
    /// when ATM has no template or no good match).
    fn track(
        &self,
        frame: &ImageView<'_, u8>,
        camera: &Camera,
        pose: &MarkerToCamera,
        own: &mut SectorScratch,
    ) -> Option<SectorCandidate> {
        let (centre, lo, hi) = self.projected(camera, pose)?;
        if own.only_partial {
            return self.track_partial(frame, camera, pose, hi, own);
        }
        // Seen steeply (the marker's normal over RECTIFY_TILT_DEG from the line of sight):
        // square-on through the pose.
        let normal = pose.rotation * Vector3::z();
        let cos_tilt = normal.dot(&pose.translation.normalize()).abs();
        if cos_tilt < RECTIFY_TILT_DEG.to_radians().cos() {
            if let Some((c, s)) = self.square_on(frame, camera, pose, hi, false, own) {
                let found = read_at(
                    &own.rect.image.view(),
                    c,
                    (0.9 * R2 * s, 1.05 * R3 * s),
                    &mut own.read,
                );
                if let Some(found) = found {
                    own.search = SectorSearch::TrackedSquareOn;
                    return Some(SectorCandidate {
                        found,
                        rectified: true,
                        partial: false,
                    });
                }
            }
        }
        // Zone 2's radii as the pose puts them, a little in from either end (the circles
        // must stay in it for the run).
        let radii = (1.03 * R2 * lo, 0.97 * R3 * hi);
        let guess = self.atm(frame, centre, own);
        // Then where the last frame's motion carries it on (a marker kicked across the ground
        // moves several pixels a frame and turns faster than the template can follow).
        let ahead = || {
            let mut on = *pose;
            on.translation += own.moved?;
            let (c, lo, hi) = self.projected(camera, &on)?;
            ((c - centre).norm() > 1.0).then_some((c, (1.03 * R2 * lo, 0.97 * R3 * hi)))
        };
        let ahead = ahead();
        let found = guess
            .and_then(|g| read_at(frame, g, radii, &mut own.read))
            .or_else(|| read_at(frame, centre, radii, &mut own.read))
            .or_else(|| ahead.and_then(|(c, r)| read_at(frame, c, r, &mut own.read)));
        if let Some(found) = found {
            own.search = SectorSearch::Tracked;
            return Some(SectorCandidate {
                found,
                rectified: false,
                partial: false,
            });
        }
        self.track_partial(frame, camera, pose, hi, own)
    }

    /// Where `pose` puts the marker's centre in the image, and the least and the largest of
    /// its projected widths through the centre along its axes, pixels.
    fn projected(
        &self,
        camera: &Camera,
        pose: &MarkerToCamera,
    ) -> Option<(Vector2<f64>, f64, f64)> {
        let centre = camera.project(&pose.translation)?;
        let half = 0.5 * self.layout.side_m;
        let (mut lo, mut hi) = (f64::MAX, 0.0f64);
        for (x, y) in [(half, 0.0), (-half, 0.0), (0.0, half), (0.0, -half)] {
            let p = camera.project(&pose.apply(&Vector3::new(x, y, 0.0)))?;
            let d = 2.0 * (p - centre).norm();
            (lo, hi) = (lo.min(d), hi.max(d));
        }
        Some((centre, lo, hi))
    }

    /// Whether this frame is processed as night (paper 001, section 3.1): as the mode says, or
    /// in `auto` where the clock says night and the frame is dark (`was_night`: the frame
    /// before, for the brightness's hysteresis).
    pub fn is_night(&self, frame: &ImageView<'_, u8>, was_night: bool) -> bool {
        let p = &self.params;
        match p.mode {
            LightMode::Day => false,
            LightMode::Night => true,
            LightMode::Auto => {
                p.night_hours
                    .contains(p.clock.minute_of_day(self.utc_offset_s))
                    && choose_light(frame, was_night, p.night_below, p.day_above)
            }
        }
    }

    /// Paper 001's night path ([`night`]) into `out`: the region about `last` (the last pose's
    /// centre and its least and largest projected widths, pixels; the whole frame without one)
    /// reduced, thresholded (its histogram's levels, or a ratio to the local mean), cleaned,
    /// dilated and cut into components; at the centroids of the squarest (then their boxes'
    /// centres, and the pose's prediction), the profile checker over the radii their extents
    /// (or the pose) allow, and a reading kept where the direction from the arc AB at 0.4 of
    /// its width agrees with it. The thresholds in turn until one gives the marker.
    fn night(
        &self,
        frame: &ImageView<'_, u8>,
        last: Option<(Vector2<f64>, f64, f64)>,
        own: &mut SectorScratch,
        out: &mut Vec<SectorCandidate>,
    ) {
        let (w, h) = (frame.width(), frame.height());
        let (x0, y0, x1, y1) = match last {
            // The marker moves less than its own width between frames: the region spans it
            // there and anywhere it could have moved.
            Some((c, _, hi)) => {
                let r = (1.5 * hi).max(32.0);
                (
                    (c.x - r).floor().clamp(0.0, w as f64) as usize,
                    (c.y - r).floor().clamp(0.0, h as f64) as usize,
                    (c.x + r).ceil().clamp(0.0, w as f64) as usize,
                    (c.y + r).ceil().clamp(0.0, h as f64) as usize,
                )
            }
            None => (0, 0, w, h),
        };
        if x1 < x0 + 32 || y1 < y0 + 32 {
            return;
        }
        let Ok(region) = frame.roi(x0, y0, x1 - x0, y1 - y0) else {
            return;
        };
        // A region about the last pose halved, the whole frame (or a region over a quarter of
        // it, about a marker near) quartered: the smallest marker read, about 27 px, is 7
        // quarter pixels across, and there are a quarter of the pixels to cut.
        let small_region = (x1 - x0) * (y1 - y0) * 4 <= w * h;
        let scale = if last.is_some() && small_region { 2 } else { 4 };
        // Room for the whole frame's half once (no allocation per frame).
        own.half.reserve(w / 2, h / 2);
        own.night.reserve(w / 2, h / 2);
        own.night_tried.clear();
        own.night_tried
            .reserve(NIGHT_CUTS * 3 * self.params.night_blobs);
        let mut reduced = std::mem::take(&mut own.half);
        if scale == 2 {
            reduce2(&region, &mut reduced);
        } else {
            reduce4(&region, &mut reduced);
        }
        // A reduced pixel (x, y) covers full pixels scale·x to scale·x + scale − 1 of the
        // region.
        let half_step = 0.5 * (scale - 1) as f64;
        let offset = Vector2::new(x0 as f64 + half_step, y0 as f64 + half_step);
        let min_pixels = NIGHT_MIN_AREA_PX / (scale * scale);
        let min_extent = NIGHT_MIN_EXTENT_PX / scale as f64;
        let scale_f = scale as f64;
        let dilate = self.params.night_dilate_px;
        let near = |out: &[SectorCandidate], p: Vector2<f64>| {
            out.iter()
                .any(|c| (c.found.centre - p).norm() < 0.25 * c.found.side_px)
        };
        // The cuts, in turn until one gives the marker: tracked, the paper's threshold from
        // the region's histogram (the marker fills much of it), then above that (the print
        // brighter than lit ground that the first took with it), then the ratio to the local
        // mean; over the whole frame, that ratio first (a lamp's light falls off across the
        // frame, and the print is one bright thing of many), then the histogram's (a marker
        // near, larger than the ratio's window, fills the frame), and above it.
        let cuts: &[NightCut] = if last.is_some() {
            &[
                NightCut::Histogram,
                NightCut::AboveHistogram,
                NightCut::Local,
            ]
        } else {
            &[
                NightCut::Local,
                NightCut::Histogram,
                NightCut::AboveHistogram,
            ]
        };
        let mut t = 0u8;
        for &cut in cuts {
            let threshold = match cut {
                NightCut::Histogram => {
                    t = threshold_of(&reduced.view(), 0, &mut own.night);
                    binarise(&reduced.view(), t, &mut own.night);
                    Some(f64::from(t))
                }
                NightCut::AboveHistogram => {
                    if t == u8::MAX {
                        continue;
                    }
                    t = threshold_of(&reduced.view(), t + 1, &mut own.night);
                    binarise(&reduced.view(), t, &mut own.night);
                    Some(f64::from(t))
                }
                NightCut::Local => {
                    binarise_local(
                        &reduced.view(),
                        (NIGHT_WINDOW_PX / scale) | 1,
                        self.params.night_ratio,
                        NIGHT_FLOOR,
                        &mut own.night,
                    );
                    None
                }
            };
            segment(dilate, min_pixels, &mut own.night);
            // The components the marker could be, the squarest and fullest first.
            let grown = 2 * dilate;
            let extent = |b: &night::Blob| {
                (
                    b.extent.0.saturating_sub(grown) as f64,
                    b.extent.1.saturating_sub(grown) as f64,
                )
            };
            let score = |b: &night::Blob| {
                let (bw, bh) = extent(b);
                b.fill() * bw.min(bh) / bw.max(bh).max(1.0)
            };
            own.night.blobs.retain(|b| {
                let (bw, bh) = extent(b);
                bw.min(bh) >= min_extent && bw.max(bh) <= 3.0 * bw.min(bh) && b.fill() >= 0.3
            });
            own.night
                .blobs
                .sort_unstable_by(|a, b| score(b).total_cmp(&score(a)));
            for k in 0..own.night.blobs.len().min(self.params.night_blobs) {
                let blob = own.night.blobs[k];
                let (bw, bh) = extent(&blob);
                // Zone 2's radii as the last pose sizes the marker (as by day), else as the
                // component's extent does: a square's extent is its side seen square-on, √2 of
                // it turned 45°.
                let side = scale_f * bw.max(bh);
                let radii = match last {
                    Some((_, lo, hi)) => (1.03 * R2 * lo, 0.97 * R3 * hi),
                    None => (
                        (0.9 * R2 * side / std::f64::consts::SQRT_2).max(6.0),
                        1.05 * R3 * side,
                    ),
                };
                // The circles about the white pixels' centroid (the paper's centre); where
                // they do not read, about the component's box (the print's outline is
                // symmetric, its pattern not: a large marker's centroid sits off its centre
                // toward the wide white), and tracked, where the last pose puts it.
                let guesses = [
                    Some(offset + scale_f * blob.centre),
                    Some(offset + scale_f * blob.box_centre),
                    last.map(|(c, _, _)| c),
                ];
                let mut found = None;
                for guess in guesses.into_iter().flatten() {
                    // Read already this frame (the same component in an earlier cut, or its
                    // centroid and box's centre together): once is enough.
                    let tried = own
                        .night_tried
                        .iter()
                        .any(|&(p, s)| (p - guess).norm() < 1.0 && (s - side).abs() < 0.1 * side);
                    if tried || near(out, guess) {
                        continue;
                    }
                    own.night_tried.push((guess, side));
                    // Over the whole frame, most components are not the marker: their circles
                    // first at three radii that the extent allows, 120 samples each.
                    let could = last.is_some()
                        || [std::f64::consts::FRAC_1_SQRT_2, 0.85, 1.0]
                            .iter()
                            .any(|k| {
                                profile::coarse_could_read(
                                    frame,
                                    guess,
                                    PROFILE_RADIUS * k * side,
                                    search::MIN_CONTRAST,
                                )
                            });
                    if !could {
                        continue;
                    }
                    found = read_at(frame, guess, radii, &mut own.read);
                    if found.is_some() {
                        break;
                    }
                }
                let Some(found) = found else {
                    continue;
                };
                let arc = arc_direction(
                    frame,
                    found.centre,
                    NIGHT_PROFILE * found.side_px,
                    threshold,
                    &mut own.night,
                );
                let agrees = arc.is_some_and(|(_, _, k)| {
                    night::angle_gap_deg(k, found.reading.direction_deg)
                        <= self.params.max_arc_gap_deg
                });
                if agrees && !near(out, found.centre) {
                    out.push(SectorCandidate {
                        found,
                        rectified: false,
                        partial: false,
                    });
                }
            }
            if !out.is_empty() {
                break;
            }
        }
        own.half = reduced;
    }

    /// `frame` resampled square-on through `pose` into the rectifier's patch (about `hi`
    /// pixels wide, the marker's largest projected side; see [`Rectifier::build`] for
    /// `outside_ok`): the patch's centre and its pixels to the marker's side.
    fn square_on(
        &self,
        frame: &ImageView<'_, u8>,
        camera: &Camera,
        pose: &MarkerToCamera,
        hi: f64,
        outside_ok: bool,
        own: &mut SectorScratch,
    ) -> Option<(Vector2<f64>, f64)> {
        let n = ((hi * rectify::SPAN).round() as usize).clamp(RECTIFIED_PX.0, RECTIFIED_PX.1);
        // Room for the largest patch once (no allocation per frame).
        own.rect.image.reserve(RECTIFIED_PX.1, RECTIFIED_PX.1);
        own.rect.valid.reserve(RECTIFIED_PX.1, RECTIFIED_PX.1);
        if !own
            .rect
            .build(camera, pose, self.layout.side_m, n, outside_ok)
        {
            return None;
        }
        own.rect.warp(frame);
        let mid = 0.5 * (n - 1) as f64;
        Some((Vector2::new(mid, mid), (n - 1) as f64 / rectify::SPAN))
    }

    /// The marker about where `pose` puts it (`hi` pixels across at most), partly hidden or
    /// partly out of the frame: its fan edges found square-on one by one ([`partial`]).
    fn track_partial(
        &self,
        frame: &ImageView<'_, u8>,
        camera: &Camera,
        pose: &MarkerToCamera,
        hi: f64,
        own: &mut SectorScratch,
    ) -> Option<SectorCandidate> {
        let (c, s) = self.square_on(frame, camera, pose, hi, true, own)?;
        let read = partial::read(
            &own.rect.image.view(),
            &own.rect.valid.view(),
            c,
            s,
            &mut own.partial,
        )?;
        own.partial_found = Some(read);
        own.search = SectorSearch::TrackedPartial;
        Some(SectorCandidate {
            found: Found {
                centre: read.centre,
                radius: PROFILE_RADIUS * s,
                side_px: s,
                reading: profile::Reading::default(),
            },
            rectified: true,
            partial: true,
        })
    }

    /// ATM: the last template's best match in a (w + 2m)² region of the quarter frame about
    /// `centre`, as the marker centre it puts in the frame; `None` without a template or a
    /// match scoring [`SectorParams::min_atm_score`].
    fn atm(
        &self,
        frame: &ImageView<'_, u8>,
        centre: Vector2<f64>,
        own: &mut SectorScratch,
    ) -> Option<Vector2<f64>> {
        let (tw, th) = (own.template.width(), own.template.height());
        if tw == 0 || th == 0 {
            return None;
        }
        let m = (self.params.atm_margin_px + tw / 8) as f64;
        // The region, full pixels: the template's footprint about the predicted centre, grown
        // by m quarter pixels each way.
        let top_left = centre - own.template_offset;
        let x0 = (top_left.x - 4.0 * m).floor().max(0.0) as usize;
        let y0 = (top_left.y - 4.0 * m).floor().max(0.0) as usize;
        let x1 = ((top_left.x + 4.0 * (tw as f64 + m)).ceil() as usize).min(frame.width());
        let y1 = ((top_left.y + 4.0 * (th as f64 + m)).ceil() as usize).min(frame.height());
        if x1 < x0 + 4 * tw || y1 < y0 + 4 * th {
            return None;
        }
        // Room for the largest region and template once (no allocation per frame).
        let most = MAX_TEMPLATE_PX + 2 * (self.params.atm_margin_px + MAX_TEMPLATE_PX / 8);
        own.matcher
            .reserve(most + 1, most + 1, MAX_TEMPLATE_PX * MAX_TEMPLATE_PX);
        own.small.reserve(most + 1, most + 1);
        let region = frame.roi(x0, y0, x1 - x0, y1 - y0).ok()?;
        reduce4(&region, &mut own.small);
        own.matcher.set_image(&own.small.view());
        let best = own.matcher.best(
            &own.template.view(),
            (0, 0),
            (own.small.width(), own.small.height()),
        )?;
        own.atm_score = Some(best.score);
        (best.score >= self.params.min_atm_score).then(|| {
            Vector2::new(x0 as f64 + 4.0 * best.x, y0 as f64 + 4.0 * best.y) + own.template_offset
        })
    }

    /// Acquisition: the marker wherever zone 1's rings and the circles find it in `frame`,
    /// into `out`.
    fn acquire(
        &self,
        frame: &ImageView<'_, u8>,
        own: &mut SectorScratch,
        out: &mut Vec<SectorCandidate>,
    ) {
        let (w, h) = (frame.width(), frame.height());
        if w < 32 || h < 32 {
            return;
        }
        // Zone 1's rings on the half frame (small markers) and the quarter frame (large ones):
        // radii of 8 and 12.8 px, then 20.5 to 84 px, for markers of about 27 to 560 px.
        reduce2(frame, &mut own.half);
        reduce2(&own.half.view(), &mut own.small);
        own.peaks.clear();
        let rings = &self.params.rings;
        ring_centres(
            &own.half.view(),
            &HALF_RADII,
            rings,
            &mut own.rings,
            (2.0, 0.5),
            2,
            &mut own.peaks,
        );
        ring_centres(
            &own.small.view(),
            &QUARTER_RADII,
            rings,
            &mut own.rings,
            (4.0, 1.5),
            1,
            &mut own.peaks,
        );
        own.peaks
            .sort_unstable_by(|a, b| b.votes.total_cmp(&a.votes));
        let max_radius = 0.5 * w.min(h) as f64;
        let near = |out: &[SectorCandidate], p: Vector2<f64>| {
            out.iter()
                .any(|c| (c.found.centre - p).norm() < 0.25 * c.found.side_px)
        };
        for p in 0..own.peaks.len() {
            let guess = own.peaks[p].at;
            // A ring in zone 1 (0.15 to 0.30 of the side) bounds zone 2's radii (0.30 to
            // 0.48): from its own radius to 3.2 times it, with some room.
            let rho = own.peaks[p].ring_radius;
            let radii = if rho > 0.0 {
                ((0.8 * rho).max(8.0), (3.6 * rho).min(max_radius))
            } else {
                (8.0, max_radius)
            };
            if near(out, guess) {
                continue;
            }
            let found = read_at(frame, guess, radii, &mut own.read).or_else(|| {
                (p < REFINED_PEAKS)
                    .then(|| self.refine_and_read(frame, guess, radii, own))
                    .flatten()
            });
            if let Some(f) = found {
                if !near(out, f.centre) {
                    out.push(SectorCandidate {
                        found: f,
                        rectified: false,
                        partial: false,
                    });
                }
            }
        }
    }

    /// A peak of the reduced frame's votes whose circles did not read: the votes again at full
    /// resolution in a small window about it, and the circles read at the best of those. A
    /// small marker's peak is a reduced pixel or so off (4 px at ÷4), and its zone 2 only a
    /// few pixels wide: circles that far off its centre leave it.
    fn refine_and_read(
        &self,
        frame: &ImageView<'_, u8>,
        guess: Vector2<f64>,
        radii: (f64, f64),
        own: &mut SectorScratch,
    ) -> Option<Found> {
        let half = REFINE_WINDOW_PX as f64 / 2.0;
        let x0 = (guess.x - half).round().max(0.0) as usize;
        let y0 = (guess.y - half).round().max(0.0) as usize;
        let w = REFINE_WINDOW_PX.min(frame.width().saturating_sub(x0));
        let h = REFINE_WINDOW_PX.min(frame.height().saturating_sub(y0));
        let window = frame.roi(x0, y0, w, h).ok()?;
        let params = VoteParams {
            reach_px: REFINE_WINDOW_PX / 2,
            max_peaks: 2,
            ..self.params.vote
        };
        vote_centres(&window, &params, &mut own.votes, &mut own.fine_peaks);
        let offset = Vector2::new(x0 as f64, y0 as f64);
        for k in 0..own.fine_peaks.len() {
            let at = own.fine_peaks[k].at + offset;
            if (at - guess).norm() > half / 2.0 {
                continue;
            }
            if let Some(f) = read_at(frame, at, radii, &mut own.read) {
                return Some(f);
            }
        }
        None
    }

    /// Zone 1 about `found`: a circle through it crosses its eight fans, alternately white and
    /// black, about 45° each (a partial copy of the profile's zone does not have them).
    fn zone1_reads(
        &self,
        frame: &ImageView<'_, u8>,
        found: &Found,
        own: &mut SectorScratch,
    ) -> bool {
        own.values.resize(profile::SAMPLES, 0.0);
        let Ok(values) = <&mut [f64; profile::SAMPLES]>::try_from(own.values.as_mut_slice()) else {
            return false;
        };
        // Zone 2's circle sits about √(R2·R3) of the side out; zone 1's middle (R1 + R2)/2.
        let r = found.radius * 0.5 * (R1 + R2) / (R2 * R3).sqrt();
        if !profile::sample_circle(frame, found.centre, r, values)
            || profile::sub_profiles(values, &mut own.subs) < search::MIN_CONTRAST
        {
            return false;
        }
        if !(own.subs.len() == 8
            && own
                .subs
                .iter()
                .all(|s| (20.0..=75.0).contains(&s.width_deg())))
        {
            return false;
        }
        // Zone 1's fan edges lie on the rays at 22.5° + k·45° of the marker: about the centre
        // each is a straight line, so its angle in the image lies between those of the two
        // zone 2 edges about it (rays 4.1° and 22.5° away, in the marker), where interpolating
        // between theirs puts it under any modest perspective. The one inside the wide white
        // (63.4° between its edges) is not checked. Motion blur moves the edges across it
        // (up to 11° on `blur-fast`, one edge or two); a chessboard read about one of
        // its corners (zone 2's and zone 1's sub-profiles alike) has them all 13–15° off:
        // the middle offset of the seven decides.
        let b = &found.reading.boundaries_deg;
        let wrap = |d: f64| (d + 180.0).rem_euclid(360.0) - 180.0;
        let mut offsets = [f64::MAX; 8];
        let mut count = 0;
        for n in 1..=SUB_PROFILES {
            // The sub-profile from Pₙ to Pₙ₊₁ (P14 to P1 last); P2–P3 is the wide white.
            let m = n % SUB_PROFILES + 1;
            if n == 2 {
                continue;
            }
            let (from, span) = (
                SectorLayout::boundary_deg(n),
                wrap(SectorLayout::boundary_deg(m) - SectorLayout::boundary_deg(n)),
            );
            let image_span = wrap(b[m - 1] - b[n - 1]);
            for k in 0..8 {
                let t = wrap(22.5 + 45.0 * k as f64 - from) / span;
                if !(0.0..1.0).contains(&t) || count == offsets.len() {
                    continue;
                }
                let at = b[n - 1] + t * image_span;
                offsets[count] = own
                    .subs
                    .iter()
                    .map(|s| wrap(s.start_deg - at).abs())
                    .fold(f64::MAX, f64::min);
                count += 1;
            }
        }
        let offsets = &mut offsets[..count];
        offsets.sort_unstable_by(f64::total_cmp);
        count > 0 && offsets[count / 2] <= ZONE1_EDGE_DEG
    }

    /// Cuts ATM's template for the marker at `corners` from `frame` into `own.pending` (left
    /// empty when it does not fit in the frame).
    fn cut_template(&self, frame: &ImageView<'_, u8>, found: &Found, own: &mut SectorScratch) {
        own.pending.resize(0, 0);
        own.pending.reserve(MAX_TEMPLATE_PX, MAX_TEMPLATE_PX);
        own.template.reserve(MAX_TEMPLATE_PX, MAX_TEMPLATE_PX);
        let tw = ((2.0 * R3 * found.side_px / 4.0).round() as usize).clamp(4, MAX_TEMPLATE_PX);
        let half = 2.0 * tw as f64;
        let (x0, y0) = (
            (found.centre.x - half).round(),
            (found.centre.y - half).round(),
        );
        if x0 < 0.0 || y0 < 0.0 {
            return;
        }
        if let Ok(region) = frame.roi(x0 as usize, y0 as usize, 4 * tw, 4 * tw) {
            reduce4(&region, &mut own.pending);
            own.pending_offset = found.centre - Vector2::new(x0, y0);
        }
    }
}

impl MarkerFamily for SectorMarker {
    type Candidate = SectorCandidate;
    type Scratch = SectorScratch;

    fn name(&self) -> &'static str {
        "sectors"
    }

    fn side_m(&self) -> f64 {
        self.layout.side_m
    }

    fn texture(&self, px: usize) -> GrayImage {
        self.layout.texture(px)
    }

    fn svg(&self) -> String {
        self.layout.svg()
    }

    fn keypoints_m(&self) -> &[Vector3<f64>] {
        &self.keypoints_m
    }

    fn start_frame(&self, scratch: &mut Scratch<SectorScratch>) {
        let own = &mut scratch.own;
        own.search = SectorSearch::None;
        own.atm_score = None;
        own.corners_found = None;
        own.partial_found = None;
        own.only_partial = false;
    }

    fn candidates(
        &self,
        input: &Input<'_>,
        scratch: &mut Scratch<SectorScratch>,
        out: &mut Vec<SectorCandidate>,
    ) {
        let frame = &input.gray;
        let own = &mut scratch.own;
        own.is_night = self.is_night(frame, own.is_night);
        if own.is_night {
            // Paper 001's night path, in the region about the last pose where there is one.
            let last = own
                .last
                .zip(scratch.context.camera.as_ref())
                .and_then(|(pose, camera)| self.projected(camera, &pose));
            // Lost about the last pose (moved farther than the region allows): the whole frame.
            if last.is_some() {
                self.night(frame, last, own, out);
                if !out.is_empty() {
                    own.search = SectorSearch::NightTracked;
                    return;
                }
            }
            self.night(frame, None, own, out);
            if !out.is_empty() {
                own.search = SectorSearch::NightAcquired;
            }
            return;
        }
        if let (Some(pose), Some(camera)) = (own.last, scratch.context.camera.as_ref()) {
            if let Some(found) = self.track(frame, camera, &pose, own) {
                out.push(found);
                return;
            }
        }
        self.acquire(frame, own, out);
        if !out.is_empty() {
            own.search = SectorSearch::Acquired;
        }
    }

    fn identify(
        &self,
        input: &Input<'_>,
        scratch: &mut Scratch<SectorScratch>,
        candidate: &SectorCandidate,
    ) -> Option<Identified<SectorCandidate>> {
        let own = &mut scratch.own;
        if candidate.partial {
            // Tracked, its edges found one by one where the last pose put them (zone 1 may be
            // the part hidden); the reprojection check judges it.
            return Some(Identified {
                candidate: *candidate,
                score: f64::MAX,
            });
        }
        if candidate.rectified {
            // Tracked, square-on: its size is the patch's, and the pose it came from agreed
            // with the altitude.
            let patch = std::mem::take(&mut own.rect.image);
            let ok = self.zone1_reads(&patch.view(), &candidate.found, own);
            own.rect.image = patch;
            return ok.then_some(Identified {
                candidate: *candidate,
                score: f64::MAX,
            });
        }
        let candidate_found = &candidate.found;
        // With the altitude known (`--altitude-m`, the autopilot: paper 001 starts from the GPS
        // altitude), the marker's size must agree with it: a smaller copy of the print (a toy,
        // a poster) reads like the marker farther away, and only the altitude tells them apart.
        if let Some(altitude) = scratch.context.altitude_hint_m {
            let expected = scratch.context.focal_px * self.layout.side_m / altitude;
            if !(ALTITUDE_SCALE.0..=ALTITUDE_SCALE.1)
                .contains(&(candidate_found.side_px / expected))
            {
                return None;
            }
        }
        self.zone1_reads(&input.gray, candidate_found, &mut scratch.own)
            .then_some(Identified {
                candidate: *candidate,
                // Of look-alikes that all read as the marker, the largest first: a toy copy
                // or a poster of the print is smaller than the marker it copies.
                score: candidate_found.side_px,
            })
    }

    fn keypoints(
        &self,
        input: &Input<'_>,
        _camera: &Camera,
        identified: &Identified<SectorCandidate>,
        scratch: &mut Scratch<SectorScratch>,
        out: &mut Vec<Correspondence>,
    ) -> bool {
        out.clear();
        let own = &mut scratch.own;
        let found = &identified.candidate.found;
        if identified.candidate.partial {
            let Some(read) = own.partial_found else {
                return false;
            };
            out.push(Correspondence {
                marker_m: self.keypoints_m[0],
                image_px: own.rect.to_frame(read.centre),
            });
            // The corners in view (a corner beyond the frame's edge is the lines' and the
            // circle's extrapolation, not seen).
            let (w, h) = (input.gray.width() as f64, input.gray.height() as f64);
            for (m, p) in self.keypoints_m[1..].iter().zip(&read.corners) {
                let Some(p) = p.map(|p| own.rect.to_frame(p)) else {
                    continue;
                };
                if p.x >= 0.0 && p.y >= 0.0 && p.x <= w - 1.0 && p.y <= h - 1.0 {
                    out.push(Correspondence {
                        marker_m: *m,
                        image_px: p,
                    });
                }
            }
            own.pending.resize(0, 0);
            return out.len() > partial::MIN_EDGES;
        }
        let c = if identified.candidate.rectified {
            // Found square-on: the keypoints mapped back into the frame through the patch's
            // grid.
            let Some(mut c) = corners::find(&own.rect.image.view(), found, &mut own.corners) else {
                return false;
            };
            c.centre = own.rect.to_frame(c.centre);
            for p in c.corners.iter_mut() {
                *p = own.rect.to_frame(*p);
            }
            c
        } else {
            let Some(c) = corners::find(&input.gray, found, &mut own.corners) else {
                return false;
            };
            c
        };
        out.push(Correspondence {
            marker_m: self.keypoints_m[0],
            image_px: c.centre,
        });
        for (m, p) in self.keypoints_m[1..].iter().zip(&c.corners) {
            out.push(Correspondence {
                marker_m: *m,
                image_px: *p,
            });
        }
        own.corners_found = Some(c);
        if identified.candidate.rectified {
            // No template from a square-on frame (its ATM would search the frame, not the
            // patch): the next frame starts from the pose.
            own.pending.resize(0, 0);
        } else {
            self.cut_template(&input.gray, found, own);
        }
        true
    }

    fn max_reproj_err_px(
        &self,
        identified: &Identified<SectorCandidate>,
        _scratch: &Scratch<SectorScratch>,
        detector_px: f64,
    ) -> f64 {
        // Read whole in the frame (14 sub-profiles on a run of circles with straight edges,
        // zone 1's eight fans): motion blur shifts where the fan edges meet the outer circle,
        // not whether it is the marker. A partial or square-on reading keeps the detector's
        // limit (there the check judges it).
        let c = &identified.candidate;
        if c.partial || c.rectified {
            detector_px
        } else {
            detector_px.max(BLUR_REPROJ_SHARE * c.found.side_px)
        }
    }

    fn widen_search(&self, scratch: &mut Scratch<SectorScratch>) -> bool {
        // A tracked reading whose keypoints or pose failed (the outer circle cut by an occluder
        // or the frame's edge): once more, reading the fan edges one by one.
        let own = &mut scratch.own;
        let again = !own.only_partial
            && matches!(
                own.search,
                SectorSearch::Tracked | SectorSearch::TrackedSquareOn
            );
        own.only_partial |= again;
        again
    }

    fn frame_done(&self, pose: Option<&MarkerToCamera>, scratch: &mut Scratch<SectorScratch>) {
        let own = &mut scratch.own;
        own.moved = own
            .last
            .zip(pose)
            .map(|(last, now)| now.translation - last.translation);
        own.last = pose.copied();
        if pose.is_some() {
            std::mem::swap(&mut own.template, &mut own.pending);
            own.template_offset = own.pending_offset;
        } else {
            own.search = SectorSearch::None;
        }
    }

    fn notes(&self, scratch: &Scratch<SectorScratch>, out: &mut Notes) {
        let light = if scratch.own.is_night { "night" } else { "day" };
        out.set("light", NoteValue::Text(light));
        out.set("search", NoteValue::Text(scratch.own.search.name()));
        if let Some(s) = scratch.own.atm_score {
            out.set("atm_score", NoteValue::Number(s));
        }
    }
}

#[cfg(test)]
mod tests;
