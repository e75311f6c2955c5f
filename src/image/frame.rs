//! Frames as a camera delivers them: 8-bit gray, 8-bit RGB, or a raw Bayer mosaic, borrowed
//! ([`FrameView`]) or owned ([`Frame`]).
//!
//! A mosaic holds one 8-bit value per photosite; [`BayerPattern`] names the colour of the 2×2
//! cell at the top-left of the frame (RGGB: R at even rows and even columns, B at odd rows and
//! odd columns, G elsewhere). Its gray view ([`gray_from_bayer_into`]) is the mosaic in linear
//! light under the separable 5-tap filter [−1 4 10 4 −1]/16 on each axis ([`MOSAIC_TAPS`]),
//! whose taps of each of the four parities of a 2×2 cell sum to ¼: at every photosite of each of
//! the four patterns it weighs the colours round it as R/4 + G/2 + B/4, centred on the pixel
//! itself (a plain 2×2 average would sit half a pixel off), and it keeps more of the image's
//! detail than the 3×3 binomial that does the same. The frame's border is mirrored about its
//! outer photosites (which keeps the pattern's phase).

use super::{GrayImage, ImageError, ImageView, Rgb, RgbImage};

/// The colour layout of a raw Bayer mosaic: the colours of the frame's top-left 2×2 cell, row
/// by row.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BayerPattern {
    /// R G / G B.
    Rggb,
    /// B G / G R.
    Bggr,
    /// G R / B G.
    Grbg,
    /// G B / R G.
    Gbrg,
}

impl BayerPattern {
    /// Every pattern.
    pub const ALL: [BayerPattern; 4] = [
        BayerPattern::Rggb,
        BayerPattern::Bggr,
        BayerPattern::Grbg,
        BayerPattern::Gbrg,
    ];

    /// The pattern's name (`RGGB`, …).
    pub fn name(&self) -> &'static str {
        match self {
            BayerPattern::Rggb => "RGGB",
            BayerPattern::Bggr => "BGGR",
            BayerPattern::Grbg => "GRBG",
            BayerPattern::Gbrg => "GBRG",
        }
    }

    /// The pattern named `name` (any case).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .find(|p| p.name().eq_ignore_ascii_case(name))
    }

    /// The channel (0 R, 1 G, 2 B) of the photosite at (`col`, `row`).
    pub fn channel(&self, col: usize, row: usize) -> usize {
        let cell = match self {
            BayerPattern::Rggb => [[0, 1], [1, 2]],
            BayerPattern::Bggr => [[2, 1], [1, 0]],
            BayerPattern::Grbg => [[1, 0], [2, 1]],
            BayerPattern::Gbrg => [[1, 2], [0, 1]],
        };
        cell[row & 1][col & 1]
    }

    /// The pattern of the region whose top-left photosite is (`col`, `row`) of this mosaic.
    pub fn shifted(&self, col: usize, row: usize) -> Self {
        let (c, r) = (col & 1, row & 1);
        let want = [
            self.channel(c, r),
            self.channel(c + 1, r),
            self.channel(c, r + 1),
            self.channel(c + 1, r + 1),
        ];
        Self::ALL
            .into_iter()
            .find(|p| {
                [
                    p.channel(0, 0),
                    p.channel(1, 0),
                    p.channel(0, 1),
                    p.channel(1, 1),
                ] == want
            })
            .expect("a shifted Bayer cell is one of the four patterns")
    }
}

impl std::fmt::Display for BayerPattern {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for BayerPattern {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::from_name(s).ok_or_else(|| format!("{s:?} is not RGGB, BGGR, GRBG or GBRG"))
    }
}

/// What kind of pixels a frame holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameKind {
    /// 8-bit gray.
    Gray,
    /// 8-bit RGB.
    Rgb,
    /// A raw Bayer mosaic.
    Bayer(BayerPattern),
}

