//! A tracked marker partly hidden (an occluder, a shadow's dark edge, the frame's border in
//! the last metres), read square-on (beyond paper 001, whose profile checker needs all 14
//! sub-profiles): in the last pose's square-on patch ([`super::rectify`]) each fan edge's
//! boundary is looked for on circles across zone 2 near the angle the layout gives it, with
//! the colour change it must have; the edges found on enough circles give their lines and the
//! centre, the black slices with both edges found give the outer circle's edge, and the
//! corners found are where those lines meet it.

use nalgebra::{Matrix2, Vector2};

use super::corners::{edge_along, meet};
use super::profile::SAMPLES;
use super::{SectorLayout, R2, R3, SUB_PROFILES};
use crate::geometry::conic::Conic;
use crate::image::{sample_bilinear, ImageView};

/// Circles read, as fractions of the side (zone 2 runs from R2 = 0.30 to R3 = 0.48).
const CIRCLES: [f64; 5] = [0.33, 0.36, 0.39, 0.42, 0.45];
/// A boundary is looked for within this of the layout's angle, degrees (the last pose's error
/// turns and shifts the patch a little).
const SEARCH_DEG: f64 = 6.0;
/// A fan edge counts when found on at least this many circles.
const MIN_CIRCLES: usize = 3;
/// A fan edge's line must pass this share of the side from the guessed centre.
const RADIAL_SHARE: f64 = 0.06;
/// Least fan edges found for a reading.
pub const MIN_EDGES: usize = 6;
/// Least contrast of a circle's visible samples, levels.
const MIN_CONTRAST: f64 = 30.0;

/// What [`read`] found, in the patch's pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Partial {
    /// The centre.
    pub centre: Vector2<f64>,
    /// Where fan edge Pₙ meets the outer circle (index n − 1), where found and in view.
    pub corners: [Option<Vector2<f64>>; SUB_PROFILES],
}

impl Partial {
    /// How many corners it found.
    pub fn found(&self) -> usize {
        self.corners.iter().flatten().count()
    }
}

/// Buffers of [`read`].
#[derive(Clone, Debug, Default)]
pub struct PartialScratch {
    points: Vec<Vec<Vector2<f64>>>,
    edge: Vec<Vector2<f64>>,
    distances: Vec<f64>,
}

