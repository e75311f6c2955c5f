//! The `helipad` family: the international landing pad — a bright block letter "H" inside a
//! bright circle on a dark square — by day (paper 002, section 4.3) and at night (paper 003,
//! sections 4–5).
//!
//! Geometry (side S = 1 m by default, paper 003's pad): the dark square spans [−S/2, S/2]²; a
//! ring of outer radius [`CIRCLE_RADIUS_RATIO`]·S (45.8 cm) and width [`RING_WIDTH_RATIO`]·S;
//! an "H" [`H_WIDTH_RATIO`]·S wide (43.6 cm) and [`H_HEIGHT_RATIO`]·S high (50.8 cm) whose two
//! bars are [`H_STROKE_RATIO`]·S wide and whose crossbar is [`H_CROSSBAR_RATIO`]·S high. The
//! strokes are a fifth of the letter's height, the proportions of painted heliport letters,
//! and wide enough to stay 6 px across at 10 m with a 94° 1280×720 camera; the ring is 6 cm so
//! that it stays 3 px wide there. Every dimension can be changed ([`HelipadDimensions`]).
//!
//! The "H" looks the same after a half turn, so the pad fixes the yaw only up to 180°: the
//! detector reports the solution whose +Y axis (the top of the letter as printed) points up in
//! the image, and `detect --track` keeps the one nearest the previous pose.
//!
//! Keypoints: the twelve corners of the "H", clockwise from the top-left corner of the left bar
//! (see [`HelipadMarker::h_corners_m`]).
//!
//! Detection, each stage its own function:
//! 1. preprocess ([`preprocess`]): by day a 5×5 binomial blur; at night paper 003's low-light
//!    enhancement ([`crate::imgproc::enhance`]) and its 5×5 mean + 7×7 Gaussian; the mode is
//!    given or chosen from the frame's brightness with hysteresis ([`choose_light`]);
//! 2. binarise: adaptive mean threshold, box sums from a band of the integral image slid down
//!    the frame ([`crate::imgproc::integral::RowBand`]), bright pattern on the dark pad, the
//!    window from paper 003's altitude phases ([`threshold_window_px`]);
//! 3. components (outer borders, Suzuki–Abe) above the phase's minimum area, and paper 003's
//!    decision tree on each ([`decision_tree`]): node 1 squareness of the box, node 2 the
//!    ring-to-"H" and pattern-to-background area ratios, node 3 the nested holes (ring → hole →
//!    "H"), or for an occluded ring an "H"-shaped component on its own;
//! 4. identify: the component's outline must be a 12-gon with the "H"'s turns (convex, convex,
//!    concave, concave, convex, convex, twice); the homography from the letter's corners must fit
//!    all twelve, and through it the ring must be bright against the pad along at least
//!    [`HelipadParams::min_ring_fraction`] of its length (paper 002's rule that an "H" counts
//!    only inside a circle, occlusion-tolerant);
//! 5. keypoints: each of the twelve edges located to sub-pixel precision and fitted as a line on
//!    undistorted points; corners are the intersections;
//! 6. pose: PnP on the corners (shared solver); the ring's inner edge, predicted through the
//!    corners' homography and located on the frame in linear light (a point counts only where
//!    the ring's outer edge follows it), undistorted and fitted with a direct least-squares
//!    ellipse, again without the points far off it (`fit_ring`), gives paper 002's conic
//!    pose ([`crate::pose::circle`]); when one of its two solutions agrees with the PnP pose
//!    (centre within 3% of the range, normal within 5°), the ring's edge points join the
//!    corners in the final refinement, each paired with the circle point its ray meets
//!    (`pose_method`: `keypoints_and_conic`); the covariance counts those points across the
//!    circle only (`ring_and_corners_covariance`);
//! 7. when the corners cannot be refined or their pose fails the reprojection check, the
//!    conic's pose alone (`pose_method`: `conic`, [`MarkerFamily::direct_pose`]): centre and
//!    normal from the ellipse, the solution nearer "up" when the vehicle's attitude gives it
//!    ([`crate::markers::FrameContext::up_camera`]; paper 002 uses the IMU's gravity), else
//!    the one the outline's corners fit best; the yaw from those corners laid onto the plane
//!    ([`yaw_from_corners`]).

pub mod ann;
pub mod cnn;

use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

pub use super::choose_light;
use super::{
    check_positive, render_print_levels, Identified, Input, LightMode, MarkerError, MarkerFamily,
    Notes, Scratch,
};
use crate::geometry::conic::fit_ellipse_trimmed;
use crate::geometry::AltitudePhase;
use crate::geometry::{Camera, MarkerToCamera};
use crate::image::{sample_bilinear, sample_bilinear_mapped, GrayImage, ImageView};
use crate::imgproc::canny::blur5;
use crate::imgproc::contours::polygon_area;
use crate::imgproc::edges::{
    fit_straight_edge, linear_light_table, polygon_corners, profile_edge_offset, EdgePolarity,
    PROFILE_STEP_PX,
};
use crate::imgproc::enhance::{enhance, EnhanceParams};
use crate::imgproc::filter::mean5_gauss7;
use crate::imgproc::morphology::erode_square;
use crate::imgproc::polygon::approx_polygon_closed;
use crate::imgproc::threshold::{adaptive_threshold_mean_bright, AdaptiveThresholdParams};
use crate::pose::circle::{circle_poses, CirclePose};
use crate::pose::homography::{fit_homography, map_point};
use crate::pose::lm::{covariance_with_curve_points, DEFAULT_MIN_SIGMA_PX};
use crate::pose::{reprojection_rms_px, Correspondence, PoseEstimate};
use cnn::roi_input;

/// Ring outer radius as a fraction of the side (paper 003: 45.8 cm on 1 m).
pub const CIRCLE_RADIUS_RATIO: f64 = 0.458;
/// Ring width as a fraction of the side.
pub const RING_WIDTH_RATIO: f64 = 0.06;
/// Width of the "H" as a fraction of the side (paper 003: 43.6 cm).
pub const H_WIDTH_RATIO: f64 = 0.436;
/// Height of the "H" as a fraction of the side (paper 003: 50.8 cm).
pub const H_HEIGHT_RATIO: f64 = 0.508;
/// Width of each bar of the "H" as a fraction of the side.
pub const H_STROKE_RATIO: f64 = 0.10;
/// Height of the crossbar as a fraction of the side.
pub const H_CROSSBAR_RATIO: f64 = 0.10;
/// Gray level of the pad's dark square in the printable texture (the pattern is 255).
pub const BACKGROUND_GRAY: u8 = 64;

/// Paper 003's threshold windows (pixels at 1280×1024) for Approaching, Hovering, Descending
/// (Touch Down uses the last).
pub const PAPER_WINDOWS_PX: [f64; 3] = [29.0, 41.0, 51.0];
/// Paper 003's minimum component areas (pixels at 1280×1024) by phase.
pub const PAPER_MIN_AREAS_PX: [f64; 3] = [150.0, 500.0, 1200.0];
/// The threshold window is at least this many stroke widths (see [`threshold_window_px`]).
pub const STROKE_WINDOWS: f64 = 3.0;
/// The ring's expected image width (px) from which a night frame gets paper 003's smoothing
/// (twice its σ; see [`night_smoothing_is_papers`]).
pub const PAPER_SMOOTHING_MIN_RING_PX: f64 = 4.0;
/// The resolution paper 003's pixel sizes refer to.
const PAPER_PIXELS: f64 = 1280.0 * 1024.0;

/// Convex (true) or concave turn at each corner of the "H" outline, clockwise from the
/// top-left corner.
const H_TURNS: [bool; 12] = [
    true, true, false, false, true, true, true, true, false, false, true, true,
];
/// The conic pose's yaw comes from the outline's corners, which must fit it to this many
/// pixels RMS plus half the stroke's image width (the corner refinement's tolerance).
const CONIC_CORNER_TOLERANCE_PX: f64 = 2.0;
/// The outline's corners count with at least this noise in the conic pose's covariance, pixels.
const CONIC_MIN_CORNER_SIGMA_PX: f64 = 0.5;
/// The ring edge check samples this far inside the edge and beyond the ring's outer edge,
/// pixels.
const RING_CHECK_PX: f64 = 1.5;
/// Past a ring edge point the frame must fall back by this fraction of the rise at the edge.
const RING_FALL: f64 = 0.5;
/// Ring edge points within this many pixels of the first ellipse fit are always kept.
const RING_OUTLIER_FLOOR_PX: f64 = 0.3;
/// Angular samples of the ring check.
const RING_SAMPLES: usize = 32;
/// A ring sample counts as bright when it is this fraction of the letter's contrast above the
/// pad just inside the ring (the thin ring loses more contrast to blur than the strokes).
const RING_CONTRAST: f64 = 0.25;
/// Edge points sampled on the ring's inner edge for the conic.
const RING_EDGE_SAMPLES: usize = 64;

