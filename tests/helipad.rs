//! The `helipad` family on rendered flights: day and night descents, the oblique approach,
//! look-alikes and empty ground. The "H" is symmetric under a half turn, so rotations and
//! directions are compared up to 180° (with `--track` the detector keeps one of the two).

use nalgebra::Vector3;
use touchdown::detector::{Detector, DetectorParams};
use touchdown::geometry::AltitudePhase;
use touchdown::geometry::MarkerToCamera;
use touchdown::markers::helipad::{HelipadScratch, PoseMethod};
use touchdown::markers::{
    plug, AnyFamily, Family, FamilyOptions, HelipadMarker, HelipadParams, LightMode,
};
use touchdown::sim::{CameraPreset, Renderer, Scenario, ScenarioName};

/// Rotation error up to the half turn about the marker's normal, degrees.
fn rotation_error_deg(est: &MarkerToCamera, truth: &MarkerToCamera) -> f64 {
    est.symmetric_rotation_error(truth, 2).to_degrees()
}

/// (true positives, positives, true negatives, negatives) of a classifier that `says` whether
/// each sample's input is the positive class.
fn confusion(
    samples: &[touchdown::training::helipad::Sample],
    mut says: impl FnMut(&[f32]) -> bool,
) -> (usize, usize, usize, usize) {
    let (mut tp, mut pos, mut tn, mut neg) = (0, 0, 0, 0);
    for x in samples {
        let yes = says(&x.input);
        if x.marker {
            pos += 1;
            tp += usize::from(yes);
        } else {
            neg += 1;
            tn += usize::from(!yes);
        }
    }
    (tp, pos, tn, neg)
}

/// The committed weights reached 0.940 on the trainer's own 600 held-out renders (0.950 on
/// this test's set); this is the floor on another held-out set.
const MIN_VALIDATOR_ACCURACY: f64 = 0.88;

/// Floors for the committed component classifier on held-out views (percent); it measured
/// 48/53 letters and 397/408 other components at the default threshold 0.2.
const MIN_LETTER_RECALL_PCT: usize = 88;
const MIN_OTHER_REJECTED_PCT: usize = 95;

struct Score {
    visible: usize,
    found: usize,
    false_positives: usize,
    position_pct: Vec<f64>,
    rotation_deg: Vec<f64>,
    center_px: Vec<f64>,
    phases: Vec<Option<AltitudePhase>>,
    lights: Vec<Option<LightMode>>,
    methods: Vec<Option<PoseMethod>>,
    /// Angle between the found and the true marker normal, degrees.
    normal_deg: Vec<f64>,
}

