//! Paper 003's lightweight validator (section 5.2.3, after SqueezeNet): node 4 of the decision
//! tree, a binary marker/background classifier on a 56×56 region of interest.
//!
//! Layers (channels × size), ReLU after every convolution but the last:
//! - input 1×56×56, the region resampled and its gray levels stretched to [0, 1];
//! - C1: 3×3 convolution, stride 2, 16 filters → 16×28×28; P1: 2×2 max-pooling → 16×14×14;
//! - Fire1 (squeeze 6, expand 24 + 24) → 48×14×14; Fire2 (8, 32, 32) → 64×14×14;
//!   P2 → 64×7×7; Fire3 (12, 48, 48) → 96×7×7; P3 → 96×3×3; Fire4 (16, 48, 48) → 96×3×3;
//! - dropout 0.4 (training only); C2: 1×1 convolution to 2 channels; P4: average pooling;
//!   softmax over (background, marker).
//!
//! A Fire module is a 1×1 "squeeze" convolution followed by two "expand" convolutions, 1×1
//! and 3×3 (padding 1), whose outputs are concatenated along the channels. C1 has stride 2
//! like SqueezeNet's first layer; the input is a quarter of SqueezeNet's, so the filter counts
//! are the paper's reduced ones.
//!
//! This is the inference side, hand-written (a few loops over contiguous channel-major
//! buffers, about 1.4 M multiply-adds, reusing its buffers); the training side is
//! [`crate::training::candle`] (candle, behind the `train` feature). Weights are a flat little-endian f32
//! file in [`LAYERS`] order, each convolution's weights as (out, in, kh, kw) then its biases —
//! candle's layout; [`Validator::embedded`] loads the committed file.

use super::super::MarkerError;
use crate::cpu::vectorised;
use crate::image::{sample_bilinear, ImageView};

/// Input side, pixels.
pub const INPUT: usize = 56;
/// File magic.
const MAGIC: &[u8; 8] = b"TDVAL01\n";