/// The pad's dimensions, metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HelipadDimensions {
    /// Side of the dark square.
    pub side_m: f64,
    /// Outer radius of the ring.
    pub circle_radius_m: f64,
    /// Width of the ring.
    pub ring_width_m: f64,
    /// Width of the "H".
    pub h_width_m: f64,
    /// Height of the "H".
    pub h_height_m: f64,
    /// Width of each vertical bar.
    pub h_stroke_m: f64,
    /// Height of the crossbar.
    pub h_crossbar_m: f64,
}

impl HelipadDimensions {
    /// Paper 003's proportions scaled to a square of side `side_m`.
    pub fn scaled(side_m: f64) -> Self {
        Self {
            side_m,
            circle_radius_m: CIRCLE_RADIUS_RATIO * side_m,
            ring_width_m: RING_WIDTH_RATIO * side_m,
            h_width_m: H_WIDTH_RATIO * side_m,
            h_height_m: H_HEIGHT_RATIO * side_m,
            h_stroke_m: H_STROKE_RATIO * side_m,
            h_crossbar_m: H_CROSSBAR_RATIO * side_m,
        }
    }

    /// Inner radius of the ring.
    pub fn ring_inner_m(&self) -> f64 {
        self.circle_radius_m - self.ring_width_m
    }

    /// Checks that the parts are positive and nest: the ring inside the square, the "H" inside
    /// the ring with room between them, the bars narrower than half the letter.
    pub fn validate(&self) -> Result<(), MarkerError> {
        for (name, v) in [
            ("side_m", self.side_m),
            ("circle_radius_m", self.circle_radius_m),
            ("ring_width_m", self.ring_width_m),
            ("h_width_m", self.h_width_m),
            ("h_height_m", self.h_height_m),
            ("h_stroke_m", self.h_stroke_m),
            ("h_crossbar_m", self.h_crossbar_m),
        ] {
            check_positive(name, v)?;
        }
        let invalid = |name, value, must| Err(MarkerError::Invalid { name, value, must });
        if self.circle_radius_m > self.side_m / 2.0 {
            return invalid(
                "circle_radius_m",
                self.circle_radius_m,
                "at most half the side",
            );
        }
        if self.ring_width_m >= self.circle_radius_m {
            return invalid(
                "ring_width_m",
                self.ring_width_m,
                "less than the circle radius",
            );
        }
        let half_diag = 0.5 * self.h_width_m.hypot(self.h_height_m);
        if half_diag >= 0.97 * self.ring_inner_m() {
            return invalid(
                "h_width_m",
                self.h_width_m,
                "small enough that the H's corners clear the ring",
            );
        }
        if 2.0 * self.h_stroke_m >= 0.9 * self.h_width_m {
            return invalid(
                "h_stroke_m",
                self.h_stroke_m,
                "less than 45% of the H's width",
            );
        }
        if self.h_crossbar_m >= 0.8 * self.h_height_m {
            return invalid(
                "h_crossbar_m",
                self.h_crossbar_m,
                "less than 80% of the H's height",
            );
        }
        Ok(())
    }

    /// Whether marker point (x, y) is on the bright pattern.
    pub fn is_pattern(&self, x: f64, y: f64) -> bool {
        let r = x.hypot(y);
        if r <= self.circle_radius_m && r >= self.ring_inner_m() {
            return true;
        }
        let (ax, ay) = (x.abs(), y.abs());
        let (w, h) = (self.h_width_m / 2.0, self.h_height_m / 2.0);
        let inner = w - self.h_stroke_m;
        (ax <= w && ay <= h) && (ax >= inner || ay <= self.h_crossbar_m / 2.0)
    }

    /// Area of the ring, m².
    fn ring_area(&self) -> f64 {
        std::f64::consts::PI * (self.circle_radius_m.powi(2) - self.ring_inner_m().powi(2))
    }

    /// Area of the "H", m².
    fn h_area(&self) -> f64 {
        2.0 * self.h_stroke_m * self.h_height_m
            + (self.h_width_m - 2.0 * self.h_stroke_m) * self.h_crossbar_m
    }
}

/// Detection parameters of the `helipad` family.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct HelipadParams {
    /// Day, night or automatic processing (default auto).
    pub mode: LightMode,
    /// Paper 003's altitude unit Δ, metres (default 1).
    pub delta_m: f64,
    /// Low-light enhancement.
    pub enhance: EnhanceParams,
    /// Auto mode switches to night below this mean gray level (default 40)…
    pub night_below: f64,
    /// …and back to day above this one (default 60).
    pub day_above: f64,
    /// A pixel is pattern when it is this many gray levels above its window's mean (default 6).
    pub threshold_offset: f64,
    /// Node 1: least ratio of the short to the long side of a component's box (default 0.45,
    /// a circle seen 60° off axis).
    pub min_squareness: f64,
    /// Node 2: measured area ratios may differ from the pad's by this factor (default 2.5; the
    /// outlines of thin strokes lose area at long range).
    pub area_ratio_tolerance: f64,
    /// Largest distance of an outline corner from the homography through all twelve, as a
    /// fraction of the stroke's image width (at least 15% of the letter's diagonal) plus 1.5 px
    /// (default 0.35).
    pub max_corner_residual: f64,
    /// Least fraction of the ring that must be bright against the pad (default 0.6).
    pub min_ring_fraction: f64,
    /// Least gray-level difference between the pattern and the pad (default 12 by day; at night
    /// it is measured on the enhanced frame).
    pub min_contrast: f64,
    /// Gamma of the camera's output, undone before sub-pixel edges (default 2.2).
    pub edge_gamma: f64,
    /// Day path: least probability paper 002's component classifier must give a component
    /// for it to be taken as the letter (default 0.2: a cheap first filter, the outline, ring
    /// and CNN tests come after it).
    pub min_letter_probability: f64,
    /// Day path: run the component classifier (default true).
    pub use_letter_classifier: bool,
    /// Node 4: least probability the CNN validator must give (default 0.5; 0 accepts all).
    pub min_validator_probability: f64,
    /// Run the CNN validator (default true; false for the geometric tree alone).
    pub use_validator: bool,
    /// Refine the pose with the ring's inner edge when its conic pose agrees with the corners'
    /// (default true: on `landing-day`, 40 frames, the mean position error went from 0.13% to
    /// 0.10% of the range and the 95th percentile from 0.48% to 0.32%; at night from 0.15% to
    /// 0.06% and 0.58% to 0.22%).
    pub fuse_conic: bool,
    /// Skip the keypoint pose and report the ring's conic pose alone (paper 002's, with the
    /// yaw from the letter; `pose_method`: `conic`) wherever it passes its checks (default
    /// false: it is the fallback when the corners cannot be refined or their pose is refused;
    /// true compares the two).
    pub conic_only: bool,
}

impl Default for HelipadParams {
    fn default() -> Self {
        Self {
            mode: LightMode::Auto,
            delta_m: 1.0,
            enhance: EnhanceParams::default(),
            night_below: 40.0,
            day_above: 60.0,
            threshold_offset: 6.0,
            min_squareness: 0.45,
            area_ratio_tolerance: 2.5,
            max_corner_residual: 0.35,
            min_ring_fraction: 0.6,
            min_contrast: 12.0,
            edge_gamma: 2.2,
            min_letter_probability: 0.2,
            use_letter_classifier: true,
            min_validator_probability: 0.5,
            use_validator: true,
            fuse_conic: true,
            conic_only: false,
        }
    }
}

/// A helipad candidate: the "H" outline's twelve corners (pixels, clockwise on screen from the
/// letter's top-left corner once identified) and what the decision tree saw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HelipadCandidate {
    /// Coarse corners of the "H".
    pub corners_px: [Vector2<f64>; 12],
    /// Whether the "H" sat in a hole of a closed ring (node 3); false for an occluded ring.
    pub nested: bool,
    /// Stroke width in pixels, measured by identify.
    pub stroke_px: f64,
    /// Pattern-minus-pad contrast on the preprocessed frame, measured by identify.
    pub contrast: f64,
    /// Whether the frame was processed as a night frame.
    pub night: bool,
}

/// The `helipad` family.
#[derive(Clone, Debug)]
pub struct HelipadMarker {
    dims: HelipadDimensions,
    params: HelipadParams,
    validator: Option<cnn::Validator>,
    letter: Option<ann::LetterClassifier>,
    keypoints_m: Vec<Vector3<f64>>,
    linear: [f64; 256],
}

impl HelipadMarker {
    /// Paper 003's pad scaled to side `side_m`.
    pub fn new(side_m: f64, params: HelipadParams) -> Result<Self, MarkerError> {
        Self::with_dimensions(HelipadDimensions::scaled(side_m), params)
    }

