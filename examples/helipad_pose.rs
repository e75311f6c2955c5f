//! The helipad's two poses on a rendered flight, without tracking: the keypoint pose (with the
//! conic fallback) or the ring's conic alone, told "up" or not.
//!
//! `cargo run --release --example helipad_pose -- [SCENARIO] [keypoints|conic]
//! [none|truth|mirrored] [FRAMES] [global640|phantom720|fisheye1280]`
//!
//! "truth" gives the detector the true marker normal (a perfect attitude source), "mirrored"
//! that normal mirrored about the line of sight (the planar ambiguity's other one). Prints the
//! frames found, the position error (% of range), the rotation error (up to the "H"'s half
//! turn) and the normal's error, median / p95 / max, and the pose methods used.

use nalgebra::Vector3;
use touchdown::detector::{Detector, DetectorParams};
use touchdown::markers::{HelipadMarker, HelipadParams};
use touchdown::sim::{CameraPreset, Renderer, Scenario, ScenarioName};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, default: &'static str| args.get(i).map_or(default, |s| s.as_str());
    let Ok(name) = <ScenarioName as clap::ValueEnum>::from_str(arg(0, "landing-day"), true) else {
        eprintln!("unknown scenario {}", arg(0, ""));
        std::process::exit(2);
    };
    let conic_only = arg(1, "keypoints") == "conic";
    let up_mode = arg(2, "none");
    let frames: usize = arg(3, "90").parse().unwrap_or(90);
    let preset = match arg(4, "global640") {
        "phantom720" => CameraPreset::Phantom720,
        "fisheye1280" => CameraPreset::Fisheye1280,
        _ => CameraPreset::Global640,
    };
    let camera = preset.camera().expect("camera");
    let scenario = Scenario::new(name, camera.clone(), frames, 15.0, 1).expect("scenario");
    let params = HelipadParams {
        conic_only,
        ..HelipadParams::default()
    };
    let family = touchdown::markers::plug(HelipadMarker::new(1.0, params).expect("family"));
    let scene = scenario.scene(family.as_ref(), 1024);
    let renderer = Renderer::new(camera.clone(), 2);
    let mut det = Detector::new(family, camera, DetectorParams::default()).expect("detector");
    let (mut found, mut visible, mut false_positives) = (0, 0, 0);
    let (mut pos, mut rot, mut normal) = (Vec::new(), Vec::new(), Vec::new());
    let mut methods = std::collections::BTreeMap::new();
    for i in 0..frames {
        let (image, truth) = scenario.render_frame(i, &renderer, &scene);
        let pose = &scenario.poses[i];
        let n_true = pose.rotation * Vector3::z();
        let sight = pose.translation.normalize();
        det.set_up_hint(match up_mode {
            "truth" => Some(n_true),
            "mirrored" => Some(2.0 * sight * sight.dot(&n_true) - n_true),
            _ => None,
        });
        let r = det.detect(&image.view()).expect("frame");
        visible += usize::from(truth.detected);
        let Some(d) = r.detection else { continue };
        match truth.center_px.filter(|_| truth.detected) {
            Some(c) if (d.center_px - c).norm() <= truth.marker_diag_px / 8.0 => {}
            _ => {
                false_positives += 1;
                continue;
            }
        }
        found += 1;
        *methods
            .entry(format!("{:?}", r.notes.text("pose_method")))
            .or_insert(0) += 1;
        let est = d.estimate.marker_to_camera;
        pos.push(100.0 * (est.translation - pose.translation).norm() / pose.range_m());
        rot.push(est.symmetric_rotation_error(pose, 2).to_degrees());
        normal.push((est.rotation * Vector3::z()).angle(&n_true).to_degrees());
    }
    let stats = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        match v.len() {
            0 => "–".to_string(),
            n => format!(
                "{:.3} / {:.3} / {:.3}",
                v[n / 2],
                v[((n as f64 * 0.95) as usize).min(n - 1)],
                v[n - 1]
            ),
        }
    };
    println!(
        "{} {} up={up_mode}: {found}/{visible} found, {false_positives} false; \
         median / p95 / max: position {}%, rotation {}°, normal {}°; {methods:?}",
        arg(0, "landing-day"),
        if conic_only { "conic" } else { "keypoints" },
        stats(&mut pos),
        stats(&mut rot),
        stats(&mut normal)
    );
}