/// One convolution of the network: (name, in, out, kernel, stride).
pub type LayerSpec = (&'static str, usize, usize, usize, usize);

/// The convolutions in file order.
pub const LAYERS: [LayerSpec; 14] = [
    ("c1", 1, 16, 3, 2),
    ("fire1.squeeze", 16, 6, 1, 1),
    ("fire1.expand1", 6, 24, 1, 1),
    ("fire1.expand3", 6, 24, 3, 1),
    ("fire2.squeeze", 48, 8, 1, 1),
    ("fire2.expand1", 8, 32, 1, 1),
    ("fire2.expand3", 8, 32, 3, 1),
    ("fire3.squeeze", 64, 12, 1, 1),
    ("fire3.expand1", 12, 48, 1, 1),
    ("fire3.expand3", 12, 48, 3, 1),
    ("fire4.squeeze", 96, 16, 1, 1),
    ("fire4.expand1", 16, 48, 1, 1),
    ("fire4.expand3", 16, 48, 3, 1),
    ("c2", 96, 2, 1, 1),
];

/// Number of f32 values in a weights file.
pub fn parameter_count() -> usize {
    LAYERS
        .iter()
        .map(|&(_, i, o, k, _)| o * i * k * k + o)
        .sum()
}

/// The committed weights, trained by `touchdown train-validator`.
const EMBEDDED: &[u8] = include_bytes!("validator.bin");

fn bad_weights(value: f64) -> MarkerError {
    MarkerError::Invalid {
        name: "validator weights",
        value,
        must: "the magic TDVAL01 and the network's parameter count of finite f32",
    }
}

/// One convolution's weights.
#[derive(Clone, Debug, PartialEq)]
struct Conv {
    cin: usize,
    cout: usize,
    k: usize,
    stride: usize,
    w: Vec<f32>,
    b: Vec<f32>,
}

impl Conv {
    /// Output side for an input `size` pixels square (zero padding k/2).
    fn out_size(&self, size: usize) -> usize {
        (size + 2 * (self.k / 2) - self.k) / self.stride + 1
    }
}

/// The trained validator.
#[derive(Clone, Debug, PartialEq)]
pub struct Validator {
    convs: Vec<Conv>,
}

/// Reusable activations of one forward pass.
#[derive(Clone, Debug, Default)]
pub struct ValidatorScratch {
    a: Vec<f32>,
    b: Vec<f32>,
    s: Vec<f32>,
    cols: Vec<f32>,
}

impl Validator {
    /// The committed weights.
    pub fn embedded() -> Result<Self, MarkerError> {
        Self::from_bytes(EMBEDDED)
    }

    /// Weights from a file's bytes: [`MAGIC`], then [`parameter_count`] little-endian f32.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, MarkerError> {
        if bytes.len() != MAGIC.len() + 4 * parameter_count() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(bad_weights(bytes.len() as f64));
        }
        let values: Vec<f32> = bytes[MAGIC.len()..]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        Self::from_values(&values)
    }

    /// Weights from flat values in file order (what the trainer exports).
    pub fn from_values(values: &[f32]) -> Result<Self, MarkerError> {
        if values.len() != parameter_count() {
            return Err(bad_weights(values.len() as f64));
        }
        if values.iter().any(|v| !v.is_finite()) {
            return Err(bad_weights(f64::NAN));
        }
        let mut rest = values;
        let mut convs = Vec::with_capacity(LAYERS.len());
        for &(_, cin, cout, k, stride) in &LAYERS {
            let (w, tail) = rest.split_at(cout * cin * k * k);
            let (b, tail) = tail.split_at(cout);
            rest = tail;
            convs.push(Conv {
                cin,
                cout,
                k,
                stride,
                w: w.to_vec(),
                b: b.to_vec(),
            });
        }
        Ok(Self { convs })
    }

    /// The weights as a file's bytes (the inverse of [`Self::from_bytes`]).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        for c in &self.convs {
            for v in c.w.iter().chain(&c.b) {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        out
    }

    /// Probability that `input` (56×56, row-major, values in [0, 1]) shows the marker.
    pub fn marker_probability(&self, input: &[f32], s: &mut ValidatorScratch) -> f32 {
        if input.len() != INPUT * INPUT {
            return 0.0;
        }
        let c = &self.convs;
        // C1 + P1.
        s.a.resize(c[0].cout * c[0].out_size(INPUT).pow(2), 0.0);
        let mut size = conv(&c[0], input, INPUT, &mut s.cols, &mut s.a, true);
        size = maxpool(&s.a, c[0].cout, size, &mut s.b);
        // Fire1, Fire2 (14×14), P2, Fire3 (7×7), P3, Fire4 (3×3). `fire` reads its input from
        // a buffer it does not write, so the activations alternate between `a` and `b`.
        let mut a = std::mem::take(&mut s.a);
        let mut b = std::mem::take(&mut s.b);
        let mut ch = fire(&c[1..4], &b, size, s, &mut a);
        ch = fire(&c[4..7], &a[..ch * size * size], size, s, &mut b);
        size = maxpool(&b, ch, size, &mut a);
        ch = fire(&c[7..10], &a[..ch * size * size], size, s, &mut b);
        size = maxpool(&b, ch, size, &mut a);
        ch = fire(&c[10..13], &a[..ch * size * size], size, s, &mut b);
        // C2 without ReLU, P4, softmax.
        debug_assert_eq!(ch, c[13].cin);
        let area = size * size;
        a.resize(c[13].cout * area, 0.0);
        conv(&c[13], &b[..ch * area], size, &mut s.cols, &mut a, false);
        s.a = a;
        s.b = b;
        let mean = |k: usize| s.a[k * area..(k + 1) * area].iter().sum::<f32>() / area as f32;
        let (bg, mk) = (mean(0), mean(1));
        let m = bg.max(mk);
        let (eb, em) = ((bg - m).exp(), (mk - m).exp());
        em / (eb + em)
    }
}

