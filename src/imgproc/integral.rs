//! Summed-area tables (Crow 1984; Viola & Jones 2001).
//!
//! [`IntegralImage`] stores the whole table: (width + 1) × (height + 1) entries, entry (c, r)
//! the sum of all pixels with col < c and row < r, so any box sum is four lookups.
//! [`RowBand`] holds only the difference of two of its rows, I(·, r1) − I(·, r0), for a band
//! of rows that slides down the image: all that box sums over that band need, in two rows'
//! worth of memory instead of the frame's four bytes per pixel (a 1280×720 table is 3.7 MB,
//! written once and read twice by a threshold).

use crate::image::ImageView;

/// A summed-area table over a gray view, reusable across frames.
#[derive(Clone, Debug, Default)]
pub struct IntegralImage {
    width: usize,
    height: usize,
    sums: Vec<u32>,
}

impl IntegralImage {
    /// Recomputes the table for `view`, reusing the allocation. Entries wrap modulo 2³², and
    /// [`Self::box_sum`] subtracts with wrapping arithmetic, so every box of fewer than 16.8
    /// million pixels (255 · 2²⁴ < 2³²) sums exactly, whatever the image size.
    pub fn compute(&mut self, view: &ImageView<'_, u8>) {
        let (w, h) = (view.width(), view.height());
        self.width = w;
        self.height = h;
        // Every entry but the first row is written below, so the buffer is not cleared.
        let stride = w + 1;
        self.sums.resize(stride * (h + 1), 0);
        self.sums[..stride].fill(0);
        // Two rows at a time: their running sums are two independent serial chains in one loop;
        // then the row above is added to each (vectorised).
        fn add_above(row: &mut [u32], above: &[u32]) {
            for (d, &p) in row[1..].iter_mut().zip(&above[1..]) {
                *d = d.wrapping_add(p);
            }
        }
        let mut row = 0;
        while row < h {
            let (done, rest) = self.sums.split_at_mut((row + 1) * stride);
            let prev = &done[row * stride..];
            let (cur, next) = rest.split_at_mut(stride);
            cur[0] = 0;
            let a = view.row(row);
            if row + 1 < h {
                let next = &mut next[..stride];
                next[0] = 0;
                let b = view.row(row + 1);
                let (mut run_a, mut run_b) = (0u32, 0u32);
                for (((da, db), &pa), &pb) in
                    cur[1..].iter_mut().zip(next[1..].iter_mut()).zip(a).zip(b)
                {
                    run_a = run_a.wrapping_add(pa as u32);
                    run_b = run_b.wrapping_add(pb as u32);
                    *da = run_a;
                    *db = run_b;
                }
                add_above(cur, prev);
                add_above(next, cur);
                row += 2;
            } else {
                let mut run = 0u32;
                for (d, &p) in cur[1..].iter_mut().zip(a) {
                    run = run.wrapping_add(p as u32);
                    *d = run;
                }
                add_above(cur, prev);
                row += 1;
            }
        }
    }

    /// Width of the image the table was computed for.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height of the image the table was computed for.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Row `r` of the table (width + 1 entries): entry c is the sum over cols < c, rows < r.
    #[inline]
    pub fn row(&self, r: usize) -> &[u32] {
        let s = self.width + 1;
        &self.sums[r * s..(r + 1) * s]
    }

    /// Sum over cols [c0, c1) × rows [r0, r1); the bounds must satisfy c0 ≤ c1 ≤ width,
    /// r0 ≤ r1 ≤ height.
    #[inline]
    pub fn box_sum(&self, c0: usize, r0: usize, c1: usize, r1: usize) -> u32 {
        debug_assert!(c0 <= c1 && c1 <= self.width && r0 <= r1 && r1 <= self.height);
        let s = self.width + 1;
        let a = self.sums[r0 * s + c0];
        let b = self.sums[r0 * s + c1];
        let c = self.sums[r1 * s + c0];
        let d = self.sums[r1 * s + c1];
        d.wrapping_add(a).wrapping_sub(b).wrapping_sub(c)
    }
}

