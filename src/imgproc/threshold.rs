//! Thresholds: adaptive local mean and ratio to it (box sums from the integral image's rows,
//! slid down the frame as a [`RowBand`]) and Otsu's global threshold.

use super::integral::RowBand;
use crate::cpu::vectorised;
use crate::image::{GrayImage, ImageView};

/// Parameters of [`adaptive_threshold_mean`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdaptiveThresholdParams {
    /// Side of the square window in pixels; forced odd and at least 3.
    pub window_px: usize,
    /// A pixel is dark when it is more than this many gray levels below its window's mean.
    pub offset: f64,
}

vectorised! {
    /// Marks dark pixels: out(c, r) = 255 where in(c, r) < mean(window around (c, r)) −
    /// offset, else 0. The window is clipped at the image border (the mean is over the pixels
    /// inside). `band` and `out` are reused buffers. Compiled for AVX2 too ([`crate::cpu`]).
    pub fn adaptive_threshold_mean(
        view: &ImageView<'_, u8>,
        params: &AdaptiveThresholdParams,
        band: &mut RowBand,
        out: &mut GrayImage,
    ) {
        adaptive_threshold::<false>(view, params, band, out);
    }
}

vectorised! {
    /// Marks bright pixels: out(c, r) = 255 where in(c, r) > mean(window around (c, r)) +
    /// offset, else 0 (the polarity of a bright pattern on a dark ground, like the helipad).
    /// Compiled for AVX2 too ([`crate::cpu`]).
    pub fn adaptive_threshold_mean_bright(
        view: &ImageView<'_, u8>,
        params: &AdaptiveThresholdParams,
        band: &mut RowBand,
        out: &mut GrayImage,
    ) {
        adaptive_threshold::<true>(view, params, band, out);
    }
}

#[inline(always)]
fn adaptive_threshold<const BRIGHT: bool>(
    view: &ImageView<'_, u8>,
    params: &AdaptiveThresholdParams,
    band: &mut RowBand,
    out: &mut GrayImage,
) {
    let (w, h) = (view.width(), view.height());
    out.resize(w, h);
    if w == 0 || h == 0 {
        return;
    }
    band.reset(w);
    let half = (params.window_px.max(3) | 1) / 2;
    let side = 2 * half + 1;
    let offset = params.offset;
    // Columns whose window is not clipped by the left or right border.
    let interior = if w > 2 * half { half..w - half } else { 0..0 };
    for row in 0..h {
        let r0 = row.saturating_sub(half);
        let r1 = (row + half + 1).min(h);
        let src = view.row(row);
        let dst = out.row_mut(row);
        band.slide(view, r0, r1);
        let sums = band.sums();
        let rows = (r1 - r0) as f64;
        // p < sum/n − offset  ⟺  (p + offset)·n < sum: no division per pixel.
        let mark = |p: u8, n: f64, sum: f64| {
            let p = p as f64;
            let marked = if BRIGHT {
                (p - offset) * n > sum
            } else {
                (p + offset) * n < sum
            };
            if marked {
                255
            } else {
                0
            }
        };
        let clipped = |col: usize| {
            let c0 = col.saturating_sub(half);
            let c1 = (col + half + 1).min(w);
            let sum = sums[c1].wrapping_sub(sums[c0]) as f64;
            mark(src[col], (c1 - c0) as f64 * rows, sum)
        };
        // Inside, the window holds n = side·rows pixels and the test is on integers:
        // p·n − sum > offset·n (bright; sum − p·n for dark) ⟺ p·n − sum > ⌊offset·n⌋, in i32
        // whenever (255 + |offset| + 1)·n < 2³¹ (any window of this side under ~2800 px).
        let n = side * (r1 - r0);
        let floor = (offset * n as f64).floor();
        let fits = offset.is_finite() && (256.0 + offset.abs()) * (n as f64) < 2_147_483_648.0;
        if !fits || interior.is_empty() {
            for (col, d) in dst.iter_mut().enumerate() {
                *d = clipped(col);
            }
            continue;
        }
        // The clipped columns beside the interior (the first band sum is zero, the last is
        // the band's total).
        let left = interior.start;
        for (col, (d, &p)) in dst[..left].iter_mut().zip(&src[..left]).enumerate() {
            let c1 = col + half + 1;
            *d = mark(p, c1 as f64 * rows, sums[c1] as f64);
        }
        let total = sums[w];
        for col in interior.end..w {
            let c0 = col - half;
            let sum = total.wrapping_sub(sums[c0]) as f64;
            dst[col] = mark(src[col], (w - c0) as f64 * rows, sum);
        }
        let (n, floor) = (n as i32, floor as i32);
        let m = interior.len();
        let (sl, sr) = (&sums[..m], &sums[side..side + m]);
        let (src, dst) = (&src[interior.clone()], &mut dst[interior.clone()]);
        for k in 0..m {
            let sum = sr[k].wrapping_sub(sl[k]) as i32;
            let pn = i32::from(src[k]) * n;
            let d = if BRIGHT { pn - sum } else { sum - pn };
            dst[k] = if d > floor { 255 } else { 0 };
        }
    }
}

