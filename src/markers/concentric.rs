//! The `concentric` family: paper 000's marker (Benini, Rutherford & Valavanis, "Real-time,
//! GPU-based pose estimation of a UAV for autonomous takeoff and landing", ICRA 2016 / its
//! journal extension), sections 3.4 and 4.1.
//!
//! Geometry (side S; R = [`OUTER_RADIUS_RATIO`]·S): a black ring between [`RING_INNER_RATIO`]·R
//! and R (the two concentric circles of the "main structure"); four black inner circles of four
//! sizes ([`INNER_RADIUS_RATIOS`]·R, top-left biggest, then clockwise) centred on the vertices of
//! a square, at (±[`INNER_OFFSET_RATIO`]·R, ±[`INNER_OFFSET_RATIO`]·R); a central disk of radius
//! [`CENTRAL_RATIO`]·R in the opposite colour holding a replica of the whole marker with inverted
//! colours and outer radius [`NEST_RATIO`]·R. [`LEVELS`] levels in all.
//!
//! Why two levels at a ratio of 0.3: with a 94° lens on 1280×720 (f ≈ 597 px, vertical field
//! ±31°) the outer marker (R = 0.48 m for S = 1 m) is whole in view down to about 0.8 m and its
//! smallest inner circle still spans 5 px across at 10 m; the replica (R = 0.144 m) is whole in
//! view down to 0.24 m and its inner circles are 10 px or more across below 1 m, so the two
//! overlap between 0.8 m and about 1.5 m and together cover 10 m to 0.3 m. A third level would
//! only matter below 0.25 m, where the camera sees less than the replica's central disk.
//!
//! Detection, each stage its own function (the paper's pipeline, section 4):
//! 0. On frames of [`COARSE_MIN_PIXELS`] or more ([`ConcentricParams::coarse_first`]),
//!    [`coarse_region`] runs stage 1 on the frame at half resolution with four times Canny's
//!    floor (the print's black on white, not the ground's texture): where its candidates are
//!    big enough (inner circles of 5 px and more, both levels or a lone one big enough for a
//!    replica to have shown), they are the candidates, their keypoints placed on the full
//!    frame's edges all the same; else stage 1 runs at full resolution in the region round
//!    the rings and concentric pairs it found; else on the whole frame, its strong edges
//!    first (the same suppression thresholded at the coarse floor), all of them when those
//!    give no candidate (the marker too faint), or when a partial search's candidates give no
//!    pose ([`MarkerFamily::widen_search`]);
//! 1. [`find_ellipses`]: 5×5 binomial blur, Canny with thresholds adapted to the frame's
//!    contrast, its branch points cleared, Suzuki–Abe outer borders of the edge map traced
//!    from Canny's own edge pixels (the paper's `RETR_CCOMP` hierarchy-1 contours; a hole
//!    border stands in where its outer border gave no ellipse) with at least 6 points, and a
//!    direct least-squares ellipse per contour with a Sampson-distance quality check;
//! 2. [`group_levels`]: all pairs compared (Algorithm 1): an ellipse with a concentric partner at
//!    the ring's radius ratio is a ring; the inner circles are searched in the annulus between
//!    the central disk and the ring (the paper bounds the search by the smallest and biggest
//!    member of the concentric set); exactly four make a level; an ellipse with no partner may
//!    be the ring's inner edge whose outer edge merged with the ground's texture, or the
//!    central disk when an occluder broke both ring edges, and stands for the ring when four
//!    inner circles confirm it; concentric levels at the nesting ratio form one candidate.
//!    Where no ring has four, a ring with three at consecutive corners of the square, their
//!    spacing matching it, is a level on its own, the fourth taken for hidden (an occluder over
//!    it); its sizes must name it clearly ([`best_rotation`]) and its place must not be open
//!    paper ([`open_paper`]: blur tears small circles' contours and shrinks them, and the
//!    sizes then name the wrong one). Four whose sizes fit no turn well, where three of them
//!    fit one well and the fourth's place is not open paper, are those three (an occluder's
//!    end over a circle closes its outline on itself there, about the circle's size);
//! 3. identify: the biggest inner circle, then the predicted positions of the other three
//!    (Algorithm 2, in the ring's unit-circle frame so the prediction follows the perspective);
//!    outer or inner level from the colour at the centre of the biggest inner circle
//!    (Algorithm 3);
//! 4. keypoints: every ellipse refitted on undistorted contour points (circles are ellipses only
//!    without lens distortion; the frame itself is never undistorted), the four (or three)
//!    inner centres of the levels in use and the ring centre of the biggest. Levels in use
//!    ([`LevelSwitch`]): a frame that sees one level uses it at once; a level that comes into
//!    view while another is in use joins the pose only after [`LEVEL_SWITCH_FRAMES`]
//!    consecutive frames see it (paper 000 accepts a change of level after ten frames agree),
//!    so a level flickering at the edge of its range never makes the pose jump;
//! 5. after a first pose, each ellipse centre is corrected for the perspective bias (the image of
//!    a circle's centre is not the centre of its image ellipse) by projecting the circle's conic
//!    with the current pose, and the pose is solved again. Where the bias is large (a big ring
//!    seen obliquely) the first pose starts from the ring centre given by the ring's two conics
//!    ([`concentric_centre`]: exact under perspective, no pose needed);
//! 6. with that pose, every circle's sub-pixel edge points (up to 32 per circle) join the
//!    centres, each paired with the nearest point of its printed circle (ICP, re-paired on each
//!    of the detector's refinement rounds): four centres leave the tilt loose at range, the
//!    outlines do not (landing-day rotation median 1.95° → 0.34°). Points off their circle's
//!    consensus, a circle whose points scatter, a ring edge off the scale of the inner
//!    centres, and the apparent thinning of a ring a few pixels wide are handled in
//!    [`pair_circle_points`] and [`ring_edges_ok`].

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::{
    check_positive, render_print, Identified, Input, MarkerError, MarkerFamily, Notes, Scratch,
};
use crate::geometry::conic::{concentric_centre, fit_ellipse, Conic, Ellipse};
use crate::geometry::{Camera, MarkerToCamera};
use crate::image::{region_of_box, sample_bilinear, GrayImage, ImageView};
use crate::imgproc::canny::{
    blur5, canny, canny_hysteresis, canny_suppress, split_junctions_of, CannyParams,
};
use crate::imgproc::edges::{
    linear_light_table, profile_edge_offset, EdgePolarity, PROFILE_STEP_PX,
};
use crate::imgproc::filter::halve;
use crate::pose::Correspondence;

/// Outer ring radius as a fraction of the marker side.
pub const OUTER_RADIUS_RATIO: f64 = 0.48;
/// Ring inner radius as a fraction of the outer radius.
pub const RING_INNER_RATIO: f64 = 0.86;
/// Inner circle centres at (±k·R, ±k·R).
pub const INNER_OFFSET_RATIO: f64 = 0.43;
/// Inner circle radii as fractions of R: top-left, top-right, bottom-right, bottom-left.
pub const INNER_RADIUS_RATIOS: [f64; 4] = [0.20, 0.17, 0.14, 0.11];
/// Central disk radius as a fraction of R.
pub const CENTRAL_RATIO: f64 = 0.33;
/// Outer radius of the nested replica as a fraction of R.
pub const NEST_RATIO: f64 = 0.30;
/// Levels: the marker and its replica.
pub const LEVELS: usize = 2;

/// Accepted deviation of the ring's inner/outer radius ratio from [`RING_INNER_RATIO`].
const RING_RATIO_TOL: f64 = 0.04;

/// Inner circle positions in units of the offset: TL, TR, BR, BL.
const INNER_SIGNS: [(f64, f64); 4] = [(-1.0, 1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)];

/// Detection parameters of the `concentric` family.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ConcentricParams {
    /// Canny thresholds.
    pub canny: CannyParams,
    /// Smallest ellipse semi-minor axis kept, pixels (default 1.5).
    pub min_radius_px: f64,
    /// Largest RMS Sampson distance of a contour to its ellipse, pixels, on top of
    /// `max_fit_rms_ratio` of the semi-major axis (default 0.6).
    pub max_fit_rms_px: f64,
    /// Part of the RMS fit tolerance that grows with the ellipse (default 0.03 of the semi-major axis).
    pub max_fit_rms_ratio: f64,
    /// Two ellipses are concentric when their centres are closer than this fraction of the
    /// bigger one's semi-major axis, plus one pixel (default 0.08).
    pub concentric_tol_ratio: f64,
    /// Least gray-level difference between an inner circle and the paper around it (default 15).
    pub min_contrast: f64,
    /// Gamma of the camera's output, undone before sub-pixel edges are located (default 2.2;
    /// 1.0 for linear data).
    pub edge_gamma: f64,
    /// Correct ellipse centres for the perspective bias once a pose is known (default true;
    /// false only to measure what the correction brings).
    pub correct_perspective_bias: bool,
    /// Once a pose is known, solve it again from the circles' sub-pixel edge points as well as
    /// their centres (default true; false only to measure what the edges bring).
    pub fit_circle_edges: bool,
    /// On frames of [`COARSE_MIN_PIXELS`] or more, look for the marker at half resolution
    /// first and search at full resolution only around what it shows; the whole frame when
    /// that gives no candidate or no pose (default true; false for the paper's whole-frame
    /// search alone).
    pub coarse_first: bool,
}

impl Default for ConcentricParams {
    fn default() -> Self {
        Self {
            canny: CannyParams::default(),
            min_radius_px: 1.5,
            max_fit_rms_px: 0.6,
            max_fit_rms_ratio: 0.03,
            concentric_tol_ratio: 0.08,
            min_contrast: 15.0,
            edge_gamma: 2.2,
            correct_perspective_bias: true,
            fit_circle_edges: true,
            coarse_first: true,
        }
    }
}

/// A sub-pixel edge point of one of the marker's circles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CirclePoint {
    /// Where the edge is, ideal (undistorted) pixels.
    pub ideal_px: Vector2<f64>,
    /// The same point in the frame's (distorted) pixels.
    pub image_px: Vector2<f64>,
    /// Centre of the circle on the marker, metres.
    pub centre_m: Vector2<f64>,
    /// Radius of the circle, metres.
    pub radius_m: f64,
}

/// An ellipse fitted to contour `contour` of the frame's [`Scratch::contours`](super::Scratch::contours).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContourEllipse {
    /// The ellipse, pixels (distortion included).
    pub ellipse: Ellipse,
    /// Index of the contour it was fitted to.
    pub contour: usize,
}

/// One level of the marker found in a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LevelFits {
    /// Outer and inner edge of the ring.
    pub ring: [ContourEllipse; 2],
    /// The inner circles: in any order in a candidate, TL, TR, BR, BL once identified.
    pub inner: [ContourEllipse; 4],
    /// 0 for the outer marker, 1 for the replica (set by identification).
    pub level: u8,
}

impl LevelFits {
    /// The slot of `inner` that holds no circle but a placeholder where a hidden one's centre
    /// would be (a level of three inner circles), if any.
    pub fn missing(&self) -> Option<usize> {
        self.inner.iter().position(|k| k.contour == NO_CONTOUR)
    }
}

/// Perspective bias of the ring's ellipse centres, pixels, above which the first pose starts
/// from the centre given by the ring's two conics.
const CONIC_CENTRE_MIN_BIAS_PX: f64 = 1.0;

/// Least radius of the outer ring, pixels, for its conics' centre to start the pose.
const CONIC_CENTRE_MIN_RADIUS_PX: f64 = 60.0;

/// Consecutive frames that must see a newly visible level before the pose uses it.
pub const LEVEL_SWITCH_FRAMES: u32 = 10;

/// Which levels the pose is solved from, from frame to frame (bit l set: level l).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LevelSwitch {
    /// Levels the last detection used; 0 before the first.
    active: u8,
    /// Consecutive detections up to the last one that saw a level they did not use yet.
    streak: u32,
    /// Levels visible in, and used by, the candidate whose keypoints were taken last.
    visible: u8,
    used: u8,
}

