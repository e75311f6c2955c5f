//! The `balls` family: paper 002's four orange table-tennis balls on black cardboard (§4.2),
//! read straight from a colour frame or the raw Bayer mosaic, never demosaiced.
//!
//! The pattern ([`BallLayout`], one definition for the family and the renderer's
//! `--points balls`): the `leds` layout ([`super::quartet`]: L (−19, −8), M (0, 16),
//! R (19, −8), V (6, 0) in units of S/46) on a board of side S = 0.4842 m, which makes it 40 cm
//! across as in the paper; each ball 1.9 units in radius (the 40 mm ball at that size), resting
//! on the board, so its centre, the keypoint, stands a radius above it: the four are coplanar
//! with one another, not with the board.
//!
//! Detection (each step a tested function):
//! 1. regions ([`regions`]): the ball colour's binary table ([`colour`], from an HSV range,
//!    `--ball-hsv`) tested every 4th pixel in x and y (every 2nd 2×2 cell of a mosaic, its
//!    colour read from the cell), a flood fill from each hit with its bounding box and contour;
//! 2. each region of a feasible size tested for a circle by the Randomized Hough Transform
//!    ([`rht`]) on its contour; its centre then corrected for the sphere ([`sphere_center`]:
//!    the image of a sphere is not centred on the image of its centre: by a pixel and more
//!    within half a metre near the edge of a wide lens, which the paper's bounding-box centre
//!    ignores);
//! 3. the largest circles (at most [`MAX_BALLS`]) labelled and verified as the `leds` four
//!    are ([`super::quartet`]: the isosceles P3P on L, M, R, the fourth as eq. 4's confidence),
//!    on a board darker than the ground round it (black cardboard: four orange things on the
//!    ground are no pattern), then LM with the balls' 3D centres.

pub mod colour;
pub mod regions;
pub mod rht;

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use self::colour::{ColourTable, HsvRange};
use self::regions::{
    colour_centroid, disc_centroid, find_regions, luminance_at, Region, RegionScratch, SweptDisc,
    SATURATE_SMALL, SATURATE_WHOLE,
};
use self::rht::{find_circle, RhtParams, RhtScratch};
use super::quartet::{board_grid, Blob, QuartetParams, QuartetSolver, Verified, UNIT};
use super::{
    check_positive, render_print_colours, render_print_levels, Identified, Input, MarkerError,
    MarkerFamily, NoteValue, Notes, Reads, Scratch,
};
use crate::geometry::{Camera, MarkerToCamera};
use crate::image::{FrameView, GrayImage, RgbImage};
use crate::pose::{Correspondence, PoseEstimate};

/// The board for the paper's 40 cm pattern: 0.40 · 46/38 m.
pub const DEFAULT_SIDE_M: f64 = 0.40 * 46.0 / 38.0;
/// A ball's radius, units (a 40 mm ball on the default board).
pub const BALL_RADIUS: f64 = 1.9;
/// The balls' reflectance in R, G and B (linear; an orange table-tennis ball): the renderer's
/// balls and the printed board's discs ([`BALL_PRINT_SRGB`]).
pub const BALL_ALBEDO: [f64; 3] = [0.85, 0.30, 0.04];
/// [`BALL_ALBEDO`] as an 8-bit sRGB colour, the discs of `touchdown marker balls`.
pub const BALL_PRINT_SRGB: [u8; 3] = [237, 149, 56];
/// Most ball candidates kept from a frame (the largest).
pub const MAX_BALLS: usize = 24;

/// The pattern for a board of side `side_m`, the one definition the family and the renderer
/// share.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallLayout {
    /// Board side, metres.
    pub side_m: f64,
}

impl BallLayout {
    /// The balls' centres L, M, R, V, marker frame, metres (a radius above the board).
    pub fn centers_m(&self) -> [Vector3<f64>; 4] {
        super::quartet::layout_m(self.side_m, BALL_RADIUS)
    }

    /// A ball's radius, metres.
    pub fn ball_radius_m(&self) -> f64 {
        BALL_RADIUS * UNIT * self.side_m
    }
}

