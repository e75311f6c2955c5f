//! The renderer with ground truth (`touchdown sim`).
//!
//! For each output pixel, an S×S grid of sub-pixel rays (S = [`Renderer::supersample`], 3 by
//! default) is unprojected through the camera model (distortion included, from a precomputed ray
//! table), intersected with the ground plane Z = 0 of the marker frame, and shaded: inside the
//! marker square by the family's printed texture (mip-mapped, the level chosen from the sample's
//! footprint on the ground so it neither aliases far away nor blurs close up), elsewhere by a
//! band-limited procedural ground. The mean reflectance is lit, vignetted, turned into electrons
//! with Poisson shot noise and Gaussian read noise, gamma-encoded and quantised to 8 bits, as
//! gray, RGB (the ground tinted, prints neutral) or the raw RGGB mosaic ([`ColorMode`]), after
//! an optional thin-lens defocus ([`Defocus`]). A pixel whose whole footprint lies on plain
//! ground (or on one board) is shaded once from its centre ray, the ground band-limited to the
//! pixel's footprint, which is that pixel's exact area filter; the marker, prints and the edges
//! of boards and shadows get every sub-sample.
//!
//! Rows are rendered in parallel (rayon); each row has its own noise stream derived from the
//! frame seed, so the output does not depend on the number of threads.
//!
//! Files: this one (the scene, its decals, boards and sun, the output forms and the frame's
//! truth), `render.rs` (the rasteriser: rays, rows, the sensor's pass), `shading.rs` (what a ray
//! sees), `texture.rs` (grounds and mip-maps), `points.rs` (LEDs, balls, dots), `sensor.rs`,
//! `scenario.rs` (the flights), `tests.rs`.

pub mod clutter;
pub mod photo;
pub mod points;
pub mod scenario;
pub mod sensor;
pub mod texture;

use nalgebra::{Vector2, Vector3};
use rayon::prelude::*;

use crate::geometry::center_and_direction;
use crate::geometry::{Camera, Distortion, MarkerToCamera};
use crate::image::{GrayImage, RgbImage};
use crate::markers::AnyFamily;
pub use photo::{GroundError, GroundLibrary, GroundPhoto, PhotoPatch};
pub use points::{Ball, Bloom, Dot, Led, PointObjects, PointPattern};
pub use scenario::{CameraPreset, Scenario, ScenarioName, SimError, MAX_FRAMES};
pub use sensor::{Defocus, SensorParams};
pub use texture::{Ground, LatticeCache, MipMap};

mod render;
mod shading;

pub use render::Renderer;
use render::*;
use shading::*;

/// What is on the ground.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The marker texture, or `None` for an empty scene.
    pub marker: Option<MipMap>,
    /// Marker side, metres.
    pub side_m: f64,
    /// Ground material.
    pub ground: Ground,
    /// Seed of the ground pattern.
    pub ground_seed: u32,
    /// Prints lying on the ground besides the marker (look-alikes, other shapes).
    pub decals: Vec<Decal>,
    /// A photograph of the ground used instead of `ground`, tiled.
    pub ground_photo: Option<GroundPhoto>,
    /// LEDs, balls and dots of a point pattern (marker frame).
    pub points: PointObjects,
}

/// A square print on the ground: a distractor such as a partial or scaled copy of the marker,
/// a ring or a letter.
#[derive(Clone, Debug)]
pub struct Decal {
    /// Its texture (prints of the same texture share it).
    pub texture: std::sync::Arc<MipMap>,
    /// Centre on the ground (ground coordinates, metres).
    pub center_m: (f64, f64),
    /// Side, metres.
    pub side_m: f64,
    /// Rotation about the vertical, radians.
    pub angle_rad: f64,
}

impl Decal {
    /// Texture coordinates (u, v in [0, 1]) of ground point (x, y), when it is on the print.
    fn uv(&self, x: f32, y: f32) -> Option<(f32, f32)> {
        let (s, c) = (self.angle_rad.sin() as f32, self.angle_rad.cos() as f32);
        let (dx, dy) = (x - self.center_m.0 as f32, y - self.center_m.1 as f32);
        let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
        let half = 0.5 * self.side_m as f32;
        (lx.abs() <= half && ly.abs() <= half).then(|| {
            (
                (lx + half) / self.side_m as f32,
                (half - ly) / self.side_m as f32,
            )
        })
    }
}