/// Marks pixels bright against their surroundings: out(c, r) = 255 where in(c, r) > `ratio` ×
/// mean(window around (c, r)) and in(c, r) > `floor`, else 0. A ratio, not an offset: under a
/// lamp's fall-off at night a print and the ground round it dim together. The window (side
/// `window_px`, forced odd and at least 3) is clipped at the border; `band` and `out` are reused.
pub fn ratio_threshold_bright(
    view: &ImageView<'_, u8>,
    window_px: usize,
    ratio: f64,
    floor: u8,
    band: &mut RowBand,
    out: &mut GrayImage,
) {
    let (w, h) = (view.width(), view.height());
    out.resize(w, h);
    if w == 0 || h == 0 {
        return;
    }
    band.reset(w);
    let half = (window_px.max(3) | 1) / 2;
    let ratio = ratio as f32;
    for row in 0..h {
        let r0 = row.saturating_sub(half);
        let r1 = (row + half + 1).min(h);
        band.slide(view, r0, r1);
        let sums = band.sums();
        let rows = (r1 - r0) as f32;
        for (col, (d, &p)) in out.row_mut(row).iter_mut().zip(view.row(row)).enumerate() {
            let c0 = col.saturating_sub(half);
            let c1 = (col + half + 1).min(w);
            // p > ratio · sum / n  ⟺  p · n > ratio · sum.
            let sum = sums[c1].wrapping_sub(sums[c0]) as f32;
            let n = (c1 - c0) as f32 * rows;
            *d = if p > floor && f32::from(p) * n > ratio * sum {
                255
            } else {
                0
            };
        }
    }
}

/// Otsu's threshold (Otsu 1979): the level t maximising the between-class variance of
/// {p ≤ t} and {p > t}. Returns 0 for an empty or constant view.
pub fn otsu_threshold(view: &ImageView<'_, u8>) -> u8 {
    let mut hist = [0u64; 256];
    histogram(view, &mut hist);
    otsu_of_histogram(&hist, 0)
}

/// The brightness histogram of `view` into `hist` (cleared first).
pub fn histogram(view: &ImageView<'_, u8>, hist: &mut [u64; 256]) {
    hist.fill(0);
    for row in 0..view.height() {
        for &p in view.row(row) {
            hist[p as usize] += 1;
        }
    }
}

