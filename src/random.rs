//! Deterministic pseudo-random numbers for RANSAC sampling, the renderer's noise and tests.
//!
//! SplitMix64 (Steele, Lea & Flood, "Fast splittable pseudorandom number generators", OOPSLA
//! 2014): tiny, fast, and reproducible from a seed on every platform, which is what a renderer
//! with ground truth needs. Not for cryptography.

/// A SplitMix64 stream.
#[derive(Clone, Debug)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A stream from a seed; equal seeds give equal streams.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        // Through i64: the value is below 2⁵³ either way, and x86-64 converts i64 in one
        // instruction but u64 in several.
        (self.next_u64() >> 11) as i64 as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    #[inline]
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform integer in 0..n (n > 0).
    #[inline]
    pub fn below(&mut self, n: usize) -> usize {
        debug_assert!(n > 0);
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }

    /// Standard normal (Box–Muller).
    pub fn gaussian(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// Standard normal by the ziggurat method (Marsaglia & Tsang 2000, in Doornik's 2005
    /// formulation with 128 layers): one random word and a comparison for 98.8% of draws, no
    /// logarithm or trigonometry, which is what a renderer drawing two per pixel needs.
    #[inline]
    pub fn normal(&mut self) -> f64 {
        let z = ziggurat();
        let bits = self.next_u64();
        let layer = (bits & 0x7F) as usize;
        // The top 53 bits: u uniform in [−1, 1).
        let u = 2.0 * ((bits >> 11) as i64 as f64 * (1.0 / (1u64 << 53) as f64)) - 1.0;
        if u.abs() < z.ratio[layer] {
            return u * z.x[layer];
        }
        self.normal_rare(z, layer, u)
    }

    /// The ziggurat's 1.2% of draws that fall outside their layer's rectangle (out of line,
    /// so that the common path inlines): the base layer's tail or a wedge test, else a new draw.
    #[cold]
    #[inline(never)]
    fn normal_rare(&mut self, z: &Ziggurat, mut layer: usize, mut u: f64) -> f64 {
        loop {
            if layer == 0 {
                // The tail beyond R (Marsaglia 1964).
                let tail = loop {
                    let a = -(1.0 - self.uniform()).ln() / ZIGGURAT_R;
                    let b = -(1.0 - self.uniform()).ln();
                    if 2.0 * b > a * a {
                        break ZIGGURAT_R + a;
                    }
                };
                return if u < 0.0 { -tail } else { tail };
            }
            // The wedge between the layer's rectangle and the density.
            let x = u * z.x[layer];
            let f0 = (-0.5 * (z.x[layer] * z.x[layer] - x * x)).exp();
            let f1 = (-0.5 * (z.x[layer + 1] * z.x[layer + 1] - x * x)).exp();
            if f1 + self.uniform() * (f0 - f1) < 1.0 {
                return x;
            }
            let bits = self.next_u64();
            layer = (bits & 0x7F) as usize;
            u = 2.0 * ((bits >> 11) as i64 as f64 * (1.0 / (1u64 << 53) as f64)) - 1.0;
            if u.abs() < z.ratio[layer] {
                return u * z.x[layer];
            }
        }
    }

    /// Poisson-distributed count with mean `lambda` (Knuth's method for small means, a rounded
    /// normal approximation above 30).
    pub fn poisson(&mut self, lambda: f64) -> f64 {
        if !(lambda > 0.0) {
            return 0.0;
        }
        if lambda > 30.0 {
            return (lambda + lambda.sqrt() * self.gaussian()).round().max(0.0);
        }
        let l = (-lambda).exp();
        let mut k = 0.0;
        let mut p = 1.0;
        loop {
            p *= self.uniform();
            if p <= l {
                return k;
            }
            k += 1.0;
        }
    }
}

/// Right edge of the ziggurat's base layer, and the area of each layer.
const ZIGGURAT_R: f64 = 3.442_619_855_899;
const ZIGGURAT_V: f64 = 9.912_563_035_262_17e-3;
const ZIGGURAT_LAYERS: usize = 128;

/// Layer edges x[i] (x[0] the base layer's equivalent width, x[128] = 0) and the ratios
/// x[i+1]/x[i] below which a point is inside layer i's rectangle.
struct Ziggurat {
    x: [f64; ZIGGURAT_LAYERS + 1],
    ratio: [f64; ZIGGURAT_LAYERS],
}

fn ziggurat() -> &'static Ziggurat {
    static TABLE: std::sync::OnceLock<Ziggurat> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut x = [0.0; ZIGGURAT_LAYERS + 1];
        let mut f = (-0.5 * ZIGGURAT_R * ZIGGURAT_R).exp();
        x[0] = ZIGGURAT_V / f;
        x[1] = ZIGGURAT_R;
        for i in 2..ZIGGURAT_LAYERS {
            x[i] = (-2.0 * (ZIGGURAT_V / x[i - 1] + f).ln()).sqrt();
            f = (-0.5 * x[i] * x[i]).exp();
        }
        x[ZIGGURAT_LAYERS] = 0.0;
        let ratio = std::array::from_fn(|i| x[i + 1] / x[i]);
        Ziggurat { x, ratio }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_and_poisson_moments() {
        let mut rng = SplitMix64::new(7);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| rng.gaussian()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.01 && (var - 1.0).abs() < 0.01,
            "{mean} {var}"
        );
        for lambda in [3.0, 50.0] {
            let ks: Vec<f64> = (0..n).map(|_| rng.poisson(lambda)).collect();
            let m = ks.iter().sum::<f64>() / n as f64;
            let v = ks.iter().map(|k| (k - m).powi(2)).sum::<f64>() / n as f64;
            assert!(
                (m - lambda).abs() < 0.05 * lambda.sqrt(),
                "{lambda}: mean {m}"
            );
            assert!((v / lambda - 1.0).abs() < 0.03, "{lambda}: var {v}");
        }
    }

    #[test]
    fn ziggurat_normals_follow_the_normal_law() {
        let mut rng = SplitMix64::new(11);
        let n = 400_000;
        let xs: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let n = n as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        let kurtosis = xs.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n / (var * var);
        assert!(
            mean.abs() < 0.01 && (var - 1.0).abs() < 0.01,
            "{mean} {var}"
        );
        assert!((kurtosis - 3.0).abs() < 0.05, "kurtosis {kurtosis}");
        // The CDF at a few points, the tails beyond the base layer (R = 3.44) included.
        for (z, p) in [
            (-2.0, 0.022_750),
            (-1.0, 0.158_655),
            (0.0, 0.5),
            (0.5, 0.691_462),
            (1.5, 0.933_193),
            (3.0, 0.998_650),
        ] {
            let below = xs.iter().filter(|&&x| x < z).count() as f64 / n;
            let sigma = (p * (1.0 - p) / n).sqrt();
            assert!(
                (below - p).abs() < 5.0 * sigma + 1e-4,
                "P(Z < {z}) = {below}, want {p}"
            );
        }
        let tail = xs.iter().filter(|x| x.abs() > 3.5).count() as f64 / n;
        assert!(
            (tail / 4.652e-4 - 1.0).abs() < 0.25,
            "P(|Z| > 3.5) = {tail}"
        );
    }

    #[test]
    fn below_stays_in_range() {
        let mut rng = SplitMix64::new(1);
        assert!((0..1000).all(|_| rng.below(3) < 3));
    }
}
