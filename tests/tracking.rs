//! The tracker on rendered flights: through the `occlusion` scenario's dropout the prediction
//! stays close and then goes invalid; the scenario's ground truth marks the covered frames.

use touchdown::detector::{Detector, DetectorParams};
use touchdown::markers::Family;
use touchdown::sim::{CameraPreset, Renderer, Scenario, ScenarioName};
use touchdown::tracking::{PoseTracker, TrackParams};

#[test]
fn through_the_occlusion_dropout_the_prediction_holds_then_goes_invalid() {
    let camera = CameraPreset::Global640.camera().expect("camera");
    let fps = 15.0;
    let scenario =
        Scenario::new(ScenarioName::Occlusion, camera.clone(), 90, fps, 1).expect("scenario");
    let family = Family::Square.build(1.0).expect("family");
    let scene = scenario.scene(family.as_ref(), 1024);
    let renderer = Renderer::new(camera.clone(), 2);
    let mut detector = Detector::new(family, camera, DetectorParams::default()).expect("detector");
    let params = TrackParams::default();
    let mut tracker = PoseTracker::new(params);
    let mut last_detection = None;
    let mut dropout_frames = 0;
    let mut checked = 0;
    let mut invalid_after = None;
    let mut worst_pct = 0.0f64;
    for i in 15..75 {
        let (image, truth) = scenario.render_frame(i, &renderer, &scene);
        let t = scenario.time_s(i);
        let found = detector.detect(&image.view()).expect("frame").detection;
        let meas = found
            .as_ref()
            .map(|d| (d.estimate.marker_to_camera, d.estimate.covariance));
        let est = tracker
            .step(t, meas.as_ref().map(|(p, c)| (p, c.as_ref())))
            .expect("initialised on the first frames");
        if found.is_some() {
            last_detection = Some(i);
            dropout_frames = 0;
            continue;
        }
        // No detection: the marker is (partly) covered, never merely missed here.
        assert!(
            truth.visible_fraction < 0.999,
            "frame {i} missed with the marker in view"
        );
        dropout_frames += 1;
        let range = scenario.poses[i].range_m();
        let err = (est.marker_to_camera.translation - scenario.poses[i].translation).norm();
        if dropout_frames <= 10 {
            assert!(
                err < 0.05 * range,
                "frame {i}: predicted {err:.3} m off at {range:.1} m"
            );
            worst_pct = worst_pct.max(100.0 * err / range);
            checked += 1;
        }
        if !est.valid && invalid_after.is_none() {
            invalid_after = Some(dropout_frames);
        }
        if dropout_frames as f64 / fps <= params.timeout_s {
            assert!(est.valid, "frame {i}: invalid before the timeout");
        }
    }
    assert_eq!(checked, 10, "a dropout of at least 10 frames");
    eprintln!("worst prediction error over the first 10 dropout frames: {worst_pct:.2}% of range");
    // Marked invalid once the timeout (0.5 s = 7.5 frames) has passed.
    assert_eq!(
        invalid_after,
        Some((params.timeout_s * fps).floor() as usize + 1)
    );
    // And re-acquired after the board has passed.
    assert!(last_detection.is_some_and(|f| f > 60), "{last_detection:?}");
}

#[test]
fn the_occlusion_ground_truth_marks_the_covered_frames() {
    let camera = CameraPreset::Global640.camera().expect("camera");
    let scenario = Scenario::new(ScenarioName::Occlusion, camera.clone(), 90, 15.0, 1).expect("s");
    let absent: Vec<usize> = (0..90)
        .filter(|&i| {
            let truth = touchdown::sim::frame_truth_with(
                &camera,
                &scenario.poses[i],
                1.0,
                &scenario.extras[i].occluders,
            );
            !truth.detected
        })
        .collect();
    // One contiguous covered stretch in the middle of the flight, 15 to 30 frames long.
    assert!((15..=30).contains(&absent.len()), "{absent:?}");
    assert!(absent.windows(2).all(|w| w[1] == w[0] + 1));
    assert!(absent[0] > 20 && absent[absent.len() - 1] < 70);
}

