//! The keypoints of a reading (beyond paper 001, whose four keypoints are profile points on one
//! circle): where the fourteen fan edges of zone 2 meet its outer circle, and the centre.
//!
//! 1. The profile is read on a few circles across zone 2 about the centre [`super::search`]
//!    found; on each, boundary Pₙ lies on fan edge n, a straight line through the centre under
//!    any perspective, so the boundaries' directions from the centre, averaged over the
//!    circles, give the fourteen edges' lines.
//! 2. From inside each of the seven black sub-profiles, rays from the centre run out to where the
//!    print turns white: points on the image of the circle of radius [`R3`], an ellipse (fitted,
//!    with the points farther than three times the median from it dropped).
//! 3. Each edge's line meets that ellipse at the corner of its black slice: a point of known
//!    marker coordinates, R3·S at the edge's angle. With the centre, fifteen points for the
//!    shared planar pose.

use nalgebra::{Vector2, Vector3};

use super::profile::{boundary_px, read, sample_circle, sub_profiles, SubProfile, SAMPLES};
use super::search::Found;
use super::{SectorLayout, R3, SUB_PROFILES};
use crate::geometry::conic::{fit_ellipse_trimmed, Conic};
use crate::image::{sample_bilinear, ImageView};

/// The circles read for the edges' directions, as factors of the found circle's radius.
const CIRCLES: [f64; 5] = [0.88, 0.94, 1.0, 1.06, 1.12];
/// A circle's boundary may differ from the found circle's by at most this, degrees.
const MAX_BEND_DEG: f64 = 3.0;
/// Rays cast into each black sub-profile, at these fractions of its width.
const RAY_FRACTIONS: [f64; 5] = [0.2, 0.35, 0.5, 0.65, 0.8];
/// Step along a ray, pixels.
const RAY_STEP_PX: f64 = 0.5;
/// Least edge points for the outer ellipse.
const MIN_EDGE_POINTS: usize = 16;
/// Least contrast of a circle read for the edges, levels.
const MIN_CONTRAST: f64 = 30.0;

/// The keypoints of one marker in the frame ([`find`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Corners {
    /// The centre, pixels.
    pub centre: Vector2<f64>,
    /// Where fan edge Pₙ meets the outer circle (index n − 1), pixels.
    pub corners: [Vector2<f64>; SUB_PROFILES],
    /// The outer circle's image.
    pub outer: Conic,
    /// RMS distance of the edge points kept from it, pixels.
    pub outer_rms_px: f64,
}

/// Buffers of [`find`].
#[derive(Clone, Debug, Default)]
pub struct CornerScratch {
    values: Vec<f64>,
    subs: Vec<SubProfile>,
    edge: Vec<Vector2<f64>>,
    distances: Vec<f64>,
}

