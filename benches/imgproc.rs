//! Image operations on rendered 640×480 and 1280×720 frames.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;
use touchdown::image::{gray_from_bayer_into, gray_from_rgb_bt601_into, GrayImage, RgbImage};
use touchdown::imgproc::contours::Contours;
use touchdown::imgproc::integral::{IntegralImage, RowBand};
use touchdown::imgproc::threshold::{
    adaptive_threshold_mean, otsu_threshold, AdaptiveThresholdParams,
};

#[path = "common/mod.rs"]
mod common;

fn imgproc(c: &mut Criterion) {
    let mut g = c.benchmark_group("imgproc");
    g.sample_size(30);
    for width in [640, 1280] {
        let cam = common::camera(width);
        let frame = common::square_frame(&cam);
        let params = AdaptiveThresholdParams {
            window_px: width / 12,
            offset: 6.0,
        };
        let mut ii = IntegralImage::default();
        let mut band = RowBand::default();
        let mut bin = GrayImage::default();
        adaptive_threshold_mean(&frame.view(), &params, &mut band, &mut bin);
        let mut contours = Contours::default();
        contours.find(&bin.view());
        assert!(
            contours.contours.len() > 1,
            "the marker shows up in the binary image"
        );
        let size = format!("{}x{}", cam.width(), cam.height());
        g.bench_with_input(BenchmarkId::new("integral", &size), &frame, |b, f| {
            b.iter(|| ii.compute(black_box(&f.view())))
        });
        g.bench_with_input(
            BenchmarkId::new("adaptive_threshold", &size),
            &frame,
            |b, f| {
                b.iter(|| {
                    adaptive_threshold_mean(black_box(&f.view()), &params, &mut band, &mut bin)
                })
            },
        );
        g.bench_with_input(
            BenchmarkId::new("adaptive_threshold_portable", &size),
            &frame,
            |b, f| {
                b.iter(|| {
                    touchdown::cpu::portable(|| {
                        adaptive_threshold_mean(black_box(&f.view()), &params, &mut band, &mut bin)
                    })
                })
            },
        );
        g.bench_with_input(BenchmarkId::new("contours", &size), &bin, |b, bin| {
            b.iter(|| contours.find(black_box(&bin.view())))
        });
        g.bench_with_input(BenchmarkId::new("otsu", &size), &frame, |b, f| {
            b.iter(|| otsu_threshold(black_box(&f.view())))
        });
        // The gray view a gray family reads of a colour frame and of a raw mosaic (the frame
        // itself stands for the mosaic: the cost does not depend on the values).
        let rgb = RgbImage::from_fn(frame.width(), frame.height(), |c, r| {
            [frame.get(c, r).unwrap(); 3]
        });
        let (mut rows, mut gray) = (Vec::new(), GrayImage::default());
        g.bench_with_input(BenchmarkId::new("gray_of_rgb", &size), &rgb, |b, f| {
            b.iter(|| gray_from_rgb_bt601_into(black_box(&f.view()), &mut gray))
        });
        g.bench_with_input(BenchmarkId::new("gray_of_mosaic", &size), &frame, |b, f| {
            b.iter(|| gray_from_bayer_into(black_box(&f.view()), &mut rows, &mut gray))
        });
    }
    g.finish();
}

criterion_group!(benches, imgproc);
criterion_main!(benches);
