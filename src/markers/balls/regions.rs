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

use super::colour::{ClassTable, ColourTable};
use crate::image::{BayerPattern, FrameView, ImageView, Rgb};

/// Largest region kept as a ball's candidate, sites.
pub const MAX_REGION_SITES: usize = 20_000;
/// Most contour points kept of a region.
pub const MAX_CONTOUR: usize = 4096;
/// Most regions kept from a frame: when more are found, the largest.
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
    /// Its contour: the boundary sites' anchors (where their colour test is decided, see
    /// `Sites::anchor`), pixels (pixel centres at integers).
    pub contour: Vec<Vector2<f64>>,
    /// Whether it is larger than [`MAX_REGION_SITES`] (its contour is not kept).
    pub truncated: bool,
    /// The mean of its sites' anchors, pixels: the region's centroid.
    pub centroid_px: Vector2<f64>,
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

/// The red photosite's place in a cell ([`cell_layout`]'s `at`), pixels from its top-left.
fn red_at(at: [usize; 4]) -> [f64; 2] {
    [(at[0] % 2) as f64, (at[0] / 2) as f64]
}

/// The colours of a frame's sites, for the scan and the flood (one implementation each for
/// RGB frames and mosaics, so the hot loops are compiled for each without a branch on the
/// kind of frame).
trait SiteColour: Copy {
    fn size(&self) -> (usize, usize);
    fn site_px(&self) -> usize;
    /// Where in its site a site's colour test is decided, pixels from the site's top-left
    /// pixel's centre: see [`Sites::anchor`].
    fn anchor(&self) -> [f64; 2];
    fn colour(&self, x: usize, y: usize) -> [u8; 3];
    /// The classes of `n` sites of row `y`, every `step` from `start`, onto `out`.
    fn classify_row(
        &self,
        y: usize,
        (start, step, n): (usize, usize, usize),
        classes: &ClassTable,
        out: &mut Vec<u8>,
    ) {
        out.extend((0..n).map(|k| {
            let [r, g, b] = self.colour(start + k * step, y);
            classes.class(r, g, b)
        }));
    }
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
    fn anchor(&self) -> [f64; 2] {
        [0.0, 0.0]
    }
    #[inline(always)]
    fn colour(&self, x: usize, y: usize) -> [u8; 3] {
        self.0.row(y)[x]
    }
    // The row's slice once, stepped through (the grid's hot loop).
    fn classify_row(
        &self,
        y: usize,
        (start, step, n): (usize, usize, usize),
        classes: &ClassTable,
        out: &mut Vec<u8>,
    ) {
        let row = &self.0.row(y)[start..];
        let from = out.len();
        out.resize(from + n, 0);
        for (class, &[r, g, b]) in out[from..].iter_mut().zip(row.iter().step_by(step)) {
            *class = classes.class(r, g, b);
        }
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
    fn anchor(&self) -> [f64; 2] {
        red_at(self.1)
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
        match *self {
            Sites::Rgb(v) => RgbSites(v).size(),
            Sites::Mosaic(v, at) => MosaicSites(v, at).size(),
        }
    }

    fn site_px(&self) -> usize {
        match *self {
            Sites::Rgb(v) => RgbSites(v).site_px(),
            Sites::Mosaic(v, at) => MosaicSites(v, at).site_px(),
        }
    }

    /// Where in a site its colour test is decided, pixels from its top-left pixel's centre:
    /// a pixel's own place in an RGB frame; in a mosaic, its cell's red photosite. An orange
    /// ball against its black board differs from it mostly in red, so a cell across the
    /// ball's outline passes the test when its red photosite lies inside the outline, fails
    /// when it lies outside, wherever the cell's centre is: a cell's region is the ball
    /// sampled at the red photosites. Taken at the cells' centres instead, an RGGB mosaic's
    /// regions (and the circles fitted to them) sat 0.43 px right of and below the RGB
    /// frame's on the same flight (`landing-day`, 31 frames, all four balls).
    fn anchor(&self) -> [f64; 2] {
        match *self {
            Sites::Rgb(v) => RgbSites(v).anchor(),
            Sites::Mosaic(v, at) => MosaicSites(v, at).anchor(),
        }
    }

    fn colour(&self, x: usize, y: usize) -> [u8; 3] {
        match *self {
            Sites::Rgb(v) => RgbSites(v).colour(x, y),
            Sites::Mosaic(v, at) => MosaicSites(v, at).colour(x, y),
        }
    }
}

/// The ball-coloured regions of `frame` of at least `min_area_px` pixels into `out` (cleared
/// first; at most [`MAX_REGIONS`], the largest when there are more; in the order the scan met
/// them, but for those that replaced smaller ones). A gray frame has none.
///
/// The smaller regions are dropped as they are found, before they count against the cap: over
/// a photographed ground a mosaic's 2×2 cells take false colours at the texture's edges (R, G
/// and B read at different places), dozens of one- and two-cell specks of orange that would
/// otherwise fill the list before the scan reaches the balls.
pub fn find_regions(
    frame: &FrameView<'_>,
    table: &ColourTable,
    min_area_px: f64,
    scratch: &mut RegionScratch,
    out: &mut Vec<Region>,
) {
    let keep = |r: &Region| r.area_px() >= min_area_px;
    find_regions_every(frame, table, SCAN_STEP_PX, &keep, scratch, out);
}

/// [`find_regions`] keeping the regions `keep` accepts (instead of those of a least area: the
/// others are dropped as they are found, before they count against the cap), testing every
/// `step_px`-th pixel (rounded to whole sites, at least every site): 1 is the full scan the
/// 4-pixel grid is measured against.
pub fn find_regions_every(
    frame: &FrameView<'_>,
    table: &ColourTable,
    step_px: usize,
    keep: &dyn Fn(&Region) -> bool,
    scratch: &mut RegionScratch,
    out: &mut Vec<Region>,
) {
    scratch.spare.append(out);
    scratch.tests = 0;
    match Sites::of(frame) {
        Some(Sites::Rgb(v)) => scan(RgbSites(v), table, step_px, keep, scratch, out),
        Some(Sites::Mosaic(v, at)) => scan(MosaicSites(v, at), table, step_px, keep, scratch, out),
        None => {}
    }
}

/// Where [`find_regions_seeded`] grows a region: from the site holding pixel `px`, within the
/// pixels `within_px` ([x0, x1) × [y0, y1)) and up to `max_area_px` pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Seed {
    /// The seed pixel.
    pub px: [usize; 2],
    /// The box the region must stay in.
    pub within_px: [usize; 4],
    /// The largest region, pixels.
    pub max_area_px: f64,
}

