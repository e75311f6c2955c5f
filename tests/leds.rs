//! The `leds` family on rendered flights (paper 002's IR-LED pattern through an ordinary
//! camera): every flight of the list found in at least 99% of its frames with the
//! accuracy of the issue, and no pattern in 300 frames of empty ground by day and by night
//! among lamps, a decoy of four lamps and sunlit glints.

use touchdown::detector::{Detector, DetectorParams};
use touchdown::geometry::transform::CameraMount;
use touchdown::markers::leds::DEFAULT_SIDE_M;
use touchdown::markers::{Family, NoteValue};
use touchdown::random::SplitMix64;
use touchdown::sim::{PointPattern, Renderer, Scenario, ScenarioName};

struct Score {
    frames: usize,
    found: usize,
    /// Detections more than the eval's rule (diag/8) from the true centre, or on empty ground.
    false_positives: usize,
    position_pct: Vec<f64>,
    rotation_deg: Vec<f64>,
    confidence: Vec<f64>,
}

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// A flight of `frames` frames; with `attitude_deg`, the detector is told "up" from the
/// vehicle's true roll and pitch each off by that much noise (σ, degrees), as `run` is from an
/// autopilot.
fn fly(
    name: ScenarioName,
    frames: usize,
    marker: bool,
    seed: u64,
    attitude_deg: Option<f64>,
) -> Score {
    let side = DEFAULT_SIDE_M;
    let family = Family::Leds.build(side).unwrap();
    let camera = name.camera_preset().camera().unwrap();
    let mut scenario = Scenario::new(name, camera.clone(), frames, 15.0, seed).unwrap();
    scenario.marker_present &= marker;
    let scene = scenario.scene(family.as_ref(), 64);
    let scene = scenario.with_points(scene, PointPattern::IrLeds, side);
    let renderer = Renderer::new(camera.clone(), 2);
    let mut det = Detector::new(family, camera, DetectorParams::default()).unwrap();
    let mut s = Score {
        frames,
        found: 0,
        false_positives: 0,
        position_pct: vec![],
        rotation_deg: vec![],
        confidence: vec![],
    };
    let mount = CameraMount::default();
    let mut noise = SplitMix64::new(seed ^ 0x5eed);
    for i in 0..frames {
        if let Some(sigma) = attitude_deg.map(f64::to_radians) {
            let ned = scenario.poses[i].body_ned(&mount);
            let mut jitter = || noise.gaussian() * sigma;
            let (roll, pitch) = (ned.roll + jitter(), ned.pitch + jitter());
            det.set_up_hint(Some(mount.up_in_camera(roll, pitch, ned.yaw)));
        }
        let (img, truth) = scenario.render_frame(i, &renderer, &scene);
        let r = det.detect(&img.view()).unwrap();
        let Some(d) = r.detection else { continue };
        let t = &scenario.poses[i];
        let near = truth
            .center_px
            .is_some_and(|c| (c - d.center_px).norm() <= truth.marker_diag_px / 8.0);
        if !(scenario.marker_present && near) {
            s.false_positives += 1;
            continue;
        }
        s.found += 1;
        let m = &d.estimate.marker_to_camera;
        s.position_pct
            .push(100.0 * (m.translation - t.translation).norm() / t.translation.norm());
        s.rotation_deg.push(m.rotation_error(t).to_degrees());
        if let Some(NoteValue::Number(c)) = r.notes.get("confidence") {
            s.confidence.push(c);
        }
    }
    s
}

#[test]
fn every_flight_is_found_in_99_percent_of_its_frames_with_no_false_pattern() {
    for name in [
        ScenarioName::LandingDay,
        ScenarioName::HoverMoving,
        ScenarioName::Night,
        ScenarioName::Dusk,
    ] {
        let s = fly(name, 100, true, 1, None);
        assert_eq!(s.false_positives, 0, "{name:?}");
        assert!(s.found >= 99, "{name:?}: {} of {}", s.found, s.frames);
        // Eq. 4's confidence is reported with every detection.
        assert_eq!(s.confidence.len(), s.found);
        assert!(s.confidence.iter().all(|c| (0.42..=1.0).contains(c)));
        let pos = median(&s.position_pct);
        assert!(
            pos <= 1.0,
            "{name:?}: median position error {pos}% of the range"
        );
        eprintln!(
            "{name:?}: {}/{} found, position {pos:.2}% of range, rotation {:.2}° (medians)",
            s.found,
            s.frames,
            median(&s.rotation_deg)
        );
    }
}

#[test]
fn no_pattern_on_empty_ground_among_lamps_and_glints_by_day_and_night() {
    for name in [ScenarioName::Empty, ScenarioName::Night] {
        let s = fly(name, 300, false, 2, None);
        assert_eq!(
            s.false_positives, 0,
            "{name:?}: {} of 300",
            s.false_positives
        );
    }
}

#[test]
fn with_the_autopilots_attitude_the_rotation_is_within_a_degree() {
    // Four points tens of pixels apart show the board's tilt barely (a degree moves them by
    // hundredths of a pixel at 5 m); an attitude good to half a degree fixes it, and the
    // image the yaw and the position.
    for name in [
        ScenarioName::LandingDay,
        ScenarioName::HoverMoving,
        ScenarioName::Night,
        ScenarioName::Dusk,
    ] {
        let s = fly(name, 100, true, 1, Some(0.5));
        assert_eq!(s.false_positives, 0, "{name:?}");
        assert!(s.found >= 99, "{name:?}: {} of {}", s.found, s.frames);
        let (pos, rot) = (median(&s.position_pct), median(&s.rotation_deg));
        eprintln!(
            "{name:?} with attitude: {}/{} found, position {pos:.2}% of range, rotation {rot:.2}° (medians)",
            s.found, s.frames
        );
        assert!(
            pos <= 1.0,
            "{name:?}: median position error {pos}% of the range"
        );
        assert!(rot <= 1.0, "{name:?}: median rotation error {rot}°");
    }
}
