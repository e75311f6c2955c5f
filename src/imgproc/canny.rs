//! Canny edges (Canny 1986): Sobel gradient, non-maximum suppression along the gradient
//! direction, hysteresis between a low and a high threshold.
//!
//! Paper 000 tuned its thresholds by hand for each light condition; here they adapt to the
//! frame: the high threshold is the [`CannyParams::high_quantile`] of the gradient magnitudes
//! that survive non-maximum suppression (floored at [`CannyParams::min_high`]), and the low one
//! a fixed fraction of it. Pixels below the lowest possible low threshold
//! (`min_high · low_ratio`) can never be edges and are left out of suppression and of the
//! quantile, which halves the work on textured ground. Of the rest, only those at or above
//! `min_high` can seed or move the quantile above `min_high`: they are listed, the others just
//! counted (on the benchmarks' grass 2,449 of 31,508 survivors are listed; Canny 0.47 →
//! 0.39 ms at 640×480). A frame with twice the contrast gets twice the thresholds, so the same
//! edges come out.

use super::next_nonzero;
use crate::cpu::vectorised;
use crate::image::{GrayImage, ImageView};

/// Parameters of [`canny`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CannyParams {
    /// Quantile of the suppressed gradient magnitudes (those above `min_high · low_ratio`) used
    /// as the high threshold (default 0.8).
    pub high_quantile: f64,
    /// Low threshold as a fraction of the high one (default 0.4).
    pub low_ratio: f64,
    /// Floor of the high threshold, in Sobel units (|Gx| + |Gy| of a step of 1 gray level is 4;
    /// default 40: steps fainter than about 10 gray levels are ignored).
    pub min_high: f64,
}

impl Default for CannyParams {
    fn default() -> Self {
        Self {
            high_quantile: 0.8,
            low_ratio: 0.4,
            min_high: 40.0,
        }
    }
}

/// Reusable buffers of [`canny`].
#[derive(Clone, Debug, Default)]
pub struct CannyScratch {
    magnitude: Vec<u16>,
    /// Per pixel: 0 (not a maximum above the floor), or [`SURVIVOR`] with [`TALL`] or not,
    /// or [`EDGE`] once hysteresis made it one.
    state: Vec<u8>,
    /// Quantised gradient direction of two rows (the one suppressed and the next).
    dirs: Vec<u8>,
    /// The tall survivors of the last frame, in raster order (the first ones; one slot per
    /// pixel).
    tall: Vec<u32>,
    /// The frame size the buffers were zeroed for.
    size: (usize, usize),
    /// Every edge pixel of the last frame, in the order hysteresis reached them (its queue),
    /// or in raster order once [`CannyScratch::edge_pixels_in_raster_order`] sorted them.
    edge_pixels: Vec<u32>,
    sort_tmp: Vec<u32>,
    histogram: Vec<u32>,
    /// What [`canny_suppress`] left for [`canny_hysteresis`] besides the tall list and their
    /// `histogram`: the survivors, how many are tall, and the floor of the high threshold it
    /// listed them for.
    survivors: u32,
    n_tall: usize,
    suppressed_min_high: f64,
    /// Whether `edge_pixels` are marked in the state (a hysteresis ran since suppression).
    marked: bool,
}

/// Edge map of `view` into `out` (255 = edge): [`canny_suppress`], then [`canny_hysteresis`]
/// with the same parameters. Pixels on the image border are never edges.
pub fn canny(
    view: &ImageView<'_, u8>,
    params: &CannyParams,
    scratch: &mut CannyScratch,
    out: &mut GrayImage,
) {
    canny_suppress(view, params, scratch);
    canny_hysteresis(params, scratch, out);
}

