//! Separable smoothing filters with integer kernels and clamped borders.
//!
//! Paper 003 (section 5.2.2) smooths the enhanced night image with a 5×5 mean and then a 7×7
//! Gaussian; both are separable, so their composition is one separable 11-tap kernel, the
//! convolution of [1 1 1 1 1] and the binomial [1 6 15 20 15 6 1] (sum 320). Applying it once
//! costs one pass instead of two and rounds once instead of twice.

use crate::cpu::vectorised;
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

vectorised! {
    /// [`MEAN5_GAUSS7`] without run-time weights, in two halves whose sums fit their lanes.
    /// The 11-tap kernel is the 10-tap [`MEAN5_BINOMIAL5`] (sum 160) convolved with [1 1]:
    /// each column first gets the 10-tap kernel in 16-bit lanes (255 · 160 fits), its weights
    /// compile-time constants (eight lanes per instruction, where 32-bit multiplications are
    /// slow on baseline x86-64); each such row then gets the whole 11-tap kernel along the row
    /// as the 5-tap sum and then the binomial [1 6 15 20 15 6 1], each in one pass, over the
    /// row extended by five repeated border samples on each side; and each output row is the
    /// sum of two consecutive such rows, the column's remaining [1 1]. With repeated border
    /// rows and columns this is exactly [`separable_filter`] with [`MEAN5_GAUSS7`], and no row
    /// of the frame is stored. `tmp` and `out` are reused buffers. Compiled for AVX2 too
    /// ([`crate::cpu`]).
    pub fn mean5_gauss7(view: &ImageView<'_, u8>, tmp: &mut Vec<u32>, out: &mut GrayImage) {
        const HALF: usize = 5;
        const CHUNK: usize = 64;
        let (w, h) = (view.width(), view.height());
        out.resize(w, h);
        if w == 0 || h == 0 {
            return;
        }
        let pw = w + 2 * HALF;
        // Layout: two padded lines of work, then two rows of the row pass (the previous and this
        // one). Every entry is written before it is read: no clearing.
        tmp.resize(2 * pw + 2 * w, 0);
        let (line, rest) = tmp.split_at_mut(pw);
        let (line2, rest) = rest.split_at_mut(pw);
        let (mut previous, mut current) = rest.split_at_mut(w);
        // The row pass on a padded line of length n + 10 (`a`), its n values into `out`: the
        // 5-sum into `b`, then the binomial over it, its weights written as shifts and additions
        // (6 = 4 + 2, 15 = 16 − 1, 20 = 16 + 4). Each tap is its own slice, so both loops
        // vectorise (indexing one slice at i + k kept the bounds checks and the loop scalar).
        #[inline(always)]
        fn cascade(a: &[u32], b: &mut [u32], n: usize, out: &mut [u32]) {
            // b[i] = a[i] + … + a[i + 4], i < n + 6.
            let m = n + 6;
            let f: [&[u32]; 5] = std::array::from_fn(|k| &a[k..k + m]);
            for (i, d) in b[..m].iter_mut().enumerate() {
                *d = f[0][i] + f[1][i] + f[2][i] + f[3][i] + f[4][i];
            }
            let t: [&[u32]; 7] = std::array::from_fn(|k| &b[k..k + n]);
            for (i, d) in out[..n].iter_mut().enumerate() {
                let (x, y) = (t[0][i] + t[6][i], t[1][i] + t[5][i]);
                let (z, c) = (t[2][i] + t[4][i], t[3][i]);
                *d = x + (y << 2) + (y << 1) + (z << 4) - z + (c << 4) + (c << 2);
            }
        }
        const K: [u16; 10] = MEAN5_BINOMIAL5;
        // Row s of the column pass is the 10-tap kernel over frame rows s − 5 … s + 4 (clamped);
        // output row r is the sum of the row pass of rows r and r + 1.
        for s in 0..=h {
            let t: [&[u8]; 10] =
                std::array::from_fn(|j| view.row((s + j).saturating_sub(HALF).min(h - 1)));
            for c0 in (0..w).step_by(CHUNK) {
                let n = CHUNK.min(w - c0);
                // One symmetric pair of rows at a time over the chunk (vectorised).
                let mut v = [0u16; CHUNK];
                for j in 0..5 {
                    let (upper, lower) = (&t[j][c0..c0 + n], &t[9 - j][c0..c0 + n]);
                    for ((d, &a), &b) in v[..n].iter_mut().zip(upper).zip(lower) {
                        *d += K[j] * (u16::from(a) + u16::from(b));
                    }
                }
                for (d, &x) in line[HALF + c0..HALF + c0 + n].iter_mut().zip(&v[..n]) {
                    *d = u32::from(x);
                }
            }
            let (first, last) = (line[HALF], line[HALF + w - 1]);
            line[..HALF].fill(first);
            line[HALF + w..].fill(last);
            cascade(line, line2, w, current);
            if s > 0 {
                for ((d, &a), &b) in out.row_mut(s - 1).iter_mut().zip(&*previous).zip(&*current) {
                    *d = normalise(a + b);
                }
            }
            std::mem::swap(&mut previous, &mut current);
        }
    }
}

