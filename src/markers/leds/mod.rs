//! The `leds` family: paper 002's four infrared LEDs (§4.1), seen by an ordinary camera (an
//! IR-pass filter on a board camera, or a plain camera at night).
//!
//! The pattern ([`LedLayout`], one definition for the family and the renderer's
//! `--points ir-leds`): four LEDs on a black board of side S, in units of S/46 (centimetres on
//! the paper's 46 cm board): L (−19, −8), M (0, 16) and R (19, −8), an isosceles triangle with
//! its apex M, 38 cm across as in the paper, and V (6, 0) inside it, off its axis, so that the
//! four fix the yaw; the LEDs' centres 1 unit above the board, their emitting discs 0.25
//! units in radius. Keypoints L, M, R, V. V inside the triangle makes the four a concave
//! set, which no view of a convex one can match (a perspective image of points in front of
//! the camera keeps which of them lies inside the triangle of the others): four lamps on a
//! rectangle, a square fixture, two pairs of headlights are never the pattern, whatever the
//! view (with V outside, near the parallelogram's fourth corner, a lamp fixture seen at a
//! slant fitted as well as the pattern itself).
//!
//! Detection:
//! 1. candidates — bright spots ([`spots`]: a threshold relative to the frame, run-length
//!    components, size, roundness and isolation checks, centres from the pixels downhill of
//!    each core), then every labelling of four of them as L, M, R, V (ordered triples with the
//!    fourth among the rest, at most [`spots::MAX_SPOTS`] spots) such that L → R → M turns as
//!    a view of the board's front does, V lies inside the triangle L M R and within
//!    [`LedParams::affine_tolerance`]·|LR| of where the affine map of L, M, R puts it, and the
//!    spots are alike in size; the best [`MAX_QUARTETS`] by that fit are then verified (the
//!    fourth point confirms the other three, which needs the camera: the detector lends it in
//!    [`super::FrameContext::camera`]): paper 002's isosceles P3P of
//!    [`crate::pose::isosceles`] on L, M, R, every solution in the operating range (the camera
//!    in front of the board, within [`LedParams::max_view_angle_deg`] of its normal) ranked by
//!    the four points' reprojection errors eᵢ (pixels), the confidence c = exp(−Σeᵢ/σ²) of
//!    eq. 4 from the best, at least [`LedParams::min_confidence`]; no spot too big for the
//!    pattern's size in the image; by day a board darker than the ground round it, and at
//!    any time a board that holds no bright thing but the LEDs (a grid of samples over it:
//!    four specks of a printed chessboard or of gravel fit now and then, their ground is
//!    never black);
//! 2. identify — ranks the verified patterns by their confidence;
//! 3. pose (the family's own, [`MarkerFamily::direct_pose`]; its points are not on the board's
//!    plane): LM on all four points from the two best P3P solutions (the plane's two poses,
//!    which a far or face-on pattern barely tells apart), and the covariance scaled by 1/c (the
//!    filter trusts a doubtful pattern less, as the paper's Kalman gain does). When the
//!    vehicle's attitude gives "up", LM weighs the board's tilt against a level board
//!    ([`crate::pose::NormalPrior`], [`LedParams::level_sigma_deg`]): four points a few tens
//!    of pixels apart show their yaw and position well but their tilt barely, which the
//!    autopilot knows.
//!
//! The confidence is in the output line (`confidence`, with `spots`, the bright spots found).
//! With `--track` the detector searches the region round the predicted board first (shared
//! code), which is the window round the predicted spots.

pub mod spots;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use self::spots::{find_spots, Spot, SpotParams, SpotScratch};
use super::quartet::{board_grid, QuartetParams, QuartetSolver, Verified};
use super::{
    check_positive, render_print, Identified, Input, MarkerError, MarkerFamily, NoteValue, Notes,
    Reads, Scratch,
};
use crate::geometry::{Camera, MarkerToCamera};
use crate::image::{sample_bilinear, GrayImage};
use crate::pose::{Correspondence, PoseEstimate};

