//! Sub-pixel edge location along a sampled intensity profile, shared by the families that
//! refine straight edges (`square`) and ellipse edges (`concentric`).

use nalgebra::Vector2;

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
        let dark = mean(peak - m - p..=peak - m);
        let bright = mean(peak + m..=peak + m + p);
        if bright - dark < 1.0 {
            return None;
        }
        let window = &profile[peak - m..=peak + m];
        let area: f64 = window
            .windows(2)
            .map(|w| 0.5 * (w[0] + w[1] - 2.0 * dark) * step)
            .sum();
        let e = at(peak + m) - area / (bright - dark);
        return (e >= at(peak - m) && e <= at(peak + m)).then_some(e);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edge_offset_is_exact_for_an_area_sampled_step() {
        // Pixels at integers integrate a step at e; the profile is their linear interpolation.
        for e in [0.0, 0.12, 0.37, 0.5, 0.81] {
            let pixel = |c: f64| 10.0 + 200.0 * (c + 0.5 - e).clamp(0.0, 1.0);
            let start = -4.0;
            let profile: Vec<f64> = (0..17)
                .map(|k| {
                    let s = start + k as f64 * 0.5;
                    let (c0, f) = (s.floor(), s - s.floor());
                    pixel(c0) * (1.0 - f) + pixel(c0 + 1.0) * f
                })
                .collect();
            let peak = (1..16)
                .max_by(|&a, &b| {
                    (profile[a + 1] - profile[a - 1]).total_cmp(&(profile[b + 1] - profile[b - 1]))
                })
                .unwrap();
            let got = step_edge_offset(&profile, peak, 0.5, start).unwrap();
            assert!((got - e).abs() < 1e-9, "edge {e}: got {got}");
        }
    }
}