/// A borrowed frame in any of the forms a camera delivers.
#[derive(Clone, Copy, Debug)]
pub enum FrameView<'a> {
    /// 8-bit gray.
    Gray(ImageView<'a, u8>),
    /// 8-bit RGB.
    Rgb(ImageView<'a, Rgb>),
    /// A raw Bayer mosaic.
    Bayer(ImageView<'a, u8>, BayerPattern),
}

impl<'a> FrameView<'a> {
    /// Width, pixels.
    pub fn width(&self) -> usize {
        match self {
            FrameView::Gray(v) | FrameView::Bayer(v, _) => v.width(),
            FrameView::Rgb(v) => v.width(),
        }
    }

    /// Height, pixels.
    pub fn height(&self) -> usize {
        match self {
            FrameView::Gray(v) | FrameView::Bayer(v, _) => v.height(),
            FrameView::Rgb(v) => v.height(),
        }
    }

    /// What kind of pixels it holds.
    pub fn kind(&self) -> FrameKind {
        match self {
            FrameView::Gray(_) => FrameKind::Gray,
            FrameView::Rgb(_) => FrameKind::Rgb,
            FrameView::Bayer(_, p) => FrameKind::Bayer(*p),
        }
    }

    /// Whether it holds colour (RGB or a mosaic).
    pub fn is_colour(&self) -> bool {
        !matches!(self, FrameView::Gray(_))
    }

    /// A region of it, without a copy (a mosaic's pattern follows the region's corner).
    pub fn roi(
        &self,
        col: usize,
        row: usize,
        width: usize,
        height: usize,
    ) -> Result<FrameView<'a>, ImageError> {
        Ok(match self {
            FrameView::Gray(v) => FrameView::Gray(v.roi(col, row, width, height)?),
            FrameView::Rgb(v) => FrameView::Rgb(v.roi(col, row, width, height)?),
            FrameView::Bayer(v, p) => {
                FrameView::Bayer(v.roi(col, row, width, height)?, p.shifted(col, row))
            }
        })
    }

    /// Its gray view into `out`: a gray frame copied, RGB as BT.601 luma
    /// ([`super::gray_from_rgb_bt601_into`]), a mosaic as [`gray_from_bayer_into`] (`rows` its
    /// work buffer).
    pub fn gray_into(&self, rows: &mut Vec<i32>, out: &mut GrayImage) {
        match self {
            FrameView::Gray(v) => {
                out.resize(v.width(), v.height());
                for r in 0..v.height() {
                    out.row_mut(r).copy_from_slice(v.row(r));
                }
            }
            FrameView::Rgb(v) => super::gray_from_rgb_bt601_into(v, out),
            FrameView::Bayer(v, _) => gray_from_bayer_into(v, rows, out),
        }
    }
}

/// An owned frame in any of the forms a camera delivers.
#[derive(Clone, Debug, PartialEq)]
pub enum Frame {
    /// 8-bit gray.
    Gray(GrayImage),
    /// 8-bit RGB.
    Rgb(RgbImage),
    /// A raw Bayer mosaic.
    Bayer(GrayImage, BayerPattern),
}

impl Frame {
    /// The frame, borrowed.
    pub fn view(&self) -> FrameView<'_> {
        match self {
            Frame::Gray(g) => FrameView::Gray(g.view()),
            Frame::Rgb(c) => FrameView::Rgb(c.view()),
            Frame::Bayer(m, p) => FrameView::Bayer(m.view(), *p),
        }
    }

    /// Width, pixels.
    pub fn width(&self) -> usize {
        self.view().width()
    }

    /// Height, pixels.
    pub fn height(&self) -> usize {
        self.view().height()
    }
}

/// Index `i` mirrored into 0..n about the outer samples (…, 2, 1, 0, 1, 2, …), which keeps a
/// mosaic's phase; `n` ≥ 1.
fn mirror(i: isize, n: usize) -> usize {
    let n = n as isize;
    if n == 1 {
        return 0;
    }
    let period = 2 * (n - 1);
    let m = i.rem_euclid(period);
    (if m < n { m } else { period - m }) as usize
}

