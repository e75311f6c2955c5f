//! Paper 004's pattern: four filled circles, red, green, blue and yellow, printed on white
//! paper (`dots`). Colour names each point, so there is no labelling to search; the pose is
//! the shared planar solution refined by LM (paper 004's small-rotation update,
//! [`crate::pose::refine_lm`]), which the detector runs on the four centres.
//!
//! The layout, in units of S (the side of the board's square): the dots' centres at
//! (±0.3, ±0.3) S, each 0.1 S in radius, red at top left, green top right, blue bottom right,
//! yellow bottom left (x right, y up, seen from the front). The default S is 0.21 m, the short
//! side of an A4 sheet: dots 42 mm across, their centres 126 mm apart. `touchdown sim --points
//! dots` renders the same [`DotLayout`].
//!
//! Pipeline: the four colours' HSV ranges ([`DotColours`]) as one class table
//! ([`ClassTable`]), which classes the `balls` family's 4-pixel grid in one pass; its patches
//! of one colour ([`grid_patches`]) that could be dots (no larger than the largest, filling
//! their box as a disc's points do), and of those only the ones near a patch of the colour
//! found least often, of a size to pair with it and with paper beside them, are grown at full
//! resolution ([`find_regions_seeded`], each within two grid steps of its patch: a speck of
//! grass joined to the field it is part of stops there); the regions kept are dots: a feasible
//! size, filling their box as an ellipse does, each centred on its centroid. Candidates: one
//! dot of each colour (the nearest few of each to a dot of the rarest colour), the four in the
//! layout's cyclic order (a view of the print's front keeps it), of alike sizes, spaced as on
//! the sheet, with white paper between them (near gray, even and smooth at nine places: not
//! the grain of pale gravel; even on either side of a straight edge where a shadow crosses
//! the sheet, and whiter than the yellow ink beside it or round the yellow dot), each dot as
//! large as the homography of the sheet's centres makes it there (not a game mat's larger
//! dots), ranked by how like the sheet their sizes and spacing are ([`DotQuad::score`]). On a
//! raw mosaic each dot's centre is moved to the photosites of the channels its ink darkens
//! (`mosaic_shift`).
//!
//! The colours are referenced to the paper's white, beyond the paper: the tables are built for
//! a white balance ([`BalancedTables`]), the paper's colour between the dots of the sheet found
//! is measured every frame, and the next frame's tables correct it to gray (a camera whose
//! white balance is warm or cool shifts the dots' hues and the paper's saturation alike). With
//! no sheet in view the balance falls back, a frame at a time, through a few presets
//! ([`PRESET_WHITES`]: neutral, warm, cool), so that a sheet under a strong cast is found
//! within three frames. Once a pose is known each dot's centre is corrected for the
//! perspective bias of a circle's centre ([`crate::geometry::conic::circle_centre_bias`]).

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::balls::colour::{BalanceLut, ClassTable, ColourTable, HsvRange, WhiteBalance};
use super::balls::regions::{
    colour_at, find_regions_seeded, grid_patches, GridPatch, GridScratch, Region, RegionScratch,
    Seed, SCAN_STEP_PX,
};
use super::{
    check_positive, print_cover, render_print_levels, Identified, Input, MarkerError, MarkerFamily,
    NoteValue, Notes, Reads, Scratch, PRINT_SS,
};
use crate::geometry::conic::{
    circle_centre_bias, ideal_from_pixel, ideal_homography, pixel_from_ideal,
};
use crate::geometry::{Camera, MarkerToCamera};
use crate::image::{FrameView, GrayImage, RgbImage};
use crate::pose::Correspondence;

/// The default board: an A4 sheet's short side, metres.
pub const DEFAULT_SIDE_M: f64 = 0.21;
/// A dot's centre is this far from the sheet's centre on each axis, units of S.
pub const DOT_OFFSET: f64 = 0.3;
/// A dot's radius, units of S.
pub const DOT_RADIUS: f64 = 0.1;
/// The dots' colours in layout order, for messages and notes.
pub const NAMES: [&str; 4] = ["red", "green", "blue", "yellow"];
/// The dots' reflectance in R, G and B (linear): the renderer's dots and, as sRGB, the print.
pub const ALBEDO: [[f64; 3]; 4] = [
    [0.60, 0.05, 0.05],
    [0.06, 0.45, 0.10],
    [0.05, 0.10, 0.55],
    [0.70, 0.60, 0.05],
];
/// [`ALBEDO`] as 8-bit sRGB, the print's colours.
pub const PRINT_SRGB: [[u8; 3]; 4] = [[203, 63, 63], [69, 179, 89], [63, 89, 196], [218, 203, 63]];

/// The dots' places on a board of side `side_m`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DotLayout {
    /// The board's side, metres.
    pub side_m: f64,
}

impl DotLayout {
    /// The dots' centres, red, green, blue, yellow, marker frame, metres (on the paper, z = 0).
    pub fn centers_m(&self) -> [Vector3<f64>; 4] {
        let d = DOT_OFFSET * self.side_m;
        [(-d, d), (d, d), (d, -d), (-d, -d)].map(|(x, y)| Vector3::new(x, y, 0.0))
    }

    /// A dot's radius, metres.
    pub fn dot_radius_m(&self) -> f64 {
        DOT_RADIUS * self.side_m
    }
}

/// The four colours' ranges, red, green, blue, yellow, for a neutral white (`--dot-hsv`; the
/// defaults are the print's colours by day and at dusk, from the renderer's camera). They are
/// referenced to the paper's white: see [`BalancedTables`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DotColours(pub [HsvRange; 4]);

impl Default for DotColours {
    fn default() -> Self {
        let range = |h0, h1| HsvRange {
            hue_deg: (h0, h1),
            min_saturation: 0.4,
            min_value: 0.15,
        };
        // Red wraps through 0; yellow's hue sits near 50°, green's near 130°, blue's near 225°.
        Self([
            range(340.0, 18.0),
            range(90.0, 170.0),
            range(195.0, 260.0),
            range(38.0, 70.0),
        ])
    }
}

