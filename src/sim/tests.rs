//! The renderer's unit tests.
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

#[test]
fn the_tethered_hover_stays_between_one_and_three_metres_and_its_gyro_drifts_a_degree_a_minute() {
    use super::scenario::{GYRO_YAW_BIAS_DEG_PER_S, GYRO_YAW_WALK_DEG_PER_SQRT_S};
    let camera = Camera::from_hfov(640, 480, 60.0).unwrap();
    // Ten minutes at 2 fps, four seeds.
    let mut ends = Vec::new();
    for seed in 1..=4 {
        let s =
            Scenario::new(ScenarioName::TetheredHover, camera.clone(), 1200, 2.0, seed).unwrap();
        let heights: Vec<f64> = s.poses.iter().map(|p| p.camera_position_m().z).collect();
        let (lo, hi) = heights
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &h| (a.min(h), b.max(h)));
        assert!(
            lo > 0.95 && lo < 1.15 && hi > 2.85 && hi < 3.05,
            "{lo}..{hi}"
        );
        // Sway within a few centimetres.
        assert!(s
            .poses
            .iter()
            .all(|p| p.camera_position_m().xy().norm() < 0.06));
        assert_eq!(s.gyro_yaw_drift.len(), 1200);
        assert_eq!(s.gyro_yaw_drift[0], 0.0);
        ends.push(s.gyro_yaw_drift[1199].to_degrees());
    }
    // The bias's 10° by the end, the walk's spread about it (σ 0.03°·√600 ≈ 0.7°).
    let bias_end = GYRO_YAW_BIAS_DEG_PER_S * 599.5;
    let walk = GYRO_YAW_WALK_DEG_PER_SQRT_S * 600f64.sqrt();
    for e in &ends {
        assert!((e - bias_end).abs() < 4.0 * walk, "{ends:?}");
    }
    assert!(
        ends.windows(2).any(|w| w[0] != w[1]),
        "the walk is random: {ends:?}"
    );
    // Other scenarios report the true yaw.
    let s = Scenario::new(ScenarioName::HoverMoving, camera, 4, 15.0, 1).unwrap();
    assert!(s.gyro_yaw_drift.is_empty());
}
