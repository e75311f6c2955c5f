//! The sensor: light, vignetting, Poisson shot noise, Gaussian read noise, gamma and 8-bit
//! quantisation of a reflectance image.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::geometry::Camera;
use crate::image::GrayImage;
use crate::random::SplitMix64;

/// Sensor and light model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorParams {
    /// Scene illumination relative to daylight (1.0 day, ~0.1 dusk, ~0.005 night at 5 lx).
    pub illumination: f64,
    /// Exposure multiplier (auto-exposure would raise it at dusk).
    pub exposure: f64,
    /// Electrons collected from white paper at illumination 1, exposure 1.
    pub full_well_e: f64,
    /// Read noise, electrons RMS.
    pub read_noise_e: f64,
    /// Display gamma of the 8-bit output.
    pub gamma: f64,
    /// Brightness lost at the image corners (0 = none, 0.3 = corners at 70%).
    pub vignetting: f64,
    /// Uneven light across the view (a lamp or the low sun to one side): the light changes by
    /// this fraction from the image centre to its right edge (x) and bottom edge (y), clamped at
    /// 5% of the level. (0, 0) = even light.
    #[serde(default)]
    pub light_gradient: (f64, f64),
    /// A fixed-focus lens's blur away from its focus distance; `None`: everything sharp.
    #[serde(default)]
    pub defocus: Option<Defocus>,
}

/// Thin-lens defocus: a point at distance d images as a disc of diameter
/// f_px · aperture · |1/focus − 1/d| pixels (f_px the focal length in pixels).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Defocus {
    /// Aperture (entrance pupil) diameter, metres: focal length / f-number (a 4 mm f/2 lens:
    /// 0.002).
    pub aperture_m: f64,
    /// Distance in focus, metres.
    pub focus_m: f64,
}

impl Defocus {
    /// Blur-disc diameter in pixels of a point at `distance_m` for a focal length of
    /// `focal_px` pixels.
    pub fn blur_diameter_px(&self, focal_px: f64, distance_m: f64) -> f64 {
        if !(distance_m > 0.0) || !(self.focus_m > 0.0) {
            return 0.0;
        }
        (focal_px * self.aperture_m * (1.0 / self.focus_m - 1.0 / distance_m)).abs()
    }
}

impl Default for SensorParams {
    fn default() -> Self {
        Self {
            illumination: 1.0,
            exposure: 1.0,
            full_well_e: 9000.0,
            read_noise_e: 6.0,
            gamma: 2.2,
            vignetting: 0.25,
            light_gradient: (0.0, 0.0),
            defocus: None,
        }
    }
}

/// Light, vignetting, shot and read noise, gamma and 8-bit quantisation of a reflectance image
/// (row-major, one value per pixel of `camera`). Each row draws its noise from its own stream
/// derived from `seed`, so the output does not depend on the number of threads.
pub fn expose(camera: &Camera, reflectance: &[f64], sensor: &SensorParams, seed: u64) -> GrayImage {
    expose_with(camera, sensor, seed, |i| reflectance[i])
}

/// [`expose`] of the reflectance that `reflectance_at(i)` gives for pixel i (row-major), so a
/// channel derived from another image needs no copy of its own.
pub fn expose_with(
    camera: &Camera,
    sensor: &SensorParams,
    seed: u64,
    reflectance_at: impl Fn(usize) -> f64 + Sync,
) -> GrayImage {
    expose_light(camera, sensor, seed, |i| [reflectance_at(i), 0.0])
}

/// [`expose_with`] of reflected and emitted light, `[reflected, emitted](i)` for pixel i:
/// emitted light (an LED's) is in units of white paper in daylight and does not scale with
/// the scene's illumination or its light gradient.
pub fn expose_light(
    camera: &Camera,
    sensor: &SensorParams,
    seed: u64,
    light_at: impl Fn(usize) -> [f64; 2] + Sync,
) -> GrayImage {
    let (w, h) = (camera.width(), camera.height());
    let mut out = GrayImage::new(w, h);
    let exposure = Exposure::new(camera, sensor);
    out.as_mut_slice()
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(row, line)| exposure.row(seed, row, line, |col| light_at(row * w + col)));
    out
}

