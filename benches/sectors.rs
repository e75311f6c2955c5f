//! The `sectors` family (issue 25). Its stages on a 1280×720 frame: the quarter frame, the vote
//! for the fans' meeting point and the circles read at its peaks (over a synthetic checker and
//! three photographed grounds from `data/ground`), and the correlation-coefficient match of a
//! template in a region of interest round it. Then the family end to end at 1280×720 on
//! rendered flights (procedural and photographed ground, and without the marker): tracked (the
//! frame after the one before it, so ATM searches round the last pose) and acquired (after a
//! frame without the marker, so the whole frame is searched); the spread across frames
//! (median, p90, worst; each frame's own median of repeated runs) is printed.
//!
//! At night (1280×1024, the `night-fisheye` flight) the night path's stages and the family
//! end to end by the night path and by the day path.
//!
//!   cargo bench --bench sectors

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector2;
use std::hint::black_box;
use std::time::Instant;
use touchdown::detector::{Detector, DetectorParams};
use touchdown::image::{sample_bilinear, GrayImage};
use touchdown::markers::sectors::atm::{reduce2, reduce4, Matcher};
use touchdown::markers::sectors::night::{
    binarise, binarise_local, segment, threshold_of, NightScratch,
};
use touchdown::markers::sectors::rings::{ring_centres, RingParams, RingScratch};
use touchdown::markers::sectors::search::{
    read_at, vote_centres, ReadScratch, VoteParams, VoteScratch,
};
use touchdown::markers::sectors::SectorLayout;
use touchdown::markers::{Family, FamilyOptions, LightMode};
use touchdown::sim::photo::GroundLibrary;
use touchdown::sim::photo::GroundPhoto;
use touchdown::sim::{CameraPreset, Renderer, Scenario, ScenarioName};

/// A 1280×720 frame: the ground (a photographed texture from `data/ground`, tiled, or with
/// `None` a synthetic one with a checker's straight edges) and the marker 240 px wide at
/// (700, 380), turned 30°.
fn frame(photo: Option<&GrayImage>) -> GrayImage {
    let px = 512;
    let print = SectorLayout { side_m: 1.0 }.texture(px);
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    GrayImage::from_fn(1280, 720, |x, y| {
        let (dx, dy) = (x as f64 - 700.0, y as f64 - 380.0);
        let (u, v) = (c * dx - s * dy, s * dx + c * dy);
        let (tu, tv) = (u / 240.0 * px as f64 + 255.5, v / 240.0 * px as f64 + 255.5);
        if tu < 0.0 || tv < 0.0 || tu > px as f64 - 1.0 || tv > px as f64 - 1.0 {
            if let Some(p) = photo {
                return p.view().at(x % p.width(), y % p.height());
            }
            let stripe = if (x / 37 + y / 53) % 2 == 0 { 60 } else { 0 };
            (90 + stripe + (x * 7 + y * 3) % 23) as u8
        } else {
            sample_bilinear(&print.view(), tu, tv).round() as u8
        }
    })
}

