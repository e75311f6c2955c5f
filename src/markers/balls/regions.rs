//! The ball-coloured regions of a frame, found as paper 002 §4.2 does, without demosaicing:
//!
//! - a *site* is where a colour is tested: a pixel of an RGB frame, a 2×2 cell of a raw Bayer
//!   mosaic (its R, the mean of its two G, its B: the colour of that cell, read straight from
//!   the mosaic);
//! - every 4th pixel in x and y is tested (every 2nd cell of a mosaic) against the
//!   [`ColourTable`]: a ball of radius ≥ 3 px always covers one of them (the largest disc that
//!   misses a 4-pixel grid has a radius of 2√2), at a sixteenth of the tests;
//! - from each hit not yet in a region, a flood fill (4-connected, an explicit stack) over the
//!   sites of the ball's colour, keeping the region's area and bounding box as it grows, and
//!   its boundary sites (a site of the region with a 4-neighbour outside it), whose centres
//!   are the region's contour for the circle test.
//!
//! Regions larger than [`MAX_REGION_SITES`] are flagged (a field of orange is not a ball) and
//! their contour no longer kept, but they are still filled, so that the scan meets each site
//! at most once whatever the frame; the buffers live in [`RegionScratch`], reused from frame to frame (the visited marks are
//! generation-stamped, so nothing is cleared per frame).

use nalgebra::Vector2;

use super::colour::ColourTable;
use crate::image::{BayerPattern, FrameView, ImageView, Rgb};

/// Largest region kept as a ball's candidate, sites.
pub const MAX_REGION_SITES: usize = 20_000;
/// Most contour points kept of a region.
pub const MAX_CONTOUR: usize = 4096;
/// Most regions kept from a frame.
pub const MAX_REGIONS: usize = 64;
/// The scan's step, pixels.
pub const SCAN_STEP_PX: usize = 4;

/// A region of the ball's colour.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Region {
    /// Its sites.
    pub area_sites: u32,
    /// Bounding box in pixels, [x0, x1) × [y0, y1).
    pub box_px: [u32; 4],
    /// Pixels a site spans on each axis (1 RGB, 2 mosaic).
    pub site_px: u32,
    /// Its contour: the boundary sites' centres, pixels (pixel centres at integers).
    pub contour: Vec<Vector2<f64>>,
    /// Whether it is larger than [`MAX_REGION_SITES`] (its contour is not kept).
    pub truncated: bool,
}

impl Region {
    /// Its area, pixels.
    pub fn area_px(&self) -> f64 {
        f64::from(self.area_sites) * f64::from(self.site_px * self.site_px)
    }

    /// Its bounding box's centre, pixels (the paper's ball centre).
    pub fn box_center_px(&self) -> Vector2<f64> {
        let [x0, x1, y0, y1] = self.box_px.map(f64::from);
        Vector2::new(0.5 * (x0 + x1) - 0.5, 0.5 * (y0 + y1) - 0.5)
    }
}

/// Buffers of [`find_regions`].
#[derive(Clone, Debug, Default)]
pub struct RegionScratch {
    /// Per site, the generation that visited it.
    visited: Vec<u16>,
    generation: u16,
    stack: Vec<(u32, u32)>,
    /// Regions of earlier frames, kept for their buffers.
    spare: Vec<Region>,
    /// Colour tests this frame (for the scan's benchmark).
    pub tests: usize,
}

/// The sites of a frame and their colours.
#[derive(Clone, Copy)]
enum Sites<'a> {
    Rgb(ImageView<'a, Rgb>),
    /// The mosaic, and where in a cell (top-left, top-right, bottom-left, bottom-right) its
    /// R, its two G and its B lie.
    Mosaic(ImageView<'a, u8>, [usize; 4]),
}

/// Where a `pattern` cell's R, G, G and B lie, as [`Sites::Mosaic`] keeps them.
fn cell_layout(pattern: BayerPattern) -> [usize; 4] {
    let at = [(0, 0), (1, 0), (0, 1), (1, 1)];
    let mut out = [0; 4];
    let mut greens = 1;
    for (k, &(c, r)) in at.iter().enumerate() {
        match pattern.channel(c, r) {
            0 => out[0] = k,
            2 => out[3] = k,
            _ => {
                out[greens] = k;
                greens += 1;
            }
        }
    }
    out
}

/// The colours of a frame's sites, for the scan and the flood (one implementation each for
/// RGB frames and mosaics, so the hot loops are compiled for each without a branch on the
/// kind of frame).
trait SiteColour: Copy {
    fn size(&self) -> (usize, usize);
    fn site_px(&self) -> usize;
    fn colour(&self, x: usize, y: usize) -> [u8; 3];
}

#[derive(Clone, Copy)]
struct RgbSites<'a>(ImageView<'a, Rgb>);

