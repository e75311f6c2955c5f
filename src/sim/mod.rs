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
pub use points::{Ball, Bloom, Dot, Led, PointObjects, PointPattern};
pub use scenario::{CameraPreset, Scenario, ScenarioName, SimError};
pub use sensor::{Defocus, SensorParams};
pub use texture::{Ground, LatticeCache, MipMap};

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

/// A photograph of real ground (grass, tarmac, a roof), tiled over the plane at a given scale.
#[derive(Clone, Debug)]
pub struct GroundPhoto {
    /// The photo as linear reflectance, mip-mapped (its central square).
    pub texture: std::sync::Arc<MipMap>,
    /// Ground size of one photo pixel, metres.
    pub m_per_px: f64,
}

impl GroundPhoto {
    /// The central square of `photo` (8-bit, sRGB-like gray) at `m_per_px` metres per pixel.
    pub fn new(photo: &GrayImage, m_per_px: f64) -> Self {
        Self {
            texture: std::sync::Arc::new(MipMap::from_print(&central_square(photo))),
            m_per_px,
        }
    }

    /// Ground side of one tile, metres.
    pub fn tile_m(&self) -> f64 {
        self.texture.size() as f64 * self.m_per_px
    }

    /// Reflectance at ground point (x, y) over a sample footprint of `footprint` metres.
    fn albedo(&self, x: f32, y: f32, footprint: f32) -> f32 {
        let tile = self.tile_m() as f32;
        let u = (x / tile).rem_euclid(1.0);
        let v = (-y / tile).rem_euclid(1.0);
        self.texture.sample(u, v, footprint / tile)
    }
}