vectorised! {
    /// Canny's gradient and non-maximum suppression of `view` into `scratch`, for
    /// [`canny_hysteresis`] to threshold (once or more). Compiled for AVX2 too
    /// ([`crate::cpu`]).
    pub fn canny_suppress(
        view: &ImageView<'_, u8>,
        params: &CannyParams,
        scratch: &mut CannyScratch,
    ) {
        let (w, h) = (view.width(), view.height());
        scratch.edge_pixels.clear();
        scratch.marked = false;
        scratch.survivors = 0;
        scratch.n_tall = 0;
        scratch.suppressed_min_high = params.min_high;
        if w < 3 || h < 3 {
            scratch.size = (w, h);
            return;
        }
        let n = w * h;
        // The passes below write every interior pixel of these each frame and never a border
        // one, so the buffers are zeroed only when the frame size changes.
        if scratch.size != (w, h) {
            scratch.size = (w, h);
            scratch.state.clear();
            scratch.state.resize(n, 0);
            scratch.dirs.clear();
            scratch.dirs.resize(2 * w, 0);
            scratch.magnitude.clear();
            scratch.magnitude.resize(n, 0);
            scratch.tall.clear();
            scratch.tall.resize(n, 0);
        }
        // Below the lowest possible low threshold nothing can become an edge.
        let floor = (params.min_high * params.low_ratio.clamp(0.0, 1.0)).max(1.0) as u16;
        // Survivors at or above the floor of the high threshold ("tall") are the only ones
        // that can seed, and the only ones the quantile needs counted one by one: the others
        // all lie below any high threshold and are simply counted (see `thresholds`).
        // In 16 bits, like the magnitudes (which stay below 2040, so the clamp changes nothing).
        let tall_min = if params.min_high > 0.0 {
            at_least(params.min_high).min(u32::from(u16::MAX)) as u16
        } else {
            0
        };
        // `tall` has room for every pixel, so it is written without a capacity check. A slice,
        // not the Vec: through the Vec the loop reloaded its pointer and length from memory
        // after every store.
        let tall = &mut scratch.tall[..];
        let (mut survivors, mut n_tall) = (0u32, 0usize);
        // One pass down the frame: the gradient of row r, then the suppression of row r − 1,
        // whose three rows of magnitudes are then the last ones written (still in cache at any
        // frame size). Directions are needed only for the row being suppressed: two rows of
        // them, used in turn.
        for r in 1..h {
            if r < h - 1 {
                // Sobel with |Gx| + |Gy| and the gradient direction quantised to 4 (see
                // `canny_reference`).
                let (up, mid, down) = (view.row(r - 1), view.row(r), view.row(r + 1));
                let mag = &mut scratch.magnitude[r * w..(r + 1) * w];
                let dir = &mut scratch.dirs[(r & 1) * w..((r & 1) + 1) * w];
                // In 16-bit lanes (twice as many per instruction as 32-bit ones): |Gx|, |Gy| ≤
                // 1020.
                for c in 1..w - 1 {
                    let (ul, uc, ur) = (up[c - 1] as i16, up[c] as i16, up[c + 1] as i16);
                    let (ml, mr) = (mid[c - 1] as i16, mid[c + 1] as i16);
                    let (dl, dc, dr) = (down[c - 1] as i16, down[c] as i16, down[c + 1] as i16);
                    let gx = (ur + 2 * mr + dr) - (ul + 2 * ml + dl);
                    let gy = (dl + 2 * dc + dr) - (ul + 2 * uc + ur);
                    let (ax, ay) = (gx.unsigned_abs(), gy.unsigned_abs());
                    mag[c] = ax + ay;
                    dir[c] = if below_22_5_degrees(ay, ax) {
                        0
                    } else if below_22_5_degrees(ax, ay) {
                        2
                    } else if (gx > 0) == (gy > 0) {
                        1
                    } else {
                        3
                    };
                }
            }
            if r < 2 {
                continue;
            }
            // Non-maximum suppression of row r − 1 with the neighbour offset looked up by
            // direction, without branches on the data (on textured ground they mispredict about
            // every other pixel): each pixel compares with both neighbours of all four
            // directions and keeps the pair its direction selects. The state is `SURVIVOR`
            // for a maximum at or above the floor, with `TALL` too at or above `tall_min`.
            let r = r - 1;
            let mag = &scratch.magnitude;
            let (up, mid, down) = (
                &mag[(r - 1) * w..r * w],
                &mag[r * w..(r + 1) * w],
                &mag[(r + 1) * w..(r + 2) * w],
            );
            let dirs = &scratch.dirs[(r & 1) * w..((r & 1) + 1) * w];
            let state = &mut scratch.state[r * w..(r + 1) * w];
            for c in 1..w - 1 {
                let (m, d) = (mid[c], dirs[c]);
                // Direction 0: left/right; 1: up-left/down-right (offset w + 1); 2: up/down;
                // 3: up-right/down-left (offset w − 1). Element-wise masks, so it vectorises.
                let peak = |before: u16, after: u16| (m > before) & (m >= after);
                let keep = (d == 0) & peak(mid[c - 1], mid[c + 1])
                    | (d == 1) & peak(up[c - 1], down[c + 1])
                    | (d == 2) & peak(up[c], down[c])
                    | (d == 3) & peak(up[c + 1], down[c - 1]);
                let survivor = keep & (m >= floor);
                let is_tall = survivor & (m >= tall_min);
                state[c] = (survivor as u8 * SURVIVOR) | (is_tall as u8 * TALL);
            }
            // The row's survivors counted and its tall pixels listed, a word of eight states at
            // a time (most words have no tall one).
            let base = r * w;
            let mut c = 1;
            while c + 8 < w {
                let word = u64::from_le_bytes(state[c..c + 8].try_into().expect("eight bytes"));
                survivors += (word & SURVIVOR_BYTES).count_ones();
                let mut bits = word & TALL_BYTES;
                while bits != 0 {
                    tall[n_tall] = (base + c + (bits.trailing_zeros() / 8) as usize) as u32;
                    n_tall += 1;
                    bits &= bits - 1;
                }
                c += 8;
            }
            for (k, &s) in state[c..w - 1].iter().enumerate() {
                survivors += u32::from(s & SURVIVOR);
                if s & TALL != 0 {
                    tall[n_tall] = (base + c + k) as u32;
                    n_tall += 1;
                }
            }
        }
        scratch.survivors = survivors;
        scratch.n_tall = n_tall;
        // The tall magnitudes' histogram, for every hysteresis run on this suppression.
        scratch.histogram.clear();
        scratch.histogram.resize(HISTOGRAM_BINS, 0);
        let mag = &scratch.magnitude;
        for &i in &scratch.tall[..n_tall] {
            scratch.histogram[(mag[i as usize] as usize).min(HISTOGRAM_BINS - 1)] += 1;
        }
    }
}

