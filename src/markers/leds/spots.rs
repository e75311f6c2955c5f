//! Bright spots: the LEDs as a camera sees them.
//!
//! An LED of the pattern saturates the sensor and blooms; the background does not by night,
//! and by day only sunlit glints and white things do. So:
//! 1. the threshold is relative to the frame: T = max(`min_level`, brightest − `drop`), and a
//!    frame whose brightest pixel is below `min_level` has no spots;
//! 2. pixels ≥ T are grouped into components by runs: each row's runs are found (32-pixel
//!    blocks below T are skipped whole) and joined to the runs of this row and the two above
//!    that they touch or nearly touch (gaps up to 2 pixels and one row: a motion-blurred LED's
//!    streak broken into dashes is one spot) through a union–find on run indices, so the cost
//!    follows the bright area, not the frame (a frame with more runs than [`MAX_RUNS`] is a sunlit scene the LEDs cannot be told
//!    from: it gives no spots, rather than unbounded work);
//! 3. each component is checked: not larger than `max_area_px`, round enough
//!    (bounding-box fill and aspect, from `round_from_px` up: motion blur stretches an LED,
//!    so the aspect may reach [`MAX_ASPECT`]), and isolated: the mean of the ring of pixels
//!    round its box (3 px out, past the brightest of the bloom) must lie below `isolation` ×
//!    its peak (an LED on its black board; a glint on a white roof fails);
//! 4. its centre (`spot_center`): the centroid, above the ring's lower quartile, of the
//!    pixels reached from its core by walking downhill: the saturated core and its bloom fall
//!    off from their centre, a bright edge beside them rises again and is left out (a streak,
//!    more than [`STREAK_ASPECT`] long, is centred on its pixels above T);
//! 5. the spots are ranked by how much they stand out from their ring (an LED one pixel wide
//!    at 10 m as much as a near one; the white specks of a print, however many, less) and the
//!    first [`MAX_SPOTS`] kept.
//!
//! The buffers live in [`SpotScratch`] and are reused from frame to frame.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::image::ImageView;

/// Most runs of bright pixels in a frame.
pub const MAX_RUNS: usize = 20_000;
/// Most spots kept from a frame (the brightest by their summed excess over T).
pub const MAX_SPOTS: usize = 32;
/// Longest side over shortest of a spot's box (a motion-blurred LED is a streak).
pub const MAX_ASPECT: f64 = 10.0;
/// A spot this elongated is a streak: centred on its pixels above the threshold (its ends
/// and middle need not fall off from one core).
pub const STREAK_ASPECT: f64 = 2.0;
/// Bright pixels this far apart in a row, or a row apart, are one spot.
const GAP: u32 = 2;
/// Least share of a spot's box it fills.
pub const MIN_FILL: f64 = 0.3;

/// Spot detection parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpotParams {
    /// Least gray level of the threshold (default 100).
    pub min_level: u8,
    /// The threshold lies this far below the frame's brightest pixel (default 40: at night an
    /// LED's bloom is bright enough to join its neighbours' well above the background).
    pub drop: u8,
    /// Largest spot, pixels (default 4000: an LED blooming at 0.5 m through a wide lens).
    pub max_area_px: u32,
    /// Spots from this many pixels up are checked for roundness (default 16).
    pub round_from_px: u32,
    /// The ring round a spot must average below this share of its peak (default 0.85: an LED
    /// blooming at night still has its ring at 0.7 of its peak; a glint on a bright roof
    /// does not stand out that much).
    pub isolation: f64,
}

impl Default for SpotParams {
    fn default() -> Self {
        Self {
            min_level: 100,
            drop: 40,
            max_area_px: 4000,
            round_from_px: 16,
            isolation: 0.85,
        }
    }
}

/// A bright spot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spot {
    /// Sub-pixel centre (pixel centres at integers).
    pub center_px: Vector2<f64>,
    /// Pixels at or above the threshold.
    pub area_px: u32,
    /// Brightest pixel.
    pub peak: u8,
    /// Sum of the pixels' excess over the threshold (how much light it holds).
    pub weight: f64,
    /// Its box's larger side, pixels.
    pub size_px: f64,
    /// Its box's width and height, pixels.
    pub box_px: (u32, u32),
    /// Its peak above the mean of the ring round it: how much it stands out (an LED on its
    /// black board by day: about 175 of 255; a white square of a printed chessboard: 85).
    pub contrast: f64,
}