/// [`find_regions_every`]'s regions grown only from `seeds` (each that passes `table` and is not yet in a
/// region): the full-resolution regions round the hits of a coarser search
/// ([`grid_patches`]). A region that reaches out of its seed's box or grows larger than its
/// area is left there, flagged [`Region::truncated`] (a dot on the grid, joined at full
/// resolution to a field of its colour, is the field's), so that no seed floods more than
/// that.
pub fn find_regions_seeded(
    frame: &FrameView<'_>,
    table: &ColourTable,
    seeds: &[Seed],
    keep: &dyn Fn(&Region) -> bool,
    scratch: &mut RegionScratch,
    out: &mut Vec<Region>,
) {
    scratch.spare.append(out);
    scratch.tests = 0;
    match Sites::of(frame) {
        Some(Sites::Rgb(v)) => seeded(RgbSites(v), table, seeds, keep, scratch, out),
        Some(Sites::Mosaic(v, at)) => seeded(MosaicSites(v, at), table, seeds, keep, scratch, out),
        None => {}
    }
}

/// Starts a frame's scan: the visited marks sized for `sites` and a new generation.
fn next_generation(scratch: &mut RegionScratch, w: usize, h: usize) -> u16 {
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
    scratch.generation
}

/// Floods the region of site (`x`, `y`) (within the sites and size `within`, see [`flood`]) when it
/// passes `table` and is not yet in one, and keeps it in `out` as [`find_regions`] says (at
/// most [`MAX_REGIONS`], the largest).
#[allow(clippy::too_many_arguments)]
fn grow<S: SiteColour>(
    sites: S,
    table: &ColourTable,
    x: usize,
    y: usize,
    within: Option<([usize; 4], usize)>,
    gen: u16,
    keep: &dyn Fn(&Region) -> bool,
    scratch: &mut RegionScratch,
    out: &mut Vec<Region>,
) {
    let (w, h) = sites.size();
    let [r, g, b] = sites.colour(x, y);
    if !table.test(r, g, b) || scratch.visited[y * w + x] == gen {
        return;
    }
    let mut region = scratch.spare.pop().unwrap_or_default();
    let within = within.unwrap_or(([0, w, 0, h], usize::MAX));
    flood(sites, table, x, y, within, gen, scratch, &mut region);
    if !keep(&region) {
        scratch.spare.push(region);
    } else if out.len() < MAX_REGIONS {
        out.push(region);
    } else {
        // Full: the new one replaces the smallest kept, if it is larger.
        let (k, smallest) = out
            .iter()
            .enumerate()
            .min_by_key(|(_, r)| r.area_sites)
            .map(|(k, r)| (k, r.area_sites))
            .unwrap_or((0, u32::MAX));
        if region.area_sites > smallest {
            std::mem::swap(&mut out[k], &mut region);
        }
        scratch.spare.push(region);
    }
}

/// The seeded growth of [`find_regions_seeded`] over `sites`.
fn seeded<S: SiteColour>(
    sites: S,
    table: &ColourTable,
    seeds: &[Seed],
    keep: &dyn Fn(&Region) -> bool,
    scratch: &mut RegionScratch,
    out: &mut Vec<Region>,
) {
    let (w, h) = sites.size();
    if w == 0 || h == 0 {
        return;
    }
    let gen = next_generation(scratch, w, h);
    let s = sites.site_px();
    for seed in seeds {
        let (x, y) = (seed.px[0] / s, seed.px[1] / s);
        let [x0, x1, y0, y1] = seed.within_px;
        // The box in sites: those it overlaps.
        let within = [x0 / s, x1.div_ceil(s).min(w), y0 / s, y1.div_ceil(s).min(h)];
        let most = (seed.max_area_px / (s * s) as f64).clamp(1.0, 1e9) as usize;
        if x < w && y < h {
            scratch.tests += 1;
            grow(
                sites,
                table,
                x,
                y,
                Some((within, most)),
                gen,
                keep,
                scratch,
                out,
            );
        }
    }
}