/// The least integer magnitude m with m ≥ t, for t ≥ 0 (magnitudes are integers: m ≥ t exactly
/// when m ≥ ⌈t⌉); one past the largest magnitude stands for any higher t.
#[inline]
fn at_least(t: f64) -> u32 {
    t.ceil().min(f64::from(u16::MAX) + 1.0) as u32
}

/// Canny's hysteresis over what [`canny_suppress`] left in `scratch`: the edge map into `out`
/// (255 = edge). `params` may ask for a higher floor of the high threshold (`min_high`) than
/// the suppression had, never a lower one (it is raised to that); the quantile is of the same
/// survivors. Run again, it first undoes the edges of the run before, which `out` must still
/// hold (pixels may have been cleared since), so one suppression serves several thresholds.
pub fn canny_hysteresis(params: &CannyParams, scratch: &mut CannyScratch, out: &mut GrayImage) {
    let (w, h) = scratch.size;
    if scratch.marked && (out.width(), out.height()) == (w, h) {
        let edges = out.as_mut_slice();
        for &i in &scratch.edge_pixels {
            scratch.state[i as usize] = SURVIVOR;
            edges[i as usize] = 0;
        }
    } else {
        out.resize(w, h);
        out.as_mut_slice().fill(0);
    }
    scratch.edge_pixels.clear();
    scratch.marked = false;
    if w < 3 || h < 3 {
        return;
    }
    let params = CannyParams {
        min_high: params.min_high.max(scratch.suppressed_min_high),
        ..*params
    };
    let (survivors, n_tall) = (scratch.survivors, scratch.n_tall);
    let mag = &scratch.magnitude;
    let tall = &scratch.tall[..n_tall];
    let below = survivors - n_tall as u32;
    let (low, high) = thresholds(&scratch.histogram, below, survivors, &params);
    let (low, high) = (at_least(low), at_least(high));
    // Hysteresis: strong pixels seed (all are tall: the high threshold is at least
    // `min_high`), weak 8-neighbours at or above `low` join; a pixel made an edge is no
    // longer a survivor. The queue keeps every pixel that was ever in it: the frame's edge
    // pixels.
    let queue = &mut scratch.edge_pixels;
    queue.clear();
    let edges = out.as_mut_slice();
    for &i in tall {
        let i = i as usize;
        if u32::from(mag[i]) >= high {
            scratch.state[i] = EDGE;
            edges[i] = 255;
            queue.push(i as u32);
        }
    }
    let neighbours = [
        1isize,
        -1,
        w as isize,
        -(w as isize),
        w as isize + 1,
        w as isize - 1,
        1 - w as isize,
        -1 - w as isize,
    ];
    let mut head = 0;
    while head < queue.len() {
        let i = queue[head] as usize;
        head += 1;
        // Suppression only marks interior pixels, so every neighbour index is in range.
        for d in neighbours {
            let j = (i as isize + d) as usize;
            if scratch.state[j] & SURVIVOR != 0 && u32::from(mag[j]) >= low {
                scratch.state[j] = EDGE;
                edges[j] = 255;
                queue.push(j as u32);
            }
        }
    }
    scratch.marked = true;
}

/// [`canny_hysteresis`] seeded by the strongest of the suppressed edges only, at most
/// `max_seed_share` of the suppressed frame's pixels: its high threshold raised as far as that
/// needs ([`CannyScratch::min_high_for_seeds`]), so that its cost is bounded whatever the
/// frame's texture.
pub fn canny_hysteresis_seeded(
    params: &CannyParams,
    max_seed_share: f64,
    scratch: &mut CannyScratch,
    out: &mut GrayImage,
) {
    let (w, h) = scratch.size;
    let max_seeds = (max_seed_share * (w * h) as f64) as usize;
    let seeded = CannyParams {
        min_high: params.min_high.max(scratch.min_high_for_seeds(max_seeds)),
        ..*params
    };
    canny_hysteresis(&seeded, scratch, out);
}

impl CannyScratch {
    /// The edge pixels (indices `row · width + column`) of the last [`canny`] these buffers
    /// served, in no useful order; empty before the first.
    pub fn edge_pixels(&self) -> &[u32] {
        &self.edge_pixels
    }

    /// The least high threshold (a [`CannyParams::min_high`]) that leaves at most `max_seeds`
    /// of the last suppression's tall survivors at or above it: a hysteresis bounded by
    /// the strongest edges of a frame whatever its texture. At least the suppression's own
    /// floor.
    pub fn min_high_for_seeds(&self, max_seeds: usize) -> f64 {
        let mut above = 0usize;
        for (v, &count) in self.histogram.iter().enumerate().rev() {
            above += count as usize;
            if above > max_seeds {
                return ((v + 1) as f64).max(self.suppressed_min_high);
            }
        }
        self.suppressed_min_high
    }

