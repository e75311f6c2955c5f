//! The `sectors` family (paper 001's fan marker) on rendered flights: found and measured on the
//! day flights (centre, direction and pose within the targets), over photographed
//! ground too; no marker on empty ground and none taken among the clutter flight's toy copies
//! (a half copy and a 0.4-scale copy of the print beside it). At night, by paper 001's night
//! path: found and measured on `night` and `night-fisheye`, nothing on the fisheye's night
//! without the marker nor among the toys.

mod common;

use common::{median, Flight, Score};
use touchdown::detector::{Detector, DetectorParams};
use touchdown::geometry::Camera;
use touchdown::markers::Family;
use touchdown::markers::{FamilyOptions, LightMode};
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
    fly_in(LightMode::Day, name, camera, frames, marker, photo)
}

/// [`fly`] with the day or the night path (or the choice).
fn fly_in(
    light: LightMode,
    name: ScenarioName,
    camera: Camera,
    frames: usize,
    marker: bool,
    photo: Option<&str>,
) -> Score {
    let options = FamilyOptions {
        light,
        ..FamilyOptions::default()
    };
    common::fly_with(
        &Flight {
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
        },
        &options,
    )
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
fn the_kicked_marker_is_followed_among_its_toy_copies() {
    // Paper 001's sub-database 2 at 10 m (Figure 15 d): the marker kicked across photographed
    // ground every 3 s (up to 1.5 m, up to 1.5 turns), a half copy and a 0.4-scale copy of it
    // lying near its path, at 15 fps: a kick moves it up to 14 px and turns it up to 90° from
    // one frame to the next.
    let camera = CameraPreset::Phantom720.camera().unwrap();
    let s = fly(ScenarioName::HoverKicked, camera, 90, true, None);
    assert_day_targets("HoverKicked", &s);
}

#[test]
fn fast_passes_blurred_and_nothing_on_the_real_clutter_without_the_marker() {
    // 6 m up at up to 7.6 m/s with a 20 ms exposure: up to about 15 px of blur on a marker
    // 100 px across, which moves where its fan edges meet the outer circle by 2–3 px (the
    // pose's reprojection error within 3% of the marker's width) and zone 1's edges by up to
    // 11°: every frame found, the pose within 5% of the range.
    let camera = CameraPreset::Phantom720.camera().unwrap();
    let s = fly(ScenarioName::BlurFast, camera.clone(), 20, true, None);
    log("BlurFast", &s);
    assert_eq!(s.false_positives, 0, "blur-fast");
    assert!(s.in_range >= 20, "blur-fast: {} frames counted", s.in_range);
    assert!(s.recall() >= 0.95, "blur-fast: recall {}", s.recall());
    assert!(median(&s.position_pct) <= 5.0, "blur-fast: position");
    // Without the marker over the same clutter, with that looser reprojection check: nothing.
    // (A chessboard read about one of its corners as zone 2 and zone 1, its zone 1 edges 13–15°
    // from where zone 2's put them, is kept out by zone 1's check: frame 35 of `touchdown sim
    // --scenario clutter-real --no-marker`, and the unit test on a print with zone 1 turned.)
    let s = fly(ScenarioName::ClutterReal, camera, 60, false, None);
    assert_eq!(s.false_positives, 0, "clutter-real without the marker");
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

/// The night targets: recall ≥ 95%, no false marker, the centre within 2 px and the
/// direction within 1.5° (medians).
fn assert_night_targets(what: &str, s: &Score) {
    log(what, s);
    assert!(s.in_range >= 30, "{what}: {} frames counted", s.in_range);
    assert_eq!(s.false_positives, 0, "{what}");
    assert!(s.recall() >= 0.95, "{what}: recall {}", s.recall());
    assert!(median(&s.centre_px) <= 2.0, "{what}: centre");
    assert!(median(&s.direction_deg) <= 1.5, "{what}: direction");
}

#[test]
fn the_night_path_finds_the_marker_at_night() {
    // `night` at 640×480 (about 5 lx, the lamp's light falling off to the left) and
    // `night-fisheye` (the 140° fisheye at 1280×1024 over dark real ground with clutter,
    // strong read noise, from 12 m), both by the night path.
    let s = fly_in(
        LightMode::Night,
        ScenarioName::Night,
        CameraPreset::Global640.camera().unwrap(),
        60,
        true,
        None,
    );
    assert_night_targets("Night", &s);
    let fisheye = CameraPreset::Fisheye1280.camera().unwrap();
    let s = fly_in(
        LightMode::Night,
        ScenarioName::NightFisheye,
        fisheye.clone(),
        40,
        true,
        None,
    );
    assert_night_targets("NightFisheye", &s);
    // Without the marker, nothing; nor among the clutter flight's toy copies.
    let s = fly_in(
        LightMode::Night,
        ScenarioName::NightFisheye,
        fisheye,
        40,
        false,
        None,
    );
    assert_eq!(s.false_positives, 0, "night-fisheye without the marker");
    let s = fly_in(
        LightMode::Night,
        ScenarioName::Clutter,
        CameraPreset::Global640.camera().unwrap(),
        60,
        true,
        None,
    );
    log("Clutter by the night path", &s);
    assert_eq!(s.false_positives, 0, "clutter by the night path");
}

/// `touchdown run` on a rendered night flight with `args`: its lines.
fn run_night(args: &[&str]) -> Result<Vec<serde_json::Value>, String> {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args([
            "run", "--family", "sectors", "--side-m", "1", "--frames", "6",
        ])
        .args(["--fps", "6", "--source", "sim:night"])
        .args(args)
        .output()
        .expect("run");
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    Ok(String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect())
}

#[test]
fn the_clock_and_the_brightness_choose_the_night_and_the_night_is_not_filtered() {
    // Paper 001: night where the clock says night (19:00 to 06:00 unless --night-hours says
    // otherwise) and the frame is dark; the centre's Kalman filter by day only.
    for (args, light) in [
        (&["--clock", "23:30"][..], "night"),
        (&["--clock", "04:00"][..], "night"),
        (&["--clock", "12:00"][..], "day"),
        (&["--clock", "23:30", "--night-hours", "1-5"][..], "day"),
        (&["--clock", "12:00", "--mode", "night"][..], "night"),
        (&["--clock", "23:30", "--mode", "day"][..], "day"),
    ] {
        let lines = run_night(args).unwrap_or_else(|e| panic!("{args:?}: {e}"));
        let detected: Vec<_> = lines.iter().filter(|l| l["detected"] == true).collect();
        assert!(detected.len() >= 4, "{args:?}: {} detected", detected.len());
        for l in &detected {
            assert_eq!(l["light"], light, "{args:?}");
            if light == "night" {
                assert_eq!(l["center_filtered_px"], l["center_px"], "{args:?}");
            }
        }
        if light == "day" {
            // From the second detection on the filter smooths: not the measured centre.
            assert!(
                detected[1..]
                    .iter()
                    .any(|l| l["center_filtered_px"] != l["center_px"]),
                "{args:?}"
            );
        }
    }
    for (args, says) in [
        (&["--clock", "25:00"][..], "--clock"),
        (&["--clock", "noon"][..], "--clock"),
        (&["--night-hours", "19"][..], "--night-hours"),
        (&["--night-hours", "6-6"][..], "--night-hours"),
    ] {
        let err = run_night(args).expect_err("a usage error");
        assert!(err.contains(says), "{args:?}: {err}");
    }
}

#[test]
fn a_videos_creation_time_stands_for_the_clock() {
    // CI installs ffmpeg (.ci/run).
    let ffmpeg = std::process::Command::new("ffmpeg")
        .arg("-version")
        .output();
    assert!(
        ffmpeg.is_ok_and(|o| o.status.success()),
        "this test needs ffmpeg (apt-get install ffmpeg)"
    );
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("night");
    let touchdown = || std::process::Command::new(env!("CARGO_BIN_EXE_touchdown"));
    let rendered = touchdown()
        .args([
            "sim",
            "--scenario",
            "night",
            "--family",
            "sectors",
            "--frames",
            "4",
        ])
        .arg("-o")
        .arg(&sim)
        .output()
        .unwrap();
    assert!(rendered.status.success());
    for (utc, light) in [
        ("2026-12-24T23:30:00Z", "night"),
        ("2026-12-24T12:00:00Z", "day"),
    ] {
        let video = dir.path().join(format!("night_{}.mov", &utc[11..13]));
        let enc = std::process::Command::new("ffmpeg")
            .args(["-v", "error", "-y", "-framerate", "15", "-i"])
            .arg(sim.join("frame_%05d.png"))
            .args(["-c:v", "png", "-metadata", &format!("creation_time={utc}")])
            .arg(&video)
            .output()
            .unwrap();
        assert!(
            enc.status.success(),
            "{}",
            String::from_utf8_lossy(&enc.stderr)
        );
        // In UTC, whatever this machine's zone.
        let out = touchdown()
            .env("TZ", "UTC")
            .args(["detect", "--family", "sectors", "--side-m", "1", "--camera"])
            .arg(sim.join("camera.yaml"))
            .arg(&video)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines.len(), 4, "{utc}");
        for l in &lines {
            assert_eq!(l["detected"], true, "{utc}");
            assert_eq!(l["light"], light, "{utc}");
        }
    }
}
