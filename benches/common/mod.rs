//! Rendered inputs shared by the benchmarks (fixed seeds, real sizes).
#![allow(dead_code)] // each benchmark uses a subset of these

use nalgebra::Vector3;
use touchdown::geometry::{Camera, MarkerToCamera};
use touchdown::image::GrayImage;
use touchdown::markers::Family;
use touchdown::sim::{Ground, Renderer, Scene, SensorParams};

/// A 640×480 (75°, mild distortion) or 1280×720 (94°) camera.
pub fn camera(width: usize) -> Camera {
    match width {
        640 => touchdown::sim::CameraPreset::Global640.camera().unwrap(),
        _ => touchdown::sim::CameraPreset::Phantom720.camera().unwrap(),
    }
}

/// The pose used by every benchmark: 4 m away, 30° tilt, some yaw.
pub fn pose() -> MarkerToCamera {
    let pos = Vector3::new(1.2, -1.0, 3.6);
    MarkerToCamera::look_at(
        &pos,
        &Vector3::new(0.1, 0.0, 0.0),
        &Vector3::new(0.3, 1.0, 0.0),
    )
    .unwrap()
}

/// A rendered frame of the 1 m square marker on grass.
pub fn square_frame(camera: &Camera) -> GrayImage {
    family_frame(Family::Square, camera)
}

/// A rendered frame of a 1 m marker of `family` on grass.
pub fn family_frame(kind: Family, camera: &Camera) -> GrayImage {
    let family = kind.build(1.0).unwrap();
    let scene = Scene::with_marker(family.as_ref(), 2048, Ground::Grass, 3);
    Renderer::new(camera.clone(), 3).render(&scene, &pose(), &SensorParams::default(), 11)
}

/// A rendered frame of the `leds` pattern (paper 002's board, 0.46 m) on grass, with the
/// renderer's lamps, decoy and glints round it (`daylight`), or at night (1/200 of the
/// light, 20 times the exposure).
pub fn leds_frame(camera: &Camera, daylight: bool) -> GrayImage {
    use touchdown::sim::{clutter::lamp_distractors, PointPattern};
    let side = touchdown::markers::leds::DEFAULT_SIDE_M;
    let mut scene = Scene::with_points_sized(PointPattern::IrLeds, side, Ground::Grass, 3);
    scene
        .points
        .leds
        .extend(lamp_distractors(side, daylight, 5));
    let sensor = if daylight {
        SensorParams::default()
    } else {
        SensorParams {
            illumination: 0.005,
            exposure: 20.0,
            ..SensorParams::default()
        }
    };
    Renderer::new(camera.clone(), 3).render(&scene, &pose(), &sensor, 11)
}

/// A rendered frame of the `balls` pattern (paper 002's 40 cm board) on grass among the
/// renderer's orange things (a ball, three in a row, cones, leaves, a decoy), or of the orange
/// things alone (`pattern` false), as `mode` delivers it (RGB or the raw RGGB mosaic).
pub fn balls_frame(
    camera: &Camera,
    pattern: bool,
    mode: touchdown::sim::ColorMode,
) -> touchdown::sim::RenderedImage {
    use touchdown::sim::{clutter::orange_distractors, FrameExtras, PointPattern};
    let side = touchdown::markers::balls::DEFAULT_SIDE_M;
    let mut scene = Scene::with_points_sized(PointPattern::Balls, side, Ground::Grass, 3);
    if !pattern {
        scene.points.balls.clear();
    }
    let orange = orange_distractors(side, 5);
    scene.points.balls.extend(orange.balls);
    scene.points.dots.extend(orange.dots);
    Renderer::new(camera.clone(), 3).render_exposure(
        &scene,
        std::slice::from_ref(&pose()),
        &SensorParams::default(),
        11,
        &FrameExtras::default(),
        mode,
    )
}