/// The marker in the square-on `patch` (its visible pixels where `valid` is non-zero), its
/// centre near `guess`, `s` pixels to the side; `None` when fewer than [`MIN_EDGES`] fan edges
/// are found, or the outer circle's edge is not.
pub fn read(
    patch: &ImageView<'_, u8>,
    valid: &ImageView<'_, u8>,
    guess: Vector2<f64>,
    s: f64,
    scratch: &mut PartialScratch,
) -> Option<Partial> {
    let PartialScratch {
        points,
        edge,
        distances,
    } = scratch;
    // Room for every point at once (no allocation per frame).
    points.resize(SUB_PROFILES, Vec::new());
    for v in points.iter_mut() {
        v.clear();
        v.reserve(CIRCLES.len());
    }
    edge.clear();
    edge.reserve(3 * SUB_PROFILES / 2);
    distances.clear();
    distances.reserve(3 * SUB_PROFILES / 2);
    let (w, h) = (patch.width() as f64, patch.height() as f64);
    let seen = |p: Vector2<f64>| {
        p.x >= 0.0
            && p.y >= 0.0
            && p.x <= w - 1.0
            && p.y <= h - 1.0
            && valid.at(p.x.round() as usize, p.y.round() as usize) > 0
    };
    let at = |c: Vector2<f64>, r: f64, deg: f64| {
        let a = deg.to_radians();
        c + r * Vector2::new(a.cos(), -a.sin())
    };
    let mut values = [0.0f64; SAMPLES];
    let mut ok = [false; SAMPLES];
    let mut threshold = None;
    for f in CIRCLES {
        let r = f * s;
        let (mut lo, mut hi, mut n_ok) = (f64::MAX, f64::MIN, 0);
        for k in 0..SAMPLES {
            let p = at(guess, r, k as f64);
            ok[k] = seen(p);
            if ok[k] {
                values[k] = sample_bilinear(patch, p.x, p.y);
                lo = lo.min(values[k]);
                hi = hi.max(values[k]);
                n_ok += 1;
            }
        }
        if n_ok < SAMPLES / 3 || hi - lo < MIN_CONTRAST {
            continue;
        }
        let th = 0.5 * (lo + hi);
        threshold.get_or_insert(th);
        for n in 1..=SUB_PROFILES {
            let want = SectorLayout::boundary_deg(n);
            // Pₙ for even n enters white counter-clockwise, for odd n black.
            let into_white = n % 2 == 0;
            let mut best: Option<(f64, f64)> = None;
            let k0 = (want - SEARCH_DEG).floor() as i64;
            let k1 = (want + SEARCH_DEG).ceil() as i64;
            for k in k0..=k1 {
                let (i, j) = (
                    (k - 1).rem_euclid(SAMPLES as i64) as usize,
                    k.rem_euclid(SAMPLES as i64) as usize,
                );
                if !(ok[i] && ok[j]) || (values[i] >= th) == (values[j] >= th) {
                    continue;
                }
                if (values[j] >= th) != into_white {
                    continue;
                }
                let t = ((th - values[i]) / (values[j] - values[i])).clamp(0.0, 1.0);
                let deg = (k - 1) as f64 + t;
                let off = (deg - want + 180.0).rem_euclid(360.0) - 180.0;
                if off.abs() <= SEARCH_DEG && best.is_none_or(|b| off.abs() < b.1) {
                    best = Some((deg, off.abs()));
                }
            }
            if let Some((deg, _)) = best {
                points[n - 1].push(at(guess, r, deg));
            }
        }
    }
    let threshold = threshold?;
    // The edges' lines, and the centre nearest them all.
    let mut lines: [Option<(Vector2<f64>, Vector2<f64>)>; SUB_PROFILES] = [None; SUB_PROFILES];
    let (mut ata, mut atb) = (Matrix2::zeros(), Vector2::zeros());
    let mut found = 0;
    for (line, pts) in lines.iter_mut().zip(points.iter()) {
        if pts.len() < MIN_CIRCLES {
            continue;
        }
        let mean = pts.iter().sum::<Vector2<f64>>() / pts.len() as f64;
        // The total least-squares line: along the points' spread's major axis.
        let spread = pts.iter().fold(Matrix2::zeros(), |m, p| {
            m + (p - mean) * (p - mean).transpose()
        });
        let eig = nalgebra::SymmetricEigen::new(spread);
        let major = if eig.eigenvalues[0] >= eig.eigenvalues[1] {
            0
        } else {
            1
        };
        let Some(dir) = Vector2::from(eig.eigenvectors.column(major)).try_normalize(1e-9) else {
            continue;
        };
        let normal = Vector2::new(-dir.y, dir.x);
        // Every point within half a pixel of it, and the line radial: through the centre to
        // the last pose's error (an occluder's straight edge near a fan edge's angle is not).
        if pts.iter().any(|p| (p - mean).dot(&normal).abs() > 0.5)
            || (guess - mean).dot(&normal).abs() > RADIAL_SHARE * s
        {
            continue;
        }
        ata += normal * normal.transpose();
        atb += normal * normal.dot(&mean);
        *line = Some((mean, dir));
        found += 1;
    }
    if found < MIN_EDGES {
        return None;
    }
    let centre = ata.try_inverse()? * atb;
    if (centre - guess).norm() > 0.1 * s {
        return None;
    }
    // The outer circle's edge, out along rays inside each black slice whose edges were found.
    edge.clear();
    for n in (1..SUB_PROFILES).step_by(2) {
        let m = n % SUB_PROFILES + 1;
        if lines[n - 1].is_none() || lines[m - 1].is_none() {
            continue;
        }
        let (a0, a1) = (SectorLayout::boundary_deg(n), SectorLayout::boundary_deg(m));
        let span = (a1 - a0).rem_euclid(360.0);
        for t in [0.25, 0.5, 0.75] {
            let a = (a0 + t * span).to_radians();
            let u = Vector2::new(a.cos(), -a.sin());
            // Out from mid zone 2, its last step short of 0.6 of the side.
            let start = 0.5 * (R2 + R3) * s;
            if let Some(p) = edge_along(patch, seen, centre, u, start, 0.6 * s - 0.5, threshold) {
                edge.push(p);
            }
        }
    }
    // Square-on the outer circle is a circle (to the last pose's error): fitted as one, it
    // stays well posed on the part of it in view.
    let outer = fit_circle(edge)?;
    distances.clear();
    distances.extend(edge.iter().map(|p| outer.sampson_distance(p)));
    if edge.len() < 9 || distances.iter().sum::<f64>() / edge.len() as f64 > 1.0 {
        return None;
    }
    let mut out = Partial {
        centre,
        ..Partial::default()
    };
    for (corner, line) in out.corners.iter_mut().zip(&lines) {
        let Some((mean, dir)) = line else { continue };
        // Outward from the centre.
        let dir = if dir.dot(&(mean - centre)) < 0.0 {
            -dir
        } else {
            *dir
        };
        // Only a corner in view: beyond the visible part it is the fits' extrapolation.
        *corner = meet(&outer, centre, dir)
            .map(|t| centre + t * dir)
            .filter(|p| seen(*p));
    }
    (out.found() >= MIN_EDGES).then_some(out)
}

