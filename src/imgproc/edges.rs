//! Sub-pixel edge location along a sampled intensity profile, shared by the families that
//! refine straight edges (`square`, `helipad`) and ellipse edges (`concentric`), and the
//! straight-edge line fit they use.

use nalgebra::{Matrix2, Vector2};

use crate::geometry::Camera;

use crate::image::{sample_bilinear_mapped, ImageView};

/// Spacing of profile samples, pixels.
pub const PROFILE_STEP_PX: f64 = 0.5;
/// Most samples in one profile (±8 px).
pub const MAX_PROFILE_STEPS: usize = 33;

/// Linear light of each 8-bit value for a camera with output gamma `gamma`, scaled to 0..255:
/// 255·(v/255)^gamma. Edges are located in linear light because a gamma-encoded edge is
/// lopsided and its gradient peak sits a fraction of a pixel inside the dark side.
pub fn linear_light_table(gamma: f64) -> [f64; 256] {
    std::array::from_fn(|v| 255.0 * (v as f64 / 255.0).powf(gamma))
}

/// Which way a profile's edge goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EdgePolarity {
    /// Dark at the start of the profile, bright at its end (known colours).
    Rising,
    /// Either way; the profile is flipped so that it rises (colours not known).
    Either,
}

/// Offset along `normal` (a unit vector) of the step edge crossed by the profile that starts at
/// `base + start·normal` and takes `steps` samples every [`PROFILE_STEP_PX`] (at most
/// [`MAX_PROFILE_STEPS`]), sampled in linear light through `linear`. The steepest rise, if it
/// climbs at least `min_rise` (linear levels per pixel), is placed by [`step_edge_offset`].
#[allow(clippy::too_many_arguments)]
pub fn profile_edge_offset(
    frame: &ImageView<'_, u8>,
    base: Vector2<f64>,
    normal: Vector2<f64>,
    start: f64,
    steps: usize,
    linear: &[f64; 256],
    polarity: EdgePolarity,
    min_rise: f64,
) -> Option<f64> {
    let steps = steps.min(MAX_PROFILE_STEPS);
    if steps < 5 {
        return None;
    }
    let mut profile = [0.0f64; MAX_PROFILE_STEPS];
    for (k, v) in profile.iter_mut().enumerate().take(steps) {
        let p = base + normal * (start + k as f64 * PROFILE_STEP_PX);
        *v = sample_bilinear_mapped(frame, p.x, p.y, |q| linear[q as usize]);
    }
    if polarity == EdgePolarity::Either && profile[steps - 1] < profile[0] {
        for v in profile.iter_mut().take(steps) {
            *v = -*v;
        }
    }
    // Central differences over one pixel; away from the ends so the neighbours exist.
    let rise = |k: usize| (profile[k + 1] - profile[k - 1]) / (2.0 * PROFILE_STEP_PX);
    let (peak, g) = (2..steps - 2)
        .map(|k| (k, rise(k)))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    if g < min_rise {
        return None;
    }
    step_edge_offset(&profile[..steps], peak, PROFILE_STEP_PX, start)
}

