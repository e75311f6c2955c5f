//! RGB → gray conversions used by the papers.

use super::{GrayImage, ImageView, Rgb};

/// Gray as the plain mean of R, G and B, as paper 001 (sector marker) does.
pub fn gray_from_rgb_average(rgb: &ImageView<'_, Rgb>) -> GrayImage {
    let mut out = GrayImage::default();
    gray_from_rgb_average_into(rgb, &mut out);
    out
}

/// [`gray_from_rgb_average`] into a reused buffer.
pub fn gray_from_rgb_average_into(rgb: &ImageView<'_, Rgb>, out: &mut GrayImage) {
    out.resize(rgb.width(), rgb.height());
    for row in 0..rgb.height() {
        for (dst, px) in out.row_mut(row).iter_mut().zip(rgb.row(row)) {
            let sum = px[0] as u16 + px[1] as u16 + px[2] as u16;
            // Rounded division by 3; the sum is at most 765, so the result fits in a u8.
            *dst = ((sum + 1) / 3) as u8;
        }
    }
}

/// Gray as ITU-R BT.601 luma, Y = 0.299 R + 0.587 G + 0.114 B, as paper 003 (night helipad) does.
/// Integer weights 77/150/29 over 256 (sum 256), rounded.
pub fn gray_from_rgb_bt601(rgb: &ImageView<'_, Rgb>) -> GrayImage {
    let mut out = GrayImage::default();
    gray_from_rgb_bt601_into(rgb, &mut out);
    out
}

/// [`gray_from_rgb_bt601`] into a reused buffer.
pub fn gray_from_rgb_bt601_into(rgb: &ImageView<'_, Rgb>, out: &mut GrayImage) {
    out.resize(rgb.width(), rgb.height());
    for row in 0..rgb.height() {
        for (dst, px) in out.row_mut(row).iter_mut().zip(rgb.row(row)) {
            let y = 77 * px[0] as u32 + 150 * px[1] as u32 + 29 * px[2] as u32;
            *dst = ((y + 128) >> 8) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::RgbImage;

    #[test]
    fn average_and_luma_of_primaries() {
        let img = RgbImage::from_vec(
            4,
            1,
            vec![[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 255]],
        )
        .unwrap();
        let avg = gray_from_rgb_average(&img.view());
        assert_eq!(avg.as_slice(), &[85, 85, 85, 255]);
        let luma = gray_from_rgb_bt601(&img.view());
        // 0.299·255 = 76.2, 0.587·255 = 149.7, 0.114·255 = 29.1
        assert_eq!(luma.as_slice(), &[77, 149, 29, 255]);
    }

    #[test]
    fn conversion_respects_the_view_stride() {
        let img = RgbImage::from_fn(3, 2, |c, r| [(c * 30 + r) as u8; 3]);
        let roi = img.roi(1, 1, 2, 1).unwrap();
        assert_eq!(gray_from_rgb_average(&roi).as_slice(), &[31, 61]);
    }
}
