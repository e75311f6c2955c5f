//! Separable smoothing filters with integer kernels and clamped borders.
//!
//! Paper 003 (section 5.2.2) smooths the enhanced night image with a 5×5 mean and then a 7×7
//! Gaussian; both are separable, so their composition is one separable 11-tap kernel, the
//! convolution of [1 1 1 1 1] and the binomial [1 6 15 20 15 6 1] (sum 320). Applying it once
//! costs one pass instead of two and rounds once instead of twice.

use crate::image::{GrayImage, ImageView};

/// Paper 003's 5×5 mean followed by its 7×7 Gaussian (binomial, σ ≈ 1.22), as one 11-tap kernel.
pub const MEAN5_GAUSS7: [u32; 11] = mean5_gauss7_kernel();

const fn mean5_gauss7_kernel() -> [u32; 11] {
    let mean = [1u32; 5];
    let gauss = [1u32, 6, 15, 20, 15, 6, 1];
    let mut k = [0u32; 11];
    let mut i = 0;
    while i < 5 {
        let mut j = 0;
        while j < 7 {
            k[i + j] += mean[i] * gauss[j];
            j += 1;
        }
        i += 1;
    }
    k
}

/// Filters `view` with the separable kernel `kernel` (odd length, positive weights summing to
/// less than 4096, so that 255·sum² fits in u32) in both directions, normalising by the kernel's sum
/// squared and rounding to nearest; pixels beyond the border repeat the border pixel. `tmp`
/// and `out` are reused buffers.
pub fn separable_filter(
    view: &ImageView<'_, u8>,
    kernel: &[u32],
    tmp: &mut Vec<u32>,
    out: &mut GrayImage,
) {
    let (w, h) = (view.width(), view.height());
    out.resize(w, h);
    tmp.clear();
    // The frame's rows, then one accumulator row.
    tmp.resize(w * (h + 1), 0);
    let sum: u32 = kernel.iter().sum();
    if w == 0 || h == 0 || kernel.len().is_multiple_of(2) || sum == 0 || sum >= 4096 {
        return;
    }
    let half = kernel.len() / 2;
    let norm = sum * sum;
    let recip = (1u64 << 48).div_ceil(u64::from(norm));
    // Horizontal pass: clamped taps near the borders, direct ones inside.
    for r in 0..h {
        let src = view.row(r);
        let dst = &mut tmp[r * w..(r + 1) * w];
        let clamped = |c: usize| -> u32 {
            kernel
                .iter()
                .enumerate()
                .map(|(k, &wk)| wk * src[(c + k).saturating_sub(half).min(w - 1)] as u32)
                .sum()
        };
        if w <= 2 * half {
            for (c, d) in dst.iter_mut().enumerate() {
                *d = clamped(c);
            }
            continue;
        }
        for c in (0..half).chain(w - half..w) {
            dst[c] = clamped(c);
        }
        // Interior: one multiply-add per tap over the whole row (vectorised).
        let inner = &mut dst[half..w - half];
        inner.fill(0);
        for (k, &wk) in kernel.iter().enumerate() {
            for (d, &p) in inner.iter_mut().zip(&src[k..k + w - 2 * half]) {
                *d += wk * p as u32;
            }
        }
    }
    // Vertical pass over whole rows.
    let (rows, acc) = tmp.split_at_mut(w * h);
    for r in 0..h {
        acc.fill(0);
        for (k, &wk) in kernel.iter().enumerate() {
            let rr = (r + k).saturating_sub(half).min(h - 1);
            for (a, &s) in acc.iter_mut().zip(&rows[rr * w..(rr + 1) * w]) {
                *a += wk * s;
            }
        }
        // Rounded quotient as a multiply and a shift: with m = ⌈2⁴⁸/norm⌉, ⌊x·m / 2⁴⁸⌋ = ⌊x/norm⌋
        // exactly while x·norm < 2⁴⁸ (x ≤ 255·norm + norm/2 and norm < 2²⁴), and it vectorises
        // where a division by a run-time value does not.
        for (d, &a) in out.row_mut(r).iter_mut().zip(acc.iter()) {
            *d = ((u64::from(a + norm / 2) * recip) >> 48).min(255) as u8;
        }
    }
}

