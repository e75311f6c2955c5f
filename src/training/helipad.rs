//! Training and test samples for the helipad's validator ([`crate::markers::helipad::cnn`]) and
//! its component classifier, rendered by `touchdown sim`'s
//! renderer: regions of interest as the detector cuts them, preprocessed as the detector
//! preprocesses them (by day or night from their brightness), 56×56.
//!
//! Positives: the pad from 1 to 4 m on a 160×160 camera (so that it spans 30 to 120 px, the
//! sizes it has from 10 m down to 1 m on a 1280×720 frame), tilted up to 50°, any yaw, by day,
//! at dusk and at night (5 lx), on the four grounds, sometimes blurred by motion, sometimes
//! partly covered by a board; the region is the projected ring's box, jittered in position and
//! scale as the detector's homography would. Negatives, the ones a shape test can let through:
//! rings without the letter, letters without the ring, a ring around another letter or a cross,
//! discs, checkers, the pad cut in half or seen mostly outside the region, and bare ground.
//! Every sample is determined by its seed; sets are rendered in parallel.

use nalgebra::Vector3;
use rayon::prelude::*;
use std::sync::Arc;

use crate::geometry::{Camera, MarkerToCamera};
use crate::image::GrayImage;
use crate::imgproc::contours::polygon_area;
use crate::markers::helipad::ann::{component_patch, PATCH};
use crate::markers::helipad::cnn::{roi_input, INPUT};
use crate::markers::helipad::{
    bbox, binarise, choose_light, preprocess, threshold_window_px, HelipadDimensions,
    HelipadMarker, HelipadParams, BACKGROUND_GRAY,
};
use crate::markers::{MarkerFamily, Scratch};
use crate::random::SplitMix64;
use crate::sim::{Decal, FrameExtras, Ground, MipMap, Occluder, Renderer, Scene, SensorParams};

/// One sample: the network's input and its label.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// 56×56 values in [0, 1], row-major.
    pub input: Vec<f32>,
    /// True for the pad.
    pub marker: bool,
}

/// Side of the sample camera, pixels.
const CAMERA_PX: usize = 160;

/// What a sample shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Pad,
    Ring,
    Letter,
    RingCross,
    Disc,
    Checker,
    HalfPad,
    OffCentre,
    Ground,
}

const NEGATIVES: [Kind; 8] = [
    Kind::Ring,
    Kind::Letter,
    Kind::RingCross,
    Kind::Disc,
    Kind::Checker,
    Kind::HalfPad,
    Kind::OffCentre,
    Kind::Ground,
];

/// Renders `count` samples (half positives) from `seed`, in parallel.
pub fn render_samples(count: usize, seed: u64) -> Vec<Sample> {
    (0..count)
        .into_par_iter()
        .map(|i| {
            render_sample(
                seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ i as u64,
                i % 2 == 0,
            )
        })
        .collect()
}

/// A print of side 1 m, 256 texels, from `pattern(x, y)` → gray level.
fn print(pattern: impl Fn(f64, f64) -> u8) -> GrayImage {
    let n = 256;
    GrayImage::from_fn(n, n, |c, r| {
        pattern(
            (c as f64 + 0.5) / n as f64 - 0.5,
            0.5 - (r as f64 + 0.5) / n as f64,
        )
    })
}

