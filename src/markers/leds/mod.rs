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
//!    pattern's size in the image; by day a board darker than the ground round it;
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

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use self::spots::{find_spots, Spot, SpotParams, SpotScratch};
use super::{
    check_positive, render_print, Identified, Input, MarkerError, MarkerFamily, NoteValue, Notes,
    Scratch,
};
use crate::geometry::{Camera, MarkerToCamera};
use crate::image::{sample_bilinear, GrayImage};
use crate::pose::isosceles::IsoscelesTriangle;
use crate::pose::{refine_lm_with_prior, Correspondence, LmParams, NormalPrior, PoseEstimate};

/// The pattern's unit: S/46 (a centimetre on the paper's 46 cm board).
pub const UNIT: f64 = 1.0 / 46.0;
/// The paper's board: 46 cm, for a 38 cm pattern.
pub const DEFAULT_SIDE_M: f64 = 0.46;

/// The four LEDs' layout in units of [`UNIT`]·S: L, M, R, V (x, y on the board).
pub const LAYOUT: [(f64, f64); 4] = [(-19.0, -8.0), (0.0, 16.0), (19.0, -8.0), (6.0, 0.0)];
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
        let u = UNIT * self.side_m;
        LAYOUT.map(|(x, y)| Vector3::new(x * u, y * u, LED_HEIGHT * u))
    }

    /// Radius of an LED's emitting disc, metres.
    pub fn led_radius_m(&self) -> f64 {
        LED_RADIUS * UNIT * self.side_m
    }
}

/// Detection parameters of the `leds` family.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LedParams {
    /// Bright spots.
    pub spots: SpotParams,
    /// V may lie this far (a share of |LR| in the image) from where the affine map of L, M, R
    /// puts it (default 0.2: perspective moves it up to 0.09 from 0.7 m at 70° off the
    /// normal, and a 5-pixel base's noise another few hundredths).
    pub affine_tolerance: f64,
    /// σ² of eq. 4, px² (default 2: four points each off by 0.35 px give c = 0.5).
    pub sigma2_px2: f64,
    /// Patterns with a lower confidence are rejected (default 0.3: Σeᵢ up to 2.4 px; the
    /// pattern's own sit above 0.45 in our flights, four lamps that happen to fit below 0.32).
    pub min_confidence: f64,
    /// Shortest base |LR| in the image, pixels (default 5).
    pub min_base_px: f64,
    /// The operating range: the camera sees the board from at most this angle off its
    /// normal, degrees (default 60). Four bright things on the ground fit the pattern, if at
    /// all, mostly from a grazing view (those of our night flights at 56°–67°).
    pub max_view_angle_deg: f64,
    /// When the vehicle's attitude gives "up", the board is taken as level within this,
    /// degrees (default 2: an autopilot's roll and pitch, a board laid on ground that is not
    /// quite flat), a prior on the pose's tilt, which the image of four points barely shows
    /// far away ([`crate::pose::NormalPrior`]).
    pub level_sigma_deg: f64,
    /// The spots' centre noise the prior is weighed against, pixels (default 0.3).
    pub spot_sigma_px: f64,
}

impl Default for LedParams {
    fn default() -> Self {
        Self {
            spots: SpotParams::default(),
            affine_tolerance: 0.2,
            sigma2_px2: 2.0,
            min_confidence: 0.3,
            min_base_px: 5.0,
            max_view_angle_deg: 60.0,
            level_sigma_deg: 2.0,
            spot_sigma_px: 0.3,
        }
    }
}

/// Four spots labelled L, M, R, V; once verified, with the pose the fourth confirms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quartet {
    /// The spots, L, M, R, V.
    pub spots: [Spot; 4],
    /// |V − affine prediction| / |LR|.
    pub affine_residual: f64,
    /// The isosceles P3P's two best solutions in the operating range with the sum of the four
    /// points' reprojection errors (pixels), best first.
    pub poses: [Option<(MarkerToCamera, f64)>; 2],
    /// Eq. 4 on the best solution.
    pub confidence: f64,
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
    keypoints_m: [Vector3<f64>; 4],
    triangle: IsoscelesTriangle,
    /// V in the affine frame of L, M, R: V = L + a(R − L) + b(M − L).
    affine: (f64, f64),
    cos_max_view: f64,
}