/// One frame's sensor constants (light, vignetting, gain, the gamma table), so that a frame can
/// be exposed row by row as its reflectance is rendered, with the same result as [`expose`].
#[derive(Clone, Debug)]
pub struct Exposure {
    /// Per column: its vignetting term and its light-gradient term.
    column_terms: Vec<(f64, f64)>,
    cy: f64,
    diag2: f64,
    vignetting: f64,
    gradient_y: f64,
    uneven: bool,
    gain: f64,
    /// Electrons per unit of emitted light (the exposure, not the illumination).
    emission_gain: f64,
    read_noise_e: f64,
    read_variance: f64,
    inverse_full_well: f64,
    encoder: GammaEncoder,
}

impl Exposure {
    /// The constants of `sensor` on `camera`.
    pub fn new(camera: &Camera, sensor: &SensorParams) -> Self {
        let (cx, cy) = (camera.cx(), camera.cy());
        let diag2 = (cx * cx + cy * cy).max(1.0);
        // Vignetting and the light gradient are sums of a row term and a column term.
        let (gx, gy) = sensor.light_gradient;
        let column_terms = (0..camera.width())
            .map(|col| {
                let du = col as f64 - cx;
                (sensor.vignetting * du * du / diag2, gx * du / cx.max(1.0))
            })
            .collect();
        Self {
            column_terms,
            cy,
            diag2,
            vignetting: sensor.vignetting,
            gradient_y: gy,
            uneven: gx != 0.0 || gy != 0.0,
            gain: sensor.illumination * sensor.exposure * sensor.full_well_e,
            emission_gain: sensor.exposure * sensor.full_well_e,
            read_noise_e: sensor.read_noise_e,
            read_variance: sensor.read_noise_e * sensor.read_noise_e,
            inverse_full_well: 1.0 / sensor.full_well_e,
            encoder: GammaEncoder::new(sensor.gamma),
        }
    }