/// A 4-connected patch of one class on the scan grid ([`grid_patches`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GridPatch {
    /// Its class ([`ClassTable::class`]: the table's index + 1).
    pub class: u8,
    /// Its grid points.
    pub points: u32,
    /// Its bounding box on the grid, points, [x0, x1) × [y0, y1).
    pub box_points: [u32; 4],
    /// One of its points, pixels (the top-left pixel of the point's site).
    pub seed_px: [usize; 2],
    /// Its outermost points, pixels: first and last column, first and last row.
    pub points_px: [usize; 4],
    /// The grid's step, pixels.
    pub step_px: usize,
    /// The pixels within two grid steps of its points, [x0, x1) × [y0, y1): where a convex
    /// region whose grid points are the patch's lies (a disc's edge may cross the next row of
    /// points between two of them, and reach a little beyond it).
    pub near_px: [usize; 4],
}

/// Buffers of [`grid_patches`].
#[derive(Clone, Debug, Default)]
pub struct GridScratch {
    /// Per grid point its class, cleared as the patches are taken.
    classes: Vec<u8>,
    stack: Vec<(u32, u32)>,
}

/// The grid of [`find_regions_every`] classed at once for several colours (`classes`), and its
/// 4-connected patches of one class into `out` (cleared first): a coarse view of the frame's
/// coloured regions (a patch's points times the step squared is about its area) in one pass,
/// from which a caller floods at full resolution only the patches that could be what it looks
/// for ([`find_regions_seeded`]). The grid's points are every `step_px`-th pixel (whole sites)
/// as in [`find_regions_every`].
pub fn grid_patches(
    frame: &FrameView<'_>,
    classes: &ClassTable,
    step_px: usize,
    scratch: &mut GridScratch,
    out: &mut Vec<GridPatch>,
) {
    out.clear();
    match Sites::of(frame) {
        Some(Sites::Rgb(v)) => patches(RgbSites(v), classes, step_px, scratch, out),
        Some(Sites::Mosaic(v, at)) => patches(MosaicSites(v, at), classes, step_px, scratch, out),
        None => {}
    }
}

fn patches<S: SiteColour>(
    sites: S,
    classes: &ClassTable,
    step_px: usize,
    scratch: &mut GridScratch,
    out: &mut Vec<GridPatch>,
) {
    let (w, h) = sites.size();
    let s = sites.site_px();
    let step = (step_px / s).max(1);
    let start = step / 2;
    if w <= start || h <= start {
        return;
    }
    let (gw, gh) = ((w - start).div_ceil(step), (h - start).div_ceil(step));
    let grid = &mut scratch.classes;
    grid.clear();
    grid.reserve(gw * gh);
    for gy in 0..gh {
        sites.classify_row(start + gy * step, (start, step, gw), classes, grid);
    }
    let site_px = |g: usize| (start + g * step) * s;
    // Two steps before the first point, to two steps after the last (in sites), as pixels.
    let near = |g0: u32, g1: u32, n: usize| {
        let (g0, g1) = (g0 as usize, g1 as usize);
        [
            (start + g0 * step).saturating_sub(2 * step) * s,
            (start + (g1 + 1) * step + 1).min(n) * s,
        ]
    };
    for i in 0..gw * gh {
        let class = grid[i];
        if class == 0 {
            continue;
        }
        let (x, y) = (i % gw, i / gw);
        let mut patch = GridPatch {
            class,
            points: 0,
            box_points: [x as u32, x as u32 + 1, y as u32, y as u32 + 1],
            seed_px: [site_px(x), site_px(y)],
            points_px: [0; 4],
            step_px: step * s,
            near_px: [0; 4],
        };
        grid[i] = 0;
        scratch.stack.clear();
        scratch.stack.push((x as u32, y as u32));
        while let Some((cx, cy)) = scratch.stack.pop() {
            patch.points += 1;
            let b = &mut patch.box_points;
            b[0] = b[0].min(cx);
            b[1] = b[1].max(cx + 1);
            b[2] = b[2].min(cy);
            b[3] = b[3].max(cy + 1);
            let (cx, cy) = (cx as usize, cy as usize);
            let neighbours = [
                (cx.wrapping_sub(1), cy),
                (cx + 1, cy),
                (cx, cy.wrapping_sub(1)),
                (cx, cy + 1),
            ];
            for (nx, ny) in neighbours {
                if nx < gw && ny < gh && grid[ny * gw + nx] == class {
                    grid[ny * gw + nx] = 0;
                    scratch.stack.push((nx as u32, ny as u32));
                }
            }
        }
        let [x0, x1, y0, y1] = patch.box_points;
        let ([a, b], [c, d]) = (near(x0, x1, w), near(y0, y1, h));
        patch.near_px = [a, b, c, d];
        let p = |g: u32| site_px(g as usize);
        patch.points_px = [p(x0), p(x1 - 1), p(y0), p(y1 - 1)];
        out.push(patch);
    }
}