/// A rendered view of the pad or of a look-alike (see the module docs) with its pose and
/// camera; the random draws come from `rng` in a fixed order.
fn render_view(
    rng: &mut SplitMix64,
    seed: u64,
    positive: bool,
) -> (GrayImage, MarkerToCamera, Camera, Kind) {
    let mut uni = |a: f64, b: f64| a + (b - a) * rng.below(1 << 24) as f64 / (1u64 << 24) as f64;
    let kind = if positive {
        Kind::Pad
    } else {
        NEGATIVES[(uni(0.0, NEGATIVES.len() as f64) as usize).min(NEGATIVES.len() - 1)]
    };
    let camera = Camera::from_hfov(CAMERA_PX, CAMERA_PX, 70.0).expect("valid camera");
    let dims = HelipadDimensions::scaled(1.0);
    let ground = [
        Ground::Grass,
        Ground::Asphalt,
        Ground::Concrete,
        Ground::Gravel,
    ][(uni(0.0, 4.0) as usize).min(3)];
    let ground_seed = uni(0.0, 1e6) as u32;
    let prints = prints();
    let mut scene = Scene {
        marker: Some(prints.pad.clone()),
        side_m: 1.0,
        ground,
        ground_seed,
        decals: Vec::new(),
        ground_photo: None,
        points: Default::default(),
    };
    let dark = BG_GRAY;
    let bright = 255u8;
    let r_out = dims.circle_radius_m;
    match kind {
        Kind::Pad | Kind::OffCentre => {}
        Kind::Ground => scene.marker = None,
        _ => {
            // A look-alike print in place of the pad.
            let (rw, lw, lh, st) = (
                uni(0.03, 0.1),
                uni(0.3, 0.5),
                uni(0.35, 0.6),
                uni(0.07, 0.14),
            );
            let tex = match kind {
                Kind::Ring => print(|x, y| {
                    let r = x.hypot(y);
                    if (r_out - rw..=r_out).contains(&r) {
                        bright
                    } else {
                        dark
                    }
                }),
                Kind::Letter => print(|x, y| {
                    let (ax, ay) = (x.abs(), y.abs());
                    let on =
                        ax <= lw / 2.0 && ay <= lh / 2.0 && (ax >= lw / 2.0 - st || ay <= st / 2.0);
                    if on {
                        bright
                    } else {
                        dark
                    }
                }),
                Kind::RingCross => print(|x, y| {
                    let r = x.hypot(y);
                    let ring = (r_out - rw..=r_out).contains(&r);
                    let cross = (x.abs() <= st / 2.0 && y.abs() <= lh / 2.0)
                        || (y.abs() <= st / 2.0 && x.abs() <= lw / 2.0);
                    if ring || cross {
                        bright
                    } else {
                        dark
                    }
                }),
                Kind::Disc => print(|x, y| if x.hypot(y) <= lw { bright } else { dark }),
                Kind::Checker => print(|x, y| {
                    let on = x.abs() <= 0.4
                        && y.abs() <= 0.4
                        && ((5.0 * x).floor() as i64 + (5.0 * y).floor() as i64).rem_euclid(2) == 0;
                    if on {
                        bright
                    } else {
                        dark
                    }
                }),
                Kind::HalfPad => GrayImage::from_fn(256, 256, |c, r| {
                    if c < 128 {
                        prints.pad_256.view().at(c, r)
                    } else {
                        dark
                    }
                }),
                _ => unreachable!("handled above"),
            };
            scene.marker = Some(MipMap::from_print(&tex));
        }
    }
    // The view: 1–4 m, tilted up to 50°, any yaw.
    let dist = uni(1.0, 4.0);
    let tilt = uni(0.0, 50f64.to_radians());
    let azimuth = uni(0.0, std::f64::consts::TAU);
    let yaw = uni(0.0, std::f64::consts::TAU);
    let eye = Vector3::new(
        dist * tilt.sin() * azimuth.cos(),
        dist * tilt.sin() * azimuth.sin(),
        dist * tilt.cos(),
    );
    let aim = Vector3::new(uni(-0.15, 0.15), uni(-0.15, 0.15), 0.0);
    let up = Vector3::new(-yaw.sin(), yaw.cos(), 0.0);
    let pose = MarkerToCamera::look_at(&eye, &aim, &up)
        .or_else(|| MarkerToCamera::look_at(&eye, &aim, &Vector3::new(1.0, 0.0, 0.0)))
        .expect("a valid view");
    // Light: day, dusk or night.
    let light = uni(0.0, 3.0);
    let mut sensor = SensorParams::default();
    if light > 2.0 {
        sensor.illumination = 0.005;
        sensor.exposure = 20.0;
    } else if light > 1.0 {
        sensor.illumination = 0.1;
        sensor.exposure = 4.0;
    }
    sensor.light_gradient = (uni(-0.4, 0.4), uni(-0.4, 0.4));
    let mut extras = FrameExtras::default();
    if uni(0.0, 1.0) < 0.25 {
        // A board over part of the pad.
        let a = uni(0.0, std::f64::consts::TAU);
        let off = uni(0.45, 0.75);
        extras.occluders.push(Occluder {
            center_m: (off * a.cos(), off * a.sin()),
            half_size_m: (0.3, 0.3),
            angle_rad: uni(0.0, 1.5),
            height_m: 0.2,
            albedo: uni(0.05, 0.6),
        });
    }
    if kind != Kind::Pad && uni(0.0, 1.0) < 0.3 {
        // A look-alike beside the pad's place as well.
        scene.decals.push(Decal {
            texture: prints.small.clone(),
            center_m: (uni(1.2, 2.0), uni(-1.0, 1.0)),
            side_m: 1.0,
            angle_rad: 0.0,
        });
    }
    let renderer = Renderer::new(camera.clone(), 2);
    let img = if uni(0.0, 1.0) < 0.3 {
        // Motion blur: the camera slides up to 8 cm during the exposure.
        let d = Vector3::new(uni(-0.08, 0.08), uni(-0.08, 0.08), 0.0);
        let poses: Vec<MarkerToCamera> = (0..5)
            .map(|k| {
                let t = k as f64 / 4.0 - 0.5;
                MarkerToCamera {
                    translation: pose.translation + pose.rotation * (d * t),
                    ..pose
                }
            })
            .collect();
        renderer.render_blurred(&scene, &poses, &sensor, seed, &extras)
    } else {
        renderer.render_with(&scene, &pose, &sensor, seed, &extras)
    };
    (img, pose, camera, kind)
}