/// The gamma a mosaic's 8-bit values are taken to be encoded with (the usual camera output,
/// and what the families' edge location assumes: [`crate::imgproc::edges::linear_light_table`]).
pub const MOSAIC_GAMMA: f64 = 2.2;
/// Linear light of 8-bit 255, in the tables' fixed point.
const LINEAR_ONE: f64 = (1u32 << 20) as f64;
/// Mantissa bits of the inverse table's index (the top ones of an f32's 23).
const INVERSE_BITS: u32 = 10;
/// Exponent bits of 1.0 in an f32, shifted as the inverse table's index is.
const INVERSE_BASE: u32 = 127 << INVERSE_BITS;

/// The mosaic's gamma tables: linear light of each 8-bit value (255 → 2²⁰), and the 8-bit value
/// of a sum of sixteen weights of it, indexed by the sum's f32 exponent and top mantissa bits
/// (a relative step of 0.1%, finer than half the spacing of two 8-bit values in linear light).
struct GammaTables {
    to_linear: [u32; 256],
    from_linear: Vec<u8>,
}

fn gamma_tables() -> &'static GammaTables {
    static TABLES: std::sync::OnceLock<GammaTables> = std::sync::OnceLock::new();
    TABLES.get_or_init(|| {
        let to_linear = std::array::from_fn(|v| {
            (LINEAR_ONE * (v as f64 / 255.0).powf(MOSAIC_GAMMA)).round() as u32
        });
        // Sums reach 16·2²⁰ = 2²⁴: exponents 127 to 151.
        let buckets = (25 << INVERSE_BITS) as usize;
        let from_linear = (0..buckets)
            .map(|k| {
                let bits =
                    ((k as u32 + INVERSE_BASE) << (23 - INVERSE_BITS)) | (1 << (22 - INVERSE_BITS));
                let mean = f32::from_bits(bits) as f64 / 16.0 / LINEAR_ONE;
                (255.0 * mean.min(1.0).powf(1.0 / MOSAIC_GAMMA)).round() as u8
            })
            .collect();
        GammaTables {
            to_linear,
            from_linear,
        }
    })
}

/// The 8-bit value of `sum`, sixteen weights of linear light.
#[inline]
fn encode_sum(t: &GammaTables, sum: u32) -> u8 {
    if sum == 0 {
        return 0;
    }
    let k = ((sum as f32).to_bits() >> (23 - INVERSE_BITS)) - INVERSE_BASE;
    t.from_linear[k as usize]
}

/// The 5-tap filter of the mosaic's gray view on each axis, in sixteenths: its even taps and its
/// odd taps each sum to ½ (so a colour's photosites cancel out: no response at the Nyquist
/// frequency), and its response 5/8 + ½·cos ω − ⅛·cos 2ω is flat to second order at zero.
pub const MOSAIC_TAPS: [i32; 5] = [-1, 4, 10, 4, -1];