/// The keypoints of the marker `found` in `frame`; `None` when fewer than two circles read
/// as it or the outer circle's edge is not found.
pub fn find(
    frame: &ImageView<'_, u8>,
    found: &Found,
    scratch: &mut CornerScratch,
) -> Option<Corners> {
    let CornerScratch {
        values,
        subs,
        edge,
        distances,
    } = scratch;
    values.resize(SAMPLES, 0.0);
    let values: &mut [f64; SAMPLES] = values.as_mut_slice().try_into().ok()?;
    let c = found.centre;
    // 1. The edges' directions: unit vectors summed over the circles that agree with the found
    // one.
    let mut dirs = [Vector2::<f64>::zeros(); SUB_PROFILES];
    let mut circles = 0;
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for f in CIRCLES {
        let r = f * found.radius;
        if !sample_circle(frame, c, r, values) || sub_profiles(values, subs) < MIN_CONTRAST {
            continue;
        }
        let Some(reading) = read(subs) else { continue };
        let agrees = reading
            .boundaries_deg
            .iter()
            .zip(&found.reading.boundaries_deg)
            .all(|(p, q)| ((p - q + 180.0).rem_euclid(360.0) - 180.0).abs() <= MAX_BEND_DEG);
        if !agrees {
            continue;
        }
        for (d, deg) in dirs.iter_mut().zip(&reading.boundaries_deg) {
            *d += (boundary_px(c, r, *deg) - c) / r;
        }
        if f == 1.0 {
            (lo, hi) = values
                .iter()
                .fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        }
        circles += 1;
    }
    if circles < 2 || lo > hi {
        return None;
    }
    for d in dirs.iter_mut() {
        *d = d.try_normalize(1e-9)?;
    }
    let threshold = 0.5 * (lo + hi);
    // 2. The outer circle's edge, out from inside each black sub-profile (Pₙ to Pₙ₊₁ for odd n,
    // and P1 to P2).
    edge.clear();
    let (w, h) = (frame.width() as f64, frame.height() as f64);
    let reach = 2.5 * found.radius;
    for n in (1..SUB_PROFILES).step_by(2) {
        let (a0, a1) = (
            found.reading.boundaries_deg[n - 1],
            found.reading.boundaries_deg[n % SUB_PROFILES],
        );
        let span = (a1 - a0).rem_euclid(360.0);
        for t in RAY_FRACTIONS {
            let a = (a0 + t * span).to_radians();
            let u = Vector2::new(a.cos(), -a.sin());
            let inside =
                |p: Vector2<f64>| p.x >= 0.0 && p.y >= 0.0 && p.x <= w - 1.0 && p.y <= h - 1.0;
            if let Some(p) = edge_along(frame, inside, c, u, found.radius, reach, threshold) {
                edge.push(p);
            }
        }
    }
    let outer = fit_ellipse_trimmed(edge, distances, 1.0, 0.5, MIN_EDGE_POINTS)?;
    let outer_rms_px = (edge
        .iter()
        .map(|p| outer.sampson_distance(p).powi(2))
        .sum::<f64>()
        / edge.len() as f64)
        .sqrt();
    // 3. The corners: each edge's line from the centre out to the ellipse.
    let mut corners = [Vector2::zeros(); SUB_PROFILES];
    for (corner, d) in corners.iter_mut().zip(&dirs) {
        *corner = c + meet(&outer, c, *d)? * d;
    }
    Some(Corners {
        centre: c,
        corners,
        outer,
        outer_rms_px,
    })
}

/// Where the ray from `c` along `u`, starting dark at `start` pixels out, first reaches
/// `threshold` (interpolated between steps), before `reach` pixels and where `seen` (the frame,
/// or the part of a patch in view).
pub(super) fn edge_along(
    frame: &ImageView<'_, u8>,
    seen: impl Fn(Vector2<f64>) -> bool,
    c: Vector2<f64>,
    u: Vector2<f64>,
    start: f64,
    reach: f64,
    threshold: f64,
) -> Option<Vector2<f64>> {
    let at = |t: f64| -> Option<f64> {
        let p = c + t * u;
        seen(p).then(|| sample_bilinear(frame, p.x, p.y))
    };
    let (mut t, mut prev) = (start, at(start)?);
    if prev >= threshold {
        return None;
    }
    while t < reach {
        let next_t = t + RAY_STEP_PX;
        let v = at(next_t)?;
        if v >= threshold {
            let f = ((threshold - prev) / (v - prev)).clamp(0.0, 1.0);
            return Some(c + (t + f * RAY_STEP_PX) * u);
        }
        (t, prev) = (next_t, v);
    }
    None
}

/// The positive distance along the unit `d` from `c` (inside the conic) to the conic.
pub(super) fn meet(conic: &Conic, c: Vector2<f64>, d: Vector2<f64>) -> Option<f64> {
    let (p, q) = (Vector3::new(c.x, c.y, 1.0), Vector3::new(d.x, d.y, 0.0));
    let (a, b, k) = (
        q.dot(&(conic.q * q)),
        2.0 * p.dot(&(conic.q * q)),
        p.dot(&(conic.q * p)),
    );
    let disc = b * b - 4.0 * a * k;
    if !(disc >= 0.0) || a == 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let t = ((-b + s) / (2.0 * a)).max((-b - s) / (2.0 * a));
    (t > 0.0 && t.is_finite()).then_some(t)
}

