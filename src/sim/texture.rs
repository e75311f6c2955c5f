//! Textures for the renderer: a mip-mapped marker texture and procedural ground.
//!
//! Values are linear reflectance in [0, 1]. Printed 8-bit texture values are sRGB-like; they are
//! linearised with a 2.2 power and mapped onto the paper's range [`INK_ALBEDO`, `PAPER_ALBEDO`].

use serde::{Deserialize, Serialize};

use crate::image::GrayImage;

/// Reflectance of printed black.
pub const INK_ALBEDO: f32 = 0.04;
/// Reflectance of white paper.
pub const PAPER_ALBEDO: f32 = 0.85;

/// A square texture with its mip pyramid (2×2 box filter per level).
#[derive(Clone, Debug)]
pub struct MipMap {
    levels: Vec<(usize, Vec<f32>)>,
}

impl MipMap {
    /// Builds the pyramid of a printed N×N texture (N ≥ 1).
    pub fn from_print(texture: &GrayImage) -> Self {
        let n = texture.width().min(texture.height()).max(1);
        let lut: Vec<f32> = (0..256)
            .map(|v| {
                let lin = (v as f32 / 255.0).powf(2.2);
                INK_ALBEDO + (PAPER_ALBEDO - INK_ALBEDO) * lin
            })
            .collect();
        let base: Vec<f32> = (0..n * n)
            .map(|i| {
                let (c, r) = (i % n, i / n);
                lut[texture.get(c, r).unwrap_or(255) as usize]
            })
            .collect();
        let mut levels = vec![(n, base)];
        while levels.last().is_some_and(|(n, _)| *n > 1) {
            let (pn, prev) = levels.last().expect("pyramid has a level");
            let n = pn.div_ceil(2);
            let mut data = vec![0.0f32; n * n];
            for r in 0..n {
                for c in 0..n {
                    let mut s = 0.0;
                    for (dc, dr) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        let cc = (2 * c + dc).min(pn - 1);
                        let rr = (2 * r + dr).min(pn - 1);
                        s += prev[rr * pn + cc];
                    }
                    data[r * n + c] = s / 4.0;
                }
            }
            levels.push((n, data));
        }
        Self { levels }
    }

    /// Side of the finest level in texels.
    pub fn size(&self) -> usize {
        self.levels[0].0
    }

    fn bilinear(&self, level: usize, u: f32, v: f32) -> f32 {
        let (n, data) = &self.levels[level];
        let n = *n;
        let x = (u * n as f32 - 0.5).clamp(0.0, (n - 1) as f32);
        let y = (v * n as f32 - 0.5).clamp(0.0, (n - 1) as f32);
        let (c0, r0) = (x as usize, y as usize);
        let (c1, r1) = ((c0 + 1).min(n - 1), (r0 + 1).min(n - 1));
        let (fx, fy) = (x - c0 as f32, y - r0 as f32);
        let top = data[r0 * n + c0] * (1.0 - fx) + data[r0 * n + c1] * fx;
        let bottom = data[r1 * n + c0] * (1.0 - fx) + data[r1 * n + c1] * fx;
        top * (1.0 - fy) + bottom * fy
    }

    /// Trilinear sample at texture coordinates (u, v) ∈ [0, 1]² (u right, v down) for a
    /// sample footprint of `footprint` in the same units.
    pub fn sample(&self, u: f32, v: f32, footprint: f32) -> f32 {
        let texels = footprint * self.size() as f32;
        let level = if texels > 1.0 { texels.log2() } else { 0.0 };
        let max = (self.levels.len() - 1) as f32;
        let level = level.min(max);
        let l0 = level as usize;
        let frac = level - l0 as f32;
        let a = self.bilinear(l0, u, v);
        if frac <= 1e-3 || l0 + 1 >= self.levels.len() {
            return a;
        }
        a * (1.0 - frac) + self.bilinear(l0 + 1, u, v) * frac
    }
}

/// Procedural ground materials.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Ground {
    /// Mid-dark, coarse patches.
    Grass,
    /// Dark, fine grain.
    Asphalt,
    /// Light, smooth slabs.
    Concrete,
    /// Mid, high-contrast fine stones.
    Gravel,
}

struct GroundLook {
    albedo: f32,
    contrast: f32,
    /// Wavelength of the coarsest octave, metres.
    scale_m: f32,
    octaves: u32,
}

impl Ground {
    fn look(&self) -> GroundLook {
        match self {
            Ground::Grass => GroundLook {
                albedo: 0.2,
                contrast: 0.22,
                scale_m: 0.6,
                octaves: 7,
            },
            Ground::Asphalt => GroundLook {
                albedo: 0.1,
                contrast: 0.08,
                scale_m: 0.08,
                octaves: 5,
            },
            Ground::Concrete => GroundLook {
                albedo: 0.42,
                contrast: 0.12,
                scale_m: 0.8,
                octaves: 6,
            },
            Ground::Gravel => GroundLook {
                albedo: 0.3,
                contrast: 0.3,
                scale_m: 0.04,
                octaves: 4,
            },
        }
    }