impl LedMarker {
    /// The pattern on a board of side `side_m` metres.
    pub fn new(side_m: f64, params: LedParams) -> Result<Self, MarkerError> {
        check_positive("side_m", side_m)?;
        check_positive("affine_tolerance", params.affine_tolerance)?;
        check_positive("sigma2_px2", params.sigma2_px2)?;
        check_positive("min_base_px", params.min_base_px)?;
        check_positive("spots.isolation", params.spots.isolation)?;
        if !(params.min_confidence >= 0.0 && params.min_confidence < 1.0) {
            return Err(MarkerError::Invalid {
                name: "min_confidence",
                value: params.min_confidence,
                must: "in [0, 1)",
            });
        }
        let layout = LedLayout { side_m };
        let keypoints_m = layout.centers_m();
        let [l, m, r, _] = keypoints_m;
        let triangle = IsoscelesTriangle::new(l, m, r).ok_or(MarkerError::Invalid {
            name: "layout",
            value: side_m,
            must: "an isosceles L, M, R",
        })?;
        let [(lx, ly), (mx, my), (rx, ry), (vx, vy)] = LAYOUT;
        // Solve V − L = a(R − L) + b(M − L).
        let (e1, e2, d) = ((rx - lx, ry - ly), (mx - lx, my - ly), (vx - lx, vy - ly));
        let det = e1.0 * e2.1 - e1.1 * e2.0;
        let affine = (
            (d.0 * e2.1 - d.1 * e2.0) / det,
            (e1.0 * d.1 - e1.1 * d.0) / det,
        );
        if !(params.max_view_angle_deg > 0.0 && params.max_view_angle_deg <= 90.0) {
            return Err(MarkerError::Invalid {
                name: "max_view_angle_deg",
                value: params.max_view_angle_deg,
                must: "in (0, 90]",
            });
        }
        Ok(Self {
            layout,
            params,
            keypoints_m,
            triangle,
            affine,
            cos_max_view: params.max_view_angle_deg.to_radians().cos(),
        })
    }

    /// The layout.
    pub fn layout(&self) -> LedLayout {
        self.layout
    }

    /// The quartets of `spots` (sorted by x here) into `out` (cleared first), best affine
    /// fit first.
    fn quartets(&self, spots: &mut [Spot], out: &mut Vec<([u8; 4], f64)>) {
        out.clear();
        spots.sort_unstable_by(|a, b| a.center_px.x.total_cmp(&b.center_px.x));
        let n = spots.len();
        let (a, b) = self.affine;
        let tol = self.params.affine_tolerance;
        for l in 0..n {
            for r in 0..n {
                if r == l {
                    continue;
                }
                if !alike2(&spots[l], &spots[r]) {
                    continue;
                }
                let (pl, pr) = (spots[l].center_px, spots[r].center_px);
                let e1 = pr - pl;
                let base = e1.norm();
                if base < self.params.min_base_px {
                    continue;
                }
                let reach = tol * base;
                for m in 0..n {
                    if m == l
                        || m == r
                        || !alike2(&spots[l], &spots[m])
                        || !alike2(&spots[m], &spots[r])
                    {
                        continue;
                    }
                    let e2 = spots[m].center_px - pl;
                    // M off the base line (a triangle, not a row of lamps), and on the side
                    // of it a view of the board's front puts it: L → R → M turns
                    // counter-clockwise on the board, clockwise on screen (v grows down),
                    // whatever the view, since a view keeps the order of points in front.
                    let cross = e1.x * e2.y - e1.y * e2.x;
                    if cross > -0.05 * base * base {
                        continue;
                    }
                    let predicted = pl + e1 * a + e2 * b;
                    // The spots within reach of the prediction in x (sorted), then in the plane.
                    let first = spots.partition_point(|s| s.center_px.x < predicted.x - reach);
                    for v in first..n {
                        if spots[v].center_px.x > predicted.x + reach {
                            break;
                        }
                        if v == l || v == r || v == m {
                            continue;
                        }
                        let pv = spots[v].center_px;
                        let residual = (pv - predicted).norm() / base;
                        if residual > tol || !inside(pv, pl, pr, spots[m].center_px) {
                            continue;
                        }
                        if !alike(&[spots[l], spots[m], spots[r], spots[v]]) {
                            continue;
                        }
                        // Kept sorted, the best MAX_QUARTETS only.
                        if out.len() == MAX_QUARTETS && out.last().is_some_and(|w| w.1 <= residual)
                        {
                            continue;
                        }
                        let at = out.partition_point(|o| o.1 <= residual);
                        out.insert(at, ([l as u8, m as u8, r as u8, v as u8], residual));
                        out.truncate(MAX_QUARTETS);
                    }
                }
            }
        }
    }
}