/// No false positive, and at least 90% of the frames that show the marker found.
fn assert_most_found_none_false(s: &Score) {
    assert_eq!(s.false_positives, 0);
    assert!(
        s.found * 10 >= s.visible * 9,
        "{} of {}",
        s.found,
        s.visible
    );
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn fly(name: ScenarioName, frames: &[usize], total: usize, light: LightMode) -> Score {
    let options = FamilyOptions {
        light,
        ..FamilyOptions::default()
    };
    let family = Family::Helipad.build_with(1.0, &options).expect("family");
    fly_family(name, frames, total, family, Up::Unknown)
}

/// What the detector is told of "up" (the marker's normal in the camera) on each frame.
#[derive(Clone, Copy, PartialEq)]
enum Up {
    /// Nothing.
    Unknown,
    /// The true normal, as a perfect attitude source would give it.
    Truth,
    /// The true normal mirrored about the line of sight: the planar ambiguity's other normal.
    Mirrored,
}

fn fly_family(
    name: ScenarioName,
    frames: &[usize],
    total: usize,
    family: Box<dyn AnyFamily>,
    up: Up,
) -> Score {
    let camera = CameraPreset::Global640.camera().expect("camera");
    let scenario = Scenario::new(name, camera.clone(), total, 15.0, 1).expect("scenario");
    let scene = scenario.scene(family.as_ref(), 1024);
    let renderer = Renderer::new(camera.clone(), 2);
    let mut detector = Detector::new(family, camera, DetectorParams::default()).expect("detector");
    let mut s = Score {
        visible: 0,
        found: 0,
        false_positives: 0,
        position_pct: Vec::new(),
        rotation_deg: Vec::new(),
        center_px: Vec::new(),
        phases: Vec::new(),
        lights: Vec::new(),
        methods: Vec::new(),
        normal_deg: Vec::new(),
    };
    for &i in frames {
        let (image, truth) = scenario.render_frame(i, &renderer, &scene);
        let normal = scenario.poses[i].rotation * Vector3::z();
        let sight = scenario.poses[i].translation.normalize();
        detector.set_up_hint(match up {
            Up::Unknown => None,
            Up::Truth => Some(normal),
            Up::Mirrored => Some(2.0 * sight * sight.dot(&normal) - normal),
        });
        let r = detector.detect(&image.view()).expect("frame");
        let notes = detector
            .family_scratch::<HelipadScratch>()
            .expect("helipad")
            .notes;
        s.phases.push(notes.altitude_phase);
        s.methods.push(notes.pose_method);
        s.lights.push(notes.light);
        if truth.detected {
            s.visible += 1;
        }
        let Some(d) = r.detection else { continue };
        let Some(c) = truth.center_px.filter(|_| truth.detected) else {
            s.false_positives += 1;
            continue;
        };
        let cle = (d.center_px - c).norm();
        if cle > truth.marker_diag_px / 8.0 {
            s.false_positives += 1;
            continue;
        }
        s.found += 1;
        let pose = &scenario.poses[i];
        let est = d.estimate.marker_to_camera;
        s.center_px.push(cle);
        s.position_pct
            .push(100.0 * (est.translation - pose.translation).norm() / pose.range_m());
        s.rotation_deg.push(rotation_error_deg(&est, pose));
        s.normal_deg
            .push((est.rotation * Vector3::z()).angle(&normal).to_degrees());
    }
    s
}

#[test]
fn day_descent_is_found_and_accurate() {
    let frames: Vec<usize> = (0..60).step_by(4).collect();
    let mut s = fly(ScenarioName::LandingDay, &frames, 60, LightMode::Auto);
    eprintln!(
        "day: {}/{} found, position median {:.3}%, rotation median {:.3}°, centre median {:.3} px",
        s.found,
        s.visible,
        median(&mut s.position_pct),
        median(&mut s.rotation_deg),
        median(&mut s.center_px)
    );
    assert_most_found_none_false(&s);
    assert!(median(&mut s.position_pct) < 0.5);
    assert!(median(&mut s.rotation_deg) < 1.0);
    assert!(median(&mut s.center_px) < 0.5);
    assert!(s.lights.iter().all(|l| *l == Some(LightMode::Day)));
    // Altitude phases follow the descent from 10 m once the pad has been seen.
    assert_eq!(s.phases.last(), Some(&Some(AltitudePhase::Descending)));
    assert!(s.phases.contains(&Some(AltitudePhase::Approaching)));
}

#[test]
fn the_rings_conic_alone_gives_the_pose() {
    // Paper 002's pose: the ring's conic for the centre and the normal, the letter for the
    // yaw, the normal's sign from "up". On 90 frames it measured 90 found, median position
    // error 0.11% of the range, rotation 1.44° (the conic's normal is the weak part: nearly
    // face-on, the ellipse's small eccentricity sets the tilt).
    let params = HelipadParams {
        conic_only: true,
        ..HelipadParams::default()
    };
    let family = plug(HelipadMarker::new(1.0, params).expect("family"));
    let frames: Vec<usize> = (0..60).step_by(4).collect();
    let mut s = fly_family(ScenarioName::LandingDay, &frames, 60, family, Up::Truth);
    let (pos, rot) = (median(&mut s.position_pct), median(&mut s.rotation_deg));
    eprintln!(
        "conic: {}/{} found, position median {pos:.3}%, rotation median {rot:.2}°",
        s.found, s.visible
    );
    assert_most_found_none_false(&s);
    assert!(s.methods.iter().flatten().all(|m| *m == PoseMethod::Conic));
    // Issue 5's day accuracy target.
    assert!(pos < 1.5, "{pos}");
    assert!(rot < 4.0, "{rot}");
}

#[test]
fn up_from_the_attitude_settles_the_planar_ambiguity() {
    // 10 m to 7 m, where the "H" is 30–45 px high and the two poses of the plane can fit its
    // corners about as well: told the true "up", the detector takes the right one; told the
    // mirrored one, the wrong one where they are ambiguous, which shows that the hint decides.
    // Measured (29 of 30 found each time), normals more than 12° off: 1 without a hint
    // (21.7°), none with the true one (worst 10.3°, the corners' own noise at 10 m), 11 with
    // the mirrored one.
    let frames: Vec<usize> = (0..30).collect();
    let worst = |up: Up| {
        let family = Family::Helipad.build(1.0).expect("family");
        let s = fly_family(ScenarioName::LandingDay, &frames, 90, family, up);
        let over = s.normal_deg.iter().filter(|a| **a > 12.0).count();
        (
            s.found,
            over,
            s.normal_deg.iter().copied().fold(0.0, f64::max),
        )
    };
    let (unknown, truth, mirrored) = (worst(Up::Unknown), worst(Up::Truth), worst(Up::Mirrored));
    eprintln!("found, normals over 12°, worst normal: unknown {unknown:?}, truth {truth:?}, mirrored {mirrored:?}");
    assert!(truth.0 >= 28 && unknown.0 >= 28);
    assert!(truth.1 <= unknown.1, "{truth:?} vs {unknown:?}");
    assert_eq!(truth.1, 0, "{truth:?}");
    assert!(mirrored.1 >= truth.1 + 3, "{mirrored:?} vs {truth:?}");
}

#[test]
fn the_first_frames_at_10_m_are_found() {
    // 9.9 m down to 9.6 m of the 90-frame descent: after the first frame the altitude is known,
    // and the Approaching phase's narrow threshold window rounds off a corner of the letter by
    // pixels (5 px at frame 2 of the demo's render); the corners are then placed by the
    // letter's homography.
    let s = fly(ScenarioName::LandingDay, &[1, 2, 3, 4], 90, LightMode::Day);
    assert_eq!(s.false_positives, 0);
    assert_eq!((s.found, s.visible), (4, 4));
}

#[test]
fn night_descent_is_enhanced_and_found() {
    // The whole descent (10 m to 1.2 m) at 5 lx: at 10 m the ring is 2.4 px wide on this camera,
    // and paper 003's smoothing, which the detector keeps for nearer frames, smears it away.
    let frames: Vec<usize> = (0..60).step_by(3).collect();
    let mut s = fly(ScenarioName::Night, &frames, 60, LightMode::Auto);
    eprintln!(
        "night: {}/{} found, position median {:.3}%, rotation median {:.3}°",
        s.found,
        s.visible,
        median(&mut s.position_pct),
        median(&mut s.rotation_deg)
    );
    assert!(s.lights.iter().all(|l| *l == Some(LightMode::Night)));
    assert_eq!(s.false_positives, 0);
    assert!(
        s.found * 20 >= s.visible * 19,
        "{} of {}",
        s.found,
        s.visible
    );
    assert!(median(&mut s.position_pct) < 0.5);
    assert!(median(&mut s.rotation_deg) < 1.0);
}

#[test]
fn oblique_approach_is_found() {
    let frames: Vec<usize> = (0..40).step_by(4).collect();
    let mut s = fly(ScenarioName::Oblique, &frames, 40, LightMode::Day);
    eprintln!("oblique: {}/{} found", s.found, s.visible);
    assert_eq!(s.false_positives, 0);
    assert!(
        s.found * 10 >= s.visible * 8,
        "{} of {}",
        s.found,
        s.visible
    );
    assert!(median(&mut s.position_pct) < 1.0);
}

#[test]
fn nothing_on_empty_ground_or_among_look_alikes() {
    let frames: Vec<usize> = (0..30).step_by(3).collect();
    let s = fly(ScenarioName::Empty, &frames, 30, LightMode::Auto);
    assert_eq!(s.found + s.false_positives, 0);
    // The clutter scenario strews a half copy, a 0.4-scale copy, a ring, a disc, a block "H" and
    // a checker around the pad: only the pad itself may be reported.
    let s = fly(ScenarioName::Clutter, &[0, 4, 8, 12], 40, LightMode::Auto);
    eprintln!("clutter: {} found, {} false", s.found, s.false_positives);
    assert_eq!(s.false_positives, 0);
    assert!(s.found >= 2, "{} found", s.found);
}

#[test]
fn committed_validator_classifies_held_out_renders() {
    use touchdown::markers::helipad::cnn::{Validator, ValidatorScratch};
    use touchdown::training::helipad::render_samples;
    let v = Validator::embedded().expect("committed weights load");
    let bytes = v.to_bytes();
    assert!(bytes.len() < 1 << 20, "{} bytes", bytes.len());
    assert_eq!(Validator::from_bytes(&bytes).expect("round trip"), v);
    assert!(Validator::from_bytes(&bytes[..bytes.len() - 4]).is_err());
    // A seed the trainer never used (it renders from 3 and 3 + 1000003).
    let samples = render_samples(200, 424_242);
    let mut s = ValidatorScratch::default();
    let (tp, pos, tn, neg) =
        confusion(&samples, |input| v.marker_probability(input, &mut s) >= 0.5);
    let acc = (tp + tn) as f64 / samples.len() as f64;
    eprintln!("validator: {tp}/{pos} pads, {tn}/{neg} others, accuracy {acc:.3}");
    assert!(acc >= MIN_VALIDATOR_ACCURACY, "accuracy {acc:.3}");
}

#[test]
fn committed_letter_classifier_tells_the_h_among_components() {
    use touchdown::markers::helipad::ann::LetterClassifier;
    use touchdown::training::helipad::render_letter_samples;
    let c = LetterClassifier::embedded().expect("committed weights load");
    assert_eq!(
        LetterClassifier::from_bytes(&c.to_bytes()).expect("round trip"),
        c
    );
    // Views from a seed the trainer never used.
    let samples = render_letter_samples(150, 515_151);
    let threshold = HelipadParams::default().min_letter_probability;
    let (tp, pos, tn, neg) = confusion(&samples, |input| {
        c.letter_probability(input) as f64 >= threshold
    });
    eprintln!("letter classifier: {tp}/{pos} letters, {tn}/{neg} other components");
    assert!(pos >= 40 && neg >= 100, "{pos} letters, {neg} others");
    assert!(
        tp * 100 >= pos * MIN_LETTER_RECALL_PCT,
        "{tp} of {pos} letters"
    );
    assert!(
        tn * 100 >= neg * MIN_OTHER_REJECTED_PCT,
        "{tn} of {neg} others"
    );
}

#[test]
fn the_night_fisheye_approach_at_12_m_is_found_frame_after_frame() {
    // Paper 003's case over photographed ground: about 5 lx through the 140° fisheye with
    // strong noise, 12 m up; one detector over the frames in order, as `detect` runs a
    // flight (each detection's altitude sets the next frame's phase).
    let camera = CameraPreset::Fisheye1280.camera().unwrap();
    let sc = Scenario::new(ScenarioName::NightFisheye, camera.clone(), 45, 15.0, 1).unwrap();
    let family = Family::Helipad.build(1.0).unwrap();
    let scene = sc.scene(family.as_ref(), 2048);
    let renderer = Renderer::new(camera.clone(), 2);
    let mut det = Detector::new(family, camera, DetectorParams::default()).unwrap();
    let mut found = 0;
    for i in 0..8 {
        let (img, truth) = sc.render_frame(i, &renderer, &scene);
        assert!(
            truth.detected && sc.poses[i].translation.z > 11.0,
            "frame {i}"
        );
        let d = det.detect(&img.view()).unwrap().detection;
        if let Some(d) = d {
            let err = (d.center_px - truth.center_px.unwrap()).norm();
            assert!(err < 3.0, "frame {i}: {err} px off");
            found += 1;
        }
    }
    assert!(found >= 6, "{found} of 8 frames at 12 m found");
}