impl SiteColour for RgbSites<'_> {
    fn size(&self) -> (usize, usize) {
        (self.0.width(), self.0.height())
    }
    fn site_px(&self) -> usize {
        1
    }
    #[inline(always)]
    fn colour(&self, x: usize, y: usize) -> [u8; 3] {
        self.0.row(y)[x]
    }
}

#[derive(Clone, Copy)]
struct MosaicSites<'a>(ImageView<'a, u8>, [usize; 4]);

impl SiteColour for MosaicSites<'_> {
    fn size(&self) -> (usize, usize) {
        (self.0.width() / 2, self.0.height() / 2)
    }
    fn site_px(&self) -> usize {
        2
    }
    #[inline(always)]
    fn colour(&self, x: usize, y: usize) -> [u8; 3] {
        let (c, at) = (2 * x, self.1);
        let (top, bottom) = (
            &self.0.row(2 * y)[c..c + 2],
            &self.0.row(2 * y + 1)[c..c + 2],
        );
        let px = [top[0], top[1], bottom[0], bottom[1]];
        let g = (u16::from(px[at[1]]) + u16::from(px[at[2]])) / 2;
        [px[at[0]], g as u8, px[at[3]]]
    }
}

impl<'a> Sites<'a> {
    fn of(frame: &FrameView<'a>) -> Option<Self> {
        match frame {
            FrameView::Rgb(v) => Some(Sites::Rgb(*v)),
            FrameView::Bayer(v, p) => Some(Sites::Mosaic(*v, cell_layout(*p))),
            FrameView::Gray(_) => None,
        }
    }
}

impl Sites<'_> {
    fn size(&self) -> (usize, usize) {
        match self {
            Sites::Rgb(v) => (v.width(), v.height()),
            Sites::Mosaic(v, _) => (v.width() / 2, v.height() / 2),
        }
    }

    fn site_px(&self) -> usize {
        match self {
            Sites::Rgb(_) => 1,
            Sites::Mosaic(..) => 2,
        }
    }

    #[inline(always)]
    fn colour(&self, x: usize, y: usize) -> [u8; 3] {
        match self {
            Sites::Rgb(v) => v.row(y)[x],
            Sites::Mosaic(v, at) => {
                let (c, r) = (2 * x, 2 * y);
                let (top, bottom) = (&v.row(r)[c..c + 2], &v.row(r + 1)[c..c + 2]);
                let px = [top[0], top[1], bottom[0], bottom[1]];
                // Two greens a cell.
                let g = (u16::from(px[at[1]]) + u16::from(px[at[2]])) / 2;
                [px[at[0]], g as u8, px[at[3]]]
            }
        }
    }
}

/// The ball-coloured regions of `frame` into `out` (cleared first, at most [`MAX_REGIONS`], in
/// the order the scan met them). A gray frame has none.
pub fn find_regions(
    frame: &FrameView<'_>,
    table: &ColourTable,
    scratch: &mut RegionScratch,
    out: &mut Vec<Region>,
) {
    find_regions_every(frame, table, SCAN_STEP_PX, scratch, out);
}

/// [`find_regions`] testing every `step_px`-th pixel (rounded to whole sites, at least every
/// site): 1 is the full scan the 4-pixel grid is measured against.
pub fn find_regions_every(
    frame: &FrameView<'_>,
    table: &ColourTable,
    step_px: usize,
    scratch: &mut RegionScratch,
    out: &mut Vec<Region>,
) {
    scratch.spare.append(out);
    scratch.tests = 0;
    match Sites::of(frame) {
        Some(Sites::Rgb(v)) => scan(RgbSites(v), table, step_px, scratch, out),
        Some(Sites::Mosaic(v, at)) => scan(MosaicSites(v, at), table, step_px, scratch, out),
        None => {}
    }
}

/// The scan of [`find_regions_every`] over `sites`.
fn scan<S: SiteColour>(
    sites: S,
    table: &ColourTable,
    step_px: usize,
    scratch: &mut RegionScratch,
    out: &mut Vec<Region>,
) {
    let (w, h) = sites.size();
    if w == 0 || h == 0 {
        return;
    }
    if scratch.visited.len() != w * h {
        scratch.visited.clear();
        scratch.visited.resize(w * h, 0);
        scratch.generation = 0;
    }
    scratch.generation = scratch.generation.wrapping_add(1);
    if scratch.generation == 0 {
        scratch.visited.fill(0);
        scratch.generation = 1;
    }
    let gen = scratch.generation;
    let s = sites.site_px();
    let step = (step_px / s).max(1);
    // The grid's sites, offset to the middle of each step.
    let start = step / 2;
    for y in (start..h).step_by(step) {
        scratch.tests += (w - start).div_ceil(step);
        for x in (start..w).step_by(step) {
            let [r, g, b] = sites.colour(x, y);
            if !table.test(r, g, b) || scratch.visited[y * w + x] == gen {
                continue;
            }
            if out.len() >= MAX_REGIONS {
                return;
            }
            let mut region = scratch.spare.pop().unwrap_or_default();
            flood(sites, table, x, y, gen, scratch, &mut region);
            out.push(region);
        }
    }
}