fn sectors(c: &mut Criterion) {
    night_stages(c);
    let library = GroundLibrary::locate(None).expect("data/ground");
    let photos: Vec<(&str, GrayImage)> = ["gimp_rock.png", "mate_dune.jpg", "gimp_brick.png"]
        .iter()
        .map(|n| (*n, library.load(n).expect("a ground photo")))
        .collect();
    let mut g = c.benchmark_group("sectors");
    let (params, mut votes, mut peaks) =
        (VoteParams::default(), VoteScratch::default(), Vec::new());
    let mut scratch = ReadScratch::default();
    let mut small = GrayImage::default();
    // Each ground: the vote, then the peaks in turn until one reads as the marker (a
    // quarter-frame pixel's centre is at 4x + 1.5 in the frame).
    let grounds =
        std::iter::once(("checker", None)).chain(photos.iter().map(|(n, p)| (*n, Some(p))));
    let mut kept = None;
    for (name, photo) in grounds {
        let full = frame(photo);
        let mut half = GrayImage::default();
        reduce2(&full.view(), &mut half);
        let (mut rings, mut ring_peaks) = (RingScratch::default(), Vec::new());
        g.bench_function(format!("ring_centres_640x360_{name}"), |b| {
            b.iter(|| {
                ring_peaks.clear();
                ring_centres(
                    black_box(&half.view()),
                    &[4.0, 6.4],
                    &RingParams::default(),
                    &mut rings,
                    (2.0, 0.5),
                    2,
                    &mut ring_peaks,
                )
            })
        });
        reduce4(&full.view(), &mut small);
        g.bench_function(format!("ring_centres_320x180_{name}"), |b| {
            b.iter(|| {
                ring_peaks.clear();
                ring_centres(
                    black_box(&small.view()),
                    &[5.1, 8.2, 13.1, 21.0],
                    &RingParams::default(),
                    &mut rings,
                    (4.0, 1.5),
                    1,
                    &mut ring_peaks,
                )
            })
        });
        g.bench_function(format!("vote_centres_320x180_{name}"), |b| {
            b.iter(|| vote_centres(black_box(&small.view()), &params, &mut votes, &mut peaks))
        });
        vote_centres(&small.view(), &params, &mut votes, &mut peaks);
        let read = |scratch: &mut ReadScratch| {
            peaks.iter().enumerate().find_map(|(k, p)| {
                let guess = p.at * 4.0 + Vector2::new(1.5, 1.5);
                read_at(&full.view(), guess, (8.0, 360.0), scratch).map(|f| (k, guess, f))
            })
        };
        let (k, guess, found) = read(&mut scratch).expect("the marker");
        eprintln!(
            "sectors over {name}: {} peaks; peak {k} ({:.1}, {:.1}; votes {}, {} directions) \
             reads: centre ({:.2}, {:.2}) (truth 700, 380), side {:.1} px (240)",
            peaks.len(),
            guess.x,
            guess.y,
            peaks[k].votes,
            peaks[k].directions,
            found.centre.x,
            found.centre.y,
            found.side_px
        );
        g.bench_function(format!("read_each_peak_1280x720_{name}"), |b| {
            b.iter(|| read(&mut scratch))
        });
        if kept.is_none() {
            kept = Some((full, guess, found));
        }
    }
    let (full, guess, found) = kept.expect("the checker ground");
    reduce4(&full.view(), &mut small);
    g.bench_function("reduce4_1280x720", |b| {
        b.iter(|| reduce4(black_box(&full.view()), &mut small))
    });
    reduce4(&full.view(), &mut small);
    g.bench_function("read_at_1280x720", |b| {
        b.iter(|| read_at(black_box(&full.view()), guess, (8.0, 360.0), &mut scratch))
    });
    // Tracking: the template of the marker (its quarter-frame size) searched 8 px round.
    let side = (found.side_px / 4.0).round() as usize;
    let (cx, cy) = (
        (found.centre.x / 4.0) as usize,
        (found.centre.y / 4.0) as usize,
    );
    let template = GrayImage::from_fn(side, side, |x, y| {
        small.view().at(cx - side / 2 + x, cy - side / 2 + y)
    });
    let mut m = Matcher::default();
    let (x0, y0) = (cx - side / 2 - 8, cy - side / 2 - 8);
    g.bench_function("atm_roi_320x180", |b| {
        b.iter(|| {
            m.set_image(&small.view());
            m.best(&template.view(), (x0, y0), (x0 + 16, y0 + 16))
        })
    });
    g.finish();
}

/// The night path's stages on a 1280×1024 `night-fisheye` frame halved (640×512): the
/// threshold from the histogram, the ratio to the local mean, and the segmentation (the
/// hit-and-miss cleaning, the dilation, the components).
fn night_stages(c: &mut Criterion) {
    let camera = CameraPreset::Fisheye1280.camera().unwrap();
    let scenario = Scenario::new(ScenarioName::NightFisheye, camera.clone(), 40, 15.0, 1).unwrap();
    let family = Family::Sectors.build(1.0).unwrap();
    let scene = scenario.scene(family.as_ref(), 1024);
    let renderer = Renderer::new(camera, 1);
    let frame = scenario.render_frame(20, &renderer, &scene).0;
    let mut half = GrayImage::new(0, 0);
    reduce2(&frame.view(), &mut half);
    let mut night = NightScratch::default();
    let mut g = c.benchmark_group("sectors_night");
    g.bench_function("reduce2_1280x1024", |b| {
        let mut out = GrayImage::new(0, 0);
        b.iter(|| reduce2(black_box(&frame.view()), &mut out))
    });
    g.bench_function("histogram_threshold_640x512", |b| {
        b.iter(|| {
            let t = threshold_of(black_box(&half.view()), 0, &mut night);
            binarise(&half.view(), t, &mut night);
        })
    });
    g.bench_function("local_threshold_640x512", |b| {
        b.iter(|| binarise_local(black_box(&half.view()), 31, 1.3, 6, &mut night))
    });
    g.bench_function("segment_640x512", |b| {
        binarise_local(&half.view(), 31, 1.3, 6, &mut night);
        b.iter(|| segment(1, 24, &mut night))
    });
    g.finish();
}

/// Frames of a flight at 1280×720 rendered for the family bench, and how many of them.
const FLIGHT_FRAMES: usize = 16;
/// Runs of each timed frame (its median is the frame's time).
const RUNS: usize = 7;

fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// The family end to end, per frame: tracked and acquired; by day at 1280×720, and at night
/// (`night-fisheye`, 1280×1024 through the 140° fisheye) by the night path and, for
/// comparison, the day path.
fn family(_c: &mut Criterion) {
    let library = GroundLibrary::locate(None).expect("data/ground");
    let day = CameraPreset::Phantom720;
    let fisheye = CameraPreset::Fisheye1280;
    type SceneRow<'a> = (
        &'a str,
        ScenarioName,
        Option<&'a str>,
        bool,
        CameraPreset,
        LightMode,
    );
    let scenes: [SceneRow; 8] = [
        (
            "landing-day",
            ScenarioName::LandingDay,
            None,
            true,
            day,
            LightMode::Day,
        ),
        (
            "hover-moving",
            ScenarioName::HoverMoving,
            None,
            true,
            day,
            LightMode::Day,
        ),
        (
            "hover-moving_gimp_rock",
            ScenarioName::HoverMoving,
            Some("gimp_rock.png"),
            true,
            day,
            LightMode::Day,
        ),
        (
            "hover-moving_mate_dune",
            ScenarioName::HoverMoving,
            Some("mate_dune.jpg"),
            true,
            day,
            LightMode::Day,
        ),
        (
            "empty",
            ScenarioName::Empty,
            None,
            false,
            day,
            LightMode::Day,
        ),
        (
            "night-fisheye_night",
            ScenarioName::NightFisheye,
            None,
            true,
            fisheye,
            LightMode::Night,
        ),
        (
            "night-fisheye_day-path",
            ScenarioName::NightFisheye,
            None,
            true,
            fisheye,
            LightMode::Day,
        ),
        (
            "night-fisheye_empty",
            ScenarioName::NightFisheye,
            None,
            false,
            fisheye,
            LightMode::Night,
        ),
    ];
    for (label, name, photo, marker, preset, light) in scenes {
        let camera = preset.camera().unwrap();
        let renderer = Renderer::new(camera.clone(), 1);
        let blank = GrayImage::from_fn(camera.width(), camera.height(), |_, _| 128);
        let mut scenario = Scenario::new(name, camera.clone(), FLIGHT_FRAMES, 15.0, 1).unwrap();
        scenario.marker_present = marker;
        let options = FamilyOptions {
            light,
            ..FamilyOptions::default()
        };
        let family = Family::Sectors.build_with(1.0, &options).unwrap();
        let mut scene = scenario.scene(family.as_ref(), 1024);
        if let Some(p) = photo {
            scene.ground_photo = Some(GroundPhoto::new(&library.load(p).unwrap(), 0.005));
        }
        let frames: Vec<GrayImage> = (0..FLIGHT_FRAMES)
            .map(|i| scenario.render_frame(i, &renderer, &scene).0)
            .collect();
        let mut det = Detector::new(family, camera.clone(), DetectorParams::default()).unwrap();
        let mut time = |before: &GrayImage, k: usize, found: &mut usize| {
            let mut t: Vec<f64> = (0..RUNS)
                .map(|_| {
                    det.detect(&before.view()).unwrap();
                    let start = Instant::now();
                    let r = det.detect(&frames[k].view()).unwrap();
                    let ms = start.elapsed().as_secs_f64() * 1e3;
                    *found += usize::from(r.detection.is_some());
                    ms
                })
                .collect();
            t.sort_by(f64::total_cmp);
            t[RUNS / 2]
        };
        let (mut tracked, mut acquired) = (Vec::new(), Vec::new());
        let (mut found_tracked, mut found_acquired) = (0, 0);
        for k in 1..FLIGHT_FRAMES {
            tracked.push(time(&frames[k - 1], k, &mut found_tracked));
            acquired.push(time(&blank, k, &mut found_acquired));
        }
        for v in [&mut tracked, &mut acquired] {
            v.sort_by(f64::total_cmp);
        }
        let spread = |v: &[f64]| {
            format!(
                "median {:.2}, p90 {:.2}, max {:.2}",
                quantile(v, 0.5),
                quantile(v, 0.9),
                v[v.len() - 1]
            )
        };
        let n = (FLIGHT_FRAMES - 1) * RUNS;
        eprintln!(
            "sectors/{label}_{}x{}: per frame ms tracked {} ({found_tracked}/{n} found); \
             acquired {} ({found_acquired}/{n} found)",
            camera.width(),
            camera.height(),
            spread(&tracked),
            spread(&acquired)
        );
    }
}

criterion_group!(benches, sectors, family);
criterion_main!(benches);
