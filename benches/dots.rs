//! The `dots` family (paper 004) end to end, untracked and tracked, on the paper's camera
//! (3280×2464) and at 1280×720, over procedural and photographed ground, with the sheet and
//! without it. Criterion times each set of frames (the mean frame); the spread across frames
//! (median, p90 and the worst frame, each frame's own median of repeated runs) is printed.
//! Tracked: the detector is given the frame's own untracked pose as the prediction (the
//! tracker's is as near), so only the region round the sheet is searched.
//!
//!   cargo bench --bench dots [-- FILTER]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;
use std::time::{Duration, Instant};
use touchdown::detector::{Detector, DetectorParams};
use touchdown::geometry::MarkerToCamera;
use touchdown::markers::dots::DEFAULT_SIDE_M;
use touchdown::markers::Family;
use touchdown::sim::photo::{GroundLibrary, GroundPhoto};
use touchdown::sim::{
    CameraPreset, ColorMode, PointPattern, RenderedImage, Renderer, Scenario, ScenarioName,
};

/// Frames per scene, spread evenly over a flight of [`FLIGHT_FRAMES`].
const FRAMES: usize = 8;
const FLIGHT_FRAMES: usize = 45;
/// Repeated runs of each frame for its median.
const RUNS: usize = 9;

struct SceneSpec {
    label: &'static str,
    scenario: ScenarioName,
    camera: CameraPreset,
    fps: f64,
    marker: bool,
    photo: Option<&'static str>,
}

const SCENES: [SceneSpec; 6] = [
    // A 90 s cycle from 1 m up to 3 m and back: frames 2 s apart cover it.
    SceneSpec {
        label: "tethered-hover_3280x2464",
        scenario: ScenarioName::TetheredHover,
        camera: CameraPreset::Picam8mp,
        fps: 0.5,
        marker: true,
        photo: None,
    },
    SceneSpec {
        label: "tethered-hover_3280x2464_gimp_rock",
        scenario: ScenarioName::TetheredHover,
        camera: CameraPreset::Picam8mp,
        fps: 0.5,
        marker: true,
        photo: Some("gimp_rock.png"),
    },
    SceneSpec {
        label: "empty_3280x2464",
        scenario: ScenarioName::Empty,
        camera: CameraPreset::Picam8mp,
        fps: 15.0,
        marker: false,
        photo: None,
    },
    SceneSpec {
        label: "hover-moving_1280x720",
        scenario: ScenarioName::HoverMoving,
        camera: CameraPreset::Phantom720,
        fps: 15.0,
        marker: true,
        photo: None,
    },
    SceneSpec {
        label: "hover-moving_1280x720_mate_dune",
        scenario: ScenarioName::HoverMoving,
        camera: CameraPreset::Phantom720,
        fps: 15.0,
        marker: true,
        photo: Some("mate_dune.jpg"),
    },
    SceneSpec {
        label: "empty_1280x720",
        scenario: ScenarioName::Empty,
        camera: CameraPreset::Phantom720,
        fps: 15.0,
        marker: false,
        photo: None,
    },
];