/// Sub-pixel position of a dark-to-bright edge in a profile sampled every `step` pixels from
/// `start`, around the sample `peak` of steepest rise.
///
/// The edge is placed where an ideal step would enclose the same area: with D and B the dark
/// and bright plateaus beside a window [a, b] around the peak, e = b − ∫ₐᵇ (I − D) ds / (B − D).
/// For pixels that integrate light over their area, this is unbiased for any symmetric blur,
/// where the gradient peak of an interpolated profile is off by up to half a pixel on sharp
/// edges. Needs a window of ±2 px and plateaus of 1 px; falls back to a parabola through the
/// gradient peak when the profile is too short.
pub fn step_edge_offset(profile: &[f64], peak: usize, step: f64, start: f64) -> Option<f64> {
    let m = (2.0 / step).round() as usize;
    let p = (1.0 / step).round() as usize;
    let at = |k: usize| start + k as f64 * step;
    if peak >= m + p && peak + m + p < profile.len() {
        let mean = |r: std::ops::RangeInclusive<usize>| {
            let n = (r.end() - r.start() + 1) as f64;
            profile[r].iter().sum::<f64>() / n
        };
        let (lo, hi) = (peak - m - p, peak + m + p);
        // The darkest and brightest samples within reach; a side whose profile turns back
        // beyond its extreme (by a tenth of the step) holds another edge: a thin bar or a
        // neighbour closer than the window. There the window ends at the extreme, which
        // stands for the plateau.
        let a = (lo..=peak).min_by(|&i, &j| profile[i].total_cmp(&profile[j]))?;
        let b = (peak..=hi).max_by(|&i, &j| profile[i].total_cmp(&profile[j]))?;
        let tol = 0.1 * (profile[b] - profile[a]);
        let (first, dark) = if profile[lo..a].iter().any(|&v| v > profile[a] + tol) {
            (a, profile[a])
        } else {
            (peak - m, mean(peak - m - p..=peak - m))
        };
        let (last, bright) = if profile[b + 1..=hi].iter().any(|&v| v < profile[b] - tol) {
            (b, profile[b])
        } else {
            (peak + m, mean(peak + m..=peak + m + p))
        };
        if bright - dark < 1.0 {
            return None;
        }
        let window = &profile[first..=last];
        let area: f64 = window
            .windows(2)
            .map(|w| 0.5 * (w[0] + w[1] - 2.0 * dark) * step)
            .sum();
        let e = at(last) - area / (bright - dark);
        return (e >= at(first) && e <= at(last)).then_some(e);
    }
    if peak == 0 || peak + 1 >= profile.len() {
        return None;
    }
    let g = |k: usize| profile[k + 1] - profile[k - 1];
    if peak < 2 || peak + 2 >= profile.len() {
        return Some(at(peak));
    }
    let (gm, g0, gp) = (g(peak - 1), g(peak), g(peak + 1));
    let denom = gm - 2.0 * g0 + gp;
    let frac = if denom < 0.0 {
        0.5 * (gm - gp) / denom
    } else {
        0.0
    };
    Some(at(peak) + frac.clamp(-0.5, 0.5) * step)
}

/// Sub-pixel straight edge from coarse corner `a` to `b` of a polygon that runs clockwise on
/// screen (its inside on the right of a→b): dark inside and bright outside, or the other way
/// round with `bright_inside`. Edge points are located along the edge's normal in linear light,
/// undistorted, and fitted as a line in normalised coordinates with one outlier pass, so that
/// straight marker edges stay straight under any lens distortion. Returns the line n·x = c,
/// |n| = 1; `None` for an edge shorter than 2 px or with fewer than 3 usable points. `points` is
/// a reused buffer.
pub fn fit_straight_edge(
    frame: &ImageView<'_, u8>,
    camera: &Camera,
    a: Vector2<f64>,
    b: Vector2<f64>,
    bright_inside: bool,
    linear: &[f64; 256],
    points: &mut Vec<Vector2<f64>>,
) -> Option<(Vector2<f64>, f64)> {
    let d = b - a;
    let len = d.norm();
    if len < 2.0 {
        return None;
    }
    let dir = d / len;
    // The profile runs from the dark side to the bright side: outward for a dark inside (the
    // outward normal of a clockwise polygon on screen is (d.y, −d.x)), inward otherwise.
    let outward = Vector2::new(dir.y, -dir.x);
    let normal = if bright_inside { -outward } else { outward };
    let samples = ((len / 2.0) as usize).clamp(6, 48);
    let reach = (3.5 + 0.03 * len).min(8.0);
    // reach ≤ 8 px gives at most 33 steps.
    let steps = (2.0 * reach / PROFILE_STEP_PX) as usize + 1;
    points.clear();
    for s in 0..samples {
        let t = 0.12 + 0.76 * (s as f64 + 0.5) / samples as f64;
        let base = a + d * t;
        let Some(off) = profile_edge_offset(
            frame,
            base,
            normal,
            -reach,
            steps,
            linear,
            EdgePolarity::Rising,
            2.0,
        ) else {
            continue;
        };
        let p = base + normal * off;
        if let Some(n) = camera.normalized_from_pixel(p) {
            points.push(n);
        }
    }
    let line = fit_line(points)?;
    // One outlier pass: drop points farther than max(0.5 px, 2.5 RMS) from the line.
    let f = camera.fx().min(camera.fy());
    let resid = |p: &Vector2<f64>, (n, c): (Vector2<f64>, f64)| (n.dot(p) - c).abs() * f;
    let rms =
        (points.iter().map(|p| resid(p, line).powi(2)).sum::<f64>() / points.len() as f64).sqrt();
    let limit = (2.5 * rms).max(0.5);
    points.retain(|p| resid(p, line) <= limit);
    fit_line(points)
}

