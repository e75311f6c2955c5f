//! Stage 2: ellipses into levels and candidates ([`group_levels`], the paper's Algorithm 1):
//! rings with their four inner circles, or three with the fourth hidden, concentric levels at
//! the nesting ratio merged into one candidate. Takes the ellipses; gives
//! [`ConcentricCandidate`]s.

use super::*;

/// [`group_levels`] on the ellipses in `scratch.own.ellipses`, its candidates appended to `out`.
pub(super) fn group_found(
    params: &ConcentricParams,
    scratch: &mut Work,
    out: &mut Vec<ConcentricCandidate>,
) {
    let own = &mut scratch.own;
    group_levels(&mut own.ellipses, params, &mut own.levels, out);
}

pub(super) fn concentric(a: &Ellipse, b: &Ellipse, tol_ratio: f64) -> bool {
    (a.center - b.center).norm() < tol_ratio * a.a.max(b.a) + 1.0
}

/// Mean radius of an inner circle's ellipse relative to the ring's outer edge.
pub(super) const INNER_SIZE_RATIOS: std::ops::RangeInclusive<f64> = 0.06..=0.28;

/// Least axis ratio of an inner circle's ellipse, as a fraction of the ring's.
pub(super) const INNER_MIN_ROUNDNESS: f64 = 0.5;

/// The four inner circles of the ring whose outer edge is `ring`, among `smaller` (ellipses
/// smaller than the ring, biggest first): in the annulus between the central disk and the
/// ring, of the right size and about as round as the ring; `None` unless exactly four — or,
/// with `three`, exactly three at consecutive corners of the square whose spacing matches the
/// ring (the fourth hidden by an occluder), the fourth slot then a placeholder
/// ([`LevelFits::missing`]) where the parallelogram of the three puts its centre.
pub(super) fn inner_circles(
    smaller: &[ContourEllipse],
    ring: &Ellipse,
    three: bool,
) -> Option<[ContourEllipse; 4]> {
    let r = ring.mean_radius();
    let mut inner: [Option<ContourEllipse>; 4] = [None; 4];
    let mut count = 0;
    // `smaller` is sorted biggest first: the ellipses of an inner circle's size are one run.
    let from = smaller.partition_point(|c| c.ellipse.mean_radius() > INNER_SIZE_RATIOS.end() * r);
    let to = smaller.partition_point(|c| c.ellipse.mean_radius() >= INNER_SIZE_RATIOS.start() * r);
    for cand in &smaller[from..to.max(from)] {
        let ratio = cand.ellipse.mean_radius() / r;
        if !INNER_SIZE_RATIOS.contains(&ratio) {
            continue;
        }
        let rho = ring.to_unit(&cand.ellipse.center).norm();
        if !(0.40..=0.80).contains(&rho) {
            continue;
        }
        // A circle of the marker's plane looks about as round as the ring (the same view):
        // not a sliver (a piece of the ring's inner edge closed on its own at 8 m).
        if cand.ellipse.b / cand.ellipse.a < INNER_MIN_ROUNDNESS * (ring.b / ring.a) {
            continue;
        }
        let dup = inner.iter().flatten().any(|k: &ContourEllipse| {
            (k.ellipse.center - cand.ellipse.center).norm() < 0.3 * k.ellipse.mean_radius()
        });
        if dup {
            continue;
        }
        if count == 4 {
            return None;
        }
        inner[count] = Some(*cand);
        count += 1;
    }
    match (count, inner) {
        (4, _) => Some(inner.map(|k| k.expect("four inner circles counted"))),
        (3, [Some(a), Some(b), Some(c), None]) if three => three_corners(ring, [a, b, c]),
        _ => None,
    }
}

/// Largest deviation (relative) of a ring's mean radius from the one that the spacing of
/// three inner circles predicts.
pub(super) const THREE_SPACING_TOL: f64 = 0.07;
/// Largest cosine of the angle, about the ring's centre in its unit frame, between the two
/// circles on a diagonal of the square of three (so at least 148° apart)...
pub(super) const THREE_DIAGONAL_COS: f64 = -0.85;
/// ... and the largest |cosine| between the corner between them and either (90° ± 27°).
pub(super) const THREE_SIDE_COS: f64 = 0.45;

