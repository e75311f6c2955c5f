//! The `balls` family on rendered flights through paper 002's camera (640×480, 48° across the
//! diagonal), in RGB and the raw mosaic: found in the frames where the pattern is 1–6 m away,
//! and no pattern among orange things (a ball, three in a row, cones, leaves, a decoy of four)
//! on empty ground or in the clutter flight.

mod common;

use common::{median, Flight, Score};
use touchdown::detector::{Detector, DetectorParams};
use touchdown::markers::balls::DEFAULT_SIDE_M;
use touchdown::markers::Family;
use touchdown::sim::{CameraPreset, ColorMode, PointPattern, Renderer, Scenario, ScenarioName};

fn fly(name: ScenarioName, frames: usize, marker: bool, seed: u64, mode: ColorMode) -> Score {
    fly_over(name, frames, marker, seed, mode, None)
}

/// A flight through paper 002's camera, counted 1–6 m away, over a photographed ground from
/// `data/ground` when `photo` is given.
fn fly_over(
    name: ScenarioName,
    frames: usize,
    marker: bool,
    seed: u64,
    mode: ColorMode,
    photo: Option<&str>,
) -> Score {
    common::fly(&Flight {
        family: Family::Balls,
        pattern: Some(PointPattern::Balls),
        side_m: DEFAULT_SIDE_M,
        camera: CameraPreset::Firefly640.camera().unwrap(),
        scenario: name,
        frames,
        marker,
        seed,
        mode,
        photo,
        counted: &|range| (1.0..=6.0).contains(&range),
        cast: None,
    })
}

#[test]
fn the_pattern_is_found_at_1_to_6_m_by_day_and_dusk_in_rgb_and_the_mosaic() {
    for name in [ScenarioName::LandingDay, ScenarioName::Dusk] {
        for mode in [ColorMode::Rgb, ColorMode::Bayer] {
            let s = fly(name, 100, true, 1, mode);
            let recall = s.recall();
            eprintln!("{name:?} {mode:?}: {}", s.summary());
            assert!(s.in_range >= 30, "{name:?}: {} frames in range", s.in_range);
            assert_eq!(s.false_positives, 0, "{name:?} {mode:?}");
            assert!(recall >= 0.99, "{name:?} {mode:?}: recall {recall}");
            let pos = median(&s.position_pct);
            assert!(pos <= 1.0, "{name:?} {mode:?}: position {pos}%");
            // Issue 27: 1.5°. With no attitude given, the mosaic's median is near it (1.3–1.4°
            // here): some of its frames 5–7 m away take the pose mirrored in tilt.
            let rot = median(&s.rotation_deg);
            assert!(rot <= 1.5, "{name:?} {mode:?}: rotation {rot}°");
        }
    }
}

#[test]
fn the_pattern_is_found_over_photographed_ground_in_the_mosaic() {
    // A mosaic's cells take false colours at a photographed texture's edges: specks of orange
    // that once filled the region list before the scan reached the balls (10 of 45 frames
    // found over gimp_rock).
    for photo in ["gimp_rock.png", "mate_dune.jpg"] {
        for mode in [ColorMode::Rgb, ColorMode::Bayer] {
            let s = fly_over(ScenarioName::LandingDay, 60, true, 3, mode, Some(photo));
            let recall = s.recall();
            eprintln!("{photo} {mode:?}: {}", s.summary());
            assert!(s.in_range >= 20, "{photo}: {} frames in range", s.in_range);
            assert_eq!(s.false_positives, 0, "{photo} {mode:?}");
            assert!(recall >= 0.99, "{photo} {mode:?}: recall {recall}");
            assert!(median(&s.position_pct) <= 1.0, "{photo} {mode:?}");
        }
    }
}

#[test]
fn no_pattern_among_orange_things_on_empty_ground() {
    for mode in [ColorMode::Rgb, ColorMode::Bayer] {
        let s = fly(ScenarioName::Empty, 300, false, 2, mode);
        assert_eq!(s.false_positives, 0, "{mode:?}");
    }
}

#[test]
fn motion_blur_and_the_clutter_flight_give_no_false_pattern() {
    // Issue 27: 95% under blur (a streak is placed by its photosites along its sweep).
    for (name, mode, least) in [
        (ScenarioName::Blur, ColorMode::Bayer, 0.95),
        (ScenarioName::Blur, ColorMode::Rgb, 0.95),
        (ScenarioName::Clutter, ColorMode::Bayer, 0.99),
    ] {
        let s = fly(name, 100, true, 1, mode);
        let recall = s.recall();
        eprintln!("{name:?} {mode:?}: {}", s.summary());
        assert_eq!(s.false_positives, 0, "{name:?} {mode:?}");
        assert!(recall >= least, "{name:?} {mode:?}: recall {recall}");
    }
}

/// Each keypoint's error against the true ball centre's image, pixels, over the frames of
/// the `touchdown` flight (down to 0.3 m) through a 75° lens in which the whole pattern is at
/// most `max_range_m` away, with and without the sphere correction.
fn close_range_errors(max_range_m: f64, sphere_correction: bool) -> Vec<f64> {
    use touchdown::markers::balls::{BallMarker, BallParams};
    let side = DEFAULT_SIDE_M;
    let camera = CameraPreset::Global640.camera().unwrap();
    let family = Family::Balls.build(side).unwrap();
    let scenario = Scenario::new(ScenarioName::Touchdown, camera.clone(), 150, 15.0, 4).unwrap();
    let scene = scenario.scene(family.as_ref(), 64);
    let scene = scenario.with_points(scene, PointPattern::Balls, side);
    let renderer = Renderer::new(camera.clone(), 2);
    let params = BallParams {
        sphere_correction,
        ..BallParams::default()
    };
    let marker = touchdown::markers::plug(BallMarker::new(side, params).unwrap());
    let mut det = Detector::new(marker, camera.clone(), DetectorParams::default()).unwrap();
    let mut errors = Vec::new();
    for i in 0..scenario.poses.len() {
        let t = &scenario.poses[i];
        if t.translation.norm() > max_range_m {
            continue;
        }
        let (img, truth) = scenario.render_frame_as(i, &renderer, &scene, ColorMode::Rgb);
        if truth.visible_fraction < 1.0 {
            continue;
        }
        let r = det.detect_frame(&img.view_as(ColorMode::Rgb)).unwrap();
        let Some(d) = r.detection else { continue };
        for k in d.keypoints.iter() {
            let seen = camera.project(&t.apply(&k.marker_m)).unwrap();
            errors.push((seen - k.image_px).norm());
        }
    }
    errors
}

#[test]
fn the_sphere_correction_places_the_balls_better_at_close_range() {
    // A ball's outline is the image of a cone tangent to it, whose centre lies outward of the
    // image of the ball's centre: by about f·tanθ·(ρ/D)², a few tenths of a pixel here below
    // 1.2 m on a wide lens.
    let with = close_range_errors(1.2, true);
    let without = close_range_errors(1.2, false);
    assert!(with.len() >= 40, "{} keypoints", with.len());
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    eprintln!(
        "close range, {} keypoints: error mean {:.3} px, median {:.3} px with the correction; {:.3} / {:.3} px without",
        with.len(),
        mean(&with),
        median(&with),
        mean(&without),
        median(&without)
    );
    assert!(median(&with) < median(&without));
}
