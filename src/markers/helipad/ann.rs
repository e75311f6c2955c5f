//! Paper 002's component classifier (section 4.3.1, after its reference [18] on sign
//! detection): a small neural network that tells the letter "H" among the binary image's
//! connected components, on the day path, before the outline test.
//!
//! Input: the component's square box (the bounding box grown to its longer side, centred)
//! resampled to 16×16 cells, each the fraction of the cell that is foreground in the binary image
//! (2×2 samples per cell). Network: 256 → 24 (ReLU) → 2, softmax over (other, letter).
//! Trained with candle like the CNN ([`crate::training::candle`]); weights are a flat little-endian f32 file
//! (w1 as 24×256, b1, w2 as 2×24, b2), committed as `letter.bin`.

use super::super::MarkerError;
use crate::cpu::vectorised;
use crate::image::ImageView;

/// Cells per side of the input.
pub const PATCH: usize = 16;
/// Hidden units.
pub const HIDDEN: usize = 24;
/// File magic.
const MAGIC: &[u8; 8] = b"TDANN01\n";
/// The committed weights.
const EMBEDDED: &[u8] = include_bytes!("letter.bin");

/// Number of f32 values in a weights file.
pub const fn parameter_count() -> usize {
    HIDDEN * PATCH * PATCH + HIDDEN + 2 * HIDDEN + 2
}

/// The trained classifier.
#[derive(Clone, Debug, PartialEq)]
pub struct LetterClassifier {
    w1: Vec<f32>,
    b1: Vec<f32>,
    w2: Vec<f32>,
    b2: Vec<f32>,
}

impl LetterClassifier {
    /// The committed weights.
    pub fn embedded() -> Result<Self, MarkerError> {
        Self::from_bytes(EMBEDDED)
    }

    /// Weights from a file's bytes.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, MarkerError> {
        let n = parameter_count();
        if bytes.len() != MAGIC.len() + 4 * n || &bytes[..MAGIC.len()] != MAGIC {
            return Err(MarkerError::Invalid {
                name: "letter classifier weights (bytes)",
                value: bytes.len() as f64,
                must: "the magic TDANN01 and the network's parameter count in f32",
            });
        }
        let v: Vec<f32> = bytes[MAGIC.len()..]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        Self::from_values(&v)
    }

    /// Weights from flat values in file order.
    pub fn from_values(v: &[f32]) -> Result<Self, MarkerError> {
        if v.len() != parameter_count() || v.iter().any(|x| !x.is_finite()) {
            return Err(MarkerError::Invalid {
                name: "letter classifier weights (values)",
                value: v.len() as f64,
                must: "finite, as many as the network has",
            });
        }
        let (w1, rest) = v.split_at(HIDDEN * PATCH * PATCH);
        let (b1, rest) = rest.split_at(HIDDEN);
        let (w2, b2) = rest.split_at(2 * HIDDEN);
        Ok(Self {
            w1: w1.to_vec(),
            b1: b1.to_vec(),
            w2: w2.to_vec(),
            b2: b2.to_vec(),
        })
    }

    /// The weights as a file's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        for x in self
            .w1
            .iter()
            .chain(&self.b1)
            .chain(&self.w2)
            .chain(&self.b2)
        {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out
    }

    /// Probability that the patch (16×16 values in [0, 1]) is the letter. Compiled for AVX2
    /// too ([`crate::cpu`]).
    pub fn letter_probability(&self, patch: &[f32]) -> f32 {
        forward(self, patch)
    }
}

vectorised! {
    /// [`LetterClassifier::letter_probability`].
    fn forward(net: &LetterClassifier, patch: &[f32]) -> f32 {
        if patch.len() != PATCH * PATCH {
            return 0.0;
        }
        let mut hidden = [0.0f32; HIDDEN];
        for (j, h) in hidden.iter_mut().enumerate() {
            let w = &net.w1[j * PATCH * PATCH..(j + 1) * PATCH * PATCH];
            *h = (dot(w, patch) + net.b1[j]).max(0.0);
        }
        let logit = |k: usize| {
            net.b2[k]
                + net.w2[k * HIDDEN..(k + 1) * HIDDEN]
                    .iter()
                    .zip(&hidden)
                    .map(|(a, b)| a * b)
                    .sum::<f32>()
        };
        let (other, letter) = (logit(0), logit(1));
        let m = other.max(letter);
        let (eo, el) = ((other - m).exp(), (letter - m).exp());
        el / (eo + el)
    }
}