    /// Colour of the material in linear RGB, as factors on its gray reflectance with the
    /// luminance of gray (BT.601 weights 0.299, 0.587, 0.114 sum the factors to 1).
    pub fn tint(&self) -> [f64; 3] {
        let rgb: [f64; 3] = match self {
            Ground::Grass => [0.55, 1.0, 0.35],
            Ground::Asphalt => [0.97, 1.0, 1.06],
            Ground::Concrete => [1.05, 1.0, 0.92],
            Ground::Gravel => [1.12, 1.0, 0.82],
        };
        let luminance = 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2];
        rgb.map(|c| c / luminance)
    }

    /// Reflectance at ground point (x, y) metres, band-limited to a sample footprint of
    /// `footprint_m` (octaves finer than twice the footprint are replaced by their mean).
    pub fn albedo(&self, x: f32, y: f32, footprint_m: f32, seed: u32) -> f32 {
        self.albedo_cached(x, y, footprint_m, seed, &mut LatticeCache::new())
    }

    /// [`Self::albedo`] reusing the lattice values of the cells that `cache` last saw: along a
    /// row of pixels the coarse octaves stay in one cell for many pixels. The same values.
    #[inline]
    pub fn albedo_cached(
        &self,
        x: f32,
        y: f32,
        footprint_m: f32,
        seed: u32,
        cache: &mut LatticeCache,
    ) -> f32 {
        let look = self.look();
        if cache.key != Some((seed, *self)) {
            *cache = LatticeCache::new();
            cache.key = Some((seed, *self));
            let mut amp = 0.5;
            let mut frequency = 1.0 / look.scale_m;
            for o in 0..(look.octaves as usize).min(MAX_OCTAVES) {
                cache.amplitude[o] = amp;
                cache.frequency[o] = frequency;
                amp *= 0.55;
                frequency *= 2.0;
            }
            cache.inverse_total = 1.0 / cache.amplitude.iter().sum::<f32>();
        }
        // Octave o has wavelength scale_m / 2^o and weight 0.55^o; the sum of the weights
        // normalises the noise to [0, 1). The octaves finer than the footprint contribute
        // their mean, 0.5. Written lane-wise over all octaves (zero weight in the unused
        // ones) so that it vectorises; only the octaves that leave their cell hash again.
        let finest = 0.5 / footprint_m;
        let mut px = [0.0f32; MAX_OCTAVES];
        let mut py = [0.0f32; MAX_OCTAVES];
        let mut weight = [0.0f32; MAX_OCTAVES];
        let mut left_out = [0.0f32; MAX_OCTAVES];
        let mut fx = [0.0f32; MAX_OCTAVES];
        let mut fy = [0.0f32; MAX_OCTAVES];
        let mut moved = [false; MAX_OCTAVES];
        for o in 0..MAX_OCTAVES {
            let f = cache.frequency[o];
            let used = f <= finest;
            weight[o] = if used { cache.amplitude[o] } else { 0.0 };
            left_out[o] = if used { 0.0 } else { 0.5 * cache.amplitude[o] };
            (fx[o], fy[o]) = (floor(x * f), floor(y * f));
            (px[o], py[o]) = (x * f - fx[o], y * f - fy[o]);
            moved[o] = used & ((fx[o] != cache.ix[o]) | (fy[o] != cache.iy[o]));
        }
        for o in 0..MAX_OCTAVES {
            if moved[o] {
                cache.refresh(o, fx[o], fy[o], seed.wrapping_add(o as u32 * 7919));
            }
        }
        let mut terms = [0.0f32; MAX_OCTAVES];
        for o in 0..MAX_OCTAVES {
            let (tx, ty) = (px[o], py[o]);
            let sx = tx * tx * (3.0 - 2.0 * tx);
            let sy = ty * ty * (3.0 - 2.0 * ty);
            let (a, b, c, d) = (cache.a[o], cache.b[o], cache.c[o], cache.d[o]);
            let top = a + (b - a) * sx;
            let bottom = c + (d - c) * sx;
            terms[o] = weight[o] * (top + (bottom - top) * sy) + left_out[o];
        }
        let half: [f32; 4] = std::array::from_fn(|i| terms[i] + terms[i + 4]);
        let value = (half[0] + half[2]) + (half[1] + half[3]);
        (look.albedo + look.contrast * (value * cache.inverse_total - 0.5) * 2.0).clamp(0.01, 0.95)
    }
}

/// Most octaves of any ground.
const MAX_OCTAVES: usize = 8;

