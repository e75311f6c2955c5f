//! Detection cost over the real-ground scenarios (photographed ground, posters and objects,
//! occluders): per family and scenario, the untracked detector on frames spread over the
//! flight. Criterion times the whole set (the mean frame); the spread across frames (median,
//! p90 and the worst frame, each frame's own median of repeated runs) is printed, since a
//! detector whose cost explodes on some ground is slow whatever its median.
//!
//!   cargo bench --bench real_ground [-- FILTER]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;
use std::time::{Duration, Instant};
use touchdown::detector::{Detector, DetectorParams};
use touchdown::image::GrayImage;
use touchdown::markers::Family;
use touchdown::sim::{Renderer, Scenario, ScenarioName};

/// Frames rendered per scenario, spread evenly over a flight of [`FLIGHT_FRAMES`].
const FRAMES: usize = 8;
const FLIGHT_FRAMES: usize = 45;
/// Repeated runs of each frame for its median.
const RUNS: usize = 15;

/// (label, scenario, with the marker).
const SCENES: [(&str, ScenarioName, bool); 4] = [
    ("clutter-real", ScenarioName::ClutterReal, true),
    ("clutter-real-no-marker", ScenarioName::ClutterReal, false),
    ("occlusion-real", ScenarioName::OcclusionReal, true),
    ("hover-real", ScenarioName::HoverReal, true),
];

fn frames(kind: Family, name: ScenarioName, marker: bool) -> (Vec<GrayImage>, Renderer) {
    let camera = name.camera_preset().camera().unwrap();
    let mut scenario = Scenario::new(name, camera.clone(), FLIGHT_FRAMES, 15.0, 1)
        .expect("the real-ground photos in data/ground");
    scenario.marker_present = marker;
    let family = kind.build(1.0).unwrap();
    let renderer = Renderer::new(camera, 2);
    let scene = scenario.scene(family.as_ref(), 2048);
    let images = (0..FRAMES)
        .map(|k| {
            let i = k * (FLIGHT_FRAMES - 1) / (FRAMES - 1);
            scenario.render_frame(i, &renderer, &scene).0
        })
        .collect();
    (images, renderer)
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i]
}

fn real_ground(c: &mut Criterion) {
    for kind in [Family::Concentric, Family::Square, Family::Helipad] {
        let mut g = c.benchmark_group(format!("real_ground/{}", kind.name()));
        g.sample_size(10)
            .warm_up_time(Duration::from_millis(500))
            .measurement_time(Duration::from_secs(2));
        for (label, name, marker) in SCENES {
            let (images, renderer) = frames(kind, name, marker);
            let mut det = Detector::new(
                kind.build(1.0).unwrap(),
                renderer.camera().clone(),
                DetectorParams::default(),
            )
            .unwrap();
            // Each frame's median of repeated runs, then their spread.
            let mut per_frame: Vec<f64> = images
                .iter()
                .map(|img| {
                    let mut t: Vec<f64> = (0..RUNS)
                        .map(|_| {
                            let start = Instant::now();
                            black_box(det.detect(&img.view()).unwrap());
                            start.elapsed().as_secs_f64() * 1e3
                        })
                        .collect();
                    t.sort_by(f64::total_cmp);
                    t[RUNS / 2]
                })
                .collect();
            per_frame.sort_by(f64::total_cmp);
            let found = images
                .iter()
                .filter(|img| det.detect(&img.view()).unwrap().detection.is_some())
                .count();
            eprintln!(
                "real_ground/{}/{label} ({}x{}): {found}/{FRAMES} frames found; per frame ms \
                 median {:.2}, p90 {:.2}, max {:.2}",
                kind.name(),
                renderer.camera().width(),
                renderer.camera().height(),
                quantile(&per_frame, 0.5),
                quantile(&per_frame, 0.9),
                per_frame[per_frame.len() - 1],
            );
            g.bench_with_input(
                BenchmarkId::new("detect_frames", label),
                &images,
                |b, imgs| {
                    b.iter(|| {
                        for img in imgs {
                            black_box(det.detect(&img.view()).unwrap());
                        }
                    })
                },
            );
        }
        g.finish();
    }
}

criterion_group!(benches, real_ground);
criterion_main!(benches);