/// Grows the region of the site (`x`, `y`) into `region`.
fn flood<S: SiteColour>(
    sites: S,
    table: &ColourTable,
    x: usize,
    y: usize,
    gen: u16,
    scratch: &mut RegionScratch,
    region: &mut Region,
) {
    let (w, h) = sites.size();
    let s = sites.site_px() as u32;
    region.contour.clear();
    region.truncated = false;
    region.site_px = s;
    let (mut x0, mut x1, mut y0, mut y1) = (x, x + 1, y, y + 1);
    let mut area = 0usize;
    let visited = &mut scratch.visited;
    let stack = &mut scratch.stack;
    stack.clear();
    visited[y * w + x] = gen;
    stack.push((x as u32, y as u32));
    let is_ball = |x: usize, y: usize| {
        let [r, g, b] = sites.colour(x, y);
        table.test(r, g, b)
    };
    while let Some((cx, cy)) = stack.pop() {
        let (cx, cy) = (cx as usize, cy as usize);
        area += 1;
        x0 = x0.min(cx);
        x1 = x1.max(cx + 1);
        y0 = y0.min(cy);
        y1 = y1.max(cy + 1);
        let mut boundary = false;
        let neighbours = [
            (cx.wrapping_sub(1), cy),
            (cx + 1, cy),
            (cx, cy.wrapping_sub(1)),
            (cx, cy + 1),
        ];
        for (nx, ny) in neighbours {
            if nx >= w || ny >= h {
                boundary = true;
                continue;
            }
            let i = ny * w + nx;
            if visited[i] == gen {
                // In this region or tested outside it earlier: only region sites are marked
                // (the others are tested again, a site outside is cheap).
                continue;
            }
            if is_ball(nx, ny) {
                visited[i] = gen;
                stack.push((nx as u32, ny as u32));
            } else {
                boundary = true;
            }
        }
        if boundary && area <= MAX_REGION_SITES && region.contour.len() < MAX_CONTOUR {
            let c = |v: usize| f64::from(v as u32 * s) + 0.5 * f64::from(s - 1);
            region.contour.push(Vector2::new(c(cx), c(cy)));
        }
    }
    region.truncated = area > MAX_REGION_SITES;
    if region.truncated {
        region.contour.clear();
    }
    region.area_sites = area as u32;
    region.box_px = [x0 as u32 * s, x1 as u32 * s, y0 as u32 * s, y1 as u32 * s];
}

/// The luminance (BT.601) at pixel (`x`, `y`) of a colour frame: the pixel's of an RGB frame,
/// the cell's of a mosaic. `None` outside the frame or for a gray one.
pub fn luminance_at(frame: &FrameView<'_>, x: f64, y: f64) -> Option<f64> {
    let sites = Sites::of(frame)?;
    let (w, h) = sites.size();
    let s = sites.site_px() as f64;
    let (sx, sy) = ((x + 0.5) / s, (y + 0.5) / s);
    if !(sx >= 0.0 && sy >= 0.0 && sx < w as f64 && sy < h as f64) {
        return None;
    }
    let [r, g, b] = sites.colour(sx as usize, sy as usize).map(f64::from);
    Some(0.299 * r + 0.587 * g + 0.114 * b)
}