impl DotColours {
    /// These ranges with some replaced, each given as `COLOUR=H0,H1,S,V` (COLOUR one of
    /// [`NAMES`], any case; the range as [`HsvRange::parse`] reads it), as `--dot-hsv` takes
    /// them; the first text that is not such, as the error.
    pub fn with_overrides<'a>(
        mut self,
        texts: impl IntoIterator<Item = &'a str>,
    ) -> Result<Self, &'a str> {
        for text in texts {
            let (name, range) = text.split_once('=').ok_or(text)?;
            let k = NAMES
                .iter()
                .position(|n| n.eq_ignore_ascii_case(name.trim()))
                .ok_or(text)?;
            self.0[k] = HsvRange::parse(range).ok_or(text)?;
        }
        Ok(self)
    }
}

/// Detection parameters of the `dots` family.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DotParams {
    /// The colours.
    pub colours: DotColours,
    /// Smallest dot's radius, pixels (default 2.5: the 4-pixel grid hits every dot from 3).
    pub min_radius_px: f64,
    /// Largest dot's radius, pixels (default 400: the paper's camera at half a metre).
    pub max_radius_px: f64,
    /// A dot's region fills at least this share of its box (an ellipse fills π/4 of it; its
    /// digital outline and blur a little less; default 0.55).
    pub min_fill: f64,
    /// The four dots' areas within this factor of each other (default 4: a sheet tilted 60°
    /// and seen from its edge's side).
    pub max_area_ratio: f64,
    /// The regions of each colour tried with each dot of the colour found least often, the
    /// nearest to it (default 6).
    pub per_colour: usize,
    /// Move each dot's centroid to the image of its centre once a pose is known (the
    /// perspective bias of a circle's centre; default on).
    pub correct_perspective: bool,
    /// The grid's step, pixels; 0 (the default) for 4 up to 3 megapixels and 8 above (a dot of
    /// radius 0.71 step always holds a point of it).
    pub grid_step_px: usize,
}

impl Default for DotParams {
    fn default() -> Self {
        Self {
            colours: DotColours::default(),
            min_radius_px: 2.5,
            max_radius_px: 400.0,
            min_fill: 0.55,
            max_area_ratio: 4.0,
            per_colour: 6,
            correct_perspective: true,
            grid_step_px: 0,
        }
    }
}

/// A dot found in the image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dot {
    /// Its centre, pixels.
    pub center_px: Vector2<f64>,
    /// Its area, pixels.
    pub area_px: f64,
}

/// One dot of each colour, red, green, blue, yellow.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DotQuad {
    /// The dots.
    pub dots: [Dot; 4],
    /// How alike their sizes are (the smallest area over the largest).
    pub alike: f64,
    /// How like the sheet they are, in (0, 1]: [`Self::alike`] times how near each
    /// neighbouring pair's spacing is to the sheet's ([`spacing_likeness`]).
    pub score: f64,
}

/// The four colours' tables for one white balance.
#[derive(Clone, Debug)]
pub struct BalancedTables {
    /// The balance they correct.
    pub balance: WhiteBalance,
    /// The balance tabulated, for the paper's colours.
    pub lut: BalanceLut,
    /// Per colour, its table.
    pub colours: [ColourTable; 4],
    /// The four in one, for the grid.
    pub classes: ClassTable,
}

impl BalancedTables {
    /// The tables of `colours` seen through `balance`.
    pub fn new(colours: &DotColours, balance: WhiteBalance) -> Self {
        let tables = ColourTable::balanced_all(colours.0, balance);
        Self {
            balance,
            lut: balance.lut(),
            classes: ClassTable::new(&tables),
            colours: tables,
        }
    }
}

/// The white balances tried in turn while no sheet is in view, as the white they make neutral
/// (R, G, B, linear): none; a camera left at daylight under warm light (tungsten, a low sun);
/// one set for warm light in daylight or shade.
pub const PRESET_WHITES: [[f64; 3]; 3] = [[1.0, 1.0, 1.0], [1.0, 0.75, 0.5], [0.8, 0.9, 1.0]];

/// The balance of preset `k` of [`PRESET_WHITES`].
fn preset_balance(k: usize) -> WhiteBalance {
    let [r, g, b] = PRESET_WHITES[k];
    let mean = (r + g + b) / 3.0;
    WhiteBalance([mean / r, mean / g, mean / b])
}

/// A measured white is used while a sheet was found within this many frames; then the presets
/// are tried again, one a frame.
const KEEP_MEASURED_FRAMES: u32 = 3;
/// The tables of a measured white are rebuilt when it moves by more than this ratio on a
/// channel.
const REBALANCE_RATIO: f64 = 1.05;
/// A measured balance's gains stay within this factor of 1 (a sheet of any other colour is
/// not white paper).
const MAX_GAIN: f64 = 3.0;

/// The white balance across frames: the presets' tables, built when first tried, and those of
/// the white of the last sheet found.
#[derive(Clone, Debug, Default)]
struct Balance {
    presets: [Option<BalancedTables>; 3],
    /// The preset in use while no white is measured.
    preset: usize,
    measured: Option<BalancedTables>,
    /// Frames since a sheet was last found.
    misses: u32,
}

impl Balance {
    /// This frame's tables: the measured white's, else the preset's in use.
    fn pick(&mut self, colours: &DotColours) -> &BalancedTables {
        if let Some(m) = &self.measured {
            return m;
        }
        let k = self.preset;
        self.presets[k].get_or_insert_with(|| BalancedTables::new(colours, preset_balance(k)))
    }

    /// After a frame: whether a sheet was found, and the white of its paper (8-bit sRGB as the
    /// camera gave it). A white within [`REBALANCE_RATIO`] of the balance in use keeps it; one
    /// within that of a preset takes the preset's tables (a neutral camera stays on the
    /// neutral tables); another gets its own. A measured white is kept while sheets are found
    /// and for [`KEEP_MEASURED_FRAMES`] frames without; then, and while no white has been
    /// measured, each frame without a sheet moves on to the next preset.
    fn update(&mut self, colours: &DotColours, found: bool, white: Option<[f64; 3]>) {
        if !found {
            self.misses = self.misses.saturating_add(1);
            if self.misses >= KEEP_MEASURED_FRAMES {
                self.measured = None;
            }
            if self.measured.is_none() {
                self.preset = (self.preset + 1) % PRESET_WHITES.len();
            }
            return;
        }
        self.misses = 0;
        let Some(balance) = white
            .and_then(WhiteBalance::from_white)
            .filter(|b| b.distance(&WhiteBalance::NEUTRAL) <= MAX_GAIN)
        else {
            return;
        };
        let in_use = match &self.measured {
            Some(m) => m.balance,
            None => preset_balance(self.preset),
        };
        if in_use.distance(&balance) <= REBALANCE_RATIO {
            return;
        }
        match (0..PRESET_WHITES.len())
            .find(|&k| preset_balance(k).distance(&balance) <= REBALANCE_RATIO)
        {
            Some(k) => {
                self.preset = k;
                self.measured = None;
            }
            None => self.measured = Some(BalancedTables::new(colours, balance)),
        }
    }
}