/// Detection parameters of the `balls` family.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BallParams {
    /// The balls' colours.
    pub hsv: HsvRange,
    /// Smallest ball's radius, pixels (default 2.5: the 4-pixel grid hits every ball from 3).
    pub min_radius_px: f64,
    /// Largest ball's radius, pixels (default 120).
    pub max_radius_px: f64,
    /// Regions up to this radius, pixels, are too small for a circle test and pass on their
    /// shape alone (default 4: a box near square and filled as a disc fills it).
    pub small_radius_px: f64,
    /// The circle test.
    pub rht: RhtParams,
    /// Correct each ball's image centre for the sphere (default true).
    pub sphere_correction: bool,
    /// The labelling, verification and pose (shared with `leds`).
    #[serde(flatten)]
    pub quartet: QuartetParams,
}

impl BallParams {
    /// The smallest region that may be a ball, pixels: a disc of 0.8 × [`Self::min_radius_px`]
    /// (a small ball's region loses sites at its edge).
    pub fn min_area_px(&self) -> f64 {
        std::f64::consts::PI * (0.8 * self.min_radius_px).powi(2)
    }
}

impl Default for BallParams {
    fn default() -> Self {
        Self {
            hsv: HsvRange::default(),
            min_radius_px: 2.5,
            max_radius_px: 120.0,
            small_radius_px: 4.0,
            rht: RhtParams::default(),
            sphere_correction: true,
            quartet: QuartetParams::default(),
        }
    }
}

/// A ball found in the image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ball {
    /// The image of its centre (sphere-corrected when enabled), pixels.
    pub center_px: Vector2<f64>,
    /// The outline circle's centre, pixels.
    pub circle_center_px: Vector2<f64>,
    /// The outline circle's radius, pixels.
    pub radius_px: f64,
    /// Its region's area, pixels.
    pub area_px: u32,
    /// Its region's box, pixels.
    pub box_px: (u32, u32),
    /// The saturation its disc is still to be measured with ([`disc_centroid`]), if it is a
    /// whole disc (or streak) not measured yet.
    pub disc: Option<f64>,
    /// Half a streak's sweep (zero for a ball's disc), pixels.
    pub sweep_px: Vector2<f64>,
}

impl Blob for Ball {
    fn center_px(&self) -> Vector2<f64> {
        self.center_px
    }

    fn area_px(&self) -> u32 {
        self.area_px
    }

    fn box_px(&self) -> (u32, u32) {
        self.box_px
    }
}

/// Four balls labelled L, M, R, V; once verified, with the poses the fourth confirms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallQuartet {
    /// The balls, L, M, R, V.
    pub balls: [Ball; 4],
    /// The verification.
    pub verified: Verified,
}

/// The family's per-frame state.
#[derive(Clone, Debug, Default)]
pub struct BallScratch {
    regions: RegionScratch,
    found_regions: Vec<Region>,
    rht: RhtScratch,
    balls: Vec<Ball>,
    labelled: Vec<([u8; 4], f64)>,
    /// The detection's confidence (eq. 4), when there was one.
    pub confidence: Option<f64>,
}

/// The `balls` pattern on a board of a given side.
#[derive(Clone, Debug)]
pub struct BallMarker {
    layout: BallLayout,
    params: BallParams,
    table: ColourTable,
    solver: QuartetSolver,
}

impl BallMarker {
    /// The pattern on a board of side `side_m` metres.
    pub fn new(side_m: f64, params: BallParams) -> Result<Self, MarkerError> {
        check_positive("side_m", side_m)?;
        check_positive("min_radius_px", params.min_radius_px)?;
        check_positive("max_radius_px", params.max_radius_px)?;
        params.hsv.check()?;
        let layout = BallLayout { side_m };
        Ok(Self {
            layout,
            params,
            table: ColourTable::new(&params.hsv),
            solver: QuartetSolver::new(layout.centers_m(), params.quartet)?,
        })
    }

    /// The layout.
    pub fn layout(&self) -> BallLayout {
        self.layout
    }