/// Three inner circles at consecutive corners of the square round `ring`'s centre, and a
/// placeholder at the fourth corner.
pub(super) fn three_corners(
    ring: &Ellipse,
    found: [ContourEllipse; 3],
) -> Option<[ContourEllipse; 4]> {
    let unit = found.map(|k| {
        let u = ring.to_unit(&k.ellipse.center);
        u / u.norm()
    });
    // The corner between the other two: they lie on a diagonal, opposite each other.
    let corner = (0..3).find(|&i| {
        let (j, k) = ((i + 1) % 3, (i + 2) % 3);
        unit[j].dot(&unit[k]) < THREE_DIAGONAL_COS
            && unit[i].dot(&unit[j]).abs() < THREE_SIDE_COS
            && unit[i].dot(&unit[k]).abs() < THREE_SIDE_COS
    })?;
    let c = |i: usize| found[(corner + i) % 3].ellipse.center;
    let (b, a, d) = (c(0), c(1), c(2));
    // The three corners span half the square of side 2·k·R (k = [`INNER_OFFSET_RATIO`]).
    let cross = (a - b).x * (d - b).y - (a - b).y * (d - b).x;
    let spacing_r = cross.abs().sqrt() / (2.0 * INNER_OFFSET_RATIO);
    if (ring.mean_radius() / spacing_r).ln().abs() > THREE_SPACING_TOL {
        return None;
    }
    let placeholder = ContourEllipse {
        ellipse: Ellipse {
            center: a + d - b,
            a: 0.0,
            b: 0.0,
            angle: 0.0,
        },
        contour: NO_CONTOUR,
    };
    Some([found[0], found[1], found[2], placeholder])
}

/// The contour index of an ellipse that was not fitted to a contour of its own (a ring edge
/// implied by the other edge).
pub(super) const NO_CONTOUR: usize = usize::MAX;

/// Stage 2: rings with exactly four inner circles, concentric levels merged, appended to `out`;
/// where there is none, rings with three ([`three_circle_levels`]). `levels` is a reused buffer
/// of the levels found and whether they were merged yet.
pub fn group_levels(
    ellipses: &mut [ContourEllipse],
    params: &ConcentricParams,
    levels: &mut Vec<(LevelFits, bool)>,
    out: &mut Vec<ConcentricCandidate>,
) {
    // Biggest first, ties in contour order (the order of a stable sort, without its buffer).
    ellipses.sort_unstable_by(|x, y| {
        y.ellipse
            .area()
            .total_cmp(&x.ellipse.area())
            .then(x.contour.cmp(&y.contour))
    });
    let tol = params.concentric_tol_ratio;
    levels.clear();
    for (i, outer) in ellipses.iter().enumerate() {
        let e = &outer.ellipse;
        let r = e.mean_radius();
        // A duplicate of a ring already used.
        if levels.iter().any(|(l, _)| {
            let le = &l.ring[0].ellipse;
            concentric(le, e, tol) && (le.mean_radius() / r) < 1.08
        }) {
            continue;
        }
        // Algorithm 1: the concentric partner at the ring's ratio.
        // The closest ratio wins; the window stays clear of the central disk and the replica's
        // outer edge (0.30/0.33 = 0.91), which are also concentric.
        let partner = ellipses
            .iter()
            .skip(i + 1)
            .filter(|p| {
                let ratio = p.ellipse.mean_radius() / r;
                (RING_INNER_RATIO - RING_RATIO_TOL..=RING_INNER_RATIO + RING_RATIO_TOL)
                    .contains(&ratio)
                    && concentric(e, &p.ellipse, tol)
            })
            .min_by(|a, b| {
                let da = (a.ellipse.mean_radius() / r - RING_INNER_RATIO).abs();
                let db = (b.ellipse.mean_radius() / r - RING_INNER_RATIO).abs();
                da.total_cmp(&db)
            });
        let (ring, inner) = match partner {
            Some(partner) => match inner_circles(&ellipses[i + 1..], e, false) {
                Some(inner) => ([*outer, *partner], inner),
                None => continue,
            },
            None => {
                // No partner: perhaps this is the ring's inner edge and the outer one merged
                // with the ground's texture (grass at 10 m). The outer edge is then where the
                // inner one would be at 1/ρ; the four inner circles must confirm it, and the
                // keypoint stage refits it on the frame's own edge. Not inside a ring found
                // already (its inner edge, the central disk, the replica's edges).
                if in_a_level(levels, e, tol) {
                    continue;
                }
                let scaled = |k: f64| implied_edge(e, k);
                let implied = scaled(1.0 / RING_INNER_RATIO);
                if let Some(inner) = inner_circles(&ellipses[i + 1..], &implied.ellipse, false) {
                    ([implied, *outer], inner)
                } else {
                    // Or the central disk, the ring's two edges both lost (an occluder across
                    // them breaks both contours): the ring is then at 1/c of it (c =
                    // [`CENTRAL_RATIO`]), again confirmed by the four inner circles and refitted
                    // on the frame's edges where they are in view.
                    let ring = scaled(1.0 / CENTRAL_RATIO);
                    let ring_inner = scaled(RING_INNER_RATIO / CENTRAL_RATIO);
                    match inner_circles(&ellipses[i + 1..], &ring.ellipse, false) {
                        Some(inner) => ([ring, ring_inner], inner),
                        None => continue,
                    }
                }
            }
        };
        levels.push((
            LevelFits {
                ring,
                inner,
                level: 0,
            },
            false,
        ));
    }
    if levels.is_empty() {
        three_circle_levels(ellipses, tol, levels);
    }
    // Merge a level with the concentric one at the nesting ratio inside it (never a level of
    // three inner circles, whose labels the sizes alone tell).
    for i in 0..levels.len() {
        if levels[i].1 {
            continue;
        }
        levels[i].1 = true;
        let big = levels[i].0.ring[0].ellipse;
        let mut cand = ConcentricCandidate {
            levels: [Some(levels[i].0), None],
        };
        if levels[i].0.missing().is_some() {
            out.push(cand);
            continue;
        }
        for (small_fits, used) in levels.iter_mut().skip(i + 1) {
            let small = small_fits.ring[0].ellipse;
            let ratio = small.mean_radius() / big.mean_radius();
            if !*used
                && small_fits.missing().is_none()
                && (NEST_RATIO * 0.75..=NEST_RATIO * 1.3).contains(&ratio)
                && concentric(&big, &small, tol)
            {
                *used = true;
                cand.levels[1] = Some(*small_fits);
                break;
            }
        }
        out.push(cand);
    }
}