/// The family's per-frame state.
#[derive(Clone, Debug, Default)]
pub struct DotScratch {
    balance: Balance,
    grid: GridScratch,
    patches: Vec<GridPatch>,
    /// Per colour, the grid patches that could be dots.
    by_colour: [Vec<GridPatch>; 4],
    /// The anchor colour's patches with paper beside them.
    anchors: Vec<GridPatch>,
    /// Their centres and radii.
    anchor_spans: Vec<PatchSpan>,
    /// Per colour, where to grow the regions of those near a dot of the anchor colour.
    seeds: [Vec<Seed>; 4],
    regions: RegionScratch,
    found: Vec<Region>,
    /// Per colour, its dots.
    dots: [Vec<Dot>; 4],
    /// Per colour, the dots tried with one anchor.
    near: [Vec<Dot>; 4],
}

/// The `dots` pattern on a board of a given side.
#[derive(Clone, Debug)]
pub struct DotMarker {
    layout: DotLayout,
    params: DotParams,
    keypoints: [Vector3<f64>; 4],
    /// The sign of the image's signed area of red → green → blue → yellow, in any view of the
    /// print's front.
    orientation: f64,
}

impl DotMarker {
    /// The pattern on a board of side `side_m` metres.
    pub fn new(side_m: f64, params: DotParams) -> Result<Self, MarkerError> {
        check_positive("side_m", side_m)?;
        check_positive("min_radius_px", params.min_radius_px)?;
        check_positive("max_radius_px", params.max_radius_px)?;
        check_positive("max_area_ratio", params.max_area_ratio)?;
        if !(params.min_fill > 0.0 && params.min_fill < 1.0) {
            return Err(MarkerError::Invalid {
                name: "min_fill",
                value: params.min_fill,
                must: "in (0, 1)",
            });
        }
        for range in &params.colours.0 {
            range.check()?;
        }
        let layout = DotLayout { side_m };
        let keypoints = layout.centers_m();
        // The marker frame has y up, the image y down: a view of the front flips the sign.
        let xy = keypoints.map(|p| Vector2::new(p.x, p.y));
        let orientation = -signed_area(&xy).signum();
        Ok(Self {
            layout,
            params,
            keypoints,
            orientation,
        })
    }

    /// The layout.
    pub fn layout(&self) -> DotLayout {
        self.layout
    }

    /// The candidates of `frame` through `tables` (see [`MarkerFamily::candidates`]).
    fn search(
        &self,
        frame: &FrameView<'_>,
        tables: &BalancedTables,
        own: &mut DotScratch,
        out: &mut Vec<DotQuad>,
    ) {
        // One pass of the grid for the four colours; the dots' regions at full resolution
        // grown only from the patches that could be dots.
        grid_patches(
            frame,
            &tables.classes,
            self.grid_step_px(frame.width(), frame.height()),
            &mut own.grid,
            &mut own.patches,
        );
        for k in 0..4 {
            own.seeds[k].clear();
            own.by_colour[k].clear();
            own.dots[k].clear();
        }
        for patch in &own.patches {
            if self.patch_could_be_dot(patch) {
                own.by_colour[usize::from(patch.class - 1)].push(*patch);
            }
        }
        // A sheet has a dot of each colour, every one near a dot of the colour found least
        // often: only those patches are grown (a field of grass holds tens of thousands of
        // green specks, and seldom a red, a blue and a yellow one together).
        let Some(anchor) = (0..4).min_by_key(|&k| own.by_colour[k].len()) else {
            return;
        };
        // Paper beside each (tested last, for the fewest).
        let balance = &tables.lut;
        own.anchors.clear();
        own.anchors.extend(
            own.by_colour[anchor]
                .iter()
                .filter(|p| paper_beside(frame, p, balance))
                .take(MAX_PATCH_ANCHORS),
        );
        if own.anchors.is_empty() {
            return;
        }
        own.anchor_spans.clear();
        own.anchor_spans
            .extend(own.anchors.iter().map(PatchSpan::of));
        let spans = &own.anchor_spans;
        let ratio = PATCH_SIZE_RATIO * self.params.max_area_ratio.sqrt() / 2.0;
        for k in 0..4 {
            let wanted = |p: &GridPatch| {
                if k == anchor {
                    return true;
                }
                let b = PatchSpan::of(p);
                spans.iter().any(|a| a.could_pair(&b, ratio)) && paper_beside(frame, p, balance)
            };
            let from = if k == anchor {
                &own.anchors
            } else {
                &own.by_colour[k]
            };
            own.seeds[k].extend(from.iter().filter(|p| wanted(p)).map(|p| Seed {
                px: p.seed_px,
                within_px: p.near_px,
                max_area_px: largest_area_px(p),
            }));
        }
        let keep = |r: &Region| self.dot_of(r).is_some();
        for (k, table) in tables.colours.iter().enumerate() {
            find_regions_seeded(
                frame,
                table,
                &own.seeds[k],
                &keep,
                &mut own.regions,
                &mut own.found,
            );
            // (Cleared at the start, for the early returns.)
            let shift = mosaic_shift(frame, k);
            own.dots[k].extend(
                own.found
                    .iter()
                    .filter_map(|r| self.dot_of(r))
                    .map(|mut d| {
                        d.center_px += shift;
                        d
                    }),
            );
        }
        // Anchored on the colour found least often: of each other colour the dots nearest to
        // each of its dots (of a size alike), so that the ground's own specks of a colour
        // (green on grass) far from the sheet do not crowd out the sheet's.
        let Some(anchor) = (0..4).min_by_key(|&k| own.dots[k].len()) else {
            return;
        };
        let ratio = self.params.max_area_ratio;
        for a in 0..own.dots[anchor].len().min(MAX_ANCHORS) {
            let da = own.dots[anchor][a];
            for k in 0..4 {
                let near = &mut own.near[k];
                near.clear();
                if k == anchor {
                    near.push(da);
                    continue;
                }
                // Of a size alike, and as far from the anchor as a neighbour on the sheet can be
                // (the colours next to it in the cyclic order), or the diagonal one.
                let (lo, hi) = if (k + 2) % 4 == anchor {
                    (MIN_SPACING, 2.0 * MAX_SPACING)
                } else {
                    (MIN_SPACING, MAX_SPACING)
                };
                near.extend(own.dots[k].iter().copied().filter(|d| {
                    d.area_px <= ratio * da.area_px
                        && da.area_px <= ratio * d.area_px
                        && (lo..=hi).contains(&pair_gap(&da, d))
                }));
                let dist = |d: &Dot| (d.center_px - da.center_px).norm_squared();
                near.sort_unstable_by(|x, y| dist(x).total_cmp(&dist(y)));
                near.truncate(self.params.per_colour);
            }
            let [r, g, b, y] = &own.near;
            for &dr in r {
                for &dg in g {
                    for &db in b {
                        for &dy in y {
                            self.consider([dr, dg, db, dy], frame, &tables.lut, out);
                        }
                    }
                }
            }
        }
    }