/// [`MEAN5_GAUSS7`] without run-time weights: each row is the 5-tap running sum and six passes
/// of the pair sum [1 1] (whose six-fold convolution is the binomial [1 6 15 20 15 6 1]) over
/// the row extended by five repeated border samples on each side, which equals the 11-tap kernel
/// with repeated borders; the columns get the kernel itself, its weights compile-time constants.
/// The same output as [`separable_filter`] with that kernel, at a fraction of its cost (integer
/// multiplications by run-time weights are slow on baseline x86-64). `tmp` and `out` are
/// reused buffers.
pub fn mean5_gauss7(view: &ImageView<'_, u8>, tmp: &mut Vec<u32>, out: &mut GrayImage) {
    const HALF: usize = 5;
    let (w, h) = (view.width(), view.height());
    out.resize(w, h);
    if w == 0 || h == 0 {
        return;
    }
    let pw = w + 2 * HALF;
    // Layout: the h rows of the horizontal result, then two padded rows of work. Every entry is
    // written before it is read: no clearing.
    tmp.resize(h * w + 2 * pw, 0);
    let (rows, work) = tmp.split_at_mut(h * w);
    let (line, line2) = work.split_at_mut(pw);
    // The cascade on a padded line of length n + 10 (`a`, overwritten), its n values into `out`.
    fn cascade(a: &mut [u32], b: &mut [u32], n: usize, out: &mut [u32]) {
        // Running 5-sum: b[i] = a[i] + … + a[i + 4], i < n + 6.
        let m = n + 6;
        for (i, d) in b[..m].iter_mut().enumerate() {
            *d = a[i] + a[i + 1] + a[i + 2] + a[i + 3] + a[i + 4];
        }
        // Six pair sums, each one shorter, between `b` and `a`; the last into `out`.
        let pair = |src: &[u32], dst: &mut [u32], len: usize| {
            for ((d, &x), &y) in dst[..len - 1]
                .iter_mut()
                .zip(&src[..len - 1])
                .zip(&src[1..len])
            {
                *d = x + y;
            }
        };
        let mut len = m;
        for pass in 0..5 {
            if pass % 2 == 0 {
                pair(b, a, len);
            } else {
                pair(a, b, len);
            }
            len -= 1;
        }
        // Five passes (odd count): the last result is in `a`.
        pair(a, out, len);
    }
    for r in 0..h {
        let src = view.row(r);
        // The row with five repeated border samples on each side.
        for (v, &p) in line[HALF..HALF + w].iter_mut().zip(src) {
            *v = u32::from(p);
        }
        line[..HALF].fill(u32::from(src[0]));
        line[HALF + w..].fill(u32::from(src[w - 1]));
        cascade(line, line2, w, &mut rows[r * w..(r + 1) * w]);
    }
    // Vertical: the kernel's six symmetric weights applied to the eleven rows around each output
    // row (the border rows repeated), one output row at a time, so that the eleven rows stay in
    // cache. (The cascade over whole rows in place made seven passes over the full buffer; with
    // the rounding below, 6.0 → 4.0 ms at 1280×1024.)
    const K: [u32; 11] = MEAN5_GAUSS7;
    for r in 0..h {
        let t: [&[u32]; 11] = std::array::from_fn(|k| {
            let row = (r + k).saturating_sub(HALF).min(h - 1);
            &rows[row * w..(row + 1) * w]
        });
        let dst = &mut out.row_mut(r)[..w];
        for c in 0..w {
            let s = K[0] * (t[0][c] + t[10][c])
                + K[1] * (t[1][c] + t[9][c])
                + K[2] * (t[2][c] + t[8][c])
                + K[3] * (t[3][c] + t[7][c])
                + K[4] * (t[4][c] + t[6][c])
                + K[5] * t[5][c];
            dst[c] = normalise(s);
        }
    }
}