    /// A pad of any dimensions.
    pub fn with_dimensions(
        dims: HelipadDimensions,
        params: HelipadParams,
    ) -> Result<Self, MarkerError> {
        dims.validate()?;
        check_positive("delta_m", params.delta_m)?;
        check_positive("edge_gamma", params.edge_gamma)?;
        check_positive("enhance.k", params.enhance.k)?;
        check_positive("enhance.t0", params.enhance.t0)?;
        if !(0.0..=1.0).contains(&params.min_ring_fraction) {
            return Err(MarkerError::Invalid {
                name: "min_ring_fraction",
                value: params.min_ring_fraction,
                must: "in [0, 1]",
            });
        }
        let validator = if params.use_validator {
            Some(cnn::Validator::embedded()?)
        } else {
            None
        };
        let letter = if params.use_letter_classifier {
            Some(ann::LetterClassifier::embedded()?)
        } else {
            None
        };
        Ok(Self {
            dims,
            params,
            validator,
            letter,
            keypoints_m: Self::h_corners_m(&dims)
                .iter()
                .map(|p| Vector3::new(p.x, p.y, 0.0))
                .collect(),
            linear: linear_light_table(params.edge_gamma),
        })
    }

    /// The pad's dimensions.
    pub fn dimensions(&self) -> &HelipadDimensions {
        &self.dims
    }

    /// The twelve corners of the "H" in the marker plane, clockwise (seen from +Z) from the
    /// top-left corner of the left bar: along the top of the left bar, down its inner side to
    /// the crossbar, across, up the right bar's inner side, across its top, down its outer side,
    /// and the same way back along the bottom half.
    pub fn h_corners_m(d: &HelipadDimensions) -> [Vector2<f64>; 12] {
        let (w, h) = (d.h_width_m / 2.0, d.h_height_m / 2.0);
        let i = w - d.h_stroke_m;
        let c = d.h_crossbar_m / 2.0;
        [
            (-w, h),
            (-i, h),
            (-i, c),
            (i, c),
            (i, h),
            (w, h),
            (w, -h),
            (i, -h),
            (i, -c),
            (-i, -c),
            (-i, -h),
            (-w, -h),
        ]
        .map(|(x, y)| Vector2::new(x, y))
    }

    /// Paper 003's keypoints (section 5.2.4) from the twelve corners in
    /// [`Self::h_corners_m`]'s order: the four outer vertices of the "H" (its bounding
    /// parallelogram's: top-left, top-right, bottom-right, bottom-left, corners 0, 5, 6 and 11)
    /// and their mean, the paper's image of the centre (off the true one by the perspective
    /// bias; the detection's `center_px` is the pose's projection of the marker origin).
    pub fn paper_keypoints(corners: &[Vector2<f64>; 12]) -> ([Vector2<f64>; 4], Vector2<f64>) {
        let outer = [corners[0], corners[5], corners[6], corners[11]];
        let centre = outer.iter().sum::<Vector2<f64>>() / 4.0;
        (outer, centre)
    }

    /// The ring's edge points (normalised coordinates) as correspondences appended to `out`:
    /// each paired with the point of the ring's inner circle that its ray meets under `pose`
    /// (the closest-point pairing of ICP); a point whose ray runs along the plane or meets it
    /// at the centre is left out.
    fn push_ring_pairs(
        &self,
        camera: &Camera,
        pose: &MarkerToCamera,
        points: &[Vector2<f64>],
        out: &mut Vec<Correspondence>,
    ) {
        let r_in = self.dims.ring_inner_m();
        for p in points {
            let Some(local) = pose.marker_plane_point(p) else {
                continue;
            };
            let rho = local.x.hypot(local.y);
            if rho < 1e-9 {
                continue;
            }
            out.push(Correspondence {
                marker_m: Vector3::new(local.x / rho * r_in, local.y / rho * r_in, 0.0),
                image_px: camera.pixel_from_normalized(*p),
            });
        }
    }

    /// The light mode this frame is processed in.
    fn light_for(&self, frame: &ImageView<'_, u8>, was_night: bool) -> bool {
        match self.params.mode {
            LightMode::Day => false,
            LightMode::Night => true,
            LightMode::Auto => choose_light(
                frame,
                was_night,
                self.params.night_below,
                self.params.day_above,
            ),
        }
    }

    /// The "H" corners of an outline, clockwise on screen, or `None` when it is not an "H".
    /// Douglas–Peucker at a few tolerances first, finest first; then, when none gives twelve
    /// vertices with the letter's turns, a fine polygon reduced to twelve by dropping the least
    /// significant vertices (Visvalingam & Whyatt 1993): blur rounds the letter's corners into
    /// short chamfers that a single tolerance either keeps as extra vertices or cuts together
    /// with the strokes' ends.
    fn outline_corners(
        &self,
        pts: &[(i32, i32)],
        size: f64,
        stack: &mut Vec<(usize, usize)>,
        polygon: &mut Vec<usize>,
        points: &mut Vec<Vector2<f64>>,
    ) -> Option<[Vector2<f64>; 12]> {
        let as_points = |polygon: &[usize], points: &mut Vec<Vector2<f64>>| {
            points.clear();
            points.extend(polygon.iter().map(|&idx| {
                let (c, r) = pts[idx];
                Vector2::new(c as f64, r as f64)
            }));
        };
        for ratio in [0.015, 0.02, 0.03, 0.045, 0.065] {
            let eps = (ratio * size).max(0.8);
            approx_polygon_closed(pts, eps, stack, polygon);
            if polygon.len() == 12 {
                as_points(polygon, points);
                if let Some(c) = self.match_h(&clockwise(points)) {
                    return Some(c);
                }
            }
        }
        let eps = (0.01 * size).max(0.7);
        approx_polygon_closed(pts, eps, stack, polygon);
        if polygon.len() < 12 {
            return None;
        }
        as_points(polygon, points);
        reduce_polygon(points, 12);
        self.match_h(&clockwise(points))
    }

    /// The twelve "H" corners refined from the coarse ones `k`: a straight edge fitted between
    /// each pair of neighbours, the corners where neighbouring edges meet, each within a pixel
    /// tolerance of its coarse corner; into `out` (cleared), false when any step fails.
    fn refine_corners(
        &self,
        frame: &ImageView<'_, u8>,
        camera: &Camera,
        k: &[Vector2<f64>; 12],
        stroke_px: f64,
        scratch: &mut Work,
        out: &mut Vec<Correspondence>,
    ) -> bool {
        out.clear();
        // At night too the edges are located on the raw frame: on the enhanced one its tone
        // curve biased them (night position error 0.05% → 0.43% of the range on `night`).
        let mut lines = [(Vector2::zeros(), 0.0); 12];
        for e in 0..12 {
            match fit_straight_edge(
                frame,
                camera,
                k[e],
                k[(e + 1) % 12],
                true,
                &self.linear,
                &mut scratch.edge_points,
            ) {
                Some(line) => lines[e] = line,
                None => return false,
            }
        }
        let tolerance = |_| 2.0 + 0.5 * stroke_px;
        polygon_corners(&lines, k, camera, tolerance, |e, px| {
            out.push(Correspondence {
                marker_m: self.keypoints_m[e],
                image_px: px,
            })
        })
    }

    /// Sub-pixel points of the ring's inner edge (dark pad inside, bright ring outside),
    /// undistorted into normalised coordinates, into `points`: predicted through the exact
    /// homography of the marker plane to normalised coordinates that the refined corners give,
    /// then located along the ring's radial direction on the frame in linear light, as the
    /// corners' edges are.
    fn ring_edge_points(
        &self,
        frame: &ImageView<'_, u8>,
        camera: &Camera,
        corners: &[Correspondence],
        points: &mut Vec<Vector2<f64>>,
    ) {
        points.clear();
        let mut model = [Vector2::zeros(); 12];
        let mut norm = [Vector2::zeros(); 12];
        for (k, c) in corners.iter().take(12).enumerate() {
            model[k] = c.marker_m.xy();
            match camera.normalized_from_pixel(c.image_px) {
                Some(n) => norm[k] = n,
                None => return,
            }
        }
        let Some(hn) = fit_homography(&model, &norm) else {
            return;
        };
        let r_in = self.dims.ring_inner_m();
        let gap = 0.5 * (r_in - 0.5 * self.dims.h_width_m.hypot(self.dims.h_height_m));
        for s in 0..RING_EDGE_SAMPLES {
            let t = std::f64::consts::TAU * (s as f64 + 0.5) / RING_EDGE_SAMPLES as f64;
            let (sn, cs) = t.sin_cos();
            let on = |r: f64| {
                map_point(&hn, &Vector2::new(r * cs, r * sn))
                    .map(|n| camera.pixel_from_normalized(n))
            };
            let (Some(p), Some(q), Some(p_in)) = (
                on(r_in),
                on(r_in + 0.5 * self.dims.ring_width_m),
                on(r_in - gap),
            ) else {
                continue;
            };
            // Searched across half the ring's width outward and as far inward, at most 8 px
            // and at least 2 px, so that a ring 2.5 px wide (the 1 m pad at 10 m on a 640×480
            // 75° camera) is searched across it; the check below drops what the longer
            // search catches that is not the ring's edge. A ring under 1.5 px is not searched.
            let reach_out = (q - p).norm();
            if reach_out < 0.75 {
                continue;
            }
            let reach = reach_out.min((p_in - p).norm()).clamp(2.0, 8.0);
            let dir = (q - p) / reach_out;
            if !camera.contains(p + dir * reach) || !camera.contains(p - dir * reach) {
                continue;
            }
            let steps = (2.0 * reach / PROFILE_STEP_PX) as usize + 1;
            // Dark pad inside the ring, bright ring outside: the outward profile rises.
            let Some(off) = profile_edge_offset(
                frame,
                p,
                dir,
                -reach,
                steps,
                &self.linear,
                EdgePolarity::Rising,
                2.0,
            ) else {
                continue;
            };
            // A ring edge has the ring's outer edge behind it: past the ring's width the frame
            // falls back toward the pad's level. An occluder's or a shadow's edge crossing the
            // search has no such fall and is dropped.
            let edge = p + dir * off;
            let width = 2.0 * reach_out;
            let at = |d: f64| {
                let x = edge + dir * d;
                camera
                    .contains(x)
                    .then(|| sample_bilinear_mapped(frame, x.x, x.y, |v| self.linear[v as usize]))
            };
            let (Some(inside), Some(ring), Some(outside)) = (
                at(-RING_CHECK_PX),
                at(0.5 * width),
                at(width + RING_CHECK_PX),
            ) else {
                continue;
            };
            if !(ring - outside > RING_FALL * (ring - inside)) {
                continue;
            }
            if let Some(n) = camera.normalized_from_pixel(edge) {
                points.push(n);
            }
        }
    }