    /// The grid's step for a frame of `width` × `height`: [`DotParams::grid_step_px`], or by
    /// default 4 px ([`SCAN_STEP_PX`]) up to 3 megapixels (a dot of 2.9 px radius always holds
    /// a point) and 8 px above (the paper's 8 MP camera: from 5.7 px, its sheet to 10 m).
    fn grid_step_px(&self, width: usize, height: usize) -> usize {
        match self.params.grid_step_px {
            0 if width * height > 3_000_000 => 2 * SCAN_STEP_PX,
            0 => SCAN_STEP_PX,
            step => step,
        }
    }

    /// Whether a patch of the grid could be a dot: not larger than the largest dot, and when it
    /// spans several points each way, filling its box as a sampled ellipse does. A field of
    /// grass is one large patch, or many ragged ones: rejected here at a sixteenth of a flood's
    /// cost.
    fn patch_could_be_dot(&self, patch: &GridPatch) -> bool {
        let [x0, x1, y0, y1] = patch.box_points.map(f64::from);
        let (bw, bh) = (x1 - x0, y1 - y0);
        let step = patch.step_px as f64;
        if bw.min(bh) * step > 2.0 * self.params.max_radius_px + 2.0 * step {
            return false;
        }
        if bw.min(bh) < PATCH_SHAPE_POINTS {
            return true;
        }
        f64::from(patch.points) >= PATCH_MIN_FILL * bw * bh && bw.max(bh) <= 6.0 * bw.min(bh) + 2.0
    }

    /// The dot a region holds, if it is one: a feasible size, an ellipse's fill of its box.
    fn dot_of(&self, region: &Region) -> Option<Dot> {
        if region.truncated {
            return None;
        }
        let p = &self.params;
        let area = region.area_px();
        let r_area = (area / std::f64::consts::PI).sqrt();
        if !(r_area >= 0.8 * p.min_radius_px && r_area <= p.max_radius_px) {
            return None;
        }
        let [x0, x1, y0, y1] = region.box_px.map(f64::from);
        let (bw, bh) = (x1 - x0, y1 - y0);
        let fill = area / (bw * bh);
        // An ellipse fills π/4 of its box whatever its axes; a thin sliver or an L fills less.
        if fill < p.min_fill || bw.max(bh) > 6.0 * bw.min(bh) + 2.0 {
            return None;
        }
        Some(Dot {
            center_px: region.centroid_px,
            area_px: area,
        })
    }

    /// Four dots, red, green, blue, yellow, into `out` (sorted by [`DotQuad::score`])
    /// when they are the sheet's: sizes alike, the layout's cyclic order, spaced as on the
    /// sheet, white paper between them.
    fn consider(
        &self,
        dots: [Dot; 4],
        frame: &FrameView<'_>,
        balance: &BalanceLut,
        out: &mut Vec<DotQuad>,
    ) {
        let (lo, hi) = dots.iter().fold((f64::MAX, 0.0f64), |(lo, hi), d| {
            (lo.min(d.area_px), hi.max(d.area_px))
        });
        if hi > self.params.max_area_ratio * lo {
            return;
        }
        let centres = dots.map(|d| d.center_px);
        if !convex_with(&centres, self.orientation) || !spaced(&dots) {
            return;
        }
        let alike = lo / hi;
        let score = alike * spacing_likeness(&dots);
        // The best MAX_QUADS kept.
        if out.len() >= MAX_QUADS && out.last().is_some_and(|o| o.score >= score) {
            return;
        }
        if !self.paper_is_white(frame, &dots, balance) || !self.sized_as_spaced(&dots) {
            return;
        }
        let at = out.partition_point(|o| o.score >= score);
        out.insert(at, DotQuad { dots, alike, score });
        out.truncate(MAX_QUADS);
    }

    /// Whether the dots are as large as the sheet's would be where they lie: the homography
    /// that takes the sheet's four centres to theirs scales a dot's area by its Jacobian there
    /// (det H / w³), and each dot's region is within [`AREA_TOLERANCE`] of that. Any four
    /// points in convex position are the image of a square, but not with the dots' sizes: a
    /// game mat's dots are twice as large for their spacing as the sheet's.
    fn sized_as_spaced(&self, dots: &[Dot; 4]) -> bool {
        let sheet = self.keypoints.map(|p| p.xy());
        let image = dots.map(|d| d.center_px);
        let Some(h) = crate::pose::homography::fit_homography(&sheet, &image) else {
            return false;
        };
        let det = h.determinant();
        let disc = std::f64::consts::PI * self.layout.dot_radius_m().powi(2);
        sheet.iter().zip(dots).all(|(m, d)| {
            let w = h[(2, 0)] * m.x + h[(2, 1)] * m.y + h[(2, 2)];
            let predicted = disc * (det / (w * w * w)).abs();
            let ratio = d.area_px / predicted;
            ratio.is_finite() && (1.0 / AREA_TOLERANCE..=AREA_TOLERANCE).contains(&ratio)
        })
    }