/// The integral image's row difference I(·, r1) − I(·, r0) for rows [r0, r1) of an image, slid
/// down it one band after another; reusable across frames.
#[derive(Clone, Debug, Default)]
pub struct RowBand {
    /// Per column, the sum over the band's rows.
    columns: Vec<u32>,
    /// `width + 1` entries: entry c is the sum over the band's rows and cols < c.
    sums: Vec<u32>,
    rows: (usize, usize),
}

impl RowBand {
    /// Empties the band (rows 0..0) for an image `width` wide.
    pub fn reset(&mut self, width: usize) {
        self.columns.clear();
        self.columns.resize(width, 0);
        self.sums.clear();
        self.sums.resize(width + 1, 0);
        self.rows = (0, 0);
    }

    /// Moves the band to rows [r0, r1) of `view`, whose width is the one given to
    /// [`Self::reset`]: rows that enter are added to the column sums and rows that leave are
    /// subtracted, so a band only moves down (r0 and r1 never less than before, r0 ≤ r1 ≤
    /// the view's height). Entries wrap modulo 2³² as the integral image's do, and a box of
    /// fewer than 16.8 million pixels sums exactly.
    #[inline(always)] // into the callers' AVX2 versions ([`crate::cpu`])
    pub fn slide(&mut self, view: &ImageView<'_, u8>, r0: usize, r1: usize) {
        let (old0, old1) = self.rows;
        assert!(
            old0 <= r0 && old1 <= r1 && r0 <= r1 && r1 <= view.height(),
            "a band slides down: rows {old0}..{old1} to {r0}..{r1}"
        );
        assert_eq!(view.width(), self.columns.len(), "the band's width");
        // Rows both left and entered (a jump past the old band) cancel: skip them. A row that
        // enters and one that leaves are taken in one pass over the columns.
        let (mut enter, enter_end) = (old1.max(r0), r1);
        let (mut leave, leave_end) = (old0, r0.min(old1));
        while enter < enter_end && leave < leave_end {
            let (pe, pl) = (view.row(enter), view.row(leave));
            for ((c, &pe), &pl) in self.columns.iter_mut().zip(pe).zip(pl) {
                *c = c.wrapping_add(u32::from(pe)).wrapping_sub(u32::from(pl));
            }
            enter += 1;
            leave += 1;
        }
        for r in enter..enter_end {
            for (c, &p) in self.columns.iter_mut().zip(view.row(r)) {
                *c = c.wrapping_add(u32::from(p));
            }
        }
        for r in leave..leave_end {
            for (c, &p) in self.columns.iter_mut().zip(view.row(r)) {
                *c = c.wrapping_sub(u32::from(p));
            }
        }
        self.rows = (r0, r1);
        prefix_sums(&self.columns, &mut self.sums);
    }

    /// The band's rows, [r0, r1).
    pub fn rows(&self) -> (usize, usize) {
        self.rows
    }

    /// `width + 1` entries: entry c is the sum over the band's rows of the pixels with col < c,
    /// so the sum over cols [c0, c1) is `sums[c1] − sums[c0]` (wrapping).
    #[inline]
    pub fn sums(&self) -> &[u32] {
        &self.sums
    }
}

/// sums[0] = 0 and sums[c + 1] = values[0] + … + values[c], wrapping; `sums` is one longer
/// than `values`. A running sum is one serial chain of adds; on x86-64 the SSE2 version sums
/// four values at a time inside a register (two shifted adds) and carries the total from one
/// four to the next: half the chain's length (BENCHMARKS.md, 2026-12-18 evening).
#[inline(always)]
pub fn prefix_sums(values: &[u32], sums: &mut [u32]) {
    assert_eq!(sums.len(), values.len() + 1, "one more sum than values");
    sums[0] = 0;
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE2 is part of every x86-64 CPU.
    let done = unsafe { prefix_sums_sse2(values, sums) };
    #[cfg(not(target_arch = "x86_64"))]
    let done = 0;
    let mut run = sums[done];
    for (s, &v) in sums[done + 1..].iter_mut().zip(&values[done..]) {
        run = run.wrapping_add(v);
        *s = run;
    }
}