/// The centroid of a small region's colour, pixels: each site of its box grown by one site
/// weighed by how much its R − B (the ball's orange against grays, greens and blues) exceeds
/// the mean along the grown box's border. Sub-site where the box centre is whole sites (a
/// ball 3 px in radius spans three cells of a mosaic). `None` for a gray frame or no weight.
pub fn colour_centroid(frame: &FrameView<'_>, region: &Region) -> Option<Vector2<f64>> {
    let sites = Sites::of(frame)?;
    let (w, h) = sites.size();
    let s = region.site_px as usize;
    let [x0, x1, y0, y1] = region.box_px.map(|v| v as usize / s);
    let (x0, y0) = (x0.saturating_sub(1), y0.saturating_sub(1));
    let (x1, y1) = ((x1 + 1).min(w), (y1 + 1).min(h));
    if x1 <= x0 + 2 || y1 <= y0 + 2 {
        return None;
    }
    let orange = |x: usize, y: usize| {
        let [r, _, b] = sites.colour(x, y);
        f64::from(r) - f64::from(b)
    };
    let (mut border, mut n) = (0.0, 0.0);
    for y in y0..y1 {
        for x in x0..x1 {
            if y == y0 || y + 1 == y1 || x == x0 || x + 1 == x1 {
                border += orange(x, y);
                n += 1.0;
            }
        }
    }
    let bg = border / n;
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for y in y0 + 1..y1 - 1 {
        for x in x0 + 1..x1 - 1 {
            let wgt = orange(x, y) - bg;
            if wgt > 0.0 {
                sw += wgt;
                sx += wgt * x as f64;
                sy += wgt * y as f64;
            }
        }
    }
    let c = |v: f64| v * s as f64 + 0.5 * (s as f64 - 1.0);
    (sw > 0.0).then(|| Vector2::new(c(sx / sw), c(sy / sw)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::RgbImage;
    use crate::markers::balls::colour::HsvRange;

    fn disc_frame(w: usize, h: usize, discs: &[(f64, f64, f64)]) -> RgbImage {
        RgbImage::from_fn(w, h, |x, y| {
            let inside = discs
                .iter()
                .any(|&(cx, cy, r)| (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2) <= r * r);
            if inside {
                [230, 140, 40]
            } else {
                [30, 30, 30]
            }
        })
    }

    /// The RGGB mosaic of an RGB frame.
    fn mosaic(rgb: &RgbImage) -> crate::image::GrayImage {
        crate::image::GrayImage::from_fn(rgb.width(), rgb.height(), |x, y| {
            rgb.get(x, y).unwrap()[BayerPattern::Rggb.channel(x, y)]
        })
    }

    #[test]
    fn every_ball_of_radius_three_is_hit_by_the_grid() {
        // Discs of radius 3 at every sub-step offset: each is found, with its box round it.
        let table = ColourTable::new(&HsvRange::default());
        let mut scratch = RegionScratch::default();
        let mut out = Vec::new();
        for k in 0..16 {
            let (cx, cy) = (
                20.0 + (k % 4) as f64 * 0.5 + 0.25,
                20.0 + (k / 4) as f64 * 0.5,
            );
            let img = disc_frame(48, 48, &[(cx, cy, 3.0)]);
            find_regions(&FrameView::Rgb(img.view()), &table, &mut scratch, &mut out);
            assert_eq!(out.len(), 1, "offset {k}");
            let c = out[0].box_center_px();
            assert!(
                (c - Vector2::new(cx, cy)).norm() < 1.0,
                "{c:?} vs {cx}, {cy}"
            );
            assert!(!out[0].contour.is_empty());
        }
        assert_eq!(scratch.tests, 12 * 12, "a sixteenth of the sites");
    }

    #[test]
    fn the_mosaic_gives_the_same_regions_at_its_cells() {
        let img = disc_frame(80, 60, &[(20.0, 20.0, 6.0), (55.0, 35.0, 9.0)]);
        let table = ColourTable::new(&HsvRange::default());
        let mut scratch = RegionScratch::default();
        let (mut rgb, mut bayer) = (Vec::new(), Vec::new());
        find_regions(&FrameView::Rgb(img.view()), &table, &mut scratch, &mut rgb);
        let m = mosaic(&img);
        find_regions(
            &FrameView::Bayer(m.view(), BayerPattern::Rggb),
            &table,
            &mut scratch,
            &mut bayer,
        );
        assert_eq!((rgb.len(), bayer.len()), (2, 2));
        for (a, b) in rgb.iter().zip(&bayer) {
            assert!((a.box_center_px() - b.box_center_px()).norm() < 1.5);
            let ratio = a.area_px() / b.area_px();
            assert!((0.7..1.4).contains(&ratio), "{ratio}");
        }
        // A quarter of the tests of the RGB frame's grid.
        assert_eq!(scratch.tests, 20 * 15);
    }

    #[test]
    fn a_field_of_orange_is_one_flagged_region_and_gray_frames_have_none() {
        let img = RgbImage::from_fn(300, 200, |_, _| [230, 140, 40]);
        let table = ColourTable::new(&HsvRange::default());
        let mut scratch = RegionScratch::default();
        let mut out = Vec::new();
        find_regions(&FrameView::Rgb(img.view()), &table, &mut scratch, &mut out);
        assert_eq!(out.len(), 1);
        assert!(out[0].truncated && out[0].contour.is_empty());
        let gray = crate::image::GrayImage::new(10, 10);
        find_regions(
            &FrameView::Gray(gray.view()),
            &table,
            &mut scratch,
            &mut out,
        );
        assert!(out.is_empty());
    }
}