impl Scene {
    /// A scene with `family`'s marker at the origin, its texture rendered at `texture_px`.
    pub fn with_marker(
        family: &dyn AnyFamily,
        texture_px: usize,
        ground: Ground,
        ground_seed: u32,
    ) -> Self {
        Self {
            marker: Some(MipMap::from_print(&family.texture(texture_px))),
            side_m: family.side_m(),
            ground,
            ground_seed,
            decals: Vec::new(),
            ground_photo: None,
            points: PointObjects::default(),
        }
    }

    /// A scene with `pattern`'s board as the print and its LEDs, balls or dots on it, at the
    /// paper's size.
    pub fn with_points(pattern: PointPattern, ground: Ground, ground_seed: u32) -> Self {
        Self::with_points_sized(pattern, pattern.board_side_m(), ground, ground_seed)
    }

    /// [`Self::with_points`] on a board of side `side_m` (the layout scales with it).
    pub fn with_points_sized(
        pattern: PointPattern,
        side_m: f64,
        ground: Ground,
        ground_seed: u32,
    ) -> Self {
        let board = GrayImage::from_fn(16, 16, |_, _| pattern.board_level());
        Self {
            marker: Some(MipMap::from_print(&board)),
            side_m,
            ground,
            ground_seed,
            decals: Vec::new(),
            ground_photo: None,
            points: pattern.objects_sized(side_m),
        }
    }
}

/// A flat board held above the ground (a person, a bag, a wing): a rectangle parallel to the
/// marker plane at `height_m`, in marker-frame coordinates, of uniform albedo.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Occluder {
    /// Centre (x, y), metres, marker frame.
    pub center_m: (f64, f64),
    /// Half sizes along its own axes, metres.
    pub half_size_m: (f64, f64),
    /// Rotation about the vertical, radians.
    pub angle_rad: f64,
    /// Height above the marker plane, metres (above 0, below the camera).
    pub height_m: f64,
    /// Reflectance in [0, 1].
    pub albedo: f64,
}

impl Occluder {
    /// Whether marker-frame point (x, y) at the occluder's height is on it.
    pub fn covers(&self, x: f64, y: f64) -> bool {
        let (s, c) = self.angle_rad.sin_cos();
        let (dx, dy) = (x - self.center_m.0, y - self.center_m.1);
        let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
        u.abs() <= self.half_size_m.0 && v.abs() <= self.half_size_m.1
    }
}

/// What changes from frame to frame besides the camera pose.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameExtras {
    /// Where the marker lies on the ground: the ground texture is sampled at
    /// R(yaw)·(x, y) + (dx, dy) for marker-frame point (x, y), so a moving or spinning marker
    /// slides over a fixed ground. (0, 0, 0): the marker at the ground's origin.
    pub marker_on_ground: (f64, f64, f64),
    /// Boards between the camera and the ground.
    pub occluders: Vec<Occluder>,
    /// Sunlight for the occluders' shadows: the direction toward the sun as horizontal slopes
    /// (dx/dz, dy/dz) in the marker frame, and the fraction of light left in the shadow.
    /// `None`: no shadows.
    pub sun: Option<Sun>,
}

/// Direct sunlight that occluders block.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sun {
    /// Toward the sun: horizontal offset per metre of height, marker frame (x, y).
    pub slope: (f64, f64),
    /// Light left in a shadow (skylight), in [0, 1].
    pub shadow_light: f64,
}

/// What the sensor delivers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum ColorMode {
    /// 8-bit luminance.
    #[default]
    Gray,
    /// 8-bit RGB, each channel with its own noise.
    Rgb,
    /// The raw RGGB mosaic of a colour sensor, 8 bits per photosite (R at even rows and
    /// columns, B at odd rows and columns).
    Bayer,
}

/// A rendered frame: gray (also the Bayer mosaic) or RGB.
#[derive(Clone, Debug, PartialEq)]
pub enum RenderedImage {
    /// One value per pixel.
    Gray(GrayImage),
    /// Three values per pixel.
    Rgb(RgbImage),
}

impl RenderedImage {
    /// The gray image (an RGB frame is converted with BT.601 weights).
    pub fn into_gray(self) -> GrayImage {
        match self {
            RenderedImage::Gray(g) => g,
            RenderedImage::Rgb(rgb) => crate::image::gray_from_rgb_bt601(&rgb.view()),
        }
    }