vectorised! {
    /// A convolution with zero padding k/2 on `input` (cin × size × size) into the first
    /// cout × osize² values of `out`; returns the output size osize. A k×k convolution first
    /// copies its input patches into `cols` (im2col: row (i, ky, kx) holds that tap's input
    /// value for every output pixel), so that every layer runs as the same multiply-add over
    /// whole contiguous planes ([`multiply_planes`]), which the compiler vectorises (compiled
    /// for AVX2 too, [`crate::cpu`]).
    fn conv(
        c: &Conv,
        input: &[f32],
        size: usize,
        cols: &mut Vec<f32>,
        out: &mut [f32],
        relu: bool,
    ) -> usize {
        let pad = c.k / 2;
        let osize = c.out_size(size);
        let oarea = osize * osize;
        let taps = c.cin * c.k * c.k;
        let src: &[f32] = if c.k == 1 && c.stride == 1 {
            input
        } else {
            cols.clear();
            cols.resize(taps * oarea, 0.0);
            // Output columns ox whose input column ox·stride + kx − pad is inside: [lo, hi).
            let inside = |kx: usize| {
                let lo = pad.saturating_sub(kx).div_ceil(c.stride);
                let hi = ((size + pad - kx).div_ceil(c.stride)).min(osize);
                (lo, hi.max(lo))
            };
            for i in 0..c.cin {
                let plane = &input[i * size * size..(i + 1) * size * size];
                for ky in 0..c.k {
                    for kx in 0..c.k {
                        let row0 = ((i * c.k + ky) * c.k + kx) * oarea;
                        let dst = &mut cols[row0..row0 + oarea];
                        let (lo, hi) = inside(kx);
                        for oy in 0..osize {
                            let iy = (oy * c.stride + ky) as isize - pad as isize;
                            if iy < 0 || iy >= size as isize {
                                continue;
                            }
                            let line = &plane[iy as usize * size..(iy as usize + 1) * size];
                            let out_row = &mut dst[oy * osize + lo..oy * osize + hi];
                            let first = lo * c.stride + kx - pad;
                            for (d, &v) in out_row
                                .iter_mut()
                                .zip(line[first..].iter().step_by(c.stride))
                            {
                                *d = v;
                            }
                        }
                    }
                }
            }
            cols
        };
        let out = &mut out[..c.cout * oarea];
        multiply_planes(&c.w, &c.b, src, taps, oarea, out);
        if relu {
            out.iter_mut().for_each(|v| *v = v.max(0.0));
        }
        osize
    }
}

/// Output channels [`multiply_planes`] computes together.
const BLOCK_CHANNELS: usize = 4;
/// Output pixels [`multiply_planes`] computes together (one AVX2 register of f32).
const BLOCK_PIXELS: usize = 8;

/// out[o] = b[o] + Σ_j w[o, j]·src[j] over planes of `area` pixels, `taps` of them in `src`:
/// four channels and eight pixels at a time, their sums in registers, so that each input value
/// loaded serves four channels and no partial sum goes through memory. Each sum is taken in the
/// same order (bias, then taps 0, 1, …), so the result does not depend on the blocking.
#[inline(always)]
fn multiply_planes(w: &[f32], b: &[f32], src: &[f32], taps: usize, area: usize, out: &mut [f32]) {
    let cout = b.len();
    for o in (0..cout).step_by(BLOCK_CHANNELS) {
        let rows = (cout - o).min(BLOCK_CHANNELS);
        // Past the last channel the block repeats it, and those sums are not stored.
        let ch = |r: usize| o + r.min(rows - 1);
        let wr: [&[f32]; BLOCK_CHANNELS] = std::array::from_fn(|r| &w[ch(r) * taps..][..taps]);
        let bias: [f32; BLOCK_CHANNELS] = std::array::from_fn(|r| b[ch(r)]);
        for p in (0..area).step_by(BLOCK_PIXELS) {
            let n = (area - p).min(BLOCK_PIXELS);
            // A block past the end of its plane reads the next plane's first pixels, whose
            // sums are not stored; only the last plane's is copied out and padded.
            let acc = pixel_block(wr, bias, taps, |j| match src.get(j * area + p..) {
                Some(rest) if rest.len() >= BLOCK_PIXELS => {
                    rest[..BLOCK_PIXELS].try_into().expect("a full block")
                }
                _ => {
                    let mut x = [0.0; BLOCK_PIXELS];
                    x[..n].copy_from_slice(&src[j * area + p..][..n]);
                    x
                }
            });
            for (r, a) in acc.iter().enumerate().take(rows) {
                let dst = &mut out[(o + r) * area + p..][..n];
                if let Ok(full) = <&mut [f32; BLOCK_PIXELS]>::try_from(&mut *dst) {
                    *full = *a; // a fixed-size copy, not a call to memcpy
                } else {
                    dst.copy_from_slice(&a[..n]);
                }
            }
        }
    }
}

