//! Paper 002's four-point pattern, shared by the `leds` (§4.1) and `balls` (§4.2) families:
//! three points L, M, R in an isosceles triangle and a fourth V inside it, off its axis, and
//! what follows once each family has found its bright spots or its balls: every labelling of
//! four of them that a view of the pattern's front can give, the isosceles P3P on L, M, R, the
//! fourth point's confirmation (eq. 4's confidence), and LM on all four.
//!
//! The layout, in units of S/46 (centimetres on the paper's 46 cm board): L (−19, −8),
//! M (0, 16), R (19, −8), V (6, 0). V inside the triangle makes the four a concave set, which no
//! view of a convex one can match (a perspective image of points in front of the camera keeps
//! which of them lies inside the triangle of the others): four lamps on a rectangle, a square
//! fixture, two pairs of headlights, four balls on a square are never the pattern, whatever the
//! view.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::{check_positive, MarkerError};
use crate::geometry::{Camera, MarkerToCamera};
use crate::pose::isosceles::IsoscelesTriangle;
use crate::pose::{refine_lm_with_prior, Correspondence, LmParams, NormalPrior, PoseEstimate};

/// The pattern's unit: S/46 (a centimetre on the paper's 46 cm board).
pub const UNIT: f64 = 1.0 / 46.0;

/// The four points' layout on the board in units of [`UNIT`]·S: L, M, R, V (x, y).
pub const LAYOUT: [(f64, f64); 4] = [(-19.0, -8.0), (0.0, 16.0), (19.0, -8.0), (6.0, 0.0)];

/// The four points' centres L, M, R, V on a board of side `side_m`, `height_units` above it,
/// marker frame, metres.
pub fn layout_m(side_m: f64, height_units: f64) -> [Vector3<f64>; 4] {
    let u = UNIT * side_m;
    LAYOUT.map(|(x, y)| Vector3::new(x * u, y * u, height_units * u))
}

/// What a family has found of one point: its centre and its size in pixels.
pub trait Blob {
    /// Sub-pixel centre (pixel centres at integers): the image of the point the keypoint is.
    fn center_px(&self) -> Vector2<f64>;
    /// Its area, pixels.
    fn area_px(&self) -> u32;
    /// Its bounding box's width and height, pixels.
    fn box_px(&self) -> (u32, u32);
}

/// Parameters of the labelling, the verification and the pose.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct QuartetParams {
    /// V may lie this far (a share of |LR| in the image) from where the affine map of L, M, R
    /// puts it (default 0.2: perspective moves it up to 0.09 from 0.7 m at 70° off the
    /// normal, and a 5-pixel base's noise another few hundredths).
    pub affine_tolerance: f64,
    /// σ² of eq. 4, px² (default 2: four points each off by 0.35 px give c = 0.5).
    pub sigma2_px2: f64,
    /// Patterns with a lower confidence are rejected (default 0.42: Σeᵢ up to 1.7 px; the
    /// pattern's own sit above 0.45 in our flights and 0.52 on the real-ground ones, four
    /// lamps that happen to fit below 0.35, a lamp decoy through the night fisheye too).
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
    /// The points' centre noise the prior is weighed against, pixels (default 0.3).
    pub point_sigma_px: f64,
}

impl Default for QuartetParams {
    fn default() -> Self {
        Self {
            affine_tolerance: 0.2,
            sigma2_px2: 2.0,
            min_confidence: 0.42,
            min_base_px: 5.0,
            max_view_angle_deg: 60.0,
            level_sigma_deg: 2.0,
            point_sigma_px: 0.3,
        }
    }
}

/// Most labelled quartets handed on from a frame.
pub const MAX_QUARTETS: usize = 96;

/// The isosceles P3P's two best solutions in the operating range, each with the sum of the four
/// points' reprojection errors (pixels), best first; and eq. 4's confidence on the best.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Verified {
    /// The solutions.
    pub poses: [Option<(MarkerToCamera, f64)>; 2],
    /// c = exp(−Σeᵢ/σ²) of the best.
    pub confidence: f64,
}

/// The pattern's geometry and the steps from four blobs to a pose.
#[derive(Clone, Debug)]
pub struct QuartetSolver {
    params: QuartetParams,
    keypoints_m: [Vector3<f64>; 4],
    triangle: IsoscelesTriangle,
    /// V in the affine frame of L, M, R: V = L + a(R − L) + b(M − L).
    affine: (f64, f64),
    cos_max_view: f64,
}