/// The dot product of two equally long slices in eight running sums (one serial sum of 256
/// products waits on each addition; eight lanes vectorise), added pairwise at the end.
#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let quad = [
        acc[0] + acc[4],
        acc[1] + acc[5],
        acc[2] + acc[6],
        acc[3] + acc[7],
    ];
    (quad[0] + quad[2]) + (quad[1] + quad[3]) + tail
}

/// The classifier's input for the component whose bounding box is (c0, r0, c1, r1) (pixels,
/// exclusive ends) in `binary` (255 = foreground): its square box, 16×16 cells of foreground
/// fraction, into `out`.
pub fn component_patch(binary: &ImageView<'_, u8>, bbox: (f64, f64, f64, f64), out: &mut [f32]) {
    let (c0, r0, c1, r1) = bbox;
    let side = (c1 - c0).max(r1 - r0).max(1.0);
    let (u0, v0) = ((c0 + c1 - side) / 2.0, (r0 + r1 - side) / 2.0);
    let (w, h) = (binary.width() as i64, binary.height() as i64);
    let cell = side / PATCH as f64;
    // Two samples per cell along each axis, at a quarter and three quarters of it: the
    // columns (and rows) sampled are the same for every row (and column) of cells, so each
    // is floored once (−1 outside the image).
    let at = |origin: f64, k: usize, limit: i64| {
        let (cell_k, sub) = ((k / 2) as f64, [0.25, 0.75][k % 2]);
        let i = (origin + (cell_k + sub) * cell).floor() as i64;
        if (0..limit).contains(&i) {
            i as isize
        } else {
            -1
        }
    };
    let cols: [isize; 2 * PATCH] = std::array::from_fn(|k| at(u0, k, w));
    let rows: [isize; 2 * PATCH] = std::array::from_fn(|k| at(v0, k, h));
    for (cy, out_row) in out.chunks_exact_mut(PATCH).take(PATCH).enumerate() {
        let pair = [rows[2 * cy], rows[2 * cy + 1]];
        for (cx, o) in out_row.iter_mut().enumerate() {
            let mut on = 0u32;
            for &v in &pair {
                for &u in &cols[2 * cx..2 * cx + 2] {
                    if u >= 0 && v >= 0 && binary.at(u as usize, v as usize) > 0 {
                        on += 1;
                    }
                }
            }
            *o = on as f32 / 4.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::GrayImage;

    #[test]
    fn weights_round_trip_and_bad_files_are_refused() {
        let v: Vec<f32> = (0..parameter_count())
            .map(|i| (i % 7) as f32 * 0.01)
            .collect();
        let c = LetterClassifier::from_values(&v).unwrap();
        assert_eq!(LetterClassifier::from_bytes(&c.to_bytes()).unwrap(), c);
        assert!(LetterClassifier::from_bytes(b"TDANN01\n").is_err());
        assert!(LetterClassifier::from_values(&v[1..]).is_err());
        let p = c.letter_probability(&[0.5; PATCH * PATCH]);
        assert!((0.0..=1.0).contains(&p));
    }

    #[test]
    fn dot_in_eight_lanes_is_the_dot_product() {
        let a: Vec<f32> = (0..259).map(|i| ((i * 37) % 11) as f32 - 5.0).collect();
        let b: Vec<f32> = (0..259).map(|i| ((i * 13) % 7) as f32 * 0.5).collect();
        for n in [0, 3, 8, 256, 259] {
            let serial: f32 = a[..n].iter().zip(&b[..n]).map(|(x, y)| x * y).sum();
            assert_eq!(dot(&a[..n], &b[..n]), serial, "{n}");
        }
    }

    #[test]
    fn patch_is_the_foreground_fraction_of_the_square_box() {
        // A 10×20 bar: the square box is 20×20, the bar fills its middle half.
        let img = GrayImage::from_fn(40, 40, |c, r| {
            if (15..25).contains(&c) && (10..30).contains(&r) {
                255
            } else {
                0
            }
        });
        let mut out = [0.0f32; PATCH * PATCH];
        component_patch(&img.view(), (15.0, 10.0, 25.0, 30.0), &mut out);
        assert_eq!(out[8 * PATCH + 8], 1.0);
        assert_eq!(out[8 * PATCH], 0.0);
        let sum: f32 = out.iter().sum();
        assert!((sum - 128.0).abs() < 1e-3, "{sum}");
    }
}