pub use super::quartet::{LAYOUT, UNIT};

/// The paper's board: 46 cm, for a 38 cm pattern.
pub const DEFAULT_SIDE_M: f64 = 0.46;

/// Height of the LEDs' centres above the board, units.
pub const LED_HEIGHT: f64 = 1.0;
/// Radius of an LED's emitting disc, units.
pub const LED_RADIUS: f64 = 0.25;
/// Points on the board clear of the LEDs where it must look dark, units.
const BOARD_SAMPLES: [(f64, f64); 6] = [
    (-9.0, 4.0),
    (9.0, 8.0),
    (0.0, -4.0),
    (-12.0, -16.0),
    (14.0, -16.0),
    (-14.0, 14.0),
];

/// The pattern for a board of side `side_m`, the one definition the family and the renderer
/// share.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LedLayout {
    /// Board side, metres.
    pub side_m: f64,
}

impl LedLayout {
    /// The LEDs' centres L, M, R, V, marker frame, metres.
    pub fn centers_m(&self) -> [Vector3<f64>; 4] {
        super::quartet::layout_m(self.side_m, LED_HEIGHT)
    }

    /// Radius of an LED's emitting disc, metres.
    pub fn led_radius_m(&self) -> f64 {
        LED_RADIUS * UNIT * self.side_m
    }
}

/// Detection parameters of the `leds` family.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LedParams {
    /// Bright spots.
    pub spots: SpotParams,
    /// The labelling, the verification and the pose (shared with `balls`).
    #[serde(flatten)]
    pub quartet: QuartetParams,
}

/// Four spots labelled L, M, R, V, verified: with the poses the fourth confirms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quartet {
    /// The spots, L, M, R, V.
    pub spots: [Spot; 4],
    /// The isosceles P3P's solutions and eq. 4's confidence.
    pub verified: Verified,
}

/// The family's per-frame state.
#[derive(Clone, Debug, Default)]
pub struct LedScratch {
    spots: SpotScratch,
    found: Vec<Spot>,
    /// Labellings passing the affine check: the spots' indices (L, M, R, V) and the residual.
    labelled: Vec<([u8; 4], f64)>,
    /// Each spot's viewing ray.
    rays: Vec<Option<Vector3<f64>>>,
    /// The detection's confidence (eq. 4), when there was one.
    pub confidence: Option<f64>,
    /// The best confidence of the frame's patterns, rejected ones included.
    pub best_confidence: Option<f64>,
}

/// The `leds` pattern on a board of a given side.
#[derive(Clone, Debug)]
pub struct LedMarker {
    layout: LedLayout,
    params: LedParams,
    solver: QuartetSolver,
}

impl LedMarker {
    /// The pattern on a board of side `side_m` metres.
    pub fn new(side_m: f64, params: LedParams) -> Result<Self, MarkerError> {
        check_positive("side_m", side_m)?;
        check_positive("spots.isolation", params.spots.isolation)?;
        let layout = LedLayout { side_m };
        let solver = QuartetSolver::new(layout.centers_m(), params.quartet)?;
        Ok(Self {
            layout,
            params,
            solver,
        })
    }

    /// The layout.
    pub fn layout(&self) -> LedLayout {
        self.layout
    }
}

impl MarkerFamily for LedMarker {
    type Candidate = Quartet;
    type Scratch = LedScratch;