/// The gray view of a Bayer mosaic (see the module docs): the mosaic in linear light
/// ([`MOSAIC_GAMMA`]) under [`MOSAIC_TAPS`] along the rows and the columns, clamped to black
/// and white (the filter's negative taps overshoot at a sharp edge) and encoded back:
/// R/4 + G/2 + B/4 of the colours round each pixel for every pattern (the weights are the
/// same for all four, so the pattern is not needed). A mean of gamma-encoded
/// values would move a sharp edge toward its bright side, a fifth of a pixel on the demo's
/// flights; the 3×3 binomial, which also cancels the colours, blurs more (a response of 0.5
/// against 0.75 at half the Nyquist frequency) and lost the helipad's far, dim frames (dusk
/// landing: 69 of 90 against 89 in gray). `rows` is a work buffer (five rows of linear light
/// and one of their column sums); `out` is resized.
pub fn gray_from_bayer_into(mosaic: &ImageView<'_, u8>, rows: &mut Vec<i32>, out: &mut GrayImage) {
    let t = gamma_tables();
    let (w, h) = (mosaic.width(), mosaic.height());
    out.resize(w, h);
    if w == 0 || h == 0 {
        return;
    }
    rows.clear();
    rows.resize(6 * w, 0);
    let (ring, column) = rows.split_at_mut(5 * w);
    let linearise = |r: usize, dst: &mut [i32]| {
        for (d, &v) in dst.iter_mut().zip(mosaic.row(r)) {
            *d = t.to_linear[v as usize] as i32;
        }
    };
    // Ring of the linear rows r − 2 … r + 2 (mirrored at the borders); row k of the frame is in
    // slot k mod 5.
    for k in -2..=1isize {
        let slot = k.rem_euclid(5) as usize;
        linearise(mirror(k, h), &mut ring[slot * w..(slot + 1) * w]);
    }
    for r in 0..h {
        let next = (r + 2) % 5;
        linearise(
            mirror(r as isize + 2, h),
            &mut ring[next * w..(next + 1) * w],
        );
        // The columns' vertical sums, in sixteenths.
        column.fill(0);
        for (k, &tap) in MOSAIC_TAPS.iter().enumerate() {
            let slot = (r as isize + k as isize - 2).rem_euclid(5) as usize;
            for (c, &v) in column.iter_mut().zip(&ring[slot * w..(slot + 1) * w]) {
                *c += tap * v;
            }
        }
        let dst = out.row_mut(r);
        // Sixteen times the mean for the inverse table (the taps give 256 times it).
        // In i32: a column sum is at most 18·2²⁰ and a row of them 18² · 2²⁰ < 2³¹.
        let encode = |sum: i32| encode_sum(t, (sum.max(0) >> 4) as u32);
        let at_border = |c: usize| {
            let mut sum = 0i32;
            for (k, &tap) in MOSAIC_TAPS.iter().enumerate() {
                sum += tap * column[mirror(c as isize + k as isize - 2, w)];
            }
            sum
        };
        for c in (0..w.min(2)).chain(w.saturating_sub(2).max(2)..w) {
            dst[c] = encode(at_border(c));
        }
        if w > 4 {
            for (d, win) in dst[2..w - 2].iter_mut().zip(column.windows(5)) {
                *d = encode(10 * win[2] + 4 * (win[1] + win[3]) - (win[0] + win[4]));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The documented conversion written out per pixel, in floating point (the taps' products
    /// summed in their own order; the fixed point truncates the sum to 1/16 of a linear level).
    fn reference(m: &GrayImage) -> Vec<f64> {
        let (w, h) = (m.width(), m.height());
        let lin = |v: u8| (v as f64 / 255.0).powf(MOSAIC_GAMMA);
        let mut out = Vec::new();
        for r in 0..h {
            for c in 0..w {
                let mut s = 0.0;
                for (i, kr) in MOSAIC_TAPS.iter().enumerate() {
                    for (j, kc) in MOSAIC_TAPS.iter().enumerate() {
                        let rr = mirror(r as isize + i as isize - 2, h);
                        let cc = mirror(c as isize + j as isize - 2, w);
                        s += f64::from(kr * kc) * lin(m.get(cc, rr).unwrap());
                    }
                }
                out.push(255.0 * (s / 256.0).clamp(0.0, 1.0).powf(1.0 / MOSAIC_GAMMA));
            }
        }
        out
    }

    /// Whether `g` is `reference` rounded: each value within 0.5 of it, and 0.1 for the inverse
    /// table's buckets; near black, where the encoding's slope is steep, the linear tables'
    /// fixed point (2⁻²⁰ of white) moves a value by up to about half a level more.
    fn matches(g: &GrayImage, reference: &[f64]) -> bool {
        g.as_slice().iter().zip(reference).all(|(&v, &r)| {
            let tolerance = if r < 8.0 { 1.1 } else { 0.6 };
            (v as f64 - r).abs() <= tolerance
        })
    }

    /// A mosaic of a scene whose every pixel has colour `rgb(c, r)`.
    fn mosaic_of(
        w: usize,
        h: usize,
        p: BayerPattern,
        rgb: impl Fn(usize, usize) -> Rgb,
    ) -> GrayImage {
        GrayImage::from_fn(w, h, |c, r| rgb(c, r)[p.channel(c, r)])
    }

    #[test]
    fn patterns_name_their_cells_and_shift_with_a_region() {
        assert_eq!(BayerPattern::Rggb.channel(0, 0), 0);
        assert_eq!(BayerPattern::Rggb.channel(1, 1), 2);
        assert_eq!(BayerPattern::Gbrg.channel(0, 1), 0);
        assert_eq!(BayerPattern::Rggb.shifted(1, 0), BayerPattern::Grbg);
        assert_eq!(BayerPattern::Rggb.shifted(0, 1), BayerPattern::Gbrg);
        assert_eq!(BayerPattern::Rggb.shifted(1, 1), BayerPattern::Bggr);
        assert_eq!(BayerPattern::Bggr.shifted(2, 4), BayerPattern::Bggr);
        assert_eq!("gbrg".parse::<BayerPattern>(), Ok(BayerPattern::Gbrg));
        assert!("RGB".parse::<BayerPattern>().is_err());
        // A region's pattern names the same photosites as the whole mosaic's.
        let m = mosaic_of(6, 5, BayerPattern::Grbg, |c, r| [c as u8, r as u8, 200]);
        let roi = FrameView::Bayer(m.view(), BayerPattern::Grbg)
            .roi(1, 3, 4, 2)
            .unwrap();
        let FrameView::Bayer(v, p) = roi else {
            panic!("a mosaic")
        };
        for r in 0..2 {
            for c in 0..4 {
                let full = BayerPattern::Grbg.channel(c + 1, r + 3);
                assert_eq!(p.channel(c, r), full);
                assert_eq!(v.at(c, r), m.get(c + 1, r + 3).unwrap());
            }
        }
    }

    #[test]
    fn a_plain_colour_gives_its_quarter_half_quarter_gray_for_every_pattern() {
        for p in BayerPattern::ALL {
            let m = mosaic_of(7, 5, p, |_, _| [200, 100, 40]);
            let mut g = GrayImage::default();
            gray_from_bayer_into(&m.view(), &mut Vec::new(), &mut g);
            // (R + 2G + B) / 4 in linear light, border pixels included: 138.
            let lin = |v: f64| (v / 255.0).powf(MOSAIC_GAMMA);
            let y = 255.0
                * ((lin(200.0) + 2.0 * lin(100.0) + lin(40.0)) / 4.0).powf(1.0 / MOSAIC_GAMMA);
            assert!(
                g.as_slice().iter().all(|&v| v as f64 == y.round()),
                "{p}: {y} {g:?}"
            );
            // A plain gray stays itself.
            let m = GrayImage::filled(5, 4, 77);
            gray_from_bayer_into(&m.view(), &mut Vec::new(), &mut g);
            assert!(g.as_slice().iter().all(|&v| v == 77));
        }
    }

    proptest! {
        #[test]
        fn the_gray_view_of_a_mosaic_is_the_documented_filter_in_linear_light(
            w in 1usize..12,
            h in 1usize..9,
            seed in any::<u64>(),
            col in 0usize..3,
            row in 0usize..3,
        ) {
            let mut x = seed | 1;
            let m = GrayImage::from_fn(w, h, |_, _| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 24) as u8
            });
            let (mut g, mut rows) = (GrayImage::default(), Vec::new());
            gray_from_bayer_into(&m.view(), &mut rows, &mut g);
            prop_assert!(matches(&g, &reference(&m)), "{:?} {:?} {:?}", m, g, reference(&m));
            // A strided region converts like its own copy.
            let (c0, r0) = (col.min(w - 1), row.min(h - 1));
            let v = m.view().roi(c0, r0, w - c0, h - r0).unwrap();
            let mut gr = GrayImage::default();
            gray_from_bayer_into(&v, &mut rows, &mut gr);
            prop_assert!(matches(&gr, &reference(&v.to_image())));
        }
    }
}