/// Per octave, the lattice cell where its noise was last evaluated and the values at the cell's
/// four corners (structure of arrays, so the interpolation vectorises).
#[derive(Clone, Debug)]
pub struct LatticeCache {
    key: Option<(u32, Ground)>,
    /// The ground's octaves: weight and spatial frequency (zero weight past its last).
    amplitude: [f32; MAX_OCTAVES],
    frequency: [f32; MAX_OCTAVES],
    inverse_total: f32,
    /// The cell's corner (integer-valued).
    ix: [f32; MAX_OCTAVES],
    iy: [f32; MAX_OCTAVES],
    a: [f32; MAX_OCTAVES],
    b: [f32; MAX_OCTAVES],
    c: [f32; MAX_OCTAVES],
    d: [f32; MAX_OCTAVES],
}

impl LatticeCache {
    /// An empty cache.
    pub fn new() -> Self {
        Self {
            key: None,
            amplitude: [0.0; MAX_OCTAVES],
            frequency: [0.0; MAX_OCTAVES],
            inverse_total: 1.0,
            ix: [f32::NAN; MAX_OCTAVES],
            iy: [f32::NAN; MAX_OCTAVES],
            a: [0.0; MAX_OCTAVES],
            b: [0.0; MAX_OCTAVES],
            c: [0.0; MAX_OCTAVES],
            d: [0.0; MAX_OCTAVES],
        }
    }

    /// Octave `o` enters cell (ix, iy).
    fn refresh(&mut self, o: usize, fx: f32, fy: f32, seed: u32) {
        self.ix[o] = fx;
        self.iy[o] = fy;
        let (ix, iy) = (fx as i32, fy as i32);
        self.a[o] = lattice(ix, iy, seed);
        self.b[o] = lattice(ix + 1, iy, seed);
        self.c[o] = lattice(ix, iy + 1, seed);
        self.d[o] = lattice(ix + 1, iy + 1, seed);
    }
}

impl Default for LatticeCache {
    fn default() -> Self {
        Self::new()
    }
}

/// ⌊x⌋ for |x| < 2²², by float arithmetic only, so that it vectorises (x86-64's baseline has
/// no rounding instruction, and a saturating cast to an integer does not vectorise): adding and
/// subtracting 1.5·2²³ rounds to the nearest integer. Beyond 2²² the result is off by at most
/// ½ (there the noise is far finer than any footprint and carries no weight), and finite.
#[inline]
fn floor(x: f32) -> f32 {
    const MAGIC: f32 = 12_582_912.0;
    let nearest = (x + MAGIC) - MAGIC;
    nearest - if nearest > x { 1.0 } else { 0.0 }
}

#[inline]
fn lattice(ix: i32, iy: i32, seed: u32) -> f32 {
    let mut h = (ix as u32).wrapping_mul(0x8da6_b343)
        ^ (iy as u32).wrapping_mul(0xd816_3841)
        ^ seed.wrapping_mul(0xcb1a_b31f);
    h ^= h >> 13;
    h = h.wrapping_mul(0x5bd1_e995);
    h ^= h >> 15;
    (h >> 8) as f32 / (1u32 << 24) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mip_levels_preserve_the_mean() {
        let tex = GrayImage::from_fn(
            64,
            64,
            |c, r| if (c / 8 + r / 8) % 2 == 0 { 0 } else { 255 },
        );
        let mip = MipMap::from_print(&tex);
        assert_eq!(mip.size(), 64);
        let coarse = mip.sample(0.5, 0.5, 10.0);
        let mean = (INK_ALBEDO + PAPER_ALBEDO) / 2.0;
        assert!((coarse - mean).abs() < 1e-4, "{coarse}");
        // The finest level reproduces texels.
        let t = mip.sample((8.5 + 0.5) / 64.0, 0.5 / 64.0, 0.0);
        assert!((t - PAPER_ALBEDO).abs() < 1e-6);
    }

    #[test]
    fn floor_matches_the_standard_one() {
        for x in [
            -3.5f32,
            -3.0,
            -0.2,
            -0.0,
            0.0,
            0.2,
            1.0,
            2.999_999_8,
            1e6 + 0.5,
            -1e6 - 0.5,
            4e6 + 0.5,
        ] {
            assert_eq!(floor(x), x.floor(), "{x}");
        }
    }

    #[test]
    fn the_lattice_cache_changes_nothing() {
        let mut cache = LatticeCache::new();
        for g in [Ground::Grass, Ground::Gravel] {
            for i in 0..2000 {
                let (x, y) = (i as f32 * 0.0071 - 3.0, 0.4 + (i / 7) as f32 * 0.013);
                let fp = 0.002 * (1 + i % 5) as f32;
                for seed in [1, 2] {
                    let cached = g.albedo_cached(x, y, fp, seed, &mut cache);
                    assert_eq!(cached, g.albedo(x, y, fp, seed));
                }
            }
        }
    }

    #[test]
    fn ground_is_band_limited() {
        let g = Ground::Gravel;
        // With a huge footprint every octave is averaged out: a constant.
        let a = g.albedo(0.3, 0.7, 10.0, 1);
        let b = g.albedo(5.3, -2.7, 10.0, 1);
        assert_eq!(a, b);
        assert!((0.0..1.0).contains(&g.albedo(0.31, 0.7, 0.0, 1)));
    }
}
