//! The `dots` family (paper 004's red, green, blue and yellow circles on an A4 sheet) on
//! rendered flights in RGB (the renderer's coloured posters about the sheet): found wherever
//! each dot is at least 3 px in radius and the whole sheet in view, and no pattern on empty
//! ground or in the clutter flight; the pose's covariance honest; through a warm and a cool
//! white balance; the gyro's yaw drift corrected through `run`.

mod common;

use common::{median, Flight, Score};
use touchdown::detector::{Detector, DetectorParams};
use touchdown::markers::dots::{DotLayout, DEFAULT_SIDE_M};
use touchdown::markers::Family;
use touchdown::sim::{CameraPreset, ColorMode, PointPattern, Renderer, Scenario, ScenarioName};

/// A flight at 1280×720, counted where each dot is at least 3 px in radius (the grid's floor
/// with a margin).
fn fly(name: ScenarioName, frames: usize, marker: bool, seed: u64) -> Score {
    fly_cast(name, frames, marker, seed, None)
}

/// [`fly`] through a camera whose white balance is off by `cast`.
fn fly_cast(
    name: ScenarioName,
    frames: usize,
    marker: bool,
    seed: u64,
    cast: Option<[f64; 3]>,
) -> Score {
    let camera = CameraPreset::Phantom720.camera().unwrap();
    let far = camera.fx()
        * DotLayout {
            side_m: DEFAULT_SIDE_M,
        }
        .dot_radius_m()
        / 3.0;
    common::fly(&Flight {
        family: Family::Dots,
        pattern: Some(PointPattern::Dots),
        side_m: DEFAULT_SIDE_M,
        camera,
        scenario: name,
        frames,
        marker,
        seed,
        mode: ColorMode::Rgb,
        photo: None,
        counted: &|range| range <= far,
        cast,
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
        // The covariance from the LM's Jacobian is honest: the position's error in units of
        // it is χ² with 3 degrees of freedom (median 2.37, 7.81 at 95%), here within a factor
        // of 3 (√3 in σ), and rarely far beyond.
        let nees = median(&s.position_nees);
        let beyond = s.position_nees.iter().filter(|&&e| e > 3.0 * 7.81).count();
        eprintln!("{name:?}: NEES median {nees:.2}, {beyond} over 3 × the 95% bound");
        assert_eq!(
            s.position_nees.len(),
            s.found,
            "{name:?}: a detection without covariance"
        );
        assert!(
            (2.37 / 3.0..=2.37 * 3.0).contains(&nees),
            "{name:?}: NEES {nees}"
        );
        assert!(beyond * 10 <= s.found, "{name:?}: {beyond} far beyond");
    }
}

#[test]
fn no_sheet_on_empty_ground_or_in_the_clutter_flight() {
    // The empty descent's 300 frames hold the renderer's coloured posters
    // (`sim::clutter::dot_distractors`: a game mat of 4×4 dots of the four colours, a poster of
    // dots strewn, the sheet printed mirrored, the four colours in a row, four caps on the
    // ground).
    let s = fly(ScenarioName::Empty, 300, false, 2);
    assert_eq!(s.false_positives, 0, "empty");
    // The moving hover's pale gravel without the sheet: four caps of the four colours in the
    // sheet's layout lie on it, its grain between them (6 false in 60 before the paper had to
    // be smooth).
    let s = fly(ScenarioName::HoverMoving, 60, false, 1);
    assert_eq!(s.false_positives, 0, "gravel");
    let s = fly(ScenarioName::Clutter, 60, true, 1);
    eprintln!("Clutter: {}", s.summary());
    assert_eq!(s.false_positives, 0, "clutter");
}

/// Degrees wrapped into [−180, 180).
fn wrap_deg(a: f64) -> f64 {
    (a + 180.0).rem_euclid(360.0) - 180.0
}

#[test]
fn run_corrects_the_gyros_yaw_drift_over_a_ten_minute_tethered_hover() {
    // Paper 004's purpose: a 10-minute tethered hover (1–3 m) whose autopilot yaw comes from a
    // gyro drifting 1°/min plus a random walk (`touchdown sim` writes it to attitude.csv),
    // replayed through `run`: the corrected yaw stays within 1° of the truth all along while
    // the gyro's drifts by about 10°. Shortened: one frame every 2 s (300 frames) at 1280×720.
    use touchdown::geometry::{CameraMount, MarkerToCamera};
    let exe = env!("CARGO_BIN_EXE_touchdown");
    let dir = tempfile::tempdir().expect("tmp");
    let flight = dir.path().join("flight");
    let ok = std::process::Command::new(exe)
        .args(["sim", "--scenario", "tethered-hover", "--family", "dots"])
        .args([
            "--camera-preset",
            "phantom720",
            "--frames",
            "300",
            "--fps",
            "0.5",
        ])
        .args(["--supersample", "2", "--seed", "3", "-o"])
        .arg(&flight)
        .output()
        .expect("sim");
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let out = std::process::Command::new(exe)
        .args([
            "run", "--family", "dots", "--side-m", "0.21", "--fps", "0.5",
        ])
        .args(["--pace", "every-frame", "--source"])
        .arg(&flight)
        .arg("--camera")
        .arg(flight.join("camera.yaml"))
        .arg("--attitude")
        .arg(flight.join("attitude.csv"))
        .output()
        .expect("run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let gt: Vec<serde_json::Value> = std::fs::read_to_string(flight.join("gt.jsonl"))
        .expect("gt")
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    let v3 = |v: &serde_json::Value| {
        let a: Vec<f64> = v
            .as_array()
            .expect("array")
            .iter()
            .map(|x| x.as_f64().expect("number"))
            .collect();
        nalgebra::Vector3::new(a[0], a[1], a[2])
    };
    let mount = CameraMount::default();
    let (mut corrected_worst, mut gyro_worst, mut lines) = (0.0f64, 0.0f64, 0);
    let mut gyro_end = 0.0;
    for l in String::from_utf8_lossy(&out.stdout).lines() {
        let l: serde_json::Value = serde_json::from_str(l).expect("json");
        let i = l["frame"].as_u64().expect("frame") as usize;
        let truth = MarkerToCamera::from_rvec_tvec(&v3(&gt[i]["rvec"]), &v3(&gt[i]["tvec"]))
            .body_ned(&mount)
            .yaw
            .to_degrees();
        let a = &l["attitude"];
        let corrected = a["yaw_corrected_deg"]
            .as_f64()
            .expect("a corrected yaw every frame");
        let gyro = a["rpy_deg"][2].as_f64().expect("gyro yaw");
        corrected_worst = corrected_worst.max(wrap_deg(corrected - truth).abs());
        gyro_end = wrap_deg(gyro - truth);
        gyro_worst = gyro_worst.max(gyro_end.abs());
        lines += 1;
    }
    eprintln!(
        "tethered hover, 10 min: corrected yaw within {corrected_worst:.3}° of the truth; \
         the gyro's {gyro_end:.2}° off at the end, {gyro_worst:.2}° at worst"
    );
    assert_eq!(lines, 300, "every frame processed (--pace every-frame)");
    assert!(gyro_worst >= 8.0, "the gyro drifts: {gyro_worst}°");
    assert!(
        corrected_worst <= 1.0,
        "corrected yaw off by {corrected_worst}°"
    );
}

#[test]
fn a_warm_or_a_cool_white_balance_does_not_move_the_colours_out_of_their_ranges() {
    // The camera's white balance left at daylight under tungsten light (white paper reads
    // R : G : B = 1 : 0.7 : 0.4), or at tungsten in the shade (0.75 : 0.87 : 1): the ranges
    // are referenced to the paper's white, so the sheet is found all the same.
    for (what, cast) in [("warm", [1.0, 0.7, 0.4]), ("cool", [0.75, 0.87, 1.0])] {
        let s = fly_cast(ScenarioName::HoverMoving, 40, true, 4, Some(cast));
        eprintln!("{what}: {}", s.summary());
        assert_eq!(s.false_positives, 0, "{what}");
        assert!(s.recall() >= 0.95, "{what}: recall {}", s.recall());
        let s = fly_cast(ScenarioName::Empty, 60, false, 5, Some(cast));
        assert_eq!(s.false_positives, 0, "{what}: empty");
    }
}

/// The paper's camera over the sheet at `height` m, `frames` frames of a still (or, with
/// `sway`, a slowly swaying and turning) hover: the height (the camera's distance from the
/// sheet's plane) each frame found, and each frame's truth.
fn heights_over_the_sheet(height: f64, frames: usize, sway: bool) -> Vec<(f64, f64)> {
    use touchdown::geometry::MarkerToCamera;
    let side = DEFAULT_SIDE_M;
    let family = Family::Dots.build(side).unwrap();
    let camera = CameraPreset::Picam8mp.camera().unwrap();
    let mut scenario =
        Scenario::new(ScenarioName::TetheredHover, camera.clone(), frames, 1.0, 7).unwrap();
    scenario.poses = (0..frames)
        .map(|i| {
            let t = if sway { i as f64 } else { 0.0 };
            let eye =
                nalgebra::Vector3::new(0.03 * (0.7 * t).sin(), 0.02 * (0.5 * t).cos(), height);
            let target = nalgebra::Vector3::new(0.01 * (0.3 * t).cos(), 0.0, 0.0);
            let yaw = 0.4 + 0.5 * (0.2 * t).sin();
            let up = nalgebra::Vector3::new(-yaw.sin(), yaw.cos(), 0.0);
            MarkerToCamera::look_at(&eye, &target, &up).unwrap()
        })
        .collect();
    let scene = scenario.scene(family.as_ref(), 64);
    let scene = scenario.with_points(scene, PointPattern::Dots, side);
    let renderer = Renderer::new(camera.clone(), 1);
    let mut det = Detector::new(family, camera, DetectorParams::default()).unwrap();
    let height_of = |m: &MarkerToCamera| (m.rotation.inverse() * (-m.translation)).z;
    let mut first = None;
    (0..frames)
        .map(|i| {
            let (img, _) = scenario.render_frame_as(i, &renderer, &scene, ColorMode::Rgb);
            // A still hover's frames differ by their sensor noise only.
            match &first {
                None => first = Some(img.clone()),
                Some(f) => assert!(sway || *f != img, "frame {i} is frame 0"),
            }
            let r = det.detect_frame(&img.view_as(ColorMode::Rgb)).unwrap();
            let d = r
                .detection
                .unwrap_or_else(|| panic!("{height} m, frame {i}"));
            (
                height_of(&d.estimate.marker_to_camera),
                height_of(&scenario.poses[i]),
            )
        })
        .collect()
}

#[test]
fn the_height_at_one_two_and_three_metres_and_the_spread_of_a_still_hover() {
    // Paper 004's test of the height ("within about 2%"), on its camera: the median error
    // within 0.3% at 1, 2 and 3 m (issue 28), and over a still hover at 1 m (30 frames, each
    // with its own sensor noise) a spread within 1 mm. The dots' regions are their pixels of the
    // dots' colours: noise well inside the colours' margins leaves them, and the height, as
    // they are.
    for h in [1.0, 2.0, 3.0] {
        let errors: Vec<f64> = heights_over_the_sheet(h, 4, true)
            .iter()
            .map(|(got, truth)| 100.0 * (got - truth).abs() / truth)
            .collect();
        eprintln!("picam8mp at {h} m: height error {errors:.3?} %");
        assert!(median(&errors) <= 0.3, "{h} m: {errors:?}");
    }
    let still: Vec<f64> = heights_over_the_sheet(1.0, 30, false)
        .iter()
        .map(|(got, _)| *got)
        .collect();
    let (lo, hi) = still
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &h| (a.min(h), b.max(h)));
    let truth = heights_over_the_sheet(1.0, 1, false)[0].1;
    eprintln!(
        "picam8mp still hover at 1 m: {} frames, height {:.6}..{:.6} m (truth {truth:.6}), spread {:.1} µm",
        still.len(),
        lo,
        hi,
        1e6 * (hi - lo)
    );
    assert!(hi - lo <= 0.001, "spread {} mm", 1000.0 * (hi - lo));
}

#[test]
fn a_sheet_half_in_a_shadow_is_still_the_sheet() {
    // occlusion-real: a bag and a board cross the sheet over photographed ground, their
    // shadows ahead of them; between the two, a shadow's edge crosses the sheet (paper on one
    // side twice as bright as on the other, the yellow dot lit and the paper in shade). Every
    // frame with the whole sheet in view and the dots 3 px in radius or more is found (13 of
    // 16 before the shadow's edge was allowed), none falsely.
    let s = fly(ScenarioName::OcclusionReal, 45, true, 1);
    eprintln!("occlusion-real: {}", s.summary());
    assert!(s.in_range >= 12, "{} frames in range", s.in_range);
    assert_eq!(s.false_positives, 0);
    assert_eq!(s.found, s.in_range);
}