    /// Whether the paper between the dots is white: at the quad's centre, the middles of its
    /// sides and halfway from the centre to each dot ([`paper_samples`]), the colour (through
    /// `balance`) at most [`PAPER_SATURATION`] saturated, its brightest channel at least
    /// [`PAPER_MIN_VALUE`], as bright everywhere within [`PAPER_EVENNESS`] (or on either side
    /// of a shadow's straight edge, [`shadow_split`]), and smooth: at all samples but
    /// [`PAPER_GRAINY_SAMPLES`] as bright [`PAPER_GRAIN_PX`] away within [`PAPER_GRAIN`] (four
    /// caps of the four colours on pale gravel have its grain between them). A sample outside
    /// the frame is not held against it.
    fn paper_is_white(&self, frame: &FrameView<'_>, dots: &[Dot; 4], balance: &BalanceLut) -> bool {
        let mut grainy = 0;
        // The samples in the frame: where, and their brightest channel (balanced); and
        // which of them is the one nearest the yellow dot.
        let mut seen = [(Vector2::zeros(), 0.0); 9];
        let (mut n, mut near_yellow) = (0, None);
        let value =
            |x: f64, y: f64| colour_at(frame, x, y).map(|c| f64::from(c[0].max(c[1]).max(c[2])));
        for (k, p) in paper_samples(dots).into_iter().enumerate() {
            let Some(rgb) = colour_at(frame, p.x, p.y) else {
                continue;
            };
            // Paper: near gray, and at least as bright as a pale print.
            let Some(max) =
                paper_value(balance, rgb, PAPER_SATURATION).filter(|&v| v >= PAPER_MIN_VALUE)
            else {
                return false;
            };
            if k == 8 {
                near_yellow = Some(n);
            }
            seen[n] = (p, max);
            n += 1;
            // And smooth: as bright a few pixels across, down and aslant (gravel has grain).
            let v = f64::from(rgb[0].max(rgb[1]).max(rgb[2]));
            let g = PAPER_GRAIN_PX;
            if [(g, 0.0), (0.0, g), (g, g), (g, -g)]
                .iter()
                .any(|(dx, dy)| {
                    value(p.x + dx, p.y + dy)
                        .is_some_and(|w| (w - v).abs() > PAPER_GRAIN * v + PAPER_GRAIN_LEVELS)
                })
            {
                grainy += 1;
            }
        }
        if n == 0 {
            return grainy <= PAPER_GRAINY_SAMPLES;
        }
        let seen = &seen[..n];
        let (lo, hi) = seen.iter().fold((f64::MAX, 0.0f64), |(lo, hi), &(_, v)| {
            (lo.min(v), hi.max(v))
        });
        // The paper the yellow dot is held against: all of it when evenly lit, else the side
        // of the shadow's edge the sample nearest the yellow dot is on.
        let (paper, grain_allowed) = if hi <= PAPER_EVENNESS * lo {
            (lo, PAPER_GRAINY_SAMPLES)
        } else {
            let Some(threshold) = shadow_split(seen) else {
                return false;
            };
            let side = |v: f64| v >= threshold;
            let Some(v_near) = near_yellow.map(|k| seen[k].1) else {
                return false;
            };
            let paper = seen
                .iter()
                .filter(|&&(_, v)| side(v) == side(v_near))
                .map(|&(_, v)| v)
                .fold(f64::MAX, f64::min);
            // The edge itself is grain to the samples beside it.
            (paper, PAPER_GRAINY_SAMPLES + SHADOW_EDGE_SAMPLES)
        };
        // Whiter than any ink: yellow reflects red and green about as paper does, a pale
        // gray ground less (four caps on a smooth pale floor). Held against the paper found
        // above or, where a shadow's edge leaves the yellow dot lit and the paper between the
        // dots in shade, the paper round the yellow dot.
        let yellow = colour_at(frame, dots[3].center_px.x, dots[3].center_px.y)
            .map_or(0.0, |c| f64::from(c[0].max(c[1]).max(c[2])));
        grainy <= grain_allowed
            && (paper >= PAPER_OVER_YELLOW * yellow
                || paper_round(frame, &dots[3], balance) >= PAPER_OVER_YELLOW * yellow)
    }
}

/// `rgb`'s brightest channel through `balance` where it is near gray (saturation at most
/// `max_saturation`): a paper sample's value; `None` for a colour or black.
fn paper_value(balance: &BalanceLut, rgb: [u8; 3], max_saturation: f64) -> Option<f64> {
    let [r, g, b] = balance.apply(rgb).map(f64::from);
    let (max, min) = (r.max(g).max(b), r.min(g).min(b));
    (max > 0.0 && (max - min) / max <= max_saturation).then_some(max)
}

/// The brightest paper-coloured sample (near gray, [`PAPER_SATURATION`]) of eight round `dot`
/// at [`PAPER_ROUND_RADII`] of its radius, its brightest channel through `balance`; 0 where
/// none is.
fn paper_round(frame: &FrameView<'_>, dot: &Dot, balance: &BalanceLut) -> f64 {
    let r = PAPER_ROUND_RADII * (dot.area_px / std::f64::consts::PI).sqrt();
    (0..8)
        .filter_map(|k| {
            let a = k as f64 * std::f64::consts::FRAC_PI_4;
            let p = dot.center_px + r * Vector2::new(a.cos(), a.sin());
            paper_value(balance, colour_at(frame, p.x, p.y)?, PAPER_SATURATION)
        })
        .fold(0.0, f64::max)
}

/// Where round a dot [`paper_round`] looks, in dot radii (clear of its blurred edge, well
/// inside the sheet's margin).
const PAPER_ROUND_RADII: f64 = 2.0;

