//! The renderer with ground truth (`touchdown sim`).
//!
//! For each output pixel, an S×S grid of sub-pixel rays (S = [`Renderer::supersample`], 3 by
//! default) is unprojected through the camera model (distortion included, from a precomputed ray
//! table), intersected with the ground plane Z = 0 of the marker frame, and shaded: inside the
//! marker square by the family's printed texture (mip-mapped, the level chosen from the sample's
//! footprint on the ground so it neither aliases far away nor blurs close up), elsewhere by a
//! band-limited procedural ground. The mean reflectance is lit, vignetted, turned into electrons
//! with Poisson shot noise and Gaussian read noise, gamma-encoded and quantised to 8 bits.
//!
//! Rows are rendered in parallel (rayon); each row has its own noise stream derived from the
//! frame seed, so the output does not depend on the number of threads.

pub mod scenario;
pub mod texture;

use nalgebra::{Vector2, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::detector::center_and_direction;
use crate::geometry::{Camera, Distortion, MarkerToCamera};
use crate::image::GrayImage;
use crate::markers::MarkerFamily;
use crate::random::SplitMix64;
pub use scenario::{CameraPreset, Scenario, ScenarioName, SimError};
pub use texture::{Ground, MipMap};

/// Sensor and light model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorParams {
    /// Scene illumination relative to daylight (1.0 day, ~0.1 dusk, ~0.005 night at 5 lx).
    pub illumination: f64,
    /// Exposure multiplier (auto-exposure would raise it at dusk).
    pub exposure: f64,
    /// Electrons collected from white paper at illumination 1, exposure 1.
    pub full_well_e: f64,
    /// Read noise, electrons RMS.
    pub read_noise_e: f64,
    /// Display gamma of the 8-bit output.
    pub gamma: f64,
    /// Brightness lost at the image corners (0 = none, 0.3 = corners at 70%).
    pub vignetting: f64,
    /// Uneven light across the view (a lamp or the low sun to one side): the light changes by
    /// this fraction from the image centre to its right edge (x) and bottom edge (y), clamped at
    /// 5% of the level. (0, 0) = even light.
    #[serde(default)]
    pub light_gradient: (f64, f64),
}

impl Default for SensorParams {
    fn default() -> Self {
        Self {
            illumination: 1.0,
            exposure: 1.0,
            full_well_e: 9000.0,
            read_noise_e: 6.0,
            gamma: 2.2,
            vignetting: 0.25,
            light_gradient: (0.0, 0.0),
        }
    }
}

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
        family: &dyn MarkerFamily,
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
    /// sample; empty for a distortion-free camera, whose rays are computed directly.
    rays: Vec<[f32; 2]>,
}

impl Renderer {
    /// A renderer with S×S supersampling (1 ≤ S ≤ [`MAX_SUPERSAMPLE`]; clamped).
    pub fn new(camera: Camera, supersample: usize) -> Self {
        let s = supersample.clamp(1, MAX_SUPERSAMPLE);
        let rays = if matches!(camera.distortion(), Distortion::None) {
            Vec::new()
        } else {
            let (w, h) = (camera.width(), camera.height());
            let mut rays = vec![[f32::NAN; 2]; w * h * s * s];
            rays.par_chunks_mut(w * s * s)
                .enumerate()
                .for_each(|(row, chunk)| {
                    for col in 0..w {
                        for k in 0..s * s {
                            let (du, dv) = sub_offset(k, s);
                            let uv = Vector2::new(col as f64 + du, row as f64 + dv);
                            if let Some(n) = camera.normalized_from_pixel(uv) {
                                chunk[col * s * s + k] = [n.x as f32, n.y as f32];
                            }
                        }
                    }
                });
            rays
        };
        Self {
            camera,
            supersample: s,
            rays,
        }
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
        let reflectance = self.reflectance(scene, pose, extras);
        self.expose(&reflectance, sensor, seed)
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
        let (w, h) = (self.camera.width(), self.camera.height());
        let mut sum = vec![0.0f64; w * h];
        for pose in exposure_poses {
            for (acc, r) in sum.iter_mut().zip(self.reflectance(scene, pose, extras)) {
                *acc += r;
            }
        }
        let k = exposure_poses.len().max(1) as f64;
        sum.iter_mut().for_each(|v| *v /= k);
        self.expose(&sum, sensor, seed)
    }