/// One block of [`multiply_planes`]: the sums of four channels over eight pixels, tap `j`'s
/// pixels from `x(j)`.
#[inline(always)]
fn pixel_block(
    wr: [&[f32]; BLOCK_CHANNELS],
    bias: [f32; BLOCK_CHANNELS],
    taps: usize,
    x: impl Fn(usize) -> [f32; BLOCK_PIXELS],
) -> [[f32; BLOCK_PIXELS]; BLOCK_CHANNELS] {
    let mut acc = bias.map(|v| [v; BLOCK_PIXELS]);
    for j in 0..taps {
        let x = x(j);
        for (a, wr) in acc.iter_mut().zip(&wr) {
            let wv = wr[j];
            for (s, &v) in a.iter_mut().zip(&x) {
                *s += wv * v;
            }
        }
    }
    acc
}

/// 2×2 max-pooling with stride 2 (the last odd row and column dropped, as PyTorch and candle
/// do); returns the output size.
fn maxpool(input: &[f32], ch: usize, size: usize, out: &mut Vec<f32>) -> usize {
    let o = size / 2;
    out.clear();
    out.resize(ch * o * o, 0.0);
    for c in 0..ch {
        let src = &input[c * size * size..(c + 1) * size * size];
        for y in 0..o {
            for x in 0..o {
                let p = |dy: usize, dx: usize| src[(2 * y + dy) * size + 2 * x + dx];
                out[(c * o + y) * o + x] = p(0, 0).max(p(0, 1)).max(p(1, 0)).max(p(1, 1));
            }
        }
    }
    o
}

/// A Fire module (squeeze, expand 1×1, expand 3×3, concatenated) into `out`; `sq` and `e`
/// are work buffers. Returns the output channels.
fn fire(
    c: &[Conv],
    input: &[f32],
    size: usize,
    s: &mut ValidatorScratch,
    out: &mut Vec<f32>,
) -> usize {
    let area = size * size;
    s.s.resize(c[0].cout * area, 0.0);
    conv(&c[0], input, size, &mut s.cols, &mut s.s, true);
    // The two expansions straight into their halves of the concatenation.
    let (e1, e3) = (c[1].cout, c[2].cout);
    out.resize((e1 + e3) * area, 0.0);
    let (first, second) = out[..(e1 + e3) * area].split_at_mut(e1 * area);
    conv(&c[1], &s.s, size, &mut s.cols, first, true);
    conv(&c[2], &s.s, size, &mut s.cols, second, true);
    e1 + e3
}

