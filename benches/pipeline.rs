//! End to end per family and per stage on rendered frames; and the renderer itself.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;
use touchdown::detector::{Detector, DetectorParams};
use touchdown::markers::{Family, Input};
use touchdown::sim::{Ground, Renderer, Scene, SensorParams};

#[path = "common/mod.rs"]
mod common;

/// A detector of `kind` (side `side_m`) that finds the marker in `frame` within 2% of the
/// benchmarks' pose.
fn detector_that_finds(
    kind: Family,
    side_m: f64,
    cam: &touchdown::geometry::Camera,
    frame: &touchdown::image::GrayImage,
) -> Detector {
    let mut det = Detector::new(
        kind.build(side_m).unwrap(),
        cam.clone(),
        DetectorParams::default(),
    )
    .unwrap();
    let found = det
        .detect(&frame.view())
        .unwrap()
        .detection
        .unwrap_or_else(|| panic!("{}: marker not found", kind.name()));
    let truth = common::pose();
    let err = (found.estimate.marker_to_camera.translation - truth.translation).norm();
    assert!(
        err < 0.02 * truth.translation.norm(),
        "{}: {err} m",
        kind.name()
    );
    det
}

fn family_benches(c: &mut Criterion, kind: Family) {
    let mut g = c.benchmark_group(kind.name());
    g.sample_size(30);
    for width in [640, 1280] {
        let cam = common::camera(width);
        let frame = common::family_frame(kind, &cam);
        let size = format!("{}x{}", cam.width(), cam.height());
        let mut det = detector_that_finds(kind, 1.0, &cam, &frame);
        g.bench_with_input(
            BenchmarkId::new("detect_end_to_end", &size),
            &frame,
            |b, f| b.iter(|| det.detect(black_box(&f.view())).unwrap()),
        );
        // The same with the hot loops' baseline versions only (`touchdown::cpu`): the gain
        // from AVX2, measured in the same run.
        g.bench_with_input(
            BenchmarkId::new("detect_end_to_end_portable", &size),
            &frame,
            |b, f| {
                b.iter(|| touchdown::cpu::portable(|| det.detect(black_box(&f.view())).unwrap()))
            },
        );

        // The stages one by one through the family's object-safe face (`AnyFamily`), each
        // frame started as the detector starts it (a family's notes say whether a search is
        // the frame's first).
        let mut family = kind.build(1.0).unwrap();
        family.start_frame();
        family.candidates(&Input::gray(frame.view()));
        assert!(family.identify(&Input::gray(frame.view())) > 0);
        g.bench_with_input(
            BenchmarkId::new("stage_candidates", &size),
            &frame,
            |b, f| {
                b.iter(|| {
                    family.start_frame();
                    family.candidates(black_box(&Input::gray(f.view())))
                })
            },
        );
        g.bench_with_input(BenchmarkId::new("stage_identify", &size), &frame, |b, f| {
            b.iter(|| family.identify(black_box(&Input::gray(f.view()))))
        });
        let mut corrs = Vec::new();
        g.bench_with_input(
            BenchmarkId::new("stage_keypoints", &size),
            &frame,
            |b, f| {
                b.iter(|| family.keypoints(0, black_box(&Input::gray(f.view())), &cam, &mut corrs))
            },
        );
    }
    g.finish();
}

/// The `leds` family end to end (it reads the camera through the detector, so its stages
/// are not benched one by one), by day among lamps and glints and at night.
fn leds_benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("leds");
    g.sample_size(30);
    let side = touchdown::markers::leds::DEFAULT_SIDE_M;
    for width in [640, 1280] {
        let cam = common::camera(width);
        for (light, daylight) in [("day", true), ("night", false)] {
            let frame = common::leds_frame(&cam, daylight);
            let mut det = detector_that_finds(Family::Leds, side, &cam, &frame);
            let size = format!("{}x{}_{light}", cam.width(), cam.height());
            g.bench_with_input(
                BenchmarkId::new("detect_end_to_end", &size),
                &frame,
                |b, f| b.iter(|| det.detect(black_box(&f.view())).unwrap()),
            );
        }
    }
    g.finish();
}

/// The `balls` family end to end through paper 002's camera (640×480, 48° diagonal), on the
/// raw mosaic and RGB, with the pattern and without it (the orange things alone); and the
/// colour scan alone, the 4-pixel grid against a full scan of the same frame.
fn balls_benches(c: &mut Criterion) {
    use touchdown::markers::balls::colour::{ColourTable, HsvRange};
    use touchdown::markers::balls::regions::{find_regions_every, RegionScratch};
    use touchdown::sim::{CameraPreset, ColorMode};
    let mut g = c.benchmark_group("balls");
    g.sample_size(30);
    let side = touchdown::markers::balls::DEFAULT_SIDE_M;
    let cam = CameraPreset::Firefly640.camera().unwrap();
    for (name, mode) in [("bayer", ColorMode::Bayer), ("rgb", ColorMode::Rgb)] {
        for (what, pattern) in [("balls", true), ("empty", false)] {
            let image = common::balls_frame(&cam, pattern, mode);
            let frame = image.view_as(mode);
            let family = Family::Balls.build(side).unwrap();
            let mut det = Detector::new(family, cam.clone(), DetectorParams::default()).unwrap();
            let found = det.detect_frame(&frame).unwrap().detection.is_some();
            assert_eq!(
                found, pattern,
                "{name} {what}: the frame must hold what it says"
            );
            g.bench_function(
                BenchmarkId::new("detect_end_to_end", format!("640x480_{name}_{what}")),
                |b| b.iter(|| det.detect_frame(black_box(&frame)).unwrap()),
            );
        }
        let image = common::balls_frame(&cam, true, mode);
        let frame = image.view_as(mode);
        let table = ColourTable::new(&HsvRange::default());
        let mut scratch = RegionScratch::default();
        let mut out = Vec::new();
        for (scan, step) in [("grid4", 4), ("full", 1)] {
            g.bench_function(BenchmarkId::new(format!("regions_{scan}"), name), |b| {
                b.iter(|| {
                    find_regions_every(
                        black_box(&frame),
                        &table,
                        step,
                        &|_| true,
                        &mut scratch,
                        &mut out,
                    )
                })
            });
        }
    }
    g.finish();
}

fn render_bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim");
    g.sample_size(10);
    let cam = common::camera(1280);
    let family = Family::Square.build(1.0).unwrap();
    let scene = Scene::with_marker(family.as_ref(), 2048, Ground::Grass, 3);
    let renderer = Renderer::new(cam, 3);
    g.bench_function("render_1280x720_3x3", |b| {
        b.iter(|| renderer.render(&scene, &common::pose(), &SensorParams::default(), 1))
    });
    g.finish();
}

fn pipeline(c: &mut Criterion) {
    for kind in [Family::Square, Family::Concentric, Family::Helipad] {
        family_benches(c, kind);
    }
    leds_benches(c);
    balls_benches(c);
    render_bench(c);
}

criterion_group!(benches, pipeline);
criterion_main!(benches);
