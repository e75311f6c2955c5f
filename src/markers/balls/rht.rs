//! The Randomized Hough Transform for circles (Xu, Oja and Kultanen's RHT, as paper 002 §4.2
//! uses it to tell a ball's region from other orange things): random triples of contour
//! points each give the one circle through them, which votes in a sparse accumulator of
//! (centre, radius) cells; a cell reaching [`RhtParams::votes`] is a candidate, accepted when
//! enough of the contour lies on it ([`RhtParams::min_support`]: a ball partly hidden keeps
//! most of its outline on the circle, a square or a leaf does not), then refined by a
//! least-squares fit to the points on it.
//!
//! The random triples come from a fixed-seed generator (the same contour always gives the same
//! answer), and the work per region is bounded by [`RhtParams::max_triples`].

use nalgebra::{Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::random::SplitMix64;

/// Parameters of [`find_circle`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RhtParams {
    /// Most triples drawn (default 64).
    pub max_triples: usize,
    /// Votes that make a cell a candidate (default 3).
    pub votes: u32,
    /// Accumulator cell, pixels (default 1.5; at least a contour site).
    pub cell_px: f64,
    /// A contour point lies on a circle within this share of its radius, and at least a
    /// site (default 0.08: a digital disc's boundary stays within a site of its circle, a
    /// square's sides stray 0.2 of the radius).
    pub tolerance: f64,
    /// Least share of the contour on the circle (default 0.6: a quarter of the outline hidden
    /// still leaves 0.77 of the contour on it; a square's best circle holds under 0.45).
    pub min_support: f64,
}

impl Default for RhtParams {
    fn default() -> Self {
        Self {
            max_triples: 64,
            votes: 3,
            cell_px: 1.5,
            tolerance: 0.08,
            min_support: 0.6,
        }
    }
}

/// A circle found on a contour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circle {
    /// Centre, pixels.
    pub center: Vector2<f64>,
    /// Radius, pixels.
    pub radius: f64,
    /// Share of the contour on it.
    pub support: f64,
}

/// The circle through three points, `None` when they are (nearly) collinear.
pub fn circle_through(
    a: Vector2<f64>,
    b: Vector2<f64>,
    c: Vector2<f64>,
) -> Option<(Vector2<f64>, f64)> {
    let (ab, ac) = (b - a, c - a);
    let d = 2.0 * (ab.x * ac.y - ab.y * ac.x);
    let scale = ab.norm_squared().max(ac.norm_squared());
    if d.abs() <= 1e-9 * scale {
        return None;
    }
    let (b2, c2) = (ab.norm_squared(), ac.norm_squared());
    let ux = (ac.y * b2 - ab.y * c2) / d;
    let uy = (ab.x * c2 - ac.x * b2) / d;
    let u = Vector2::new(ux, uy);
    Some((a + u, u.norm()))
}

/// The least-squares circle (Kåsa's algebraic fit: x² + y² + D·x + E·y + F = 0) through
/// `points`, `None` for fewer than three or a degenerate set.
pub fn fit_circle(
    points: impl Iterator<Item = Vector2<f64>> + Clone,
) -> Option<(Vector2<f64>, f64)> {
    // Centred on the mean for conditioning.
    let (mut n, mut mean) = (0.0, Vector2::zeros());
    for p in points.clone() {
        n += 1.0;
        mean += p;
    }
    if n < 3.0 {
        return None;
    }
    mean /= n;
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for p in points {
        let q = p - mean;
        let row = Vector3::new(q.x, q.y, 1.0);
        ata += row * row.transpose();
        atb += row * -(q.norm_squared());
    }
    let sol = ata.lu().solve(&atb)?;
    let c = Vector2::new(-0.5 * sol.x, -0.5 * sol.y);
    let r2 = c.norm_squared() - sol.z;
    (r2 > 0.0 && r2.is_finite()).then(|| (c + mean, r2.sqrt()))
}

/// Buffers of [`find_circle`].
#[derive(Clone, Debug, Default)]
pub struct RhtScratch {
    /// Accumulator: cell key, votes.
    cells: Vec<([i32; 3], u32)>,
}

