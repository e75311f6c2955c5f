//! Binary morphology with square structuring elements.

use crate::image::{GrayImage, ImageView};

/// Erodes the foreground (non-zero) of a binary view with a (2·radius+1)² square: a pixel stays
/// 255 only when every pixel of the square around it (clipped at the border) is non-zero.
/// Separable: a row pass into `tmp`, then a column pass into `out` (both reused buffers).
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
        // Distance to the last zero on the left; a pixel survives when no zero lies within
        // `radius` on either side.
        let mut since_zero = usize::MAX / 2;
        for col in 0..w {
            since_zero = if src[col] == 0 { 0 } else { since_zero + 1 };
            dst[col] = if since_zero > radius { 255 } else { 0 };
        }
        let mut since_zero = usize::MAX / 2;
        for col in (0..w).rev() {
            since_zero = if src[col] == 0 { 0 } else { since_zero + 1 };
            if since_zero <= radius {
                dst[col] = 0;
            }
        }
    }
    // Column pass: count, per column, the distance to the last zero above, then below.
    let mut since_zero = vec![usize::MAX / 2; w];
    for row in 0..h {
        let src = tmp.row(row);
        let dst = out.row_mut(row);
        for ((s, &p), d) in since_zero.iter_mut().zip(src).zip(dst.iter_mut()) {
            *s = if p == 0 { 0 } else { *s + 1 };
            *d = if *s > radius { 255 } else { 0 };
        }
    }
    since_zero.fill(usize::MAX / 2);
    for row in (0..h).rev() {
        let src = tmp.row(row);
        let dst = out.row_mut(row);
        for ((s, &p), d) in since_zero.iter_mut().zip(src).zip(dst.iter_mut()) {
            *s = if p == 0 { 0 } else { *s + 1 };
            if *s <= radius {
                *d = 0;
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
