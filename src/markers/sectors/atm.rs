//! Paper 001's adaptive template matching (section 3.2.2): the frame's gray by the mean of R, G
//! and B, reduced ÷4, searched with the correlation coefficient (eq. 1, OpenCV's
//! TM_CCOEFF_NORMED) for a template of the marker; from the second frame only a region of
//! interest round the last match, and the template taken again from every accepted frame.
//!
//! The score at offset (x, y) is Σ T′·I′ / √(Σ T′² · Σ I′²), T′ the template less its mean, I′
//! the window less its own: the window sums Σ I and Σ I² come from integral images, so only
//! Σ T·I (Σ T′·I′ = Σ T·I − Σ T·Σ I / n) costs a pass over the template per offset, in
//! integers.

use crate::image::{GrayImage, ImageView, Rgb};

/// The paper's gray: the mean of R, G and B, rounded, into `out`.
pub fn gray_by_mean(frame: &ImageView<'_, Rgb>, out: &mut GrayImage) {
    out.resize(frame.width(), frame.height());
    for y in 0..frame.height() {
        for (o, p) in out.row_mut(y).iter_mut().zip(frame.row(y)) {
            *o = ((u16::from(p[0]) + u16::from(p[1]) + u16::from(p[2]) + 1) / 3) as u8;
        }
    }
}

/// `frame` reduced ÷4 on each axis (the mean of each 4×4 block, rounded; a partial block at
/// the right or bottom edge dropped), into `out`.
pub fn reduce4(frame: &ImageView<'_, u8>, out: &mut GrayImage) {
    let (w, h) = (frame.width() / 4, frame.height() / 4);
    out.resize(w, h);
    for y in 0..h {
        let rows = [0, 1, 2, 3].map(|k| frame.row(4 * y + k));
        for (x, o) in out.row_mut(y).iter_mut().enumerate() {
            let sum: u32 = rows
                .iter()
                .map(|r| {
                    r[4 * x..4 * x + 4]
                        .iter()
                        .map(|&v| u32::from(v))
                        .sum::<u32>()
                })
                .sum();
            *o = ((sum + 8) / 16) as u8;
        }
    }
}

/// `frame` reduced ÷2 on each axis (the mean of each 2×2 block, rounded; a partial block at
/// the right or bottom edge dropped), into `out`.
pub fn reduce2(frame: &ImageView<'_, u8>, out: &mut GrayImage) {
    let (w, h) = (frame.width() / 2, frame.height() / 2);
    out.resize(w, h);
    for y in 0..h {
        let (a, b) = (frame.row(2 * y), frame.row(2 * y + 1));
        for (x, o) in out.row_mut(y).iter_mut().enumerate() {
            let sum = u32::from(a[2 * x])
                + u32::from(a[2 * x + 1])
                + u32::from(b[2 * x])
                + u32::from(b[2 * x + 1]);
            *o = ((sum + 2) / 4) as u8;
        }
    }
}

/// The widest template [`Matcher::best`] takes: a row's Σ T·I of 255² a pixel fits in u32.
pub const MAX_TEMPLATE_WIDTH: usize = 66_000;

/// The best match of a template and its score ([`Matcher::best`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Match {
    /// The template's top-left corner in the image at the best offset, sub-pixel (a parabola
    /// through the scores about the best whole offset, on each axis).
    pub x: f64,
    /// See `x`.
    pub y: f64,
    /// The correlation coefficient there, in [−1, 1].
    pub score: f64,
}

/// Correlation-coefficient matching with the integral images of one image reused across
/// templates and regions: build with [`Matcher::set_image`], then [`Matcher::best`].
#[derive(Clone, Debug, Default)]
pub struct Matcher {
    width: usize,
    height: usize,
    /// Σ I and Σ I² over [0, x) × [0, y), (width + 1) × (height + 1).
    sum: Vec<u64>,
    sum_sq: Vec<u64>,
    image: Vec<u8>,
    /// The template's pixels, row after row.
    template: Vec<u16>,
    scores: Vec<f64>,
}

impl Matcher {
    /// Makes room for images up to `width`×`height` and templates up to `template_px` pixels,
    /// so that later calls within those sizes allocate nothing.
    pub fn reserve(&mut self, width: usize, height: usize, template_px: usize) {
        fn room<T>(v: &mut Vec<T>, n: usize) {
            if v.capacity() < n {
                v.reserve(n - v.len());
            }
        }
        let n = (width + 1) * (height + 1);
        room(&mut self.sum, n);
        room(&mut self.sum_sq, n);
        room(&mut self.image, n);
        room(&mut self.scores, n);
        room(&mut self.template, template_px);
    }

