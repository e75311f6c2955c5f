//! The `sectors` family (paper 001's fan marker) on rendered flights: found and measured on the
//! day flights (centre, direction and pose within the targets), over photographed
//! ground too; no marker on empty ground and none taken among the clutter flight's toy copies
//! (a half copy and a 0.4-scale copy of the print beside it).

mod common;

use common::{median, Flight, Score};
use touchdown::detector::{Detector, DetectorParams};
use touchdown::geometry::Camera;
use touchdown::markers::Family;
use touchdown::sim::{CameraPreset, ColorMode, Renderer, Scenario, ScenarioName};

/// A flight of the 1 m marker through `camera`, every frame with the whole marker in view
/// counted.
fn fly(
    name: ScenarioName,
    camera: Camera,
    frames: usize,
    marker: bool,
    photo: Option<&str>,
) -> Score {
    common::fly(&Flight {
        family: Family::Sectors,
        pattern: None,
        side_m: 1.0,
        camera,
        scenario: name,
        frames,
        marker,
        seed: 1,
        mode: ColorMode::Gray,
        photo,
        counted: &|_| true,
        cast: None,
    })
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Logs the flight's score, with the centre's and direction's errors.
fn log(what: &str, s: &Score) {
    eprintln!(
        "{what}: {}; centre {:.3} px median, {:.3} mean; direction {:.3}° median",
        s.summary(),
        median(&s.centre_px),
        mean(&s.centre_px),
        median(&s.direction_deg)
    );
}

/// The day targets: recall ≥ 99%, no false marker, the centre within 0.5 px (median)
/// and 1 px (mean), the direction within 0.3°, the position within 1% of the range and the
/// rotation within 1° (medians).
fn assert_day_targets(what: &str, s: &Score) {
    log(what, s);
    assert!(s.in_range >= 30, "{what}: {} frames counted", s.in_range);
    assert_eq!(s.false_positives, 0, "{what}");
    assert!(s.recall() >= 0.99, "{what}: recall {}", s.recall());
    assert!(median(&s.centre_px) <= 0.5, "{what}: centre");
    assert!(mean(&s.centre_px) <= 1.0, "{what}: centre mean");
    assert!(median(&s.direction_deg) <= 0.3, "{what}: direction");
    assert!(median(&s.position_pct) <= 1.0, "{what}: position");
    assert!(median(&s.rotation_deg) <= 1.0, "{what}: rotation");
}

#[test]
fn the_marker_is_found_and_measured_on_the_day_flights() {
    let camera = CameraPreset::Global640.camera().unwrap();
    for name in [
        ScenarioName::LandingDay,
        ScenarioName::Dusk,
        ScenarioName::HoverMoving,
    ] {
        let s = fly(name, camera.clone(), 60, true, None);
        assert_day_targets(&format!("{name:?}"), &s);
    }
}

#[test]
fn the_marker_is_found_over_photographed_ground() {
    // The hover with the marker slid and spun under the vehicle (paper 001's sub-database 2)
    // at 1280×720 over three photographs: at 2.5 m, and at 10 m (`hover-real`: the marker about
    // 60 px across, found by zone 1's rings on the half frame).
    let camera = CameraPreset::Phantom720.camera().unwrap();
    for photo in ["gimp_rock.png", "mate_dune.jpg", "gimp_brick.png"] {
        for name in [ScenarioName::HoverMoving, ScenarioName::HoverReal] {
            let s = fly(name, camera.clone(), 30, true, Some(photo));
            assert_day_targets(&format!("{name:?} over {photo}"), &s);
        }
    }
}

#[test]
fn no_marker_on_empty_ground_and_no_toy_copy_taken_for_it() {
    let camera = CameraPreset::Global640.camera().unwrap();
    let s = fly(ScenarioName::Empty, camera.clone(), 300, false, None);
    assert_eq!(s.false_positives, 0, "empty");
    // The clutter flight: the marker with a half copy and a 0.4-scale copy of it 1.2 to 2.7 m
    // away, a ring, a disc, a block "H" and a checker print.
    let s = fly(ScenarioName::Clutter, camera.clone(), 60, true, None);
    log("Clutter", &s);
    assert_eq!(s.false_positives, 0, "clutter");
    assert!(s.recall() >= 0.99, "clutter: recall {}", s.recall());
    // The toys without the marker, with the altitude known (paper 001 starts from the GPS
    // altitude): neither copy is it. (Without it, the 0.4-scale copy is the marker 2.5 times
    // as far away, to any camera.)
    let mut scenario = Scenario::new(ScenarioName::Clutter, camera.clone(), 60, 15.0, 1).unwrap();
    scenario.marker_present = false;
    let family = Family::Sectors.build(1.0).unwrap();
    let scene = scenario.scene(family.as_ref(), 64);
    let renderer = Renderer::new(camera.clone(), 2);
    let mut det = Detector::new(family, camera, DetectorParams::default()).unwrap();
    let mut false_positives = 0;
    for i in 0..scenario.poses.len() {
        let (img, _) = scenario.render_frame(i, &renderer, &scene);
        let pose = &scenario.poses[i];
        // The camera's height over the ground: its centre in the marker (ground) frame.
        let height = -(pose.rotation.inverse() * pose.translation).z;
        det.set_altitude_hint(Some(height));
        false_positives += usize::from(det.detect(&img.view()).unwrap().detection.is_some());
    }
    assert_eq!(false_positives, 0, "clutter without the marker");
}

#[test]
fn blur_and_occlusion() {
    let camera = CameraPreset::Global640.camera().unwrap();
    let s = fly(ScenarioName::Blur, camera.clone(), 60, true, None);
    log("Blur", &s);
    assert_eq!(s.false_positives, 0, "blur");
    assert!(s.recall() >= 0.95, "blur: recall {}", s.recall());
    let s = fly(ScenarioName::Occlusion, camera, 60, true, None);
    log("Occlusion", &s);
    assert_eq!(s.false_positives, 0, "occlusion");
    assert!(s.recall() >= 0.95, "occlusion: recall {}", s.recall());
}

#[test]
fn the_tilted_marker_is_read_square_on() {
    // Seen 20° to 50° from the vertical the circles about the centre leave zone 2; tracked, the
    // frame is resampled square-on through the last pose first. `oblique` at 640×480 and the
    // real-ground `oblique-far` (12 m to 9 m away, 30° to 50°, about 60 px) at 1280×720.
    let s = fly(
        ScenarioName::Oblique,
        CameraPreset::Global640.camera().unwrap(),
        60,
        true,
        None,
    );
    assert_day_targets("Oblique", &s);
    let s = fly(
        ScenarioName::ObliqueFar,
        CameraPreset::Phantom720.camera().unwrap(),
        40,
        true,
        None,
    );
    assert_day_targets("ObliqueFar", &s);
}