/// The largest centred square of `img`.
fn central_square(img: &GrayImage) -> GrayImage {
    let n = img.width().min(img.height()).max(1);
    let (c0, r0) = (
        (img.width() - n.min(img.width())) / 2,
        (img.height() - n.min(img.height())) / 2,
    );
    GrayImage::from_fn(n, n, |c, r| img.get(c0 + c, r0 + r).unwrap_or(128))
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

    /// A scene with `pattern`'s board as the print and its LEDs, balls or dots on it.
    pub fn with_points(pattern: PointPattern, ground: Ground, ground_seed: u32) -> Self {
        let board = GrayImage::from_fn(16, 16, |_, _| pattern.board_level());
        Self {
            marker: Some(MipMap::from_print(&board)),
            side_m: pattern.board_side_m(),
            ground,
            ground_seed,
            decals: Vec::new(),
            ground_photo: None,
            points: pattern.objects(),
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

/// Renders frames for one camera.
pub struct Renderer {
    camera: Camera,
    supersample: usize,
    /// Undistorted normalised ray (x, y) of every sub-pixel sample, row-major by pixel then
    /// sample; empty for a distortion-free camera, whose rays come from `columns` and `rows`.
    rays: Vec<[f32; 2]>,
    /// Undistorted ray of every pixel's centre; NaN where the lens model fails at the centre or
    /// at one of the pixel's sub-samples. Empty for a distortion-free camera.
    centres: Vec<[f32; 2]>,
    /// Distortion-free camera: the normalised x of each column's S sub-sample columns, then of
    /// the column's centre.
    columns: PinholeAxis,
    /// The same for the rows' y.
    rows: PinholeAxis,
}

/// Normalised coordinates along one image axis of a distortion-free camera.
#[derive(Default)]
struct PinholeAxis {
    /// S values per pixel: its sub-samples.
    samples: Vec<f32>,
    /// One per pixel: its centre.
    centres: Vec<f32>,
}

impl PinholeAxis {
    fn new(pixels: usize, s: usize, principal: f64, inverse_focal: f64) -> Self {
        let at = |p: f64| ((p - principal) * inverse_focal) as f32;
        Self {
            samples: (0..pixels * s)
                .map(|i| at((i / s) as f64 + sub_offset(i % s, s).0))
                .collect(),
            centres: (0..pixels).map(|p| at(p as f64)).collect(),
        }
    }
}

impl Renderer {
    /// A renderer with S×S supersampling (1 ≤ S ≤ [`MAX_SUPERSAMPLE`]; clamped).
    pub fn new(camera: Camera, supersample: usize) -> Self {
        let s = supersample.clamp(1, MAX_SUPERSAMPLE);
        let (w, h) = (camera.width(), camera.height());
        let mut renderer = Self {
            camera,
            supersample: s,
            rays: Vec::new(),
            centres: Vec::new(),
            columns: PinholeAxis::default(),
            rows: PinholeAxis::default(),
        };
        let camera = &renderer.camera;
        if matches!(camera.distortion(), Distortion::None) {
            renderer.columns = PinholeAxis::new(w, s, camera.cx(), 1.0 / camera.fx());
            renderer.rows = PinholeAxis::new(h, s, camera.cy(), 1.0 / camera.fy());
            return renderer;
        }
        let ray = |u: f64, v: f64| {
            camera
                .normalized_from_pixel(Vector2::new(u, v))
                .map_or([f32::NAN; 2], |n| [n.x as f32, n.y as f32])
        };
        let mut rays = vec![[f32::NAN; 2]; w * h * s * s];
        let mut centres = vec![[f32::NAN; 2]; w * h];
        rays.par_chunks_mut(w * s * s)
            .zip(centres.par_chunks_mut(w))
            .enumerate()
            .for_each(|(row, (chunk, centres))| {
                for col in 0..w {
                    let pixel = &mut chunk[col * s * s..(col + 1) * s * s];
                    for (k, r) in pixel.iter_mut().enumerate() {
                        let (du, dv) = sub_offset(k, s);
                        *r = ray(col as f64 + du, row as f64 + dv);
                    }
                    if pixel.iter().all(|r| !r[0].is_nan()) {
                        centres[col] = ray(col as f64, row as f64);
                    }
                }
            });
        renderer.rays = rays;
        renderer.centres = centres;
        renderer
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Sub-pixel grid side.
    pub fn supersample(&self) -> usize {
        self.supersample
    }

    /// Renders one gray frame of `scene` seen from `pose`, with sensor noise from `seed`.
    pub fn render(
        &self,
        scene: &Scene,
        pose: &MarkerToCamera,
        sensor: &SensorParams,
        seed: u64,
    ) -> GrayImage {
        self.render_with(scene, pose, sensor, seed, &FrameExtras::default())
    }

    /// [`Self::render`] with the marker placed on the ground and occluders above it.
    pub fn render_with(
        &self,
        scene: &Scene,
        pose: &MarkerToCamera,
        sensor: &SensorParams,
        seed: u64,
        extras: &FrameExtras,
    ) -> GrayImage {
        self.render_exposure(
            scene,
            std::slice::from_ref(pose),
            sensor,
            seed,
            extras,
            ColorMode::Gray,
        )
        .into_gray()
    }

    /// Motion blur: the scene integrated over the exposure, one sub-frame per pose in
    /// `exposure_poses` (evenly spaced in time), averaged in linear light before the sensor adds
    /// its noise. One pose is [`Self::render_with`].
    pub fn render_blurred(
        &self,
        scene: &Scene,
        exposure_poses: &[MarkerToCamera],
        sensor: &SensorParams,
        seed: u64,
        extras: &FrameExtras,
    ) -> GrayImage {
        self.render_exposure(scene, exposure_poses, sensor, seed, extras, ColorMode::Gray)
            .into_gray()
    }

    /// The general form: the scene over the exposure (one pose or several, see
    /// [`Self::render_blurred`]) delivered as `mode` says. In colour the ground is tinted
    /// ([`Ground::tint`], the same luminance as in gray) and prints, boards and sky are neutral;
    /// every channel (or every photosite of the RGGB mosaic) gets its own shot and read noise.
    pub fn render_exposure(
        &self,
        scene: &Scene,
        exposure_poses: &[MarkerToCamera],
        sensor: &SensorParams,
        seed: u64,
        extras: &FrameExtras,
        mode: ColorMode,
    ) -> RenderedImage {
        let (w, h) = (self.camera.width(), self.camera.height());
        let Some(mid) = exposure_poses.get(exposure_poses.len() / 2) else {
            return match mode {
                ColorMode::Rgb => RenderedImage::Rgb(RgbImage::new(w, h)),
                _ => RenderedImage::Gray(GrayImage::new(w, h)),
            };
        };
        let shadings: Vec<Shading> = exposure_poses
            .iter()
            .map(|pose| Shading::new(&self.camera, self.supersample, scene, pose, extras))
            .collect();
        let tint = match scene.ground_photo {
            Some(_) => [1.0; 3],
            None => scene.ground.tint(),
        };
        let channel_seed = |k: usize| seed ^ (k as u64 + 1).wrapping_mul(0xA076_1D64_78BD_642F);
        let kinds = RowKinds {
            coloured: !scene.points.balls.is_empty() || !scene.points.dots.is_empty(),
            emitting: !scene.points.leds.is_empty(),
        };
        if let Some(d) = sensor.defocus {
            // Defocus mixes neighbouring pixels: the whole image first, each channel's
            // reflected and emitted light blurred on its own.
            let mut rows: Vec<RowLight> = (0..h).map(|_| RowLight::default()).collect();
            rows.par_iter_mut().enumerate().for_each_init(
                RowScratch::default,
                |scratch, (row, out)| {
                    self.reflectance_row(&shadings, row, kinds, scratch);
                    std::mem::swap(out, &mut scratch.sum);
                },
            );
            let plane = |f: &dyn Fn(&RowLight, usize) -> f64| -> Vec<f64> {
                let mut c: Vec<f64> = rows.iter().flat_map(|r| (0..w).map(|i| f(r, i))).collect();
                self.defocus(&mut c, mid, &d);
                c
            };
            let channel = |k: Option<usize>| -> (Vec<f64>, Vec<f64>) {
                let reflected = plane(&|r, i| r.reflected(i, k, &tint));
                let emitted = if kinds.emitting {
                    plane(&|r, i| r.emitted(i, k))
                } else {
                    Vec::new()
                };
                (reflected, emitted)
            };
            let at =
                |(r, e): &(Vec<f64>, Vec<f64>), i: usize| [r[i], e.get(i).copied().unwrap_or(0.0)];
            return match mode {
                ColorMode::Gray => {
                    let c = channel(None);
                    RenderedImage::Gray(sensor::expose_light(&self.camera, sensor, seed, |i| {
                        at(&c, i)
                    }))
                }
                ColorMode::Rgb => {
                    let planes: Vec<GrayImage> = (0..3)
                        .map(|k| {
                            let c = channel(Some(k));
                            sensor::expose_light(&self.camera, sensor, channel_seed(k), |i| {
                                at(&c, i)
                            })
                        })
                        .collect();
                    let mut rgb = RgbImage::new(w, h);
                    for (i, px) in rgb.as_mut_slice().iter_mut().enumerate() {
                        *px = [0, 1, 2].map(|k| planes[k].as_slice()[i]);
                    }
                    RenderedImage::Rgb(rgb)
                }
                ColorMode::Bayer => {
                    let planes: Vec<_> = (0..3).map(|k| channel(Some(k))).collect();
                    RenderedImage::Gray(sensor::expose_light(&self.camera, sensor, seed, |i| {
                        at(&planes[bayer_channel(i / w, i % w)], i)
                    }))
                }
            };
        }
        // Otherwise each row is exposed as soon as it is rendered (no frame-sized buffer of
        // reflectance; the same result, since every row has its own noise stream).
        let exposure = sensor::Exposure::new(&self.camera, sensor);
        match mode {
            ColorMode::Gray | ColorMode::Bayer => {
                let mut out = GrayImage::new(w, h);
                let bayer = mode == ColorMode::Bayer;
                out.as_mut_slice()
                    .par_chunks_mut(w)
                    .enumerate()
                    .for_each_init(RowScratch::default, |scratch, (row, line)| {
                        let light = self.reflectance_row(&shadings, row, kinds, scratch);
                        if bayer {
                            // RGGB: R at even rows and columns, B at odd ones, G elsewhere.
                            exposure.row(seed, row, line, |c| {
                                let k = Some(bayer_channel(row, c));
                                [light.reflected(c, k, &tint), light.emitted(c, k)]
                            });
                        } else {
                            exposure.row(seed, row, line, |c| {
                                [light.reflected(c, None, &tint), light.emitted(c, None)]
                            });
                        }
                    });
                RenderedImage::Gray(out)
            }
            ColorMode::Rgb => {
                let mut rgb = RgbImage::new(w, h);
                rgb.as_mut_slice()
                    .par_chunks_mut(w)
                    .enumerate()
                    .for_each_init(RowScratch::default, |scratch, (row, line)| {
                        let mut bytes = std::mem::take(&mut scratch.bytes);
                        bytes.resize(w, 0);
                        let light = self.reflectance_row(&shadings, row, kinds, scratch);
                        for k in 0..3 {
                            exposure.row(channel_seed(k), row, &mut bytes, |c| {
                                [
                                    light.reflected(c, Some(k), &tint),
                                    light.emitted(c, Some(k)),
                                ]
                            });
                            for (px, &b) in line.iter_mut().zip(&bytes) {
                                px[k] = b;
                            }
                        }
                        scratch.bytes = bytes;
                    });
                RenderedImage::Rgb(rgb)
            }
        }
    }

    /// Defocus blur of a reflectance image seen from `pose`: each pixel becomes the mean over a
    /// square of the same area as its blur disc (from the distance along its ray to the ground
    /// plane; sky and the horizon stay sharp), by a summed-area table, the square's side
    /// interpolated between odd sizes.
    fn defocus(&self, reflectance: &mut [f64], pose: &MarkerToCamera, d: &Defocus) {
        let cam = &self.camera;
        let (w, h) = (cam.width(), cam.height());
        let focal = cam.fx().min(cam.fy());
        let m = pose.rotation.inverse().matrix().map(|v| v as f32);
        let o = pose.camera_position_m();
        let stride = w + 1;
        let mut sat = vec![0.0f64; stride * (h + 1)];
        for r in 0..h {
            let mut run = 0.0;
            for c in 0..w {
                run += reflectance[r * w + c];
                sat[(r + 1) * stride + c + 1] = sat[r * stride + c + 1] + run;
            }
        }
        let box_mean = |c: usize, r: usize, k: usize| {
            let (c0, c1) = (c.saturating_sub(k), (c + k + 1).min(w));
            let (r0, r1) = (r.saturating_sub(k), (r + k + 1).min(h));
            let sum = sat[r1 * stride + c1] - sat[r0 * stride + c1] - sat[r1 * stride + c0]
                + sat[r0 * stride + c0];
            sum / ((c1 - c0) * (r1 - r0)) as f64
        };
        let pinhole = self.rays.is_empty();
        reflectance
            .par_chunks_mut(w)
            .enumerate()
            .for_each(|(r, line)| {
                for (c, px) in line.iter_mut().enumerate() {
                    let [x, y] = if pinhole {
                        [self.columns.centres[c], self.rows.centres[r]]
                    } else {
                        self.centres[r * w + c]
                    };
                    let dir = [
                        m[(0, 0)] * x + m[(0, 1)] * y + m[(0, 2)],
                        m[(1, 0)] * x + m[(1, 1)] * y + m[(1, 2)],
                        m[(2, 0)] * x + m[(2, 1)] * y + m[(2, 2)],
                    ];
                    if x.is_nan() || dir[2] >= -1e-6 {
                        continue;
                    }
                    let len = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
                    let distance = -o.z / dir[2] as f64 * len as f64;
                    // Square of the disc's area: side = diameter·√π/2; as 2k + 1 pixels.
                    let side =
                        d.blur_diameter_px(focal, distance) * std::f64::consts::PI.sqrt() / 2.0;
                    let k = ((side - 1.0) / 2.0).clamp(0.0, 64.0);
                    if k <= 1e-3 {
                        continue;
                    }
                    let (k0, frac) = (k.floor() as usize, k - k.floor());
                    *px = (1.0 - frac) * box_mean(c, r, k0) + frac * box_mean(c, r, k0 + 1);
                }
            });
    }

    /// Row `row` of the scene's light over the exposure (the mean over `shadings`, one per
    /// sub-frame pose), each pixel averaged over its sub-samples.
    ///
    /// A pixel whose whole footprint lies on plain ground (or on one board), away from the
    /// marker, the prints, the points and the shadows' edges, is shaded once from its centre
    /// ray with the ground band-limited to the pixel's footprint: the exact area filter there,
    /// since the ground is built band-limited. Every other pixel traces its S×S sub-samples.
    fn reflectance_row<'s>(
        &self,
        shadings: &[Shading],
        row: usize,
        kinds: RowKinds,
        scratch: &'s mut RowScratch,
    ) -> &'s RowLight {
        let w = self.camera.width();
        scratch.sum.reset(w, kinds);
        if let [shading] = shadings {
            self.shade_row(shading, row, &mut scratch.sum, &mut scratch.cache);
            return &scratch.sum;
        }
        for shading in shadings {
            scratch.line.reset(w, kinds);
            self.shade_row(shading, row, &mut scratch.line, &mut scratch.cache);
            scratch.sum.add(&scratch.line);
        }
        scratch.sum.divide(shadings.len() as f64);
        &scratch.sum
    }

    /// One row of the light that `shading` sees (see [`Self::reflectance_row`]), into `out`
    /// (reset for this row).
    fn shade_row(
        &self,
        shading: &Shading,
        row: usize,
        out: &mut RowLight,
        cache: &mut LatticeCache,
    ) {
        let w = self.camera.width();
        let s = self.supersample;
        let pinhole = self.rays.is_empty();
        let mut rays = [[0.0f32; 2]; MAX_SUPERSAMPLE * MAX_SUPERSAMPLE];
        let coloured = !out.chroma.is_empty();
        for (col, px) in out.parts.iter_mut().enumerate() {
            let centre = if pinhole {
                [self.columns.centres[col], self.rows.centres[row]]
            } else {
                self.centres[row * w + col]
            };
            if let Some((v, ground)) = shading.whole_pixel(centre, cache) {
                *px = [v as f64, if ground { v as f64 } else { 0.0 }];
                continue;
            }
            let rays = &mut rays[..s * s];
            for (k, ray) in rays.iter_mut().enumerate() {
                *ray = if pinhole {
                    [
                        self.columns.samples[col * s + k % s],
                        self.rows.samples[row * s + k / s],
                    ]
                } else {
                    self.rays[(row * w + col) * s * s + k]
                };
            }
            let (parts, chroma) = shading.samples(rays, cache);
            *px = parts;
            if coloured {
                out.chroma[col] = chroma;
            }
        }
        if !out.emitted.is_empty() {
            shading.emit_row(row, &mut out.emitted);
        }
    }
}

/// Which of a row's optional parts a scene needs.
#[derive(Clone, Copy, Debug)]
struct RowKinds {
    /// Balls or dots: colour beyond the ground's tint.
    coloured: bool,
    /// LEDs: light of their own.
    emitting: bool,
}

/// One row of light. Per pixel: [all, ground] — the mean reflectance and the part of it
/// that comes from the plain ground (for colour, where the ground is tinted); the coloured
/// surfaces' part per channel (what each channel has above or below the gray value); and
/// the light emitted toward the camera, [gray, its part per channel], in units of white
/// paper in daylight (so independent of the scene's illumination). The last two are empty
/// when the scene has no coloured points or no LEDs.
#[derive(Clone, Debug, Default)]
struct RowLight {
    parts: Vec<[f64; 2]>,
    chroma: Vec<[f64; 3]>,
    emitted: Vec<[f64; 4]>,
}

impl RowLight {
    fn reset(&mut self, w: usize, kinds: RowKinds) {
        self.parts.clear();
        self.parts.resize(w, [0.0; 2]);
        self.chroma.clear();
        if kinds.coloured {
            self.chroma.resize(w, [0.0; 3]);
        }
        self.emitted.clear();
        if kinds.emitting {
            self.emitted.resize(w, [0.0; 4]);
        }
    }

    fn add(&mut self, other: &RowLight) {
        for (a, b) in self.parts.iter_mut().zip(&other.parts) {
            a[0] += b[0];
            a[1] += b[1];
        }
        for (a, b) in self.chroma.iter_mut().zip(&other.chroma) {
            (0..3).for_each(|k| a[k] += b[k]);
        }
        for (a, b) in self.emitted.iter_mut().zip(&other.emitted) {
            (0..4).for_each(|k| a[k] += b[k]);
        }
    }

    fn divide(&mut self, k: f64) {
        self.parts
            .iter_mut()
            .for_each(|v| *v = [v[0] / k, v[1] / k]);
        self.chroma.iter_mut().for_each(|v| *v = v.map(|x| x / k));
        self.emitted.iter_mut().for_each(|v| *v = v.map(|x| x / k));
    }

    /// Reflected light of pixel `c` in channel `k` (`None`: gray), the ground tinted by
    /// `tint` (exactly the gray value for a neutral tint).
    #[inline]
    fn reflected(&self, c: usize, k: Option<usize>, tint: &[f64; 3]) -> f64 {
        let p = self.parts[c];
        match k {
            None => p[0],
            Some(k) => p[0] + p[1] * (tint[k] - 1.0) + self.chroma.get(c).map_or(0.0, |ch| ch[k]),
        }
    }

    /// Emitted light of pixel `c` in channel `k` (`None`: gray).
    #[inline]
    fn emitted(&self, c: usize, k: Option<usize>) -> f64 {
        self.emitted
            .get(c)
            .map_or(0.0, |e| e[0] + k.map_or(0.0, |k| e[1 + k]))
    }
}

/// Per-thread buffers of a row being rendered.
#[derive(Default)]
struct RowScratch {
    /// The row over the exposure.
    sum: RowLight,
    /// One sub-frame's row.
    line: RowLight,
    /// One exposed channel (RGB output).
    bytes: Vec<u8>,
    cache: LatticeCache,
}

/// One frame's view of the scene: the pose, what lies on the ground and what hangs above it.
struct Shading<'a> {
    scene: &'a Scene,
    /// Marker-from-camera rotation.
    r: [[f32; 3]; 3],
    /// Camera centre, marker frame.
    o: [f32; 3],
    /// Half the marker's side, metres, and the inverse side.
    half: f32,
    inv_side: f32,
    /// Angular size of one pixel and of one sub-sample, radians.
    pixel_angle: f32,
    sample_angle: f32,
    s: usize,
    /// Marker frame → ground texture: (sin, cos) of the rotation and the offset; `None` when
    /// the marker lies at the ground's origin.
    on_ground: Option<(f32, f32, f32, f32)>,
    /// Boards between the camera and the ground.
    occluders: Vec<Occluder>,
    /// Boards that cast a shadow, with the shadow's centre on the ground and a radius.
    shadow_casters: Vec<(Occluder, (f32, f32), f32)>,
    sun_slope: (f64, f64),
    shadow_light: f32,
    /// The point pattern's balls and dots, and its LEDs as seen in this frame.
    balls: Vec<BallShade>,
    dots: Vec<DotShade>,
    leds: Vec<LedImage>,
    /// Toward the light that shades the balls (the sun, else the sky straight above), and
    /// the share of light they get on their dark side.
    light_dir: [f32; 3],
    ambient: f32,
}

/// A ball as the renderer uses it: its centre (z = its radius), the radius and its square,
/// its gray reflectance and colour factors (luminance 1).
struct BallShade {
    c: [f32; 3],
    r: f32,
    r2: f32,
    gray: f32,
    factors: [f32; 3],
    /// Where its shadow falls on the ground (the centre's shadow) and a radius holding it.
    shadow: (f32, f32, f32),
}

impl BallShade {
    /// The ray parameter where the ray o + t·d first meets the ball, if it does.
    #[inline]
    fn hit(&self, o: [f32; 3], d: [f32; 3]) -> Option<f32> {
        let oc = [o[0] - self.c[0], o[1] - self.c[1], o[2] - self.c[2]];
        let a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let b = oc[0] * d[0] + oc[1] * d[1] + oc[2] * d[2];
        let cc = oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - self.r2;
        let disc = b * b - a * cc;
        if disc < 0.0 {
            return None;
        }
        let t = (-b - disc.sqrt()) / a;
        (t > 0.0).then_some(t)
    }

    /// Whether the ray o + t·d passes within `margin(t)` of the ball, t > 0: the distance of
    /// the ball's centre to the ray's line against its radius plus the pixel's spread there.
    #[inline]
    fn near_ray(&self, o: [f32; 3], d: [f32; 3], spread: f32) -> bool {
        let w = [self.c[0] - o[0], self.c[1] - o[1], self.c[2] - o[2]];
        let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let wd = w[0] * d[0] + w[1] * d[1] + w[2] * d[2];
        if wd <= 0.0 {
            return false;
        }
        let t = wd / dd;
        let dist2 = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) - wd * t;
        let reach = self.r + 2.0 * t * spread;
        dist2 <= reach * reach
    }
}