    /// Takes `image`'s pixels and integral images.
    pub fn set_image(&mut self, image: &ImageView<'_, u8>) {
        let (w, h) = (image.width(), image.height());
        self.width = w;
        self.height = h;
        self.image.clear();
        for y in 0..h {
            self.image.extend_from_slice(image.row(y));
        }
        let stride = w + 1;
        self.sum.clear();
        self.sum.resize(stride * (h + 1), 0);
        self.sum_sq.clear();
        self.sum_sq.resize(stride * (h + 1), 0);
        for y in 0..h {
            let (mut row, mut row_sq) = (0u64, 0u64);
            for x in 0..w {
                let v = u64::from(self.image[y * w + x]);
                row += v;
                row_sq += v * v;
                let i = (y + 1) * stride + x + 1;
                self.sum[i] = self.sum[i - stride] + row;
                self.sum_sq[i] = self.sum_sq[i - stride] + row_sq;
            }
        }
    }

    /// Σ over the window [x, x + w) × [y, y + h) of the integral image `s`.
    fn window(&self, s: &[u64], x: usize, y: usize, w: usize, h: usize) -> u64 {
        let stride = self.width + 1;
        let (a, b) = (y * stride + x, y * stride + x + w);
        let (c, d) = ((y + h) * stride + x, (y + h) * stride + x + w);
        s[d] + s[a] - s[b] - s[c]
    }