    /// The ball a region holds, if it is one: a feasible size, then a circle by the RHT
    /// (small regions by their box's shape), its centre corrected for the sphere.
    fn ball_of(
        &self,
        frame: &FrameView<'_>,
        region: &Region,
        camera: &Camera,
        seed: u64,
        rht: &mut RhtScratch,
    ) -> Option<Ball> {
        if region.truncated {
            return None;
        }
        let p = &self.params;
        let [x0, x1, y0, y1] = region.box_px;
        let (bw, bh) = (x1 - x0, y1 - y0);
        let r_area = (region.area_px() / std::f64::consts::PI).sqrt();
        if !(region.area_px() >= p.min_area_px() && r_area <= p.max_radius_px) {
            return None;
        }
        // The outline (centre, radius, the sweep of a streak), and the saturation its disc is
        // to be measured with (none when it is not a whole disc's or streak's).
        let none = Vector2::zeros();
        let (center, radius, axis, disc) = if r_area <= p.small_radius_px {
            // Too few contour points for a circle test: a box near square, filled as a disc,
            // centred on its colour (sub-pixel, where its box is whole sites).
            let (lo, hi) = (bw.min(bh) as f64, bw.max(bh) as f64);
            let fill = region.area_px() / (lo * hi);
            let rough = colour_centroid(frame, region).unwrap_or(region.box_center_px());
            if hi > 1.6 * lo + 1.0 || fill < 0.5 {
                // Or a small ball's streak.
                let s = streak(region)?;
                (rough, s.radius, s.half_axis, Some(SATURATE_SMALL))
            } else {
                (rough, r_area, none, Some(SATURATE_SMALL))
            }
        } else {
            let site = f64::from(region.site_px);
            let range = (0.6 * r_area, 1.6 * r_area + site);
            let circle = find_circle(&region.contour, site, range, &p.rht, seed, rht);
            match circle {
                // The contour's sites lie half a site inside the outline.
                Some(c) if c.support >= WHOLE_OUTLINE => {
                    let radius = c.radius + 0.5 * site;
                    (c.center, radius, none, Some(saturation(radius)))
                }
                // A streak (a circle holds one end of it, not its middle), else a ball partly
                // hidden: its circle.
                _ => match (streak(region).filter(Streak::swept), circle) {
                    (Some(s), _) => (s.center, s.radius, s.half_axis, Some(SATURATE_SMALL)),
                    (None, Some(c)) => (c.center, c.radius + 0.5 * site, none, None),
                    (None, None) => {
                        let s = streak(region)?;
                        (s.center, s.radius, s.half_axis, Some(SATURATE_SMALL))
                    }
                },
            }
        };
        Some(Ball {
            center_px: self.image_of_centre(camera, center, radius),
            circle_center_px: center,
            radius_px: radius,
            area_px: region.area_px() as u32,
            box_px: (bw, bh),
            disc,
            sweep_px: axis,
        })
    }

    /// The image of a ball's centre from its outline's (`center`, `radius`).
    fn image_of_centre(&self, camera: &Camera, center: Vector2<f64>, radius: f64) -> Vector2<f64> {
        if self.params.sphere_correction {
            sphere_center(camera, center, radius).unwrap_or(center)
        } else {
            center
        }
    }

    /// A whole ball's centre from its disc's photosites ([`disc_centroid`]: the disc places
    /// it better than the region's sites do, a mosaic's two pixels apart), once: only for the
    /// balls a labelling holds, which the verification then weighs.
    fn refine(&self, frame: &FrameView<'_>, camera: &Camera, ball: &mut Ball) {
        let Some(saturate) = ball.disc.take() else {
            return;
        };
        let disc = SweptDisc {
            centre: ball.circle_center_px,
            half_axis: ball.sweep_px,
            radius: ball.radius_px,
        };
        if let Some(c) = disc_centroid(frame, disc, saturate) {
            ball.circle_center_px = c;
            ball.center_px = self.image_of_centre(camera, c, ball.radius_px);
        }
    }
}

impl BallMarker {
    /// Whether the board under the balls is black cardboard: of a grid of [`BOARD_GRID`]²
    /// points over ±[`BOARD_HALF_UNITS`] (clear of the balls by [`BOARD_CLEAR_UNITS`]), the
    /// mean luminance darker than the mean round the board by [`MIN_CONTRAST`] of it (and
    /// [`MIN_CONTRAST_LEVELS`]), as a difference: a dim sensor's floor lifts the black board
    /// as much as the ground; and at most [`MAX_BRIGHT_SAMPLES`] samples brighter than the
    /// board's mean by half that contrast. Four orange things on grass or paving are no
    /// pattern, however well they fit. True when too few samples fall in the frame to tell.
    fn board_is_black(
        &self,
        frame: &FrameView<'_>,
        camera: &Camera,
        pose: &MarkerToCamera,
    ) -> bool {
        let u = UNIT * self.layout.side_m;
        let at = |x: f64, y: f64| {
            let p = camera.project(&pose.apply(&Vector3::new(x * u, y * u, 0.0)))?;
            luminance_at(frame, p.x, p.y)
        };
        let mut ground = (0.0, 0);
        for k in 0..16 {
            let a = f64::from(k) * std::f64::consts::TAU / 16.0;
            if let Some(v) = at(GROUND_UNITS * a.cos(), GROUND_UNITS * a.sin()) {
                ground.0 += v;
                ground.1 += 1;
            }
        }
        // On the stack: this runs for every labelling that the fourth ball confirms.
        let mut samples = [0.0; BOARD_GRID * BOARD_GRID];
        let mut len = 0;
        let grid = board_grid(
            camera,
            pose,
            self.layout.side_m,
            BOARD_GRID,
            BOARD_HALF_UNITS,
            BOARD_CLEAR_UNITS,
        );
        for v in grid.filter_map(|p| luminance_at(frame, p.x, p.y)) {
            samples[len] = v;
            len += 1;
        }
        let board = &samples[..len];
        if ground.1 < 4 || board.len() < 8 {
            return true;
        }
        let ground = ground.0 / f64::from(ground.1);
        let mean = board.iter().sum::<f64>() / board.len() as f64;
        let contrast = ground - mean;
        if contrast < (MIN_CONTRAST * ground).max(MIN_CONTRAST_LEVELS) {
            return false;
        }
        let bright = board
            .iter()
            .filter(|&&v| v >= mean + 0.5 * contrast)
            .count();
        bright <= MAX_BRIGHT_SAMPLES
    }
}