#[test]
fn run_with_a_recorded_attitude_gives_the_target_in_the_level_frame() {
    use touchdown::geometry::CameraMount;
    let frames = 12;
    let fps = 6.0;
    let camera = CameraPreset::Global640.camera().expect("camera");
    let scenario =
        Scenario::new(ScenarioName::LandingDay, camera, frames, fps, 1).expect("scenario");
    // The true attitude of every frame, with the yaw 25° off (the marker's heading in the
    // autopilot's frame): the level-frame target turns by that, the offset reports it.
    let mount = CameraMount::default();
    let mut csv = String::from("time_s,roll_deg,pitch_deg,yaw_deg\n");
    for (i, pose) in scenario.poses.iter().enumerate() {
        let b = pose.body_ned(&mount);
        csv += &format!(
            "{},{},{},{}\n",
            scenario.time_s(i),
            b.roll.to_degrees(),
            b.pitch.to_degrees(),
            b.yaw.to_degrees() + 25.0
        );
    }
    let dir = tempfile::tempdir().expect("tmp");
    let att = dir.path().join("att.csv");
    std::fs::write(&att, csv).expect("write");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args([
            "run",
            "--family",
            "square",
            "--side-m",
            "1",
            "--source",
            "sim:landing-day",
        ])
        .args(["--frames", &frames.to_string(), "--fps", &fps.to_string()])
        .args(["--attitude", att.to_str().expect("utf8")])
        .output()
        .expect("run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    let mut checked = 0;
    for l in &lines {
        let Some(a) = l.get("attitude") else { continue };
        let i = l["frame"].as_u64().expect("frame") as usize;
        let b = scenario.poses[i].body_ned(&mount);
        // Marker at the origin of the marker's NED: the vehicle→marker vector is −position,
        // turned by the 25° the autopilot's north differs.
        let (s, c) = 25f64.to_radians().sin_cos();
        let (n, e) = (-b.north_m, -b.east_m);
        let want = [c * n - s * e, s * n + c * e, -b.down_m];
        // Without a valid estimate the record keeps the attitude, not a target.
        let Some(target) = a["target_ned_m"].as_array() else {
            continue;
        };
        let got: Vec<f64> = target.iter().map(|v| v.as_f64().expect("number")).collect();
        let range = scenario.poses[i].range_m();
        for k in 0..3 {
            assert!(
                (got[k] - want[k]).abs() < 0.01 * range,
                "frame {i}: {got:?} vs {want:?}"
            );
        }
        let offset = a["yaw_offset_deg"].as_f64().expect("offset");
        assert!(
            (offset - 25.0).abs() < 0.5,
            "frame {i}: yaw offset {offset}"
        );
        assert_eq!(a["source"], "file");
        checked += 1;
    }
    assert!(checked >= frames - 2, "{checked}");
    // A malformed attitude file is refused up front.
    std::fs::write(&att, "0,1,2\n").expect("write");
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args([
            "run",
            "--family",
            "square",
            "--side-m",
            "1",
            "--source",
            "sim:landing-day",
        ])
        .args(["--frames", "2", "--attitude", att.to_str().expect("utf8")])
        .output()
        .expect("run");
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn a_rendered_hover_and_land_goes_through_paper000s_phases() {
    use touchdown::tracking::landing::{LandingInput, LandingLogic, LandingPolicy, Phase};
    let camera = CameraPreset::Global640.camera().expect("camera");
    let fps = 10.0;
    let frames = 160;
    let scenario =
        Scenario::new(ScenarioName::HoverLand, camera.clone(), frames, fps, 1).expect("scenario");
    // A 0.3 m marker stays whole in view down to about 0.2 m with this 75° lens.
    let family = Family::Square.build(0.3).expect("family");
    let scene = scenario.scene(family.as_ref(), 512);
    let renderer = Renderer::new(camera.clone(), 1);
    let mut detector = Detector::new(family, camera, DetectorParams::default()).expect("detector");
    let mut tracker = PoseTracker::new(TrackParams::default());
    let mut landing = LandingLogic::new(LandingPolicy::paper000());
    let mut phases: Vec<(usize, Phase)> = Vec::new();
    for i in 0..frames {
        let (image, _) = scenario.render_frame(i, &renderer, &scene);
        let t = scenario.time_s(i);
        let found = detector.detect(&image.view()).expect("frame").detection;
        let meas = found
            .as_ref()
            .map(|d| (d.estimate.marker_to_camera, d.estimate.covariance));
        let est = tracker.step(t, meas.as_ref().map(|(p, c)| (p, c.as_ref())));
        let input = est.filter(|e| e.valid).map(|e| {
            let p = e.marker_to_camera.camera_position_m();
            LandingInput {
                altitude_m: p.z,
                horizontal_error_m: p.xy().norm(),
            }
        });
        let phase = landing.step(t, input);
        if phases.last().is_none_or(|(_, p)| *p != phase) {
            phases.push((i, phase));
        }
    }
    eprintln!("phases {phases:?}");
    let order: Vec<Phase> = phases.iter().map(|(_, p)| *p).collect();
    assert_eq!(
        order,
        [
            Phase::Approach,
            Phase::Hover,
            Phase::Descend,
            Phase::Touchdown
        ],
        "{phases:?}"
    );
    // The descent starts 10 s (100 frames) after the error settled below 15 cm, within the
    // hold at 1.5 m (frames 27–133).
    let descend_at = phases[2].0;
    assert!((110..=134).contains(&descend_at), "{phases:?}");
}