/// Resamples the box (u0, v0, u1, v1) of `img` to the network's 56×56 input (bilinear, at
/// pixel centres) and stretches its gray levels to [0, 1] (a flat region gives zeros).
pub fn roi_input(img: &ImageView<'_, u8>, bbox: (f64, f64, f64, f64), out: &mut [f32]) {
    let (u0, v0, u1, v1) = bbox;
    let (w, h) = (img.width() as f64 - 1.0, img.height() as f64 - 1.0);
    let n = INPUT as f64;
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for (k, o) in out.iter_mut().enumerate().take(INPUT * INPUT) {
        let (c, r) = ((k % INPUT) as f64, (k / INPUT) as f64);
        let u = (u0 + (c + 0.5) / n * (u1 - u0) - 0.5).clamp(0.0, w.max(0.0));
        let v = (v0 + (r + 0.5) / n * (v1 - v0) - 0.5).clamp(0.0, h.max(0.0));
        let x = sample_bilinear(img, u, v) as f32;
        lo = lo.min(x);
        hi = hi.max(x);
        *o = x;
    }
    let span = hi - lo;
    for o in out.iter_mut().take(INPUT * INPUT) {
        *o = if span > 1e-3 { (*o - lo) / span } else { 0.0 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The convolution as its definition: every output pixel's sum over taps, zero outside.
    fn direct(c: &Conv, input: &[f32], size: usize) -> Vec<f32> {
        let (pad, osize) = (c.k as isize / 2, c.out_size(size));
        let mut out = vec![0.0; c.cout * osize * osize];
        for o in 0..c.cout {
            for oy in 0..osize {
                for ox in 0..osize {
                    let mut sum = c.b[o];
                    for i in 0..c.cin {
                        for ky in 0..c.k {
                            for kx in 0..c.k {
                                let iy = (oy * c.stride + ky) as isize - pad;
                                let ix = (ox * c.stride + kx) as isize - pad;
                                let inside = (0..size as isize).contains(&iy)
                                    && (0..size as isize).contains(&ix);
                                let x = if inside {
                                    input[(i * size + iy as usize) * size + ix as usize]
                                } else {
                                    0.0
                                };
                                sum += c.w[((o * c.cin + i) * c.k + ky) * c.k + kx] * x;
                            }
                        }
                    }
                    out[(o * osize + oy) * osize + ox] = sum;
                }
            }
        }
        out
    }

    #[test]
    fn convolutions_match_their_definition_in_both_versions() {
        let mut rng = crate::random::SplitMix64::new(3);
        for &(cin, cout, k, stride, size) in &[
            (1, 16, 3, 2, 13),
            (3, 6, 1, 1, 7),
            (5, 9, 3, 1, 7),
            (4, 2, 1, 1, 3),
            (2, 5, 3, 1, 3),
            (2, 3, 3, 2, 14),
        ] {
            let mut values =
                |n: usize| -> Vec<f32> { (0..n).map(|_| rng.range(-1.0, 1.0) as f32).collect() };
            let c = Conv {
                cin,
                cout,
                k,
                stride,
                w: values(cout * cin * k * k),
                b: values(cout),
            };
            let input = values(cin * size * size);
            let want = direct(&c, &input, size);
            for portable in [false, true] {
                let mut out = vec![0.0; want.len()];
                let mut cols = Vec::new();
                let mut run = || conv(&c, &input, size, &mut cols, &mut out, false);
                let osize = if portable {
                    crate::cpu::portable(run)
                } else {
                    run()
                };
                assert_eq!(osize, c.out_size(size));
                for (a, b) in out.iter().zip(&want) {
                    // The same products, summed in another order by the im2col layout.
                    assert!((a - b).abs() < 1e-5, "{a} vs {b}, k {k} stride {stride}");
                }
            }
        }
    }

    #[test]
    fn the_validator_gives_the_same_in_both_versions() {
        let v = Validator::embedded().unwrap();
        let mut s = ValidatorScratch::default();
        let mut rng = crate::random::SplitMix64::new(9);
        for _ in 0..4 {
            let input: Vec<f32> = (0..INPUT * INPUT)
                .map(|_| rng.range(0.0, 1.0) as f32)
                .collect();
            let wide = v.marker_probability(&input, &mut s);
            let narrow = crate::cpu::portable(|| v.marker_probability(&input, &mut s));
            assert_eq!(wide.to_bits(), narrow.to_bits());
        }
    }
}