/// A motion-blurred ball: the disc swept along a line, a stadium, whose contour no circle
/// holds. Accepted when the region's area is that of the stadium its contour spans (width W
/// across its principal axis, length L along it: W·(L − W) + π·W²/4, within 25%) and it is at
/// most [`MAX_STREAK`] times as long as wide; its centre (the ball at mid-exposure) the
/// contour's mean, its radius W/2, half its sweep ±(L − W)/2 along the axis.
fn streak(region: &Region) -> Option<Streak> {
    let n = region.contour.len() as f64;
    if n < 6.0 {
        return None;
    }
    let mean = region.contour.iter().sum::<Vector2<f64>>() / n;
    let mut cov = nalgebra::Matrix2::zeros();
    for p in &region.contour {
        let d = p - mean;
        cov += d * d.transpose();
    }
    let eig = nalgebra::SymmetricEigen::new(cov / n);
    let (major, minor) = if eig.eigenvalues[0] >= eig.eigenvalues[1] {
        (
            eig.eigenvectors.column(0).into_owned(),
            eig.eigenvectors.column(1).into_owned(),
        )
    } else {
        (
            eig.eigenvectors.column(1).into_owned(),
            eig.eigenvectors.column(0).into_owned(),
        )
    };
    let extent = |axis: &Vector2<f64>| {
        let (lo, hi) = region
            .contour
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), p| {
                let t = (p - mean).dot(axis);
                (lo.min(t), hi.max(t))
            });
        // The boundary sites' centres lie half a site inside the outline on each side.
        hi - lo + f64::from(region.site_px)
    };
    let (length, width) = (extent(&major), extent(&minor));
    if !(width > 0.0 && length <= MAX_STREAK * width) {
        return None;
    }
    let stadium = width * (length - width).max(0.0) + std::f64::consts::PI * width * width / 4.0;
    let ratio = region.area_px() / stadium;
    (0.75..=1.25).contains(&ratio).then(|| Streak {
        center: mean,
        half_axis: major * (0.5 * (length - width).max(0.0)),
        radius: 0.5 * width,
    })
}

/// A ball's streak ([`streak`]).
#[derive(Clone, Copy, Debug)]
struct Streak {
    center: Vector2<f64>,
    half_axis: Vector2<f64>,
    radius: f64,
}

impl Streak {
    /// Whether it is longer than a ball by [`MIN_SWEEP`] of its radius (a disc's region, a
    /// little out of round, is not a streak).
    fn swept(&self) -> bool {
        2.0 * self.half_axis.norm() >= MIN_SWEEP * self.radius
    }
}

/// A streak is swept when its length exceeds its width by this share of its radius.
const MIN_SWEEP: f64 = 0.5;

/// [`disc_centroid`]'s saturation for a disc of `radius` pixels: linear below
/// [`SATURATED_FROM_PX`], where the sampling grid matters more than the shading.
fn saturation(radius: f64) -> f64 {
    if radius < SATURATED_FROM_PX {
        SATURATE_SMALL
    } else {
        SATURATE_WHOLE
    }
}

/// Discs from this radius, pixels, are weighed saturated (see [`disc_centroid`]).
const SATURATED_FROM_PX: f64 = 6.0;