impl crate::markers::quartet::Blob for Spot {
    fn center_px(&self) -> Vector2<f64> {
        self.center_px
    }

    fn area_px(&self) -> u32 {
        self.area_px
    }

    fn box_px(&self) -> (u32, u32) {
        self.box_px
    }
}

#[derive(Clone, Copy, Debug, Default)]
struct Run {
    row: u32,
    c0: u32,
    /// Exclusive.
    c1: u32,
}

#[derive(Clone, Copy, Debug, Default)]
struct Blob {
    area: u32,
    peak: u8,
    excess: u64,
    c0: u32,
    c1: u32,
    r0: u32,
    r1: u32,
}

/// Reused buffers of [`find_spots`].
#[derive(Clone, Debug, Default)]
pub struct SpotScratch {
    row_max: Vec<u8>,
    runs: Vec<Run>,
    parent: Vec<u32>,
    label: Vec<u32>,
    blobs: Vec<Blob>,
    /// The threshold of the last frame (0 when it had no spots at all).
    pub threshold: u8,
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

/// Farthest reach of [`spot_center`]'s downhill walk from the core, pixels.
const MAX_REACH: i32 = 12;

/// Offsets within [`MAX_REACH`], nearest first, each with the index of its neighbour one step
/// nearer the centre (the first is the centre itself).
fn downhill_offsets() -> &'static [((i32, i32), usize)] {
    static TABLE: std::sync::OnceLock<Vec<((i32, i32), usize)>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut offs: Vec<(i32, i32)> = (-MAX_REACH..=MAX_REACH)
            .flat_map(|dy| (-MAX_REACH..=MAX_REACH).map(move |dx| (dx, dy)))
            .filter(|&(dx, dy)| dx * dx + dy * dy <= MAX_REACH * MAX_REACH)
            .collect();
        offs.sort_by_key(|&(dx, dy)| (dx * dx + dy * dy, dy, dx));
        let index = |o: (i32, i32)| offs.iter().position(|&p| p == o);
        offs.iter()
            .map(|&(dx, dy)| {
                let d = f64::from(dx * dx + dy * dy).sqrt();
                let inner = if d <= 1.0 {
                    (0, 0)
                } else {
                    let k = (d - 1.0) / d;
                    (
                        (f64::from(dx) * k).round() as i32,
                        (f64::from(dy) * k).round() as i32,
                    )
                };
                ((dx, dy), index(inner).unwrap_or(0))
            })
            .collect()
    })
}

/// A spot's centre: the centroid, weights above the background `bg`, of the pixels reached
/// from its core by walking downhill (each no brighter than its neighbour one step nearer
/// the core, within a few levels of noise), out to 3 px past the core's box. The LED's core
/// and its bloom fall off from the centre; a bright edge beside them (the ground beyond the
/// board's side, a few pixels from L and R far up) rises again and is left out, instead of
/// pulling the centre toward it. A core larger than the walk's reach is centred on its own
/// pixels (at or above the threshold `t`).
fn spot_center(image: &ImageView<'_, u8>, b: &Blob, t: u8, bg: f64) -> Option<Vector2<f64>> {
    let (w, h) = (image.width() as i32, image.height() as i32);
    // The core: its pixels' centroid.
    let (mut sw, mut su, mut sv) = (0.0, 0.0, 0.0);
    for r in b.r0..b.r1 {
        let row = image.row(r as usize);
        for c in b.c0..b.c1 {
            let p = row[c as usize];
            if p >= t {
                let wgt = f64::from(p - t) + 1.0;
                sw += wgt;
                su += wgt * f64::from(c);
                sv += wgt * f64::from(r);
            }
        }
    }
    if !(sw > 0.0) {
        return None;
    }
    let core = Vector2::new(su / sw, sv / sw);
    let (bw, bh) = (b.c1 - b.c0, b.r1 - b.r0);
    let half = bw.max(bh) as i32 / 2;
    let reach = half + 3;
    if reach > MAX_REACH || f64::from(bw.max(bh)) > STREAK_ASPECT * f64::from(bw.min(bh)) {
        return Some(core);
    }
    let (cc, cr) = (core.x.round() as i32, core.y.round() as i32);
    const NOISE: f64 = 6.0;
    let table = downhill_offsets();
    let mut level = [f64::NAN; 625];
    let (mut sw, mut su, mut sv) = (0.0, 0.0, 0.0);
    for (k, &((dx, dy), inner)) in table.iter().enumerate() {
        if dx.abs() > reach || dy.abs() > reach {
            continue;
        }
        let (c, r) = (cc + dx, cr + dy);
        if c < 0 || r < 0 || c >= w || r >= h {
            continue;
        }
        let p = f64::from(image.row(r as usize)[c as usize]);
        if k > 0 {
            let up = level[inner];
            if !(p <= up + NOISE) {
                continue;
            }
        }
        level[k] = p;
        let wgt = p - bg;
        if wgt > 0.0 {
            sw += wgt;
            su += wgt * f64::from(c);
            sv += wgt * f64::from(r);
        }
    }
    Some(if sw > 0.0 {
        Vector2::new(su / sw, sv / sw)
    } else {
        core
    })
}