    /// The frame as the detector takes it, rendered as `mode` says: one value per pixel is the
    /// RGGB mosaic for [`ColorMode::Bayer`], gray otherwise.
    pub fn view_as(&self, mode: ColorMode) -> crate::image::FrameView<'_> {
        use crate::image::{BayerPattern, FrameView};
        match (self, mode) {
            (RenderedImage::Gray(g), ColorMode::Bayer) => {
                FrameView::Bayer(g.view(), BayerPattern::Rggb)
            }
            (RenderedImage::Gray(g), _) => FrameView::Gray(g.view()),
            (RenderedImage::Rgb(c), _) => FrameView::Rgb(c.view()),
        }
    }
}

/// The colour (0 R, 1 G, 2 B) of photosite (row, col) of an RGGB mosaic.
pub fn bayer_channel(row: usize, col: usize) -> usize {
    crate::image::BayerPattern::Rggb.channel(col, row)
}

/// Largest sub-pixel grid side.
pub const MAX_SUPERSAMPLE: usize = 8;

/// Ground truth of one frame, as computed from the true pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameTruth {
    /// Projection of the marker origin, `None` behind the camera.
    pub center_px: Option<Vector2<f64>>,
    /// Direction of the marker's +x axis in the image, degrees.
    pub direction_deg: Option<f64>,
    /// Mean length of the projected marker square's two diagonals, pixels.
    pub marker_diag_px: f64,
    /// Fraction of the marker square inside the image, in [0, 1].
    pub visible_fraction: f64,
    /// The contract's truth: origin in the image and at least
    /// [`MIN_VISIBLE_FRACTION`] of the marker visible.
    pub detected: bool,
}

/// Least visible fraction of the marker for a frame to count as "marker present".
pub const MIN_VISIBLE_FRACTION: f64 = 0.6;

/// Computes a frame's truth for a marker of side `side_m` at `pose`.
pub fn frame_truth(camera: &Camera, pose: &MarkerToCamera, side_m: f64) -> FrameTruth {
    frame_truth_with(camera, pose, side_m, &[])
}

/// [`frame_truth`] with occluders: a marker point hidden behind one counts as not visible, so a
/// covered marker is "not present" in the ground truth.
pub fn frame_truth_with(
    camera: &Camera,
    pose: &MarkerToCamera,
    side_m: f64,
    occluders: &[Occluder],
) -> FrameTruth {
    let eye = pose.camera_position_m();
    let hidden = |x: f64, y: f64| {
        occluders.iter().any(|o| {
            // Where the segment from the marker point to the camera crosses the board's height.
            if !(o.height_m > 0.0 && o.height_m < eye.z) {
                return false;
            }
            let t = o.height_m / eye.z;
            o.covers(x + t * (eye.x - x), y + t * (eye.y - y))
        })
    };
    let h = side_m / 2.0;
    let corner = |x: f64, y: f64| camera.project(&pose.apply(&Vector3::new(x * h, y * h, 0.0)));
    let diag = match (
        corner(-1.0, 1.0),
        corner(1.0, -1.0),
        corner(1.0, 1.0),
        corner(-1.0, -1.0),
    ) {
        (Some(a), Some(b), Some(c), Some(d)) => 0.5 * ((a - b).norm() + (c - d).norm()),
        _ => 0.0,
    };
    const GRID: usize = 24;
    let mut visible = 0;
    for j in 0..GRID {
        for i in 0..GRID {
            let x = ((i as f64 + 0.5) / GRID as f64 - 0.5) * side_m;
            let y = ((j as f64 + 0.5) / GRID as f64 - 0.5) * side_m;
            if camera
                .project(&pose.apply(&Vector3::new(x, y, 0.0)))
                .is_some_and(|uv| camera.contains(uv))
                && !hidden(x, y)
            {
                visible += 1;
            }
        }
    }
    let visible_fraction = visible as f64 / (GRID * GRID) as f64;
    let cd = center_and_direction(camera, pose, side_m);
    let center_px = camera.project(&pose.translation);
    let detected =
        center_px.is_some_and(|c| camera.contains(c)) && visible_fraction >= MIN_VISIBLE_FRACTION;
    FrameTruth {
        center_px,
        direction_deg: cd.map(|(_, d)| d),
        marker_diag_px: diag,
        visible_fraction,
        detected,
    }
}

#[cfg(test)]
mod tests;