impl QuartetSolver {
    /// The solver for the pattern's keypoints L, M, R, V (L, M, R isosceles with apex M, all
    /// four at one height).
    pub fn new(keypoints_m: [Vector3<f64>; 4], params: QuartetParams) -> Result<Self, MarkerError> {
        check_positive("affine_tolerance", params.affine_tolerance)?;
        check_positive("sigma2_px2", params.sigma2_px2)?;
        check_positive("min_base_px", params.min_base_px)?;
        check_positive("level_sigma_deg", params.level_sigma_deg)?;
        check_positive("point_sigma_px", params.point_sigma_px)?;
        if !(params.min_confidence >= 0.0 && params.min_confidence < 1.0) {
            return Err(MarkerError::Invalid {
                name: "min_confidence",
                value: params.min_confidence,
                must: "in [0, 1)",
            });
        }
        if !(params.max_view_angle_deg > 0.0 && params.max_view_angle_deg <= 90.0) {
            return Err(MarkerError::Invalid {
                name: "max_view_angle_deg",
                value: params.max_view_angle_deg,
                must: "in (0, 90]",
            });
        }
        let [l, m, r, v] = keypoints_m;
        let triangle = IsoscelesTriangle::new(l, m, r).ok_or(MarkerError::Invalid {
            name: "layout",
            value: (r - l).norm(),
            must: "an isosceles L, M, R",
        })?;
        // Solve V − L = a(R − L) + b(M − L) on the board.
        let (e1, e2, d) = (r - l, m - l, v - l);
        let det = e1.x * e2.y - e1.y * e2.x;
        let affine = (
            (d.x * e2.y - d.y * e2.x) / det,
            (e1.x * d.y - e1.y * d.x) / det,
        );
        Ok(Self {
            params,
            keypoints_m,
            triangle,
            affine,
            cos_max_view: params.max_view_angle_deg.to_radians().cos(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &QuartetParams {
        &self.params
    }

    /// The keypoints L, M, R, V, marker frame, metres.
    pub fn keypoints_m(&self) -> &[Vector3<f64>; 4] {
        &self.keypoints_m
    }

    /// The four points' correspondences, L, M, R, V, appended to `out`: the keypoints paired
    /// with `centers_px`, the image of each.
    pub fn correspondences(&self, centers_px: [Vector2<f64>; 4], out: &mut Vec<Correspondence>) {
        out.extend(
            centers_px
                .iter()
                .zip(&self.keypoints_m)
                .map(|(c, m)| Correspondence {
                    marker_m: *m,
                    image_px: *c,
                }),
        );
    }

    /// Every labelling of four of `blobs` (sorted by x here) as L, M, R, V into `out`
    /// (cleared first), the best [`MAX_QUARTETS`] by the affine fit, best first: L → R → M
    /// turns as a view of the board's front does, V lies inside the triangle L M R and within
    /// [`QuartetParams::affine_tolerance`]·|LR| of where the affine map of L, M, R puts it, and
    /// the four are alike in size. Each entry is the blobs' indices and V's residual (a share
    /// of |LR|).
    pub fn labellings<B: Blob>(&self, blobs: &mut [B], out: &mut Vec<([u8; 4], f64)>) {
        out.clear();
        blobs.sort_unstable_by(|a, b| a.center_px().x.total_cmp(&b.center_px().x));
        let n = blobs.len().min(usize::from(u8::MAX) + 1);
        let blobs = &blobs[..n];
        let (a, b) = self.affine;
        let tol = self.params.affine_tolerance;
        for l in 0..n {
            for r in 0..n {
                if r == l || !alike2(&blobs[l], &blobs[r]) {
                    continue;
                }
                let (pl, pr) = (blobs[l].center_px(), blobs[r].center_px());
                let e1 = pr - pl;
                let base = e1.norm();
                if base < self.params.min_base_px {
                    continue;
                }
                let reach = tol * base;
                for m in 0..n {
                    if m == l
                        || m == r
                        || !alike2(&blobs[l], &blobs[m])
                        || !alike2(&blobs[m], &blobs[r])
                    {
                        continue;
                    }
                    let pm = blobs[m].center_px();
                    let e2 = pm - pl;
                    // M off the base line (a triangle, not a row of lamps), and on the side
                    // of it a view of the board's front puts it: L → R → M turns
                    // counter-clockwise on the board, clockwise on screen (v grows down),
                    // whatever the view, since a view keeps the order of points in front.
                    let cross = e1.x * e2.y - e1.y * e2.x;
                    if cross > -0.05 * base * base {
                        continue;
                    }
                    let predicted = pl + e1 * a + e2 * b;
                    // The blobs within reach of the prediction in x (sorted), then in the plane.
                    let first = blobs.partition_point(|s| s.center_px().x < predicted.x - reach);
                    for v in first..n {
                        let pv = blobs[v].center_px();
                        if pv.x > predicted.x + reach {
                            break;
                        }
                        if v == l || v == r || v == m {
                            continue;
                        }
                        let residual = (pv - predicted).norm() / base;
                        if residual > tol || !inside(pv, pl, pr, pm) {
                            continue;
                        }
                        if !alike(&[&blobs[l], &blobs[m], &blobs[r], &blobs[v]]) {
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

    /// A labelling verified: paper 002's isosceles P3P on the rays of L, M, R, every solution in
    /// the operating range (the camera in front of the board, within the view angle) ranked by
    /// the four points' reprojection errors against `centers_px`, V's first (it alone rules
    /// most labellings out), eq. 4's confidence from the best. `None` when no solution is in
    /// range or none keeps Σeᵢ within what [`QuartetParams::min_confidence`] allows (the
    /// confidence itself is not checked here: it is the family's to report).
    pub fn verify(
        &self,
        centers_px: &[Vector2<f64>; 4],
        rays: &[Option<Vector3<f64>>; 4],
        camera: &Camera,
    ) -> Option<Verified> {
        let [Some(l), Some(m), Some(r), Some(_)] = rays else {
            return None;
        };
        let limit = -self.params.min_confidence.ln() * self.params.sigma2_px2;
        let sum_errors = |pose: &MarkerToCamera| -> f64 {
            let mut sum = 0.0;
            for (c, p) in centers_px.iter().zip(&self.keypoints_m).rev() {
                match camera.project(&pose.apply(p)) {
                    Some(uv) => sum += (uv - c).norm(),
                    None => return f64::INFINITY,
                }
                if sum > limit {
                    return f64::INFINITY;
                }
            }
            sum
        };
        let mut two: [Option<(MarkerToCamera, f64)>; 2] = [None; 2];
        for pose in self.triangle.solve(l, m, r).iter() {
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
        let (_, sum) = two[0]?;
        Some(Verified {
            poses: two,
            // Eq. 4.
            confidence: (-sum / self.params.sigma2_px2).exp(),
        })
    }

    /// The pose: LM on all four points `corrs` from each of the verified solutions that keep
    /// the confidence. Without "up" the smaller error wins; with it (`up_camera`, the level
    /// board's normal from the vehicle's attitude) LM also weighs the board's tilt against it
    /// (a prior of [`QuartetParams::level_sigma_deg`]), and the smaller total wins. The
    /// covariance grows by 1/c, at most [`MAX_NOISE_SCALE`] (the filter trusts a doubtful
    /// pattern less, as the paper's Kalman gain does).
    pub fn refine(
        &self,
        corrs: &[Correspondence],
        camera: &Camera,
        verified: &Verified,
        up_camera: Option<Vector3<f64>>,
    ) -> Option<PoseEstimate> {
        let lm = LmParams::default();
        let prior = up_camera.map(|up| NormalPrior {
            up_camera: up,
            sigma_rad: self.params.level_sigma_deg.to_radians(),
            sigma_px: self.params.point_sigma_px,
        });
        let mut best: Option<(PoseEstimate, f64)> = None;
        for (pose, sum) in verified.poses.iter().flatten() {
            if (-sum / self.params.sigma2_px2).exp() < self.params.min_confidence {
                continue;
            }
            let e = refine_lm_with_prior(corrs, camera, pose, &lm, prior.as_ref());
            let cost = match &prior {
                Some(p) => {
                    e.reproj_err_px.powi(2) * corrs.len() as f64 + p.cost(&e.marker_to_camera)
                }
                None => e.reproj_err_px,
            };
            if best.as_ref().is_none_or(|(_, c)| cost < *c) {
                best = Some((e, cost));
            }
        }
        let (mut estimate, _) = best?;
        if let Some(c) = estimate.covariance.as_mut() {
            *c *= (1.0 / verified.confidence).min(MAX_NOISE_SCALE);
        }
        Some(estimate)
    }
}

/// Points of the board's plane where it should look plain (the families' board checks): a
/// grid of `n`² points over ±`half_units` (units of S/46 on a board of side `side_m`), those
/// at least `clear_units` from each of the pattern's points, as the camera sees them under
/// `pose`, pixels (points that do not project are left out).
pub fn board_grid<'a>(
    camera: &'a Camera,
    pose: &'a MarkerToCamera,
    side_m: f64,
    n: usize,
    half_units: f64,
    clear_units: f64,
) -> impl Iterator<Item = Vector2<f64>> + 'a {
    let u = UNIT * side_m;
    let step = 2.0 * half_units / (n.max(2) - 1) as f64;
    (0..n * n).filter_map(move |k| {
        let (x, y) = (
            -half_units + (k / n) as f64 * step,
            -half_units + (k % n) as f64 * step,
        );
        let clear = LAYOUT
            .iter()
            .all(|&(lx, ly)| (x - lx).powi(2) + (y - ly).powi(2) >= clear_units.powi(2));
        if !clear {
            return None;
        }
        camera.project(&pose.apply(&Vector3::new(x * u, y * u, 0.0)))
    })
}

/// The covariance of a detection grows by 1/c, at most this much.
pub const MAX_NOISE_SCALE: f64 = 100.0;

/// Whether `p` lies inside the triangle a, b, c (either orientation): V does, in every view.
fn inside(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>, c: Vector2<f64>) -> bool {
    let side = |u: Vector2<f64>, v: Vector2<f64>| (v - u).perp(&(p - u));
    let (d1, d2, d3) = (side(a, b), side(b, c), side(c, a));
    (d1 >= 0.0 && d2 >= 0.0 && d3 >= 0.0) || (d1 <= 0.0 && d2 <= 0.0 && d3 <= 0.0)
}

/// Four points at about the same range look about the same: their areas within a factor 2
/// (at 1 m and 60° off the normal the nearest is a third nearer than the farthest; tiny
/// blobs are all alike, within 4 pixels), and so are their boxes' widths and heights, within
/// a factor 2 and 2 pixels (motion blur streaks all four alike; the pieces of a streak broken
/// up, a lamp beside a glint, do not). Two blobs alike:
fn alike2<B: Blob>(a: &B, b: &B) -> bool {
    let close = |a: u32, b: u32, slack: u32| a.max(b) <= 2 * a.min(b) + slack;
    let ((aw, ah), (bw, bh)) = (a.box_px(), b.box_px());
    close(a.area_px(), b.area_px(), 4) && close(aw, bw, 2) && close(ah, bh, 2)
}

/// [`alike2`] for all four.
fn alike<B: Blob>(four: &[&B; 4]) -> bool {
    let span = |f: &dyn Fn(&B) -> u32, slack: u32| {
        let (lo, hi) = four
            .iter()
            .fold((u32::MAX, 0), |(lo, hi), s| (lo.min(f(s)), hi.max(f(s))));
        hi <= 2 * lo + slack
    };
    span(&|s| s.area_px(), 4) && span(&|s| s.box_px().0, 2) && span(&|s| s.box_px().1, 2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Clone, Copy)]
    struct Dot(Vector2<f64>, u32);

    impl Blob for Dot {
        fn center_px(&self) -> Vector2<f64> {
            self.0
        }
        fn area_px(&self) -> u32 {
            self.1
        }
        fn box_px(&self) -> (u32, u32) {
            (3, 4)
        }
    }

    fn pattern_seen(pose: &MarkerToCamera, camera: &Camera, side: f64) -> Vec<Dot> {
        layout_m(side, 1.0)
            .iter()
            .map(|p| Dot(camera.project(&pose.apply(p)).unwrap(), 12))
            .collect()
    }

    #[test]
    fn the_labelling_is_found_for_any_yaw_and_verified_exactly() {
        let camera = Camera::from_hfov(640, 480, 70.0).unwrap();
        let solver = QuartetSolver::new(layout_m(0.46, 1.0), QuartetParams::default()).unwrap();
        for k in 0..12 {
            let yaw = k as f64 * 0.55;
            let up = Vector3::new(-yaw.sin(), yaw.cos(), 0.0);
            let eye = Vector3::new(0.3, -0.2, 3.0 + k as f64 * 0.4);
            let pose = MarkerToCamera::look_at(&eye, &Vector3::new(0.05, 0.0, 0.0), &up).unwrap();
            let mut dots = pattern_seen(&pose, &camera, 0.46);
            // A lamp beside them, alike in size.
            dots.push(Dot(dots[0].0 + Vector2::new(40.0, 25.0), 12));
            let mut out = Vec::new();
            solver.labellings(&mut dots, &mut out);
            let truth: Vec<Vector2<f64>> = pattern_seen(&pose, &camera, 0.46)
                .iter()
                .map(|d| d.0)
                .collect();
            let (ids, _) = out
                .iter()
                .find(|(ids, _)| (0..4).all(|i| dots[usize::from(ids[i])].0 == truth[i]))
                .unwrap_or_else(|| panic!("yaw {yaw}: the true labelling missing"));
            let centers = ids.map(|i| dots[usize::from(i)].0);
            let rays = centers.map(|c| camera.unproject(c));
            let v = solver.verify(&centers, &rays, &camera).unwrap();
            assert!(v.confidence > 0.999, "yaw {yaw}: {}", v.confidence);
            let (best, _) = v.poses[0].unwrap();
            assert!(best.rotation_error(&pose) < 1e-6);
        }
    }

    #[test]
    fn a_mirrored_or_convex_four_is_not_confirmed() {
        // The pattern seen from behind (mirrored: v grows with y) and four points on a square:
        // a labelling may pass the affine test (any triangle is an affine view of any other),
        // none the fourth point's confirmation within the view angle.
        let camera = Camera::from_hfov(640, 480, 70.0).unwrap();
        let mirrored: Vec<Dot> = LAYOUT
            .iter()
            .map(|&(x, y)| Dot(Vector2::new(320.0 + 3.0 * x, 240.0 + 3.0 * y), 10))
            .collect();
        let square: Vec<Dot> = [(0.0, 0.0), (60.0, 0.0), (60.0, 60.0), (0.0, 60.0)]
            .iter()
            .map(|&(x, y)| Dot(Vector2::new(300.0 + x, 200.0 + y), 10))
            .collect();
        let solver = QuartetSolver::new(layout_m(0.46, 1.0), QuartetParams::default()).unwrap();
        let mut out = Vec::new();
        for (k, mut four) in [mirrored, square].into_iter().enumerate() {
            solver.labellings(&mut four, &mut out);
            if k == 1 {
                assert!(out.is_empty(), "no corner of a square is inside the others");
            }
            for (ids, _) in &out {
                let centers = ids.map(|i| four[usize::from(i)].0);
                let rays = centers.map(|c| camera.unproject(c));
                let v = solver.verify(&centers, &rays, &camera);
                assert!(
                    v.is_none_or(|v| v.confidence < solver.params().min_confidence),
                    "{ids:?}: {v:?}"
                );
            }
        }
    }

    #[test]
    fn a_face_on_view_keeps_its_true_solution_under_a_tenth_of_a_pixel_of_noise() {
        // `clutter-real` frame 30: the balls' board 1.3 m below a 94° camera, nearly face on;
        // the centres found within 0.1 px of the truth split the quartic's double root into
        // a complex pair 0.03 of the half base off the real axis, and the pose lost its two
        // true-side solutions (the fourth ball 2.5 px off both that were left).
        let camera = Camera::from_hfov(
            1280,
            720,
            2.0 * (639.5f64 / 596.8096551281035).atan().to_degrees(),
        )
        .unwrap();
        let truth = MarkerToCamera::from_rvec_tvec(
            &Vector3::new(
                2.4457716977797053,
                1.8654584930914346,
                0.0036534870747077985,
            ),
            &Vector3::new(-0.2114917428908355, 0.07889124849190825, 1.2869491175725551),
        );
        let solver =
            QuartetSolver::new(layout_m(0.40 * 46.0 / 38.0, 1.9), QuartetParams::default())
                .unwrap();
        let centers = [
            Vector2::new(477.3928325783436, 315.92843434449196),
            Vector2::new(616.871823294951, 375.15841811905267),
            Vector2::new(525.9049105354148, 498.75330904199586),
            Vector2::new(547.9715044761411, 424.98842734328736),
        ];
        let rays = centers.map(|c| camera.unproject(c));
        let v = solver.verify(&centers, &rays, &camera).expect("verified");
        assert!(v.confidence > 0.9, "{}", v.confidence);
        let (pose, _) = v.poses[0].unwrap();
        let eye = |p: &MarkerToCamera| p.rotation.inverse() * (-p.translation);
        assert!((eye(&pose) - eye(&truth)).norm() < 0.03, "{:?}", eye(&pose));
    }
}