    /// Stage 1's last part on the contours in `scratch`: decision-tree nodes 1–3, by day paper
    /// 002's component classifier (not on the eroded image, which it was not trained on), and
    /// the outline test on every component; candidates appended to `out`.
    /// Stages 2–3 with a threshold window of `window` pixels on the preprocessed frame in
    /// `scratch.blurred`: the candidates into `out`.
    fn search_window(
        &self,
        window: usize,
        min_area: f64,
        night: bool,
        scratch: &mut Work,
        out: &mut Vec<HelipadCandidate>,
    ) {
        binarise(window, self.params.threshold_offset, scratch);
        self.collect_candidates(scratch, min_area, night, false, out);
        if out.is_empty() {
            // At long range the blurred "H" can touch the ring in the binary image (the gap
            // between them is 6 cm): one erosion parts them, as the chessboard detector parts
            // its squares.
            erode_square(
                &scratch.binary.view(),
                1,
                &mut scratch.morph_tmp,
                &mut scratch.eroded,
            );
            scratch.contours.find(&scratch.eroded.view());
            self.collect_candidates(scratch, min_area, night, true, out);
        }
    }

    fn collect_candidates(
        &self,
        scratch: &mut Work,
        min_area: f64,
        night: bool,
        eroded: bool,
        out: &mut Vec<HelipadCandidate>,
    ) {
        let n = scratch.contours.contours.len();
        for i in 0..n {
            let info = scratch.contours.contours[i];
            if info.is_hole {
                continue;
            }
            let pts = scratch.contours.points_of(i);
            let area = polygon_area(pts);
            if area < min_area.clamp(8.0, 40.0) {
                continue;
            }
            // Is this outline nested in a ring (outer border → hole → this)?
            let ring = info
                .parent
                .filter(|&p| scratch.contours.contours[p].is_hole)
                .and_then(|p| scratch.contours.contours[p].parent.map(|q| (q, p)));
            let nested = match ring {
                Some((outer, hole)) => {
                    let ring_pts = scratch.contours.points_of(outer);
                    let outer_area = polygon_area(ring_pts);
                    if outer_area < min_area {
                        false
                    } else {
                        let hole_area = polygon_area(scratch.contours.points_of(hole));
                        let h_holes: f64 = (0..n)
                            .filter(|&k| {
                                let c = scratch.contours.contours[k];
                                c.is_hole && c.parent == Some(i)
                            })
                            .map(|k| polygon_area(scratch.contours.points_of(k)))
                            .sum();
                        let h_area = area - h_holes;
                        let ring_area = outer_area - hole_area;
                        let (c0, r0, c1, r1) = bbox(ring_pts);
                        let (bw, bh) = (c1 - c0, r1 - r0);
                        let m = TreeMeasures {
                            squareness: bw.min(bh) / bw.max(bh),
                            ring_to_h: ring_area / h_area,
                            pattern_to_background: (ring_area + h_area)
                                / (outer_area - ring_area - h_area),
                        };
                        decision_tree(
                            &m,
                            &self.dims,
                            self.params.min_squareness,
                            self.params.area_ratio_tolerance,
                        )
                    }
                }
                None => false,
            };
            // Without a closed ring (occluded or out of frame) the "H" must be big enough on
            // its own; identify then looks for the ring's visible part.
            if !nested && area < min_area {
                continue;
            }
            let (c0, r0, c1, r1) = bbox(pts);
            let size = (c1 - c0).hypot(r1 - r0);
            if let (Some(letter), false, false) = (&self.letter, night, eroded) {
                scratch.own.roi.resize(ann::PATCH * ann::PATCH, 0.0);
                ann::component_patch(
                    &scratch.binary.view(),
                    (c0, r0, c1, r1),
                    &mut scratch.own.roi,
                );
                if (letter.letter_probability(&scratch.own.roi) as f64)
                    < self.params.min_letter_probability
                {
                    continue;
                }
            }
            let found = self.outline_corners(
                pts,
                size,
                &mut scratch.polygon_stack,
                &mut scratch.polygon,
                &mut scratch.points,
            );
            let Some(corners_px) = found else {
                continue;
            };
            out.push(HelipadCandidate {
                corners_px,
                nested,
                stroke_px: 0.0,
                contrast: 0.0,
                night,
            });
        }
    }

    /// Corner-to-homography check and convexity pattern on a coarse outline; returns the
    /// corners in the letter's order (one of the two half-turn-equivalent orders) or `None`.
    fn match_h(&self, poly: &[Vector2<f64>]) -> Option<[Vector2<f64>; 12]> {
        if poly.len() != 12 {
            return None;
        }
        let turns: [bool; 12] = std::array::from_fn(|k| {
            let a = poly[(k + 11) % 12];
            let b = poly[k];
            let c = poly[(k + 1) % 12];
            let (d1, d2) = (b - a, c - b);
            d1.x * d2.y - d1.y * d2.x > 0.0
        });
        let shift = (0..6).find(|&s| (0..12).all(|k| turns[(s + k) % 12] == H_TURNS[k]))?;
        Some(std::array::from_fn(|k| poly[(shift + k) % 12]))
    }
}

/// Stage 2 and the components of stage 3: the preprocessed frame in `scratch.blurred`
/// thresholded bright against its mean over a `window`-pixel box, `offset` above it, into
/// `scratch.binary`, and its outer borders and holes traced into `scratch.contours`.
pub fn binarise<S>(window: usize, offset: f64, scratch: &mut Scratch<S>) {
    let tp = AdaptiveThresholdParams {
        window_px: window,
        offset,
    };
    adaptive_threshold_mean_bright(
        &scratch.blurred.view(),
        &tp,
        &mut scratch.threshold_band,
        &mut scratch.binary,
    );
    scratch.contours.find(&scratch.binary.view());
}

/// Paper 003's preprocessing into `scratch.blurred`: by night enhancement (into
/// `scratch.enhanced`) then, where `paper_smoothing`, its 5×5 mean and 7×7 Gaussian, else the
/// day's 5×5 binomial blur (see [`night_smoothing_is_papers`]); by day the 5×5 binomial blur.
pub fn preprocess<S>(
    frame: &ImageView<'_, u8>,
    night: bool,
    paper_smoothing: bool,
    enhance_params: &EnhanceParams,
    scratch: &mut Scratch<S>,
) {
    if night {
        enhance(frame, enhance_params, &mut scratch.enhanced);
        if paper_smoothing {
            mean5_gauss7(
                &scratch.enhanced.view(),
                &mut scratch.filter_tmp,
                &mut scratch.blurred,
            );
        } else {
            blur5(
                &scratch.enhanced.view(),
                &mut scratch.blur_tmp,
                &mut scratch.blurred,
            );
        }
    } else {
        blur5(frame, &mut scratch.blur_tmp, &mut scratch.blurred);
    }
}

/// Whether a night frame is smoothed with paper 003's 5×5 mean and 7×7 Gaussian (together
/// σ ≈ 1.87 px): only where the ring, `ring_m` wide, is expected at least
/// [`PAPER_SMOOTHING_MIN_RING_PX`] wide at `altitude_m`; farther, or with the altitude unknown,
/// the day's 5×5 binomial (σ = 1 px). The paper's filter was sized for its camera and
/// altitudes: on a 640×480 camera at 10 m the ring is 2.4 px wide, the paper's filter smears it
/// into the background and the letter into the ring, and the binary pad no longer nests.
pub fn night_smoothing_is_papers(altitude_m: Option<f64>, ring_m: f64, focal_px: f64) -> bool {
    altitude_m.is_some_and(|alt| focal_px * ring_m / alt.max(0.05) >= PAPER_SMOOTHING_MIN_RING_PX)
}