/// [`prefix_sums`]' vector part: sums[1..=n] for the first n = 4⌊len/4⌋ values; returns n.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse2")]
fn prefix_sums_sse2(values: &[u32], sums: &mut [u32]) -> usize {
    use std::arch::x86_64::{
        __m128i, _mm_add_epi32, _mm_loadu_si128, _mm_setzero_si128, _mm_shuffle_epi32,
        _mm_slli_si128, _mm_storeu_si128,
    };
    let n = values.len() / 4 * 4;
    let mut carry = _mm_setzero_si128();
    for (four, dst) in values[..n]
        .chunks_exact(4)
        .zip(sums[1..=n].chunks_exact_mut(4))
    {
        // SAFETY: `four` and `dst` are four u32 each, the sixteen bytes read and written
        // (unaligned accesses).
        let mut x = unsafe { _mm_loadu_si128(four.as_ptr().cast::<__m128i>()) };
        x = _mm_add_epi32(x, _mm_slli_si128::<4>(x));
        x = _mm_add_epi32(x, _mm_slli_si128::<8>(x));
        x = _mm_add_epi32(x, carry);
        carry = _mm_shuffle_epi32::<0xFF>(x);
        // SAFETY: as above.
        unsafe { _mm_storeu_si128(dst.as_mut_ptr().cast::<__m128i>(), x) };
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::GrayImage;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn prefix_sums_are_the_running_sums(
            values in proptest::collection::vec(any::<u32>(), 0..40),
        ) {
            let mut sums = vec![7; values.len() + 1];
            prefix_sums(&values, &mut sums);
            let mut run = 0u32;
            prop_assert_eq!(sums[0], 0);
            for (k, &v) in values.iter().enumerate() {
                run = run.wrapping_add(v);
                prop_assert_eq!(sums[k + 1], run, "at {}", k);
            }
        }

        #[test]
        fn box_sums_match_brute_force(w in 1usize..12, h in 1usize..12, seed in 0u64..1000,
                                      a in 0usize..12, b in 0usize..12, c in 0usize..12, d in 0usize..12,
                                      w2 in 1usize..14, h2 in 1usize..14) {
            let mut rng = crate::random::SplitMix64::new(seed);
            let img = GrayImage::from_fn(w, h, |_, _| rng.below(256) as u8);
            // A warm table, left by a frame of another size, must not leak into this one.
            let mut ii = IntegralImage::default();
            ii.compute(&GrayImage::filled(w2, h2, 255).view());
            ii.compute(&img.view());
            let (c0, c1) = (a.min(b).min(w), a.max(b).min(w));
            let (r0, r1) = (c.min(d).min(h), c.max(d).min(h));
            let mut brute = 0u32;
            for r in r0..r1 { for col in c0..c1 { brute += img.get(col, r).unwrap() as u32; } }
            prop_assert_eq!(ii.box_sum(c0, r0, c1, r1), brute);
        }

        #[test]
        fn a_sliding_band_is_the_tables_row_difference(w in 1usize..12, h in 1usize..14,
                                                       seed in 0u64..1000, w2 in 1usize..14,
                                                       steps in proptest::collection::vec((0usize..4, 0usize..6), 1..12)) {
            let mut rng = crate::random::SplitMix64::new(seed);
            let img = GrayImage::from_fn(w, h, |_, _| rng.below(256) as u8);
            let mut ii = IntegralImage::default();
            ii.compute(&img.view());
            // Warm from an image of another width, then slid by random steps, jumps included.
            let mut band = RowBand::default();
            band.reset(w2);
            band.slide(&GrayImage::filled(w2, 2, 255).view(), 1, 2);
            band.reset(w);
            let (mut r0, mut r1) = (0, 0);
            for (grow, shrink) in steps {
                r1 = (r1 + grow).min(h);
                r0 = (r0 + shrink).min(r1);
                band.slide(&img.view(), r0, r1);
                prop_assert_eq!(band.rows(), (r0, r1));
                for c in 0..=w {
                    let want = ii.row(r1)[c].wrapping_sub(ii.row(r0)[c]);
                    prop_assert_eq!(band.sums()[c], want, "col {} rows {}..{}", c, r0, r1);
                }
            }
        }
    }
}
