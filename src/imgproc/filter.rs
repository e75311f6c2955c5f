//! Separable smoothing filters with integer kernels and clamped borders.
//!
//! Paper 003 (section 5.2.2) smooths the enhanced night image with a 5×5 mean and then a 7×7
//! Gaussian; both are separable, so their composition is one separable 11-tap kernel, the
//! convolution of [1 1 1 1 1] and the binomial [1 6 15 20 15 6 1] (sum 320). Applying it once
//! costs one pass instead of two and rounds once instead of twice.

use crate::image::{GrayImage, ImageView};

/// Paper 003's 5×5 mean followed by its 7×7 Gaussian (binomial, σ ≈ 1.22), as one 11-tap kernel.
pub const MEAN5_GAUSS7: [u32; 11] = mean5_gauss7();

const fn mean5_gauss7() -> [u32; 11] {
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
        for (c, window) in src.windows(kernel.len()).enumerate() {
            dst[c + half] = window
                .iter()
                .zip(kernel)
                .map(|(&p, &wk)| wk * p as u32)
                .sum();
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
        for (d, &a) in out.row_mut(r).iter_mut().zip(acc.iter()) {
            *d = ((a + norm / 2) / norm).min(255) as u8;
        }
    }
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