/// A circle holding this share of its region's contour is a whole ball's outline (nothing
/// in front of it): its centre is its disc's.
const WHOLE_OUTLINE: f64 = 0.9;

/// A streak at most this many times as long as wide.
const MAX_STREAK: f64 = 5.0;

/// The board's grid: points a side...
const BOARD_GRID: usize = 9;
/// ... over ±this many units (the board's edge at ±23; a far pose's tilt may be off by some
/// degrees)...
const BOARD_HALF_UNITS: f64 = 16.0;
/// ... clear of a ball's centre by this much (its radius is 1.9; its shadow and blur).
const BOARD_CLEAR_UNITS: f64 = 4.5;
/// The ground round the board is sampled on a circle this far out, units.
const GROUND_UNITS: f64 = 32.0;
/// The board is darker than the ground round it by this share of the ground's level (black
/// cardboard reflects a few percent; grass, paving and soil 10–40%: 0.7 and more of the
/// ground by day, 0.4 at dusk through the sensor's floor)...
const MIN_CONTRAST: f64 = 0.25;
/// ... and by this many levels.
const MIN_CONTRAST_LEVELS: f64 = 8.0;
/// Board samples brighter than its mean by half the contrast may occur this often (a leaf
/// on the board).
const MAX_BRIGHT_SAMPLES: usize = 3;

/// The image of a sphere's centre from its outline's circle (`center`, `radius`, pixels).
/// The outline is the image of a cone of rays tangent to the sphere, whose axis passes through
/// the sphere's centre; in the plane holding the axis and the optical axis the cone's two
/// extreme rays are symmetric about the axis. They are the rays through the outline's two
/// points on the line from the principal point through `center` (the radial direction, along
/// which perspective stretches the outline): their bisector is the axis, projected back
/// through the camera (its distortion included). `None` when a ray does not exist.
pub fn sphere_center(camera: &Camera, center: Vector2<f64>, radius: f64) -> Option<Vector2<f64>> {
    let pp = Vector2::new(camera.cx(), camera.cy());
    let radial = center - pp;
    let dir = if radial.norm() > 1e-9 {
        radial / radial.norm()
    } else {
        return Some(center);
    };
    let a = camera.unproject(center - radius * dir)?.normalize();
    let b = camera.unproject(center + radius * dir)?.normalize();
    camera.project(&(a + b))
}

impl MarkerFamily for BallMarker {
    type Candidate = BallQuartet;
    type Scratch = BallScratch;

