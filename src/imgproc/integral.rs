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
    pub fn slide(&mut self, view: &ImageView<'_, u8>, r0: usize, r1: usize) {
        let (old0, old1) = self.rows;
        assert!(
            old0 <= r0 && old1 <= r1 && r0 <= r1 && r1 <= view.height(),
            "a band slides down: rows {old0}..{old1} to {r0}..{r1}"
        );
        assert_eq!(view.width(), self.columns.len(), "the band's width");
        // Rows both left and entered (a jump past the old band) cancel: skip them.
        for r in old1.max(r0)..r1 {
            for (c, &p) in self.columns.iter_mut().zip(view.row(r)) {
                *c = c.wrapping_add(u32::from(p));
            }
        }
        for r in old0..r0.min(old1) {
            for (c, &p) in self.columns.iter_mut().zip(view.row(r)) {
                *c = c.wrapping_sub(u32::from(p));
            }
        }
        self.rows = (r0, r1);
        // One chain: two chains over the row's halves, or four columns at a time with a carry,
        // were no faster in interleaved runs on the bench frame.
        let mut run = 0u32;
        for (s, &c) in self.sums[1..].iter_mut().zip(&self.columns) {
            run = run.wrapping_add(c);
            *s = run;
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::GrayImage;
    use proptest::prelude::*;

    proptest! {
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