/// Most labelled quartets handed on from a frame.
pub const MAX_QUARTETS: usize = 96;

/// Four LEDs at about the same range look about the same: their areas within a factor 2
/// (at 1 m and 60° off the normal the nearest is a third nearer than the farthest; tiny
/// spots are all alike, within 4 pixels). Lamps, glints and the pattern's LEDs mostly
/// differ more.
/// Whether `p` lies inside the triangle a, b, c (either orientation): V does, in every view.
fn inside(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>, c: Vector2<f64>) -> bool {
    let side = |u: Vector2<f64>, v: Vector2<f64>| (v - u).perp(&(p - u));
    let (d1, d2, d3) = (side(a, b), side(b, c), side(c, a));
    (d1 >= 0.0 && d2 >= 0.0 && d3 >= 0.0) || (d1 <= 0.0 && d2 <= 0.0 && d3 <= 0.0)
}

/// Two spots alike (see [`alike`]).
fn alike2(a: &Spot, b: &Spot) -> bool {
    let (lo, hi) = (a.area_px.min(b.area_px), a.area_px.max(b.area_px));
    hi <= 2 * lo + 4
}

/// [`alike2`] for all four.
fn alike(four: &[Spot; 4]) -> bool {
    let (lo, hi) = four.iter().fold((u32::MAX, 0), |(lo, hi), s| {
        (lo.min(s.area_px), hi.max(s.area_px))
    });
    hi <= 2 * lo + 4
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
        &self.keypoints_m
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
        self.quartets(&mut own.found, &mut own.labelled);
        own.rays.clear();
        own.rays
            .extend(own.found.iter().map(|s| camera.unproject(s.center_px)));
        // The fourth point confirms (or not) each labelling: verified ones only, the most
        // confident first.
        let threshold = own.spots.threshold;
        for &(ids, residual) in own.labelled.iter() {
            let q = Quartet {
                spots: ids.map(|i| own.found[usize::from(i)]),
                affine_residual: residual,
                poses: [None; 2],
                confidence: 0.0,
            };
            let rays = ids.map(|i| own.rays[usize::from(i)]);
            let Some(v) = self.verify(&q, rays, &input.gray, &camera, threshold) else {
                continue;
            };
            own.best_confidence = Some(
                own.best_confidence
                    .map_or(v.confidence, |c| c.max(v.confidence)),
            );
            if v.confidence >= self.params.min_confidence {
                let at = out.partition_point(|o| o.confidence >= v.confidence);
                out.insert(at, v);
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
            score: candidate.confidence,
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
        out.extend(
            identified
                .candidate
                .spots
                .iter()
                .zip(&self.keypoints_m)
                .map(|(s, m)| Correspondence {
                    marker_m: *m,
                    image_px: s.center_px,
                }),
        );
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
        let q = &identified.candidate;
        // LM on all four points from each of the two. Without "up" the smaller error wins;
        // with it, LM also weighs the board's tilt against the level one "up" gives
        // (a prior of level_sigma_deg), and the smaller total wins.
        let lm = LmParams::default();
        let prior = scratch.context.up_camera.map(|up| NormalPrior {
            up_camera: up,
            sigma_rad: self.params.level_sigma_deg.to_radians(),
            sigma_px: self.params.spot_sigma_px,
        });
        let mut best: Option<(PoseEstimate, f64)> = None;
        for (pose, sum) in q.poses.iter().flatten() {
            if (-sum / self.params.sigma2_px2).exp() < self.params.min_confidence {
                continue;
            }
            let e = refine_lm_with_prior(out, camera, pose, &lm, prior.as_ref());
            let cost = match &prior {
                Some(p) => e.reproj_err_px.powi(2) * out.len() as f64 + p.cost(&e.marker_to_camera),
                None => e.reproj_err_px,
            };
            if best.as_ref().is_none_or(|(_, c)| cost < *c) {
                best = Some((e, cost));
            }
        }
        let (mut estimate, _) = best?;
        if let Some(c) = estimate.covariance.as_mut() {
            *c *= (1.0 / q.confidence).min(MAX_NOISE_SCALE);
        }
        scratch.own.confidence = Some(q.confidence);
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

/// The covariance of a detection grows by 1/c, at most this much.
pub const MAX_NOISE_SCALE: f64 = 100.0;

impl LedMarker {
    /// The quartet verified: the isosceles P3P on L, M, R, every solution in the operating
    /// range (the camera in front of the board, within the view angle) ranked by the four
    /// points' reprojection errors, eq. 4's confidence from the best, and the checks of the
    /// spots' size and the board's darkness. `None` when no solution is in range or a check
    /// fails (the confidence is not checked here).
    fn verify(
        &self,
        q: &Quartet,
        rays: [Option<Vector3<f64>>; 4],
        gray: &crate::image::ImageView<'_, u8>,
        camera: &Camera,
        threshold: u8,
    ) -> Option<Quartet> {
        let [Some(l), Some(m), Some(r), Some(_)] = rays else {
            return None;
        };
        // V first: its error alone rules most labellings out.
        let limit = -self.params.min_confidence.ln() * self.params.sigma2_px2;
        let sum_errors = |pose: &MarkerToCamera| -> f64 {
            let mut sum = 0.0;
            for (s, p) in q.spots.iter().zip(&self.keypoints_m).rev() {
                match camera.project(&pose.apply(p)) {
                    Some(uv) => sum += (uv - s.center_px).norm(),
                    None => return f64::INFINITY,
                }
                if sum > limit {
                    return f64::INFINITY;
                }
            }
            sum
        };
        let mut two: [Option<(MarkerToCamera, f64)>; 2] = [None; 2];
        for pose in self.triangle.solve(&l, &m, &r).iter() {
            let eye = pose.rotation.inverse() * (-pose.translation);
            if eye.z <= self.keypoints_m[0].z || eye.z < self.cos_max_view * eye.norm() {
                continue;
            }
            let sum = sum_errors(pose);
            if !sum.is_finite() {
                continue;
            }
            if two[0].is_none_or(|(_, b)| sum < b) {
                two[1] = two[0];
                two[0] = Some((*pose, sum));
            } else if two[1].is_none_or(|(_, b)| sum < b) {
                two[1] = Some((*pose, sum));
            }
        }
        let (pose, sum) = two[0]?;
        // The spots fit the pattern's size in the image: none wider than a quarter of the
        // base (plus the blur of a few pixels).
        let base = (q.spots[2].center_px - q.spots[0].center_px).norm();
        if q.spots.iter().any(|s| s.size_px > 0.25 * base + 4.0) {
            return None;
        }
        if !self.board_is_dark(gray, camera, &pose, threshold) {
            return None;
        }
        Some(Quartet {
            poses: two,
            // Eq. 4.
            confidence: (-sum / self.params.sigma2_px2).exp(),
            ..*q
        })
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