/// The spots of `image` into `out` (cleared first), the most LED-like first (the most
/// contrast with the ring round them), at most [`MAX_SPOTS`].
pub fn find_spots(
    image: &ImageView<'_, u8>,
    params: &SpotParams,
    scratch: &mut SpotScratch,
    out: &mut Vec<Spot>,
) {
    out.clear();
    scratch.threshold = 0;
    let (w, h) = (image.width(), image.height());
    if w < 3 || h < 3 {
        return;
    }
    // Each row's brightest pixel: the frame's, and which rows the run search can skip.
    let row_max = &mut scratch.row_max;
    row_max.clear();
    row_max.extend((0..h).map(|r| image.row(r).iter().fold(0u8, |m, &p| m.max(p))));
    let brightest = row_max.iter().copied().max().unwrap_or(0);
    if brightest < params.min_level {
        return;
    }
    let t = brightest.saturating_sub(params.drop).max(params.min_level);
    scratch.threshold = t;

    // Runs, and their union with the previous row's.
    let runs = &mut scratch.runs;
    let parent = &mut scratch.parent;
    runs.clear();
    parent.clear();
    // The runs of the two rows above: a streak broken up (an LED's light crossing a rolling
    // shutter's rows, a motion-blurred one between its brighter ends) is joined across gaps
    // of up to GAP pixels and one row.
    let (mut prev, mut prev2) = (0..0, 0..0);
    for r in 0..h {
        if scratch.row_max[r] < t {
            prev2 = prev;
            prev = runs.len()..runs.len();
            continue;
        }
        let row = image.row(r);
        let start = runs.len();
        let mut c = 0;
        while c < w {
            // Skip whole blocks below the threshold.
            if c % 32 == 0 && c + 32 <= w && row[c..c + 32].iter().fold(0, |m, &p| m.max(p)) < t {
                c += 32;
                continue;
            }
            if row[c] < t {
                c += 1;
                continue;
            }
            let c0 = c;
            while c < w && row[c] >= t {
                c += 1;
            }
            if runs.len() >= MAX_RUNS {
                return;
            }
            let id = runs.len() as u32;
            runs.push(Run {
                row: r as u32,
                c0: c0 as u32,
                c1: c as u32,
            });
            parent.push(id);
            // 8-connected and across gaps: a run of this row ending at most GAP before c0, of
            // the two rows above touching [c0 − 1 − GAP, c + GAP].
            let same_row = if id as usize > start {
                id as usize - 1
            } else {
                id as usize
            };
            for j in prev2
                .clone()
                .chain(prev.clone())
                .chain(same_row..id as usize)
            {
                let p = runs[j];
                if p.c1 + 1 + GAP > c0 as u32 && p.c0 < c as u32 + 1 + GAP {
                    let (a, b) = (find(parent, j as u32), find(parent, id));
                    if a != b {
                        parent[a.max(b) as usize] = a.min(b);
                    }
                }
            }
        }
        prev2 = prev;
        prev = start..runs.len();
    }

    // Components: area, box, peak, excess.
    let blobs = &mut scratch.blobs;
    blobs.clear();
    // Every run's root (the smallest index of its set, so it comes before its members), then
    // each root's blob index in `label`.
    for i in 0..runs.len() {
        parent[i] = find(parent, i as u32);
    }
    let label = &mut scratch.label;
    label.clear();
    label.resize(runs.len(), 0);
    for i in 0..runs.len() {
        let root = parent[i] as usize;
        let run = runs[i];
        let row = image.row(run.row as usize);
        let px = &row[run.c0 as usize..run.c1 as usize];
        let peak = px.iter().copied().max().unwrap_or(0);
        let excess: u64 = px.iter().map(|&p| u64::from(p - t)).sum();
        let len = run.c1 - run.c0;
        if root == i {
            label[i] = blobs.len() as u32;
            blobs.push(Blob {
                area: len,
                peak,
                excess,
                c0: run.c0,
                c1: run.c1,
                r0: run.row,
                r1: run.row + 1,
            });
        } else {
            let b = &mut blobs[label[root] as usize];
            b.area += len;
            b.peak = b.peak.max(peak);
            b.excess += excess;
            b.c0 = b.c0.min(run.c0);
            b.c1 = b.c1.max(run.c1);
            b.r1 = b.r1.max(run.row + 1);
        }
    }

    for b in blobs.iter() {
        if b.area > params.max_area_px {
            continue;
        }
        let (bw, bh) = (f64::from(b.c1 - b.c0), f64::from(b.r1 - b.r0));
        if b.area >= params.round_from_px {
            let fill = f64::from(b.area) / (bw * bh);
            if fill < MIN_FILL || bw.max(bh) > MAX_ASPECT * bw.min(bh) {
                continue;
            }
        }
        // The ring 3 px out, and the centroid above its mean.
        let g = 3;
        let c0 = b.c0.saturating_sub(g) as usize;
        let r0 = b.r0.saturating_sub(g) as usize;
        let c1 = ((b.c1 + g) as usize).min(w);
        let r1 = ((b.r1 + g) as usize).min(h);
        let (mut ring_sum, mut ring_n) = (0u64, 0u32);
        let mut hist = [0u16; 256];
        let mut add = |p: u8| {
            ring_sum += u64::from(p);
            ring_n += 1;
            hist[usize::from(p)] = hist[usize::from(p)].saturating_add(1);
        };
        for r in r0..r1 {
            let row = image.row(r);
            if r == r0 || r + 1 == r1 {
                row[c0..c1].iter().for_each(|&p| add(p));
            } else {
                add(row[c0]);
                add(row[c1 - 1]);
            }
        }
        if f64::from(ring_n) * params.isolation * f64::from(b.peak) <= ring_sum as f64 {
            continue;
        }
        // The background under the spot: the ring's lower quartile (a bright edge on one side
        // of the ring, the ground beyond the board's side, does not raise it).
        let mut below = 0u32;
        let mut bg = 0.0;
        for (level, &count) in hist.iter().enumerate() {
            below += u32::from(count);
            if 4 * below >= ring_n {
                bg = level as f64;
                break;
            }
        }
        let Some(center) = spot_center(image, b, t, bg) else {
            continue;
        };
        out.push(Spot {
            center_px: center,
            area_px: b.area,
            peak: b.peak,
            weight: b.excess as f64 + f64::from(b.area),
            size_px: bw.max(bh),
            box_px: (b.c1 - b.c0, b.r1 - b.r0),
            contrast: f64::from(b.peak) - ring_sum as f64 / f64::from(ring_n.max(1)),
        });
    }
    // The most LED-like first, at most MAX_SPOTS: those that stand out most from the ring
    // round them (an LED one pixel wide at 10 m stands out as much as a near one; a white
    // print's specks, however large, do not), then the brightest by their excess.
    let order = |a: &Spot, b: &Spot| {
        b.contrast
            .total_cmp(&a.contrast)
            .then(b.weight.total_cmp(&a.weight))
    };
    if out.len() > MAX_SPOTS {
        out.select_nth_unstable_by(MAX_SPOTS - 1, order);
        out.truncate(MAX_SPOTS);
    }
    out.sort_unstable_by(order);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::GrayImage;

    fn disc(img: &mut GrayImage, cx: f64, cy: f64, r: f64, level: u8) {
        for y in 0..img.height() {
            for x in 0..img.width() {
                let d = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)).sqrt();
                if d <= r {
                    img.row_mut(y)[x] = level;
                }
            }
        }
    }

    #[test]
    fn discs_are_found_at_their_centres_and_big_or_unlit_ones_are_not() {
        let mut img = GrayImage::from_fn(200, 120, |c, r| ((c * 7 + r * 13) % 40) as u8);
        disc(&mut img, 30.3, 40.6, 2.5, 255);
        disc(&mut img, 150.0, 20.0, 4.0, 250);
        // Too big, and a long streak.
        disc(&mut img, 100.0, 80.0, 40.0, 255);
        for x in 10..60 {
            img.row_mut(110)[x] = 255;
            img.row_mut(111)[x] = 255;
        }
        let mut scratch = SpotScratch::default();
        let mut out = Vec::new();
        let params = SpotParams {
            max_area_px: 1000,
            ..SpotParams::default()
        };
        find_spots(&img.view(), &params, &mut scratch, &mut out);
        assert_eq!(scratch.threshold, 215);
        assert_eq!(out.len(), 2, "{out:?}");
        // The one that stands out most from its ring first (255 against 250).
        assert!(
            (out[1].center_px - Vector2::new(150.0, 20.0)).norm() < 0.1,
            "{out:?}"
        );
        assert!(
            (out[0].center_px - Vector2::new(30.3, 40.6)).norm() < 0.3,
            "{out:?}"
        );
        assert!(out[0].contrast > out[1].contrast);
    }

    #[test]
    fn a_streak_broken_into_dashes_is_one_spot_centred_on_its_middle() {
        // A motion-blurred LED as a renderer's (or a rolling shutter's) dashes: 2 px gaps.
        let mut img = GrayImage::from_fn(120, 60, |c, r| ((c * 7 + r * 13) % 40) as u8);
        for (x0, x1) in [(40, 44), (46, 52), (54, 57), (59, 64)] {
            for x in x0..x1 {
                for r in 30..33 {
                    img.row_mut(r)[x] = 255;
                }
            }
        }
        let mut scratch = SpotScratch::default();
        let mut out = Vec::new();
        find_spots(&img.view(), &SpotParams::default(), &mut scratch, &mut out);
        assert_eq!(out.len(), 1, "{out:?}");
        assert_eq!(out[0].box_px, (24, 3));
        assert!((out[0].center_px.y - 31.0).abs() < 1e-9);
        // The dashes' pixels' mean: 927 / 18.
        assert!((out[0].center_px.x - 51.5).abs() < 1e-9, "{out:?}");
    }

    #[test]
    fn a_spot_on_a_bright_surface_is_not_isolated() {
        let mut img = GrayImage::from_fn(64, 64, |c, _| if c < 32 { 20 } else { 225 });
        disc(&mut img, 16.0, 32.0, 2.0, 255);
        disc(&mut img, 48.0, 32.0, 2.0, 255);
        let mut out = Vec::new();
        let params = SpotParams {
            max_area_px: 1000,
            ..SpotParams::default()
        };
        find_spots(&img.view(), &params, &mut SpotScratch::default(), &mut out);
        // The bright half is a component of its own, too big; the spot on it touches it.
        assert_eq!(out.len(), 1, "{out:?}");
        assert!((out[0].center_px.x - 16.0).abs() < 0.1);
    }

    #[test]
    fn a_dark_frame_has_no_spots_and_nothing_is_read_out_of_bounds() {
        let img = GrayImage::from_fn(50, 40, |_, _| 60);
        let mut out = vec![];
        let mut s = SpotScratch::default();
        find_spots(&img.view(), &SpotParams::default(), &mut s, &mut out);
        assert!(out.is_empty());
        // Spots touching every border.
        let img = GrayImage::from_fn(33, 17, |c, r| {
            if !(2..=30).contains(&c) && !(2..=14).contains(&r) {
                255
            } else {
                0
            }
        });
        find_spots(&img.view(), &SpotParams::default(), &mut s, &mut out);
        assert_eq!(out.len(), 4, "{out:?}");
        for tiny in [GrayImage::from_fn(1, 1, |_, _| 255), GrayImage::default()] {
            find_spots(&tiny.view(), &SpotParams::default(), &mut s, &mut out);
            assert!(out.is_empty());
        }
    }
}