impl LevelSwitch {
    /// The levels to use in a frame whose candidate shows `visible`: all of them, unless a level
    /// in use is among them and the others have not been seen for [`LEVEL_SWITCH_FRAMES`]
    /// frames in a row yet.
    pub fn choose(&self, visible: u8) -> u8 {
        let held = self.active & visible;
        if held == 0 || held == visible || self.streak + 1 >= LEVEL_SWITCH_FRAMES {
            visible
        } else {
            held
        }
    }

    /// Records the levels of a candidate that keypoints were taken from; returns those to use.
    fn take(&mut self, visible: u8) -> u8 {
        self.visible = visible;
        self.used = self.choose(visible);
        self.used
    }

    /// Ends a frame: `detected` when the candidate last taken became the detection.
    pub fn commit(&mut self, detected: bool) {
        if detected {
            self.streak = if self.used != self.visible {
                self.streak + 1
            } else {
                0
            };
            self.active = self.used;
        } else {
            self.streak = 0;
        }
    }

    /// The levels the last candidate taken uses.
    pub fn used(&self) -> u8 {
        self.used
    }
}

/// The bit set of the levels present in `levels`.
fn level_bits(levels: &[Option<LevelFits>]) -> u8 {
    levels.iter().flatten().fold(0, |b, l| b | 1 << l.level)
}

/// Up to [`LEVELS`] concentric levels, the biggest first.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConcentricCandidate {
    /// The levels found.
    pub levels: [Option<LevelFits>; LEVELS],
}

/// The `concentric` marker of a given side.
#[derive(Clone, Debug)]
pub struct ConcentricMarker {
    side_m: f64,
    params: ConcentricParams,
    keypoints_m: Vec<Vector3<f64>>,
    /// Linear light of each 8-bit value, scaled to 0..255.
    linear: [f64; 256],
}

/// Outer radius of level `level`, metres.
fn level_radius_m(side_m: f64, level: usize) -> f64 {
    OUTER_RADIUS_RATIO * side_m * NEST_RATIO.powi(level as i32)
}

impl ConcentricMarker {
    /// A concentric marker of side `side_m` metres.
    pub fn new(side_m: f64, params: ConcentricParams) -> Result<Self, MarkerError> {
        check_positive("side_m", side_m)?;
        check_positive("min_radius_px", params.min_radius_px)?;
        check_positive("max_fit_rms_px", params.max_fit_rms_px)?;
        check_positive("concentric_tol_ratio", params.concentric_tol_ratio)?;
        let mut keypoints_m = Vec::with_capacity(5 * LEVELS);
        for level in 0..LEVELS {
            let r = level_radius_m(side_m, level);
            for (sx, sy) in INNER_SIGNS {
                keypoints_m.push(Vector3::new(
                    sx * INNER_OFFSET_RATIO * r,
                    sy * INNER_OFFSET_RATIO * r,
                    0.0,
                ));
            }
        }
        keypoints_m.push(Vector3::zeros());
        check_positive("edge_gamma", params.edge_gamma)?;
        let linear = linear_light_table(params.edge_gamma);
        Ok(Self {
            side_m,
            params,
            keypoints_m,
            linear,
        })
    }

    /// True where the print is black at marker point (x, y), metres.
    fn is_black(&self, x: f64, y: f64) -> bool {
        let r = (x * x + y * y).sqrt();
        for level in 0..LEVELS {
            let big = level_radius_m(self.side_m, level);
            let ink_black = level % 2 == 0;
            if r > big {
                return !ink_black;
            }
            if r >= RING_INNER_RATIO * big {
                return ink_black;
            }
            let off = INNER_OFFSET_RATIO * big;
            for ((sx, sy), k) in INNER_SIGNS.iter().zip(INNER_RADIUS_RATIOS) {
                let (dx, dy) = (x - sx * off, y - sy * off);
                if (dx * dx + dy * dy).sqrt() <= k * big {
                    return ink_black;
                }
            }
            if r > CENTRAL_RATIO * big {
                return !ink_black;
            }
            if level + 1 == LEVELS {
                return ink_black;
            }
        }
        false
    }
}

/// Stage 1: ellipses of the frame's edge contours, into `scratch.own.ellipses`.
pub fn find_ellipses(frame: &ImageView<'_, u8>, params: &ConcentricParams, scratch: &mut Work) {
    blur5(frame, &mut scratch.blur_tmp, &mut scratch.blurred);
    canny(
        &scratch.blurred.view(),
        &params.canny,
        &mut scratch.canny,
        &mut scratch.binary,
    );
    ellipses_of_edges(params, scratch);
}

/// The rest of [`find_ellipses`] on the edge map in `scratch.binary` (and its edge pixels in
/// `scratch.canny`): junctions split, contours traced, an ellipse fitted to each.
fn ellipses_of_edges(params: &ConcentricParams, scratch: &mut Work) {
    scratch.own.ellipses.clear();
    split_junctions_of(
        &mut scratch.binary,
        scratch.canny.edge_pixels(),
        &mut scratch.junctions,
    );
    // A few thousand edge pixels in the frame: the tracer visits them, not every pixel.
    scratch.contours.find_listed(
        &scratch.binary.view(),
        scratch.canny.edge_pixels_in_raster_order(),
    );
    let min_extent = (2.0 * params.min_radius_px) as i32;
    for i in 0..scratch.contours.contours.len() {
        let info = scratch.contours.contours[i];
        if info.end - info.start < 6 {
            continue;
        }
        let pts = scratch.contours.points_of(i);
        let (mut c0, mut c1, mut r0, mut r1) = (i32::MAX, i32::MIN, i32::MAX, i32::MIN);
        for &(c, r) in pts {
            c0 = c0.min(c);
            c1 = c1.max(c);
            r0 = r0.min(r);
            r1 = r1.max(r);
        }
        if c1 - c0 < min_extent || r1 - r0 < min_extent {
            continue;
        }
        // Outer borders (the paper's hierarchy level 1), and a hole border where its outer
        // border gave no ellipse (never both sides of one edge loop, which would be the same
        // ellipse twice): a small circle whose edge touches the ring's inner edge (a pixel away
        // at 10 m) merges with it into one outer border, but its hole stays apart; and under
        // motion blur a small circle's edge loop comes out torn on its outer side, a notch or
        // a spur, round on its inner one (`blur`: 85 -> 87 of 90 frames found, where the
        // hole was taken only inside an outer border twice its size).
        if info.is_hole {
            let Some(parent) = info.parent else {
                continue;
            };
            if scratch
                .own
                .ellipses
                .binary_search_by_key(&parent, |e| e.contour)
                .is_ok()
            {
                continue;
            }
        }
        scratch.points.clear();
        scratch
            .points
            .extend(pts.iter().map(|&(c, r)| Vector2::new(c as f64, r as f64)));
        let Some(conic) = fit_ellipse(&scratch.points) else {
            continue;
        };
        let Some(e) = conic.ellipse() else {
            continue;
        };
        if e.b < params.min_radius_px || e.a > 8.0 * e.b {
            continue;
        }
        // The contour must go round the ellipse: its extent matches the ellipse's bounding box.
        let (half_w, half_h) = e.half_extents();
        if ((c1 - c0) as f64) < 1.4 * half_w || ((r1 - r0) as f64) < 1.4 * half_h {
            continue;
        }
        let rms = (scratch
            .points
            .iter()
            .map(|p| conic.sampson_distance(p).powi(2))
            .sum::<f64>()
            / scratch.points.len() as f64)
            .sqrt();
        if rms <= params.max_fit_rms_px + params.max_fit_rms_ratio * e.a {
            scratch.own.ellipses.push(ContourEllipse {
                ellipse: e,
                contour: i,
            });
        }
    }
}

/// Frames of at least this many pixels are searched at half resolution first
/// ([`ConcentricParams::coarse_first`]); on smaller ones (a tracked region) the whole search
/// costs little.
pub const COARSE_MIN_PIXELS: usize = 200_000;
/// The coarse pass's region is searched alone only while it covers at most this share of the
/// frame.
const COARSE_MAX_AREA_RATIO: f64 = 0.9;
/// Margin round each coarse ellipse's bounding box: this fraction of its larger side, plus
/// [`COARSE_MARGIN_PX`].
const COARSE_MARGIN_RATIO: f64 = 0.25;
const COARSE_MARGIN_PX: f64 = 8.0;
/// Radius ratios of a smaller concentric ellipse to a bigger one that make the bigger one a
/// seed of the coarse pass, each with room for the coarse fits' error: the ring's inner edge
/// to its outer one (the seed is the ring), and the central disk or the replica's outer edge to
/// either ring edge, 0.30 to 0.38, or the replica's central disk to the central disk (the seed
/// may be the central disk, a third of the ring: the marker may reach [`CENTRAL_REACH`] times
/// as far).
const RING_PAIR_RATIOS: std::ops::RangeInclusive<f64> =
    RING_INNER_RATIO - 2.0 * RING_RATIO_TOL..=RING_INNER_RATIO + 2.0 * RING_RATIO_TOL;
const CENTRAL_PAIR_RATIOS: std::ops::RangeInclusive<f64> = 0.26..=0.42;
const CENTRAL_REACH: f64 = 1.0 / CENTRAL_RATIO;
/// The Canny floor ([`CannyParams::min_high`]) of the strong edges, as a multiple of the
/// frame's: the coarse pass's, and the whole frame's first look.
const COARSE_MIN_HIGH_FACTOR: f64 = 4.0;

/// `canny` with the floor of the strong edges ([`COARSE_MIN_HIGH_FACTOR`]).
fn strong_edges(canny: &CannyParams) -> CannyParams {
    CannyParams {
        min_high: COARSE_MIN_HIGH_FACTOR * canny.min_high,
        ..*canny
    }
}
/// Largest difference of axis ratios (b/a) of the two ellipses of a coarse seed pair: circles
/// of one plane look about equally round.
const COARSE_ROUNDNESS_TOL: f64 = 0.2;

