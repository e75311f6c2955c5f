//! Binary morphology: erosion and dilation by squares, and the 3×3 hit-and-miss transform.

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
    square_filter::<false>(view, radius, tmp, out)
}

/// Dilates the foreground (non-zero) of a binary view with a (2·radius+1)² square: a pixel is
/// 255 when any pixel of the square around it (clipped at the border) is non-zero, else 0. As
/// [`erode_square`], with running maxima.
pub fn dilate_square(
    view: &ImageView<'_, u8>,
    radius: usize,
    tmp: &mut GrayImage,
    out: &mut GrayImage,
) {
    square_filter::<true>(view, radius, tmp, out)
}

/// The square minimum (`DILATE` false) or maximum (true) of the binarised `view`.
fn square_filter<const DILATE: bool>(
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
    // The value a neighbour sets: 0 erodes, 255 dilates.
    let (set_by, set_to) = if DILATE { (255u8, 255u8) } else { (0, 0) };
    let level = |p: u8| if p != 0 { 255u8 } else { 0 };
    for row in 0..h {
        let src = view.row(row);
        let dst = tmp.row_mut(row);
        for (d, &p) in dst.iter_mut().zip(src) {
            *d = level(p);
        }
        for shift in 1..=radius.min(w - 1) {
            // dst[c] takes src[c + shift] and src[c − shift] in.
            for (d, &p) in dst[..w - shift].iter_mut().zip(&src[shift..]) {
                if level(p) == set_by {
                    *d = set_to;
                }
            }
            for (d, &p) in dst[shift..].iter_mut().zip(&src[..w - shift]) {
                if level(p) == set_by {
                    *d = set_to;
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
                *d = if DILATE { (*d).max(p) } else { (*d).min(p) };
            }
        }
    }
}

/// A 3×3 structuring element of the hit-and-miss transform, row by row from the top left:
/// `Some(true)` must be foreground, `Some(false)` background, `None` either.
pub type HitMiss = [Option<bool>; 9];

/// A foreground pixel whose eight neighbours are all background: an isolated point.
pub const ISOLATED_POINT: HitMiss = [
    Some(false),
    Some(false),
    Some(false),
    Some(false),
    Some(true),
    Some(false),
    Some(false),
    Some(false),
    Some(false),
];

/// The hit-and-miss transform (Gonzalez & Woods, 3rd ed., 9.4) of the binary `view` (non-zero
/// = foreground) by `element`, into `out`: 255 where the element matches the 3×3 neighbourhood
/// about the pixel, 0 elsewhere and on the one-pixel border. One pass over each row per
/// position the element sets, each a plain loop the compiler vectorises.
pub fn hit_and_miss(view: &ImageView<'_, u8>, element: &HitMiss, out: &mut GrayImage) {
    let (w, h) = (view.width(), view.height());
    out.resize(w, h);
    out.as_mut_slice().fill(0);
    if w < 3 || h < 3 {
        return;
    }
    for row in 1..h - 1 {
        let dst = &mut out.row_mut(row)[1..w - 1];
        dst.fill(255);
        for (k, want) in element.iter().enumerate() {
            let Some(want) = *want else { continue };
            // Position k's pixel for each interior column c: row − 1 + k / 3, column
            // c − 1 + k % 3.
            let src = &view.row(row + k / 3 - 1)[k % 3..k % 3 + w - 2];
            // Branch-free: a pixel's level (0 or 255) against the wanted one keeps the match.
            let wanted = if want { 255u8 } else { 0 };
            for (d, &p) in dst.iter_mut().zip(src) {
                let level = u8::from(p != 0).wrapping_neg();
                *d &= !(level ^ wanted);
            }
        }
    }
}

/// `view` less its pixels where `element` hits (the hit-and-miss thinning, one pass), into
/// `out`; `hits` holds the transform.
pub fn remove_hits(
    view: &ImageView<'_, u8>,
    element: &HitMiss,
    hits: &mut GrayImage,
    out: &mut GrayImage,
) {
    hit_and_miss(view, element, hits);
    let (w, h) = (view.width(), view.height());
    out.resize(w, h);
    for row in 0..h {
        for ((o, &p), &x) in out
            .row_mut(row)
            .iter_mut()
            .zip(view.row(row))
            .zip(hits.row(row))
        {
            *o = if p != 0 && x == 0 { 255 } else { 0 };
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

    fn brute_dilate(img: &GrayImage, r: usize) -> GrayImage {
        let (w, h) = (img.width() as i64, img.height() as i64);
        Image::from_fn(img.width(), img.height(), |c, rr| {
            let r = r as i64;
            let any = (-r..=r).any(|dy| {
                (-r..=r).any(|dx| {
                    let (x, y) = (c as i64 + dx, rr as i64 + dy);
                    x >= 0 && y >= 0 && x < w && y < h && img.view().at(x as usize, y as usize) != 0
                })
            });
            if any {
                255
            } else {
                0
            }
        })
    }

    #[test]
    fn matches_the_brute_force_dilation() {
        let mut rng = crate::random::SplitMix64::new(5);
        let img = Image::from_fn(31, 29, |_, _| if rng.uniform() < 0.1 { 7 } else { 0 });
        let (mut tmp, mut out) = (GrayImage::new(0, 0), GrayImage::new(0, 0));
        for r in 0..4 {
            dilate_square(&img.view(), r, &mut tmp, &mut out);
            assert_eq!(out, brute_dilate(&img, r), "radius {r}");
        }
    }

    #[test]
    fn hit_and_miss_matches_the_brute_force_transform() {
        let mut rng = crate::random::SplitMix64::new(11);
        let img = Image::from_fn(23, 17, |_, _| if rng.uniform() < 0.4 { 255 } else { 0 });
        let mut out = GrayImage::new(0, 0);
        for trial in 0..20 {
            let element: HitMiss = std::array::from_fn(|_| match (rng.uniform() * 3.0) as u32 {
                0 => None,
                1 => Some(true),
                _ => Some(false),
            });
            hit_and_miss(&img.view(), &element, &mut out);
            for r in 0..17 {
                for c in 0..23 {
                    let inside = (1..16).contains(&r) && (1..22).contains(&c);
                    let hit = inside
                        && element.iter().enumerate().all(|(k, e)| {
                            e.is_none_or(|want| {
                                (img.view().at(c + k % 3 - 1, r + k / 3 - 1) != 0) == want
                            })
                        });
                    assert_eq!(out.view().at(c, r) != 0, hit, "trial {trial} at ({c}, {r})");
                }
            }
        }
    }

    #[test]
    fn hit_and_miss_finds_isolated_points_only() {
        // An isolated point at (2, 2), a pair at (6, 2)–(7, 2), a point touching a corner
        // diagonally at (2, 6)/(3, 7).
        let on = [(2, 2), (6, 2), (7, 2), (2, 6), (3, 7)];
        let img = Image::from_fn(10, 10, |c, r| if on.contains(&(c, r)) { 255 } else { 0 });
        let mut hits = GrayImage::new(0, 0);
        hit_and_miss(&img.view(), &ISOLATED_POINT, &mut hits);
        let found: Vec<_> = (0..10)
            .flat_map(|r| (0..10).map(move |c| (c, r)))
            .filter(|&(c, r)| hits.view().at(c, r) != 0)
            .collect();
        assert_eq!(found, vec![(2, 2)]);
        let mut out = GrayImage::new(0, 0);
        remove_hits(&img.view(), &ISOLATED_POINT, &mut hits, &mut out);
        assert_eq!(out.view().at(2, 2), 0);
        for &(c, r) in &on[1..] {
            assert_eq!(out.view().at(c, r), 255, "({c}, {r}) kept");
        }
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