    fn name(&self) -> &'static str {
        "leds"
    }

    fn side_m(&self) -> f64 {
        self.layout.side_m
    }

    fn texture(&self, px: usize) -> GrayImage {
        let centers = self.layout.centers_m();
        let r2 = self.layout.led_radius_m().powi(2);
        render_print(px, self.layout.side_m, |x, y| {
            centers
                .iter()
                .any(|c| (x - c.x).powi(2) + (y - c.y).powi(2) <= r2)
        })
    }

    fn svg(&self) -> String {
        // A drilling template: the board, each LED's centre with a cross and its emitting
        // disc, and the centres in millimetres from the board's centre (x right, y up).
        let s = self.layout.side_m * 1000.0;
        let rad = self.layout.led_radius_m() * 1000.0;
        let mut out = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{s}mm\" height=\"{s}mm\" viewBox=\"0 0 {s} {s}\">\n\
<rect x=\"0\" y=\"0\" width=\"{s}\" height=\"{s}\" fill=\"#000\"/>\n"
        );
        let font = s / 60.0;
        for (c, name) in self.layout.centers_m().iter().zip(["L", "M", "R", "V"]) {
            let (x, y) = (c.x * 1000.0, c.y * 1000.0);
            let (u, v) = (s / 2.0 + x, s / 2.0 - y);
            let arm = 4.0 * rad;
            out.push_str(&format!(
                "<circle cx=\"{u:.2}\" cy=\"{v:.2}\" r=\"{rad:.2}\" fill=\"#fff\"/>\n\
<path d=\"M{a:.2} {v:.2}H{b:.2}M{u:.2} {c:.2}V{d:.2}\" stroke=\"#fff\" stroke-width=\"{sw:.2}\"/>\n\
<text x=\"{tx:.2}\" y=\"{ty:.2}\" text-anchor=\"{anchor}\" fill=\"#fff\" font-family=\"sans-serif\" font-size=\"{font:.2}\">{name} ({x:.1}, {y:.1}) mm</text>\n",
                a = u - arm,
                b = u + arm,
                c = v - arm,
                d = v + arm,
                sw = rad / 5.0,
                // Labels toward the board's middle, inside it.
                tx = if x > 0.0 { u - arm } else { u + arm },
                anchor = if x > 0.0 { "end" } else { "start" },
                ty = v - arm,
            ));
        }
        out.push_str("</svg>\n");
        out
    }

    fn keypoints_m(&self) -> &[Vector3<f64>] {
        self.solver.keypoints_m()
    }

    fn reads(&self) -> Reads {
        Reads::GrayOrMosaic
    }

    fn start_frame(&self, scratch: &mut Scratch<LedScratch>) {
        scratch.own.confidence = None;
        scratch.own.best_confidence = None;
    }

    fn solves_own_pose(&self) -> bool {
        true
    }

    fn candidates(
        &self,
        input: &Input<'_>,
        scratch: &mut Scratch<LedScratch>,
        out: &mut Vec<Quartet>,
    ) {
        let Some(camera) = scratch.context.camera.clone() else {
            return;
        };
        let own = &mut scratch.own;
        find_spots(
            &input.gray,
            &self.params.spots,
            &mut own.spots,
            &mut own.found,
        );
        self.solver.labellings(&mut own.found, &mut own.labelled);
        own.rays.clear();
        own.rays
            .extend(own.found.iter().map(|s| camera.unproject(s.center_px)));
        // The fourth point confirms (or not) each labelling: verified ones only, the most
        // confident first.
        let threshold = own.spots.threshold;
        for &(ids, _) in own.labelled.iter() {
            let spots = ids.map(|i| own.found[usize::from(i)]);
            let rays = ids.map(|i| own.rays[usize::from(i)]);
            let Some(verified) = self.verify(&spots, rays, &input.gray, &camera, threshold) else {
                continue;
            };
            let c = verified.confidence;
            own.best_confidence = Some(own.best_confidence.map_or(c, |b| b.max(c)));
            if c >= self.params.quartet.min_confidence {
                let at = out.partition_point(|o| o.verified.confidence >= c);
                out.insert(at, Quartet { spots, verified });
            }
        }
    }

    fn identify(
        &self,
        _frame: &Input<'_>,
        _scratch: &mut Scratch<LedScratch>,
        candidate: &Quartet,
    ) -> Option<Identified<Quartet>> {
        Some(Identified {
            candidate: *candidate,
            score: candidate.verified.confidence,
        })
    }

    fn keypoints(
        &self,
        _frame: &Input<'_>,
        _camera: &Camera,
        identified: &Identified<Quartet>,
        _scratch: &mut Scratch<LedScratch>,
        out: &mut Vec<Correspondence>,
    ) -> bool {
        let centers = identified.candidate.spots.map(|s| s.center_px);
        self.solver.correspondences(centers, out);
        true
    }

    fn direct_pose(
        &self,
        frame: &Input<'_>,
        camera: &Camera,
        identified: &Identified<Quartet>,
        scratch: &mut Scratch<LedScratch>,
        out: &mut Vec<Correspondence>,
    ) -> Option<PoseEstimate> {
        self.keypoints(frame, camera, identified, scratch, out);
        let v = &identified.candidate.verified;
        let estimate = self
            .solver
            .refine(out, camera, v, scratch.context.up_camera)?;
        scratch.own.confidence = Some(v.confidence);
        Some(estimate)
    }

    fn notes(&self, scratch: &Scratch<LedScratch>, out: &mut Notes) {
        let own = &scratch.own;
        out.set("spots", NoteValue::Number(own.found.len() as f64));
        if let Some(c) = own.confidence.or(own.best_confidence) {
            out.set("confidence", NoteValue::Number(c));
        }
    }
}

