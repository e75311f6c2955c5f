//! The rasteriser: [`Renderer`] casts each pixel's sub-pixel rays through the camera (its
//! ray table), finds what they hit on the ground plane, and hands the rows to the shading and
//! the sensor; rows are rendered in parallel, each with its own noise stream. Takes a
//! [`Scene`] and the poses of one exposure; gives a [`RenderedImage`].

use super::*;

/// Renders frames for one camera.
pub struct Renderer {
    pub(super) camera: Camera,
    pub(super) supersample: usize,
    /// Undistorted normalised ray (x, y) of every sub-pixel sample, row-major by pixel then
    /// sample; empty for a distortion-free camera, whose rays come from `columns` and `rows`.
    pub(super) rays: Vec<[f32; 2]>,
    /// Undistorted ray of every pixel's centre; NaN where the lens model fails at the centre or
    /// at one of the pixel's sub-samples. Empty for a distortion-free camera.
    pub(super) centres: Vec<[f32; 2]>,
    /// Distortion-free camera: the normalised x of each column's S sub-sample columns, then of
    /// the column's centre.
    pub(super) columns: PinholeAxis,
    /// The same for the rows' y.
    pub(super) rows: PinholeAxis,
}

/// Normalised coordinates along one image axis of a distortion-free camera.
#[derive(Default)]
pub(super) struct PinholeAxis {
    /// S values per pixel: its sub-samples.
    pub(super) samples: Vec<f32>,
    /// One per pixel: its centre.
    pub(super) centres: Vec<f32>,
}

impl PinholeAxis {
    pub(super) fn new(pixels: usize, s: usize, principal: f64, inverse_focal: f64) -> Self {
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
    pub(super) fn defocus(&self, reflectance: &mut [f64], pose: &MarkerToCamera, d: &Defocus) {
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
    pub(super) fn reflectance_row<'s>(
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
    pub(super) fn shade_row(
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
pub(super) struct RowKinds {
    /// Balls or dots: colour beyond the ground's tint.
    pub(super) coloured: bool,
    /// LEDs: light of their own.
    pub(super) emitting: bool,
}

/// One row of light. Per pixel: [all, ground] — the mean reflectance and the part of it
/// that comes from the plain ground (for colour, where the ground is tinted); the coloured
/// surfaces' part per channel (what each channel has above or below the gray value); and
/// the light emitted toward the camera, [gray, its part per channel], in units of white
/// paper in daylight (so independent of the scene's illumination). The last two are empty
/// when the scene has no coloured points or no LEDs.
#[derive(Clone, Debug, Default)]
pub(super) struct RowLight {
    pub(super) parts: Vec<[f64; 2]>,
    pub(super) chroma: Vec<[f64; 3]>,
    pub(super) emitted: Vec<[f64; 4]>,
}

impl RowLight {
    pub(super) fn reset(&mut self, w: usize, kinds: RowKinds) {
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

    pub(super) fn add(&mut self, other: &RowLight) {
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

    pub(super) fn divide(&mut self, k: f64) {
        self.parts
            .iter_mut()
            .for_each(|v| *v = [v[0] / k, v[1] / k]);
        self.chroma.iter_mut().for_each(|v| *v = v.map(|x| x / k));
        self.emitted.iter_mut().for_each(|v| *v = v.map(|x| x / k));
    }

    /// Reflected light of pixel `c` in channel `k` (`None`: gray), the ground tinted by
    /// `tint` (exactly the gray value for a neutral tint).
    #[inline]
    pub(super) fn reflected(&self, c: usize, k: Option<usize>, tint: &[f64; 3]) -> f64 {
        let p = self.parts[c];
        match k {
            None => p[0],
            Some(k) => p[0] + p[1] * (tint[k] - 1.0) + self.chroma.get(c).map_or(0.0, |ch| ch[k]),
        }
    }

    /// Emitted light of pixel `c` in channel `k` (`None`: gray).
    #[inline]
    pub(super) fn emitted(&self, c: usize, k: Option<usize>) -> f64 {
        self.emitted
            .get(c)
            .map_or(0.0, |e| e[0] + k.map_or(0.0, |k| e[1 + k]))
    }
}

/// Per-thread buffers of a row being rendered.
#[derive(Default)]
pub(super) struct RowScratch {
    /// The row over the exposure.
    pub(super) sum: RowLight,
    /// One sub-frame's row.
    pub(super) line: RowLight,
    /// One exposed channel (RGB output).
    pub(super) bytes: Vec<u8>,
    pub(super) cache: LatticeCache,
}

/// Reflectance-equivalent brightness of rays that miss the ground.
pub(super) const SKY_ALBEDO: f32 = 0.8;

/// Offset of sub-sample k of an S×S grid from the pixel centre, in pixels.
pub(super) fn sub_offset(k: usize, s: usize) -> (f64, f64) {
    let (i, j) = (k % s, k / s);
    (
        (i as f64 + 0.5) / s as f64 - 0.5,
        (j as f64 + 0.5) / s as f64 - 0.5,
    )
}