/// Where paper samples of uneven brightness are a sheet with a shadow's edge across it: the
/// brighter and the darker ones each within [`PAPER_EVENNESS`], the darker at least
/// [`SHADOW_MIN_SHARE`] of the brighter, and the two on either side of a straight line. The
/// least brightness of the lit side, or `None`.
fn shadow_split(seen: &[(Vector2<f64>, f64)]) -> Option<f64> {
    let mut sorted = [0.0; 9];
    for (k, &(_, v)) in seen.iter().enumerate() {
        sorted[k] = v;
    }
    let sorted = &mut sorted[..seen.len()];
    sorted.sort_by(f64::total_cmp);
    // The split at the largest gap between consecutive brightnesses.
    let k = (1..sorted.len())
        .max_by(|&a, &b| (sorted[a] / sorted[a - 1]).total_cmp(&(sorted[b] / sorted[b - 1])))?;
    let (dark, lit) = sorted.split_at(k);
    let (dark_lo, dark_hi, lit_lo, lit_hi) =
        (dark[0], dark[dark.len() - 1], lit[0], lit[lit.len() - 1]);
    if dark_hi > PAPER_EVENNESS * dark_lo
        || lit_hi > PAPER_EVENNESS * lit_lo
        || dark_lo < SHADOW_MIN_SHARE * lit_hi
    {
        return None;
    }
    let threshold = lit_lo;
    // A line through two of the samples with every lit one on one side and every dark one on
    // the other (those on it either way).
    let side = |a: Vector2<f64>, b: Vector2<f64>, p: Vector2<f64>| {
        let d = b - a;
        let c = d.x * (p.y - a.y) - d.y * (p.x - a.x);
        if c.abs() <= 1e-9 * d.norm_squared().max(1.0) {
            0
        } else if c > 0.0 {
            1
        } else {
            -1
        }
    };
    let separates = |a: Vector2<f64>, b: Vector2<f64>| {
        let (mut lit_side, mut dark_side) = (0, 0);
        for &(p, v) in seen {
            let s = side(a, b, p);
            if s == 0 {
                continue;
            }
            let own = if v >= threshold {
                &mut lit_side
            } else {
                &mut dark_side
            };
            if *own == 0 {
                *own = s;
            } else if *own != s {
                return false;
            }
        }
        lit_side == 0 || dark_side == 0 || lit_side != dark_side
    };
    let n = seen.len();
    (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
        .any(|(i, j)| separates(seen[i].0, seen[j].0))
        .then_some(threshold)
}

/// A shadowed side of the sheet is at least this share of its lit side's brightness (a shadow
/// in sunlight keeps the sky's light).
const SHADOW_MIN_SHARE: f64 = 0.2;
/// Samples a shadow's straight edge may pass beside (the centre and two on a diagonal).
const SHADOW_EDGE_SAMPLES: usize = 3;

/// A grid patch spanning fewer points than this on a side is too small for its shape to say
/// anything.
const PATCH_SHAPE_POINTS: f64 = 4.0;
/// A larger patch fills at least this share of its box (a disc's points fill about π/4 of it).
const PATCH_MIN_FILL: f64 = 0.4;

/// A refinement pass that moves no keypoint further than this, pixels, is the last.
const REFINE_SETTLED_PX: f64 = 1e-3;

/// Where the paper between four dots is sampled: the quad's centre, the middles of its sides,
/// and a third of the way from the centre to each dot (2.8 dot radii from the dot's centre on
/// the sheet, clear of its blurred edge).
fn paper_samples(dots: &[Dot; 4]) -> [Vector2<f64>; 9] {
    let centre = dots.iter().map(|d| d.center_px).sum::<Vector2<f64>>() / 4.0;
    let mut samples = [centre; 9];
    for k in 0..4 {
        samples[k + 1] = 0.5 * (dots[k].center_px + dots[(k + 1) % 4].center_px);
        samples[k + 5] = centre + (dots[k].center_px - centre) / 3.0;
    }
    samples
}

/// Where a mosaic's regions of dot colour `k` are centred, from where they are placed: a
/// region is its cells' red photosites ([`find_regions_seeded`]), but whether a cell across a
/// dot's outline passes is decided by the channels the ink darkens against the paper (a red dot
/// is paper less its green and blue, a yellow one paper less its blue), read at their own
/// photosites. The shift from the red photosite to those photosites' mean; zero for RGB. (On an
/// RGGB mosaic a yellow dot's region sat a pixel left of and above its blue's; the pose tilted
/// by 20°.)
fn mosaic_shift(frame: &FrameView<'_>, k: usize) -> Vector2<f64> {
    let FrameView::Bayer(_, pattern) = frame else {
        return Vector2::zeros();
    };
    // Each channel's photosites in the 2×2 cell, their mean place.
    let mut at = [Vector2::zeros(); 3];
    let mut n = [0.0; 3];
    for (c, r) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
        let ch = pattern.channel(c, r);
        at[ch] += Vector2::new(c as f64, r as f64);
        n[ch] += 1.0;
    }
    for ch in 0..3 {
        at[ch] /= n[ch];
    }
    let (mut decided, mut dark) = (Vector2::zeros(), 0.0);
    for ch in (0..3).filter(|&ch| PRINT_SRGB[k][ch] < 128) {
        decided += at[ch];
        dark += 1.0;
    }
    decided / f64::max(dark, 1.0) - at[0]
}

/// A dot's region's area over the area the sheet's homography gives it, within this factor
/// either way (the colour test's edge, blur, the grid's smallest dots).
const AREA_TOLERANCE: f64 = 2.5;

/// The brightest paper sample over the dimmest, at most (shade across a sheet, vignetting).
const PAPER_EVENNESS: f64 = 1.3;
/// The dimmest paper sample is at least this share of the yellow dot's brightest channel.
const PAPER_OVER_YELLOW: f64 = 0.85;

/// Paper is as bright this far across, down and aslant from a sample...
const PAPER_GRAIN_PX: f64 = 2.0;
/// ... within this share of its value and [`PAPER_GRAIN_LEVELS`] (the rendered sheet varies by
/// under 2%, the pale gravel round four caps by 5–14%)...
const PAPER_GRAIN: f64 = 0.05;
/// ... and these levels (noise)...
const PAPER_GRAIN_LEVELS: f64 = 3.0;
/// ... at all samples but this many (a shadow's edge, a crease).
const PAPER_GRAINY_SAMPLES: usize = 1;

/// The paper's colour between four dots as the camera gave it: the mean of its samples inside
/// the frame.
fn paper_white(frame: &FrameView<'_>, dots: &[Dot; 4]) -> Option<[f64; 3]> {
    let mut sum = [0.0; 3];
    let mut n = 0.0;
    for p in paper_samples(dots) {
        if let Some(rgb) = colour_at(frame, p.x, p.y) {
            for c in 0..3 {
                sum[c] += f64::from(rgb[c]);
            }
            n += 1.0;
        }
    }
    (n > 0.0).then(|| sum.map(|v| v / n))
}

/// The anchor colour's grid patches the others are sought near, at most.
const MAX_PATCH_ANCHORS: usize = 256;