/// The adaptive threshold's window for a frame `height_px` high: paper 003's box for the phase
/// (scaled from its 1024 rows), and never less than three times the stroke's expected image
/// width (a window narrower than a stroke hollows it out). With no altitude known, a quarter of
/// the frame's height, which keeps strokes solid down to the last metre; the threshold's cost
/// does not depend on the window.
pub fn threshold_window_px(
    phase: Option<AltitudePhase>,
    altitude_m: Option<f64>,
    stroke_m: f64,
    focal_px: f64,
    height_px: usize,
) -> usize {
    let scale = height_px as f64 / 1024.0;
    let w = match (phase, altitude_m) {
        (Some(p), Some(alt)) => {
            let paper = match p {
                AltitudePhase::Approaching => PAPER_WINDOWS_PX[0],
                AltitudePhase::Hovering => PAPER_WINDOWS_PX[1],
                _ => PAPER_WINDOWS_PX[2],
            } * scale;
            paper.max(STROKE_WINDOWS * focal_px * stroke_m / alt.max(0.05))
        }
        _ => height_px as f64 / 4.0,
    };
    (w.min(height_px as f64) as usize).max(5) | 1
}

/// Paper 003's minimum component area for a phase, scaled from 1280×1024 to `pixels`; the
/// Approaching area when the phase is not known.
pub fn min_component_area_px(phase: Option<AltitudePhase>, pixels: usize) -> f64 {
    let paper = match phase {
        None | Some(AltitudePhase::Approaching) => PAPER_MIN_AREAS_PX[0],
        Some(AltitudePhase::Hovering) => PAPER_MIN_AREAS_PX[1],
        Some(_) => PAPER_MIN_AREAS_PX[2],
    };
    paper * pixels as f64 / PAPER_PIXELS
}

/// What paper 003's decision tree nodes 1–3 measure on a ring component and the "H" nested in
/// it: the box's squareness and the two area ratios.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TreeMeasures {
    /// Short over long side of the ring's bounding box.
    pub squareness: f64,
    /// Ring area over "H" area.
    pub ring_to_h: f64,
    /// Pattern area (ring and "H") over the dark pad inside the ring.
    pub pattern_to_background: f64,
}

/// Nodes 1 and 2 of paper 003's decision tree (node 3, the nesting, is how the measures were
/// gathered): the box is square enough and both area ratios are within `tolerance` (a factor)
/// of the pad's.
pub fn decision_tree(
    m: &TreeMeasures,
    dims: &HelipadDimensions,
    min_squareness: f64,
    tolerance: f64,
) -> bool {
    let ring = dims.ring_area();
    let h = dims.h_area();
    let inside = std::f64::consts::PI * dims.ring_inner_m().powi(2) - h;
    let within = |measured: f64, expected: f64| {
        measured.is_finite() && measured >= expected / tolerance && measured <= expected * tolerance
    };
    m.squareness >= min_squareness
        && within(m.ring_to_h, ring / h)
        && within(m.pattern_to_background, (ring + h) / inside)
}

/// The twelve vertices of `poly` in clockwise order on screen (positive shoelace sum with v
/// down).
fn clockwise(poly: &[Vector2<f64>]) -> [Vector2<f64>; 12] {
    let mut p: [Vector2<f64>; 12] = std::array::from_fn(|k| poly[k % poly.len().max(1)]);
    let signed: f64 = (0..12)
        .map(|k| {
            let (a, b) = (p[k], p[(k + 1) % 12]);
            a.x * b.y - b.x * a.y
        })
        .sum();
    if signed < 0.0 {
        p.reverse();
    }
    p
}

/// Drops, one at a time, the vertex whose triangle with its two neighbours has the smallest
/// area, until `n` vertices are left (Visvalingam & Whyatt, "Line generalisation by repeated
/// elimination of points", 1993). Quadratic in the vertex count, which is small here.
pub fn reduce_polygon(poly: &mut Vec<Vector2<f64>>, n: usize) {
    while poly.len() > n.max(3) {
        let m = poly.len();
        let area = |k: usize| {
            let (a, b, c) = (poly[(k + m - 1) % m], poly[k], poly[(k + 1) % m]);
            ((b - a).perp(&(c - a))).abs()
        };
        let Some(k) = (0..m).min_by(|&i, &j| area(i).total_cmp(&area(j))) else {
            return;
        };
        poly.remove(k);
    }
}

/// The ellipse of the ring's inner edge from its sub-pixel points (normalised coordinates),
/// without the points far off it ([`fit_ellipse_trimmed`], distances in pixels, always keeping
/// those within [`RING_OUTLIER_FLOOR_PX`]). `None` when fewer than half of
/// [`RING_EDGE_SAMPLES`] points are left or the fit fails; `points` keeps the points fitted,
/// `distances` is a work list.
fn fit_ring(
    points: &mut Vec<Vector2<f64>>,
    distances: &mut Vec<f64>,
    camera: &Camera,
) -> Option<crate::geometry::conic::Conic> {
    // The points are on focal length 1.
    let focal = camera.fx().min(camera.fy());
    fit_ellipse_trimmed(
        points,
        distances,
        focal,
        RING_OUTLIER_FLOOR_PX,
        RING_EDGE_SAMPLES / 2,
    )
}

/// The covariance of a pose from the letter's twelve corners (`corrs[..12]`) and the ring's
/// edge points after them, each paired with a point of the ring's inner circle (centred on the
/// marker's origin): the ring's points count across the circle only, so the ring alone leaves
/// the yaw to the corners ([`covariance_with_curve_points`]); the corners' noise at least
/// `corner_floor_px`, the ring's at least the shared solver's default floor.
fn ring_and_corners_covariance(
    camera: &Camera,
    corrs: &[Correspondence],
    pose: &MarkerToCamera,
    corner_floor_px: f64,
    normals: &mut Vec<Vector2<f64>>,
) -> Option<nalgebra::Matrix6<f64>> {
    covariance_with_curve_points(
        camera,
        corrs,
        12,
        pose,
        (corner_floor_px, DEFAULT_MIN_SIGMA_PX),
        |m| Some(*m),
        normals,
    )
}

/// The full pose from a circle's 5-DoF pose and the letter's corners: each corner's ray
/// (normalised coordinates) meets the circle's plane, and the turn about the normal that best
/// lays the model's corners onto those points (least squares, the centre held) gives the
/// marker's axes; paper 002 takes the yaw from the "H" axis. `None` when a ray misses the plane
/// in front of the camera.
pub fn yaw_from_corners(
    circle: &CirclePose,
    model: &[Vector2<f64>; 12],
    corners_n: &[Vector2<f64>; 12],
) -> Option<MarkerToCamera> {
    let n = circle.normal;
    // Any axes in the plane: the camera's x projected onto it, and n × that.
    let seed = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = (seed - n * n.dot(&seed)).normalize();
    let e2 = n.cross(&e1);
    let (mut dot, mut cross) = (0.0, 0.0);
    for (m, c) in model.iter().zip(corners_n) {
        let ray = Vector3::new(c.x, c.y, 1.0);
        let denom = n.dot(&ray);
        if denom.abs() < 1e-12 {
            return None;
        }
        let s = n.dot(&circle.center) / denom;
        if s <= 0.0 {
            return None;
        }
        let x = ray * s - circle.center;
        let l = Vector2::new(x.dot(&e1), x.dot(&e2));
        dot += m.dot(&l);
        cross += m.x * l.y - m.y * l.x;
    }
    let theta = cross.atan2(dot);
    let (sn, cs) = theta.sin_cos();
    let x_axis = e1 * cs + e2 * sn;
    let y_axis = n.cross(&x_axis);
    Some(MarkerToCamera {
        rotation: Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x_axis, y_axis, n])),
        translation: circle.center,
    })
}

pub(crate) fn bbox(points: &[(i32, i32)]) -> (f64, f64, f64, f64) {
    let (mut c0, mut r0, mut c1, mut r1) = (i32::MAX, i32::MAX, i32::MIN, i32::MIN);
    for &(c, r) in points {
        c0 = c0.min(c);
        r0 = r0.min(r);
        c1 = c1.max(c);
        r1 = r1.max(r);
    }
    (c0 as f64, r0 as f64, c1 as f64 + 1.0, r1 as f64 + 1.0)
}

/// The helipad's own buffers and per-frame state ([`MarkerFamily::Scratch`]).
#[derive(Clone, Debug, Default)]
pub struct HelipadScratch {
    /// Whether the last frame was processed as a night frame (for the day/night hysteresis).
    pub night: bool,
    /// Camera height above the pad at the last detection, metres.
    pub previous_altitude_m: Option<f64>,
    /// The validator's activations.
    pub validator: cnn::ValidatorScratch,
    /// A region of interest resampled for the validator.
    pub roi: Vec<f32>,
    /// What the frame's output line reports.
    pub notes: HelipadNotes,
    /// The threshold window (with the minimum area and light) still to search in this frame
    /// when the candidates of the last give no pose (see [`MarkerFamily::widen_search`]).
    pub pending_window: Option<(usize, f64, bool)>,
}

