//! Stages 4–6, the circles' geometry once a pose is known: the marker plane's homography,
//! the perspective bias of circle centres ([`centre_bias`]), sub-pixel edge points on each
//! ellipse ([`subpixel_ellipse_points`]), their pairing with the printed circles
//! ([`pair_circle_points`], ICP) and the ring edges' checks ([`ring_edges_ok`]). Takes the
//! frame, the camera and the pose; gives keypoints and outline points.

use super::*;

pub(super) use crate::geometry::conic::{
    circle_centre_bias as centre_bias, ideal_from_pixel, ideal_homography, pixel_from_ideal,
};

/// Fewest sub-pixel edge points for an ellipse refit from profiles.
pub(super) const MIN_SUBPIXEL_POINTS: usize = 10;

/// Sub-pixel edge points of an ellipse (found in distorted pixels), as ideal (undistorted)
/// pixels: along the ellipse's normal at evenly spaced points, the step edge is placed where an
/// ideal step encloses the same area (in linear light, see [`step_edge_offset`]); the search
/// reaches at most 40% of the semi-minor axis so it stays on this edge.
pub(super) fn subpixel_ellipse_points(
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

/// Largest deviation of a ring edge's radius from the one that the inner circles' spacing
/// predicts, relative, before the edge is taken for another circle's.
pub(super) const RING_EDGE_RADIUS_TOL: f64 = 0.05;

/// Whether each of the ring's two edges found by profiles (outer, inner) is the ring's: where
/// the black band between the replica's ring and the central disk's edge is a pixel or two
/// wide, the profiles of the replica's ring lock on the disk's edge (10% out) as consistently
/// as on their own. The four inner centres span the image of a square of side 2·k·R (k =
/// [`INNER_OFFSET_RATIO`]); under the affine approximation its area and the ring's ellipses'
/// areas scale alike, so each edge's mean radius must be near ρ·√area / 2k (ρ = 1 and
/// [`RING_INNER_RATIO`]). `centres` are in image order (slots 0–3 round the square), `radii`
/// the ellipses' mean radii.
pub(super) fn ring_edges_ok(centres: &[Vector2<f64>; 6], radii: &[f64; 6]) -> [bool; 2] {
    let cross = |a: Vector2<f64>, b: Vector2<f64>| a.x * b.y - a.y * b.x;
    let area = 0.5 * cross(centres[2] - centres[0], centres[3] - centres[1]).abs();
    let scale = area.sqrt() / (2.0 * INNER_OFFSET_RATIO);
    let ok = |r: f64, ratio: f64| (r / (ratio * scale)).ln().abs() <= RING_EDGE_RADIUS_TOL;
    [ok(radii[4], 1.0), ok(radii[5], RING_INNER_RATIO)]
}

/// An edge point is left out when its signed distance from its circle's image differs from
/// the circle's median by more than this many robust standard deviations (1.4826 × MAD)...
pub(super) const EDGE_OUTLIER_SIGMAS: f64 = 4.0;
/// ... and by more than this many pixels.
pub(super) const MIN_EDGE_OUTLIER_PX: f64 = 0.3;

/// A circle whose points scatter more than this about their consensus (1.4826 × MAD, pixels)
/// is left out whole.
pub(super) const MAX_EDGE_SIGMA_PX: f64 = 0.4;

/// Most edge points of one circle that the pose uses.
pub(super) const MAX_EDGE_POINTS_PER_CIRCLE: usize = 32;

/// Most circles whose edge points one pose uses: six per level.
pub(super) const MAX_CIRCLES: usize = 6 * LEVELS;

/// Largest correction of the ring's width from its edges, as a fraction of the printed width.
pub(super) const MAX_RING_WIDTH_CORRECTION: f64 = 0.4;

/// One circle's edge points in a [`pair_circle_points`] pass.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct CircleEdge {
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
pub(super) fn pair_circle_points(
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
pub(super) fn median_in_place(values: &mut [f64]) -> f64 {
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}