/// `e` scaled by `k` about its centre: a ring edge implied by another one found.
pub(super) fn implied_edge(e: &Ellipse, k: f64) -> ContourEllipse {
    ContourEllipse {
        ellipse: Ellipse {
            a: e.a * k,
            b: e.b * k,
            ..*e
        },
        contour: NO_CONTOUR,
    }
}

/// Whether `e` is concentric with the ring of a level in `levels` (its inner edge, the central
/// disk, the replica's edges).
pub(super) fn in_a_level(levels: &[(LevelFits, bool)], e: &Ellipse, tol: f64) -> bool {
    levels
        .iter()
        .any(|(l, _)| concentric(&l.ring[0].ellipse, e, tol))
}

/// Where no ring has four inner circles: rings with three, the fourth hidden (an occluder over
/// it). Each ellipse, biggest first and not concentric with a level found, may be the ring's
/// outer edge, its inner edge or the central disk; the three circles' spacing must match the
/// ring that this makes (`three_corners`), which tells the three apart (0.86 and 0.33 of the
/// outer edge). Each is tried in that order and the first that gives three circles is a level;
/// the ring's edges not found are implied and refitted on the frame's edges like a lone edge's.
pub(super) fn three_circle_levels(
    ellipses: &[ContourEllipse],
    tol: f64,
    levels: &mut Vec<(LevelFits, bool)>,
) {
    for (i, found) in ellipses.iter().enumerate() {
        let e = &found.ellipse;
        if in_a_level(levels, e, tol) {
            continue;
        }
        let scaled = |k: f64| implied_edge(e, k);
        let smaller = &ellipses[i + 1..];
        for ratio in [1.0, RING_INNER_RATIO, CENTRAL_RATIO] {
            let outer = if ratio == 1.0 {
                *found
            } else {
                scaled(1.0 / ratio)
            };
            let Some(inner) = inner_circles(smaller, &outer.ellipse, true) else {
                continue;
            };
            let ring_inner = if ratio == RING_INNER_RATIO {
                *found
            } else {
                // The ring's inner edge if it was found, else implied.
                let implied = scaled(RING_INNER_RATIO / ratio);
                smaller
                    .iter()
                    .find(|p| {
                        let k = p.ellipse.mean_radius() / outer.ellipse.mean_radius();
                        (k - RING_INNER_RATIO).abs() <= RING_RATIO_TOL
                            && concentric(&outer.ellipse, &p.ellipse, tol)
                    })
                    .copied()
                    .unwrap_or(implied)
            };
            levels.push((
                LevelFits {
                    ring: [outer, ring_inner],
                    inner,
                    level: 0,
                },
                false,
            ));
            break;
        }
    }
}