/// What the helipad reports per frame, in this order: `altitude_phase`, `light`, `pose_method`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HelipadNotes {
    /// Paper 003's altitude phase the frame was processed in.
    pub altitude_phase: Option<AltitudePhase>,
    /// Day or night processing.
    pub light: Option<LightMode>,
    /// Which measurement the reported pose comes from (none without a detection).
    pub pose_method: Option<PoseMethod>,
}

/// Which measurement the reported pose comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseMethod {
    /// PnP on the family's keypoints.
    Keypoints,
    /// Keypoints and the circle's conic together.
    KeypointsAndConic,
    /// The circle's conic alone for the position and the plane's normal (paper 002, eq. 5–8),
    /// the family's axis for the yaw: the keypoints could not be refined or their pose failed
    /// the reprojection check.
    Conic,
}

impl PoseMethod {
    /// The method's name in the output.
    pub fn name(&self) -> &'static str {
        match self {
            PoseMethod::Keypoints => "keypoints",
            PoseMethod::KeypointsAndConic => "keypoints_and_conic",
            PoseMethod::Conic => "conic",
        }
    }
}

/// The buffers the helipad's stages are lent.
type Work = Scratch<HelipadScratch>;

impl MarkerFamily for HelipadMarker {
    type Candidate = HelipadCandidate;
    type Scratch = HelipadScratch;