    /// Exposes image row `row` into `line` (one byte per column) from the light that
    /// `light_at(col)` gives: [reflected, emitted] as in [`expose_light`]. Each row draws its noise from its own stream derived from
    /// `seed`, so the output depends neither on the number of threads nor on the order of rows.
    #[inline]
    pub fn row(
        &self,
        seed: u64,
        row: usize,
        line: &mut [u8],
        light_at: impl Fn(usize) -> [f64; 2],
    ) {
        let mut rng = SplitMix64::new(seed ^ (row as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let dv = row as f64 - self.cy;
        let row_radial = self.vignetting * dv * dv / self.diag2;
        let row_light = 1.0 + self.gradient_y * dv / self.cy.max(1.0);
        for (col, (px, &(col_radial, col_light))) in
            line.iter_mut().zip(&self.column_terms).enumerate()
        {
            let [reflectance, emitted] = light_at(col);
            let vig = 1.0 - row_radial - col_radial;
            let light = if self.uneven {
                (row_light + col_light).max(0.05)
            } else {
                1.0
            };
            let electrons =
                reflectance * vig * light * self.gain + emitted * vig * self.emission_gain;
            let noisy = if electrons > 30.0 {
                // Shot noise by its normal approximation; with the independent read noise
                // that is one normal draw of variance electrons + read².
                electrons + (electrons + self.read_variance).sqrt() * rng.normal()
            } else {
                rng.poisson(electrons) + rng.normal() * self.read_noise_e
            };
            *px = self.encoder.encode(noisy * self.inverse_full_well);
        }
    }
}

/// `round(255 · l^(1/γ))` for linear values l ∈ [0, 1] without a `powf` per pixel: the 255
/// linear thresholds where the output steps up, found once by bisection on the formula itself,
/// so the result is the formula's (wherever `powf` is monotonic, which it is to the last bit).
#[derive(Clone, Debug)]
pub struct GammaEncoder {
    /// `thresholds[k]`: the least linear value whose code is ≥ k (k = 1..=255); [0] unused,
    /// [256] infinite.
    thresholds: [f64; 257],
    /// The code at `i / BUCKETS`, where the search for a value in bucket i starts.
    start: Vec<u8>,
    gamma: f64,
}

/// Buckets of the start table: fine enough that one step almost always finishes the search,
/// small enough (16 KB) to stay in the first-level cache.
const BUCKETS: usize = 16384;

impl GammaEncoder {
    /// The encoder for display gamma `gamma` (> 0; 1 is linear).
    pub fn new(gamma: f64) -> Self {
        let gamma = if gamma > 0.0 && gamma.is_finite() {
            gamma
        } else {
            1.0
        };
        let mut enc = Self {
            thresholds: [f64::INFINITY; 257],
            start: Vec::new(),
            gamma,
        };
        // Each threshold lies within a few ulps of ((k − ½)/255)^γ: bracket it from there by
        // doubling steps on the bit patterns (ordered like the values on [0, 1]), then bisect.
        let one = 1.0f64.to_bits();
        for k in 1..256u32 {
            let code = |bits: u64| enc.formula(f64::from_bits(bits)) as u32;
            let guess = ((k as f64 - 0.5) / 255.0).powf(gamma).to_bits().min(one);
            let (mut lo, mut hi) = (guess, guess);
            let mut step = 1u64;
            while lo > 0 && code(lo) >= k {
                lo = lo.saturating_sub(step);
                step *= 2;
            }
            step = 1;
            while hi < one && code(hi) < k {
                hi = (hi + step).min(one);
                step *= 2;
            }
            // Now code(lo) < k ≤ code(hi) (or lo = 0, whose code is 0 < k).
            while hi - lo > 1 {
                let mid = lo + (hi - lo) / 2;
                if code(mid) >= k {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            enc.thresholds[k as usize] = f64::from_bits(hi);
        }
        // The code at each bucket's start: how many thresholds lie at or below it.
        let mut k = 0usize;
        enc.start = (0..BUCKETS)
            .map(|i| {
                let v = i as f64 / BUCKETS as f64;
                while enc.thresholds[k + 1] <= v {
                    k += 1;
                }
                k as u8
            })
            .collect();
        enc
    }

    /// The definition.
    fn formula(&self, linear: f64) -> u8 {
        (255.0 * linear.powf(1.0 / self.gamma)).round() as u8
    }

    /// The 8-bit code of linear value `linear` (clamped to [0, 1]).
    #[inline]
    pub fn encode(&self, linear: f64) -> u8 {
        let l = linear.clamp(0.0, 1.0);
        let bucket = ((l * BUCKETS as f64) as i32 as usize).min(BUCKETS - 1);
        let mut k = self.start[bucket] as usize;
        // One step without a branch, then the rare further ones (near black).
        k += (l >= self.thresholds[k + 1]) as usize;
        while l >= self.thresholds[k + 1] {
            k += 1;
        }
        k as u8
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn gamma_encoder_steps_exactly_where_the_formula_does() {
        for gamma in [1.0, 1.8, 2.2, 2.4] {
            let enc = GammaEncoder::new(gamma);
            for k in 1..256 {
                let t = enc.thresholds[k];
                let below = f64::from_bits(t.to_bits() - 1);
                assert_eq!(enc.encode(t), enc.formula(t), "γ {gamma} k {k}");
                assert_eq!(enc.encode(below), enc.formula(below), "γ {gamma} k {k}");
                assert_eq!(enc.formula(t), k as u8);
            }
            assert_eq!(enc.encode(0.0), 0);
            assert_eq!(enc.encode(1.0), 255);
            for (i, &code) in enc.start.iter().enumerate() {
                assert_eq!(
                    code,
                    enc.formula(i as f64 / BUCKETS as f64),
                    "γ {gamma} bucket {i}"
                );
            }
        }
    }

    proptest! {
        #[test]
        fn gamma_encoder_equals_the_formula(l in 0.0f64..=1.0, g in 0.5f64..3.0) {
            let enc = GammaEncoder::new(g);
            prop_assert_eq!(enc.encode(l), enc.formula(l));
        }
    }
}
