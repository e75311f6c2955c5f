//! Summed-area tables (Crow 1984; Viola & Jones 2001).
//!
//! `sums` has (width + 1) × (height + 1) entries: entry (c, r) is the sum of all pixels with
//! col < c and row < r, so any box sum is four lookups.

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
    }
}