/// The least-squares circle x² + y² + D·x + E·y + F = 0 through `points` (Kåsa's), as a
/// conic; `None` for fewer than three or collinear points.
fn fit_circle(points: &[Vector2<f64>]) -> Option<Conic> {
    if points.len() < 3 {
        return None;
    }
    let mean = points.iter().sum::<Vector2<f64>>() / points.len() as f64;
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = nalgebra::Vector3::<f64>::zeros();
    for p in points {
        let q = p - mean;
        let row = nalgebra::Vector3::new(q.x, q.y, 1.0);
        ata += row * row.transpose();
        atb -= row * q.norm_squared();
    }
    let k = ata.try_inverse()? * atb;
    // Back from the points' mean: (x − m)² + (y − m)² + D(x − mx) + E(y − my) + F.
    let (d, e, f) = (k.x, k.y, k.z);
    let (mx, my) = (mean.x, mean.y);
    Some(Conic::from_coefficients([
        1.0,
        0.0,
        1.0,
        d - 2.0 * mx,
        e - 2.0 * my,
        mx * mx + my * my - d * mx - e * my + f,
    ]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::GrayImage;

    #[test]
    fn a_marker_half_hidden_gives_the_corners_in_view() {
        // The print square-on, 200 px to the side, centred 1.5 px off the guess; its right
        // part out of the frame (not valid) and a dark bag over its top left.
        let print = SectorLayout { side_m: 1.0 }.texture(1024);
        let (n, s) = (209usize, 200.0);
        let c = Vector2::new(105.5, 103.0);
        let patch = GrayImage::from_fn(n, n, |x, y| {
            let (u, v) = ((x as f64 - c.x) / s, (c.y - y as f64) / s);
            if x < 80 && y < 70 {
                15
            } else if u.abs() >= 0.5 || v.abs() >= 0.5 {
                225
            } else {
                let (tu, tv) = ((u + 0.5) * 1024.0 - 0.5, (0.5 - v) * 1024.0 - 0.5);
                (25.0 + 200.0 * sample_bilinear(&print.view(), tu, tv) / 255.0).round() as u8
            }
        });
        let valid = GrayImage::from_fn(n, n, |x, _| if x > 170 { 0 } else { 255 });
        let guess = Vector2::new(104.0, 104.0);
        let read = read(
            &patch.view(),
            &valid.view(),
            guess,
            s,
            &mut PartialScratch::default(),
        )
        .expect("read");
        assert!((read.centre - c).norm() < 0.5, "{:?}", read.centre);
        assert!(read.found() >= MIN_EDGES, "{}", read.found());
        for (k, corner) in read.corners.iter().enumerate() {
            let Some(p) = corner else { continue };
            let a = SectorLayout::boundary_deg(k + 1).to_radians();
            let want = c + R3 * s * Vector2::new(a.cos(), -a.sin());
            assert!((p - want).norm() < 1.0, "P{}: {p:?} vs {want:?}", k + 1);
        }
        // Shifted a quarter of the side away, nothing is read.
        let off = read_off(&patch, &valid, guess + Vector2::new(50.0, 0.0), s);
        assert!(off.is_none());
    }

    fn read_off(
        patch: &GrayImage,
        valid: &GrayImage,
        guess: Vector2<f64>,
        s: f64,
    ) -> Option<Partial> {
        read(
            &patch.view(),
            &valid.view(),
            guess,
            s,
            &mut PartialScratch::default(),
        )
    }
}