    fn name(&self) -> &'static str {
        "balls"
    }

    fn side_m(&self) -> f64 {
        self.layout.side_m
    }

    fn texture_rgb(&self, px: usize) -> Option<RgbImage> {
        // The board black, each ball's disc orange.
        let centers = self.layout.centers_m();
        let r2 = self.layout.ball_radius_m().powi(2);
        Some(render_print_colours(
            px,
            self.layout.side_m,
            [0; 3],
            BALL_PRINT_SRGB,
            |x, y| {
                centers
                    .iter()
                    .any(|c| (x - c.x).powi(2) + (y - c.y).powi(2) <= r2)
            },
        ))
    }

    fn texture(&self, px: usize) -> GrayImage {
        // The board black, each ball's disc at the luminance of its orange.
        let centers = self.layout.centers_m();
        let r2 = self.layout.ball_radius_m().powi(2);
        render_print_levels(px, self.layout.side_m, 0, 165, |x, y| {
            centers
                .iter()
                .any(|c| (x - c.x).powi(2) + (y - c.y).powi(2) <= r2)
        })
    }

    fn svg(&self) -> String {
        // A gluing template: the board, each ball's footprint with a cross at its centre, and
        // the centres in millimetres from the board's centre (x right, y up).
        let s = self.layout.side_m * 1000.0;
        let rad = self.layout.ball_radius_m() * 1000.0;
        let mut out = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{s}mm\" height=\"{s}mm\" viewBox=\"0 0 {s} {s}\">\n\
<rect x=\"0\" y=\"0\" width=\"{s}\" height=\"{s}\" fill=\"#000\"/>\n"
        );
        let font = s / 60.0;
        for (c, name) in self.layout.centers_m().iter().zip(["L", "M", "R", "V"]) {
            let (x, y) = (c.x * 1000.0, c.y * 1000.0);
            let (u, v) = (s / 2.0 + x, s / 2.0 - y);
            out.push_str(&format!(
                "<circle cx=\"{u:.2}\" cy=\"{v:.2}\" r=\"{rad:.2}\" fill=\"none\" stroke=\"#f80\" stroke-width=\"{sw:.2}\"/>\n\
<path d=\"M{a:.2} {v:.2}H{b:.2}M{u:.2} {c:.2}V{d:.2}\" stroke=\"#fff\" stroke-width=\"{sw:.2}\"/>\n\
<text x=\"{tx:.2}\" y=\"{ty:.2}\" text-anchor=\"{anchor}\" fill=\"#fff\" font-family=\"sans-serif\" font-size=\"{font:.2}\">{name} ({x:.1}, {y:.1}) mm</text>\n",
                a = u - 0.3 * rad,
                b = u + 0.3 * rad,
                c = v - 0.3 * rad,
                d = v + 0.3 * rad,
                sw = rad / 20.0,
                tx = if x > 0.0 { u - 1.2 * rad } else { u + 1.2 * rad },
                anchor = if x > 0.0 { "end" } else { "start" },
                ty = v - 1.2 * rad,
            ));
        }
        out.push_str("</svg>\n");
        out
    }

    fn keypoints_m(&self) -> &[Vector3<f64>] {
        self.solver.keypoints_m()
    }

    fn reads(&self) -> Reads {
        Reads::Colour
    }

    fn start_frame(&self, scratch: &mut Scratch<BallScratch>) {
        scratch.own.confidence = None;
    }

    fn solves_own_pose(&self) -> bool {
        true
    }

    fn candidates(
        &self,
        input: &Input<'_>,
        scratch: &mut Scratch<BallScratch>,
        out: &mut Vec<BallQuartet>,
    ) {
        let (Some(camera), Some(frame)) = (scratch.context.camera.clone(), input.colour) else {
            return;
        };
        let own = &mut scratch.own;
        find_regions(
            &frame,
            &self.table,
            self.params.min_area_px(),
            &mut own.regions,
            &mut own.found_regions,
        );
        own.balls.clear();
        for (k, region) in own.found_regions.iter().enumerate() {
            if let Some(b) = self.ball_of(&frame, region, &camera, k as u64, &mut own.rht) {
                own.balls.push(b);
            }
        }
        // The largest first (the paper takes the four largest that pass), at most MAX_BALLS.
        own.balls
            .sort_unstable_by(|a, b| b.radius_px.total_cmp(&a.radius_px));
        own.balls.truncate(MAX_BALLS);
        self.solver.labellings(&mut own.balls, &mut own.labelled);
        let min = self.params.quartet.min_confidence;
        for &(ids, _) in own.labelled.iter() {
            for i in ids {
                self.refine(&frame, &camera, &mut own.balls[usize::from(i)]);
            }
            let balls = ids.map(|i| own.balls[usize::from(i)]);
            let centers = balls.map(|b| b.center_px);
            let rays = centers.map(|c| camera.unproject(c));
            let Some(v) = self.solver.verify(&centers, &rays, &camera) else {
                continue;
            };
            let Some((pose, _)) = v.poses[0] else {
                continue;
            };
            if !self.board_is_black(&frame, &camera, &pose) {
                continue;
            }
            if v.confidence >= min {
                let at = out.partition_point(|o| o.verified.confidence >= v.confidence);
                out.insert(at, BallQuartet { balls, verified: v });
            }
        }
    }

    fn identify(
        &self,
        _frame: &Input<'_>,
        _scratch: &mut Scratch<BallScratch>,
        candidate: &BallQuartet,
    ) -> Option<Identified<BallQuartet>> {
        Some(Identified {
            candidate: *candidate,
            score: candidate.verified.confidence,
        })
    }

    fn keypoints(
        &self,
        _frame: &Input<'_>,
        _camera: &Camera,
        identified: &Identified<BallQuartet>,
        _scratch: &mut Scratch<BallScratch>,
        out: &mut Vec<Correspondence>,
    ) -> bool {
        let centers = identified.candidate.balls.map(|b| b.center_px);
        self.solver.correspondences(centers, out);
        true
    }

    fn direct_pose(
        &self,
        frame: &Input<'_>,
        camera: &Camera,
        identified: &Identified<BallQuartet>,
        scratch: &mut Scratch<BallScratch>,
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

    fn notes(&self, scratch: &Scratch<BallScratch>, out: &mut Notes) {
        let own = &scratch.own;
        out.set("balls", NoteValue::Number(own.balls.len() as f64));
        if let Some(c) = own.confidence {
            out.set("confidence", NoteValue::Number(c));
        }
    }
}

#[cfg(test)]
mod tests;
