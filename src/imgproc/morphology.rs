//! Binary morphology with square structuring elements.

use crate::image::{GrayImage, ImageView};

/// Erodes the foreground (non-zero) of a binary view with a (2·radius+1)² square: a pixel stays
/// 255 only when every pixel of the square around it (clipped at the border) is non-zero.
/// Separable: a row pass into `tmp`, then a column pass into `out` (both reused buffers), each a
/// running minimum of shifted rows, which the compiler vectorises.
pub fn erode_square(
    view: &ImageView<'_, u8>,
    radius: usize,
    tmp: &mut GrayImage,
    out: &mut GrayImage,
) {
    let (w, h) = (view.width(), view.height());
    tmp.resize(w, h);
    out.resize(w, h);
    if w == 0 || h == 0 {
        return;
    }
    for row in 0..h {
        let src = view.row(row);
        let dst = tmp.row_mut(row);
        for (d, &p) in dst.iter_mut().zip(src) {
            *d = if p != 0 { 255 } else { 0 };
        }
        for shift in 1..=radius.min(w - 1) {
            // dst[c] = min(dst[c], src[c + shift]) and min(dst[c], src[c − shift]).
            for (d, &p) in dst[..w - shift].iter_mut().zip(&src[shift..]) {
                if p == 0 {
                    *d = 0;
                }
            }
            for (d, &p) in dst[shift..].iter_mut().zip(&src[..w - shift]) {
                if p == 0 {
                    *d = 0;
                }
            }
        }
    }
    for row in 0..h {
        let r0 = row.saturating_sub(radius);
        let r1 = (row + radius).min(h - 1);
        let dst = out.row_mut(row);
        dst.copy_from_slice(tmp.row(row));
        for r in r0..=r1 {
            if r == row {
                continue;
            }
            for (d, &p) in dst.iter_mut().zip(tmp.row(r)) {
                *d = (*d).min(p);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::Image;

    fn brute(img: &GrayImage, r: usize) -> GrayImage {
        let (w, h) = (img.width() as i64, img.height() as i64);
        Image::from_fn(img.width(), img.height(), |c, rr| {
            let r = r as i64;
            let all = (-r..=r).all(|dy| {
                (-r..=r).all(|dx| {
                    let (x, y) = (c as i64 + dx, rr as i64 + dy);
                    x < 0 || y < 0 || x >= w || y >= h || img.view().at(x as usize, y as usize) != 0
                })
            });
            if all {
                255
            } else {
                0
            }
        })
    }

    #[test]
    fn matches_the_brute_force_erosion() {
        let mut rng = crate::random::SplitMix64::new(3);
        let img = Image::from_fn(37, 23, |_, _| if rng.uniform() < 0.85 { 255 } else { 0 });
        let (mut tmp, mut out) = (GrayImage::new(0, 0), GrayImage::new(0, 0));
        for r in 0..4 {
            erode_square(&img.view(), r, &mut tmp, &mut out);
            assert_eq!(out, brute(&img, r), "radius {r}");
        }
    }
}