    /// Light, vignetting, shot and read noise, gamma and 8-bit quantisation of a reflectance
    /// image (row-major, one value per pixel).
    fn expose(&self, reflectance: &[f64], sensor: &SensorParams, seed: u64) -> GrayImage {
        let (w, h) = (self.camera.width(), self.camera.height());
        let mut out = GrayImage::new(w, h);
        let (cx, cy) = (self.camera.cx(), self.camera.cy());
        let diag2 = (cx * cx + cy * cy).max(1.0);
        let gain = sensor.illumination * sensor.exposure * sensor.full_well_e;
        out.as_mut_slice()
            .par_chunks_mut(w)
            .zip(reflectance.par_chunks(w))
            .enumerate()
            .for_each(|(row, (line, refl))| {
                let mut rng =
                    SplitMix64::new(seed ^ (row as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
                for (col, (px, &reflectance)) in line.iter_mut().zip(refl).enumerate() {
                    let (du, dv) = (col as f64 - cx, row as f64 - cy);
                    let vig = 1.0 - sensor.vignetting * (du * du + dv * dv) / diag2;
                    let (gx, gy) = sensor.light_gradient;
                    let light = if gx == 0.0 && gy == 0.0 {
                        1.0
                    } else {
                        (1.0 + gx * du / cx.max(1.0) + gy * dv / cy.max(1.0)).max(0.05)
                    };
                    let electrons = reflectance * vig * light * gain;
                    let noisy = rng.poisson(electrons) + rng.gaussian() * sensor.read_noise_e;
                    let linear = (noisy / sensor.full_well_e).clamp(0.0, 1.0);
                    *px = (255.0 * linear.powf(1.0 / sensor.gamma)).round() as u8;
                }
            });
        out
    }

    /// The scene's reflectance seen from `pose`, averaged over each pixel's sub-samples.
    fn reflectance(&self, scene: &Scene, pose: &MarkerToCamera, extras: &FrameExtras) -> Vec<f64> {
        let (w, h) = (self.camera.width(), self.camera.height());
        let mut out = vec![0.0f64; w * h];
        let s = self.supersample;
        let cam = &self.camera;
        let marker_from_camera = pose.rotation.inverse();
        let origin = pose.camera_position_m();
        let r = marker_from_camera.matrix().map(|v| v as f32);
        let o = origin.map(|v| v as f32);
        let half = (scene.side_m / 2.0) as f32;
        let inv_side = 1.0 / scene.side_m as f32;
        // Angular size of one sub-sample, radians (pixel pitch / focal length / S).
        let pixel_angle = (1.0 / (cam.fx().min(cam.fy()) * s as f64)) as f32;
        let (cx, cy) = (cam.cx(), cam.cy());
        let (ifx, ify) = (1.0 / cam.fx(), 1.0 / cam.fy());
        let (gdx, gdy, gyaw) = extras.marker_on_ground;
        let (gs, gc) = (gyaw.sin() as f32, gyaw.cos() as f32);
        let (gdx, gdy) = (gdx as f32, gdy as f32);
        let moved = extras.marker_on_ground != (0.0, 0.0, 0.0);
        // Ground texture coordinates of marker-frame point (x, y).
        let ground_at = |x: f32, y: f32| {
            if moved {
                (gc * x - gs * y + gdx, gs * x + gc * y + gdy)
            } else {
                (x, y)
            }
        };
        let occluders: Vec<Occluder> = extras
            .occluders
            .iter()
            .filter(|o| o.height_m > 0.0 && o.height_m < origin.z)
            .copied()
            .collect();
        // Shadows: a ground point (x, y) is shaded when the ray toward the sun meets a board,
        // i.e. when (x, y) + h·slope is on it. Each shadow's centre and radius on the ground
        // let pixels far from every shadow edge keep the fast path.
        let shadow_casters: Vec<(Occluder, (f32, f32), f32)> = match extras.sun {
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
        let shaded = |x: f32, y: f32| {
            shadow_casters.iter().any(|(o, _, _)| {
                o.covers(
                    x as f64 + o.height_m * sun_slope.0,
                    y as f64 + o.height_m * sun_slope.1,
                )
            })
        };
        out.par_chunks_mut(w).enumerate().for_each(|(row, line)| {
            // What each of one pixel's sub-samples sees.
            let mut hits = [Hit::Outside; MAX_SUPERSAMPLE * MAX_SUPERSAMPLE];
            for (col, px) in line.iter_mut().enumerate() {
                let mut n = 0u32;
                let mut near_marker = false;
                for (k, hit) in hits.iter_mut().enumerate().take(s * s) {
                    *hit = Hit::Outside;
                    let [x, y] = if self.rays.is_empty() {
                        let (du, dv) = sub_offset(k, s);
                        [
                            ((col as f64 + du - cx) * ifx) as f32,
                            ((row as f64 + dv - cy) * ify) as f32,
                        ]
                    } else {
                        self.rays[(row * w + col) * s * s + k]
                    };
                    if x.is_nan() {
                        continue;
                    }
                    n += 1;
                    *hit = Hit::Sky;
                    // Ray direction in marker coordinates.
                    let d = [
                        r[(0, 0)] * x + r[(0, 1)] * y + r[(0, 2)],
                        r[(1, 0)] * x + r[(1, 1)] * y + r[(1, 2)],
                        r[(2, 0)] * x + r[(2, 1)] * y + r[(2, 2)],
                    ];
                    if d[2] >= -1e-6 {
                        continue;
                    }
                    // The nearest occluder the ray crosses, if any.
                    let mut occluded = None;
                    for oc in &occluders {
                        let l = (oc.height_m as f32 - o[2]) / d[2];
                        let (px_, py_) = (o[0] + l * d[0], o[1] + l * d[1]);
                        if l > 0.0 && oc.covers(px_ as f64, py_ as f64) {
                            let best: Option<(f32, f32)> = occluded;
                            if best.is_none_or(|(bl, _)| l < bl) {
                                occluded = Some((l, oc.albedo as f32));
                            }
                        }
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
                    let footprint = lambda * len * pixel_angle / cos_incidence.max(0.05);
                    let reach = half + s as f32 * footprint;
                    near_marker |= scene.marker.is_some() && gx.abs() <= reach && gy.abs() <= reach;
                    if !near_marker && !shadow_casters.is_empty() {
                        // Near a shadow: every sub-sample gets its own light.
                        near_marker = shadow_casters.iter().any(|(_, c, r)| {
                            let reach = r + s as f32 * footprint;
                            (gx - c.0).abs() <= reach && (gy - c.1).abs() <= reach
                        });
                    }
                    if !near_marker && !scene.decals.is_empty() {
                        let (tx, ty) = ground_at(gx, gy);
                        near_marker = scene.decals.iter().any(|d| {
                            let r = 0.75 * d.side_m as f32 + s as f32 * footprint;
                            (tx - d.center_m.0 as f32).abs() <= r
                                && (ty - d.center_m.1 as f32).abs() <= r
                        });
                    }
                    *hit = Hit::Ground(gx, gy, footprint);
                }
                let samples = &hits[..s * s];
                let all_ground = samples.iter().all(|h| matches!(h, Hit::Ground(..)));
                let acc = if !near_marker && all_ground {
                    // Plain ground: one band-limited lookup over the whole pixel's footprint.
                    let (mut mx, mut my, mut fp) = (0.0f32, 0.0f32, 0.0f32);
                    for hit in samples {
                        if let Hit::Ground(gx, gy, f) = *hit {
                            mx += gx;
                            my += gy;
                            fp = fp.max(f);
                        }
                    }
                    let k = (s * s) as f32;
                    let (tx, ty) = ground_at(mx / k, my / k);
                    k * scene
                        .ground
                        .albedo(tx, ty, fp * s as f32, scene.ground_seed)
                } else {
                    let mut acc = 0.0f32;
                    for hit in samples {
                        acc += match *hit {
                            Hit::Outside => 0.0,
                            Hit::Sky => SKY_ALBEDO,
                            Hit::Flat(albedo) => albedo,
                            Hit::Ground(gx, gy, footprint) => {
                                let inside = gx.abs() <= half && gy.abs() <= half;
                                let light = if !shadow_casters.is_empty() && shaded(gx, gy) {
                                    shadow_light
                                } else {
                                    1.0
                                };
                                light
                                    * match (&scene.marker, inside) {
                                        (Some(mip), true) => mip.sample(
                                            (gx + half) * inv_side,
                                            (half - gy) * inv_side,
                                            footprint * inv_side,
                                        ),
                                        _ => {
                                            let (tx, ty) = ground_at(gx, gy);
                                            let decal = scene.decals.iter().find_map(|d| {
                                                d.uv(tx, ty).map(|(u, v)| {
                                                    d.texture.sample(
                                                        u,
                                                        v,
                                                        footprint / d.side_m as f32,
                                                    )
                                                })
                                            });
                                            decal.unwrap_or_else(|| {
                                                scene.ground.albedo(
                                                    tx,
                                                    ty,
                                                    footprint,
                                                    scene.ground_seed,
                                                )
                                            })
                                        }
                                    }
                            }
                        };
                    }
                    acc
                };
                *px = if n > 0 { acc as f64 / n as f64 } else { 0.0 };
            }
        });
        out
    }
}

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

    #[test]
    fn motion_blur_averages_the_exposure_and_widens_moving_edges() {
        let cam = Camera::from_hfov(200, 150, 60.0).unwrap();
        let family = Family::Square.build(1.0).unwrap();
        let scene = Scene::with_marker(family.as_ref(), 512, Ground::Concrete, 1);
        let renderer = Renderer::new(cam.clone(), 2);
        let sensor = SensorParams {
            read_noise_e: 0.0,
            full_well_e: 1e9,
            ..SensorParams::default()
        };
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
        let sensor = SensorParams {
            read_noise_e: 0.0,
            full_well_e: 1e9,
            vignetting: 0.0,
            gamma: 1.0,
            ..Default::default()
        };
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
        };
        let even = SensorParams {
            read_noise_e: 0.0,
            full_well_e: 1e9,
            vignetting: 0.0,
            gamma: 1.0,
            ..SensorParams::default()
        };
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
    fn noise_matches_the_sensor_model() {
        // A flat grey field: the variance of the linear signal is shot + read noise.
        let cam = Camera::from_hfov(200, 200, 20.0).unwrap();
        let scene = Scene {
            marker: None,
            side_m: 1.0,
            ground: Ground::Concrete,
            ground_seed: 0,
            decals: Vec::new(),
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
}