/// The kernel's total weight in two dimensions, 320² = 2¹² · 25.
const NORM: u32 = 320 * 320;

/// A two-dimensional sum of [`MEAN5_GAUSS7`] over 8-bit pixels (at most 255 · 320²) divided by
/// 320² and rounded to nearest, as 8 bits: ⌊(s + 320²/2) / 2¹²⌋ / 25 (nested floor divisions
/// compose), the division by 25 of a number below 6,400 as a multiplication by ⌈2¹⁸/25⌉ and a
/// shift (exact there; tested for every value), so that the loop stays in 32-bit lanes.
#[inline]
fn normalise(s: u32) -> u8 {
    let x = (s + NORM / 2) >> 12;
    // At most 255 for a sum of 8-bit pixels (255 · 320² gives x = 6,387).
    ((x * 10_486) >> 18) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn combined_kernel_is_the_convolution_of_mean5_and_gauss7() {
        assert_eq!(MEAN5_GAUSS7, [1, 7, 22, 42, 57, 62, 57, 42, 22, 7, 1]);
        assert_eq!(MEAN5_GAUSS7.iter().sum::<u32>(), 320);
    }

    #[test]
    fn normalisation_is_the_rounded_division_by_the_kernels_weight() {
        for s in 0..=255 * NORM {
            let exact = (u64::from(s) + u64::from(NORM) / 2) / u64::from(NORM);
            assert_eq!(u64::from(normalise(s)), exact, "{s}");
        }
    }

    #[test]
    fn flat_images_stay_flat_and_an_impulse_spreads_as_the_kernel() {
        let flat = GrayImage::filled(20, 15, 77);
        let (mut tmp, mut out) = (Vec::new(), GrayImage::default());
        separable_filter(&flat.view(), &MEAN5_GAUSS7, &mut tmp, &mut out);
        assert!(out.as_slice().iter().all(|&v| v == 77));
        let mut img = GrayImage::filled(21, 21, 0);
        img.set(10, 10, 255);
        separable_filter(&img.view(), &[1, 2, 1], &mut tmp, &mut out);
        // 255·(2·2)/16 at the centre, 255·(1·2)/16 beside it, 255/16 diagonally.
        assert_eq!(out.get(10, 10), Some(64));
        assert_eq!(out.get(11, 10), Some(32));
        assert_eq!(out.get(11, 11), Some(16));
        assert_eq!(out.get(13, 10), Some(0));
    }

    proptest::proptest! {
        #[test]
        fn additions_only_version_equals_the_kernel(w in 1usize..40, h in 1usize..30, seed in 0u64..1000) {
            let mut rng = crate::random::SplitMix64::new(seed);
            let img = GrayImage::from_fn(w, h, |_, _| rng.below(256) as u8);
            let (mut tmp, mut tmp2) = (Vec::new(), Vec::new());
            let (mut a, mut b) = (GrayImage::default(), GrayImage::default());
            separable_filter(&img.view(), &MEAN5_GAUSS7, &mut tmp, &mut a);
            mean5_gauss7(&img.view(), &mut tmp2, &mut b);
            proptest::prop_assert_eq!(a.as_slice(), b.as_slice());
        }
    }

    #[test]
    fn borders_repeat_and_tiny_images_do_not_panic() {
        let img = GrayImage::from_fn(3, 2, |c, _| (c * 100) as u8);
        let (mut tmp, mut out) = (Vec::new(), GrayImage::default());
        separable_filter(&img.view(), &MEAN5_GAUSS7, &mut tmp, &mut out);
        assert_eq!((out.width(), out.height()), (3, 2));
        assert!(out.get(0, 0) < out.get(2, 0));
        separable_filter(
            &GrayImage::default().view(),
            &MEAN5_GAUSS7,
            &mut tmp,
            &mut out,
        );
        assert_eq!(out.width(), 0);
    }
}