    /// How many of the last suppression's tall survivors are at or above `min_high` (those
    /// that would seed a hysteresis with that floor; all of them below the suppression's).
    pub fn seeds_at_least(&self, min_high: f64) -> usize {
        let from = (min_high.max(0.0).ceil() as usize).min(self.histogram.len());
        self.histogram[from..].iter().map(|&c| c as usize).sum()
    }

    /// [`Self::edge_pixels`] sorted into raster order (what
    /// [`super::contours::Contours::find_listed`] takes), by a radix sort.
    pub fn edge_pixels_in_raster_order(&mut self) -> &[u32] {
        super::radix_sort_u32(&mut self.edge_pixels, &mut self.sort_tmp);
        &self.edge_pixels
    }
}

/// a ≤ b · 53/128 (tan 22.5° ≈ 0.4142, 53/128 ≈ 0.4141) for magnitudes a, b ≤ 1020, in 16 bits:
/// a·128 ≤ b·53 is a·64 ≤ ⌊b·53 / 2⌋ since a·64 is an integer, and both sides stay below 2¹⁶.
#[inline(always)]
fn below_22_5_degrees(a: u16, b: u16) -> bool {
    a << 6 <= (b * 53) >> 1
}

/// [`CannyScratch`]'s states: a maximum at or above the floor of the low threshold, one at or
/// above the floor of the high threshold too, and an edge.
const SURVIVOR: u8 = 1;
const TALL: u8 = 2;
const EDGE: u8 = 4;
/// [`SURVIVOR`] and [`TALL`] in each byte of a word.
const SURVIVOR_BYTES: u64 = u64::from_le_bytes([SURVIVOR; 8]);
const TALL_BYTES: u64 = u64::from_le_bytes([TALL; 8]);

/// Histogram bins of gradient magnitude (|Gx| + |Gy| of 8-bit images stays below 2040).
const HISTOGRAM_BINS: usize = 1 << 12;

/// (low, high) thresholds from the histogram of suppressed magnitudes, of which `below` more,
/// all below ⌈`params.min_high`⌉, were counted but left out of `histogram`: where they reach
/// the quantile, it lies below `min_high` too, and the high threshold is `min_high` whatever
/// its value.
fn thresholds(histogram: &[u32], below: u32, survivors: u32, params: &CannyParams) -> (f64, f64) {
    let target = (params.high_quantile.clamp(0.0, 1.0) * survivors as f64) as u32;
    let mut acc = below;
    let mut q = 0usize;
    if acc < target {
        for (v, &count) in histogram.iter().enumerate() {
            acc += count;
            if acc >= target {
                q = v;
                break;
            }
        }
    }
    let high = (q as f64).max(params.min_high);
    (high * params.low_ratio.clamp(0.0, 1.0), high)
}