    fn name(&self) -> &'static str {
        "helipad"
    }

    fn side_m(&self) -> f64 {
        self.dims.side_m
    }

    fn texture(&self, px: usize) -> GrayImage {
        render_print_levels(px, self.dims.side_m, BACKGROUND_GRAY, 255, |x, y| {
            self.dims.is_pattern(x, y)
        })
    }

    fn svg(&self) -> String {
        let d = &self.dims;
        let mm = |m: f64| m * 1000.0;
        let s = mm(d.side_m);
        let h = s / 2.0;
        let corners = Self::h_corners_m(d)
            .iter()
            .map(|p| format!("{:.3},{:.3}", h + mm(p.x), h - mm(p.y)))
            .collect::<Vec<_>>()
            .join(" ");
        let bg = BACKGROUND_GRAY;
        format!(
            concat!(
                "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{s}mm\" height=\"{s}mm\" ",
                "viewBox=\"0 0 {s} {s}\">\n",
                "  <rect width=\"{s}\" height=\"{s}\" fill=\"rgb({bg},{bg},{bg})\"/>\n",
                "  <circle cx=\"{h}\" cy=\"{h}\" r=\"{rm:.3}\" fill=\"none\" stroke=\"#fff\" ",
                "stroke-width=\"{rw:.3}\"/>\n",
                "  <polygon points=\"{corners}\" fill=\"#fff\"/>\n",
                "</svg>\n"
            ),
            s = s,
            h = h,
            bg = bg,
            rm = mm(d.circle_radius_m - d.ring_width_m / 2.0),
            rw = mm(d.ring_width_m),
            corners = corners,
        )
    }

    fn keypoints_m(&self) -> &[Vector3<f64>] {
        &self.keypoints_m
    }

    fn rotational_symmetry(&self) -> usize {
        2
    }

    fn candidates(&self, input: &Input<'_>, scratch: &mut Work, out: &mut Vec<HelipadCandidate>) {
        let frame = &input.gray;
        let (w, h) = (frame.width(), frame.height());
        if w < 16 || h < 16 {
            return;
        }
        // A later call in the frame (the search widened): the window left, on the same
        // preprocessed frame.
        if scratch.own.notes.light.is_some() {
            if let Some((window, min_area, night)) = scratch.own.pending_window.take() {
                self.search_window(window, min_area, night, scratch, out);
            }
            return;
        }
        let night = self.light_for(frame, scratch.own.night);
        scratch.own.night = night;
        let altitude = scratch
            .context
            .altitude_hint_m
            .or(scratch.own.previous_altitude_m);
        let phase = altitude.map(|a| AltitudePhase::of(a, self.params.delta_m));
        scratch.own.notes.light = Some(if night {
            LightMode::Night
        } else {
            LightMode::Day
        });
        scratch.own.notes.altitude_phase = phase;

        // The detector tells the focal length; a 90° lens when it did not.
        let focal = if scratch.context.focal_px > 0.0 {
            scratch.context.focal_px
        } else {
            w as f64 / 2.0
        };
        let paper_smoothing = night_smoothing_is_papers(altitude, self.dims.ring_width_m, focal);
        preprocess(frame, night, paper_smoothing, &self.params.enhance, scratch);
        let window = threshold_window_px(phase, altitude, self.dims.h_stroke_m, focal, h);
        let min_area = min_component_area_px(phase, w * h);
        // At night the local mean of a phase's window (a pad or two across) follows the
        // ground's patches and lets noise and bright ground join the ring on a noisy frame;
        // the wide window of an unknown altitude compares the pattern with the region's level
        // instead (the 140° fisheye at 12 m: 4 of 5 frames found with it, none with the
        // Approaching window), but loses the pad in a lamp's steep fall-off, where the phase's
        // window keeps it: the wide one first, the phase's where it finds nothing.
        let wide = threshold_window_px(None, None, self.dims.h_stroke_m, focal, h);
        if night && wide != window {
            self.search_window(wide, min_area, night, scratch, out);
            if !out.is_empty() {
                // Its candidates may give no pose: the phase's window then.
                scratch.own.pending_window = Some((window, min_area, night));
                return;
            }
        }
        self.search_window(window, min_area, night, scratch, out);
    }

    fn identify(
        &self,
        input: &Input<'_>,
        scratch: &mut Work,
        candidate: &HelipadCandidate,
    ) -> Option<Identified<HelipadCandidate>> {
        let frame = &input.gray;
        let c = candidate;
        let model = Self::h_corners_m(&self.dims);
        let hmg = fit_homography(&model, &c.corners_px)?;
        // Stroke width in pixels: the top edge of the left bar.
        let stroke_px = (c.corners_px[1] - c.corners_px[0])
            .norm()
            .min((c.corners_px[5] - c.corners_px[4]).norm());
        let diag = (c.corners_px[0] - c.corners_px[6])
            .norm()
            .max((c.corners_px[5] - c.corners_px[11]).norm());
        // Blur rounds the outline's corners, which the coarse polygon then cuts: a pixel and a
        // half on top of the relative tolerance.
        let tol = self.params.max_corner_residual * stroke_px.max(0.15 * diag) + 1.5;
        for (m, p) in model.iter().zip(&c.corners_px) {
            if (map_point(&hmg, m)? - p).norm() > tol {
                return None;
            }
        }
        let img = if scratch.blurred.width() == frame.width()
            && scratch.blurred.height() == frame.height()
        {
            scratch.blurred.view()
        } else {
            *frame
        };
        let (w, h) = (img.width() as f64, img.height() as f64);
        let sample = |x: f64, y: f64| -> Option<f64> {
            let p = map_point(&hmg, &Vector2::new(x, y))?;
            (p.x >= 0.0 && p.y >= 0.0 && p.x <= w - 1.0 && p.y <= h - 1.0)
                .then(|| sample_bilinear(&img, p.x, p.y))
        };
        let d = &self.dims;
        let (hw, hh) = (d.h_width_m / 2.0, d.h_height_m / 2.0);
        // Pattern samples on the strokes, pad samples in the notches of the letter.
        let bar_x = hw - d.h_stroke_m / 2.0;
        let notch_y = 0.5 * (hh + d.h_crossbar_m / 2.0);
        let bright = [
            (0.0, 0.0),
            (-bar_x, notch_y),
            (bar_x, notch_y),
            (-bar_x, -notch_y),
            (bar_x, -notch_y),
        ];
        let dark = [(0.0, notch_y), (0.0, -notch_y)];
        let mut pattern = 0.0;
        for &(x, y) in &bright {
            pattern += sample(x, y)?;
        }
        pattern /= bright.len() as f64;
        let mut pad = 0.0;
        for &(x, y) in &dark {
            pad += sample(x, y)?;
        }
        pad /= dark.len() as f64;
        let contrast = pattern - pad;
        if contrast < self.params.min_contrast {
            return None;
        }
        // The ring against the pad just inside it, around the circle.
        let ring_mid = d.circle_radius_m - d.ring_width_m / 2.0;
        let inside_r = 0.5 * (d.ring_inner_m() + 0.5 * d.h_width_m.hypot(d.h_height_m));
        let (mut seen, mut bright_ring) = (0, 0);
        for k in 0..RING_SAMPLES {
            let t = std::f64::consts::TAU * (k as f64 + 0.5) / RING_SAMPLES as f64;
            let (s, co) = t.sin_cos();
            let (Some(ring), Some(inside)) = (
                sample(ring_mid * co, ring_mid * s),
                sample(inside_r * co, inside_r * s),
            ) else {
                continue;
            };
            seen += 1;
            if ring - inside > RING_CONTRAST * contrast {
                bright_ring += 1;
            }
        }
        // At least a third of the ring in view, and enough of what is in view bright.
        if seen * 3 < RING_SAMPLES {
            return None;
        }
        let fraction = bright_ring as f64 / seen as f64;
        if fraction < self.params.min_ring_fraction {
            return None;
        }
        // Node 4: the CNN on the pad's region (the ring's box, grown by a tenth).
        let probability = match &self.validator {
            Some(v) => {
                let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
                for k in 0..RING_SAMPLES {
                    let t = std::f64::consts::TAU * k as f64 / RING_SAMPLES as f64;
                    let r = d.circle_radius_m;
                    let p = map_point(&hmg, &Vector2::new(r * t.cos(), r * t.sin()))?;
                    u0 = u0.min(p.x);
                    v0 = v0.min(p.y);
                    u1 = u1.max(p.x);
                    v1 = v1.max(p.y);
                }
                let (cu, cv) = ((u0 + u1) / 2.0, (v0 + v1) / 2.0);
                let (hw, hh) = (0.55 * (u1 - u0), 0.55 * (v1 - v0));
                scratch.own.roi.resize(cnn::INPUT * cnn::INPUT, 0.0);
                roi_input(
                    &img,
                    (cu - hw, cv - hh, cu + hw, cv + hh),
                    &mut scratch.own.roi,
                );
                let p = v.marker_probability(&scratch.own.roi, &mut scratch.own.validator) as f64;
                if p < self.params.min_validator_probability {
                    return None;
                }
                p
            }
            None => 1.0,
        };
        // Of the two half-turn-equivalent orders, the one whose top points up in the image.
        let top = (c.corners_px[0] + c.corners_px[5]) / 2.0;
        let bottom = (c.corners_px[6] + c.corners_px[11]) / 2.0;
        let corners_px = if top.y <= bottom.y {
            c.corners_px
        } else {
            std::array::from_fn(|k| c.corners_px[(k + 6) % 12])
        };
        Some(Identified {
            candidate: HelipadCandidate {
                corners_px,
                stroke_px,
                contrast,
                ..*c
            },
            score: contrast * fraction * probability * if c.nested { 1.0 } else { 0.5 },
        })
    }

    fn keypoints(
        &self,
        input: &Input<'_>,
        camera: &Camera,
        identified: &Identified<HelipadCandidate>,
        scratch: &mut Work,
        out: &mut Vec<Correspondence>,
    ) -> bool {
        let frame = &input.gray;
        out.clear();
        let c = identified.candidate;
        if self.params.conic_only {
            return false;
        }
        // The outline's own corners first; where one of them is off (at long range a corner of
        // the thresholded letter can be rounded off by pixels), the twelve as the homography
        // fitted to all of them places them.
        if !self.refine_corners(frame, camera, &c.corners_px, c.stroke_px, scratch, out) {
            let model = Self::h_corners_m(&self.dims);
            let Some(hmg) = fit_homography(&model, &c.corners_px) else {
                return false;
            };
            let mut placed = [Vector2::zeros(); 12];
            for (p, m) in placed.iter_mut().zip(&model) {
                match map_point(&hmg, m) {
                    Some(q) => *p = q,
                    None => return false,
                }
            }
            if !self.refine_corners(frame, camera, &placed, c.stroke_px, scratch, out) {
                return false;
            }
        }
        scratch.own.notes.pose_method = Some(PoseMethod::Keypoints);
        if self.params.fuse_conic {
            self.ring_edge_points(frame, camera, out, &mut scratch.points);
        }
        true
    }

    fn direct_pose(
        &self,
        input: &Input<'_>,
        camera: &Camera,
        identified: &Identified<HelipadCandidate>,
        scratch: &mut Work,
        out: &mut Vec<Correspondence>,
    ) -> Option<PoseEstimate> {
        let frame = &input.gray;
        out.clear();
        let c = identified.candidate;
        // The outline's corners are the keypoints reported; through their homography the
        // ring's inner edge is predicted and then located on the frame.
        for (p, m) in c.corners_px.iter().zip(&self.keypoints_m) {
            out.push(Correspondence {
                marker_m: *m,
                image_px: *p,
            });
        }
        self.ring_edge_points(frame, camera, out, &mut scratch.points);
        let conic = fit_ring(&mut scratch.points, &mut scratch.residuals, camera)?;
        let r_in = self.dims.ring_inner_m();
        let model = Self::h_corners_m(&self.dims);
        let mut corners_n = [Vector2::zeros(); 12];
        for (n, p) in corners_n.iter_mut().zip(&c.corners_px) {
            *n = camera.normalized_from_pixel(*p)?;
        }
        // Of the conic's two solutions: the one whose normal is nearer "up" when the attitude
        // gives it (paper 002), else the one under which the letter's corners fit best.
        let up = scratch.context.up_camera;
        let mut best: Option<(MarkerToCamera, f64, f64)> = None;
        for cp in circle_poses(&conic.q, r_in).iter() {
            let Some(pose) = yaw_from_corners(cp, &model, &corners_n) else {
                continue;
            };
            let residual = reprojection_rms_px(&out[..12], camera, &pose);
            let along_up = up.map_or(0.0, |u| cp.normal.dot(&u));
            let better = best.is_none_or(|(_, r, a)| match up {
                Some(_) => along_up > a,
                None => residual < r,
            });
            if better {
                best = Some((pose, residual, along_up));
            }
        }
        let (pose, corner_rms, _) = best?;
        // The yaw rests on the outline's corners: they must lie where the pose puts them
        // within the corner refinement's tolerance.
        if !(corner_rms <= CONIC_CORNER_TOLERANCE_PX + 0.5 * c.stroke_px) {
            return None;
        }
        // The pose's own residual: each ring point's distance from the circle, in pixels,
        // the ring points paired after the twelve corners in `out`.
        self.push_ring_pairs(camera, &pose, &scratch.points, out);
        let ring_err_px = reprojection_rms_px(&out[12..], camera, &pose);
        let inliers = out.len();
        let covariance = ring_and_corners_covariance(
            camera,
            out,
            &pose,
            CONIC_MIN_CORNER_SIGMA_PX,
            &mut scratch.edge_points,
        );
        out.truncate(12);
        scratch.own.notes.pose_method = Some(PoseMethod::Conic);
        Some(PoseEstimate {
            marker_to_camera: pose,
            reproj_err_px: ring_err_px,
            covariance,
            inliers,
        })
    }

    fn covariance(
        &self,
        camera: &Camera,
        corrs: &[Correspondence],
        estimate: &PoseEstimate,
        scratch: &mut Work,
    ) -> Option<nalgebra::Matrix6<f64>> {
        if corrs.len() <= 12 {
            return estimate.covariance;
        }
        ring_and_corners_covariance(
            camera,
            corrs,
            &estimate.marker_to_camera,
            DEFAULT_MIN_SIGMA_PX,
            &mut scratch.edge_points,
        )
    }

    fn refine_keypoints(
        &self,
        camera: &Camera,
        _identified: &Identified<HelipadCandidate>,
        pose: &MarkerToCamera,
        scratch: &mut Work,
        out: &mut Vec<Correspondence>,
    ) -> bool {
        if !self.params.fuse_conic || out.len() != 12 {
            return false;
        }
        let Some(conic) = fit_ring(&mut scratch.points, &mut scratch.residuals, camera) else {
            return false;
        };
        let r_in = self.dims.ring_inner_m();
        let q: Matrix3<f64> = conic.q;
        let normal = pose.rotation * Vector3::z();
        let range = pose.translation.norm();
        let agrees = circle_poses(&q, r_in).iter().any(|cp| {
            (cp.center - pose.translation).norm() < 0.03 * range
                && cp.normal.dot(&normal) > 5f64.to_radians().cos()
        });
        if !agrees {
            return false;
        }
        // The ring's edge points join the corners.
        self.push_ring_pairs(camera, pose, &scratch.points, out);
        scratch.own.notes.pose_method = Some(PoseMethod::KeypointsAndConic);
        true
    }

    fn start_frame(&self, scratch: &mut Work) {
        scratch.own.notes = HelipadNotes::default();
        scratch.own.pending_window = None;
    }

    fn widen_search(&self, scratch: &mut Work) -> bool {
        scratch.own.pending_window.is_some()
    }

    fn frame_done(&self, pose: Option<&MarkerToCamera>, scratch: &mut Work) {
        if pose.is_none() {
            scratch.own.notes.pose_method = None;
        }
        if let Some(p) = pose {
            let alt = p.camera_position_m().z;
            if alt.is_finite() && alt > 0.0 {
                scratch.own.previous_altitude_m = Some(alt);
                if scratch.own.notes.altitude_phase.is_none() {
                    scratch.own.notes.altitude_phase =
                        Some(AltitudePhase::of(alt, self.params.delta_m));
                }
            }
        }
    }

    fn notes(&self, scratch: &Work, out: &mut Notes) {
        let n = &scratch.own.notes;
        out.set_text("altitude_phase", n.altitude_phase.map(|p| p.name()));
        out.set_text("light", n.light.map(|l| l.name()));
        out.set_text("pose_method", n.pose_method.map(|m| m.name()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texture_layout_matches_the_documented_geometry() {
        let m = HelipadMarker::new(1.0, HelipadParams::default()).unwrap();
        let t = m.texture(200);
        let at = |x: f64, y: f64| {
            let c = ((x + 0.5) * 200.0) as usize;
            let r = ((0.5 - y) * 200.0) as usize;
            t.get(c, r).unwrap()
        };
        assert_eq!(at(0.0, 0.0), 255, "crossbar");
        assert_eq!(at(-0.17, 0.2), 255, "left bar");
        assert_eq!(at(0.0, 0.2), BACKGROUND_GRAY, "upper notch");
        assert_eq!(at(0.428, 0.0), 255, "ring");
        assert_eq!(at(0.0, 0.37), BACKGROUND_GRAY, "between the ring and the H");
        assert_eq!(at(0.49, 0.49), BACKGROUND_GRAY, "corner");
        assert!(m.svg().contains("<polygon"));
    }

    #[test]
    fn corners_turn_as_the_pattern_says() {
        let d = HelipadDimensions::scaled(1.0);
        let c = HelipadMarker::h_corners_m(&d);
        // Seen from +Z with +Y up on screen, v = −y: clockwise on screen.
        let screen: Vec<_> = c.iter().map(|p| Vector2::new(p.x, -p.y)).collect();
        let m = HelipadMarker::new(1.0, HelipadParams::default()).unwrap();
        let got = m.match_h(&screen).unwrap();
        assert!(got == screen[..] || got[0] == screen[6]);
        // A rectangle-ish 12-gon without notches is not an "H".
        let round: Vec<_> = (0..12)
            .map(|k| {
                let t = k as f64 * std::f64::consts::TAU / 12.0;
                Vector2::new(t.cos(), t.sin())
            })
            .collect();
        assert!(m.match_h(&round).is_none());
    }

    #[test]
    fn bad_dimensions_are_rejected() {
        let mut d = HelipadDimensions::scaled(1.0);
        d.h_width_m = 0.9;
        assert!(HelipadMarker::with_dimensions(d, HelipadParams::default()).is_err());
        let mut d = HelipadDimensions::scaled(1.0);
        d.ring_width_m = -1.0;
        assert!(HelipadMarker::with_dimensions(d, HelipadParams::default()).is_err());
        assert!(HelipadMarker::new(f64::NAN, HelipadParams::default()).is_err());
        // Paper 002's 9 cm circle scales.
        assert!(
            HelipadMarker::new(0.09 / CIRCLE_RADIUS_RATIO / 2.0, HelipadParams::default()).is_ok()
        );
    }

    #[test]
    fn windows_and_areas_follow_the_phases() {
        // At 1280×1024 the paper's boxes, unless the strokes would be wider.
        let w = |alt: f64| {
            threshold_window_px(
                Some(AltitudePhase::of(alt, 1.0)),
                Some(alt),
                0.01,
                600.0,
                1024,
            )
        };
        assert_eq!((w(9.0), w(5.0), w(2.0)), (29, 41, 51));
        // A 10 cm stroke at 1.5 m with f = 600 px is 40 px wide: the window grows to 121.
        assert_eq!(
            threshold_window_px(Some(AltitudePhase::Descending), Some(1.5), 0.1, 600.0, 1024),
            121
        );
        assert_eq!(threshold_window_px(None, None, 0.1, 600.0, 720), 181);
        assert_eq!(
            min_component_area_px(Some(AltitudePhase::Hovering), 1280 * 1024),
            500.0
        );
        assert!((min_component_area_px(None, 640 * 512) - 37.5).abs() < 1e-9);
    }

    #[test]
    fn night_smoothing_is_the_papers_where_the_ring_is_wide_enough() {
        // A 6 cm ring with f = 400 px: 4 px wide at 6 m.
        assert!(night_smoothing_is_papers(Some(5.9), 0.06, 400.0));
        assert!(night_smoothing_is_papers(Some(1.0), 0.06, 400.0));
        assert!(!night_smoothing_is_papers(Some(6.1), 0.06, 400.0));
        assert!(!night_smoothing_is_papers(None, 0.06, 400.0));
        // Both smooth; the paper's more (σ ≈ 1.87 px against 1): a 3 px bar keeps less peak.
        let bar = GrayImage::from_fn(40, 20, |c, _| if (18..21).contains(&c) { 255 } else { 0 });
        let peak = |paper: bool| {
            let mut s = Scratch::<()>::default();
            preprocess(&bar.view(), true, paper, &EnhanceParams::default(), &mut s);
            s.blurred.row(10)[19]
        };
        assert!(peak(true) < peak(false), "{} {}", peak(true), peak(false));
    }

    #[test]
    fn the_tree_accepts_the_pads_own_ratios_only() {
        let d = HelipadDimensions::scaled(1.0);
        let ring = d.ring_area();
        let h = d.h_area();
        let inside = std::f64::consts::PI * d.ring_inner_m().powi(2) - h;
        let good = TreeMeasures {
            squareness: 0.8,
            ring_to_h: ring / h,
            pattern_to_background: (ring + h) / inside,
        };
        assert!(decision_tree(&good, &d, 0.45, 2.5));
        for bad in [
            TreeMeasures {
                squareness: 0.3,
                ..good
            },
            TreeMeasures {
                ring_to_h: 10.0,
                ..good
            },
            TreeMeasures {
                pattern_to_background: 0.01,
                ..good
            },
        ] {
            assert!(!decision_tree(&bad, &d, 0.45, 2.5), "{bad:?}");
        }
    }

    #[test]
    fn light_mode_has_hysteresis() {
        let dark = GrayImage::filled(64, 64, 20);
        let mid = GrayImage::filled(64, 64, 50);
        let bright = GrayImage::filled(64, 64, 120);
        assert!(choose_light(&dark.view(), false, 40.0, 60.0));
        assert!(choose_light(&mid.view(), true, 40.0, 60.0));
        assert!(!choose_light(&mid.view(), false, 40.0, 60.0));
        assert!(!choose_light(&bright.view(), true, 40.0, 60.0));
    }

    proptest::proptest! {
        #[test]
        fn yaw_from_corners_gives_back_the_pose(
            roll in -0.6f64..0.6, pitch in -0.6f64..0.6, yaw in -3.1f64..3.1,
            x in -1.0f64..1.0, y in -1.0f64..1.0, z in 1.0f64..10.0,
        ) {
            let pose = MarkerToCamera {
                rotation: crate::geometry::rotation_from_rpy(std::f64::consts::PI + roll, pitch, yaw),
                translation: Vector3::new(x, y, z),
            };
            let model = HelipadMarker::h_corners_m(&HelipadDimensions::scaled(1.0));
            let corners = model.map(|m| {
                let p = pose.apply(&Vector3::new(m.x, m.y, 0.0));
                Vector2::new(p.x / p.z, p.y / p.z)
            });
            let circle = CirclePose {
                center: pose.translation,
                normal: pose.rotation * Vector3::z(),
            };
            let back = yaw_from_corners(&circle, &model, &corners).unwrap();
            proptest::prop_assert!(back.rotation_error(&pose) < 1e-9);
            proptest::prop_assert!((back.translation - pose.translation).norm() < 1e-12);
        }
    }

    #[test]
    fn papers_keypoints_are_the_outer_vertices_and_their_mean() {
        let d = HelipadDimensions::scaled(1.0);
        let (outer, centre) = HelipadMarker::paper_keypoints(&HelipadMarker::h_corners_m(&d));
        let (w, h) = (d.h_width_m / 2.0, d.h_height_m / 2.0);
        let want = [(-w, h), (w, h), (w, -h), (-w, -h)].map(|(x, y)| Vector2::new(x, y));
        assert_eq!(outer, want);
        assert!(centre.norm() < 1e-15);
    }

    #[test]
    fn ring_fit_drops_what_is_not_on_the_ellipse() {
        let camera = Camera::from_hfov(640, 480, 75.0).unwrap();
        let f = camera.fx().min(camera.fy());
        let (c, a, b) = (Vector2::new(0.1, -0.05), 0.2, 0.15);
        let mut points: Vec<_> = (0..RING_EDGE_SAMPLES)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / RING_EDGE_SAMPLES as f64;
                // Every eighth point 4 px off, as an occluder's edge would put it.
                let off = if k % 8 == 3 { 4.0 / f } else { 0.0 };
                c + Vector2::new((a + off) * t.cos(), (b + off) * t.sin())
            })
            .collect();
        let mut work = Vec::new();
        let conic = fit_ring(&mut points, &mut work, &camera).unwrap();
        assert_eq!(points.len(), RING_EDGE_SAMPLES - RING_EDGE_SAMPLES / 8);
        let e = conic.ellipse().unwrap();
        assert!((e.center - c).norm() < 1e-9, "{:?}", e.center);
        // Too few points left: no fit.
        points.truncate(RING_EDGE_SAMPLES / 2 - 1);
        assert!(fit_ring(&mut points, &mut work, &camera).is_none());
    }
}