/// The coarse pass: ellipses of the frame at half resolution ([`find_ellipses`] on 2×2 means),
/// in the frame's pixels, and their candidates into `scratch.own.coarse_found`; the region of the
/// frame (col, row, width, height) round every candidate's ring and every ellipse that has a
/// concentric
/// partner at one of the marker's radius ratios (`RING_PAIR_RATIOS`, `CENTRAL_PAIR_RATIOS`; a
/// marker has several
/// pairs: the ring's edges, the central disk, the replica's), grown to where the marker may
/// reach, margins included. `None` when there is none or the region covers most of the frame.
pub fn coarse_region(
    frame: &ImageView<'_, u8>,
    params: &ConcentricParams,
    scratch: &mut Work,
) -> Option<(usize, usize, usize, usize)> {
    let coarse = scratch.own.coarse.get_or_insert_with(Default::default);
    halve(frame, &mut coarse.blur_tmp, &mut scratch.half);
    // Strong edges only: the marker's black on white, not the ground's texture, which at half
    // resolution is twice as steep and gave as many edges as the whole frame.
    let coarse_params = ConcentricParams {
        canny: strong_edges(&params.canny),
        ..*params
    };
    find_ellipses(&scratch.half.view(), &coarse_params, coarse);
    // In the frame's pixels (a half-resolution pixel (c, r) spans frame pixels 2c and 2c + 1),
    // and the candidates they make.
    scratch.own.ellipses.clear();
    scratch
        .own
        .ellipses
        .extend(coarse.own.ellipses.iter().map(|e| ContourEllipse {
            ellipse: Ellipse {
                center: 2.0 * e.ellipse.center + Vector2::new(0.5, 0.5),
                a: 2.0 * e.ellipse.a,
                b: 2.0 * e.ellipse.b,
                angle: e.ellipse.angle,
            },
            contour: e.contour,
        }));
    scratch.own.coarse_found.clear();
    group_levels(
        &mut scratch.own.ellipses,
        params,
        &mut scratch.own.levels,
        &mut scratch.own.coarse_found,
    );
    let ellipses = &scratch.own.ellipses;
    let (mut u0, mut v0, mut u1, mut v1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    // A candidate's ring is a seed too (its inner edge may be lost at half resolution).
    let rings = scratch
        .own
        .coarse_found
        .iter()
        .filter_map(|c| c.levels[0].as_ref().map(|l| (l.ring[0].ellipse, 1.0)));
    let pairs = ellipses.iter().filter_map(|a| {
        // Which of the marker's ratios `a` is at to a smaller concentric ellipse (as the
        // bigger one) or to a bigger one (as the smaller one).
        let (mut ring_outer, mut ring_inner, mut central) = (false, false, false);
        for b in ellipses {
            let roundness = |e: &Ellipse| e.b / e.a;
            if (roundness(&a.ellipse) - roundness(&b.ellipse)).abs() >= COARSE_ROUNDNESS_TOL
                || !concentric(&a.ellipse, &b.ellipse, params.concentric_tol_ratio)
            {
                continue;
            }
            let (ra, rb) = (a.ellipse.mean_radius(), b.ellipse.mean_radius());
            ring_outer |= RING_PAIR_RATIOS.contains(&(rb / ra));
            ring_inner |= RING_PAIR_RATIOS.contains(&(ra / rb));
            central |= CENTRAL_PAIR_RATIOS.contains(&(rb / ra));
        }
        // A ring's outer edge reaches no farther than itself; its inner edge leaves the seed
        // to the outer one; only an ellipse of neither may be the central disk.
        if ring_outer {
            Some((a.ellipse, 1.0))
        } else if central && !ring_inner {
            Some((a.ellipse, CENTRAL_REACH))
        } else {
            None
        }
    });
    for (e, reach) in rings.chain(pairs) {
        // Its bounding box grown to where the marker may reach, and the margins.
        let (half_w, half_h) = e.half_extents();
        let (half_w, half_h) = (reach * half_w, reach * half_h);
        let margin = COARSE_MARGIN_RATIO * 2.0 * half_w.max(half_h) + COARSE_MARGIN_PX;
        let (x, y) = (e.center.x, e.center.y);
        u0 = u0.min(x - half_w - margin);
        v0 = v0.min(y - half_h - margin);
        u1 = u1.max(x + half_w + margin);
        v1 = v1.max(y + half_h + margin);
    }
    region_of_box(
        (u0, v0, u1, v1),
        frame.width(),
        frame.height(),
        COARSE_MAX_AREA_RATIO,
    )
}

/// Least semi-minor axis, frame pixels, of every inner circle of the candidates of the coarse
/// pass for them to be taken as they are.
const COARSE_MIN_INNER_PX: f64 = 5.0;

/// The coarse pass's candidates (left in `scratch.own.coarse_found` by [`coarse_region`]) into
/// `out`, its contours into `scratch.contours` in the frame's pixels, when there are some and
/// every inner circle of each is at least [`COARSE_MIN_INNER_PX`] across its semi-minor axis
/// (that over [`NEST_RATIO`] for a candidate of one level); `false`, and nothing changed,
/// otherwise.
fn coarse_candidates(scratch: &mut Work, out: &mut Vec<ConcentricCandidate>) -> bool {
    let Some(coarse) = scratch.own.coarse.as_ref() else {
        return false;
    };
    // A lone level must be big enough for a replica inside it to have been found too (or be
    // the replica itself): the full resolution would add the replica's keypoints to the pose.
    let big_enough = |c: &ConcentricCandidate| {
        let n_levels = c.levels.iter().flatten().count();
        let least = COARSE_MIN_INNER_PX / if n_levels > 1 { 1.0 } else { NEST_RATIO };
        c.levels
            .iter()
            .flatten()
            .all(|l| l.inner.iter().all(|k| k.ellipse.b >= least))
    };
    let found = &scratch.own.coarse_found;
    if found.is_empty() || !found.iter().all(big_enough) {
        return false;
    }
    out.extend_from_slice(found);
    // The keypoints fall back on a small circle's contour pixels.
    scratch
        .contours
        .contours
        .clone_from(&coarse.contours.contours);
    scratch.contours.points.clear();
    scratch.contours.points.extend(
        coarse
            .contours
            .points
            .iter()
            .map(|&(c, r)| (2 * c + 1, 2 * r + 1)),
    );
    true
}

/// [`group_levels`] on the ellipses in `scratch.own.ellipses`, its candidates appended to `out`.
fn group_found(params: &ConcentricParams, scratch: &mut Work, out: &mut Vec<ConcentricCandidate>) {
    let own = &mut scratch.own;
    group_levels(&mut own.ellipses, params, &mut own.levels, out);
}

fn concentric(a: &Ellipse, b: &Ellipse, tol_ratio: f64) -> bool {
    (a.center - b.center).norm() < tol_ratio * a.a.max(b.a) + 1.0
}

/// Mean radius of an inner circle's ellipse relative to the ring's outer edge.
const INNER_SIZE_RATIOS: std::ops::RangeInclusive<f64> = 0.06..=0.28;

/// Least axis ratio of an inner circle's ellipse, as a fraction of the ring's.
const INNER_MIN_ROUNDNESS: f64 = 0.5;

/// The four inner circles of the ring whose outer edge is `ring`, among `smaller` (ellipses
/// smaller than the ring, biggest first): in the annulus between the central disk and the
/// ring, of the right size and about as round as the ring; `None` unless exactly four — or,
/// with `three`, exactly three at consecutive corners of the square whose spacing matches the
/// ring (the fourth hidden by an occluder), the fourth slot then a placeholder
/// ([`LevelFits::missing`]) where the parallelogram of the three puts its centre.
fn inner_circles(
    smaller: &[ContourEllipse],
    ring: &Ellipse,
    three: bool,
) -> Option<[ContourEllipse; 4]> {
    let r = ring.mean_radius();
    let mut inner: [Option<ContourEllipse>; 4] = [None; 4];
    let mut count = 0;
    // `smaller` is sorted biggest first: the ellipses of an inner circle's size are one run.
    let from = smaller.partition_point(|c| c.ellipse.mean_radius() > INNER_SIZE_RATIOS.end() * r);
    let to = smaller.partition_point(|c| c.ellipse.mean_radius() >= INNER_SIZE_RATIOS.start() * r);
    for cand in &smaller[from..to.max(from)] {
        let ratio = cand.ellipse.mean_radius() / r;
        if !INNER_SIZE_RATIOS.contains(&ratio) {
            continue;
        }
        let rho = ring.to_unit(&cand.ellipse.center).norm();
        if !(0.40..=0.80).contains(&rho) {
            continue;
        }
        // A circle of the marker's plane looks about as round as the ring (the same view):
        // not a sliver (a piece of the ring's inner edge closed on its own at 8 m).
        if cand.ellipse.b / cand.ellipse.a < INNER_MIN_ROUNDNESS * (ring.b / ring.a) {
            continue;
        }
        let dup = inner.iter().flatten().any(|k: &ContourEllipse| {
            (k.ellipse.center - cand.ellipse.center).norm() < 0.3 * k.ellipse.mean_radius()
        });
        if dup {
            continue;
        }
        if count == 4 {
            return None;
        }
        inner[count] = Some(*cand);
        count += 1;
    }
    match (count, inner) {
        (4, _) => Some(inner.map(|k| k.expect("four inner circles counted"))),
        (3, [Some(a), Some(b), Some(c), None]) if three => three_corners(ring, [a, b, c]),
        _ => None,
    }
}

/// Largest deviation (relative) of a ring's mean radius from the one that the spacing of
/// three inner circles predicts.
const THREE_SPACING_TOL: f64 = 0.07;
/// Largest cosine of the angle, about the ring's centre in its unit frame, between the two
/// circles on a diagonal of the square of three (so at least 148° apart)...
const THREE_DIAGONAL_COS: f64 = -0.85;
/// ... and the largest |cosine| between the corner between them and either (90° ± 27°).
const THREE_SIDE_COS: f64 = 0.45;

/// Three inner circles at consecutive corners of the square round `ring`'s centre, and a
/// placeholder at the fourth corner.
fn three_corners(ring: &Ellipse, found: [ContourEllipse; 3]) -> Option<[ContourEllipse; 4]> {
    let unit = found.map(|k| {
        let u = ring.to_unit(&k.ellipse.center);
        u / u.norm()
    });
    // The corner between the other two: they lie on a diagonal, opposite each other.
    let corner = (0..3).find(|&i| {
        let (j, k) = ((i + 1) % 3, (i + 2) % 3);
        unit[j].dot(&unit[k]) < THREE_DIAGONAL_COS
            && unit[i].dot(&unit[j]).abs() < THREE_SIDE_COS
            && unit[i].dot(&unit[k]).abs() < THREE_SIDE_COS
    })?;
    let c = |i: usize| found[(corner + i) % 3].ellipse.center;
    let (b, a, d) = (c(0), c(1), c(2));
    // The three corners span half the square of side 2·k·R (k = [`INNER_OFFSET_RATIO`]).
    let cross = (a - b).x * (d - b).y - (a - b).y * (d - b).x;
    let spacing_r = cross.abs().sqrt() / (2.0 * INNER_OFFSET_RATIO);
    if (ring.mean_radius() / spacing_r).ln().abs() > THREE_SPACING_TOL {
        return None;
    }
    let placeholder = ContourEllipse {
        ellipse: Ellipse {
            center: a + d - b,
            a: 0.0,
            b: 0.0,
            angle: 0.0,
        },
        contour: NO_CONTOUR,
    };
    Some([found[0], found[1], found[2], placeholder])
}

/// The contour index of an ellipse that was not fitted to a contour of its own (a ring edge
/// implied by the other edge).
const NO_CONTOUR: usize = usize::MAX;

/// Stage 2: rings with exactly four inner circles, concentric levels merged, appended to `out`;
/// where there is none, rings with three ([`three_circle_levels`]). `levels` is a reused buffer
/// of the levels found and whether they were merged yet.
pub fn group_levels(
    ellipses: &mut [ContourEllipse],
    params: &ConcentricParams,
    levels: &mut Vec<(LevelFits, bool)>,
    out: &mut Vec<ConcentricCandidate>,
) {
    // Biggest first, ties in contour order (the order of a stable sort, without its buffer).
    ellipses.sort_unstable_by(|x, y| {
        y.ellipse
            .area()
            .total_cmp(&x.ellipse.area())
            .then(x.contour.cmp(&y.contour))
    });
    let tol = params.concentric_tol_ratio;
    levels.clear();
    for (i, outer) in ellipses.iter().enumerate() {
        let e = &outer.ellipse;
        let r = e.mean_radius();
        // A duplicate of a ring already used.
        if levels.iter().any(|(l, _)| {
            let le = &l.ring[0].ellipse;
            concentric(le, e, tol) && (le.mean_radius() / r) < 1.08
        }) {
            continue;
        }
        // Algorithm 1: the concentric partner at the ring's ratio.
        // The closest ratio wins; the window stays clear of the central disk and the replica's
        // outer edge (0.30/0.33 = 0.91), which are also concentric.
        let partner = ellipses
            .iter()
            .skip(i + 1)
            .filter(|p| {
                let ratio = p.ellipse.mean_radius() / r;
                (RING_INNER_RATIO - RING_RATIO_TOL..=RING_INNER_RATIO + RING_RATIO_TOL)
                    .contains(&ratio)
                    && concentric(e, &p.ellipse, tol)
            })
            .min_by(|a, b| {
                let da = (a.ellipse.mean_radius() / r - RING_INNER_RATIO).abs();
                let db = (b.ellipse.mean_radius() / r - RING_INNER_RATIO).abs();
                da.total_cmp(&db)
            });
        let (ring, inner) = match partner {
            Some(partner) => match inner_circles(&ellipses[i + 1..], e, false) {
                Some(inner) => ([*outer, *partner], inner),
                None => continue,
            },
            None => {
                // No partner: perhaps this is the ring's inner edge and the outer one merged
                // with the ground's texture (grass at 10 m). The outer edge is then where the
                // inner one would be at 1/ρ; the four inner circles must confirm it, and the
                // keypoint stage refits it on the frame's own edge. Not inside a ring found
                // already (its inner edge, the central disk, the replica's edges).
                if in_a_level(levels, e, tol) {
                    continue;
                }
                let scaled = |k: f64| implied_edge(e, k);
                let implied = scaled(1.0 / RING_INNER_RATIO);
                if let Some(inner) = inner_circles(&ellipses[i + 1..], &implied.ellipse, false) {
                    ([implied, *outer], inner)
                } else {
                    // Or the central disk, the ring's two edges both lost (an occluder across
                    // them breaks both contours): the ring is then at 1/c of it (c =
                    // [`CENTRAL_RATIO`]), again confirmed by the four inner circles and refitted
                    // on the frame's edges where they are in view.
                    let ring = scaled(1.0 / CENTRAL_RATIO);
                    let ring_inner = scaled(RING_INNER_RATIO / CENTRAL_RATIO);
                    match inner_circles(&ellipses[i + 1..], &ring.ellipse, false) {
                        Some(inner) => ([ring, ring_inner], inner),
                        None => continue,
                    }
                }
            }
        };
        levels.push((
            LevelFits {
                ring,
                inner,
                level: 0,
            },
            false,
        ));
    }
    if levels.is_empty() {
        three_circle_levels(ellipses, tol, levels);
    }
    // Merge a level with the concentric one at the nesting ratio inside it (never a level of
    // three inner circles, whose labels the sizes alone tell).
    for i in 0..levels.len() {
        if levels[i].1 {
            continue;
        }
        levels[i].1 = true;
        let big = levels[i].0.ring[0].ellipse;
        let mut cand = ConcentricCandidate {
            levels: [Some(levels[i].0), None],
        };
        if levels[i].0.missing().is_some() {
            out.push(cand);
            continue;
        }
        for (small_fits, used) in levels.iter_mut().skip(i + 1) {
            let small = small_fits.ring[0].ellipse;
            let ratio = small.mean_radius() / big.mean_radius();
            if !*used
                && small_fits.missing().is_none()
                && (NEST_RATIO * 0.75..=NEST_RATIO * 1.3).contains(&ratio)
                && concentric(&big, &small, tol)
            {
                *used = true;
                cand.levels[1] = Some(*small_fits);
                break;
            }
        }
        out.push(cand);
    }
}

/// `e` scaled by `k` about its centre: a ring edge implied by another one found.
fn implied_edge(e: &Ellipse, k: f64) -> ContourEllipse {
    ContourEllipse {
        ellipse: Ellipse {
            a: e.a * k,
            b: e.b * k,
            ..*e
        },
        contour: NO_CONTOUR,
    }
}

/// Whether `e` is concentric with the ring of a level in `levels` (its inner edge, the central
/// disk, the replica's edges).
fn in_a_level(levels: &[(LevelFits, bool)], e: &Ellipse, tol: f64) -> bool {
    levels
        .iter()
        .any(|(l, _)| concentric(&l.ring[0].ellipse, e, tol))
}

/// Where no ring has four inner circles: rings with three, the fourth hidden (an occluder over
/// it). Each ellipse, biggest first and not concentric with a level found, may be the ring's
/// outer edge, its inner edge or the central disk; the three circles' spacing must match the
/// ring that this makes (`three_corners`), which tells the three apart (0.86 and 0.33 of the
/// outer edge). Each is tried in that order and the first that gives three circles is a level;
/// the ring's edges not found are implied and refitted on the frame's edges like a lone edge's.
fn three_circle_levels(ellipses: &[ContourEllipse], tol: f64, levels: &mut Vec<(LevelFits, bool)>) {
    for (i, found) in ellipses.iter().enumerate() {
        let e = &found.ellipse;
        if in_a_level(levels, e, tol) {
            continue;
        }
        let scaled = |k: f64| implied_edge(e, k);
        let smaller = &ellipses[i + 1..];
        for ratio in [1.0, RING_INNER_RATIO, CENTRAL_RATIO] {
            let outer = if ratio == 1.0 {
                *found
            } else {
                scaled(1.0 / ratio)
            };
            let Some(inner) = inner_circles(smaller, &outer.ellipse, true) else {
                continue;
            };
            let ring_inner = if ratio == RING_INNER_RATIO {
                *found
            } else {
                // The ring's inner edge if it was found, else implied.
                let implied = scaled(RING_INNER_RATIO / ratio);
                smaller
                    .iter()
                    .find(|p| {
                        let k = p.ellipse.mean_radius() / outer.ellipse.mean_radius();
                        (k - RING_INNER_RATIO).abs() <= RING_RATIO_TOL
                            && concentric(&outer.ellipse, &p.ellipse, tol)
                    })
                    .copied()
                    .unwrap_or(implied)
            };
            levels.push((
                LevelFits {
                    ring: [outer, ring_inner],
                    inner,
                    level: 0,
                },
                false,
            ));
            break;
        }
    }
}

/// Algorithm 2 and 3 for one level: orders the inner circles TL, TR, BR, BL and returns the
/// level's colour parity (0: black circles on white, 1: inverted), or `None`.
fn orient_level(
    frame: &ImageView<'_, u8>,
    fits: &LevelFits,
    min_contrast: f64,
) -> Option<(LevelFits, u8)> {
    let ring = fits.ring[0].ellipse;
    let big = (0..4).max_by(|&a, &b| {
        fits.inner[a]
            .ellipse
            .area()
            .total_cmp(&fits.inner[b].ellipse.area())
    })?;
    let u0 = ring.to_unit(&fits.inner[big].ellipse.center);
    let mut order = [big; 4];
    let mut taken = [false; 4];
    taken[big] = true;
    let mut predicted = u0;
    for slot in order.iter_mut().skip(1) {
        // TL → TR → BR → BL is +90° per step in image (u right, v down) coordinates.
        predicted = Vector2::new(-predicted.y, predicted.x);
        let best = (0..4)
            .filter(|&k| !taken[k])
            .map(|k| {
                (
                    k,
                    (ring.to_unit(&fits.inner[k].ellipse.center) - predicted).norm(),
                )
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        if best.1 > 0.3 {
            return None;
        }
        taken[best.0] = true;
        *slot = best.0;
    }
    let ordered = LevelFits {
        ring: fits.ring,
        inner: order.map(|k| fits.inner[k]),
        level: 0,
    };
    // Algorithm 3: the colour at the centre of the biggest inner circle against the paper
    // between the two top circles (between the two bottom ones where the top right is hidden:
    // the biggest is never the placeholder, whose area is zero).
    let pair = if ordered.missing() == Some(1) { 2 } else { 0 };
    let tl = ordered.inner[pair].ellipse.center;
    let tr = ordered.inner[pair + 1].ellipse.center;
    let mid = (tl + tr) / 2.0;
    let inside = sample_bilinear(frame, tl.x, tl.y);
    let paper = sample_bilinear(frame, mid.x, mid.y);
    if (inside - paper).abs() < min_contrast {
        return None;
    }
    Some((ordered, u8::from(inside > paper)))
}

/// The homography of marker-plane points (metres) to ideal (undistorted) pixels.
fn ideal_homography(camera: &Camera, pose: &MarkerToCamera) -> Matrix3<f64> {
    let k = Matrix3::new(
        camera.fx(),
        0.0,
        camera.cx(),
        0.0,
        camera.fy(),
        camera.cy(),
        0.0,
        0.0,
        1.0,
    );
    let r = pose.rotation.matrix();
    let m = Matrix3::from_columns(&[
        r.column(0).into_owned(),
        r.column(1).into_owned(),
        pose.translation,
    ]);
    k * m
}

/// Image of a marker-plane circle's centre minus the centre of its image ellipse, ideal pixels.
fn centre_bias(h: &Matrix3<f64>, center_m: Vector2<f64>, radius_m: f64) -> Option<Vector2<f64>> {
    let (x, y) = (center_m.x, center_m.y);
    let circle = Matrix3::new(
        1.0,
        0.0,
        -x,
        0.0,
        1.0,
        -y,
        -x,
        -y,
        x * x + y * y - radius_m * radius_m,
    );
    let hinv = h.try_inverse()?;
    let image = Conic {
        q: hinv.transpose() * circle * hinv,
    };
    let e = image.ellipse()?;
    let p = h * Vector3::new(x, y, 1.0);
    if p.z.abs() < 1e-12 {
        return None;
    }
    Some(Vector2::new(p.x / p.z, p.y / p.z) - e.center)
}

fn ideal_from_pixel(camera: &Camera, p: Vector2<f64>) -> Option<Vector2<f64>> {
    camera.normalized_from_pixel(p).map(|n| {
        Vector2::new(
            camera.fx() * n.x + camera.cx(),
            camera.fy() * n.y + camera.cy(),
        )
    })
}

fn pixel_from_ideal(camera: &Camera, q: Vector2<f64>) -> Vector2<f64> {
    camera.pixel_from_normalized(Vector2::new(
        (q.x - camera.cx()) / camera.fx(),
        (q.y - camera.cy()) / camera.fy(),
    ))
}

/// Fewest sub-pixel edge points for an ellipse refit from profiles.
const MIN_SUBPIXEL_POINTS: usize = 10;

/// Sub-pixel edge points of an ellipse (found in distorted pixels), as ideal (undistorted)
/// pixels: along the ellipse's normal at evenly spaced points, the step edge is placed where an
/// ideal step encloses the same area (in linear light, see [`step_edge_offset`]); the search
/// reaches at most 40% of the semi-minor axis so it stays on this edge.
fn subpixel_ellipse_points(
    frame: &ImageView<'_, u8>,
    camera: &Camera,
    e: &Ellipse,
    linear: &[f64; 256],
    out: &mut Vec<Vector2<f64>>,
) {
    let reach = (0.4 * e.b).min(4.0);
    if reach < 1.5 {
        return;
    }
    let steps = (2.0 * reach / PROFILE_STEP_PX) as usize + 1;
    let start = -((steps - 1) as f64) * PROFILE_STEP_PX / 2.0;
    let perimeter = std::f64::consts::TAU * e.mean_radius();
    let n = ((perimeter / 1.5) as usize).clamp(12, 96);
    let (sa, ca) = e.angle.sin_cos();
    let (w, h) = (frame.width() as f64, frame.height() as f64);
    for k in 0..n {
        let t = k as f64 * std::f64::consts::TAU / n as f64;
        let base = e.point(t);
        // Outward normal: the gradient of (x/a)² + (y/b)² in the ellipse frame, rotated back.
        let (nx, ny) = (t.cos() / e.a, t.sin() / e.b);
        let normal = Vector2::new(ca * nx - sa * ny, sa * nx + ca * ny).normalize();
        let far = base + normal * reach;
        let near = base - normal * reach;
        if far.x < 1.0
            || far.y < 1.0
            || far.x > w - 2.0
            || far.y > h - 2.0
            || near.x < 1.0
            || near.y < 1.0
        {
            continue;
        }
        // Ring edges and inner circles of either level: the colours may go either way.
        let Some(off) = profile_edge_offset(
            frame,
            base,
            normal,
            start,
            steps,
            linear,
            EdgePolarity::Either,
            4.0,
        ) else {
            continue;
        };
        if let Some(q) = ideal_from_pixel(camera, base + normal * off) {
            out.push(q);
        }
    }
}

/// The labelling of the inner circles most consistent with their sizes: returns k such that the
/// circle now at position (j + k) mod 4 is the one with label j, and its error.
///
/// Under perspective, a circle near the camera looks bigger than a bigger circle farther away,
/// so "the biggest ellipse is the top-left circle" (Algorithm 2) can fail at close range and
/// steep tilt. The homography through the five centres gives the local area scale λ at each
/// circle (|det H| / w³), which is the same for the four relabellings (they differ by a rotation
/// of the marker plane); the relabelling whose predicted areas λ·π·r² best match the observed
/// ones (least squares in log area) wins. With the circle in slot `missing` hidden, the three
/// others' affine map gives one λ for all, and the winner must fit well and clearly better
/// than the next ([`THREE_MAX_AREA_ERR`], [`THREE_AREA_MARGIN`]), or there is none.
fn best_rotation(
    side_m: f64,
    level: usize,
    centres: &[Vector2<f64>; 6],
    areas: &[f64; 6],
    missing: Option<usize>,
) -> Option<(usize, f64)> {
    let big = level_radius_m(side_m, level);
    let corner = |j: usize| {
        let (sx, sy) = INNER_SIGNS[j];
        Vector2::new(sx, sy) * INNER_OFFSET_RATIO * big
    };
    // The local area scale at each slot.
    let mut lambda = [0.0; 4];
    match missing {
        None => {
            let mut model = [Vector2::zeros(); 5];
            let mut image = [(centres[4] + centres[5]) / 2.0; 5];
            for j in 0..4 {
                model[j] = corner(j);
                image[j] = centres[j];
            }
            let h = crate::pose::homography::fit_homography(&model, &image)?;
            let det = h.determinant();
            for (j, l) in lambda.iter_mut().enumerate() {
                let m = corner(j);
                let w = h[(2, 0)] * m.x + h[(2, 1)] * m.y + h[(2, 2)];
                *l = (det / (w * w * w)).abs();
            }
        }
        Some(m) => {
            // Three corners and the centre (on their diagonal) fix no homography: the affine
            // map of the three, one scale for all.
            let (b, a, c) = ((m + 2) % 4, (m + 1) % 4, (m + 3) % 4);
            let cross = |u: Vector2<f64>, v: Vector2<f64>| u.x * v.y - u.y * v.x;
            let image = cross(centres[a] - centres[b], centres[c] - centres[b]);
            let model = cross(corner(a) - corner(b), corner(c) - corner(b));
            lambda = [(image / model).abs(); 4];
        }
    }
    let mut errs = [0.0; 4];
    for (k, err) in errs.iter_mut().enumerate() {
        for j in (0..4).filter(|&j| missing != Some(j)) {
            // Under this turn the circle at image slot j has label (j + 4 − k) % 4; the local
            // scale is the same for every turn.
            let label = (j + 4 - k) % 4;
            let predicted =
                lambda[j] * std::f64::consts::PI * (INNER_RADIUS_RATIOS[label] * big).powi(2);
            *err += (areas[j] / predicted).ln().powi(2);
        }
    }
    let best = (0..4).min_by(|&a, &b| errs[a].total_cmp(&errs[b]))?;
    if !errs[best].is_finite() {
        return None;
    }
    if missing.is_some() {
        // Three sizes name the hidden circle: only where they fit one turn well and the
        // others clearly worse (the turns that hide the biggest and the smallest circle differ
        // by 0.16–0.24 in each log radius).
        let second = (0..4)
            .filter(|&k| k != best)
            .map(|k| errs[k])
            .fold(f64::INFINITY, f64::min);
        if errs[best] > THREE_MAX_AREA_ERR || second < THREE_AREA_MARGIN * errs[best].max(1e-3) {
            return None;
        }
    }
    Some((best, errs[best]))
}

/// Largest sum of squared log area errors of three inner circles under their best turn (0.14
/// in each log area, 7% in each radius; on rendered views with a board over one circle, the
/// first turn named wrongly fits at 0.094, at 49° of tilt, where one λ for the three no longer
/// holds)...
const THREE_MAX_AREA_ERR: f64 = 0.06;
/// ... and the least ratio of the next best turn's to it.
const THREE_AREA_MARGIN: f64 = 4.0;
/// Sum of squared log area errors of four inner circles under their best turn above which one
/// of them may be an occluder's outline (real circles came to 0.3–0.4 on the sharp scenarios'
/// worst frames, 1.3 under motion blur, which the open-paper check tells apart).
const FOUR_POOR_AREA_ERR: f64 = 0.3;
/// Least mean radius of the ring of a level with three inner circles, pixels: smaller, the
/// three circles (then under 3 px) are too few and too small for the pose (20° off on the
/// replica at 16 px).
const THREE_MIN_RING_PX: f64 = 25.0;

/// Samples round a hidden circle's place.
const OPEN_PAPER_SAMPLES: usize = 16;
/// Of them, this many on paper say the place is open.
const OPEN_PAPER_MIN: usize = 15;
/// A sample is paper when it is within this fraction of the ink's contrast of the paper.
const PAPER_LIKE: f64 = 0.25;
/// Distance of an inner circle's centre from the nearest other edge (the ring's inner edge,
/// the central disk's), in units of the level's radius.
const INNER_CLEARANCE: f64 = RING_INNER_RATIO - INNER_OFFSET_RATIO * std::f64::consts::SQRT_2;

/// Whether the place of the circle of radius `radius` (units of the level's radius) that
/// three circles found say is hidden (slot `m` of `centres`, ideal pixels, the others round
/// the square) lies in open paper: paper all round it, half-way between its edge and the
/// nearest other edge. Then it is not hidden but shows (its contour torn by blur, whose
/// sizes then name the wrong circle) or is missing (not the marker); an occluder over it
/// covers some of that ring, and out of the frame it is hidden.
fn open_paper(
    frame: &ImageView<'_, u8>,
    camera: &Camera,
    centres: &[Vector2<f64>; 6],
    m: usize,
    radius: f64,
) -> bool {
    let (a, b, c) = ((m + 1) % 4, (m + 2) % 4, (m + 3) % 4);
    let corner = |j: usize| {
        let (sx, sy) = INNER_SIGNS[j];
        Vector2::new(sx, sy) * INNER_OFFSET_RATIO
    };
    // The affine map of the level's plane (units of its radius) that puts the three there.
    let image = Matrix2::from_columns(&[centres[a] - centres[b], centres[c] - centres[b]]);
    let model = Matrix2::from_columns(&[corner(a) - corner(b), corner(c) - corner(b)]);
    let Some(inv) = model.try_inverse() else {
        return false;
    };
    let affine = image * inv;
    let at = |q: Vector2<f64>| {
        let p = pixel_from_ideal(camera, q);
        let inside = p.x >= 0.0
            && p.y >= 0.0
            && p.x <= (frame.width() - 1) as f64
            && p.y <= (frame.height() - 1) as f64;
        inside.then(|| sample_bilinear(frame, p.x, p.y))
    };
    let (Some(ink), Some(paper)) = (at(centres[a]), at((centres[a] + centres[b]) / 2.0)) else {
        return false;
    };
    let tol = PAPER_LIKE * (paper - ink).abs();
    let reach = (radius + INNER_CLEARANCE) / 2.0;
    let open = (0..OPEN_PAPER_SAMPLES)
        .filter(|&k| {
            let t = k as f64 * std::f64::consts::TAU / OPEN_PAPER_SAMPLES as f64;
            let q = centres[m] + affine * Vector2::new(t.cos(), t.sin()) * reach;
            at(q).is_some_and(|v| (v - paper).abs() <= tol)
        })
        .count();
    open >= OPEN_PAPER_MIN
}

/// Largest deviation of a ring edge's radius from the one that the inner circles' spacing
/// predicts, relative, before the edge is taken for another circle's.
const RING_EDGE_RADIUS_TOL: f64 = 0.05;

/// Whether each of the ring's two edges found by profiles (outer, inner) is the ring's: where
/// the black band between the replica's ring and the central disk's edge is a pixel or two
/// wide, the profiles of the replica's ring lock on the disk's edge (10% out) as consistently
/// as on their own. The four inner centres span the image of a square of side 2·k·R (k =
/// [`INNER_OFFSET_RATIO`]); under the affine approximation its area and the ring's ellipses'
/// areas scale alike, so each edge's mean radius must be near ρ·√area / 2k (ρ = 1 and
/// [`RING_INNER_RATIO`]). `centres` are in image order (slots 0–3 round the square), `radii`
/// the ellipses' mean radii.
fn ring_edges_ok(centres: &[Vector2<f64>; 6], radii: &[f64; 6]) -> [bool; 2] {
    let cross = |a: Vector2<f64>, b: Vector2<f64>| a.x * b.y - a.y * b.x;
    let area = 0.5 * cross(centres[2] - centres[0], centres[3] - centres[1]).abs();
    let scale = area.sqrt() / (2.0 * INNER_OFFSET_RATIO);
    let ok = |r: f64, ratio: f64| (r / (ratio * scale)).ln().abs() <= RING_EDGE_RADIUS_TOL;
    [ok(radii[4], 1.0), ok(radii[5], RING_INNER_RATIO)]
}

/// An edge point is left out when its signed distance from its circle's image differs from
/// the circle's median by more than this many robust standard deviations (1.4826 × MAD)...
const EDGE_OUTLIER_SIGMAS: f64 = 4.0;
/// ... and by more than this many pixels.
const MIN_EDGE_OUTLIER_PX: f64 = 0.3;

/// A circle whose points scatter more than this about their consensus (1.4826 × MAD, pixels)
/// is left out whole.
const MAX_EDGE_SIGMA_PX: f64 = 0.4;

/// Most edge points of one circle that the pose uses.
const MAX_EDGE_POINTS_PER_CIRCLE: usize = 32;

/// Most circles whose edge points one pose uses: six per level.
const MAX_CIRCLES: usize = 6 * LEVELS;

/// Largest correction of the ring's width from its edges, as a fraction of the printed width.
const MAX_RING_WIDTH_CORRECTION: f64 = 0.4;

/// One circle's edge points in a [`pair_circle_points`] pass.
#[derive(Clone, Copy, Debug, Default)]
struct CircleEdge {
    /// The circle's points are `points[start..end]`.
    start: usize,
    end: usize,
    /// Median signed image distance of the points from the circle's image, pixels.
    median_px: f64,
    /// Points farther than this from the median are left out, pixels.
    tol_px: f64,
    /// Median distance of the points from the circle on the marker plane, outward, metres.
    offset_m: f64,
    /// Radius the points are paired with (the printed one, or corrected for the ring's width).
    radius_m: f64,
}

/// Appends each circle edge point to `out`, paired with the point of its circle nearest to
/// where its ray meets the marker plane under `pose` (the closest-point pairing of ICP; solved
/// again, the pose then fits the whole outline of every circle, not only its centre).
///
/// - Points far from their circle's consensus are left out: where the ring's outer edge runs
///   within a pixel or two of the print's border (at the marker's axes) its profile may lock on
///   the border instead, 1–2 px out, and an occluder's or a shadow's edge is anywhere.
/// - A ring a few pixels wide looks thinner than it is: the blur of each edge reaches the
///   other, and both edges are found a few tenths of a pixel inside the ring. Symmetrically so
///   for a symmetric blur, which leaves the ring's centre line where it is: so the two edges
///   are paired with circles of the observed width about the printed centre line. The scale
///   then comes from the centre line and the centres, the outline's shape gives the tilt.
///
/// `pairs` is a reused buffer of (radial vector on the plane, signed image distance) per point
/// and `spread` of its distances.
fn pair_circle_points(
    camera: &Camera,
    pose: &MarkerToCamera,
    h: &Matrix3<f64>,
    points: &[CirclePoint],
    pairs: &mut Vec<(Vector2<f64>, f64)>,
    spread: &mut Vec<f64>,
    out: &mut Vec<Correspondence>,
) {
    let (fx, fy, cx, cy) = (camera.fx(), camera.fy(), camera.cx(), camera.cy());
    let project = |m: Vector2<f64>| {
        let q = h * Vector3::new(m.x, m.y, 1.0);
        (q.z > 0.0).then(|| Vector2::new(q.x / q.z, q.y / q.z))
    };
    pairs.clear();
    for p in points {
        // Where the point's ray meets the marker plane, relative to its circle's centre.
        let normalized = Vector2::new((p.ideal_px.x - cx) / fx, (p.ideal_px.y - cy) / fy);
        let v = pose
            .marker_plane_point(&normalized)
            .map_or(Vector2::repeat(f64::NAN), |m| m - p.centre_m);
        let rho = v.norm();
        let signed = match project(p.centre_m + v * (p.radius_m / rho)) {
            Some(q) if rho > 1e-9 && rho.is_finite() => {
                (q - p.ideal_px).norm().copysign(rho - p.radius_m)
            }
            _ => f64::NAN,
        };
        pairs.push((v, signed));
    }
    // Each circle's consensus. The points of one circle are consecutive.
    let mut circles = [CircleEdge::default(); MAX_CIRCLES];
    let mut n = 0;
    let mut start = 0;
    for circle in points.chunk_by(|a, b| a.centre_m == b.centre_m && a.radius_m == b.radius_m) {
        let (first, end) = (start, start + circle.len());
        start = end;
        // A radius of zero: left out by `ring_edges_ok`.
        if circle[0].radius_m <= 0.0 || n == MAX_CIRCLES {
            continue;
        }
        let part = &pairs[first..end];
        spread.clear();
        spread.extend(part.iter().map(|&(_, e)| e).filter(|e| e.is_finite()));
        if spread.len() < MIN_SUBPIXEL_POINTS {
            continue;
        }
        let median_px = median_in_place(spread);
        for e in spread.iter_mut() {
            *e = (*e - median_px).abs();
        }
        let sigma_px = 1.4826 * median_in_place(spread);
        if sigma_px > MAX_EDGE_SIGMA_PX {
            // Half the points or more on something else: not this circle's edge.
            continue;
        }
        let tol_px = (EDGE_OUTLIER_SIGMAS * sigma_px).max(MIN_EDGE_OUTLIER_PX);
        spread.clear();
        spread.extend(
            part.iter()
                .filter(|&&(_, e)| (e - median_px).abs() <= tol_px)
                .map(|&(v, _)| v.norm() - circle[0].radius_m),
        );
        let offset_m = median_in_place(spread);
        circles[n] = CircleEdge {
            start: first,
            end,
            median_px,
            tol_px,
            offset_m,
            radius_m: circle[0].radius_m,
        };
        n += 1;
    }
    // A ring's two edges come one after the other (outer, inner). (A lone ring edge keeps its
    // printed radius: taking its own instead was worse on landing-day, 0.37 → 0.85% of range
    // at p95.)
    for k in 1..n {
        let (outer, inner) = (circles[k - 1], circles[k]);
        let on_ring = |c: &CircleEdge| points[c.start].centre_m == Vector2::zeros();
        if on_ring(&outer)
            && on_ring(&inner)
            && (inner.radius_m / outer.radius_m - RING_INNER_RATIO).abs() < 1e-9
        {
            let limit = MAX_RING_WIDTH_CORRECTION * (outer.radius_m - inner.radius_m);
            let half = (0.5 * (outer.offset_m - inner.offset_m)).clamp(-limit, limit);
            circles[k - 1].radius_m += half;
            circles[k].radius_m -= half;
        }
    }
    for c in &circles[..n] {
        for (p, &(v, e)) in points[c.start..c.end].iter().zip(&pairs[c.start..c.end]) {
            if (e - c.median_px).abs() <= c.tol_px {
                let on_circle = p.centre_m + v * (c.radius_m / v.norm());
                out.push(Correspondence {
                    marker_m: Vector3::new(on_circle.x, on_circle.y, 0.0),
                    image_px: p.image_px,
                });
            }
        }
    }
}

/// The median of `values` (non-empty, all finite), reordering them.
fn median_in_place(values: &mut [f64]) -> f64 {
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

/// (marker centre, radius) of inner circle `k` (0–3: TL, TR, BR, BL) of `level`.
fn inner_circle(side_m: f64, level: usize, k: usize) -> (Vector2<f64>, f64) {
    let big = level_radius_m(side_m, level);
    let (sx, sy) = INNER_SIGNS[k];
    (
        Vector2::new(sx, sy) * INNER_OFFSET_RATIO * big,
        INNER_RADIUS_RATIOS[k] * big,
    )
}

/// The concentric family's own buffers and per-frame state ([`MarkerFamily::Scratch`]).
#[derive(Clone, Debug, Default)]
pub struct ConcentricScratch {
    /// Ellipses fitted to contours.
    pub ellipses: Vec<ContourEllipse>,
    /// Levels found in a frame, and whether each was merged yet.
    pub levels: Vec<(LevelFits, bool)>,
    /// Which levels the pose uses, from frame to frame.
    pub level_switch: LevelSwitch,
    /// Sub-pixel edge points of the circles, with the circle each lies on.
    pub circle_points: Vec<CirclePoint>,
    /// Per circle point under the current pose: (its plane point relative to its circle's
    /// centre, metres; signed image distance from the circle, pixels).
    pub circle_pairs: Vec<(Vector2<f64>, f64)>,
    /// The buffers of the search at half resolution (made on first use).
    pub coarse: Option<Box<Work>>,
    /// The candidates found at half resolution.
    pub coarse_found: Vec<ConcentricCandidate>,
    /// What the frame's output line reports.
    pub notes: ConcentricNotes,
}

/// The buffers the concentric family's stages are lent.
pub type Work = Scratch<ConcentricScratch>;

/// What the concentric family notes per frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ConcentricNotes {
    /// Which levels the pose was solved from (reported as `marker_level`).
    pub marker_level: Option<MarkerLevel>,
    /// Where the candidates' edges were found (not in the output line).
    pub edge_search: Option<EdgeSearch>,
}

/// Where the family found its candidates' edges (see [`ConcentricParams::coarse_first`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeSearch {
    /// The frame at half resolution: the marker was big enough there.
    HalfResolution,
    /// The full resolution, in the region round what the half resolution found.
    Region,
    /// The whole frame at full resolution, its strong edges only.
    StrongEdges,
    /// The whole frame at full resolution.
    WholeFrame,
}

/// The levels of the nested marker a pose was solved from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MarkerLevel {
    /// The outer marker alone.
    Outer,
    /// The inverted replica inside it alone.
    Inner,
    /// Both.
    Both,
}

impl MarkerLevel {
    /// The level's name in the output (`outer`, `inner`, `both`).
    pub fn name(&self) -> &'static str {
        match self {
            MarkerLevel::Outer => "outer",
            MarkerLevel::Inner => "inner",
            MarkerLevel::Both => "both",
        }
    }
}

