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
//! Files: `edges.rs` (stages 0–1), `grouping.rs` (2), `orientation.rs` (3, and the checks of
//! a level of three), `outline.rs` (the geometry of stages 4–6), this file (the marker, its
//! buffers and notes, and the stages as the trait's methods), `tests.rs`.
//!
//! Detection, each stage its own function (the paper's pipeline, section 4):
//! 0. On frames of [`COARSE_MIN_PIXELS`] or more ([`ConcentricParams::coarse_first`]) the
//!    search goes step by step ([`SearchStep`]), each step only when the ones before gave no
//!    candidate or their candidates no pose ([`MarkerFamily::widen_search`]), so that its cost
//!    is bounded by the frame's size whatever the ground: [`coarse_region`] runs stage 1 on
//!    the frame at half resolution with four times Canny's floor (the print's black on white,
//!    not the ground's texture), its hysteresis seeded by the strongest edges only
//!    ([`COARSE_MAX_SEEDS`]); where its candidates are big enough (inner circles of 5 px and
//!    more, both levels or a lone one big enough for a replica to have shown), they are the
//!    candidates, their keypoints placed on the full frame's edges all the same; then stage 1
//!    at full resolution in the regions round the rings, the concentric pairs and the lone
//!    rings with inner circles it found, most promising first ([`MAX_REGIONS`],
//!    [`REGIONS_MAX_AREA_RATIO`]); then the whole frame's strong edges, seeded by the
//!    strongest [`STRONG_MAX_SEEDS`] of its pixels; then, on a faint or smooth frame only
//!    ([`FAINT_MAX_STRONG_EDGES`]), all its edges, again from a bounded number of seeds
//!    ([`WHOLE_MAX_SEEDS`]);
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
use crate::geometry::conic::{concentric_centre, fit_ellipse, Ellipse};
use crate::geometry::{Camera, MarkerToCamera};
use crate::image::{region_of_box, sample_bilinear, GrayImage, ImageView};
use crate::imgproc::canny::{
    blur5, canny, canny_hysteresis_seeded, canny_suppress, split_junctions_of, CannyParams,
};
use crate::imgproc::edges::{
    linear_light_table, profile_edge_offset, EdgePolarity, PROFILE_STEP_PX,
};
use crate::imgproc::filter::halve;
use crate::pose::Correspondence;

mod edges;
mod grouping;
mod orientation;
mod outline;

use edges::*;
pub use edges::{
    coarse_region, find_ellipses, COARSE_MAX_SEEDS, COARSE_MIN_PIXELS, FAINT_MAX_STRONG_EDGES,
    MAX_REGIONS, REGIONS_MAX_AREA_RATIO, STRONG_MAX_SEEDS, WHOLE_MAX_SEEDS,
};
pub use grouping::group_levels;
use grouping::*;
use orientation::*;
use outline::*;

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
    /// The coarse pass's seeds: (box, class, pairs), see [`coarse_region`].
    pub seeds: Vec<([f64; 4], u8, u32)>,
    /// The regions to search at full resolution, most promising first.
    pub regions: Vec<(usize, usize, usize, usize)>,
    /// The search's next step in this frame.
    pub next: SearchStep,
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