/// The scan of [`find_regions_every`] over `sites`.
fn scan<S: SiteColour>(
    sites: S,
    table: &ColourTable,
    step_px: usize,
    keep: &dyn Fn(&Region) -> bool,
    scratch: &mut RegionScratch,
    out: &mut Vec<Region>,
) {
    let (w, h) = sites.size();
    if w == 0 || h == 0 {
        return;
    }
    let gen = next_generation(scratch, w, h);
    let s = sites.site_px();
    let step = (step_px / s).max(1);
    // The grid's sites, offset to the middle of each step.
    let start = step / 2;
    for y in (start..h).step_by(step) {
        scratch.tests += w.saturating_sub(start).div_ceil(step);
        for x in (start..w).step_by(step) {
            grow(sites, table, x, y, None, gen, keep, scratch, out);
        }
    }
}

/// Grows the region of the site (`x`, `y`) into `region`; when it reaches a site outside
/// `within`'s box ([x0, x1) × [y0, y1), sites) or more sites than its count, the growth stops
/// there and the region is flagged truncated.
#[allow(clippy::too_many_arguments)]
fn flood<S: SiteColour>(
    sites: S,
    table: &ColourTable,
    x: usize,
    y: usize,
    (within, most): ([usize; 4], usize),
    gen: u16,
    scratch: &mut RegionScratch,
    region: &mut Region,
) {
    let (w, h) = sites.size();
    let s = sites.site_px() as u32;
    let anchor = sites.anchor();
    region.contour.clear();
    region.truncated = false;
    region.site_px = s;
    let (mut x0, mut x1, mut y0, mut y1) = (x, x + 1, y, y + 1);
    let mut area = 0usize;
    let (mut sx, mut sy) = (0usize, 0usize);
    let visited = &mut scratch.visited;
    let stack = &mut scratch.stack;
    stack.clear();
    visited[y * w + x] = gen;
    stack.push((x as u32, y as u32));
    let is_ball = |x: usize, y: usize| {
        let [r, g, b] = sites.colour(x, y);
        table.test(r, g, b)
    };
    let mut spilled = false;
    while let Some((cx, cy)) = stack.pop() {
        if spilled || area >= most {
            spilled = true;
            break;
        }
        let (cx, cy) = (cx as usize, cy as usize);
        area += 1;
        sx += cx;
        sy += cy;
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
                if !(within[0] <= nx && nx < within[1] && within[2] <= ny && ny < within[3]) {
                    spilled = true;
                    break;
                }
                visited[i] = gen;
                stack.push((nx as u32, ny as u32));
            } else {
                boundary = true;
            }
        }
        if boundary && area <= MAX_REGION_SITES && region.contour.len() < MAX_CONTOUR {
            let c = |v: usize, a: f64| f64::from(v as u32 * s) + a;
            region
                .contour
                .push(Vector2::new(c(cx, anchor[0]), c(cy, anchor[1])));
        }
    }
    region.truncated = spilled || area > MAX_REGION_SITES;
    if region.truncated {
        region.contour.clear();
    }
    region.area_sites = area as u32;
    let mean = |v: usize, a: f64| (v as f64 / area as f64) * f64::from(s) + a;
    region.centroid_px = Vector2::new(mean(sx, anchor[0]), mean(sy, anchor[1]));
    region.box_px = [x0 as u32 * s, x1 as u32 * s, y0 as u32 * s, y1 as u32 * s];
}

/// The luminance (BT.601) at pixel (`x`, `y`) of a colour frame: the pixel's of an RGB frame,
/// the cell's of a mosaic. `None` outside the frame or for a gray one.
pub fn luminance_at(frame: &FrameView<'_>, x: f64, y: f64) -> Option<f64> {
    let [r, g, b] = colour_at(frame, x, y)?.map(f64::from);
    Some(0.299 * r + 0.587 * g + 0.114 * b)
}

/// The colour (R, G, B) at pixel (`x`, `y`) of a colour frame: the pixel's of an RGB frame,
/// the cell's of a mosaic (its R, the mean of its two G, its B). `None` outside the frame or
/// for a gray one.
pub fn colour_at(frame: &FrameView<'_>, x: f64, y: f64) -> Option<[u8; 3]> {
    let sites = Sites::of(frame)?;
    let (w, h) = sites.size();
    let s = sites.site_px() as f64;
    let (sx, sy) = ((x + 0.5) / s, (y + 0.5) / s);
    if !(sx >= 0.0 && sy >= 0.0 && sx < w as f64 && sy < h as f64) {
        return None;
    }
    Some(sites.colour(sx as usize, sy as usize))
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
    let [ax, ay] = sites.anchor();
    let c = |v: f64, a: f64| v * s as f64 + a;
    (sw > 0.0).then(|| Vector2::new(c(sx / sw, ax), c(sy / sw, ay)))
}