/// The least and the largest radius (semi-major axis) of a disc whose grid points are the
/// patch's, pixels: its points span one step less than its diameter at most, one step more at
/// least.
fn patch_radius_px(p: &GridPatch) -> (f64, f64) {
    let [x0, x1, y0, y1] = p.box_points.map(f64::from);
    let span = (x1 - x0).max(y1 - y0);
    let step = p.step_px as f64;
    (0.5 * (span - 1.0) * step, 0.5 * (span + 1.0) * step)
}

/// Whether there is paper beside a grid patch: of the points one and two grid steps out from
/// the middle of each side of its box, one at least near gray and bright (through `balance`).
/// A dot of the sheet has paper toward the sheet's middle (four of its radii to the next dot)
/// whatever its size and turn; a speck of grass has grass all round.
fn paper_beside(frame: &FrameView<'_>, p: &GridPatch, balance: &BalanceLut) -> bool {
    let [x0, x1, y0, y1] = p.points_px.map(|v| v as f64);
    let (mx, my) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let step = p.step_px as f64;
    (1..=2).any(|k| {
        let d = k as f64 * step;
        [(x0 - d, my), (x1 + d, my), (mx, y0 - d), (mx, y1 + d)]
            .iter()
            .any(|&(x, y)| {
                colour_at(frame, x, y)
                    .and_then(|rgb| paper_value(balance, rgb, BESIDE_SATURATION))
                    .is_some_and(|v| v >= PAPER_MIN_VALUE)
            })
    })
}

/// Paper's largest saturation beside a dot's patch (looser than between the dots: a blurred
/// dot's colour reaches into it).
const BESIDE_SATURATION: f64 = 0.35;

/// A grid patch's box centre and the least and largest radius of its disc
/// ([`patch_radius_px`]), pixels, for [`PatchSpan::could_pair`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct PatchSpan {
    centre: Vector2<f64>,
    lo: f64,
    hi: f64,
    step: f64,
}

impl PatchSpan {
    fn of(p: &GridPatch) -> Self {
        let [x0, x1, y0, y1] = p.box_points.map(f64::from);
        let step = p.step_px as f64;
        let (lo, hi) = patch_radius_px(p);
        Self {
            centre: Vector2::new(x0 + x1, y0 + y1) * (0.5 * step),
            lo,
            hi,
            step,
        }
    }

    /// Whether the patches could be two dots of one sheet: their radii within a factor of
    /// `ratio` ([`PATCH_SIZE_RATIO`] over 2 times the dots' radius ratio, 2 for areas within
    /// [`DotParams::max_area_ratio`] = 4: the grid blurs it), and no further apart than
    /// diagonal dots can be, twice [`MAX_SPACING`] times the sum of their radii.
    fn could_pair(&self, b: &PatchSpan, ratio: f64) -> bool {
        let reach = 2.0 * MAX_SPACING * (self.hi + b.hi) + 2.0 * self.step;
        b.hi * ratio >= self.lo
            && self.hi * ratio >= b.lo
            && (self.centre - b.centre).norm_squared() <= reach * reach
    }
}

/// Two patches' radii may differ by twice this more than the dots' areas allow.
const PATCH_SIZE_RATIO: f64 = 2.5;

/// The largest region a grid patch's dot can be, pixels: the disc of its largest radius, with
/// a quarter more for the blur of its edge.
fn largest_area_px(p: &GridPatch) -> f64 {
    let radius = patch_radius_px(p).1;
    1.25 * std::f64::consts::PI * radius * radius + 4.0
}

/// The anchor colour's dots tried at most.
const MAX_ANCHORS: usize = 32;
/// Candidates kept at most (the most sheet-like, [`DotQuad::score`]).
const MAX_QUADS: usize = 16;

/// Paper's largest saturation between the dots.
const PAPER_SATURATION: f64 = 0.25;
/// Paper's least brightest channel, levels (a white sheet in shade at dusk still reads over
/// this on the renderer's camera).
const PAPER_MIN_VALUE: f64 = 40.0;

/// Whether neighbouring dots lie as far apart as the print's do for their sizes: on the sheet
/// three diameters (126 mm between 42 mm dots); seen tilted, between [`MIN_SPACING`] and
/// [`MAX_SPACING`] times the sum of their radii.
fn spaced(dots: &[Dot; 4]) -> bool {
    (0..4).all(|i| (MIN_SPACING..=MAX_SPACING).contains(&pair_gap(&dots[i], &dots[(i + 1) % 4])))
}

/// Two dots' distance over the sum of their radii (3 for neighbours on the sheet).
fn pair_gap(a: &Dot, b: &Dot) -> f64 {
    let radius = |d: &Dot| (d.area_px / std::f64::consts::PI).sqrt();
    (a.center_px - b.center_px).norm() / (radius(a) + radius(b))
}

/// How near each neighbouring pair's spacing (distance over the sum of radii) is to the
/// sheet's 3, in (0, 1]: the product over the four sides of min(g/3, 3/g). A tilt foreshortens
/// it one way and stretches it the other (0.84 a side at 45°); a game mat's or a poster's four
/// dots of the four colours lie much nearer or further for their sizes.
fn spacing_likeness(dots: &[Dot; 4]) -> f64 {
    (0..4)
        .map(|i| {
            let gap = pair_gap(&dots[i], &dots[(i + 1) % 4]);
            (gap / SHEET_SPACING).min(SHEET_SPACING / gap)
        })
        .product()
}

/// Neighbouring dots' distance over the sum of their radii on the sheet.
const SHEET_SPACING: f64 = 3.0;

/// Neighbouring dots' least distance over the sum of their radii (3 on the sheet)...
const MIN_SPACING: f64 = 1.2;
/// ... and the most.
const MAX_SPACING: f64 = 8.0;

/// Twice the signed area of the polygon `p` (shoelace), in its own axes.
fn signed_area(p: &[Vector2<f64>]) -> f64 {
    (0..p.len())
        .map(|i| {
            let (a, b) = (p[i], p[(i + 1) % p.len()]);
            a.x * b.y - b.x * a.y
        })
        .sum()
}

/// Whether the quadrilateral `p` is convex and turns the way `orientation` says at every
/// corner.
fn convex_with(p: &[Vector2<f64>; 4], orientation: f64) -> bool {
    (0..4).all(|i| {
        let (a, b, c) = (p[i], p[(i + 1) % 4], p[(i + 2) % 4]);
        let cross = (b - a).perp(&(c - b));
        cross * orientation > 0.0
    })
}

