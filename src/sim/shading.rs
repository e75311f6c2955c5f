//! What a ray sees: the marker's print, the ground (procedural or a photograph), decals,
//! occluding boards and their shadows, and the point patterns (LEDs with their bloom, shaded
//! balls, dots), as reflectance and colour per sub-sample ([`Shading`]).

use super::*;

/// One frame's view of the scene: the pose, what lies on the ground and what hangs above it.
pub(super) struct Shading<'a> {
    pub(super) scene: &'a Scene,
    /// Marker-from-camera rotation.
    pub(super) r: [[f32; 3]; 3],
    /// Camera centre, marker frame.
    pub(super) o: [f32; 3],
    /// Half the marker's side, metres, and the inverse side.
    pub(super) half: f32,
    pub(super) inv_side: f32,
    /// Angular size of one pixel and of one sub-sample, radians.
    pub(super) pixel_angle: f32,
    pub(super) sample_angle: f32,
    pub(super) s: usize,
    /// Marker frame → ground texture: (sin, cos) of the rotation and the offset; `None` when
    /// the marker lies at the ground's origin.
    pub(super) on_ground: Option<(f32, f32, f32, f32)>,
    /// Boards between the camera and the ground.
    pub(super) occluders: Vec<Occluder>,
    /// Boards that cast a shadow, with the shadow's centre on the ground and a radius.
    pub(super) shadow_casters: Vec<(Occluder, (f32, f32), f32)>,
    pub(super) sun_slope: (f64, f64),
    pub(super) shadow_light: f32,
    /// The point pattern's balls and dots, and its LEDs as seen in this frame.
    pub(super) balls: Vec<BallShade>,
    pub(super) dots: Vec<DotShade>,
    pub(super) leds: Vec<LedImage>,
    /// Toward the light that shades the balls (the sun, else the sky straight above), and
    /// the share of light they get on their dark side.
    pub(super) light_dir: [f32; 3],
    pub(super) ambient: f32,
}

/// A ball as the renderer uses it: its centre (z = its radius), the radius and its square,
/// its gray reflectance and colour factors (luminance 1).
pub(super) struct BallShade {
    pub(super) c: [f32; 3],
    pub(super) r: f32,
    pub(super) r2: f32,
    pub(super) gray: f32,
    pub(super) factors: [f32; 3],
    /// Where its shadow falls on the ground (the centre's shadow) and a radius holding it.
    pub(super) shadow: (f32, f32, f32),
}

impl BallShade {
    /// The ray parameter where the ray o + t·d first meets the ball, if it does.
    #[inline]
    pub(super) fn hit(&self, o: [f32; 3], d: [f32; 3]) -> Option<f32> {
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
    pub(super) fn near_ray(&self, o: [f32; 3], d: [f32; 3], spread: f32) -> bool {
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
pub(super) struct DotShade {
    pub(super) c: (f32, f32),
    pub(super) r: f32,
    pub(super) r2: f32,
    pub(super) gray: f32,
    pub(super) factors: [f32; 3],
}

/// An LED as it images in this frame: centre (pixels), radius of its disc (pixels), the
/// light its core puts on a fully covered pixel and its halo's peak, the halo's spread, the
/// pixel window it touches and its colour factors.
pub(super) struct LedImage {
    pub(super) u: f64,
    pub(super) v: f64,
    pub(super) r_px: f64,
    pub(super) core: f64,
    pub(super) halo: f64,
    pub(super) sigma_px: f64,
    pub(super) cols: (usize, usize),
    pub(super) rows: (usize, usize),
    pub(super) factors: [f64; 3],
    /// Too small for the coverage grid to see: its core is splatted bilinearly.
    pub(super) splat: bool,
}

/// Side of the grid an LED's core coverage is sampled on, per pixel.
pub(super) const LED_GRID: usize = 8;

/// Where a pixel's footprint is relative to a board.
pub(super) enum Cover {
    Inside,
    Outside,
    Edge,
}

impl<'a> Shading<'a> {
    pub(super) fn new(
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
    pub(super) fn emit_row(&self, row: usize, emitted: &mut [[f64; 4]]) {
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
    pub(super) fn ground_at(&self, x: f32, y: f32) -> (f32, f32) {
        match self.on_ground {
            Some((s, c, dx, dy)) => (c * x - s * y + dx, s * x + c * y + dy),
            None => (x, y),
        }
    }

    /// Direction in marker coordinates of the ray through normalised image point (x, y).
    #[inline]
    pub(super) fn direction(&self, [x, y]: [f32; 2]) -> [f32; 3] {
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
    pub(super) fn ground_albedo(
        &self,
        x: f32,
        y: f32,
        footprint: f32,
        cache: &mut LatticeCache,
    ) -> f32 {
        match &self.scene.ground_photo {
            Some(photo) => photo.albedo(x, y, footprint),
            None => self
                .scene
                .ground
                .albedo_cached(x, y, footprint, self.scene.ground_seed, cache),
        }
    }

    pub(super) fn shaded(&self, x: f32, y: f32) -> bool {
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
    pub(super) fn near_detail(&self, x: f32, y: f32, margin: f32) -> bool {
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
        let photo = self.scene.ground_photo.as_ref();
        if self.scene.decals.is_empty() && photo.is_none() {
            return false;
        }
        let (tx, ty) = self.ground_at(x, y);
        if photo.is_some_and(|p| p.near_seam(tx, ty, margin)) {
            return true;
        }
        self.scene.decals.iter().any(|d| {
            let r = 0.75 * d.side_m as f32 + margin;
            (tx - d.center_m.0 as f32).abs() <= r && (ty - d.center_m.1 as f32).abs() <= r
        })
    }

    /// The reflectance of a whole pixel from its centre ray, when every sub-sample would see
    /// the same surface (one board, or plain ground); `None` when the pixel needs its
    /// sub-samples.
    #[inline]
    pub(super) fn whole_pixel(
        &self,
        centre: [f32; 2],
        cache: &mut LatticeCache,
    ) -> Option<(f32, bool)> {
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
    pub(super) fn samples(
        &self,
        rays: &[[f32; 2]],
        cache: &mut LatticeCache,
    ) -> ([f64; 2], [f64; 3]) {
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
    pub(super) fn sample(&self, hit: Hit, cache: &mut LatticeCache) -> (f32, Surface) {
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
pub(super) fn disc_coverage(du: f64, dv: f64, r: f64, grid: usize) -> f64 {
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
pub(super) fn led_image(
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
pub(super) fn cover(oc: &Occluder, at: (f32, f32), margin: f32) -> Cover {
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
pub(super) enum Surface {
    Ground,
    Neutral,
    Coloured([f32; 3]),
}

/// Share of light a ball gets on its dark side under an overcast sky.
pub(super) const BALL_SKY_AMBIENT: f32 = 0.35;

/// What one sub-pixel ray sees.
#[derive(Clone, Copy, Debug)]
pub(super) enum Hit {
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
