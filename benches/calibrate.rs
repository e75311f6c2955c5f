//! `touchdown calibrate` on OpenCV's 13 sample photos (640×480): chessboard corner detection per
//! photo, the bundle adjustment alone, and the whole calibration (decode, detect, calibrate) on
//! one thread and on all cores.

use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion};
use rayon::prelude::*;
use std::hint::black_box;
use touchdown::calibration::{
    calibrate, BoardSize, CalibrationOptions, ChessboardDetector, LensModel, ViewInput,
};
use touchdown::image::{load_gray, GrayImage};

const BOARD: BoardSize = BoardSize { cols: 9, rows: 6 };

fn photos() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/calibration");
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "jpg"))
        .collect();
    v.sort();
    v
}

fn options() -> CalibrationOptions {
    CalibrationOptions {
        board: BOARD,
        square_m: 0.025,
        model: LensModel::PlumbBob,
        fix_principal_point: false,
        zero_tangential: false,
        fix_k3: false,
    }
}

fn views(images: &[(String, GrayImage)], det: &mut ChessboardDetector) -> Vec<ViewInput> {
    images
        .iter()
        .map(|(name, img)| ViewInput {
            name: name.clone(),
            corners: det.detect(&img.view()).unwrap(),
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let paths = photos();
    let images: Vec<(String, GrayImage)> = paths
        .iter()
        .map(|p| (p.display().to_string(), load_gray(p).unwrap()))
        .collect();
    let mut det = ChessboardDetector::new(BOARD);
    let mut g = c.benchmark_group("calibrate");
    g.sample_size(20);
    // The fastest and the slowest photo of the set, then all 13 one after the other.
    for name in ["left01.jpg", "left11.jpg"] {
        let img = &images.iter().find(|(n, _)| n.ends_with(name)).unwrap().1;
        g.bench_function(format!("chessboard_{name}"), |b| {
            b.iter(|| black_box(det.detect(&img.view()).unwrap()))
        });
    }
    g.bench_function("chessboard_13_photos", |b| {
        b.iter(|| black_box(views(&images, &mut det)))
    });
    let inputs = views(&images, &mut det);
    g.bench_function("bundle_13_views", |b| {
        b.iter(|| black_box(calibrate(&inputs, 640, 480, &options()).unwrap()))
    });
    g.bench_function("whole_13_photos_1_thread", |b| {
        b.iter(|| {
            let mut det = ChessboardDetector::new(BOARD);
            let v: Vec<ViewInput> = paths
                .iter()
                .map(|p| ViewInput {
                    name: p.display().to_string(),
                    corners: det.detect(&load_gray(p).unwrap().view()).unwrap(),
                })
                .collect();
            black_box(calibrate(&v, 640, 480, &options()).unwrap())
        })
    });
    g.bench_function("whole_13_photos_rayon", |b| {
        b.iter(|| {
            let v: Vec<ViewInput> = paths
                .par_iter()
                .map_init(
                    || ChessboardDetector::new(BOARD),
                    |det, p| ViewInput {
                        name: p.display().to_string(),
                        corners: det.detect(&load_gray(p).unwrap().view()).unwrap(),
                    },
                )
                .collect();
            black_box(calibrate(&v, 640, 480, &options()).unwrap())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