impl MarkerFamily for DotMarker {
    type Candidate = DotQuad;
    type Scratch = DotScratch;

    fn name(&self) -> &'static str {
        "dots"
    }

    fn side_m(&self) -> f64 {
        self.layout.side_m
    }

    fn texture(&self, px: usize) -> GrayImage {
        // The dots at the luminance of their colours would need four levels; the gray print
        // is the sheet with the dots dark, for a gray printer's proof.
        let centers = self.layout.centers_m();
        let r2 = self.layout.dot_radius_m().powi(2);
        render_print_levels(px, self.layout.side_m, 255, 100, |x, y| {
            centers
                .iter()
                .any(|c| (x - c.x).powi(2) + (y - c.y).powi(2) <= r2)
        })
    }

    fn texture_rgb(&self, px: usize) -> Option<RgbImage> {
        // White paper, each dot in its colour, mixed by cover at its edge (the dots are far
        // apart: a texel holds at most the nearest one).
        let centers = self.layout.centers_m();
        let (side, r2) = (self.layout.side_m, self.layout.dot_radius_m().powi(2));
        let n = PRINT_SS * PRINT_SS;
        Some(RgbImage::from_fn(px, px, |c, r| {
            let x = (c as f64 + 0.5) / px as f64 * side - side / 2.0;
            let y = side / 2.0 - (r as f64 + 0.5) / px as f64 * side;
            let (k, centre) = centers
                .iter()
                .enumerate()
                .min_by(|a, b| {
                    let d = |p: &Vector3<f64>| (p.x - x).powi(2) + (p.y - y).powi(2);
                    d(a.1).total_cmp(&d(b.1))
                })
                .unwrap_or((0, &centers[0]));
            let on = print_cover(px, side, c, r, &|x, y| {
                (x - centre.x).powi(2) + (y - centre.y).powi(2) <= r2
            });
            [0, 1, 2].map(|ch| {
                let ink = usize::from(PRINT_SRGB[k][ch]);
                ((255 * (n - on) + ink * on + n / 2) / n) as u8
            })
        }))
    }

    fn svg(&self) -> String {
        let s = self.layout.side_m * 1000.0;
        let rad = self.layout.dot_radius_m() * 1000.0;
        let mut out = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{s}mm\" height=\"{s}mm\" viewBox=\"0 0 {s} {s}\">\n\
<rect x=\"0\" y=\"0\" width=\"{s}\" height=\"{s}\" fill=\"#fff\"/>\n"
        );
        for (c, [r, g, b]) in self.layout.centers_m().iter().zip(PRINT_SRGB) {
            let (u, v) = (s / 2.0 + c.x * 1000.0, s / 2.0 - c.y * 1000.0);
            out.push_str(&format!(
                "<circle cx=\"{u:.2}\" cy=\"{v:.2}\" r=\"{rad:.2}\" fill=\"#{r:02x}{g:02x}{b:02x}\"/>\n"
            ));
        }
        out.push_str("</svg>\n");
        out
    }

    fn keypoints_m(&self) -> &[Vector3<f64>] {
        &self.keypoints
    }

    fn reads(&self) -> Reads {
        Reads::Colour
    }

    fn candidates(
        &self,
        input: &Input<'_>,
        scratch: &mut Scratch<DotScratch>,
        out: &mut Vec<DotQuad>,
    ) {
        let Some(frame) = input.colour else {
            return;
        };
        let own = &mut scratch.own;
        // The colours referenced to the paper's white: the last sheet's, else a preset's; the
        // white of the best sheet found is measured for the next frame.
        let mut balance = std::mem::take(&mut own.balance);
        let tables = balance.pick(&self.params.colours);
        self.search(&frame, tables, own, out);
        let white = out.first().and_then(|q| paper_white(&frame, &q.dots));
        balance.update(&self.params.colours, !out.is_empty(), white);
        own.balance = balance;
    }

    fn identify(
        &self,
        _frame: &Input<'_>,
        _scratch: &mut Scratch<DotScratch>,
        candidate: &DotQuad,
    ) -> Option<Identified<DotQuad>> {
        Some(Identified {
            candidate: *candidate,
            score: candidate.score,
        })
    }

    fn keypoints(
        &self,
        _frame: &Input<'_>,
        _camera: &Camera,
        identified: &Identified<DotQuad>,
        _scratch: &mut Scratch<DotScratch>,
        out: &mut Vec<Correspondence>,
    ) -> bool {
        out.clear();
        for (d, m) in identified.candidate.dots.iter().zip(&self.keypoints) {
            out.push(Correspondence {
                marker_m: *m,
                image_px: d.center_px,
            });
        }
        true
    }

    fn refine_keypoints(
        &self,
        camera: &Camera,
        identified: &Identified<DotQuad>,
        pose: &MarkerToCamera,
        _scratch: &mut Scratch<DotScratch>,
        out: &mut Vec<Correspondence>,
    ) -> bool {
        // A circle's image is an ellipse whose centre (the region's centroid) is not the image
        // of the circle's centre: each dot's centroid moved by the bias the pose gives, from
        // the centroid measured (not the last pass's), so that the passes converge.
        if !self.params.correct_perspective || out.len() != 4 {
            return false;
        }
        let h = ideal_homography(camera, pose);
        let radius = self.layout.dot_radius_m();
        let mut moved = 0.0f64;
        for ((corr, dot), centre) in out
            .iter_mut()
            .zip(&identified.candidate.dots)
            .zip(&self.keypoints)
        {
            let (Some(ideal), Some(bias)) = (
                ideal_from_pixel(camera, dot.center_px),
                circle_centre_bias(&h, centre.xy(), radius),
            ) else {
                return false;
            };
            let at = pixel_from_ideal(camera, ideal + bias);
            moved = moved.max((at - corr.image_px).norm());
            corr.image_px = at;
        }
        moved > REFINE_SETTLED_PX
    }

    fn notes(&self, scratch: &Scratch<DotScratch>, out: &mut Notes) {
        let n: usize = scratch.own.dots.iter().map(Vec::len).sum();
        out.set("dots", NoteValue::Number(n as f64));
    }
}

#[cfg(test)]
mod tests;
