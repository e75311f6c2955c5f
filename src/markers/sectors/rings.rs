//! Acquisition's candidate centres from zone 1's fans (beyond paper 001): about the marker's
//! centre a ring of radius ρ in zone 1 (0.15 S < ρ < 0.30 S) crosses its eight fans, white and
//! black in turn: four cycles a turn. Sampled at 16 points, that ring's variation is all in the
//! fourth harmonic (a 4-periodic sequence of zero mean has no other), under any blur and any
//! turn; a ring on a photographed ground, a straight edge or a chessboard's corner (two cycles)
//! puts a small share there (2 of 15 on average for noise).
//!
//! [`ring_centres`] computes, at every pixel of a reduced frame and for a few radii, the
//! fourth harmonic's strength against the ring's range (its share, in [0, 1]) where the range
//! is enough, and returns its local maxima above a floor, best first. Unlike
//! the vote for the fans' edges ([`super::search::vote_centres`]), whose count of edge pixels a
//! textured ground outnumbers near a small marker, the share is a property of the ring alone.

use nalgebra::Vector2;

use super::search::{insert_best, is_local_max, Peak};
use crate::image::ImageView;

/// Samples on a ring.
const RING: usize = 16;

/// Parameters of [`ring_centres`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RingParams {
    /// Least share: |X₄|² / (32·range²) (1 for a square wave of four cycles, 0.5 for a
    /// sinusoid).
    pub min_share: f32,
    /// Least half range of the ring's samples, levels.
    pub min_amplitude: f32,
    /// Peaks kept at most.
    pub max_peaks: usize,
}

impl Default for RingParams {
    fn default() -> Self {
        Self {
            min_share: 0.3,
            min_amplitude: 12.0,
            max_peaks: 5,
        }
    }
}

/// Buffers of [`ring_centres`].
#[derive(Clone, Debug, Default)]
pub struct RingScratch {
    share: Vec<f32>,
    /// Per pixel, the radius whose share is `share`'s.
    radius: Vec<f32>,
    re: Vec<i16>,
    im: Vec<i16>,
    hi: Vec<u8>,
    lo: Vec<u8>,
}

/// The 16 sample offsets of a ring of radius `rho` (nearest pixels), counter-clockwise.
fn ring_offsets(rho: f64) -> [(isize, isize); RING] {
    std::array::from_fn(|n| {
        let a = n as f64 * std::f64::consts::TAU / RING as f64;
        (
            (rho * a.cos()).round() as isize,
            (-rho * a.sin()).round() as isize,
        )
    })
}