impl LedMarker {
    /// The quartet verified ([`QuartetSolver::verify`]: the isosceles P3P, eq. 4's confidence),
    /// then the checks of the spots' size and the board's darkness. `None` when no solution is in range or a check
    /// fails (the confidence is not checked here).
    fn verify(
        &self,
        spots: &[Spot; 4],
        rays: [Option<Vector3<f64>>; 4],
        gray: &crate::image::ImageView<'_, u8>,
        camera: &Camera,
        threshold: u8,
    ) -> Option<Verified> {
        let centers = spots.map(|s| s.center_px);
        let verified = self.solver.verify(&centers, &rays, camera)?;
        let (pose, _) = verified.poses[0]?;
        // The spots fit the pattern's size in the image: none wider than a quarter of the
        // base (plus the blur of a few pixels) across, nor a motion blur's streak longer
        // than 0.6 of it (the pattern moved by more than half its size in one exposure).
        let base = (spots[2].center_px - spots[0].center_px).norm();
        if spots.iter().any(|s| {
            let (w, h) = s.box_px;
            f64::from(w.min(h)) > 0.25 * base + 4.0 || f64::from(w.max(h)) > 0.6 * base + 4.0
        }) {
            return None;
        }
        if !self.board_is_dark(gray, camera, &pose, threshold)
            || !self.board_is_clear(gray, camera, &pose, threshold, spots)
        {
            return None;
        }
        Some(verified)
    }

    /// Whether the board is dark: the mean of its samples that fall in the image below
    /// [`BOARD_DARK`] of the spots' threshold, or below [`BOARD_VS_GROUND`] of the mean round
    /// the board (a black board under the sun is darker than most ground, and the ground
    /// under four glints that happen to fit is as bright as the ground round it). True when
    /// no sample falls in the image, or the ground round it is itself that dark (at night the
    /// LEDs' bloom lights the board more than the ground).
    fn board_is_dark(
        &self,
        gray: &crate::image::ImageView<'_, u8>,
        camera: &Camera,
        pose: &MarkerToCamera,
        threshold: u8,
    ) -> bool {
        if gray.width() < 2 || gray.height() < 2 {
            return true;
        }
        let u = UNIT * self.layout.side_m;
        let (w, h) = (gray.width() as f64 - 1.0, gray.height() as f64 - 1.0);
        let mean = |points: &[(f64, f64)]| {
            let (mut sum, mut n) = (0.0, 0);
            for &(x, y) in points {
                let Some(p) = camera.project(&pose.apply(&Vector3::new(x * u, y * u, 0.0))) else {
                    continue;
                };
                if p.x >= 0.0 && p.y >= 0.0 && p.x <= w && p.y <= h {
                    sum += sample_bilinear(gray, p.x, p.y);
                    n += 1;
                }
            }
            (n > 0).then(|| sum / f64::from(n))
        };
        let Some(board) = mean(&BOARD_SAMPLES) else {
            return true;
        };
        let dark = BOARD_DARK * f64::from(threshold);
        // Where the ground round it is dark too (night), the board cannot be told from it.
        board < dark
            || mean(&GROUND_SAMPLES)
                .is_none_or(|ground| ground < dark || board < BOARD_VS_GROUND * ground)
    }
}