    /// The best offset of `template` with its top-left corner in [x0, x1] × [y0, y1] (clamped
    /// to where it fits in the image), and its score; `None` when it fits nowhere there or the
    /// template is flat or wider than [`MAX_TEMPLATE_WIDTH`]. A flat window scores 0.
    pub fn best(
        &mut self,
        template: &ImageView<'_, u8>,
        (x0, y0): (usize, usize),
        (x1, y1): (usize, usize),
    ) -> Option<Match> {
        let (tw, th) = (template.width(), template.height());
        if tw == 0 || th == 0 || tw > self.width || th > self.height || tw > MAX_TEMPLATE_WIDTH {
            return None;
        }
        let (x1, y1) = (x1.min(self.width - tw), y1.min(self.height - th));
        if x0 > x1 || y0 > y1 {
            return None;
        }
        let n = (tw * th) as f64;
        self.template.clear();
        for y in 0..th {
            self.template
                .extend(template.row(y).iter().map(|&v| u16::from(v)));
        }
        // Σ T′·I′ = Σ T·I − Σ T·Σ I / n, with Σ T·I summed in integers (vectorised); Σ T′² the
        // same way.
        let (t_sum, t_sum_sq) = self.template.iter().fold((0u64, 0u64), |(a, b), &v| {
            (a + u64::from(v), b + u64::from(v) * u64::from(v))
        });
        let t_sum = t_sum as f64;
        let t_sq = t_sum_sq as f64 - t_sum * t_sum / n;
        if !(t_sq > 1e-9) {
            return None;
        }
        let (nx, ny) = (x1 - x0 + 1, y1 - y0 + 1);
        self.scores.clear();
        self.scores.resize(nx * ny, 0.0);
        let mut best = (0usize, 0usize, f64::MIN);
        for oy in 0..ny {
            for ox in 0..nx {
                let (x, y) = (x0 + ox, y0 + oy);
                let s = self.window(&self.sum, x, y, tw, th) as f64;
                let s2 = self.window(&self.sum_sq, x, y, tw, th) as f64;
                let i_sq = s2 - s * s / n;
                let score = if i_sq > 1e-9 {
                    let mut dot = 0u64;
                    for ty in 0..th {
                        let row = &self.image[(y + ty) * self.width + x..][..tw];
                        let t = &self.template[ty * tw..][..tw];
                        // At most 255² a pixel: a row fits in u32 (MAX_TEMPLATE_WIDTH).
                        dot += u64::from(
                            row.iter()
                                .zip(t)
                                .map(|(&i, &t)| u32::from(i) * u32::from(t))
                                .sum::<u32>(),
                        );
                    }
                    (dot as f64 - t_sum * s / n) / (t_sq * i_sq).sqrt()
                } else {
                    0.0
                };
                self.scores[oy * nx + ox] = score;
                if score > best.2 {
                    best = (ox, oy, score);
                }
            }
        }
        let (bx, by, score) = best;
        // A parabola through the best score and its neighbours, on each axis.
        let at = |x: usize, y: usize| self.scores[y * nx + x];
        let vertex = |l: f64, c: f64, r: f64| {
            let d = l - 2.0 * c + r;
            if d < 0.0 {
                (0.5 * (l - r) / d).clamp(-0.5, 0.5)
            } else {
                0.0
            }
        };
        let dx = if bx > 0 && bx + 1 < nx {
            vertex(at(bx - 1, by), score, at(bx + 1, by))
        } else {
            0.0
        };
        let dy = if by > 0 && by + 1 < ny {
            vertex(at(bx, by - 1), score, at(bx, by + 1))
        } else {
            0.0
        };
        Some(Match {
            x: (x0 + bx) as f64 + dx,
            y: (y0 + by) as f64 + dy,
            score,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// OpenCV's TM_CCOEFF_NORMED at one offset, by its definition.
    fn ccoeff_normed(image: &GrayImage, t: &GrayImage, x: usize, y: usize) -> f64 {
        let n = (t.width() * t.height()) as f64;
        let tm: f64 = (0..t.height())
            .flat_map(|r| t.row(r).iter().map(|&v| f64::from(v)))
            .sum::<f64>()
            / n;
        let im: f64 = (0..t.height())
            .flat_map(|r| {
                image.row(y + r)[x..x + t.width()]
                    .iter()
                    .map(|&v| f64::from(v))
            })
            .sum::<f64>()
            / n;
        let (mut num, mut a, mut b) = (0.0, 0.0, 0.0);
        for r in 0..t.height() {
            for c in 0..t.width() {
                let tv = f64::from(t.row(r)[c]) - tm;
                let iv = f64::from(image.row(y + r)[x + c]) - im;
                num += tv * iv;
                a += tv * tv;
                b += iv * iv;
            }
        }
        num / (a * b).sqrt()
    }

    #[test]
    fn the_score_is_the_correlation_coefficient_and_the_marker_is_found_where_it_is() {
        let print = crate::markers::sectors::SectorLayout { side_m: 1.0 }.texture(24);
        // A textured frame with the print at (37, 21).
        let mut image = GrayImage::from_fn(90, 60, |c, r| ((c * 7 + r * 13) % 50 + 100) as u8);
        for r in 0..24 {
            for c in 0..24 {
                image.row_mut(21 + r)[37 + c] = print.view().at(c, r);
            }
        }
        let mut m = Matcher::default();
        m.set_image(&image.view());
        let found = m.best(&print.view(), (0, 0), (200, 200)).expect("a match");
        assert_eq!((found.x.round(), found.y.round()), (37.0, 21.0));
        assert!((found.score - 1.0).abs() < 1e-9, "{}", found.score);
        // Elsewhere, the integral-image score equals the definition's.
        let patch = GrayImage::from_fn(9, 7, |c, r| image.view().at(50 + c, 10 + r));
        for (x, y) in [(0, 0), (5, 3), (40, 30), (81, 53)] {
            let want = ccoeff_normed(&image, &patch, x, y);
            let got = m.best(&patch.view(), (x, y), (x, y)).expect("fits").score;
            assert!((got - want).abs() < 1e-9, "({x}, {y}): {got} vs {want}");
        }
        // A region of interest round the match finds it too; one that misses it does not.
        let roi = m.best(&print.view(), (30, 15), (45, 28)).expect("fits");
        assert_eq!((roi.x.round(), roi.y.round()), (37.0, 21.0));
        let away = m.best(&print.view(), (0, 0), (10, 10)).expect("fits");
        assert!(away.score < 0.9);
        // A template larger than the image, or flat, has no match.
        assert!(m
            .best(&GrayImage::from_fn(91, 5, |_, _| 1).view(), (0, 0), (9, 9))
            .is_none());
        assert!(m
            .best(&GrayImage::from_fn(5, 5, |_, _| 7).view(), (0, 0), (9, 9))
            .is_none());
    }

    #[test]
    fn the_paper_s_gray_and_the_quarter_frame() {
        let rgb = crate::image::RgbImage::from_fn(8, 4, |c, r| [c as u8 * 30, r as u8 * 60, 3]);
        let mut gray = GrayImage::default();
        gray_by_mean(&rgb.view(), &mut gray);
        assert_eq!(gray.view().at(5, 2), ((150 + 120 + 3 + 1) / 3) as u8);
        let mut small = GrayImage::default();
        reduce4(&gray.view(), &mut small);
        assert_eq!((small.width(), small.height()), (2, 1));
        let block: u32 = (0..4)
            .flat_map(|r| (4..8).map(move |c| (c, r)))
            .map(|(c, r)| u32::from(gray.view().at(c, r)))
            .sum();
        assert_eq!(u32::from(small.view().at(1, 0)), (block + 8) / 16);
    }
}