/// One sample from its seed.
pub fn render_sample(seed: u64, positive: bool) -> Sample {
    let mut rng = SplitMix64::new(seed);
    let (img, pose, camera, kind) = render_view(&mut rng, seed, positive);
    let r_out = HelipadDimensions::scaled(1.0).circle_radius_m;
    let mut uni = |a: f64, b: f64| a + (b - a) * rng.below(1 << 24) as f64 / (1u64 << 24) as f64;
    // The region: the ring's box as the homography puts it, jittered.
    let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for k in 0..32 {
        let t = std::f64::consts::TAU * k as f64 / 32.0;
        let p = pose.apply(&Vector3::new(r_out * t.cos(), r_out * t.sin(), 0.0));
        if let Some(px) = camera.project(&p) {
            u0 = u0.min(px.x);
            v0 = v0.min(px.y);
            u1 = u1.max(px.x);
            v1 = v1.max(px.y);
        }
    }
    let (cu, cv) = ((u0 + u1) / 2.0, (v0 + v1) / 2.0);
    let (hw, hh) = ((u1 - u0) / 2.0, (v1 - v0) / 2.0);
    let scale = uni(1.0, 1.25);
    let (mut du, mut dv) = (uni(-0.08, 0.08) * hw, uni(-0.08, 0.08) * hh);
    if kind == Kind::OffCentre {
        // Mostly outside the region: the pad shifted by more than half its size.
        let a = uni(0.0, std::f64::consts::TAU);
        du = uni(0.7, 1.2) * hw * a.cos();
        dv = uni(0.7, 1.2) * hh * a.sin();
    }
    let bbox = (
        cu + du - scale * hw,
        cv + dv - scale * hh,
        cu + du + scale * hw,
        cv + dv + scale * hh,
    );
    let scratch = preprocessed(&img);
    let mut input = vec![0.0f32; INPUT * INPUT];
    roi_input(&scratch.blurred.view(), bbox, &mut input);
    Sample {
        input,
        marker: kind == Kind::Pad,
    }
}