impl LedMarker {
    /// Whether the board holds no bright thing but its four LEDs: of a grid of
    /// [`CLEAR_GRID`]² points over it, those clear of the LEDs (by [`CLEAR_UNITS`] on the
    /// board, and by their spot's half size and [`CLEAR_PX`] in the image, past the bloom),
    /// at most [`MAX_BRIGHT_SAMPLES`] at or above [`BRIGHT`] of the spots' threshold. Four
    /// specks of a printed chessboard, of a polka-dot poster or of sunlit gravel fit the
    /// pattern now and then; the board round them is never black.
    fn board_is_clear(
        &self,
        gray: &crate::image::ImageView<'_, u8>,
        camera: &Camera,
        pose: &MarkerToCamera,
        threshold: u8,
        spots: &[Spot; 4],
    ) -> bool {
        if gray.width() < 2 || gray.height() < 2 {
            return true;
        }
        let (w, h) = (gray.width() as f64 - 1.0, gray.height() as f64 - 1.0);
        let bright = BRIGHT * f64::from(threshold);
        let side = self.layout.side_m;
        board_grid(
            camera,
            pose,
            side,
            CLEAR_GRID,
            CLEAR_HALF_UNITS,
            CLEAR_UNITS,
        )
        .filter(|p| p.x >= 0.0 && p.y >= 0.0 && p.x <= w && p.y <= h)
        .filter(|p| {
            spots
                .iter()
                .all(|s| (p - s.center_px).norm() >= 0.5 * s.size_px + CLEAR_PX)
        })
        .filter(|p| sample_bilinear(gray, p.x, p.y) >= bright)
        .nth(MAX_BRIGHT_SAMPLES)
        .is_none()
    }
}

/// The grid of [`LedMarker::board_is_clear`]: points a side...
const CLEAR_GRID: usize = 9;
/// ... over ±this many units (the board's edge is at ±23; a pose whose tilt is off by some
/// degrees, as a far pattern's is, must not put a sample on the ground beyond it).
const CLEAR_HALF_UNITS: f64 = 16.0;
/// Points this close to an LED on the board, units, are not sampled...
const CLEAR_UNITS: f64 = 3.0;
/// ... nor those this far past a spot's half size in the image, pixels (the bloom).
const CLEAR_PX: f64 = 4.0;
/// A sample this share of the spots' threshold is bright...
const BRIGHT: f64 = 0.6;
/// ... and the board may hold this many (a glint, a leaf).
const MAX_BRIGHT_SAMPLES: usize = 2;

/// The board is dark below this share of the spots' threshold (our renderer's black board
/// by day: 58 of 215, 0.27)...
const BOARD_DARK: f64 = 0.35;
/// ... or below this share of the ground round it.
const BOARD_VS_GROUND: f64 = 0.7;
/// Points on the ground round the board, units (the board's edge is at ±23).
const GROUND_SAMPLES: [(f64, f64); 8] = [
    (-30.0, -30.0),
    (0.0, -30.0),
    (30.0, -30.0),
    (30.0, 0.0),
    (30.0, 30.0),
    (0.0, 30.0),
    (-30.0, 30.0),
    (-30.0, 0.0),
];

#[cfg(test)]
mod tests;