impl MarkerFamily for ConcentricMarker {
    type Candidate = ConcentricCandidate;
    type Scratch = ConcentricScratch;

    fn start_frame(&self, scratch: &mut Work) {
        scratch.own.notes = ConcentricNotes::default();
    }

    fn notes(&self, scratch: &Work, out: &mut Notes) {
        out.set_text(
            "marker_level",
            scratch.own.notes.marker_level.map(|l| l.name()),
        );
    }

    fn name(&self) -> &'static str {
        "concentric"
    }

    fn side_m(&self) -> f64 {
        self.side_m
    }

    fn texture(&self, px: usize) -> GrayImage {
        render_print(px, self.side_m, |x, y| !self.is_black(x, y))
    }

    fn svg(&self) -> String {
        let s = self.side_m * 1000.0;
        let mut body =
            format!("<rect x=\"0\" y=\"0\" width=\"{s}\" height=\"{s}\" fill=\"#fff\"/>\n");
        let c = s / 2.0;
        for level in 0..LEVELS {
            let big = level_radius_m(self.side_m, level) * 1000.0;
            let (ink, paper) = if level % 2 == 0 {
                ("#000", "#fff")
            } else {
                ("#fff", "#000")
            };
            body += &format!("<circle cx=\"{c}\" cy=\"{c}\" r=\"{big}\" fill=\"{ink}\"/>\n");
            body += &format!(
                "<circle cx=\"{c}\" cy=\"{c}\" r=\"{}\" fill=\"{paper}\"/>\n",
                RING_INNER_RATIO * big
            );
            let off = INNER_OFFSET_RATIO * big;
            for ((sx, sy), k) in INNER_SIGNS.iter().zip(INNER_RADIUS_RATIOS) {
                // SVG y grows downward.
                body += &format!(
                    "<circle cx=\"{}\" cy=\"{}\" r=\"{}\" fill=\"{ink}\"/>\n",
                    c + sx * off,
                    c - sy * off,
                    k * big
                );
            }
            body += &format!(
                "<circle cx=\"{c}\" cy=\"{c}\" r=\"{}\" fill=\"{ink}\"/>\n",
                CENTRAL_RATIO * big
            );
        }
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{s}mm\" height=\"{s}mm\" viewBox=\"0 0 {s} {s}\">\n{body}</svg>\n"
        )
    }

    fn keypoints_m(&self) -> &[Vector3<f64>] {
        &self.keypoints_m
    }

    fn candidates(
        &self,
        input: &Input<'_>,
        scratch: &mut Work,
        out: &mut Vec<ConcentricCandidate>,
    ) {
        let frame = &input.gray;
        let big = frame.width() * frame.height() >= COARSE_MIN_PIXELS;
        // A second call in one frame (its notes start empty) is the search widened after the
        // first one's candidates gave no pose (`widen_search`): the whole frame, all its edges.
        let whole = scratch.own.notes.edge_search.is_some();
        if self.params.coarse_first && big && !whole {
            let region = coarse_region(frame, &self.params, scratch);
            // A marker big enough at half resolution: its candidates as they are (keypoints
            // are placed on the full frame's edges anyway).
            if coarse_candidates(scratch, out) {
                scratch.own.notes.edge_search = Some(EdgeSearch::HalfResolution);
                return;
            }
            // Else the full resolution around the coarse pairs.
            if let Some((col, row, w, h)) = region {
                let view = frame
                    .roi(col, row, w, h)
                    .expect("the coarse region is clamped to the frame");
                find_ellipses(&view, &self.params, scratch);
                // Into the frame's pixels.
                let (dc, dr) = (col as i32, row as i32);
                for p in &mut scratch.contours.points {
                    *p = (p.0 + dc, p.1 + dr);
                }
                let offset = Vector2::new(col as f64, row as f64);
                for e in &mut scratch.own.ellipses {
                    e.ellipse.center += offset;
                }
                group_found(&self.params, scratch, out);
                if !out.is_empty() {
                    scratch.own.notes.edge_search = Some(EdgeSearch::Region);
                    return;
                }
            }
        }
        scratch.own.notes.edge_search = Some(EdgeSearch::WholeFrame);
        if self.params.coarse_first && !whole {
            // The whole frame, its strong edges first (the print's black on white at the
            // coarse pass's floor, the same gradient's quantile): on textured ground they are a
            // few hundred edge pixels where all of them are tens of thousands.
            blur5(frame, &mut scratch.blur_tmp, &mut scratch.blurred);
            canny_suppress(
                &scratch.blurred.view(),
                &self.params.canny,
                &mut scratch.canny,
            );
            let strong = strong_edges(&self.params.canny);
            canny_hysteresis(&strong, &mut scratch.canny, &mut scratch.binary);
            ellipses_of_edges(&self.params, scratch);
            group_found(&self.params, scratch, out);
            if !out.is_empty() {
                scratch.own.notes.edge_search = Some(EdgeSearch::StrongEdges);
                return;
            }
            canny_hysteresis(&self.params.canny, &mut scratch.canny, &mut scratch.binary);
            ellipses_of_edges(&self.params, scratch);
        } else {
            find_ellipses(frame, &self.params, scratch);
        }
        group_found(&self.params, scratch, out);
    }

    fn identify(
        &self,
        input: &Input<'_>,
        _scratch: &mut Work,
        candidate: &ConcentricCandidate,
    ) -> Option<Identified<ConcentricCandidate>> {
        let frame = &input.gray;
        let c = candidate;
        let (first, parity) = orient_level(frame, c.levels[0].as_ref()?, self.params.min_contrast)?;
        let mut out = ConcentricCandidate {
            levels: [
                Some(LevelFits {
                    level: parity,
                    ..first
                }),
                None,
            ],
        };
        // The replica inside the outer marker must have the other colour.
        if let (0, Some(inner)) = (parity, c.levels[1].as_ref()) {
            if let Some((second, 1)) = orient_level(frame, inner, self.params.min_contrast) {
                out.levels[1] = Some(LevelFits { level: 1, ..second });
            }
        }
        let n_levels = out.levels.iter().flatten().count() as f64;
        Some(Identified {
            candidate: out,
            score: 100.0 * n_levels + first.ring[0].ellipse.mean_radius(),
        })
    }

    fn keypoints(
        &self,
        input: &Input<'_>,
        camera: &Camera,
        identified: &Identified<ConcentricCandidate>,
        scratch: &mut Work,
        out: &mut Vec<Correspondence>,
    ) -> bool {
        let frame = &input.gray;
        out.clear();
        let c = identified.candidate;
        // Raw (uncorrected) ideal-pixel centres, kept for `refine_keypoints`, in `out`'s order.
        scratch.edge_points.clear();
        scratch.own.circle_points.clear();
        let used = scratch.own.level_switch.take(level_bits(&c.levels));
        let mut ring_centre: Option<(Vector2<f64>, Vector2<f64>)> = None;
        // A hidden circle's marker point and where the others put its centre.
        let mut hidden: Option<(Vector3<f64>, Vector2<f64>)> = None;
        for fits in c
            .levels
            .iter()
            .flatten()
            .filter(|l| used & 1 << l.level != 0)
        {
            let level = fits.level as usize;
            let mut centres = [Vector2::zeros(); 6];
            let mut areas = [0.0; 6];
            let mut radii = [0.0; 6];
            let mut ring_conics = [None; 2];
            // Where each ellipse's edge points start in `scratch.own.circle_points` (the inner
            // circles' labels are known only once the turn is).
            let mut starts = [0usize; 7];
            let all = [
                fits.inner[0],
                fits.inner[1],
                fits.inner[2],
                fits.inner[3],
                fits.ring[0],
                fits.ring[1],
            ];
            let missing = fits.missing();
            for (i, ((slot, area), fit)) in centres
                .iter_mut()
                .zip(areas.iter_mut())
                .zip(all)
                .enumerate()
            {
                starts[i] = scratch.own.circle_points.len();
                if missing == Some(i) {
                    continue;
                }
                scratch.points.clear();
                subpixel_ellipse_points(
                    frame,
                    camera,
                    &fit.ellipse,
                    &self.linear,
                    &mut scratch.points,
                );
                if scratch.points.len() < MIN_SUBPIXEL_POINTS {
                    // Too small or too cluttered for profiles: the edge pixels themselves
                    // (none for an edge implied by the other one).
                    if fit.contour == NO_CONTOUR {
                        return false;
                    }
                    scratch.points.clear();
                    for &(col, row) in scratch.contours.points_of(fit.contour) {
                        if let Some(q) =
                            ideal_from_pixel(camera, Vector2::new(col as f64, row as f64))
                        {
                            scratch.points.push(q);
                        }
                    }
                } else if self.params.fit_circle_edges {
                    // Evenly thinned: the pose's cost grows with the points, its accuracy
                    // hardly beyond this many.
                    let every = scratch.points.len().div_ceil(MAX_EDGE_POINTS_PER_CIRCLE);
                    for &q in scratch.points.iter().step_by(every) {
                        scratch.own.circle_points.push(CirclePoint {
                            ideal_px: q,
                            image_px: pixel_from_ideal(camera, q),
                            centre_m: Vector2::zeros(),
                            radius_m: 0.0,
                        });
                    }
                }
                let Some((k, e)) =
                    fit_ellipse(&scratch.points).and_then(|k| Some((k, k.ellipse()?)))
                else {
                    return false;
                };
                *slot = e.center;
                *area = e.area();
                radii[i] = e.mean_radius();
                if i >= 4 {
                    ring_conics[i - 4] = Some(k);
                }
            }
            let Some((mut turn, err)) =
                best_rotation(self.side_m, level, &centres, &areas, missing)
            else {
                return false;
            };
            // The centre of the circle in slot `m` where the others' parallelogram puts it, when
            // its place is not open paper under turn `t` (it is hidden indeed).
            let hidden_at = |centres: &[Vector2<f64>; 6], m: usize, t: usize| {
                let mut with = *centres;
                with[m] = centres[(m + 1) % 4] + centres[(m + 3) % 4] - centres[(m + 2) % 4];
                let radius = INNER_RADIUS_RATIOS[(m + 4 - t) % 4];
                (!open_paper(frame, camera, &with, m, radius)).then_some(with[m])
            };
            let taken_hidden = match missing {
                Some(m) => Some((m, turn, None)),
                // One circle off the sizes' pattern, the pattern whole without it and its place
                // not open paper: the end of an occluder over a hidden circle, its outline
                // closed on itself there. The other three make the level (or none, on a ring
                // too small for three: no pose rather than the four's, 27° off at 10 m).
                None if err > FOUR_POOR_AREA_ERR => (0..4).find_map(|j| {
                    let (t, _) = best_rotation(self.side_m, level, &centres, &areas, Some(j))?;
                    hidden_at(&centres, j, t).map(|at| (j, t, Some(at)))
                }),
                None => None,
            };
            let missing = taken_hidden.map(|(m, _, _)| m);
            if let Some((m, t, at)) = taken_hidden {
                if radii[4] < THREE_MIN_RING_PX {
                    return false;
                }
                let Some(at) = at.or_else(|| hidden_at(&centres, m, t)) else {
                    return false;
                };
                centres[m] = at;
                turn = t;
            }
            centres[..4].rotate_left(turn);
            starts[6] = scratch.own.circle_points.len();
            let big = level_radius_m(self.side_m, level);
            let ring_ok = ring_edges_ok(&centres, &radii);
            for slot in 0..6 {
                let (centre_m, radius_m) = match slot {
                    // A circle taken for an occluder's outline joins no pose.
                    _ if missing == Some(slot) => (Vector2::zeros(), 0.0),
                    4 | 5 if !ring_ok[slot - 4] => (Vector2::zeros(), 0.0),
                    0..4 => inner_circle(self.side_m, level, (slot + 4 - turn) % 4),
                    4 => (Vector2::zeros(), big),
                    _ => (Vector2::zeros(), RING_INNER_RATIO * big),
                };
                for p in &mut scratch.own.circle_points[starts[slot]..starts[slot + 1]] {
                    p.centre_m = centre_m;
                    p.radius_m = radius_m;
                }
            }
            let missing_label = missing.map(|m| (m + 4 - turn) % 4);
            for (k, centre) in centres.iter().take(4).enumerate() {
                if missing_label == Some(k) {
                    hidden = Some((self.keypoints_m[4 * level + k], *centre));
                    continue;
                }
                scratch.edge_points.push(*centre);
                out.push(Correspondence {
                    marker_m: self.keypoints_m[4 * level + k],
                    image_px: pixel_from_ideal(camera, *centre),
                });
            }
            if ring_centre.is_none() {
                // The pose starts from the ring centre. The ellipses' own centres are off by the
                // perspective bias (14 px for the outer ring at 1.2 m and 10° of tilt), which the
                // correction in `refine_keypoints` does not remove in two passes from a pose
                // that far off. The ring's two edges are concentric circles, and their conics
                // give the image of the centre with no pose and no bias, but noisily on a small
                // ring (2 px at 8 m and 40°). So: the conics' centre to start from on a big ring
                // with a real bias, the ellipses' mean otherwise; the bias grows with the radius
                // squared, so the two edges' centres differ by 2(1 − ρ²)/(1 + ρ²) ≈ 0.3 of their
                // mean bias (ρ the ring's ratio).
                let mean = (centres[4] + centres[5]) / 2.0;
                let rho2 = RING_INNER_RATIO * RING_INNER_RATIO;
                let bias = (centres[4] - centres[5]).norm() * (1.0 + rho2) / (2.0 * (1.0 - rho2));
                let big_ring = fits.ring[0].ellipse.mean_radius() >= CONIC_CENTRE_MIN_RADIUS_PX;
                let conic_centre = match ring_conics {
                    [Some(outer), Some(inner)]
                        if self.params.correct_perspective_bias
                            && big_ring
                            && bias > CONIC_CENTRE_MIN_BIAS_PX =>
                    {
                        concentric_centre(&outer, &inner)
                    }
                    _ => None,
                };
                let centre = conic_centre.unwrap_or(mean);
                ring_centre = Some((mean, centre));
            }
        }
        if let Some((mean, centre)) = ring_centre {
            // The raw mean is what the bias correction starts from.
            scratch.edge_points.push(mean);
            out.push(match hidden {
                // Three inner centres and the ring's have three on a line (a diagonal of the
                // square), which fixes no planar pose: the first pose stands on the hidden
                // centre the others predict instead, and the refinement puts the ring's back.
                Some((marker_m, at)) => Correspondence {
                    marker_m,
                    image_px: pixel_from_ideal(camera, at),
                },
                None => Correspondence {
                    marker_m: Vector3::zeros(),
                    image_px: pixel_from_ideal(camera, centre),
                },
            });
        }
        // Four inner centres and the ring's, or three and the hidden one's.
        out.len() >= 4
    }

    fn widen_search(&self, scratch: &mut Work) -> bool {
        // A candidate from the half resolution or a region that gave no pose: the whole
        // frame's edges may give another, or the same one better placed.
        matches!(
            scratch.own.notes.edge_search,
            Some(EdgeSearch::HalfResolution | EdgeSearch::Region | EdgeSearch::StrongEdges)
        )
    }

    fn frame_done(&self, pose: Option<&MarkerToCamera>, scratch: &mut Work) {
        let switch = &mut scratch.own.level_switch;
        switch.commit(pose.is_some());
        scratch.own.notes.marker_level = pose.and_then(|_| match switch.used() {
            1 => Some(MarkerLevel::Outer),
            2 => Some(MarkerLevel::Inner),
            3 => Some(MarkerLevel::Both),
            _ => None,
        });
    }

    fn refine_keypoints(
        &self,
        camera: &Camera,
        identified: &Identified<ConcentricCandidate>,
        pose: &MarkerToCamera,
        scratch: &mut Work,
        out: &mut Vec<Correspondence>,
    ) -> bool {
        let c = identified.candidate;
        let n_keypoints = scratch.edge_points.len();
        if !self.params.correct_perspective_bias || out.len() < n_keypoints {
            return false;
        }
        // The edge points paired on an earlier pass give way to this pass's pairing.
        out.truncate(n_keypoints);
        let h = ideal_homography(camera, pose);
        // Each keypoint is the centre of the circle whose marker point it has: 4 per level (3
        // for a level with one hidden), then the ring centre of the first level (where the
        // first pose had the hidden circle's predicted centre).
        let used = scratch.own.level_switch.used();
        let Some(first) = c.levels.iter().flatten().find(|l| used & 1 << l.level != 0) else {
            return false;
        };
        let Some(ring) = n_keypoints.checked_sub(1) else {
            return false;
        };
        for (j, corr) in out.iter_mut().enumerate() {
            if j == ring {
                corr.marker_m = Vector3::zeros();
            }
            let i = self
                .keypoints_m
                .iter()
                .position(|m| *m == corr.marker_m)
                .unwrap_or(4 * LEVELS);
            let bias = if i < 4 * LEVELS {
                let (centre, radius) = inner_circle(self.side_m, i / 4, i % 4);
                centre_bias(&h, centre, radius)
            } else {
                let big = level_radius_m(self.side_m, first.level as usize);
                match (
                    centre_bias(&h, Vector2::zeros(), big),
                    centre_bias(&h, Vector2::zeros(), RING_INNER_RATIO * big),
                ) {
                    (Some(a), Some(b)) => Some((a + b) / 2.0),
                    _ => None,
                }
            };
            let Some(bias) = bias else {
                return false;
            };
            corr.image_px = pixel_from_ideal(camera, scratch.edge_points[j] + bias);
        }
        if self.params.fit_circle_edges {
            pair_circle_points(
                camera,
                pose,
                &h,
                &scratch.own.circle_points,
                &mut scratch.own.circle_pairs,
                &mut scratch.residuals,
                out,
            );
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A circle of radius `r` at (300 + x, 200 + y) fitted to contour `contour`.
    fn circle(x: f64, y: f64, r: f64, contour: usize) -> ContourEllipse {
        ContourEllipse {
            ellipse: Ellipse {
                center: Vector2::new(300.0 + x, 200.0 + y),
                a: r,
                b: r,
                angle: 0.0,
            },
            contour,
        }
    }

    #[test]
    fn texture_has_the_documented_layout() {
        let m = ConcentricMarker::new(1.0, ConcentricParams::default()).unwrap();
        let black = |x: f64, y: f64| m.is_black(x, y);
        let r = OUTER_RADIUS_RATIO;
        assert!(!black(0.49, 0.0), "margin");
        assert!(black(0.93 * r, 0.0), "ring");
        assert!(!black(0.8 * r, 0.0), "paper inside the ring");
        let off = INNER_OFFSET_RATIO * r;
        assert!(black(-off, off) && black(off, off) && black(off, -off) && black(-off, -off));
        assert!(black(0.31 * r, 0.0), "central disk");
        // The replica: its ring and inner circles are white.
        let r1 = NEST_RATIO * r;
        assert!(!black(0.93 * r1, 0.0));
        assert!(!black(-INNER_OFFSET_RATIO * r1, INNER_OFFSET_RATIO * r1));
        assert!(black(0.6 * r1, 0.0));
        // The top-left circle is the biggest.
        assert!(black(-off - 0.18 * r, off) && !black(off + 0.18 * r, off));
        assert!(m.svg().contains("<circle"));
    }

    #[test]
    fn a_new_level_joins_after_ten_frames_and_a_lone_level_is_used_at_once() {
        let (outer, inner, both) = (1u8, 2u8, 3u8);
        let mut switch = LevelSwitch::default();
        let frame = |switch: &mut LevelSwitch, visible: Option<u8>| {
            let used = visible.map(|v| switch.take(v));
            switch.commit(visible.is_some());
            used
        };
        // The first frame uses what it sees.
        assert_eq!(frame(&mut switch, Some(outer)), Some(outer));
        // The replica comes into view: nine frames stay on the outer level, the tenth uses both.
        for _ in 0..LEVEL_SWITCH_FRAMES - 1 {
            assert_eq!(frame(&mut switch, Some(both)), Some(outer));
        }
        assert_eq!(frame(&mut switch, Some(both)), Some(both));
        // The outer ring leaves the frame: the replica alone at once.
        assert_eq!(frame(&mut switch, Some(inner)), Some(inner));
        // The outer ring flickers back for a few frames: the pose stays on the replica.
        for visible in [both, both, inner, both, both] {
            assert_eq!(frame(&mut switch, Some(visible)), Some(inner));
        }
        // A missed frame breaks the run of agreeing frames.
        assert_eq!(frame(&mut switch, Some(inner)), Some(inner));
        for _ in 0..LEVEL_SWITCH_FRAMES - 1 {
            frame(&mut switch, Some(both));
        }
        frame(&mut switch, None);
        assert_eq!(frame(&mut switch, Some(both)), Some(inner));
        // Only the outer level seen: used at once, even while the replica was in use.
        assert_eq!(frame(&mut switch, Some(outer)), Some(outer));
    }

    #[test]
    fn a_ring_whose_edges_are_lost_stands_on_its_inner_edge_or_the_central_disk() {
        let r = 100.0;
        let off = INNER_OFFSET_RATIO * r;
        let mut marker = vec![
            circle(0.0, 0.0, RING_INNER_RATIO * r, 1),
            circle(-off, -off, INNER_RADIUS_RATIOS[0] * r, 2),
            circle(off, -off, INNER_RADIUS_RATIOS[1] * r, 3),
            circle(off, off, INNER_RADIUS_RATIOS[2] * r, 4),
            circle(-off, off, INNER_RADIUS_RATIOS[3] * r, 5),
            circle(0.0, 0.0, CENTRAL_RATIO * r, 6),
        ];
        let params = ConcentricParams::default();
        let mut levels = Vec::new();
        let ring_of = |out: &[ConcentricCandidate]| -> Vec<[ContourEllipse; 2]> {
            out.iter().map(|c| c.levels[0].unwrap().ring).collect()
        };
        // Without the outer edge: one level, its outer edge implied at R by the inner one.
        let mut out = Vec::new();
        group_levels(&mut marker.clone(), &params, &mut levels, &mut out);
        let rings = ring_of(&out);
        assert_eq!(rings.len(), 1, "{rings:?}");
        assert_eq!(rings[0][0].contour, NO_CONTOUR);
        assert!((rings[0][0].ellipse.mean_radius() - r).abs() < 1e-9);
        assert_eq!(rings[0][1].contour, 1);
        // Without either ring edge (an occluder across both): the central disk stands for the
        // ring, both edges implied.
        let mut no_ring: Vec<_> = marker.iter().filter(|c| c.contour != 1).copied().collect();
        let mut out = Vec::new();
        group_levels(&mut no_ring, &params, &mut levels, &mut out);
        let rings = ring_of(&out);
        assert_eq!(rings.len(), 1, "{rings:?}");
        assert_eq!(
            (rings[0][0].contour, rings[0][1].contour),
            (NO_CONTOUR, NO_CONTOUR)
        );
        assert!((rings[0][0].ellipse.mean_radius() - r).abs() < 1e-9);
        assert!((rings[0][1].ellipse.mean_radius() - RING_INNER_RATIO * r).abs() < 1e-9);
        // With it: the real edge, and the inner edge makes no second candidate.
        marker.push(circle(0.0, 0.0, r, 0));
        let mut out = Vec::new();
        group_levels(&mut marker, &params, &mut levels, &mut out);
        let rings = ring_of(&out);
        assert_eq!(rings.len(), 1, "{rings:?}");
        assert_eq!((rings[0][0].contour, rings[0][1].contour), (0, 1));
    }

    #[test]
    fn three_inner_circles_make_a_level_with_a_placeholder_for_the_fourth() {
        let r = 100.0;
        let off = INNER_OFFSET_RATIO * r;
        // Image slots round the square (y down), the bottom-left circle (contour 5) hidden.
        let marker = vec![
            circle(0.0, 0.0, r, 0),
            circle(0.0, 0.0, RING_INNER_RATIO * r, 1),
            circle(-off, -off, INNER_RADIUS_RATIOS[0] * r, 2),
            circle(off, -off, INNER_RADIUS_RATIOS[1] * r, 3),
            circle(off, off, INNER_RADIUS_RATIOS[2] * r, 4),
            circle(0.0, 0.0, CENTRAL_RATIO * r, 6),
        ];
        let params = ConcentricParams::default();
        let mut levels = Vec::new();
        let levels_of = |ellipses: &[ContourEllipse], levels: &mut Vec<_>| -> Vec<LevelFits> {
            let mut out = Vec::new();
            group_levels(&mut ellipses.to_vec(), &params, levels, &mut out);
            out.iter()
                .map(|c| {
                    assert!(c.levels[1].is_none(), "a level of three is never merged");
                    c.levels[0].unwrap()
                })
                .collect()
        };
        let hidden_at = Vector2::new(300.0 - off, 200.0 + off);
        let check = |found: &[LevelFits], ring: (usize, usize)| {
            assert_eq!(found.len(), 1, "{found:?}");
            let slot = found[0].missing().expect("a placeholder");
            let placeholder = found[0].inner[slot];
            assert!((placeholder.ellipse.center - hidden_at).norm() < 1e-9);
            assert_eq!(placeholder.ellipse.area(), 0.0);
            let contours = (found[0].ring[0].contour, found[0].ring[1].contour);
            assert_eq!(contours, ring);
            assert!((found[0].ring[0].ellipse.mean_radius() - r).abs() < 1e-9);
        };
        // With the ring's two edges.
        check(&levels_of(&marker, &mut levels), (0, 1));
        // With the inner edge alone (taken for the outer edge, the circles' spacing is 16%
        // off), and with the central disk alone.
        let inner_edge: Vec<_> = marker.iter().filter(|c| c.contour != 0).copied().collect();
        check(&levels_of(&inner_edge, &mut levels), (NO_CONTOUR, 1));
        let disk: Vec<_> = marker.iter().filter(|c| c.contour > 1).copied().collect();
        check(&levels_of(&disk, &mut levels), (NO_CONTOUR, NO_CONTOUR));
        // Not where a ring has four: a whole marker elsewhere is the only level.
        let mut with_whole = marker.clone();
        with_whole.extend(marker.iter().map(|c| ContourEllipse {
            ellipse: Ellipse {
                center: c.ellipse.center + Vector2::new(400.0, 0.0),
                ..c.ellipse
            },
            contour: c.contour + 10,
        }));
        with_whole.push(circle(400.0 - off, off, INNER_RADIUS_RATIOS[3] * r, 15));
        let found = levels_of(&with_whole, &mut levels);
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(found[0].missing(), None);
        // Two circles make nothing, nor three whose spacing fits neither ring edge nor the
        // central disk (a third closer together).
        let two: Vec<_> = marker.iter().filter(|c| c.contour != 4).copied().collect();
        assert!(levels_of(&two, &mut levels).is_empty());
        let shrunk: Vec<_> = marker
            .iter()
            .map(|c| match c.contour {
                2..=4 => ContourEllipse {
                    ellipse: Ellipse {
                        center: Vector2::new(300.0, 200.0)
                            + (c.ellipse.center - Vector2::new(300.0, 200.0)) / 1.35,
                        ..c.ellipse
                    },
                    ..*c
                },
                _ => *c,
            })
            .collect();
        assert!(levels_of(&shrunk, &mut levels).is_empty());
    }

    #[test]
    fn a_ring_edge_off_the_inner_circles_scale_is_left_out() {
        // Inner centres round a square of side 2·k·R about (100, 80), R = 50 px, slightly
        // foreshortened along y (the affine scale is the geometric mean).
        let (r, squash) = (50.0, 0.8f64);
        let a = INNER_OFFSET_RATIO * r;
        let mut centres = [Vector2::new(100.0, 80.0); 6];
        for (c, (sx, sy)) in centres.iter_mut().zip(INNER_SIGNS) {
            *c += Vector2::new(sx * a, sy * a * squash);
        }
        let mean_r = r * squash.sqrt();
        let radii = |outer: f64, inner: f64| [0.0, 0.0, 0.0, 0.0, outer, inner];
        let inner = RING_INNER_RATIO * mean_r;
        assert_eq!(ring_edges_ok(&centres, &radii(mean_r, inner)), [true, true]);
        // The replica's outer edge taken for the central disk's (0.33 / 0.30).
        assert_eq!(
            ring_edges_ok(&centres, &radii(1.1 * mean_r, inner)),
            [false, true]
        );
        // Both edges on the same one.
        assert_eq!(
            ring_edges_ok(&centres, &radii(mean_r, mean_r)),
            [true, false]
        );
    }

    #[test]
    fn perspective_bias_vanishes_fronto_parallel() {
        let cam = Camera::from_hfov(640, 480, 60.0).unwrap();
        let pose = MarkerToCamera::look_at(
            &Vector3::new(0.0, 0.0, 3.0),
            &Vector3::zeros(),
            &Vector3::y(),
        )
        .unwrap();
        let h = ideal_homography(&cam, &pose);
        let b = centre_bias(&h, Vector2::new(0.1, 0.2), 0.05).unwrap();
        assert!(b.norm() < 1e-9);
        let tilted = MarkerToCamera::look_at(
            &Vector3::new(2.0, 0.0, 2.0),
            &Vector3::zeros(),
            &Vector3::y(),
        )
        .unwrap();
        let h = ideal_homography(&cam, &tilted);
        assert!(centre_bias(&h, Vector2::zeros(), 0.45).unwrap().norm() > 0.5);
    }
}