/// The marker points of [`Corners`], metres: the centre, then the corners P1…P14.
pub fn marker_points(layout: &SectorLayout) -> [Vector3<f64>; SUB_PROFILES + 1] {
    let mut out = [Vector3::zeros(); SUB_PROFILES + 1];
    let r = R3 * layout.side_m;
    for (n, p) in out.iter_mut().enumerate().skip(1) {
        let a = SectorLayout::boundary_deg(n).to_radians();
        *p = Vector3::new(r * a.cos(), r * a.sin(), 0.0);
    }
    out
}

#[cfg(test)]
mod tests {
    use nalgebra::Matrix3;

    use super::*;
    use crate::image::GrayImage;
    use crate::markers::sectors::search::{read_at, ReadScratch};

    /// A frame of the 1 m print seen through the homography `h` (marker metres to pixels),
    /// on a mid-gray ground.
    fn seen(h: &Matrix3<f64>, w: usize, ht: usize) -> GrayImage {
        let px = 1024;
        let print = SectorLayout { side_m: 1.0 }.texture(px);
        let inv = h.try_inverse().unwrap();
        GrayImage::from_fn(w, ht, |c, r| {
            let m = inv * Vector3::new(c as f64, r as f64, 1.0);
            let (x, y) = (m.x / m.z, m.y / m.z);
            if x.abs() >= 0.5 || y.abs() >= 0.5 {
                return 120;
            }
            let (u, v) = ((x + 0.5) * px as f64 - 0.5, (0.5 - y) * px as f64 - 0.5);
            sample_bilinear(&print.view(), u, v).round() as u8
        })
    }

    #[test]
    fn the_fan_edges_meet_the_outer_circle_where_the_homography_puts_their_corners() {
        // About 180 px across, turned, with a perspective's foreshortening across the print.
        let (a, b) = (
            40f64.to_radians().cos() * 180.0,
            40f64.to_radians().sin() * 180.0,
        );
        for (p, q) in [(0.0, 0.0), (0.12, -0.05), (-0.08, 0.15)] {
            let h = Matrix3::new(a, b, 160.0, b, -a, 120.0, p, q, 1.0);
            let frame = seen(&h, 320, 240);
            let map = |x: f64, y: f64| {
                let m = h * Vector3::new(x, y, 1.0);
                Vector2::new(m.x / m.z, m.y / m.z)
            };
            let guess = map(0.0, 0.0) + Vector2::new(1.5, -1.0);
            let found = read_at(
                &frame.view(),
                guess,
                (8.0, 110.0),
                &mut ReadScratch::default(),
            )
            .expect("read");
            let c = find(&frame.view(), &found, &mut CornerScratch::default()).expect("corners");
            let points = marker_points(&SectorLayout { side_m: 1.0 });
            assert!((c.centre - map(0.0, 0.0)).norm() < 0.1, "{p} {q}: centre");
            for (n, (got, m)) in c.corners.iter().zip(&points[1..]).enumerate() {
                let want = map(m.x, m.y);
                assert!(
                    (got - want).norm() < 0.4,
                    "({p}, {q}) P{}: {:?} vs {:?}",
                    n + 1,
                    (got.x, got.y),
                    (want.x, want.y)
                );
            }
            assert!(c.outer_rms_px < 0.2, "{}", c.outer_rms_px);
        }
    }

    #[test]
    fn a_print_without_the_outer_circle_gives_no_corners() {
        // The same print with zone 2's black slices running out to the square's edge (no
        // white ring outside R3): no edge out from the black sub-profiles.
        let layout = SectorLayout { side_m: 1.0 };
        let frame = GrayImage::from_fn(300, 300, |c, r| {
            let (x, y) = ((c as f64 - 150.0) / 200.0, (150.0 - r as f64) / 200.0);
            let rr = x.hypot(y);
            let (x, y) = if rr > 0.3 && rr < 0.9 {
                (x * 0.4 / rr, y * 0.4 / rr)
            } else {
                (x, y)
            };
            if layout.is_white(x, y) {
                230
            } else {
                20
            }
        });
        let found = read_at(
            &frame.view(),
            Vector2::new(150.0, 150.0),
            (8.0, 140.0),
            &mut ReadScratch::default(),
        )
        .expect("read");
        assert!(find(&frame.view(), &found, &mut CornerScratch::default()).is_none());
    }
}