#[cfg(test)]
/// The straightforward implementation, kept as the reference the fast one is tested against.
fn canny_reference(
    view: &ImageView<'_, u8>,
    params: &CannyParams,
    scratch: &mut CannyScratch,
    out: &mut GrayImage,
) {
    let (w, h) = (view.width(), view.height());
    out.resize(w, h);
    out.as_mut_slice().fill(0);
    if w < 3 || h < 3 {
        return;
    }
    // The fast one's buffers are not valid after this.
    scratch.size = (0, 0);
    let n = w * h;
    scratch.magnitude.clear();
    scratch.magnitude.resize(n, 0);
    scratch.state.clear();
    scratch.state.resize(n, 0);
    // Sobel with |Gx| + |Gy|, and a quantised direction per pixel (0: horizontal gradient,
    // 1: 45°, 2: vertical, 3: 135°), kept in the high bits of `state` until suppression.
    let mut dirs = std::mem::take(&mut scratch.edge_pixels);
    dirs.clear();
    dirs.resize(n, 0);
    for r in 1..h - 1 {
        let (up, mid, down) = (view.row(r - 1), view.row(r), view.row(r + 1));
        for c in 1..w - 1 {
            let p = |row: &[u8], k: usize| row[k] as i32;
            let gx = (p(up, c + 1) + 2 * p(mid, c + 1) + p(down, c + 1))
                - (p(up, c - 1) + 2 * p(mid, c - 1) + p(down, c - 1));
            let gy = (p(down, c - 1) + 2 * p(down, c) + p(down, c + 1))
                - (p(up, c - 1) + 2 * p(up, c) + p(up, c + 1));
            let (ax, ay) = (gx.abs(), gy.abs());
            scratch.magnitude[r * w + c] = (ax + ay).min(u16::MAX as i32) as u16;
            // tan(22.5°) ≈ 0.4142 ≈ 53/128.
            dirs[r * w + c] = if ay * 128 <= ax * 53 {
                0
            } else if ax * 128 <= ay * 53 {
                2
            } else if (gx > 0) == (gy > 0) {
                1
            } else {
                3
            };
        }
    }
    // Non-maximum suppression; histogram of the survivors.
    scratch.histogram.clear();
    scratch.histogram.resize(1 << 12, 0);
    let mag = &scratch.magnitude;
    let mut survivors = 0u32;
    let floor = (params.min_high * params.low_ratio.clamp(0.0, 1.0)).max(1.0) as u16;
    for r in 1..h - 1 {
        for c in 1..w - 1 {
            let i = r * w + c;
            let m = mag[i];
            if m < floor {
                continue;
            }
            let (a, b) = match dirs[i] {
                0 => (mag[i - 1], mag[i + 1]),
                2 => (mag[i - w], mag[i + w]),
                // Gradient along +u+v (screen down-right): neighbours up-left and down-right.
                1 => (mag[i - w - 1], mag[i + w + 1]),
                _ => (mag[i - w + 1], mag[i + w - 1]),
            };
            if m > a && m >= b {
                scratch.state[i] = 1;
                scratch.histogram[(m as usize).min((1 << 12) - 1)] += 1;
                survivors += 1;
            }
        }
    }
    let (low, high) = thresholds(&scratch.histogram, 0, survivors, params);
    // Hysteresis: strong pixels seed, weak 8-neighbours above `low` join.
    let stack = &mut dirs;
    stack.clear();
    for (i, (state, &m)) in scratch.state.iter_mut().zip(mag.iter()).enumerate() {
        if *state == 1 && m as f64 >= high {
            *state = 2;
            stack.push(i as u32);
        }
    }
    while let Some(i) = stack.pop() {
        let i = i as usize;
        let (r, c) = (i / w, i % w);
        for dr in [-1i64, 0, 1] {
            for dc in [-1i64, 0, 1] {
                let (rr, cc) = (r as i64 + dr, c as i64 + dc);
                if rr < 1 || cc < 1 || rr >= h as i64 - 1 || cc >= w as i64 - 1 {
                    continue;
                }
                let j = rr as usize * w + cc as usize;
                if scratch.state[j] == 1 && mag[j] as f64 >= low {
                    scratch.state[j] = 2;
                    stack.push(j as u32);
                }
            }
        }
    }
    for (o, &s) in out.as_mut_slice().iter_mut().zip(&scratch.state) {
        *o = if s == 2 { 255 } else { 0 };
    }
    scratch.edge_pixels = std::mem::take(stack);
}

/// For each 8-neighbourhood (bit k = neighbour k in cyclic order is on): whether going round
/// it crosses from off to on three times or more, i.e. three or more branches meet.
const JUNCTION: [bool; 256] = {
    let mut table = [false; 256];
    let mut code = 0;
    while code < 256 {
        let mut crossings = 0;
        let mut k = 0;
        while k < 8 {
            if (code >> k) & 1 == 0 && (code >> ((k + 1) % 8)) & 1 == 1 {
                crossings += 1;
            }
            k += 1;
        }
        table[code] = crossings >= 3;
        code += 1;
    }
    table
};

/// Clears the branch points of an edge map (255 = edge), so that touching curves come apart
/// into arcs: a pixel is a branch point when going round its 8 neighbours crosses from
/// background to edge three times or more. Simple curves, including diagonal staircases,
/// have at most two crossings and are left whole. `marks` is a reused buffer.
pub fn split_junctions(edges: &mut GrayImage, marks: &mut Vec<u32>) {
    let (w, h) = (edges.width(), edges.height());
    marks.clear();
    if w < 3 || h < 3 {
        return;
    }
    let px = edges.as_slice();
    for r in 1..h - 1 {
        let row = &px[r * w..(r + 1) * w];
        // Most of a frame is not edge: on from one edge pixel to the next, a word at a time.
        let inner = &row[..w - 1];
        let mut c = next_nonzero(inner, 1);
        while c < w - 1 {
            let i = r * w + c;
            if is_junction(px, w, i) {
                marks.push(i as u32);
            }
            c = next_nonzero(inner, c + 1);
        }
    }
    clear_marked(edges, marks);
}

/// [`split_junctions`] looking only at `pixels` (indices `row · width + column`, any order):
/// the same result when they hold every edge pixel off the image border, as
/// [`CannyScratch::edge_pixels`] does after [`canny`] — a few thousand pixels instead of a
/// scan of the frame. Indices on the border or outside the image are passed over.
pub fn split_junctions_of(edges: &mut GrayImage, pixels: &[u32], marks: &mut Vec<u32>) {
    let (w, h) = (edges.width(), edges.height());
    marks.clear();
    if w < 3 || h < 3 {
        return;
    }
    let px = edges.as_slice();
    for &i in pixels {
        let i = i as usize;
        let (r, c) = (i / w, i % w);
        if r == 0 || r >= h - 1 || c == 0 || c == w - 1 || px[i] == 0 {
            continue;
        }
        if is_junction(px, w, i) {
            marks.push(i as u32);
        }
    }
    clear_marked(edges, marks);
}