/// Candidate centres in `frame` for rings of the `radii` (pixels of `frame`), best first,
/// appended to `out` (not cleared; each peak's `votes` is its share, `directions` 0,
/// `ring_radius` its ring's) with their places and radii scaled by `scale` and the places
/// shifted by `shift` (from `frame` to the frame the caller searches). Rings are centred on
/// every `row_step`-th row only (2 halves the cost; a ring's share falls off slowly about
/// the marker's centre, so a peak is not lost, only placed a row less finely).
///
/// The share is measured against the ring's range rather than its variance (a square wave of
/// four cycles between two levels scores 1, a sinusoid 0.5, the samples of a noisy ground a few
/// hundredths): the range is a byte-wide maximum and minimum, and the harmonic's two sums fit
/// 16-bit lanes, so a row of rings is a few wide additions per sample.
pub fn ring_centres(
    frame: &ImageView<'_, u8>,
    radii: &[f64],
    params: &RingParams,
    scratch: &mut RingScratch,
    (scale, shift): (f64, f64),
    row_step: usize,
    out: &mut Vec<Peak>,
) {
    let row_step = row_step.max(1);
    let (w, h) = (frame.width(), frame.height());
    let RingScratch {
        share,
        radius,
        re,
        im,
        hi,
        lo,
    } = scratch;
    share.clear();
    share.resize(w * h, 0.0);
    radius.clear();
    radius.resize(w * h, 0.0);
    // |X₄| of four square cycles between two levels is √32 times their difference.
    let min_range = 2.0 * params.min_amplitude;
    for &rho in radii {
        let offsets = ring_offsets(rho);
        let m = offsets
            .iter()
            .map(|&(dx, dy)| dx.unsigned_abs().max(dy.unsigned_abs()))
            .max()
            .unwrap_or(0);
        if w <= 2 * m + 2 || h <= 2 * m + 2 {
            continue;
        }
        let n = w - 2 * m;
        re.resize(n, 0);
        im.resize(n, 0);
        hi.resize(n, 0);
        lo.resize(n, 0);
        for y in (m..h - m).filter(|y| y % row_step == 0) {
            re.fill(0);
            im.fill(0);
            hi.fill(0);
            lo.fill(u8::MAX);
            for (k, &(dx, dy)) in offsets.iter().enumerate() {
                let row = frame.row((y as isize + dy) as usize);
                let start = (m as isize + dx) as usize;
                let v = &row[start..start + n];
                // X₄ = Σ vₖ·e^(−iπk/2): k ≡ 0, 1, 2, 3 (mod 4) add to re, subtract from im,
                // subtract from re, add to im (|re|, |im| ≤ 8·255: 16-bit).
                match k % 4 {
                    0 => re.iter_mut().zip(v).for_each(|(t, &p)| *t += i16::from(p)),
                    1 => im.iter_mut().zip(v).for_each(|(t, &p)| *t -= i16::from(p)),
                    2 => re.iter_mut().zip(v).for_each(|(t, &p)| *t -= i16::from(p)),
                    _ => im.iter_mut().zip(v).for_each(|(t, &p)| *t += i16::from(p)),
                }
                hi.iter_mut().zip(v).for_each(|(t, &p)| *t = (*t).max(p));
                lo.iter_mut().zip(v).for_each(|(t, &p)| *t = (*t).min(p));
            }
            let out_row = &mut share[y * w + m..][..n];
            let radius_row = &mut radius[y * w + m..][..n];
            // Branch-free, so that it runs in vector lanes.
            let rho = rho as f32;
            for (((o, rr), (&a, &b)), (&h, &l)) in out_row
                .iter_mut()
                .zip(radius_row.iter_mut())
                .zip(re.iter().zip(im.iter()))
                .zip(hi.iter().zip(lo.iter()))
            {
                let range = f32::from(h - l);
                let (r, i) = (f32::from(a), f32::from(b));
                let v = (r * r + i * i) / (32.0 * range * range).max(1.0);
                let v = if range >= min_range { v } else { 0.0 };
                let better = v > *o;
                *o = if better { v } else { *o };
                *rr = if better { rho } else { *rr };
            }
        }
    }
    // Local maxima over 5×5 above the floor, best first.
    let first = out.len();
    for y in 2..h.saturating_sub(2) {
        for x in 2..w - 2 {
            let v = share[y * w + x];
            if v < params.min_share {
                continue;
            }
            if !is_local_max(share, w, x, y) {
                continue;
            }
            // The place: the share's centroid over the 3×3 (above the floor).
            let (mut sx, mut sy, mut s) = (0.0f64, 0.0f64, 0.0f64);
            for ny in y - 1..=y + 1 {
                for nx in x - 1..=x + 1 {
                    let u = f64::from((share[ny * w + nx] - params.min_share).max(0.0));
                    sx += u * nx as f64;
                    sy += u * ny as f64;
                    s += u;
                }
            }
            let at = if s > 0.0 {
                Vector2::new(sx / s, sy / s)
            } else {
                Vector2::new(x as f64, y as f64)
            };
            let peak = Peak {
                at: at * scale + Vector2::new(shift, shift),
                votes: f64::from(v),
                directions: 0,
                ring_radius: f64::from(radius[y * w + x]) * scale,
            };
            insert_best(out, first, peak, params.max_peaks);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::GrayImage;
    use crate::markers::sectors::SectorLayout;

    #[test]
    fn zone_one_is_four_cycles_a_turn_and_ground_is_not() {
        // A 40 px marker at (61.3, 47.6) turned 20°, beside a chessboard of 25 px squares, and
        // noise.
        let layout = SectorLayout { side_m: 1.0 };
        let (c, s) = (20f64.to_radians().cos(), 20f64.to_radians().sin());
        let mut seed = 7u32;
        let f = GrayImage::from_fn(200, 100, |x, y| {
            seed = seed.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let noise = (seed >> 27) as i32 - 16;
            let (dx, dy) = ((x as f64 - 61.3) / 40.0, (47.6 - y as f64) / 40.0);
            let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
            let base = if u.abs() < 0.5 && v.abs() < 0.5 {
                if layout.is_white(u, v) {
                    220
                } else {
                    30
                }
            } else if x >= 120 {
                if (x / 25 + y / 25) % 2 == 0 {
                    40
                } else {
                    200
                }
            } else {
                120
            };
            (base + noise).clamp(0, 255) as u8
        });
        let mut peaks = Vec::new();
        ring_centres(
            &f.view(),
            &[6.0, 9.0],
            &RingParams::default(),
            &mut RingScratch::default(),
            (1.0, 0.0),
            1,
            &mut peaks,
        );
        let best = peaks.first().expect("a peak");
        assert!(
            (best.at - Vector2::new(61.3, 47.6)).norm() < 1.5,
            "{:?}",
            best
        );
        assert!(best.votes > 0.5, "{}", best.votes);
        // Nothing on the corners of a chessboard of squares larger than the rings (a ring as
        // wide as its squares crosses four of them twice: four cycles too).
        assert!(peaks.iter().all(|p| p.at.x < 110.0), "{peaks:?}");
    }
}