/// The centre of a ball's disc from its photosites, pixels, given its outline's circle
/// roughly (`disc`: centre, radius, pixels): each photosite within [`DISC_SLACK_PX`] of the
/// circle, in its own channel (an RGB pixel's three, a mosaic's one: every photosite at its
/// own place, none read at its cell's), weighed by how far it rises from the board (the
/// median of a ring [`RING_PX`] wide just outside) towards the ball's level in that channel
/// (the mean of the disc's inner half), in shares of that rise up to `saturate`. At a half
/// ([`SATURATE_WHOLE`]) the disc's photosites count whole and its outline's by their cover,
/// whatever the shading above half the level (a Lambertian sphere's lit side and its limb
/// then weigh alike): for discs large enough that the shading would move a linear centroid.
/// Linear ([`SATURATE_SMALL`]) for discs a few photosites across, which a saturated weight
/// quantises to the sampling grid. On `landing-day` (45 frames, every ball against the truth,
/// the std of x and y): balls 4.5–7.5 m away (2.4–4 px in radius) 0.13–0.16 px saturated
/// against 0.08–0.13 px linear in the mosaic (RGB 0.04–0.05 against 0.02–0.03 px); nearer
/// (4–15 px) linear 0.10 px (RGB) and 0.12 px (mosaic), saturated 0.03 and 0.07 px. Each
/// channel weighs by the square of its rise (an orange ball rises mostly in red, least in
/// blue, whose noise would otherwise count as much). A circle, not the box, so that the
/// ground beyond the board's edge (a ball's outline is some pixels from it far away) stays
/// out. `None` for a gray frame, a disc off the frame or no contrast.
///
/// A motion-blurred ball, a disc swept along a line, is the same with the circle swept along
/// the segment `centre ± half_axis` of `disc` (zero for a still ball): linear weights then give the ball's
/// place at mid-exposure.
pub fn disc_centroid(
    frame: &FrameView<'_>,
    disc: SweptDisc,
    saturate: f64,
) -> Option<Vector2<f64>> {
    // The circle about the rough centre clips the disc on the far side of it: again about
    // the centroid, while that moves.
    let mut at = disc.centre;
    for _ in 0..DISC_PASSES {
        let next = disc_centroid_once(frame, SweptDisc { centre: at, ..disc }, saturate)?;
        let moved = (next - at).norm();
        at = next;
        if moved < 0.1 {
            break;
        }
    }
    Some(at)
}

/// `f(x, y, d², channel, value)` for each photosite of the pixel box `[x0, x1) × [y0, y1)`
/// of a colour frame, d² its squared distance from the segment `centre ± half_axis`.
#[inline(always)]
fn photosites(
    frame: &FrameView<'_>,
    [x0, x1, y0, y1]: [usize; 4],
    centre: Vector2<f64>,
    half_axis: Vector2<f64>,
    mut f: impl FnMut(usize, usize, f64, usize, f64),
) {
    let aa = half_axis.norm_squared();
    let d2 = |x: usize, y: usize| {
        let d = Vector2::new(x as f64, y as f64) - centre;
        if aa > 0.0 {
            let t = (d.dot(&half_axis) / aa).clamp(-1.0, 1.0);
            (d - t * half_axis).norm_squared()
        } else {
            d.norm_squared()
        }
    };
    for y in y0..y1 {
        match frame {
            FrameView::Rgb(v) => {
                for (x, px) in (x0..x1).zip(&v.row(y)[x0..x1]) {
                    let d2 = d2(x, y);
                    for (c, &value) in px.iter().enumerate() {
                        f(x, y, d2, c, f64::from(value));
                    }
                }
            }
            FrameView::Bayer(v, pattern) => {
                for (x, &value) in (x0..x1).zip(&v.row(y)[x0..x1]) {
                    f(x, y, d2(x, y), pattern.channel(x, y), f64::from(value));
                }
            }
            FrameView::Gray(_) => {}
        }
    }
}

/// Passes of [`disc_centroid`] at most.
const DISC_PASSES: usize = 2;

/// A ball's outline for [`disc_centroid`]: a circle swept along a segment (a disc when the
/// segment is a point), pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweptDisc {
    /// The segment's middle: the ball at mid-exposure.
    pub centre: Vector2<f64>,
    /// Half the segment (zero for a still ball).
    pub half_axis: Vector2<f64>,
    /// The circle's radius.
    pub radius: f64,
}

