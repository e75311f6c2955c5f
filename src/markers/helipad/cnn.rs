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
//! [`crate::train`] (candle, behind the `train` feature). Weights are a flat little-endian f32
//! file in [`LAYERS`] order, each convolution's weights as (out, in, kh, kw) then its biases —
//! candle's layout; [`Validator::embedded`] loads the committed file.

use super::super::MarkerError;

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
    e: Vec<f32>,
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

/// A convolution with zero padding k/2 on `input` (cin × size × size) into `out`; returns the
/// output size. A k×k convolution first copies its input patches into `cols` (im2col: row
/// (i, ky, kx) holds that tap's input value for every output pixel), so that every layer runs
/// as the same multiply-add over whole contiguous planes, which the compiler vectorises.
fn conv(
    c: &Conv,
    input: &[f32],
    size: usize,
    cols: &mut Vec<f32>,
    out: &mut Vec<f32>,
    relu: bool,
) -> usize {
    let pad = c.k / 2;
    let osize = (size + 2 * pad - c.k) / c.stride + 1;
    let oarea = osize * osize;
    let taps = c.cin * c.k * c.k;
    let src: &[f32] = if c.k == 1 && c.stride == 1 {
        input
    } else {
        cols.clear();
        cols.resize(taps * oarea, 0.0);
        for i in 0..c.cin {
            let plane = &input[i * size * size..(i + 1) * size * size];
            for ky in 0..c.k {
                for kx in 0..c.k {
                    let row0 = ((i * c.k + ky) * c.k + kx) * oarea;
                    let dst = &mut cols[row0..row0 + oarea];
                    for oy in 0..osize {
                        let iy = (oy * c.stride + ky) as isize - pad as isize;
                        if iy < 0 || iy >= size as isize {
                            continue;
                        }
                        let line = &plane[iy as usize * size..(iy as usize + 1) * size];
                        for ox in 0..osize {
                            let ix = (ox * c.stride + kx) as isize - pad as isize;
                            if ix >= 0 && ix < size as isize {
                                dst[oy * osize + ox] = line[ix as usize];
                            }
                        }
                    }
                }
            }
        }
        cols
    };
    out.clear();
    out.resize(c.cout * oarea, 0.0);
    // out[o] = b[o] + Σ_j w[o, j]·src[j]: one multiply-add per (o, j) over the whole plane.
    for o in 0..c.cout {
        let dst = &mut out[o * oarea..(o + 1) * oarea];
        dst.fill(c.b[o]);
        for j in 0..taps {
            let w = c.w[o * taps + j];
            for (d, &x) in dst.iter_mut().zip(&src[j * oarea..(j + 1) * oarea]) {
                *d += w * x;
            }
        }
    }
    if relu {
        out.iter_mut().for_each(|v| *v = v.max(0.0));
    }
    osize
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
    conv(&c[0], input, size, &mut s.cols, &mut s.s, true);
    let area = size * size;
    let (e1, e3) = (c[1].cout, c[2].cout);
    out.clear();
    out.resize((e1 + e3) * area, 0.0);
    conv(&c[1], &s.s, size, &mut s.cols, &mut s.e, true);
    out[..e1 * area].copy_from_slice(&s.e);
    conv(&c[2], &s.s, size, &mut s.cols, &mut s.e, true);
    out[e1 * area..].copy_from_slice(&s.e);
    e1 + e3
}