/// Samples for the day path's component classifier ([`crate::markers::helipad::ann`]): the same views as
/// [`render_samples`], binarised as the detector does when it knows no altitude, and from each
/// view the component of the pad's "H" (labelled true) and up to three other components of at
/// least 20 px (false). Rendered in parallel from `seed`.
pub fn render_letter_samples(views: usize, seed: u64) -> Vec<Sample> {
    (0..views)
        .into_par_iter()
        .flat_map_iter(|i| {
            letter_samples(
                seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ i as u64,
                i % 2 == 0,
            )
        })
        .collect()
}

fn letter_samples(seed: u64, positive: bool) -> Vec<Sample> {
    let mut rng = SplitMix64::new(seed);
    let (img, pose, camera, kind) = render_view(&mut rng, seed, positive);
    let dims = HelipadDimensions::scaled(1.0);
    let mut scratch = preprocessed(&img);
    let window = threshold_window_px(None, None, dims.h_stroke_m, camera.fx(), img.height());
    binarise(
        window,
        HelipadParams::default().threshold_offset,
        &mut scratch,
    );
    // The letter's projected box.
    let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in HelipadMarker::h_corners_m(&dims) {
        if let Some(px) = camera.project(&pose.apply(&Vector3::new(p.x, p.y, 0.0))) {
            u0 = u0.min(px.x);
            v0 = v0.min(px.y);
            u1 = u1.max(px.x);
            v1 = v1.max(px.y);
        }
    }
    let letter_size = (u1 - u0).hypot(v1 - v0);
    let centre = ((u0 + u1) / 2.0, (v0 + v1) / 2.0);
    let mut out = Vec::new();
    let mut others = Vec::new();
    for (i, info) in scratch.contours.contours.iter().enumerate() {
        let pts = scratch.contours.points_of(i);
        if info.is_hole || polygon_area(pts) < 20.0 {
            continue;
        }
        let b = bbox(pts);
        let size = (b.2 - b.0).hypot(b.3 - b.1);
        let holds_centre = b.0 <= centre.0 && centre.0 <= b.2 && b.1 <= centre.1 && centre.1 <= b.3;
        let is_letter = kind == Kind::Pad
            && holds_centre
            && (0.75..1.3).contains(&(size / letter_size.max(1e-9)));
        let mut patch = vec![0.0f32; PATCH * PATCH];
        component_patch(&scratch.binary.view(), b, &mut patch);
        if is_letter {
            out.push(Sample {
                input: patch,
                marker: true,
            });
        } else {
            others.push(Sample {
                input: patch,
                marker: false,
            });
        }
    }
    for _ in 0..3 {
        if others.is_empty() {
            break;
        }
        let k = rng.below(others.len());
        out.push(others.swap_remove(k));
    }
    out
}

/// A view preprocessed as the detector preprocesses it near the pad (by day or night from its
/// brightness; at night paper 003's smoothing, which the committed weights were trained on), in
/// a new scratch (`blurred` holds the result).
fn preprocessed(img: &GrayImage) -> Scratch {
    let mut scratch = Scratch::default();
    let night = choose_light(&img.view(), false, 40.0, 60.0);
    preprocess(
        &img.view(),
        night,
        true,
        &HelipadParams::default().enhance,
        &mut scratch,
    );
    scratch
}

/// The pad's prints, made once: the texture is 4×4-supersampled and costs more than a sample.
struct Prints {
    pad: MipMap,
    pad_256: GrayImage,
    small: Arc<MipMap>,
}

fn prints() -> &'static Prints {
    static PRINTS: std::sync::OnceLock<Prints> = std::sync::OnceLock::new();
    PRINTS.get_or_init(|| {
        let pad = HelipadMarker::new(1.0, HelipadParams::default()).expect("valid pad");
        Prints {
            pad: MipMap::from_print(&pad.texture(512)),
            pad_256: pad.texture(256),
            small: Arc::new(MipMap::from_print(&pad.texture(128))),
        }
    })
}

/// Gray level of the look-alikes' dark ground (the pad's own).
const BG_GRAY: u8 = BACKGROUND_GRAY;