/// One pass of [`disc_centroid`] about `disc.centre`.
fn disc_centroid_once(
    frame: &FrameView<'_>,
    disc: SweptDisc,
    saturate: f64,
) -> Option<Vector2<f64>> {
    let SweptDisc {
        centre,
        half_axis,
        radius,
    } = disc;
    let (w, h) = match frame {
        FrameView::Rgb(v) => (v.width(), v.height()),
        FrameView::Bayer(v, _) => (v.width(), v.height()),
        FrameView::Gray(_) => return None,
    };
    let (inner, outer) = (radius + DISC_SLACK_PX, radius + DISC_SLACK_PX + RING_PX);
    let lo = |c: f64, a: f64| (c - a.abs() - outer).floor().max(0.0) as usize;
    let hi = |c: f64, a: f64, n: usize| ((c + a.abs() + outer).ceil() as usize + 1).min(n);
    let (a, c) = (half_axis, centre);
    let (x0, x1, y0, y1) = (lo(c.x, a.x), hi(c.x, a.x, w), lo(c.y, a.y), hi(c.y, a.y, h));
    if !(centre.x >= 0.0 && centre.y >= 0.0) || x1 < x0 + 3 || y1 < y0 + 3 {
        return None;
    }
    let area = [x0, x1, y0, y1];
    // The board's level per channel (the ring's median: a few pixels of ground or of a
    // neighbour do not move it) and the ball's (its inner half's mean).
    let mut ring = [[0u8; MAX_RING]; 3];
    let (mut rn, mut core, mut cn) = ([0usize; 3], [0.0; 3], [0.0; 3]);
    let (inner2, outer2, core2) = (inner * inner, outer * outer, 0.25 * radius * radius);
    photosites(frame, area, centre, half_axis, |_, _, d2, c, v| {
        if d2 > inner2 && d2 <= outer2 && rn[c] < MAX_RING {
            ring[c][rn[c]] = v as u8;
            rn[c] += 1;
        } else if d2 <= core2.max(CORE_LEAST_PX * CORE_LEAST_PX) {
            core[c] += v;
            cn[c] += 1.0;
        }
    });
    let (mut board, mut rises, mut weight) = ([0.0; 3], [0.0; 3], [0.0; 3]);
    for c in 0..3 {
        if rn[c] == 0 || cn[c] == 0.0 {
            continue;
        }
        let values = &mut ring[c][..rn[c]];
        let mid = values.len() / 2;
        board[c] = f64::from(*values.select_nth_unstable(mid).1);
        let rise = core[c] / cn[c] - board[c];
        // A channel that hardly rises is noise.
        if rise >= MIN_RISE {
            rises[c] = rise;
            weight[c] = rise * rise;
        }
    }
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    photosites(frame, area, centre, half_axis, |x, y, d2, c, v| {
        if d2 <= inner2 && weight[c] > 0.0 {
            let cover = ((v - board[c]) / rises[c]).clamp(0.0, saturate) * weight[c];
            sw += cover;
            sx += cover * x as f64;
            sy += cover * y as f64;
        }
    });
    (sw > 0.0).then(|| Vector2::new(sx / sw, sy / sw))
}

