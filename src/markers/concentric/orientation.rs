//! Stage 3 and the checks of a level's circles: [`orient_level`] orders a level's inner circles
//! and tells its colour (Algorithms 2 and 3); [`best_rotation`] names the circles by their
//! sizes under perspective (and the hidden one of three); [`open_paper`] tells a hidden
//! circle's place from open paper. Takes the frame and a level's ellipses.

use super::*;

/// Algorithm 2 and 3 for one level: orders the inner circles TL, TR, BR, BL and returns the
/// level's colour parity (0: black circles on white, 1: inverted), or `None`.
pub(super) fn orient_level(
    frame: &ImageView<'_, u8>,
    fits: &LevelFits,
    min_contrast: f64,
) -> Option<(LevelFits, u8)> {
    let ring = fits.ring[0].ellipse;
    let big = (0..4).max_by(|&a, &b| {
        fits.inner[a]
            .ellipse
            .area()
            .total_cmp(&fits.inner[b].ellipse.area())
    })?;
    let u0 = ring.to_unit(&fits.inner[big].ellipse.center);
    let mut order = [big; 4];
    let mut taken = [false; 4];
    taken[big] = true;
    let mut predicted = u0;
    for slot in order.iter_mut().skip(1) {
        // TL → TR → BR → BL is +90° per step in image (u right, v down) coordinates.
        predicted = Vector2::new(-predicted.y, predicted.x);
        let best = (0..4)
            .filter(|&k| !taken[k])
            .map(|k| {
                (
                    k,
                    (ring.to_unit(&fits.inner[k].ellipse.center) - predicted).norm(),
                )
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        if best.1 > 0.3 {
            return None;
        }
        taken[best.0] = true;
        *slot = best.0;
    }
    let ordered = LevelFits {
        ring: fits.ring,
        inner: order.map(|k| fits.inner[k]),
        level: 0,
    };
    // Algorithm 3: the colour at the centre of the biggest inner circle against the paper
    // between the two top circles (between the two bottom ones where the top right is hidden:
    // the biggest is never the placeholder, whose area is zero).
    let pair = if ordered.missing() == Some(1) { 2 } else { 0 };
    let tl = ordered.inner[pair].ellipse.center;
    let tr = ordered.inner[pair + 1].ellipse.center;
    let mid = (tl + tr) / 2.0;
    let inside = sample_bilinear(frame, tl.x, tl.y);
    let paper = sample_bilinear(frame, mid.x, mid.y);
    if (inside - paper).abs() < min_contrast {
        return None;
    }
    Some((ordered, u8::from(inside > paper)))
}

/// The labelling of the inner circles most consistent with their sizes: returns k such that the
/// circle now at position (j + k) mod 4 is the one with label j, and its error.
///
/// Under perspective, a circle near the camera looks bigger than a bigger circle farther away,
/// so "the biggest ellipse is the top-left circle" (Algorithm 2) can fail at close range and
/// steep tilt. The homography through the five centres gives the local area scale λ at each
/// circle (|det H| / w³), which is the same for the four relabellings (they differ by a rotation
/// of the marker plane); the relabelling whose predicted areas λ·π·r² best match the observed
/// ones (least squares in log area) wins. With the circle in slot `missing` hidden, the three
/// others' affine map gives one λ for all, and the winner must fit well and clearly better
/// than the next ([`THREE_MAX_AREA_ERR`], [`THREE_AREA_MARGIN`]), or there is none. Returns
/// the turn, its error and the next best turn's error.
pub(super) fn best_rotation(
    side_m: f64,
    level: usize,
    centres: &[Vector2<f64>; 6],
    areas: &[f64; 6],
    missing: Option<usize>,
) -> Option<(usize, f64, f64)> {
    let big = level_radius_m(side_m, level);
    let corner = |j: usize| {
        let (sx, sy) = INNER_SIGNS[j];
        Vector2::new(sx, sy) * INNER_OFFSET_RATIO * big
    };
    // The local area scale at each slot.
    let mut lambda = [0.0; 4];
    match missing {
        None => {
            let mut model = [Vector2::zeros(); 5];
            let mut image = [(centres[4] + centres[5]) / 2.0; 5];
            for j in 0..4 {
                model[j] = corner(j);
                image[j] = centres[j];
            }
            let h = crate::pose::homography::fit_homography(&model, &image)?;
            let det = h.determinant();
            for (j, l) in lambda.iter_mut().enumerate() {
                let m = corner(j);
                let w = h[(2, 0)] * m.x + h[(2, 1)] * m.y + h[(2, 2)];
                *l = (det / (w * w * w)).abs();
            }
        }
        Some(m) => {
            // Three corners and the centre (on their diagonal) fix no homography: the affine
            // map of the three, one scale for all.
            let (b, a, c) = ((m + 2) % 4, (m + 1) % 4, (m + 3) % 4);
            let cross = |u: Vector2<f64>, v: Vector2<f64>| u.x * v.y - u.y * v.x;
            let image = cross(centres[a] - centres[b], centres[c] - centres[b]);
            let model = cross(corner(a) - corner(b), corner(c) - corner(b));
            lambda = [(image / model).abs(); 4];
        }
    }
    let mut errs = [0.0; 4];
    for (k, err) in errs.iter_mut().enumerate() {
        for j in (0..4).filter(|&j| missing != Some(j)) {
            // Under this turn the circle at image slot j has label (j + 4 − k) % 4; the local
            // scale is the same for every turn.
            let label = (j + 4 - k) % 4;
            let predicted =
                lambda[j] * std::f64::consts::PI * (INNER_RADIUS_RATIOS[label] * big).powi(2);
            *err += (areas[j] / predicted).ln().powi(2);
        }
    }
    let best = (0..4).min_by(|&a, &b| errs[a].total_cmp(&errs[b]))?;
    if !errs[best].is_finite() {
        return None;
    }
    let second = (0..4)
        .filter(|&k| k != best)
        .map(|k| errs[k])
        .fold(f64::INFINITY, f64::min);
    if missing.is_some() {
        // Three sizes name the hidden circle: only where they fit one turn well and the
        // others clearly worse (the turns that hide the biggest and the smallest circle differ
        // by 0.16–0.24 in each log radius).
        if errs[best] > THREE_MAX_AREA_ERR || second < THREE_AREA_MARGIN * errs[best].max(1e-3) {
            return None;
        }
    }
    Some((best, errs[best], second))
}

/// Least difference between the second best and the best turn's error of four inner circles
/// (sums of squared log area errors): four circles of the marker's sizes fit one turn and
/// the next one about 1.9 worse (1.1 on the worst blurred frame of our scenarios, 1.8 over
/// real ground), where four circles of one size (a poster of a ring with four equal dots, the
/// marker's or the replica's look-alike) fit all four turns within 0.25.
pub(super) const FOUR_AREA_MARGIN: f64 = 0.6;

/// Largest sum of squared log area errors of three inner circles under their best turn (0.14
/// in each log area, 7% in each radius; on rendered views with a board over one circle, the
/// first turn named wrongly fits at 0.094, at 49° of tilt, where one λ for the three no longer
/// holds)...
pub(super) const THREE_MAX_AREA_ERR: f64 = 0.06;
/// ... and the least ratio of the next best turn's to it.
pub(super) const THREE_AREA_MARGIN: f64 = 4.0;
/// Sum of squared log area errors of four inner circles under their best turn above which one
/// of them may be an occluder's outline (real circles came to 0.3–0.4 on the sharp scenarios'
/// worst frames, 1.3 under motion blur, which the open-paper check tells apart).
pub(super) const FOUR_POOR_AREA_ERR: f64 = 0.3;
/// Least mean radius of the ring of a level with three inner circles, pixels: smaller, the
/// three circles (then under 3 px) are too few and too small for the pose (20° off on the
/// replica at 16 px).
pub(super) const THREE_MIN_RING_PX: f64 = 25.0;

/// Samples round a hidden circle's place.
pub(super) const OPEN_PAPER_SAMPLES: usize = 16;
/// Of them, this many on paper say the place is open.
pub(super) const OPEN_PAPER_MIN: usize = 15;
/// A sample is paper when it is within this fraction of the ink's contrast of the paper.
pub(super) const PAPER_LIKE: f64 = 0.25;
/// Distance of an inner circle's centre from the nearest other edge (the ring's inner edge,
/// the central disk's), in units of the level's radius.
pub(super) const INNER_CLEARANCE: f64 =
    RING_INNER_RATIO - INNER_OFFSET_RATIO * std::f64::consts::SQRT_2;

/// Whether the place of the circle of radius `radius` (units of the level's radius) that
/// three circles found say is hidden (slot `m` of `centres`, ideal pixels, the others round
/// the square) lies in open paper: paper all round it, half-way between its edge and the
/// nearest other edge. Then it is not hidden but shows (its contour torn by blur, whose
/// sizes then name the wrong circle) or is missing (not the marker); an occluder over it
/// covers some of that ring, and out of the frame it is hidden.
pub(super) fn open_paper(
    frame: &ImageView<'_, u8>,
    camera: &Camera,
    centres: &[Vector2<f64>; 6],
    m: usize,
    radius: f64,
) -> bool {
    let (a, b, c) = ((m + 1) % 4, (m + 2) % 4, (m + 3) % 4);
    let corner = |j: usize| {
        let (sx, sy) = INNER_SIGNS[j];
        Vector2::new(sx, sy) * INNER_OFFSET_RATIO
    };
    // The affine map of the level's plane (units of its radius) that puts the three there.
    let image = Matrix2::from_columns(&[centres[a] - centres[b], centres[c] - centres[b]]);
    let model = Matrix2::from_columns(&[corner(a) - corner(b), corner(c) - corner(b)]);
    let Some(inv) = model.try_inverse() else {
        return false;
    };
    let affine = image * inv;
    let at = |q: Vector2<f64>| {
        let p = pixel_from_ideal(camera, q);
        let inside = p.x >= 0.0
            && p.y >= 0.0
            && p.x <= (frame.width() - 1) as f64
            && p.y <= (frame.height() - 1) as f64;
        inside.then(|| sample_bilinear(frame, p.x, p.y))
    };
    let (Some(ink), Some(paper)) = (at(centres[a]), at((centres[a] + centres[b]) / 2.0)) else {
        return false;
    };
    let tol = PAPER_LIKE * (paper - ink).abs();
    let reach = (radius + INNER_CLEARANCE) / 2.0;
    let open = (0..OPEN_PAPER_SAMPLES)
        .filter(|&k| {
            let t = k as f64 * std::f64::consts::TAU / OPEN_PAPER_SAMPLES as f64;
            let q = centres[m] + affine * Vector2::new(t.cos(), t.sin()) * reach;
            at(q).is_some_and(|v| (v - paper).abs() <= tol)
        })
        .count();
    open >= OPEN_PAPER_MIN
}

/// [`level_structure_ok`] on the level as grouped, or with its ring's inner edge read as the
/// outer one: a lone edge taken for the ring's inner one, its outer edge implied, or the
/// replica's outer edge paired with the central disk round it (the four inner circles confirm
/// either reading; the keypoints refit both edges on the frame and leave out one off the
/// circles' scale).
pub(super) fn structure_ok(
    frame: &ImageView<'_, u8>,
    fits: &LevelFits,
    parity: u8,
    min_contrast: f64,
) -> bool {
    level_structure_ok(frame, fits, parity, min_contrast)
        || (fits.ring[1].contour != NO_CONTOUR
            && level_structure_ok(
                frame,
                &LevelFits {
                    ring: [fits.ring[1], fits.ring[1]],
                    ..*fits
                },
                parity,
                min_contrast,
            ))
}

/// Samples round the ring's middle in [`level_structure_ok`].
pub(super) const STRUCTURE_RING_SAMPLES: usize = 24;
/// The middle of the ring, in units of the outer radius.
const STRUCTURE_RING_RHO: f64 = (1.0 + RING_INNER_RATIO) / 2.0;
/// Radii (units of the outer radius) of the paper samples, half-way between neighbouring
/// inner circles: clear of them (0.2 of the radius at most, centred at 0.61), of the central
/// disk (0.33) and of the ring (0.86).
const STRUCTURE_PAPER_RHO: [f64; 2] = [0.5, 0.75];
/// Least share of the ring's samples that must read as ink, and of the paper samples as
/// paper (an occluder may cover some of each: a dark one reads as ink on the paper, a bright
/// one as paper on the ring).
pub(super) const STRUCTURE_MIN_INK: f64 = 0.35;
pub(super) const STRUCTURE_MIN_PAPER: f64 = 0.35;

/// Whether the level shows the marker's structure beyond its circles' outlines: its ring is
/// ink and the annulus between its inner circles paper, with the level's colours (`parity` 0:
/// black ink on white) and at least `min_contrast` between the two (medians), enough of each
/// ([`STRUCTURE_MIN_INK`], [`STRUCTURE_MIN_PAPER`]). A ring and four circles made of other
/// contours (a poster of polka dots, a wheel, the ground's texture) rarely have both. Samples
/// outside the frame do not count. `fits` must be ordered ([`orient_level`]).
pub(super) fn level_structure_ok(
    frame: &ImageView<'_, u8>,
    fits: &LevelFits,
    parity: u8,
    min_contrast: f64,
) -> bool {
    let ring = fits.ring[0].ellipse;
    let at = |q: Vector2<f64>| {
        let p = ring.from_unit(&q);
        let inside = p.x >= 0.0
            && p.y >= 0.0
            && p.x <= (frame.width() - 1) as f64
            && p.y <= (frame.height() - 1) as f64;
        inside.then(|| sample_bilinear(frame, p.x, p.y))
    };
    let mut ring_values = [0.0; STRUCTURE_RING_SAMPLES];
    let mut n_ring = 0;
    for k in 0..STRUCTURE_RING_SAMPLES {
        let t = k as f64 * std::f64::consts::TAU / STRUCTURE_RING_SAMPLES as f64;
        if let Some(v) = at(Vector2::new(t.cos(), t.sin()) * STRUCTURE_RING_RHO) {
            ring_values[n_ring] = v;
            n_ring += 1;
        }
    }
    // Half-way (in angle) between neighbouring inner circles, in the ring's unit frame.
    let mut paper_values = [0.0; 4 * STRUCTURE_PAPER_RHO.len()];
    let mut n_paper = 0;
    for k in 0..4 {
        let (a, b) = (
            ring.to_unit(&fits.inner[k].ellipse.center),
            ring.to_unit(&fits.inner[(k + 1) % 4].ellipse.center),
        );
        let mid = a.normalize() + b.normalize();
        if mid.norm() < 1e-6 {
            continue;
        }
        let dir = mid.normalize();
        for rho in STRUCTURE_PAPER_RHO {
            if let Some(v) = at(dir * rho) {
                paper_values[n_paper] = v;
                n_paper += 1;
            }
        }
    }
    if n_ring < STRUCTURE_RING_SAMPLES / 2 || n_paper < 4 {
        return false;
    }
    let median = |v: &mut [f64]| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let ink = median(&mut ring_values[..n_ring]);
    let paper = median(&mut paper_values[..n_paper]);
    // Ink darker than paper on the outer level, brighter on the replica.
    let sign = if parity == 0 { 1.0 } else { -1.0 };
    if sign * (paper - ink) < min_contrast {
        return false;
    }
    let mid = (ink + paper) / 2.0;
    let inky = ring_values[..n_ring]
        .iter()
        .filter(|&&v| sign * (mid - v) > 0.0)
        .count();
    let papery = paper_values[..n_paper]
        .iter()
        .filter(|&&v| sign * (v - mid) > 0.0)
        .count();
    inky as f64 >= STRUCTURE_MIN_INK * n_ring as f64
        && papery as f64 >= STRUCTURE_MIN_PAPER * n_paper as f64
}
