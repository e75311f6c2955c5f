//! Low-light enhancement of paper 003 (section 4, eq. 8–10): the dark frame is inverted, the
//! inverted image treated as a hazy one, and the haze removed with a transmission that mirrors
//! the inverted luminance about k instead of the dark channel prior's patch minima.
//!
//! With I the gray level, I_inv = 255 − I, A the atmospheric light (the brightest inverted
//! pixel, i.e. 255 − the darkest pixel of the frame), the transmission
//! t = max(2k − I_inv / A, t0) (eq. 9–10), the haze-free inverted image
//! J = (I_inv − A) / t + A (eq. 6 of the dark channel prior, whose "+ A" the paper's eq. 10
//! leaves out: without it every value would be negative) and the output 255 − J, clamped to
//! 0..255. Written out, out = I_min + (I − I_min) / t: the darkest pixel stays, everything
//! brighter is stretched, dark pixels the most (t is small where I_inv is close to A).
//!
//! Since the output depends only on the pixel and one global value (A), a 256-entry table
//! computed once per frame gives exactly the per-pixel formula ([`enhance_reference`] is that
//! formula, kept for the test that proves it).

use crate::image::{GrayImage, ImageView};

/// Parameters of the enhancement.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnhanceParams {
    /// Mirror constant of the transmission (paper: 0.52).
    pub k: f64,
    /// Lower bound of the transmission (the dark channel prior's usual 0.1).
    pub t0: f64,
}

impl Default for EnhanceParams {
    fn default() -> Self {
        Self { k: 0.52, t0: 0.1 }
    }
}

/// The enhanced value of gray level `v` in a frame whose atmospheric light is `a` (1..=255),
/// before rounding.
fn enhanced(v: u8, a: f64, p: &EnhanceParams) -> f64 {
    let inv = 255.0 - v as f64;
    let t = (2.0 * p.k - inv / a).max(p.t0);
    let j = (inv - a) / t + a;
    (255.0 - j).clamp(0.0, 255.0)
}

/// Atmospheric light of a frame: its brightest inverted pixel, at least 1 (a frame of pure
/// white would otherwise divide by zero).
pub fn atmospheric_light(view: &ImageView<'_, u8>) -> f64 {
    let darkest = (0..view.height())
        .map(|r| view.row(r).iter().copied().min().unwrap_or(255))
        .min()
        .unwrap_or(255);
    (255.0 - darkest as f64).max(1.0)
}

/// The per-pixel formula, evaluated for every pixel (the definition [`enhance`] must match).
pub fn enhance_reference(view: &ImageView<'_, u8>, params: &EnhanceParams, out: &mut GrayImage) {
    let a = atmospheric_light(view);
    out.resize(view.width(), view.height());
    for r in 0..view.height() {
        for (d, &v) in out.row_mut(r).iter_mut().zip(view.row(r)) {
            *d = enhanced(v, a, params).round() as u8;
        }
    }
}

/// The enhancement through a 256-entry table built from the frame's atmospheric light; the same
/// output as [`enhance_reference`]. Returns the atmospheric light.
pub fn enhance(view: &ImageView<'_, u8>, params: &EnhanceParams, out: &mut GrayImage) -> f64 {
    let a = atmospheric_light(view);
    let lut: [u8; 256] = std::array::from_fn(|v| enhanced(v as u8, a, params).round() as u8);
    out.resize(view.width(), view.height());
    for r in 0..view.height() {
        for (d, &v) in out.row_mut(r).iter_mut().zip(view.row(r)) {
            *d = lut[v as usize];
        }
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_darkest_pixel_stays_and_dark_levels_are_stretched() {
        let img = GrayImage::from_fn(16, 16, |c, r| (5 + c + 2 * r) as u8);
        let mut out = GrayImage::default();
        let a = enhance(&img.view(), &EnhanceParams::default(), &mut out);
        assert_eq!(a, 250.0);
        assert_eq!(out.get(0, 0), Some(5));
        // One level above the darkest: t = 2·0.52 − 249/250 ≈ 0.044 → t0 = 0.1, gain 10.
        assert_eq!(out.get(1, 0), Some(15));
        // Monotonic.
        let row: Vec<u8> = (0..16).map(|c| out.get(c, 15).unwrap()).collect();
        assert!(row.windows(2).all(|w| w[0] <= w[1]), "{row:?}");
        // A bright pixel is nearly unchanged: t ≈ 1.04 for v = 255.
        let bright = GrayImage::from_fn(2, 1, |c, _| if c == 0 { 0 } else { 255 });
        enhance(&bright.view(), &EnhanceParams::default(), &mut out);
        assert_eq!(out.get(1, 0), Some(245));
    }

    proptest! {
        #[test]
        fn table_matches_the_per_pixel_formula(
            pixels in proptest::collection::vec(any::<u8>(), 1..200),
            k in 0.3f64..0.8,
            t0 in 0.01f64..0.5,
        ) {
            let img = GrayImage::from_vec(pixels.len(), 1, pixels).unwrap();
            let p = EnhanceParams { k, t0 };
            let (mut a, mut b) = (GrayImage::default(), GrayImage::default());
            enhance(&img.view(), &p, &mut a);
            enhance_reference(&img.view(), &p, &mut b);
            prop_assert_eq!(a.as_slice(), b.as_slice());
        }
    }
}