fn frames(spec: &SceneSpec) -> (Vec<RenderedImage>, Renderer) {
    let camera = spec.camera.camera().unwrap();
    let mut scenario =
        Scenario::new(spec.scenario, camera.clone(), FLIGHT_FRAMES, spec.fps, 1).unwrap();
    scenario.marker_present = spec.marker;
    let family = Family::Dots.build(DEFAULT_SIDE_M).unwrap();
    let renderer = Renderer::new(camera, 1);
    let scene = scenario.scene(family.as_ref(), 64);
    let mut scene = scenario.with_points(scene, PointPattern::Dots, DEFAULT_SIDE_M);
    if let Some(name) = spec.photo {
        let library = GroundLibrary::locate(None).expect("data/ground");
        scene.ground_photo = Some(GroundPhoto::new(&library.load(name).unwrap(), 0.005));
    }
    let images = (0..FRAMES)
        .map(|k| {
            let i = k * (FLIGHT_FRAMES - 1) / (FRAMES - 1);
            scenario
                .render_frame_as(i, &renderer, &scene, ColorMode::Rgb)
                .0
        })
        .collect();
    (images, renderer)
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// Each frame's median of [`RUNS`] runs of `f`, sorted.
fn per_frame_ms(n: usize, mut f: impl FnMut(usize)) -> Vec<f64> {
    let mut out: Vec<f64> = (0..n)
        .map(|k| {
            let mut t: Vec<f64> = (0..RUNS)
                .map(|_| {
                    let start = Instant::now();
                    f(k);
                    start.elapsed().as_secs_f64() * 1e3
                })
                .collect();
            t.sort_by(f64::total_cmp);
            t[RUNS / 2]
        })
        .collect();
    out.sort_by(f64::total_cmp);
    out
}

fn dots(c: &mut Criterion) {
    let mut g = c.benchmark_group("dots");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    // A scene the filter leaves out is not rendered either (the 8 MP ones take a while).
    let filter = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    for spec in &SCENES {
        if filter
            .as_ref()
            .is_some_and(|f| !spec.label.contains(f.as_str()))
        {
            continue;
        }
        let (images, renderer) = frames(spec);
        let views: Vec<_> = images.iter().map(|i| i.view_as(ColorMode::Rgb)).collect();
        let family = Family::Dots.build(DEFAULT_SIDE_M).unwrap();
        let mut det =
            Detector::new(family, renderer.camera().clone(), DetectorParams::default()).unwrap();
        let poses: Vec<Option<MarkerToCamera>> = views
            .iter()
            .map(|v| {
                let r = det.detect_frame(v).unwrap();
                r.detection.map(|d| d.estimate.marker_to_camera)
            })
            .collect();
        let found = poses.iter().filter(|p| p.is_some()).count();
        assert_eq!(
            found > 0,
            spec.marker,
            "{}: the frames must hold what they say",
            spec.label
        );
        let untracked = per_frame_ms(views.len(), |k| {
            black_box(det.detect_frame(&views[k]).unwrap());
        });
        let tracked_frames: Vec<usize> = (0..views.len()).filter(|&k| poses[k].is_some()).collect();
        let tracked = per_frame_ms(tracked_frames.len(), |k| {
            let i = tracked_frames[k];
            black_box(det.detect_near_frame(&views[i], poses[i].as_ref()).unwrap());
        });
        let spread = |v: &[f64]| {
            if v.is_empty() {
                "-".to_string()
            } else {
                format!(
                    "median {:.2}, p90 {:.2}, max {:.2}",
                    quantile(v, 0.5),
                    quantile(v, 0.9),
                    v[v.len() - 1]
                )
            }
        };
        eprintln!(
            "dots/{}: {found}/{FRAMES} found; per frame ms untracked {}; tracked {}",
            spec.label,
            spread(&untracked),
            spread(&tracked)
        );
        g.bench_function(BenchmarkId::new("untracked", spec.label), |b| {
            b.iter(|| {
                for v in &views {
                    black_box(det.detect_frame(v).unwrap());
                }
            })
        });
        if !tracked_frames.is_empty() {
            g.bench_function(BenchmarkId::new("tracked", spec.label), |b| {
                b.iter(|| {
                    for &i in &tracked_frames {
                        black_box(det.detect_near_frame(&views[i], poses[i].as_ref()).unwrap());
                    }
                })
            });
        }
    }
    g.finish();
}

/// The colour tables a white balance needs, built when the detector first tries a preset
/// balance or measures a new one on the sheet (four colours' tables and their class table), and
/// the balls' one table, built with the family.
fn tables(c: &mut Criterion) {
    use touchdown::markers::balls::colour::{ColourTable, HsvRange, WhiteBalance};
    use touchdown::markers::dots::{BalancedTables, DotColours};
    let mut g = c.benchmark_group("colour_tables");
    g.sample_size(20);
    let warm = WhiteBalance::from_white([250.0, 205.0, 150.0]).unwrap();
    g.bench_function("dots_balanced", |b| {
        b.iter(|| black_box(BalancedTables::new(&DotColours::default(), black_box(warm))))
    });
    g.bench_function("balls_table", |b| {
        b.iter(|| black_box(ColourTable::new(black_box(&HsvRange::default()))))
    });
    g.finish();
}

criterion_group!(benches, dots, tables);
criterion_main!(benches);