/// The circle of `contour` (the boundary sites' centres of one region, `site_px` apart) whose
/// radius lies in `radius_px`, by the RHT; `None` when no candidate holds enough of the
/// contour.
pub fn find_circle(
    contour: &[Vector2<f64>],
    site_px: f64,
    radius_px: (f64, f64),
    params: &RhtParams,
    seed: u64,
    scratch: &mut RhtScratch,
) -> Option<Circle> {
    let n = contour.len();
    if n < 5 {
        return None;
    }
    let cell = params.cell_px.max(site_px);
    let tol = |r: f64| (params.tolerance * r).max(site_px);
    let support = |c: Vector2<f64>, r: f64| {
        let t = tol(r);
        contour
            .iter()
            .filter(|p| ((*p - c).norm() - r).abs() <= t)
            .count() as f64
            / n as f64
    };
    scratch.cells.clear();
    let mut rng = SplitMix64::new(seed);
    let mut best: Option<Circle> = None;
    let pick = |rng: &mut SplitMix64| (rng.next_u64() % n as u64) as usize;
    for _ in 0..params.max_triples {
        let (i, j, k) = (pick(&mut rng), pick(&mut rng), pick(&mut rng));
        if i == j || j == k || i == k {
            continue;
        }
        let Some((c, r)) = circle_through(contour[i], contour[j], contour[k]) else {
            continue;
        };
        if !(r >= radius_px.0 && r <= radius_px.1) {
            continue;
        }
        let key = [
            (c.x / cell).round() as i32,
            (c.y / cell).round() as i32,
            (r / cell).round() as i32,
        ];
        let votes = match scratch.cells.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => {
                *v += 1;
                *v
            }
            None => {
                scratch.cells.push((key, 1));
                1
            }
        };
        if votes != params.votes {
            continue;
        }
        // A candidate: the points on it, refined by least squares and counted again.
        let t = tol(r);
        let on = contour
            .iter()
            .copied()
            .filter(|p| ((p - c).norm() - r).abs() <= t);
        let (c, r) = fit_circle(on).unwrap_or((c, r));
        let s = support(c, r);
        if s >= params.min_support && best.is_none_or(|b| s > b.support) {
            best = Some(Circle {
                center: c,
                radius: r,
                support: s,
            });
            if s >= 0.95 {
                break;
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The boundary of a digital disc or shape: the pixels inside with a 4-neighbour outside.
    fn boundary(w: usize, inside: impl Fn(f64, f64) -> bool) -> Vec<Vector2<f64>> {
        let mut out = Vec::new();
        for y in 0..w {
            for x in 0..w {
                let (fx, fy) = (x as f64, y as f64);
                if !inside(fx, fy) {
                    continue;
                }
                let edge = [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)]
                    .iter()
                    .any(|(dx, dy)| !inside(fx + dx, fy + dy));
                if edge {
                    out.push(Vector2::new(fx, fy));
                }
            }
        }
        out
    }

    fn disc(cx: f64, cy: f64, r: f64) -> impl Fn(f64, f64) -> bool {
        move |x, y| (x - cx).powi(2) + (y - cy).powi(2) <= r * r
    }

    #[test]
    fn a_circle_is_found_at_its_centre() {
        let mut scratch = RhtScratch::default();
        for (k, r) in [4.0, 7.5, 15.0, 30.0].into_iter().enumerate() {
            let c = Vector2::new(40.3, 39.6);
            let contour = boundary(80, disc(c.x, c.y, r));
            let found = find_circle(
                &contour,
                1.0,
                (2.0, 50.0),
                &RhtParams::default(),
                k as u64,
                &mut scratch,
            )
            .unwrap_or_else(|| panic!("radius {r}"));
            assert!((found.center - c).norm() < 0.5, "{r}: {found:?}");
            // The boundary pixels lie half a pixel inside the disc's edge.
            assert!((found.radius - (r - 0.5)).abs() < 0.7, "{r}: {found:?}");
            assert!(found.support > 0.9);
        }
    }

    #[test]
    fn a_circle_with_a_hidden_arc_is_still_found() {
        // A quarter of the disc cut off by a straight occluder's edge.
        let c = Vector2::new(40.0, 40.0);
        let inside = move |x: f64, y: f64| disc(c.x, c.y, 14.0)(x, y) && x + y < 80.0 + 4.0;
        let contour = boundary(80, inside);
        let found = find_circle(
            &contour,
            1.0,
            (2.0, 50.0),
            &RhtParams::default(),
            3,
            &mut RhtScratch::default(),
        )
        .expect("found");
        assert!((found.center - c).norm() < 1.0, "{found:?}");
        assert!(found.support < 0.95);
    }

    #[test]
    fn a_square_and_a_line_are_not_circles() {
        let square = boundary(80, |x, y| {
            (20.0..=50.0).contains(&x) && (25.0..=55.0).contains(&y)
        });
        let line = boundary(80, |x, y| {
            (10.0..=70.0).contains(&x) && (40.0..=41.0).contains(&y)
        });
        for (name, contour) in [("square", square), ("line", line)] {
            for seed in 0..8 {
                let found = find_circle(
                    &contour,
                    1.0,
                    (2.0, 60.0),
                    &RhtParams::default(),
                    seed,
                    &mut RhtScratch::default(),
                );
                assert!(found.is_none(), "{name}, seed {seed}: {found:?}");
            }
        }
    }

    #[test]
    fn three_points_give_their_circle() {
        let c = Vector2::new(3.0, -2.0);
        let on = |a: f64| c + 5.0 * Vector2::new(a.cos(), a.sin());
        let (cc, r) = circle_through(on(0.1), on(2.0), on(4.0)).unwrap();
        assert!((cc - c).norm() < 1e-12 && (r - 5.0).abs() < 1e-12);
        assert!(circle_through(
            Vector2::new(0.0, 0.0),
            Vector2::new(1.0, 1.0),
            Vector2::new(2.0, 2.0)
        )
        .is_none());
        let (fc, fr) = fit_circle((0..12).map(|k| on(k as f64 * 0.5))).unwrap();
        assert!((fc - c).norm() < 1e-9 && (fr - 5.0).abs() < 1e-9);
    }
}