/// A dot: centre, radius squared, gray reflectance and colour factors.
struct DotShade {
    c: (f32, f32),
    r: f32,
    r2: f32,
    gray: f32,
    factors: [f32; 3],
}

/// An LED as it images in this frame: centre (pixels), radius of its disc (pixels), the
/// light its core puts on a fully covered pixel and its halo's peak, the halo's spread, the
/// pixel window it touches and its colour factors.
struct LedImage {
    u: f64,
    v: f64,
    r_px: f64,
    core: f64,
    halo: f64,
    sigma_px: f64,
    cols: (usize, usize),
    rows: (usize, usize),
    factors: [f64; 3],
    /// Too small for the coverage grid to see: its core is splatted bilinearly.
    splat: bool,
}

/// Side of the grid an LED's core coverage is sampled on, per pixel.
const LED_GRID: usize = 8;

/// Where a pixel's footprint is relative to a board.
enum Cover {
    Inside,
    Outside,
    Edge,
}

impl<'a> Shading<'a> {
    fn new(
        cam: &Camera,
        s: usize,
        scene: &'a Scene,
        pose: &MarkerToCamera,
        extras: &FrameExtras,
    ) -> Self {
        let m = pose.rotation.inverse().matrix().map(|v| v as f32);
        let origin = pose.camera_position_m();
        let pixel_angle = 1.0 / cam.fx().min(cam.fy());
        let (dx, dy, yaw) = extras.marker_on_ground;
        let on_ground = (extras.marker_on_ground != (0.0, 0.0, 0.0))
            .then(|| (yaw.sin() as f32, yaw.cos() as f32, dx as f32, dy as f32));
        let occluders = extras
            .occluders
            .iter()
            .filter(|o| o.height_m > 0.0 && o.height_m < origin.z)
            .copied()
            .collect();
        // Shadows: a ground point (x, y) is shaded when the ray toward the sun meets a board,
        // i.e. when (x, y) + h·slope is on it. Each shadow's centre and radius on the ground
        // let pixels far from every shadow edge keep the fast path.
        let shadow_casters = match extras.sun {
            Some(sun) => extras
                .occluders
                .iter()
                .filter(|o| o.height_m > 0.0)
                .map(|o| {
                    let c = (
                        (o.center_m.0 - o.height_m * sun.slope.0) as f32,
                        (o.center_m.1 - o.height_m * sun.slope.1) as f32,
                    );
                    let r = (o.half_size_m.0.hypot(o.half_size_m.1)) as f32;
                    (*o, c, r)
                })
                .collect(),
            None => Vec::new(),
        };
        let (sun_slope, shadow_light) = extras
            .sun
            .map_or(((0.0, 0.0), 1.0), |s| (s.slope, s.shadow_light as f32));
        let points = &scene.points;
        let factors = |rgb: [f64; 3]| {
            let l = points::luminance(rgb).max(1e-9);
            rgb.map(|c| (c / l) as f32)
        };
        let slope_len = sun_slope.0.hypot(sun_slope.1);
        let balls = points
            .balls
            .iter()
            .map(|b| {
                let (r, (x, y)) = (b.radius_m, b.center_m);
                BallShade {
                    c: [x as f32, y as f32, r as f32],
                    r: r as f32,
                    r2: (r * r) as f32,
                    gray: points::luminance(b.albedo) as f32,
                    factors: factors(b.albedo),
                    shadow: (
                        (x - r * sun_slope.0) as f32,
                        (y - r * sun_slope.1) as f32,
                        (r * (1.0 + slope_len)) as f32,
                    ),
                }
            })
            .collect();
        let dots = points
            .dots
            .iter()
            .map(|d| DotShade {
                c: (d.center_m.0 as f32, d.center_m.1 as f32),
                r: d.radius_m as f32,
                r2: (d.radius_m * d.radius_m) as f32,
                gray: points::luminance(d.albedo) as f32,
                factors: factors(d.albedo),
            })
            .collect();
        let light_dir = match extras.sun {
            Some(_) => {
                let n = (1.0 + slope_len * slope_len).sqrt();
                [
                    (sun_slope.0 / n) as f32,
                    (sun_slope.1 / n) as f32,
                    (1.0 / n) as f32,
                ]
            }
            None => [0.0, 0.0, 1.0],
        };
        let ambient = if extras.sun.is_some() {
            shadow_light
        } else {
            BALL_SKY_AMBIENT
        };
        let leds = points
            .leds
            .iter()
            .filter_map(|led| led_image(cam, pose, &origin, led, &points.bloom, &extras.occluders))
            .collect();
        Self {
            scene,
            r: [
                [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
                [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
                [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
            ],
            o: origin.map(|v| v as f32).into(),
            half: (scene.side_m / 2.0) as f32,
            inv_side: 1.0 / scene.side_m as f32,
            pixel_angle: pixel_angle as f32,
            sample_angle: (pixel_angle / s as f64) as f32,
            s,
            on_ground,
            occluders,
            shadow_casters,
            sun_slope,
            shadow_light,
            balls,
            dots,
            leds,
            light_dir,
            ambient,
        }
    }

    /// Adds the LEDs' light on image row `row` to `emitted` ([gray, per channel] per pixel):
    /// each core's share over the pixels its disc covers, each halo's as a Gaussian.
    fn emit_row(&self, row: usize, emitted: &mut [[f64; 4]]) {
        let g = LED_GRID as f64;
        for led in &self.leds {
            if row < led.rows.0 || row > led.rows.1 {
                continue;
            }
            let dv = row as f64 - led.v;
            let halo_row = (-0.5 * dv * dv / (led.sigma_px * led.sigma_px)).exp();
            for (col, e) in emitted
                .iter_mut()
                .enumerate()
                .take(led.cols.1 + 1)
                .skip(led.cols.0)
            {
                let du = col as f64 - led.u;
                let mut light =
                    led.halo * halo_row * (-0.5 * du * du / (led.sigma_px * led.sigma_px)).exp();
                if led.splat {
                    // Bilinear share of the core between the four pixels around its centre.
                    let (wx, wy) = (1.0 - du.abs(), 1.0 - dv.abs());
                    if wx > 0.0 && wy > 0.0 {
                        light += led.core * wx * wy;
                    }
                } else {
                    light += led.core * disc_coverage(du, dv, led.r_px, LED_GRID) / (g * g);
                }
                e[0] += light;
                for k in 0..3 {
                    e[1 + k] += light * (led.factors[k] - 1.0);
                }
            }
        }
    }

    /// Ground texture coordinates of marker-frame point (x, y).
    #[inline]
    fn ground_at(&self, x: f32, y: f32) -> (f32, f32) {
        match self.on_ground {
            Some((s, c, dx, dy)) => (c * x - s * y + dx, s * x + c * y + dy),
            None => (x, y),
        }
    }

    /// Direction in marker coordinates of the ray through normalised image point (x, y).
    #[inline]
    fn direction(&self, [x, y]: [f32; 2]) -> [f32; 3] {
        let r = &self.r;
        [
            r[0][0] * x + r[0][1] * y + r[0][2],
            r[1][0] * x + r[1][1] * y + r[1][2],
            r[2][0] * x + r[2][1] * y + r[2][2],
        ]
    }

    /// The ground's reflectance at ground texture point (x, y) over `footprint` metres: the
    /// photograph when the scene has one, else the procedural material.
    #[inline]
    fn ground_albedo(&self, x: f32, y: f32, footprint: f32, cache: &mut LatticeCache) -> f32 {
        match &self.scene.ground_photo {
            Some(photo) => photo.albedo(x, y, footprint),
            None => self
                .scene
                .ground
                .albedo_cached(x, y, footprint, self.scene.ground_seed, cache),
        }
    }

    fn shaded(&self, x: f32, y: f32) -> bool {
        self.shadow_casters.iter().any(|(o, _, _)| {
            o.covers(
                x as f64 + o.height_m * self.sun_slope.0,
                y as f64 + o.height_m * self.sun_slope.1,
            )
        }) || (!self.balls.is_empty() && {
            // The ray from the ground point toward the sun meets a ball.
            let toward = self.light_dir;
            self.balls
                .iter()
                .any(|b| b.hit([x, y, 0.0], toward).is_some())
        })
    }

    /// Whether ground point (x, y) (marker frame) is within `margin` metres of something that
    /// is not plain ground: the marker, a shadow, a print.
    fn near_detail(&self, x: f32, y: f32, margin: f32) -> bool {
        let reach = self.half + margin;
        if self.scene.marker.is_some() && x.abs() <= reach && y.abs() <= reach {
            return true;
        }
        if self.shadow_casters.iter().any(|(_, c, r)| {
            let reach = r + margin;
            (x - c.0).abs() <= reach && (y - c.1).abs() <= reach
        }) {
            return true;
        }
        let sun = self.light_dir[2] < 1.0;
        if self.balls.iter().any(|b| {
            let near = |(cx, cy): (f32, f32), r: f32| {
                (x - cx).abs() <= r + margin && (y - cy).abs() <= r + margin
            };
            near((b.c[0], b.c[1]), b.r) || (sun && near((b.shadow.0, b.shadow.1), b.shadow.2))
        }) || self
            .dots
            .iter()
            .any(|d| (x - d.c.0).abs() <= d.r + margin && (y - d.c.1).abs() <= d.r + margin)
        {
            return true;
        }
        if self.scene.decals.is_empty() {
            return false;
        }
        let (tx, ty) = self.ground_at(x, y);
        self.scene.decals.iter().any(|d| {
            let r = 0.75 * d.side_m as f32 + margin;
            (tx - d.center_m.0 as f32).abs() <= r && (ty - d.center_m.1 as f32).abs() <= r
        })
    }

    /// The reflectance of a whole pixel from its centre ray, when every sub-sample would see
    /// the same surface (one board, or plain ground); `None` when the pixel needs its
    /// sub-samples.
    #[inline]
    fn whole_pixel(&self, centre: [f32; 2], cache: &mut LatticeCache) -> Option<(f32, bool)> {
        if centre[0].is_nan() {
            return None;
        }
        let d = self.direction(centre);
        let len2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        // Toward the horizon (incidence cosine −d_z/|d| below 0.2), footprints stretch and
        // sub-samples may see the sky.
        if -d[2] < 0.0 || d[2] * d[2] < 0.04 * len2 {
            return None;
        }
        // Ground size of the pixel per metre along the ray (|d|·angle / cos, = angle·|d|²/−d_z);
        // a margin of two footprints holds every sub-sample.
        let spread = 2.0 * self.pixel_angle * len2 / -d[2];
        let o = self.o;
        let mut board: Option<(f32, f32)> = None;
        for oc in &self.occluders {
            let l = (oc.height_m as f32 - o[2]) / d[2];
            let at = (o[0] + l * d[0], o[1] + l * d[1]);
            match cover(oc, at, l * spread) {
                Cover::Edge => return None,
                Cover::Inside if board.is_none_or(|(bl, _)| l < bl) => {
                    board = Some((l, oc.albedo as f32))
                }
                _ => {}
            }
        }
        if self.balls.iter().any(|b| b.near_ray(o, d, spread)) {
            return None;
        }
        if let Some((_, albedo)) = board {
            return Some((albedo, false));
        }
        let lambda = -o[2] / d[2];
        let (gx, gy) = (o[0] + lambda * d[0], o[1] + lambda * d[1]);
        let footprint = 0.5 * lambda * spread;
        let margin = 2.0 * footprint;
        if self.near_detail(gx, gy, margin) {
            return None;
        }
        let (tx, ty) = self.ground_at(gx, gy);
        Some((self.ground_albedo(tx, ty, footprint, cache), true))
    }

    /// The mean reflectance over a pixel's sub-sample rays (normalised image points; NaN
    /// outside the lens model's domain, not counted): [all, ground] as in
    /// [`Renderer::reflectance_row`], and the coloured surfaces' part per channel (what
    /// each channel has above or below the gray value; zero without balls or dots).
    fn samples(&self, rays: &[[f32; 2]], cache: &mut LatticeCache) -> ([f64; 2], [f64; 3]) {
        let (o, s) = (self.o, self.s);
        // What each sub-sample sees.
        let mut hits = [Hit::Outside; MAX_SUPERSAMPLE * MAX_SUPERSAMPLE];
        let hits = &mut hits[..rays.len()];
        let mut n = 0u32;
        let mut near_marker = false;
        for (hit, &ray) in hits.iter_mut().zip(rays) {
            if ray[0].is_nan() {
                continue;
            }
            n += 1;
            *hit = Hit::Sky;
            let d = self.direction(ray);
            if d[2] >= -1e-6 {
                continue;
            }
            // The nearest occluder the ray crosses, if any, then the nearest ball.
            let mut occluded: Option<(f32, f32)> = None;
            for oc in &self.occluders {
                let l = (oc.height_m as f32 - o[2]) / d[2];
                let (px, py) = (o[0] + l * d[0], o[1] + l * d[1]);
                if l > 0.0
                    && oc.covers(px as f64, py as f64)
                    && occluded.is_none_or(|(bl, _)| l < bl)
                {
                    occluded = Some((l, oc.albedo as f32));
                }
            }
            let mut ball: Option<(f32, usize)> = None;
            for (i, b) in self.balls.iter().enumerate() {
                if let Some(t) = b.hit(o, d) {
                    if ball.is_none_or(|(bt, _)| t < bt) && occluded.is_none_or(|(l, _)| t < l) {
                        ball = Some((t, i));
                    }
                }
            }
            if let Some((t, i)) = ball {
                // Lambertian: the light's share by the cosine on the lit side, the sky's
                // (or the shadow's) everywhere.
                let b = &self.balls[i];
                let n = [0, 1, 2].map(|k| (o[k] + t * d[k] - b.c[k]) / b.r);
                let l = self.light_dir;
                let lit = (n[0] * l[0] + n[1] * l[1] + n[2] * l[2]).max(0.0);
                *hit = Hit::Ball(i as u32, self.ambient + (1.0 - self.ambient) * lit);
                continue;
            }
            if let Some((_, albedo)) = occluded {
                *hit = Hit::Flat(albedo);
                continue;
            }
            let lambda = -o[2] / d[2];
            if lambda <= 0.0 {
                continue;
            }
            let gx = o[0] + lambda * d[0];
            let gy = o[1] + lambda * d[1];
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            let cos_incidence = -d[2] / len;
            let footprint = lambda * len * self.sample_angle / cos_incidence.max(0.05);
            near_marker = near_marker || self.near_detail(gx, gy, s as f32 * footprint);
            *hit = Hit::Ground(gx, gy, footprint);
        }
        let all_ground = hits.iter().all(|h| matches!(h, Hit::Ground(..)));
        let mut chroma = [0.0f32; 3];
        let (acc, ground) = if !near_marker && all_ground {
            // Plain ground: one band-limited lookup over the whole pixel's footprint.
            let (mut mx, mut my, mut fp) = (0.0f32, 0.0f32, 0.0f32);
            for hit in hits.iter() {
                if let Hit::Ground(gx, gy, f) = *hit {
                    mx += gx;
                    my += gy;
                    fp = fp.max(f);
                }
            }
            let k = hits.len() as f32;
            let (tx, ty) = self.ground_at(mx / k, my / k);
            let v = k * self.ground_albedo(tx, ty, fp * s as f32, cache);
            (v, v)
        } else {
            hits.iter().fold((0.0, 0.0), |(all, ground), hit| {
                let (v, surface) = self.sample(*hit, cache);
                match surface {
                    Surface::Ground => (all + v, ground + v),
                    Surface::Neutral => (all + v, ground),
                    Surface::Coloured(f) => {
                        for (c, f) in chroma.iter_mut().zip(f) {
                            *c += v * (f - 1.0);
                        }
                        (all + v, ground)
                    }
                }
            })
        };
        if n > 0 {
            let n = n as f64;
            (
                [acc as f64 / n, ground as f64 / n],
                chroma.map(|c| c as f64 / n),
            )
        } else {
            ([0.0; 2], [0.0; 3])
        }
    }

    /// The reflectance one sub-sample sees, and what kind of surface it is.
    fn sample(&self, hit: Hit, cache: &mut LatticeCache) -> (f32, Surface) {
        let (scene, half, inv_side) = (self.scene, self.half, self.inv_side);
        match hit {
            Hit::Outside => (0.0, Surface::Neutral),
            Hit::Sky => (SKY_ALBEDO, Surface::Neutral),
            Hit::Flat(albedo) => (albedo, Surface::Neutral),
            Hit::Ball(i, shade) => {
                let b = &self.balls[i as usize];
                (b.gray * shade, Surface::Coloured(b.factors))
            }
            Hit::Ground(gx, gy, footprint) => {
                let inside = gx.abs() <= half && gy.abs() <= half;
                let light = if (!self.shadow_casters.is_empty() || !self.balls.is_empty())
                    && self.shaded(gx, gy)
                {
                    self.shadow_light
                } else {
                    1.0
                };
                if let Some(dot) = self.dots.iter().find(|d| {
                    let (dx, dy) = (gx - d.c.0, gy - d.c.1);
                    dx * dx + dy * dy <= d.r2
                }) {
                    return (light * dot.gray, Surface::Coloured(dot.factors));
                }
                let (v, surface) = match (&scene.marker, inside) {
                    (Some(mip), true) => (
                        mip.sample(
                            (gx + half) * inv_side,
                            (half - gy) * inv_side,
                            footprint * inv_side,
                        ),
                        Surface::Neutral,
                    ),
                    _ => {
                        let (tx, ty) = self.ground_at(gx, gy);
                        let decal = scene.decals.iter().find_map(|d| {
                            d.uv(tx, ty)
                                .map(|(u, v)| d.texture.sample(u, v, footprint / d.side_m as f32))
                        });
                        match decal {
                            Some(v) => (v, Surface::Neutral),
                            None => (
                                self.ground_albedo(tx, ty, footprint, cache),
                                Surface::Ground,
                            ),
                        }
                    }
                };
                (light * v, surface)
            }
        }
    }
}

/// How many points of a `grid`×`grid` lattice over the pixel whose centre is (du, dv) pixels
/// from a disc's centre lie on the disc of radius `r` pixels.
fn disc_coverage(du: f64, dv: f64, r: f64, grid: usize) -> f64 {
    // Whole pixels first: entirely off or on the disc.
    let far = (du.abs() + 0.5).hypot(dv.abs() + 0.5);
    let near = (du.abs() - 0.5).max(0.0).hypot((dv.abs() - 0.5).max(0.0));
    if near > r {
        return 0.0;
    }
    if far <= r {
        return (grid * grid) as f64;
    }
    let mut n = 0usize;
    for j in 0..grid {
        let y = dv + (j as f64 + 0.5) / grid as f64 - 0.5;
        for i in 0..grid {
            let x = du + (i as f64 + 0.5) / grid as f64 - 0.5;
            n += (x * x + y * y <= r * r) as usize;
        }
    }
    n as f64
}

/// How `led` images from `pose`: `None` when it faces away, lies behind the camera or off
/// the image, or a board hides it. The disc's image keeps its area (shrinking with the
/// cosine of the view angle); its light, radiance × area, is split between the core and
/// the halo, each normalised over its pixels so that the frame receives all of it (but what
/// falls outside the image).
fn led_image(
    cam: &Camera,
    pose: &MarkerToCamera,
    camera_m: &Vector3<f64>,
    led: &Led,
    bloom: &Bloom,
    occluders: &[Occluder],
) -> Option<LedImage> {
    let p = Vector3::from(led.position_m);
    let to_camera = camera_m - p;
    let distance = to_camera.norm();
    let cos = to_camera.z / distance;
    if !(cos > 0.0) || !(led.radius_m > 0.0) || !(led.radiance > 0.0) {
        return None;
    }
    let hidden = occluders.iter().any(|oc| {
        oc.height_m > p.z && oc.height_m < camera_m.z && {
            let at = p + to_camera * ((oc.height_m - p.z) / to_camera.z);
            oc.covers(at.x, at.y)
        }
    });
    if hidden {
        return None;
    }
    let pc = pose.apply(&p);
    if pc.z <= 0.0 {
        return None;
    }
    let uv = cam.project(&pc)?;
    let r_px = cam.fx().min(cam.fy()) * led.radius_m / pc.z * cos.sqrt();
    let sigma_px = bloom.sigma_px.max(0.3);
    let fraction = if bloom.fraction.is_finite() {
        bloom.fraction.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let reach = r_px.max(if fraction > 0.0 { 4.0 * sigma_px } else { 0.0 }) + 1.0;
    let (w, h) = (cam.width() as f64, cam.height() as f64);
    let (c0, c1) = ((uv.x - reach).floor(), (uv.x + reach).ceil());
    let (r0, r1) = ((uv.y - reach).floor(), (uv.y + reach).ceil());
    if c1 < 0.0 || r1 < 0.0 || c0 > w - 1.0 || r0 > h - 1.0 {
        return None;
    }
    let energy = led.radiance * std::f64::consts::PI * r_px * r_px;
    // The halo over the whole window (in or out of the image): Σ of the Gaussian's samples.
    let gauss_sum = |a: f64, b: f64, centre: f64| -> f64 {
        (a as i64..=b as i64)
            .map(|k| (-0.5 * (k as f64 - centre).powi(2) / (sigma_px * sigma_px)).exp())
            .sum()
    };
    let halo = fraction * energy / (gauss_sum(c0, c1, uv.x) * gauss_sum(r0, r1, uv.y));
    // The core: coverage on the lattice, normalised to the disc's area (exact for small
    // discs, where the lattice is coarse); a disc too small to touch the lattice splats.
    let g = (LED_GRID * LED_GRID) as f64;
    let covered: f64 = if r_px < 8.0 {
        let mut sum = 0.0;
        for r in r0 as i64..=r1 as i64 {
            for c in c0 as i64..=c1 as i64 {
                sum += disc_coverage(c as f64 - uv.x, r as f64 - uv.y, r_px, LED_GRID) / g;
            }
        }
        sum
    } else {
        std::f64::consts::PI * r_px * r_px
    };
    let splat = covered <= 0.0;
    let core = (1.0 - fraction) * if splat { energy } else { energy / covered };
    let clip = |a: f64, max: f64| a.clamp(0.0, max) as usize;
    Some(LedImage {
        u: uv.x,
        v: uv.y,
        r_px,
        core,
        halo,
        sigma_px,
        cols: (clip(c0, w - 1.0), clip(c1, w - 1.0)),
        rows: (clip(r0, h - 1.0), clip(r1, h - 1.0)),
        factors: {
            let l = points::luminance(led.colour).max(1e-9);
            led.colour.map(|c| c / l)
        },
        splat,
    })
}

/// Whether a pixel whose ray meets board `oc`'s height at `at` (marker frame) with a footprint
/// radius `margin` sees the board in full, not at all, or across its edge.
fn cover(oc: &Occluder, at: (f32, f32), margin: f32) -> Cover {
    let (s, c) = oc.angle_rad.sin_cos();
    let (dx, dy) = (at.0 as f64 - oc.center_m.0, at.1 as f64 - oc.center_m.1);
    let (u, v) = ((c * dx + s * dy).abs(), (-s * dx + c * dy).abs());
    let (hx, hy, m) = (oc.half_size_m.0, oc.half_size_m.1, margin as f64);
    if u > hx + m || v > hy + m {
        Cover::Outside
    } else if u < hx - m && v < hy - m {
        Cover::Inside
    } else {
        Cover::Edge
    }
}

/// What kind of surface a sub-sample sees, for colour: plain ground (tinted by the ground's
/// colour), neutral (prints, boards, sky) or coloured by these factors on its gray value.
#[derive(Clone, Copy, Debug)]
enum Surface {
    Ground,
    Neutral,
    Coloured([f32; 3]),
}

/// Share of light a ball gets on its dark side under an overcast sky.
const BALL_SKY_AMBIENT: f32 = 0.35;

/// What one sub-pixel ray sees.
#[derive(Clone, Copy, Debug)]
enum Hit {
    /// Outside the lens model's domain: not counted.
    Outside,
    /// Misses the ground plane.
    Sky,
    /// Ground point (x, y) in metres and the sample's footprint there.
    Ground(f32, f32, f32),
    /// An occluder of this albedo.
    Flat(f32),
    /// Ball number i, and the share of light where the ray meets it.
    Ball(u32, f32),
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
}

/// The colour (0 R, 1 G, 2 B) of photosite (row, col) of an RGGB mosaic.
pub fn bayer_channel(row: usize, col: usize) -> usize {
    crate::image::BayerPattern::Rggb.channel(col, row)
}

/// Largest sub-pixel grid side.
pub const MAX_SUPERSAMPLE: usize = 8;

/// Reflectance-equivalent brightness of rays that miss the ground.
const SKY_ALBEDO: f32 = 0.8;

/// Offset of sub-sample k of an S×S grid from the pixel centre, in pixels.
fn sub_offset(k: usize, s: usize) -> (f64, f64) {
    let (i, j) = (k % s, k / s);
    (
        (i as f64 + 0.5) / s as f64 - 0.5,
        (j as f64 + 0.5) / s as f64 - 0.5,
    )
}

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
mod tests {
    use super::*;
    use crate::markers::Family;

    fn fronto(distance: f64) -> MarkerToCamera {
        MarkerToCamera::look_at(
            &Vector3::new(0.0, 0.0, distance),
            &Vector3::zeros(),
            &Vector3::y(),
        )
        .unwrap()
    }

    /// The camera at (x, y, z) looking at the marker's centre, image top toward +y.
    fn look(x: f64, y: f64, z: f64) -> MarkerToCamera {
        MarkerToCamera::look_at(&Vector3::new(x, y, z), &Vector3::zeros(), &Vector3::y()).unwrap()
    }

    /// A sensor without noise or vignetting, linear (gamma 1): output = 255 × reflectance.
    fn linear_quiet_sensor() -> SensorParams {
        SensorParams {
            read_noise_e: 0.0,
            full_well_e: 1e9,
            vignetting: 0.0,
            gamma: 1.0,
            ..SensorParams::default()
        }
    }

    /// A 200×150, 60° camera (f = 173 px) over the 1 m square marker on concrete, and a sensor
    /// without noise.
    fn quiet_square_scene() -> (Renderer, Scene, SensorParams) {
        let cam = Camera::from_hfov(200, 150, 60.0).unwrap();
        let family = Family::Square.build(1.0).unwrap();
        let scene = Scene::with_marker(family.as_ref(), 512, Ground::Concrete, 1);
        let quiet = SensorParams {
            read_noise_e: 0.0,
            full_well_e: 1e9,
            ..SensorParams::default()
        };
        (Renderer::new(cam, 2), scene, quiet)
    }

    #[test]
    fn motion_blur_averages_the_exposure_and_widens_moving_edges() {
        let (renderer, scene, sensor) = quiet_square_scene();
        let extras = FrameExtras::default();
        let still = fronto(3.0);
        let sharp = renderer.render_with(&scene, &still, &sensor, 4, &extras);
        // One pose repeated is no blur at all.
        let same = renderer.render_blurred(&scene, &[still; 3], &sensor, 4, &extras);
        assert_eq!(sharp, same);
        // Sliding 18 cm sideways during the exposure (about 10 px here: f = 173 px at 3 m).
        let moving: Vec<MarkerToCamera> = (0..9)
            .map(|k| {
                let dx = 0.18 * (k as f64 / 8.0 - 0.5);
                MarkerToCamera::look_at(
                    &Vector3::new(dx, 0.0, 3.0),
                    &Vector3::new(dx, 0.0, 0.0),
                    &Vector3::y(),
                )
                .unwrap()
            })
            .collect();
        let blurred = renderer.render_blurred(&scene, &moving, &sensor, 4, &extras);
        // Along the middle row, inside the white margin (the marker spans 100 ± 29 px), count
        // the pixels between dark and bright: the black square's two edges widen by the blur.
        let ramp = |img: &GrayImage| {
            img.view().row(75)[74..127]
                .iter()
                .filter(|&&v| v > 80 && v < 180)
                .count()
        };
        let (a, b) = (ramp(&sharp), ramp(&blurred));
        assert!(b >= a + 8, "edge pixels {a} sharp, {b} blurred");
    }

    #[test]
    fn occluders_hide_what_is_under_them_and_the_marker_slides_over_the_ground() {
        let cam = Camera::from_hfov(160, 120, 90.0).unwrap();
        let family = Family::Square.build(1.0).unwrap();
        let scene = Scene::with_marker(family.as_ref(), 512, Ground::Grass, 3);
        let renderer = Renderer::new(cam.clone(), 2);
        let sensor = SensorParams::default();
        let pose = fronto(2.0);
        let plain = renderer.render(&scene, &pose, &sensor, 5);
        // A 0.4 m board 1 m up, over the marker's centre.
        let board = Occluder {
            center_m: (0.0, 0.0),
            half_size_m: (0.2, 0.2),
            angle_rad: 0.0,
            height_m: 1.0,
            albedo: 0.5,
        };
        let extras = FrameExtras {
            occluders: vec![board],
            ..FrameExtras::default()
        };
        let covered = renderer.render_with(&scene, &pose, &sensor, 5, &extras);
        // Centre pixel: the board (mid gray) instead of the black square; a corner pixel of
        // the image (ground) unchanged.
        let (c, r) = (80, 60);
        assert!(plain.get(c, r).unwrap() < 90, "{:?}", plain.get(c, r));
        assert!(
            (140..230).contains(&covered.get(c, r).unwrap()),
            "{:?}",
            covered.get(c, r)
        );
        assert_eq!(plain.get(2, 2), covered.get(2, 2));
        // The truth sees the marker partly hidden: the 0.4 m board halfway up hides a 0.8 m
        // square of the marker (0.64 of it; 0.69 on the truth's 24×24 sample grid).
        let t = frame_truth_with(&cam, &pose, 1.0, &[board]);
        let hidden = 1.0 - t.visible_fraction;
        assert!((0.6..0.72).contains(&hidden), "{hidden}");
        assert!(!t.detected);
        // With the sun low in +x, the board's shadow falls on the ground at x = −1 m
        // (40 px left of the centre here): darker there, unchanged elsewhere.
        let sunny = FrameExtras {
            occluders: vec![board],
            sun: Some(Sun {
                slope: (1.0, 0.0),
                shadow_light: 0.3,
            }),
            ..FrameExtras::default()
        };
        let shadowed = renderer.render_with(&scene, &pose, &sensor, 5, &sunny);
        let (a, b) = (covered.get(40, 60).unwrap(), shadowed.get(40, 60).unwrap());
        assert!((b as f64) < 0.8 * a as f64, "shadow {b} vs lit {a}");
        assert_eq!(covered.get(150, 60), shadowed.get(150, 60));
        // Sliding the marker over the ground changes the ground, not the marker.
        let slid = renderer.render_with(
            &scene,
            &pose,
            &sensor,
            5,
            &FrameExtras {
                marker_on_ground: (0.7, -0.3, 0.5),
                ..FrameExtras::default()
            },
        );
        assert_eq!(plain.get(c, r), slid.get(c, r));
        let ground_changed = plain
            .as_slice()
            .iter()
            .zip(slid.as_slice())
            .filter(|(a, b)| a.abs_diff(**b) > 8)
            .count();
        assert!(ground_changed > 1000, "{ground_changed}");
    }

    #[test]
    fn fronto_parallel_render_matches_the_texture() {
        // 1 m marker at 2 m with f = 160 px: 80 px across.
        let cam = Camera::from_hfov(320, 240, 90.0).unwrap();
        let family = Family::Square.build(1.0).unwrap();
        let scene = Scene::with_marker(family.as_ref(), 1024, Ground::Concrete, 1);
        let sensor = SensorParams {
            read_noise_e: 0.0,
            full_well_e: 1e9,
            vignetting: 0.0,
            ..Default::default()
        };
        let img = Renderer::new(cam.clone(), 3).render(&scene, &fronto(2.0), &sensor, 0);
        let white = (255.0 * (texture::PAPER_ALBEDO as f64).powf(1.0 / 2.2)).round() as u8;
        let black = (255.0 * (texture::INK_ALBEDO as f64).powf(1.0 / 2.2)).round() as u8;
        // Centre of the black square (just off the image centre, away from the dot) and margin.
        let centre = img.get(160, 130).unwrap();
        assert!(centre.abs_diff(black) <= 1, "{centre} vs {black}");
        // Margin: marker x = −0.45 m → u = 159.5 − 0.45·80 = 123.5.
        let margin = img.get(124, 120).unwrap();
        assert!(margin.abs_diff(white) <= 1, "{margin} vs {white}");
    }

    #[test]
    fn projected_corners_land_on_rendered_edges() {
        // Along a row through the black square, the 50% crossing of the rendered edge must sit
        // where the black square's projected edge is.
        let cam = Camera::from_hfov(640, 480, 70.0).unwrap();
        let family = Family::Square.build(1.0).unwrap();
        let scene = Scene::with_marker(family.as_ref(), 2048, Ground::Concrete, 1);
        let sensor = linear_quiet_sensor();
        let pose = fronto(3.0);
        let img = Renderer::new(cam.clone(), 4).render(&scene, &pose, &sensor, 0);
        let hh = crate::markers::square::BLACK_HALF_RATIO;
        let edge_u = cam
            .project(&pose.apply(&Vector3::new(hh, 0.0, 0.0)))
            .unwrap()
            .x;
        let row = cam
            .project(&pose.apply(&Vector3::new(0.0, -0.1, 0.0)))
            .unwrap()
            .y
            .round() as usize;
        let lo = texture::INK_ALBEDO as f64 * 255.0;
        let hi = texture::PAPER_ALBEDO as f64 * 255.0;
        let mid = 0.5 * (lo + hi);
        let c0 = edge_u.floor() as usize - 3;
        let mut crossing = None;
        for c in c0..c0 + 6 {
            let (a, b) = (
                img.get(c, row).unwrap() as f64,
                img.get(c + 1, row).unwrap() as f64,
            );
            if a < mid && b >= mid {
                crossing = Some(c as f64 + (mid - a) / (b - a));
            }
        }
        let crossing = crossing.expect("edge found");
        assert!(
            (crossing - edge_u).abs() < 0.25,
            "edge at {crossing}, projected {edge_u}"
        );
    }

    #[test]
    fn truth_of_a_centred_marker() {
        let cam = Camera::from_hfov(640, 480, 90.0).unwrap();
        let t = frame_truth(&cam, &fronto(4.0), 1.0);
        assert!(t.detected);
        assert!((t.visible_fraction - 1.0).abs() < 1e-12);
        let c = t.center_px.unwrap();
        assert!((c - Vector2::new(319.5, 239.5)).norm() < 1e-9);
        // f = 320, 1 m at 4 m: 80 px side, 113 px diagonal.
        assert!((t.marker_diag_px - 80.0 * 2f64.sqrt()).abs() < 1e-9);
        assert_eq!(t.direction_deg.unwrap(), 0.0);
        let far_off = MarkerToCamera::look_at(
            &Vector3::new(30.0, 0.0, 4.0),
            &Vector3::new(30.0, 0.0, 0.0),
            &Vector3::y(),
        )
        .unwrap();
        assert!(!frame_truth(&cam, &far_off, 1.0).detected);
    }

    #[test]
    fn a_light_gradient_brightens_one_side() {
        let cam = Camera::from_hfov(120, 90, 40.0).unwrap();
        let scene = Scene {
            marker: None,
            side_m: 1.0,
            ground: Ground::Concrete,
            ground_seed: 0,
            decals: Vec::new(),
            ground_photo: None,
            points: Default::default(),
        };
        let even = linear_quiet_sensor();
        let lamp = SensorParams {
            light_gradient: (0.5, 0.0),
            ..even
        };
        let renderer = Renderer::new(cam, 1);
        let pose = fronto(1000.0);
        let (a, b) = (
            renderer.render(&scene, &pose, &even, 1),
            renderer.render(&scene, &pose, &lamp, 1),
        );
        let ratio = |c: usize| b.get(c, 45).unwrap() as f64 / a.get(c, 45).unwrap() as f64;
        assert!((ratio(119) - 1.5).abs() < 0.05, "{}", ratio(119));
        assert!((ratio(0) - 0.5).abs() < 0.05, "{}", ratio(0));
        assert!((ratio(60) - 1.0).abs() < 0.05, "{}", ratio(60));
    }

    #[test]
    fn defocus_blurs_away_from_the_focus_distance_only() {
        let (renderer, scene, quiet) = quiet_square_scene();
        let focused_at = |focus_m: f64| SensorParams {
            defocus: Some(Defocus {
                aperture_m: 0.02,
                focus_m,
            }),
            ..quiet
        };
        let pose = fronto(1.0);
        let sharp = renderer.render(&scene, &pose, &quiet, 4);
        // In focus: the same image.
        assert_eq!(renderer.render(&scene, &pose, &focused_at(1.0), 4), sharp);
        // Focused at 20 m, the marker 1 m away: f = 173 px, a disc of 173·0.02·|1/20 − 1/1|
        // = 3.3 px.
        let (a, b) = (sharp, renderer.render(&scene, &pose, &focused_at(20.0), 4));
        // The steepest step along the middle row (across the black square's edges) is lower
        // when blurred.
        let steepest = |img: &GrayImage| {
            let row = img.view().row(75);
            row.windows(2)
                .map(|p| p[0].abs_diff(p[1]))
                .max()
                .unwrap_or(0)
        };
        let (sa, sb) = (steepest(&a), steepest(&b));
        assert!(
            3 * u32::from(sb) < 2 * u32::from(sa),
            "steepest step {sa} sharp, {sb} defocused"
        );
        assert!(
            (Defocus {
                aperture_m: 0.002,
                focus_m: 5.0
            }
            .blur_diameter_px(600.0, 0.5)
                - 2.16)
                .abs()
                < 1e-9
        );
    }

    #[test]
    fn colour_tints_the_ground_only_and_the_mosaic_samples_the_channels() {
        let cam = Camera::from_hfov(120, 90, 60.0).unwrap();
        let family = Family::Square.build(1.0).unwrap();
        let scene = Scene::with_marker(family.as_ref(), 256, Ground::Grass, 2);
        let renderer = Renderer::new(cam, 2);
        let sensor = linear_quiet_sensor();
        let pose = fronto(2.0);
        let frame = |mode| {
            renderer.render_exposure(
                &scene,
                std::slice::from_ref(&pose),
                &sensor,
                3,
                &FrameExtras::default(),
                mode,
            )
        };
        let gray = renderer.render(&scene, &pose, &sensor, 3);
        let RenderedImage::Rgb(rgb) = frame(ColorMode::Rgb) else {
            panic!("an RGB frame");
        };
        let RenderedImage::Gray(mosaic) = frame(ColorMode::Bayer) else {
            panic!("a mosaic");
        };
        // The marker's white margin is neutral; the grass (corner) is green; BT.601 luminance
        // of the colour frame is the gray frame's (within rounding).
        let [r, g, b] = rgb.get(60, 20).unwrap();
        assert!(
            r.abs_diff(g) <= 1 && g.abs_diff(b) <= 1,
            "margin {r} {g} {b}"
        );
        let [r, g, b] = rgb.get(2, 2).unwrap();
        assert!(g > r && r > b, "grass {r} {g} {b}");
        let luma = crate::image::gray_from_rgb_bt601(&rgb.view());
        for (c, rr) in [(2, 2), (60, 20), (60, 45), (110, 80)] {
            let (l, v) = (luma.get(c, rr).unwrap(), gray.get(c, rr).unwrap());
            assert!(l.abs_diff(v) <= 2, "({c}, {rr}): luminance {l}, gray {v}");
        }
        // Each photosite of the mosaic is its own channel of the scene.
        for (c, rr) in [(2, 2), (3, 2), (2, 3), (3, 3)] {
            let k = bayer_channel(rr, c);
            let want = rgb.get(c, rr).unwrap()[k];
            let got = mosaic.get(c, rr).unwrap();
            assert!(
                want.abs_diff(got) <= 1,
                "({c}, {rr}) channel {k}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn a_ground_photo_is_tiled_at_its_scale() {
        // A 64 px photo of vertical stripes 8 px wide, at 1 cm per pixel: 16 cm stripes, tiles
        // of 64 cm.
        let photo = GrayImage::from_fn(64, 80, |c, _| if (c / 8) % 2 == 0 { 30 } else { 220 });
        let ground = GroundPhoto::new(&photo, 0.01);
        assert!((ground.tile_m() - 0.64).abs() < 1e-12);
        let at = |x: f32| ground.albedo(x, 0.3, 0.0);
        assert!(
            at(0.04) < 0.1 && at(0.12) > 0.5,
            "{} {}",
            at(0.04),
            at(0.12)
        );
        assert_eq!(at(0.04), at(0.04 + 0.64));
        assert_eq!(at(0.12), at(0.12 - 3.0 * 0.64));
        // Rendered from 3 m (f = 173 px: a stripe is 9 px), the ground shows the stripes.
        let cam = Camera::from_hfov(200, 150, 60.0).unwrap();
        let scene = Scene {
            marker: None,
            side_m: 1.0,
            ground: Ground::Grass,
            ground_seed: 0,
            decals: Vec::new(),
            ground_photo: Some(ground),
            points: Default::default(),
        };
        let img = Renderer::new(cam, 2).render(&scene, &fronto(3.0), &SensorParams::default(), 1);
        let row = img.view().row(75);
        let (lo, hi) = (row.iter().min().unwrap(), row.iter().max().unwrap());
        assert!(*lo < 80 && *hi > 180, "stripes {lo}..{hi}");
    }

    #[test]
    fn noise_matches_the_sensor_model() {
        // A flat grey field: the variance of the linear signal is shot + read noise.
        let cam = Camera::from_hfov(200, 200, 20.0).unwrap();
        let scene = Scene {
            marker: None,
            side_m: 1.0,
            ground: Ground::Concrete,
            ground_seed: 0,
            decals: Vec::new(),
            ground_photo: None,
            points: Default::default(),
        };
        let sensor = SensorParams {
            gamma: 1.0,
            vignetting: 0.0,
            full_well_e: 20000.0,
            read_noise_e: 10.0,
            ..Default::default()
        };
        // Ground seen from 1000 m: every octave averaged away, reflectance constant.
        let pose = fronto(1000.0);
        let img = Renderer::new(cam, 1).render(&scene, &pose, &sensor, 5);
        let vals: Vec<f64> = img.as_slice().iter().map(|&v| v as f64).collect();
        let n = vals.len() as f64;
        let mean = vals.iter().sum::<f64>() / n;
        let var = vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        let electrons = mean / 255.0 * sensor.full_well_e;
        let dn_per_e = 255.0 / sensor.full_well_e;
        let expected = (electrons + sensor.read_noise_e.powi(2)) * dn_per_e * dn_per_e + 1.0 / 12.0;
        assert!(
            (var / expected - 1.0).abs() < 0.1,
            "variance {var}, model {expected}"
        );
    }

    /// A frame of `scene` from `pose` through a 320×240, 60° camera (f = 277 px), as RGB.
    fn rgb_frame(scene: &Scene, pose: &MarkerToCamera, sensor: &SensorParams) -> RgbImage {
        let cam = Camera::from_hfov(320, 240, 60.0).unwrap();
        match Renderer::new(cam, 3).render_exposure(
            scene,
            std::slice::from_ref(pose),
            sensor,
            3,
            &FrameExtras::default(),
            ColorMode::Rgb,
        ) {
            RenderedImage::Rgb(rgb) => rgb,
            RenderedImage::Gray(_) => unreachable!("asked for RGB"),
        }
    }

    #[test]
    fn an_led_shines_by_its_own_light_conserved_centred_and_blooming() {
        // One LED of radius 1 cm at 2 m (1.4 px), not bright enough to saturate, over a
        // black board; the frame without it is the background.
        let cam = Camera::from_hfov(320, 240, 60.0).unwrap();
        let renderer = Renderer::new(cam.clone(), 3);
        let mut scene = Scene::with_points(PointPattern::IrLeds, Ground::Concrete, 1);
        let led = Led {
            position_m: [0.05, -0.03, 0.01],
            radius_m: 0.01,
            radiance: 0.5,
            colour: [1.0; 3],
        };
        scene.points.leds = vec![led];
        scene.points.bloom = Bloom {
            fraction: 0.2,
            sigma_px: 2.0,
        };
        let mut dark = scene.clone();
        dark.points.leds.clear();
        let pose = fronto(2.0);
        let expected = cam
            .project(&pose.apply(&Vector3::from(led.position_m)))
            .unwrap();
        let r_px = cam.fx() * led.radius_m / (2.0 - 0.01);
        let mut peaks = Vec::new();
        for illumination in [1.0, 0.005] {
            let sensor = SensorParams {
                illumination,
                ..linear_quiet_sensor()
            };
            let lit = renderer.render(&scene, &pose, &sensor, 1);
            let unlit = renderer.render(&dark, &pose, &sensor, 1);
            let (mut sum, mut mx, mut my) = (0.0, 0.0, 0.0);
            let mut at_radius = [0.0f64; 2];
            for r in 0..240 {
                for c in 0..320 {
                    let d = lit.get(c, r).unwrap() as f64 - unlit.get(c, r).unwrap() as f64;
                    sum += d;
                    mx += d * c as f64;
                    my += d * r as f64;
                    let dist = (c as f64 - expected.x).hypot(r as f64 - expected.y);
                    for (k, radius) in [3.0, 6.0].iter().enumerate() {
                        if (dist - radius).abs() < 0.5 {
                            at_radius[k] = at_radius[k].max(d);
                        }
                    }
                }
            }
            // Its light, radiance × image area, arrives whole (up to the halo's faint tail,
            // rounded away), where it projects, and the halo falls off with the distance.
            let energy = 255.0 * led.radiance * std::f64::consts::PI * r_px * r_px;
            assert!(
                (sum / energy - 1.0).abs() < 0.04,
                "{sum} DN, expected {energy}"
            );
            let centroid = Vector2::new(mx / sum, my / sum);
            assert!(
                (centroid - expected).norm() < 0.1,
                "centroid {centroid:?}, projection {expected:?}"
            );
            assert!(
                at_radius[0] >= 2.0 && at_radius[0] > at_radius[1],
                "halo {at_radius:?}"
            );
            let peak = lit.get(expected.x.round() as usize, expected.y.round() as usize);
            peaks.push(
                peak.unwrap() as i32
                    - unlit
                        .get(expected.x.round() as usize, expected.y.round() as usize)
                        .unwrap() as i32,
            );
        }
        // The same light by day and by night (up to the rounding of what lies under it).
        assert!((peaks[0] - peaks[1]).abs() <= 1, "{peaks:?}");
    }

    #[test]
    fn ir_leds_saturate_and_bloom_in_the_night() {
        let cam = Camera::from_hfov(640, 480, 75.0).unwrap();
        let scene = Scene::with_points(PointPattern::IrLeds, Ground::Grass, 2);
        let pose = fronto(3.0);
        let night = SensorParams {
            illumination: 0.005,
            exposure: 4.0,
            ..SensorParams::default()
        };
        let img = Renderer::new(cam.clone(), 3).render(&scene, &pose, &night, 4);
        let sigma = scene.points.bloom.sigma_px;
        for p in PointPattern::IrLeds.keypoints_m() {
            let uv = cam.project(&pose.apply(&Vector3::from(p))).unwrap();
            let at = |dx: f64| img.get((uv.x + dx).round() as usize, uv.y.round() as usize);
            assert_eq!(at(0.0), Some(255), "the LED at {uv:?} saturates");
            // The halo two spreads out stands above the dark board eight spreads out.
            let (halo, board) = (at(2.0 * sigma).unwrap(), at(8.0 * sigma).unwrap());
            assert!(
                halo as i32 > board as i32 + 20,
                "halo {halo}, board {board}"
            );
            assert!(board < 40, "board {board}");
        }
    }

    #[test]
    fn balls_are_orange_lit_from_above_and_hide_what_is_behind_them() {
        let scene = Scene::with_points(PointPattern::Balls, Ground::Grass, 3);
        let cam = Camera::from_hfov(320, 240, 60.0).unwrap();
        let sensor = linear_quiet_sensor();
        for (pose, oblique) in [(fronto(1.5), false), (look(1.0, 0.0, 1.2), true)] {
            let rgb = rgb_frame(&scene, &pose, &sensor);
            for (b, key) in scene
                .points
                .balls
                .iter()
                .zip(PointPattern::Balls.keypoints_m())
            {
                let centre = pose.apply(&Vector3::from(key));
                let uv = cam.project(&centre).unwrap();
                let px = rgb
                    .get(uv.x.round() as usize, uv.y.round() as usize)
                    .unwrap();
                let [r, g, bl] = px.map(|v| v as f64);
                assert!(r > g && g > bl, "{px:?} at {uv:?}");
                let want = b.albedo[0] / b.albedo[1];
                assert!((r / g / want - 1.0).abs() < 0.08, "{px:?}: r/g {}", r / g);
                // Orange pixels cover the sphere's silhouette (a disc of angular radius
                // asin(r / distance)).
                let radius_px = cam.fx() * (b.radius_m / centre.norm()).asin().tan();
                let win = (2.0 * radius_px).ceil() as i64 + 2;
                let mut orange = 0;
                for dr in -win..=win {
                    for dc in -win..=win {
                        let (c, r) = (uv.x.round() as i64 + dc, uv.y.round() as i64 + dr);
                        if let Some([r, g, b]) = rgb.get(c as usize, r as usize) {
                            orange += (r as i32 > 2 * g as i32 && g > b && r > 30) as usize;
                        }
                    }
                }
                let area = std::f64::consts::PI * radius_px * radius_px;
                assert!(
                    (orange as f64 / area - 1.0).abs() < 0.25,
                    "{orange} orange pixels, silhouette {area:.1} (oblique {oblique})"
                );
                if !oblique {
                    // Seen from above its top faces the light: brighter than its rim.
                    let rim = rgb
                        .get(
                            (uv.x + 0.75 * radius_px).round() as usize,
                            uv.y.round() as usize,
                        )
                        .unwrap();
                    assert!(px[0] > rim[0], "top {px:?}, rim {rim:?}");
                }
            }
        }
    }

    #[test]
    fn a_ball_in_the_sun_casts_its_shadow() {
        // A 10 cm ball on white paper, the sun 45° toward +x: the shadow falls toward −x.
        let mut scene = Scene::with_points(PointPattern::Dots, Ground::Concrete, 1);
        scene.points.dots.clear();
        scene.points.balls = vec![Ball {
            center_m: (0.0, 0.0),
            radius_m: 0.05,
            albedo: [0.8, 0.8, 0.8],
        }];
        let extras = FrameExtras {
            sun: Some(Sun {
                slope: (1.0, 0.0),
                shadow_light: 0.3,
            }),
            ..Default::default()
        };
        let cam = Camera::from_hfov(320, 240, 60.0).unwrap();
        let pose = fronto(1.5);
        let img = Renderer::new(cam.clone(), 3).render_with(
            &scene,
            &pose,
            &linear_quiet_sensor(),
            1,
            &extras,
        );
        let at = |x: f64| {
            let uv = cam
                .project(&pose.apply(&Vector3::new(x, 0.0, 0.0)))
                .unwrap();
            img.get(uv.x.round() as usize, uv.y.round() as usize)
                .unwrap()
        };
        // The ball's centre shadows the ground 5 cm beyond its rim toward −x; +x is lit.
        let (shadow, lit) = (at(-0.1), at(0.1));
        assert!(
            (shadow as f64) < 0.5 * lit as f64,
            "shadow {shadow}, lit {lit}"
        );
    }

    #[test]
    fn dots_have_their_colours_and_their_luminance_in_gray() {
        let scene = Scene::with_points(PointPattern::Dots, Ground::Grass, 1);
        let cam = Camera::from_hfov(320, 240, 60.0).unwrap();
        let pose = fronto(1.0);
        let sensor = linear_quiet_sensor();
        let rgb = rgb_frame(&scene, &pose, &sensor);
        let gray = Renderer::new(cam.clone(), 3).render(&scene, &pose, &sensor, 3);
        for (d, key) in scene
            .points
            .dots
            .iter()
            .zip(PointPattern::Dots.keypoints_m())
        {
            let uv = cam.project(&pose.apply(&Vector3::from(key))).unwrap();
            let (c, r) = (uv.x.round() as usize, uv.y.round() as usize);
            let px = rgb.get(c, r).unwrap();
            for k in 0..3 {
                let want = 255.0 * d.albedo[k];
                assert!(
                    (px[k] as f64 - want).abs() <= 1.5,
                    "{px:?} vs {:?}",
                    d.albedo
                );
            }
            let lum = 255.0 * points::luminance(d.albedo);
            let g = gray.get(c, r).unwrap() as f64;
            assert!((g - lum).abs() <= 1.0, "gray {g}, luminance {lum}");
        }
        // Around the dots: white paper, neutral.
        let uv = cam.project(&pose.apply(&Vector3::zeros())).unwrap();
        let paper = rgb.get(uv.x as usize, uv.y as usize).unwrap();
        assert!(
            paper[0] == paper[1] && paper[1] == paper[2] && paper[0] > 150,
            "{paper:?}"
        );
    }
}