/// Total-least-squares line through points: n·x = c with |n| = 1. Needs 3 points.
pub fn fit_line(points: &[Vector2<f64>]) -> Option<(Vector2<f64>, f64)> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let mean = points.iter().sum::<Vector2<f64>>() / n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let q = p - mean;
        sxx += q.x * q.x;
        sxy += q.x * q.y;
        syy += q.y * q.y;
    }
    // Direction = eigenvector of the larger eigenvalue; the normal is perpendicular to it.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let normal = Vector2::new(-theta.sin(), theta.cos());
    Some((normal, normal.dot(&mean)))
}

/// The corners of a polygon from its fitted sides: side k (a line n·x = c in normalised
/// coordinates) runs from corner k to corner k + 1, so corner k is where side k − 1 meets side
/// k. Each corner, in pixels, is passed to `emit(k, px)`; false as soon as two sides are
/// parallel or a corner lands farther than `tolerance(k)` pixels from its coarse position.
pub fn polygon_corners(
    lines: &[(Vector2<f64>, f64)],
    coarse: &[Vector2<f64>],
    camera: &Camera,
    tolerance: impl Fn(usize) -> f64,
    mut emit: impl FnMut(usize, Vector2<f64>),
) -> bool {
    let n = lines.len();
    for k in 0..n {
        let Some(p) = intersect_lines(lines[(k + n - 1) % n], lines[k]) else {
            return false;
        };
        let px = camera.pixel_from_normalized(p);
        if !(px.x.is_finite() && px.y.is_finite()) || (px - coarse[k]).norm() > tolerance(k) {
            return false;
        }
        emit(k, px);
    }
    true
}

/// Intersection of two lines n·x = c; `None` when they are parallel.
pub fn intersect_lines(l1: (Vector2<f64>, f64), l2: (Vector2<f64>, f64)) -> Option<Vector2<f64>> {
    let (n1, c1) = l1;
    let (n2, c2) = l2;
    Matrix2::new(n1.x, n1.y, n2.x, n2.y)
        .try_inverse()
        .map(|inv| inv * Vector2::new(c1, c2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_fit_is_exact_on_a_line() {
        let pts: Vec<_> = (0..5)
            .map(|i| Vector2::new(i as f64, 2.0 * i as f64 + 1.0))
            .collect();
        let (n, c) = fit_line(&pts).unwrap();
        assert!(pts.iter().all(|p| (n.dot(p) - c).abs() < 1e-12));
    }

    /// The edge that [`step_edge_offset`] places in the profile from −4 to 4 px (every 0.5 px)
    /// of pixels at integers with values `pixel`, linearly interpolated, about its steepest rise.
    fn located_edge(pixel: impl Fn(f64) -> f64) -> f64 {
        let start = -4.0;
        let profile: Vec<f64> = (0..17)
            .map(|k| {
                let s = start + k as f64 * 0.5;
                let (c0, f) = (s.floor(), s - s.floor());
                pixel(c0) * (1.0 - f) + pixel(c0 + 1.0) * f
            })
            .collect();
        let rise = |k: usize| profile[k + 1] - profile[k - 1];
        let peak = (1..16)
            .max_by(|&a, &b| rise(a).total_cmp(&rise(b)))
            .unwrap();
        step_edge_offset(&profile, peak, 0.5, start).unwrap()
    }

    #[test]
    fn edge_offset_is_exact_for_an_area_sampled_step() {
        // Pixels at integers integrate a step at e.
        for e in [0.0, 0.12, 0.37, 0.5, 0.81] {
            let got = located_edge(|c| 10.0 + 200.0 * (c + 0.5 - e).clamp(0.0, 1.0));
            assert!((got - e).abs() < 1e-9, "edge {e}: got {got}");
        }
    }

    #[test]
    fn edge_offset_is_exact_beside_a_thin_bar() {
        // The rising edge at e ends a dark bar 2.6 px wide, bright before it: a fixed window
        // (plateau 2–3 px from the edge) would take part of the bar's other edge for dark.
        for e in [0.0, 0.12, 0.37, 0.5, 0.81] {
            let cover = |a: f64, b: f64, c: f64| (b.min(c + 0.5) - a.max(c - 0.5)).max(0.0);
            let got = located_edge(|c| 210.0 - 200.0 * cover(e - 2.6, e, c));
            assert!((got - e).abs() < 1e-9, "edge {e}: got {got}");
        }
    }
}