/// The steps of the search of a frame, in order ([`MarkerFamily::candidates`] takes the next
/// one each time it is called in a frame, until one gives candidates).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SearchStep {
    /// The half resolution (and the regions it gives).
    #[default]
    Coarse,
    /// The `n`th region round the coarse pass's pairs.
    Region(usize),
    /// The whole frame's strong edges.
    StrongEdges,
    /// All the whole frame's edges (a faint frame only, on frames searched coarse first).
    WholeFrame,
    /// Nothing left to search.
    Done,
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
        // A later call in one frame (its notes hold the last search) is the search widened
        // after the candidates of the last gave no pose (`widen_search`): the next step.
        if scratch.own.notes.edge_search.is_none() {
            scratch.own.next = SearchStep::Coarse;
        }
        if !(self.params.coarse_first && big) {
            // The paper's search: the whole frame, all its edges, once.
            scratch.own.notes.edge_search = Some(EdgeSearch::WholeFrame);
            scratch.own.next = SearchStep::Done;
            find_ellipses(frame, &self.params, scratch);
            group_found(&self.params, scratch, out);
            return;
        }
        // Step by step until one gives candidates: the cost is bounded by the frame's size and
        // the regions' budget, whatever the ground.
        loop {
            match scratch.own.next {
                SearchStep::Coarse => {
                    coarse_region(frame, &self.params, scratch);
                    scratch.own.next = SearchStep::Region(0);
                    // A marker big enough at half resolution: its candidates as they are
                    // (keypoints are placed on the full frame's edges anyway).
                    if coarse_candidates(scratch, out) {
                        scratch.own.notes.edge_search = Some(EdgeSearch::HalfResolution);
                        return;
                    }
                }
                SearchStep::Region(i) => {
                    let Some(&(col, row, w, h)) = scratch.own.regions.get(i) else {
                        scratch.own.next = SearchStep::StrongEdges;
                        continue;
                    };
                    scratch.own.next = SearchStep::Region(i + 1);
                    let view = frame
                        .roi(col, row, w, h)
                        .expect("the coarse regions are clamped to the frame");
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
                SearchStep::StrongEdges => {
                    // The whole frame's strong edges (the print's black on white at the coarse
                    // pass's floor): on textured ground a few thousand edge pixels where all
                    // of them are tens of thousands.
                    scratch.own.next = SearchStep::WholeFrame;
                    blur5(frame, &mut scratch.blur_tmp, &mut scratch.blurred);
                    canny_suppress(
                        &scratch.blurred.view(),
                        &self.params.canny,
                        &mut scratch.canny,
                    );
                    // The strongest edges only, at most a share of the frame as seeds: on
                    // textured ground (photographed gravel, bark, paving) those above the
                    // strong floor are 5–6% of the frame, and tracing and fitting them all
                    // cost several times the rest of the search; the print's black on white
                    // is among the strongest.
                    canny_hysteresis_seeded(
                        &strong_edges(&self.params.canny),
                        STRONG_MAX_SEEDS,
                        &mut scratch.canny,
                        &mut scratch.binary,
                    );
                    ellipses_of_edges(&self.params, scratch);
                    group_found(&self.params, scratch, out);
                    if !out.is_empty() {
                        scratch.own.notes.edge_search = Some(EdgeSearch::StrongEdges);
                        return;
                    }
                }
                SearchStep::WholeFrame => {
                    scratch.own.next = SearchStep::Done;
                    // All the edges only where the frame is faint (few strong edges: the print
                    // may be below the strong floor); on textured ground they are tens of
                    // thousands, and a marker there has strong edges. The strong-edge step's
                    // suppression is still in `scratch.canny`.
                    let strong_seeds = scratch
                        .canny
                        .seeds_at_least(strong_edges(&self.params.canny).min_high);
                    let pixels = frame.width() * frame.height();
                    if strong_seeds as f64 > FAINT_MAX_STRONG_EDGES * pixels as f64 {
                        scratch.own.notes.edge_search = Some(EdgeSearch::StrongEdges);
                        return;
                    }
                    // Its seeds at most a share of the frame too (a blurred frame of textured
                    // ground is faint, and its edges many).
                    canny_hysteresis_seeded(
                        &self.params.canny,
                        WHOLE_MAX_SEEDS,
                        &mut scratch.canny,
                        &mut scratch.binary,
                    );
                    ellipses_of_edges(&self.params, scratch);
                    group_found(&self.params, scratch, out);
                    scratch.own.notes.edge_search = Some(EdgeSearch::WholeFrame);
                    return;
                }
                SearchStep::Done => return,
            }
        }
    }

    fn identify(
        &self,
        input: &Input<'_>,
        _scratch: &mut Work,
        candidate: &ConcentricCandidate,
    ) -> Option<Identified<ConcentricCandidate>> {
        let frame = &input.gray;
        let c = candidate;
        let min_contrast = self.params.min_contrast;
        let (first, parity) = orient_level(frame, c.levels[0].as_ref()?, min_contrast)?;
        if !structure_ok(frame, &first, parity, min_contrast) {
            return None;
        }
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
            if let Some((second, 1)) = orient_level(frame, inner, min_contrast) {
                if structure_ok(frame, &second, 1, min_contrast) {
                    out.levels[1] = Some(LevelFits { level: 1, ..second });
                }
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
            let Some((mut turn, err, second)) =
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
                    let (t, ..) = best_rotation(self.side_m, level, &centres, &areas, Some(j))?;
                    hidden_at(&centres, j, t).map(|at| (j, t, Some(at)))
                }),
                None => None,
            };
            // Four circles must name their turn by their sizes: four of one size are not the
            // marker's (a poster of a ring with four equal dots).
            if missing.is_none() && taken_hidden.is_none() && second - err < FOUR_AREA_MARGIN {
                return false;
            }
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
        // Candidates that gave no pose: the search's next step may give another, or the same
        // one better placed.
        scratch.own.next != SearchStep::Done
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
mod tests;