/// [`disc_centroid`]'s weight for a ball's whole outline (the RHT's circle): saturating at
/// half the rise...
pub const SATURATE_WHOLE: f64 = 0.5;
/// ... and for a small ball's (linear).
pub const SATURATE_SMALL: f64 = f64::INFINITY;
/// [`disc_centroid`] counts the photosites within this many pixels outside the circle (its
/// radius is rough; the outline's blur)...
pub const DISC_SLACK_PX: f64 = 1.5;
/// ... and takes the board's level from a ring this wide outside them.
pub const RING_PX: f64 = 1.5;
/// The ball's level is taken within at least this radius, pixels (any disc of 1.5 px holds
/// a mosaic's every channel).
const CORE_LEAST_PX: f64 = 1.5;
/// Most photosites of a channel kept of the ring.
const MAX_RING: usize = 512;
/// A channel rising less than this many levels from the board to the ball is left out of
/// [`disc_centroid`].
const MIN_RISE: f64 = 12.0;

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

    /// A still ball's outline.
    fn still(centre: Vector2<f64>, radius: f64) -> SweptDisc {
        SweptDisc {
            centre,
            half_axis: Vector2::zeros(),
            radius,
        }
    }

    /// An orange ball on a black board, its outline anti-aliased (8×8 samples a pixel), lit
    /// from the left: 1 at its left edge down to `dark` at its right.
    fn shaded_ball(w: usize, h: usize, c: (f64, f64), r: f64, dark: f64) -> RgbImage {
        RgbImage::from_fn(w, h, |x, y| {
            let (mut cover, mut light) = (0.0, 0.0);
            for k in 0..64 {
                let sx = x as f64 - 0.5 + ((k % 8) as f64 + 0.5) / 8.0;
                let sy = y as f64 - 0.5 + ((k / 8) as f64 + 0.5) / 8.0;
                if (sx - c.0).powi(2) + (sy - c.1).powi(2) <= r * r {
                    cover += 1.0 / 64.0;
                    light += (1.0 - (1.0 - dark) * (sx - c.0 + r) / (2.0 * r)) / 64.0;
                }
            }
            let level = |ball: f64, board: f64| (board * (1.0 - cover) + ball * light) as u8;
            [level(230.0, 25.0), level(140.0, 25.0), level(40.0, 25.0)]
        })
    }

    #[test]
    fn the_disc_centroid_finds_a_ball_to_a_tenth_of_a_pixel_in_rgb_and_the_mosaic() {
        // Small balls (linear weights) and large ones (saturated, under shading that moves a
        // plain centroid towards the light), at sub-pixel offsets, from a rough centre a pixel
        // off (and for the small ones a radius 10% short). The worst errors, RGB and mosaic:
        // a 3 px ball a sampling grid's aliasing off in the mosaic, the shading's pull on the
        // limb's cover for both.
        for (r, saturate, dark, rough_r, bound) in [
            (3.0, SATURATE_SMALL, 0.8, 0.9, [0.12, 0.3]),
            (12.0, SATURATE_WHOLE, 0.5, 1.0, [0.15, 0.15]),
        ] {
            let mut worst = [0.0f64; 2];
            for k in 0..9 {
                let c = (
                    30.0 + (k % 3) as f64 / 3.0 + 0.1,
                    30.0 + (k / 3) as f64 / 3.0,
                );
                let img = shaded_ball(64, 64, c, r, dark);
                let truth = Vector2::new(c.0, c.1);
                let rough = truth + Vector2::new(0.7, -0.6);
                let m = mosaic(&img);
                for (i, frame) in [
                    FrameView::Rgb(img.view()),
                    FrameView::Bayer(m.view(), BayerPattern::Rggb),
                ]
                .iter()
                .enumerate()
                {
                    let got = disc_centroid(frame, still(rough, rough_r * r), saturate).unwrap();
                    worst[i] = worst[i].max((got - truth).norm());
                }
            }
            assert!(
                worst[0] < bound[0] && worst[1] < bound[1],
                "radius {r}: worst {worst:?} px (RGB, mosaic)"
            );
        }
        // A plain centroid is pulled towards the light by the shading.
        let img = shaded_ball(64, 64, (30.0, 30.0), 12.0, 0.5);
        let plain = disc_centroid(
            &FrameView::Rgb(img.view()),
            still(Vector2::new(30.0, 30.0), 12.0),
            SATURATE_SMALL,
        )
        .unwrap();
        assert!(plain.x < 29.5, "{plain:?}");
        let gray = crate::image::GrayImage::new(64, 64);
        let gray = FrameView::Gray(gray.view());
        assert!(
            disc_centroid(&gray, still(Vector2::new(30.0, 30.0), 5.0), SATURATE_WHOLE).is_none()
        );
    }

    #[test]
    fn a_streak_is_placed_at_mid_exposure_along_its_sweep() {
        // A ball of 5 px swept 12 px diagonally over the exposure (9 sub-frames averaged),
        // from a rough centre a pixel off: the swept circle's photosites give the middle.
        let (r, sweep) = (5.0, Vector2::new(9.6, 7.2));
        let mid = Vector2::new(31.3, 30.6);
        let frames: Vec<RgbImage> = (0..9)
            .map(|k| {
                let p = mid + sweep * ((k as f64 - 4.0) / 8.0);
                shaded_ball(64, 64, (p.x, p.y), r, 1.0)
            })
            .collect();
        let img = RgbImage::from_fn(64, 64, |x, y| {
            let sum = frames.iter().fold([0u32; 3], |acc, f| {
                let p = f.get(x, y).unwrap();
                [0, 1, 2].map(|c| acc[c] + u32::from(p[c]))
            });
            sum.map(|v| (v / 9) as u8)
        });
        let m = mosaic(&img);
        let rough = mid + Vector2::new(-0.8, 0.6);
        for frame in [
            FrameView::Rgb(img.view()),
            FrameView::Bayer(m.view(), BayerPattern::Rggb),
        ] {
            let swept = SweptDisc {
                centre: rough,
                half_axis: 0.5 * sweep,
                radius: r,
            };
            let got = disc_centroid(&frame, swept, SATURATE_SMALL).unwrap();
            assert!((got - mid).norm() < 0.15, "{got:?}");
            // As a disc, its circle clips the sweep's ends.
            let disc = disc_centroid(&frame, still(rough, r), SATURATE_SMALL).unwrap();
            assert!((disc - mid).norm() > (got - mid).norm());
        }
    }

    #[test]
    fn specks_of_false_colour_neither_fill_the_list_nor_hide_a_ball() {
        // A mosaic's cells take false colours at a texture's edges: hundreds of one-cell
        // specks above the ball. Dropped by size, they leave the ball in the list; with more
        // regions than the list holds, the largest are kept.
        let specks: Vec<(f64, f64, f64)> = (0..300)
            .map(|k| {
                (
                    2.0 + (k % 30) as f64 * 4.0,
                    2.0 + (k / 30) as f64 * 4.0,
                    0.5,
                )
            })
            .collect();
        let mut discs = specks.clone();
        discs.push((60.0, 100.0, 6.0));
        let img = disc_frame(124, 120, &discs);
        let table = ColourTable::new(&HsvRange::default());
        let mut scratch = RegionScratch::default();
        let mut out = Vec::new();
        let frame = FrameView::Rgb(img.view());
        find_regions(&frame, &table, 0.0, &mut scratch, &mut out);
        assert_eq!(out.len(), MAX_REGIONS);
        assert!(
            out.iter().any(|r| r.area_px() > 100.0),
            "the largest kept when full"
        );
        find_regions(&frame, &table, 12.0, &mut scratch, &mut out);
        assert_eq!(out.len(), 1);
        assert!((out[0].box_center_px() - Vector2::new(60.0, 100.0)).norm() < 1.0);
    }

    #[test]
    fn a_mosaic_region_is_sampled_at_its_cells_red_photosites() {
        // Read at the cells' centres, the RGGB contour of a disc sat half a pixel right of
        // and below it; at the red photosites it is centred within a sampling grid's
        // aliasing (the circle fitted to it, over 16 sub-pixel offsets).
        for pattern in [BayerPattern::Rggb, BayerPattern::Bggr, BayerPattern::Grbg] {
            let mut bias = Vector2::zeros();
            for k in 0..16 {
                let c = (
                    30.0 + (k % 4) as f64 * 0.5 + 0.25,
                    30.0 + (k / 4) as f64 * 0.5,
                );
                let img = disc_frame(64, 64, &[(c.0, c.1, 9.0)]);
                let m = crate::image::GrayImage::from_fn(64, 64, |x, y| {
                    img.get(x, y).unwrap()[pattern.channel(x, y)]
                });
                let table = ColourTable::new(&HsvRange::default());
                let mut scratch = RegionScratch::default();
                let mut out = Vec::new();
                find_regions(
                    &FrameView::Bayer(m.view(), pattern),
                    &table,
                    0.0,
                    &mut scratch,
                    &mut out,
                );
                assert_eq!(out.len(), 1);
                let (centre, _) =
                    crate::markers::balls::rht::fit_circle(out[0].contour.iter().copied()).unwrap();
                bias += (centre - Vector2::new(c.0, c.1)) / 16.0;
            }
            // At the cells' centres the bias would be half a pixel more, towards the cell's
            // red photosite's opposite corner.
            assert!(bias.norm() < 0.2, "{pattern:?}: {bias:?} px");
        }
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
            find_regions(
                &FrameView::Rgb(img.view()),
                &table,
                0.0,
                &mut scratch,
                &mut out,
            );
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
        find_regions(
            &FrameView::Rgb(img.view()),
            &table,
            0.0,
            &mut scratch,
            &mut rgb,
        );
        let m = mosaic(&img);
        find_regions(
            &FrameView::Bayer(m.view(), BayerPattern::Rggb),
            &table,
            0.0,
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
        find_regions(
            &FrameView::Rgb(img.view()),
            &table,
            0.0,
            &mut scratch,
            &mut out,
        );
        assert_eq!(out.len(), 1);
        assert!(out[0].truncated && out[0].contour.is_empty());
        let gray = crate::image::GrayImage::new(10, 10);
        find_regions(
            &FrameView::Gray(gray.view()),
            &table,
            0.0,
            &mut scratch,
            &mut out,
        );
        assert!(out.is_empty());
    }

    #[test]
    fn the_grid_patches_class_every_colour_at_once_and_seeds_grow_the_same_regions() {
        // Two discs, one of radius 3 (a point or two of the grid) and one of 9, on an RGB frame
        // and its mosaic: one patch each, of the orange class, near boxes round them; grown
        // from their seeds, the regions of the full scan.
        let img = disc_frame(80, 60, &[(20.3, 20.6, 3.0), (55.0, 35.0, 9.0)]);
        let orange = ColourTable::new(&HsvRange::default());
        let blue = ColourTable::new(&HsvRange {
            hue_deg: (200.0, 250.0),
            min_saturation: 0.4,
            min_value: 0.15,
        });
        let classes = ClassTable::new(&[blue.clone(), orange.clone()]);
        assert_eq!(classes.class(230, 140, 40), 2);
        assert_eq!(classes.class(40, 60, 220), 1);
        assert_eq!(classes.class(30, 30, 30), 0);
        let m = mosaic(&img);
        for frame in [
            FrameView::Rgb(img.view()),
            FrameView::Bayer(m.view(), BayerPattern::Rggb),
        ] {
            let (mut grid, mut patches) = (GridScratch::default(), Vec::new());
            grid_patches(&frame, &classes, SCAN_STEP_PX, &mut grid, &mut patches);
            assert_eq!(patches.len(), 2, "{patches:?}");
            let mut scratch = RegionScratch::default();
            let (mut full, mut grown) = (Vec::new(), Vec::new());
            find_regions(&frame, &orange, 0.0, &mut scratch, &mut full);
            for (p, (cx, cy, r)) in patches.iter().zip([(20.3, 20.6, 3.0), (55.0, 35.0, 9.0)]) {
                assert_eq!(p.class, 2);
                let [x0, x1, y0, y1] = p.near_px.map(|v| v as f64);
                assert!(
                    x0 <= cx - r && cx + r < x1 && y0 <= cy - r && cy + r < y1,
                    "{p:?}"
                );
            }
            let seeds: Vec<Seed> = patches
                .iter()
                .map(|p| Seed {
                    px: p.seed_px,
                    within_px: p.near_px,
                    max_area_px: f64::INFINITY,
                })
                .collect();
            find_regions_seeded(&frame, &orange, &seeds, &|_| true, &mut scratch, &mut grown);
            assert_eq!(grown, full);
            assert!(grown.iter().all(|r| !r.truncated));
            // A seed boxed tighter than its region leaves it flagged, grown no further.
            let tight = [Seed {
                px: patches[1].seed_px,
                within_px: [50, 60, 30, 40],
                max_area_px: f64::INFINITY,
            }];
            find_regions_seeded(&frame, &orange, &tight, &|_| true, &mut scratch, &mut grown);
            assert_eq!(grown.len(), 1);
            assert!(grown[0].truncated && grown[0].area_px() < full[1].area_px());
        }
    }
}