/// Paper 003's 5×5 mean convolved with the binomial [1 5 10 10 5 1]: [`MEAN5_GAUSS7`] is this
/// convolved with [1 1].
pub const MEAN5_BINOMIAL5: [u16; 10] = [1, 6, 16, 26, 31, 31, 26, 16, 6, 1];

/// The kernel's total weight in two dimensions, 320² = 2¹² · 25.
const NORM: u32 = 320 * 320;

/// A two-dimensional sum of [`MEAN5_GAUSS7`] over 8-bit pixels (at most 255 · 320²) divided by
/// 320² and rounded to nearest, as 8 bits: ⌊(s + 320²/2) / 2¹²⌋ / 25 (nested floor divisions
/// compose), the division by 25 of a number below 6,400 as a multiplication by ⌈2¹⁸/25⌉ and a
/// shift (exact there; tested for every value), so that the loop stays in 32-bit lanes.
#[inline(always)]
fn normalise(s: u32) -> u8 {
    let x = (s + NORM / 2) >> 12;
    // At most 255 for a sum of 8-bit pixels (255 · 320² gives x = 6,387).
    ((x * 10_486) >> 18) as u8
}
vectorised! {
    /// Half the size in each direction: each output pixel the rounded mean of a 2×2 block (an
    /// odd last row or column is left out). `tmp` holds one row of pair sums. Compiled for
    /// AVX2 too ([`crate::cpu`]).
    pub fn halve(view: &ImageView<'_, u8>, tmp: &mut Vec<u16>, out: &mut GrayImage) {
        let (w, h) = (view.width() / 2, view.height() / 2);
        out.resize(w, h);
        tmp.resize(2 * w, 0);
        let sums = &mut tmp[..2 * w];
        for r in 0..h {
            // The two rows' sums, then each pair of them (both vectorise).
            let (top, bottom) = (&view.row(2 * r)[..2 * w], &view.row(2 * r + 1)[..2 * w]);
            for ((s, &t), &b) in sums.iter_mut().zip(top).zip(bottom) {
                *s = u16::from(t) + u16::from(b);
            }
            for (d, pair) in out.row_mut(r).iter_mut().zip(sums.chunks_exact(2)) {
                *d = ((pair[0] + pair[1] + 2) >> 2) as u8;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halving_takes_the_rounded_mean_of_each_block() {
        let img = GrayImage::from_fn(5, 3, |c, r| (10 * c + 100 * r) as u8);
        let (mut out, mut tmp) = (GrayImage::default(), Vec::new());
        halve(&img.view(), &mut tmp, &mut out);
        assert_eq!((out.width(), out.height()), (2, 1));
        // (0 + 10 + 100 + 110) / 4 = 55, (20 + 30 + 120 + 130) / 4 = 75.
        assert_eq!(out.as_slice(), &[55, 75]);
        let odd = GrayImage::from_fn(2, 2, |c, r| [[0, 1], [1, 0]][r][c]);
        halve(&odd.view(), &mut tmp, &mut out);
        // 2 / 4 rounds to the nearest, up at one half.
        assert_eq!(out.as_slice(), &[1]);
        halve(&GrayImage::new(1, 7).view(), &mut tmp, &mut out);
        assert_eq!((out.width(), out.height()), (0, 3));
    }

    #[test]
    fn combined_kernel_is_the_convolution_of_mean5_and_gauss7() {
        assert_eq!(MEAN5_GAUSS7, [1, 7, 22, 42, 57, 62, 57, 42, 22, 7, 1]);
        assert_eq!(MEAN5_GAUSS7.iter().sum::<u32>(), 320);
        // The column pass's half: convolved with [1 1] it is the whole kernel, and 255 times
        // its sum fits 16 bits.
        for (k, &w) in MEAN5_GAUSS7.iter().enumerate() {
            let at = |i: usize| MEAN5_BINOMIAL5.get(i).map_or(0, |&x| u32::from(x));
            assert_eq!(w, at(k) + k.checked_sub(1).map_or(0, at), "{k}");
        }
        assert!(255 * MEAN5_BINOMIAL5.iter().map(|&x| u32::from(x)).sum::<u32>() <= 65_535);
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
        fn additions_only_version_equals_the_kernel(w in 1usize..150, h in 1usize..30, seed in 0u64..1000) {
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
