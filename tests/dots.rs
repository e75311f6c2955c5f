//! The `dots` family (paper 004's red, green, blue and yellow circles on an A4 sheet) on
//! rendered flights in RGB: found wherever each dot is at least 3 px in radius and the whole
//! sheet in view, and no pattern on empty ground or in the clutter flight.

mod common;

use common::{median, Flight, Score};
use touchdown::detector::{Detector, DetectorParams};
use touchdown::markers::dots::{DotLayout, DEFAULT_SIDE_M};
use touchdown::markers::Family;
use touchdown::sim::{CameraPreset, ColorMode, PointPattern, Renderer, Scenario, ScenarioName};

/// A flight at 1280×720, counted where each dot is at least 3 px in radius (the grid's floor
/// with a margin).
fn fly(name: ScenarioName, frames: usize, marker: bool, seed: u64) -> Score {
    let camera = CameraPreset::Phantom720.camera().unwrap();
    let far = camera.fx()
        * DotLayout {
            side_m: DEFAULT_SIDE_M,
        }
        .dot_radius_m()
        / 3.0;
    common::fly(&Flight {
        family: Family::Dots,
        pattern: PointPattern::Dots,
        side_m: DEFAULT_SIDE_M,
        camera,
        scenario: name,
        frames,
        marker,
        seed,
        mode: ColorMode::Rgb,
        photo: None,
        counted: &|range| range <= far,
    })
}

#[test]
fn the_sheet_is_found_on_the_landing_and_the_moving_hover() {
    for name in [ScenarioName::LandingDay, ScenarioName::HoverMoving] {
        let s = fly(name, 60, true, 1);
        let recall = s.recall();
        eprintln!("{name:?}: {}", s.summary());
        assert!(s.in_range >= 15, "{name:?}: {} frames in range", s.in_range);
        assert_eq!(s.false_positives, 0, "{name:?}");
        assert!(recall >= 0.99, "{name:?}: recall {recall}");
        assert!(median(&s.position_pct) <= 1.0, "{name:?}");
    }
}

#[test]
fn no_sheet_on_empty_ground_or_in_the_clutter_flight() {
    let s = fly(ScenarioName::Empty, 150, false, 2);
    assert_eq!(s.false_positives, 0, "empty");
    let s = fly(ScenarioName::Clutter, 60, true, 1);
    eprintln!("Clutter: {}", s.summary());
    assert_eq!(s.false_positives, 0, "clutter");
}

#[test]
fn the_papers_camera_gives_the_height_within_the_issues_bound() {
    // Paper 004's camera (3280×2464, 62.2° × 48.8°) over the sheet 2.5 m below, slid and spun
    // under the vehicle: the height (the camera's distance along the sheet's normal) within
    // 0.3% (issue 28; the paper: "within about 2%").
    let side = DEFAULT_SIDE_M;
    let family = Family::Dots.build(side).unwrap();
    let camera = CameraPreset::Picam8mp.camera().unwrap();
    let scenario = Scenario::new(ScenarioName::HoverMoving, camera.clone(), 4, 15.0, 1).unwrap();
    let scene = scenario.scene(family.as_ref(), 64);
    let scene = scenario.with_points(scene, PointPattern::Dots, side);
    let renderer = Renderer::new(camera.clone(), 1);
    let mut det = Detector::new(family, camera, DetectorParams::default()).unwrap();
    let mut errors = Vec::new();
    for i in 0..scenario.poses.len() {
        let (img, _) = scenario.render_frame_as(i, &renderer, &scene, ColorMode::Rgb);
        let r = det.detect_frame(&img.view_as(ColorMode::Rgb)).unwrap();
        let d = r.detection.unwrap_or_else(|| panic!("frame {i}"));
        let t = &scenario.poses[i];
        // The height: the camera's distance from the sheet's plane.
        let height =
            |m: &touchdown::geometry::MarkerToCamera| (m.rotation.inverse() * (-m.translation)).z;
        let truth = height(t);
        errors.push(100.0 * (height(&d.estimate.marker_to_camera) - truth).abs() / truth);
    }
    eprintln!("picam8mp hover: height error {errors:?} %");
    assert!(median(&errors) <= 0.3, "{errors:?}");
}