/// Otsu's threshold of the levels `from` and above of a histogram (0 for all of it): the level
/// t ≥ `from` maximising the between-class variance of {from ≤ p ≤ t} and {p > t}; `from` when
/// those levels hold no pixels or one level only.
pub fn otsu_of_histogram(hist: &[u64; 256], from: u8) -> u8 {
    let levels = &hist[from as usize..];
    let total: u64 = levels.iter().sum();
    if total == 0 {
        return from;
    }
    let sum_all: f64 = levels
        .iter()
        .enumerate()
        .map(|(i, &n)| i as f64 * n as f64)
        .sum();
    let (mut w0, mut sum0) = (0.0, 0.0);
    let (mut best, mut best_t) = (-1.0, 0usize);
    for (t, &n) in levels.iter().enumerate() {
        w0 += n as f64;
        sum0 += t as f64 * n as f64;
        let w1 = total as f64 - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let m0 = sum0 / w0;
        let m1 = (sum_all - sum0) / w1;
        let between = w0 * w1 * (m0 - m1) * (m0 - m1);
        if between > best {
            best = between;
            best_t = t;
        }
    }
    (from as usize + best_t) as u8
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn dark_square_on_bright_ground() {
        let img = GrayImage::from_fn(9, 9, |c, r| {
            if (3..6).contains(&c) && (3..6).contains(&r) {
                20
            } else {
                200
            }
        });
        let mut ii = RowBand::default();
        let mut out = GrayImage::default();
        let p = AdaptiveThresholdParams {
            window_px: 7,
            offset: 10.0,
        };
        adaptive_threshold_mean(&img.view(), &p, &mut ii, &mut out);
        for r in 0..9 {
            for c in 0..9 {
                let dark = (3..6).contains(&c) && (3..6).contains(&r);
                assert_eq!(out.get(c, r).unwrap() == 255, dark, "({c},{r})");
            }
        }
    }

    #[test]
    fn ratio_threshold_follows_the_light() {
        // The same print (a bright square on ground a third as bright) under light falling
        // from 1 on the left to 0.3 on the right: a level threshold keeps only the lit side,
        // the ratio both.
        let img = GrayImage::from_fn(80, 20, |c, r| {
            let light = 1.0 - 0.7 * c as f64 / 79.0;
            let print = (8..14).contains(&r) && ((10..16).contains(&c) || (60..66).contains(&c));
            ((if print { 200.0 } else { 60.0 }) * light) as u8
        });
        let (mut band, mut out) = (RowBand::default(), GrayImage::new(0, 0));
        ratio_threshold_bright(&img.view(), 15, 1.4, 10, &mut band, &mut out);
        for (c, r) in [(12, 10), (62, 10)] {
            assert_eq!(out.view().at(c, r), 255, "print at ({c}, {r})");
        }
        for (c, r) in [(30, 10), (75, 3), (2, 2)] {
            assert_eq!(out.view().at(c, r), 0, "ground at ({c}, {r})");
        }
    }

    #[test]
    fn otsu_above_a_level_splits_the_brighter_class() {
        // Dark ground (20), mid stone (110) and a white print (220): the whole histogram
        // splits dark from the rest; above that cut, stone from print.
        let mut hist = [0u64; 256];
        hist[20] = 5000;
        hist[110] = 3000;
        hist[220] = 400;
        let t = otsu_of_histogram(&hist, 0);
        assert!((20..110).contains(&t), "{t}");
        let t2 = otsu_of_histogram(&hist, t + 1);
        assert!((110..220).contains(&t2), "{t2}");
        assert_eq!(otsu_of_histogram(&[0; 256], 7), 7);
    }

    #[test]
    fn otsu_splits_two_levels() {
        let img = GrayImage::from_fn(10, 10, |c, _| if c < 5 { 40 } else { 180 });
        let t = otsu_threshold(&img.view());
        assert!((40..180).contains(&t));
    }

    proptest! {
        #[test]
        fn adaptive_matches_brute_force_box_mean(
            w in 1usize..40,
            h in 1usize..12,
            seed in 0u64..500,
            win in 3usize..16,
            offset in prop_oneof![Just(5.0), -8.0f64..8.0, (-16i32..16).prop_map(|k| k as f64 / 2.0)],
        ) {
            let mut rng = crate::random::SplitMix64::new(seed);
            // Small level ranges as well, so that pixels fall on the threshold exactly.
            let levels = [2, 5, 256][(seed % 3) as usize];
            let img = GrayImage::from_fn(w, h, |_, _| (rng.below(levels) * (255 / (levels - 1))) as u8);
            let p = AdaptiveThresholdParams { window_px: win, offset };
            let mut ii = RowBand::default();
            let mut out = GrayImage::default();
            let mut bright = GrayImage::default();
            adaptive_threshold_mean(&img.view(), &p, &mut ii, &mut out);
            adaptive_threshold_mean_bright(&img.view(), &p, &mut ii, &mut bright);
            let half = (win | 1) / 2;
            for r in 0..h {
                for c in 0..w {
                    let (mut s, mut n) = (0.0, 0.0);
                    for rr in r.saturating_sub(half)..(r + half + 1).min(h) {
                        for cc in c.saturating_sub(half)..(c + half + 1).min(w) {
                            s += img.get(cc, rr).unwrap() as f64;
                            n += 1.0;
                        }
                    }
                    let v = img.get(c, r).unwrap() as f64;
                    // The definition without division: (v + offset)·n < s, (v − offset)·n > s.
                    prop_assert_eq!(out.get(c, r).unwrap() == 255, (v + offset) * n < s, "dark ({}, {})", c, r);
                    prop_assert_eq!(bright.get(c, r).unwrap() == 255, (v - offset) * n > s, "bright ({}, {})", c, r);
                }
            }
        }
    }
}
