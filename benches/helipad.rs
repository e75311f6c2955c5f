//! The helipad's night path (paper 003) on a rendered 1280×1024 night frame: the whole night
//! detection (the altitude known, so with paper 003's smoothing), low-light enhancement by
//! lookup table against the per-pixel formula, the 5×5 mean + 7×7 Gaussian, and one inference
//! of the CNN validator on a 56×56 region.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use touchdown::detector::{Detector, DetectorParams};
use touchdown::image::GrayImage;
use touchdown::imgproc::enhance::{enhance, enhance_reference, EnhanceParams};
use touchdown::imgproc::filter::{mean5_gauss7, separable_filter, MEAN5_GAUSS7};
use touchdown::markers::helipad::cnn::{Validator, ValidatorScratch, INPUT};
use touchdown::markers::{Family, FamilyOptions, LightMode};
use touchdown::sim::{CameraPreset, Ground, Renderer, Scene, SensorParams};
use touchdown::training::helipad::render_sample;

#[path = "common/mod.rs"]
mod common;

fn helipad(c: &mut Criterion) {
    let mut g = c.benchmark_group("helipad");
    g.sample_size(30);
    let cam = CameraPreset::Fisheye1280.camera().unwrap();
    let family = Family::Helipad.build(1.0).unwrap();
    let scene = Scene::with_marker(family.as_ref(), 1024, Ground::Asphalt, 3);
    let night = SensorParams {
        illumination: 0.005,
        exposure: 20.0,
        ..SensorParams::default()
    };
    let frame = Renderer::new(cam.clone(), 1).render(&scene, &common::pose(), &night, 5);
    assert_eq!((frame.width(), frame.height()), (1280, 1024));
    let options = FamilyOptions {
        light: LightMode::Night,
        ..FamilyOptions::default()
    };
    let mut det = Detector::new(
        Family::Helipad.build_with(1.0, &options).unwrap(),
        cam.clone(),
        DetectorParams::default(),
    )
    .unwrap();
    // 3.6 m up (told, as by a rangefinder): the ring is about 9 px wide on this lens, so paper
    // 003's smoothing applies.
    let truth = common::pose();
    det.set_altitude_hint(Some(3.6));
    let found = det
        .detect(&frame.view())
        .unwrap()
        .detection
        .expect("pad found at night");
    let err = (found.estimate.marker_to_camera.translation - truth.translation).norm();
    assert!(err < 0.03 * truth.translation.norm(), "night: {err} m");
    g.bench_function("night_detect_1280x1024", |bch| {
        bch.iter(|| det.detect(black_box(&frame.view())).unwrap())
    });
    let p = EnhanceParams::default();
    let (mut a, mut b) = (GrayImage::default(), GrayImage::default());
    enhance(&frame.view(), &p, &mut a);
    enhance_reference(&frame.view(), &p, &mut b);
    assert_eq!(
        a.as_slice(),
        b.as_slice(),
        "the table gives the formula's output"
    );
    g.bench_function("enhance_lut_1280x1024", |bch| {
        bch.iter(|| enhance(black_box(&frame.view()), &p, &mut a))
    });
    g.bench_function("enhance_formula_1280x1024", |bch| {
        bch.iter(|| enhance_reference(black_box(&frame.view()), &p, &mut b))
    });
    let mut tmp = Vec::new();
    g.bench_function("mean5_gauss7_kernel_1280x1024", |bch| {
        bch.iter(|| separable_filter(black_box(&a.view()), &MEAN5_GAUSS7, &mut tmp, &mut b))
    });
    g.bench_function("mean5_gauss7_additions_1280x1024", |bch| {
        bch.iter(|| mean5_gauss7(black_box(&a.view()), &mut tmp, &mut b))
    });
    let v = Validator::embedded().unwrap();
    let sample = render_sample(1, true);
    assert_eq!(sample.input.len(), INPUT * INPUT);
    let mut s = ValidatorScratch::default();
    g.bench_function("validator_56x56", |bch| {
        bch.iter(|| v.marker_probability(black_box(&sample.input), &mut s))
    });
    g.finish();
}

criterion_group!(benches, helipad);
criterion_main!(benches);