/// Whether interior pixel `i` of an edge map of width `w` is a branch point (see [`JUNCTION`]).
#[inline]
fn is_junction(px: &[u8], w: usize, i: usize) -> bool {
    // Neighbours in cyclic order E, NE, N, NW, W, SW, S, SE, as bits 0–7.
    let ring = [
        i + 1,
        i + 1 - w,
        i - w,
        i - w - 1,
        i - 1,
        i + w - 1,
        i + w,
        i + w + 1,
    ];
    let code = ring
        .iter()
        .enumerate()
        .fold(0usize, |acc, (k, &j)| acc | (usize::from(px[j] != 0) << k));
    JUNCTION[code]
}

/// Clears the pixels of `marks`, found before any is cleared.
fn clear_marked(edges: &mut GrayImage, marks: &[u32]) {
    let px = edges.as_mut_slice();
    for &i in marks {
        px[i as usize] = 0;
    }
}

vectorised! {
    /// 5×5 binomial blur ([1 4 6 4 1]/16 separably, a close Gaussian with σ ≈ 1), border
    /// replicated. Each output row is the column pass over the five rows around it, then the
    /// row pass over that, both in 16-bit lanes (the whole sum is at most 255 · 256, and 128
    /// more for rounding); `tmp` holds one row. Compiled for AVX2 too ([`crate::cpu`]).
    pub fn blur5(view: &ImageView<'_, u8>, tmp: &mut Vec<u16>, out: &mut GrayImage) {
        let (w, h) = (view.width(), view.height());
        out.resize(w, h);
        // Every entry is written by the column pass: no clearing.
        tmp.resize(w, 0);
        if w == 0 || h == 0 {
            return;
        }
        const K: [u16; 5] = [1, 4, 6, 4, 1];
        let column = &mut tmp[..w];
        for r in 0..h {
            // Column pass into `column`, the five rows as slices of equal length (vectorised).
            let t: [&[u8]; 5] =
                std::array::from_fn(|k| &view.row((r + k).saturating_sub(2).min(h - 1))[..w]);
            for (c, d) in column.iter_mut().enumerate() {
                let p = |k: usize| u16::from(t[k][c]);
                *d = p(0) + p(4) + 4 * (p(1) + p(3)) + 6 * p(2);
            }
            let column = &*column;
            let dst = out.row_mut(r);
            let round = |s: u16| ((s + 128) >> 8) as u8;
            // Row pass: clamped taps near the left and right edges, direct ones inside.
            let clamped = |c: usize| {
                let mut s = 0u16;
                for (k, &wk) in K.iter().enumerate() {
                    s += wk * column[(c + k).saturating_sub(2).min(w - 1)];
                }
                round(s)
            };
            if w < 5 {
                for (c, d) in dst.iter_mut().enumerate() {
                    *d = clamped(c);
                }
                continue;
            }
            for c in [0, 1, w - 2, w - 1] {
                dst[c] = clamped(c);
            }
            let n = w - 4;
            let q: [&[u16]; 5] = std::array::from_fn(|k| &column[k..k + n]);
            for (i, d) in dst[2..w - 2].iter_mut().enumerate() {
                *d = round(q[0][i] + q[4][i] + 4 * (q[1][i] + q[3][i]) + 6 * q[2][i]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_outline_is_one_pixel_thick_and_closed() {
        let img = GrayImage::from_fn(20, 20, |c, r| {
            if (5..15).contains(&c) && (5..15).contains(&r) {
                200
            } else {
                20
            }
        });
        let mut out = GrayImage::default();
        canny(
            &img.view(),
            &CannyParams::default(),
            &mut CannyScratch::default(),
            &mut out,
        );
        // Every row crossing the square has exactly two edge pixels, on the square's border.
        for r in 6..14 {
            let cols: Vec<usize> = (0..20).filter(|&c| out.get(c, r) == Some(255)).collect();
            assert_eq!(cols.len(), 2, "row {r}: {cols:?}");
            assert!(cols[0] == 4 || cols[0] == 5, "{cols:?}");
            assert!(cols[1] == 14 || cols[1] == 15, "{cols:?}");
        }
        let mut contours = crate::imgproc::contours::Contours::default();
        contours.find(&out.view());
        assert_eq!(contours.contours.iter().filter(|c| !c.is_hole).count(), 1);
    }

    #[test]
    fn a_seed_cap_keeps_only_the_strongest_edges() {
        // A faint square (20 levels) and a strong one (200) on gray.
        let img = GrayImage::from_fn(64, 32, |c, r| {
            let inside = (8..24).contains(&r);
            match c {
                8..=23 if inside => 120,
                40..=55 if inside => 255,
                _ => 100,
            }
        });
        // The high threshold at the floor (no quantile): every step above it seeds.
        let params = CannyParams {
            min_high: 20.0,
            high_quantile: 0.0,
            ..Default::default()
        };
        let mut s = CannyScratch::default();
        let mut out = GrayImage::default();
        canny_suppress(&img.view(), &params, &mut s);
        // No cap: the suppression's own floor.
        assert_eq!(s.min_high_for_seeds(usize::MAX), params.min_high);
        assert_eq!(s.seeds_at_least(0.0), 120);
        assert_eq!(s.seeds_at_least(121.0), 60);
        canny_hysteresis(&params, &mut s, &mut out);
        let all = s.edge_pixels().len();
        let faint_col = |out: &GrayImage| {
            (0..32).any(|r| out.view().at(7, r) == 255 || out.view().at(8, r) == 255)
        };
        assert!(faint_col(&out), "both squares' edges at the floor");
        // Capped at the strong square's outline (56 sides and 4 corners): the faint one's
        // corners (its strongest) seed no more, and it is gone.
        let high = s.min_high_for_seeds(60);
        assert!(high > params.min_high);
        canny_hysteresis(
            &CannyParams {
                min_high: high,
                ..params
            },
            &mut s,
            &mut out,
        );
        let capped = s.edge_pixels().len();
        assert!(capped < all && capped > 0, "{capped} of {all}");
        assert!(!faint_col(&out));
        assert!((0..32).any(|r| out.view().at(40, r) == 255 || out.view().at(39, r) == 255));
    }

    #[test]
    fn thresholds_follow_contrast_and_flat_images_have_no_edges() {
        let mut out = GrayImage::default();
        let mut s = CannyScratch::default();
        canny(
            &GrayImage::filled(16, 16, 77).view(),
            &CannyParams::default(),
            &mut s,
            &mut out,
        );
        assert!(out.as_slice().iter().all(|&v| v == 0));
        let faint = GrayImage::from_fn(16, 16, |c, _| if c < 8 { 100 } else { 105 });
        canny(&faint.view(), &CannyParams::default(), &mut s, &mut out);
        assert!(
            out.as_slice().iter().all(|&v| v == 0),
            "a 5-level step is below the floor"
        );
        canny(
            &GrayImage::new(2, 2).view(),
            &CannyParams::default(),
            &mut s,
            &mut out,
        );
    }

    /// A ring of edge pixels (a digital circle of radius 6 in 21×21), with a line running
    /// into it from the right edge when `line`.
    fn circle_edges(line: bool) -> GrayImage {
        let mut img = GrayImage::new(21, 21);
        for k in 0..200 {
            let t = k as f64 * std::f64::consts::TAU / 200.0;
            img.set(
                (10.0 + 6.0 * t.cos()).round() as usize,
                (10.0 + 6.0 * t.sin()).round() as usize,
                255,
            );
        }
        if line {
            for c in 16..21 {
                img.set(c, 10, 255);
            }
        }
        img
    }

    #[test]
    fn junctions_split_a_circle_from_a_touching_line() {
        let mut img = circle_edges(true);
        let before = img.as_slice().iter().filter(|&&v| v != 0).count();
        split_junctions(&mut img, &mut Vec::new());
        let after = img.as_slice().iter().filter(|&&v| v != 0).count();
        assert!(after < before && before - after <= 3, "{before} -> {after}");
        // A lone circle keeps every pixel.
        let mut lone = circle_edges(false);
        let n = lone.as_slice().iter().filter(|&&v| v != 0).count();
        split_junctions(&mut lone, &mut Vec::new());
        assert_eq!(lone.as_slice().iter().filter(|&&v| v != 0).count(), n);
        // Given the pixels, the same; pixels on the border or outside are passed over.
        let mut listed = circle_edges(true);
        let mut pixels: Vec<u32> = (0..21 * 21)
            .filter(|&i| listed.as_slice()[i] != 0)
            .map(|i| i as u32)
            .collect();
        pixels.extend([0, 20, 21 * 21 - 1, 21 * 21, u32::MAX]);
        split_junctions_of(&mut listed, &pixels, &mut Vec::new());
        assert_eq!(listed, img);
    }

    #[test]
    fn the_16_bit_direction_test_is_the_32_bit_one() {
        for a in 0..=1020u16 {
            for b in 0..=1020u16 {
                let wide = u32::from(a) * 128 <= u32::from(b) * 53;
                assert_eq!(below_22_5_degrees(a, b), wide, "{a} {b}");
            }
        }
    }

    proptest::proptest! {
        #[test]
        fn fast_canny_matches_the_reference(
            w in 3usize..40,
            h in 3usize..30,
            seed in 0u64..400,
            blobs in 0usize..6,
            // Thresholds from the quantile and from the floor, and every floor from none up.
            high_quantile in 0.0f64..=1.0,
            min_high in proptest::sample::select(vec![0.0, 0.5, 7.3, 40.0, 150.0, 1e6]),
            low_ratio in 0.0f64..=1.0,
        ) {
            let mut rng = crate::random::SplitMix64::new(seed);
            let centres: Vec<(f64, f64, f64, u8)> = (0..blobs)
                .map(|_| (rng.range(0.0, w as f64), rng.range(0.0, h as f64), rng.range(1.0, 8.0), rng.below(256) as u8))
                .collect();
            let img = GrayImage::from_fn(w, h, |c, r| {
                let mut v = 60 + rng.below(12) as u8;
                for &(x, y, rad, val) in &centres {
                    if (c as f64 - x).hypot(r as f64 - y) < rad {
                        v = val;
                    }
                }
                v
            });
            let p = CannyParams { high_quantile, low_ratio, min_high };
            let (mut a, mut b) = (GrayImage::default(), GrayImage::default());
            // The fast one's buffers come from an earlier frame of the same size, as in a
            // detector's loop (they are not cleared between frames of one size).
            let mut warm = CannyScratch::default();
            let other = GrayImage::from_fn(w, h, |_, _| rng.below(256) as u8);
            canny(&other.view(), &p, &mut warm, &mut a);
            canny(&img.view(), &p, &mut warm, &mut a);
            canny_reference(&img.view(), &p, &mut CannyScratch::default(), &mut b);
            proptest::prop_assert_eq!(&a, &b);
            // One suppression thresholded high, then as asked: edges only where the map has
            // them, then the same map as one run.
            let strong = CannyParams { min_high: 4.0 * min_high.max(1.0), ..p };
            let (mut twice, mut again) = (CannyScratch::default(), GrayImage::default());
            canny_suppress(&img.view(), &p, &mut twice);
            canny_hysteresis(&strong, &mut twice, &mut again);
            for (x, y) in again.as_slice().iter().zip(b.as_slice()) {
                proptest::prop_assert!(*x == 0 || *y != 0);
            }
            canny_hysteresis(&p, &mut twice, &mut again);
            proptest::prop_assert_eq!(&again, &b);
            proptest::prop_assert_eq!(twice.edge_pixels().len(), warm.edge_pixels().len());
            // The edge pixels it lists are the map's, each once; split at them alone, the map
            // comes apart as it does when scanned whole.
            let mut listed = warm.edge_pixels().to_vec();
            listed.sort_unstable();
            let on: Vec<u32> =
                (0..w * h).filter(|&i| a.as_slice()[i] != 0).map(|i| i as u32).collect();
            proptest::prop_assert_eq!(&listed, &on);
            let (mut scanned, mut marks) = (a.clone(), Vec::new());
            split_junctions(&mut scanned, &mut marks);
            split_junctions_of(&mut a, warm.edge_pixels(), &mut marks);
            proptest::prop_assert_eq!(&a, &scanned);
            // In raster order, they trace the borders the scan traces.
            let mut listed = crate::imgproc::contours::Contours::default();
            let mut whole = listed.clone();
            listed.find_listed(&a.view(), warm.edge_pixels_in_raster_order());
            whole.find(&a.view());
            proptest::prop_assert_eq!(listed.points, whole.points);
            proptest::prop_assert_eq!(listed.contours, whole.contours);
        }
    }

    proptest::proptest! {
        #[test]
        fn junction_table_matches_counting_the_crossings(w in 3usize..40, h in 3usize..20, seed in 0u64..400, density in 0.05f64..0.6) {
            let mut rng = crate::random::SplitMix64::new(seed);
            let mut img = GrayImage::from_fn(w, h, |_, _| if rng.range(0.0, 1.0) < density { 255 } else { 0 });
            // The reference: count the off-to-on crossings round each interior edge pixel.
            let mut expected = img.clone();
            for r in 1..h - 1 {
                for c in 1..w - 1 {
                    if img.get(c, r) != Some(255) {
                        continue;
                    }
                    let ring = [(1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1)];
                    let on = ring.map(|(dc, dr): (i64, i64)| {
                        img.get((c as i64 + dc) as usize, (r as i64 + dr) as usize) == Some(255)
                    });
                    if (0..8).filter(|&k| !on[k] && on[(k + 1) % 8]).count() >= 3 {
                        expected.set(c, r, 0);
                    }
                }
            }
            split_junctions(&mut img, &mut Vec::new());
            proptest::prop_assert_eq!(img, expected);
        }
    }

    proptest::proptest! {
        #[test]
        fn blur_matches_direct_2d_convolution(w in 1usize..40, h in 1usize..12, seed in 0u64..300) {
            let mut rng = crate::random::SplitMix64::new(seed);
            let img = GrayImage::from_fn(w, h, |_, _| rng.below(256) as u8);
            let mut out = GrayImage::default();
            // A work buffer left by a frame of another size, which is not cleared.
            let mut tmp = vec![u16::MAX; (seed % 150) as usize];
            blur5(&img.view(), &mut tmp, &mut out);
            let k = [1u32, 4, 6, 4, 1];
            for r in 0..h {
                for c in 0..w {
                    let mut s = 0u32;
                    for (j, kj) in k.iter().enumerate() {
                        for (i, ki) in k.iter().enumerate() {
                            let rr = (r + j).saturating_sub(2).min(h - 1);
                            let cc = (c + i).saturating_sub(2).min(w - 1);
                            s += kj * ki * img.get(cc, rr).unwrap() as u32;
                        }
                    }
                    proptest::prop_assert_eq!(out.get(c, r).unwrap(), ((s + 128) >> 8) as u8);
                }
            }
        }
    }

    #[test]
    fn blur_keeps_flat_images_flat() {
        let img = GrayImage::filled(7, 5, 90);
        let mut out = GrayImage::default();
        blur5(&img.view(), &mut Vec::new(), &mut out);
        assert!(out.as_slice().iter().all(|&v| v == 90));
    }
}
