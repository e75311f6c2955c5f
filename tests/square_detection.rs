//! End to end: the square family on rendered scenes, over a grid of distance × tilt × yaw.

use nalgebra::Vector3;
use touchdown::detector::{Detector, DetectorParams};
use touchdown::geometry::{Camera, MarkerToCamera};
use touchdown::markers::Family;
use touchdown::sim::{frame_truth, CameraPreset, Ground, Renderer, Scene, SensorParams};

const CENTER_TOL_PX: f64 = 0.5;
const DIRECTION_TOL_DEG: f64 = 1.0;
const POSITION_TOL_RATIO: f64 = 0.02;
/// Rotation from four corners weakens with range: the perspective that reveals the tilt shrinks
/// with the marker's image. Tolerance: this many degrees per metre of range, at least 1°.
const ROTATION_TOL_DEG_PER_M: f64 = 0.5;

fn pose(distance: f64, tilt_deg: f64, yaw_deg: f64) -> MarkerToCamera {
    let tilt = tilt_deg.to_radians();
    let yaw = yaw_deg.to_radians();
    let pos = Vector3::new(distance * tilt.sin(), 0.0, distance * tilt.cos());
    let up = Vector3::new(-yaw.sin(), yaw.cos(), 0.0);
    MarkerToCamera::look_at(&pos, &Vector3::new(0.0, 0.0, 0.0), &up).unwrap()
}

fn run_grid(camera: Camera, distances: &[f64], tilts: &[f64], yaws: &[f64]) {
    let family = Family::Square.build(1.0).unwrap();
    let scene = Scene::with_marker(family.as_ref(), 2048, Ground::Grass, 7);
    let renderer = Renderer::new(camera.clone(), 3);
    let mut detector = Detector::new(
        Family::Square.build(1.0).unwrap(),
        camera.clone(),
        DetectorParams::default(),
    )
    .unwrap();
    let mut worst = (0.0f64, String::new());
    let mut misses = Vec::new();
    let mut seed = 0;
    for &d in distances {
        for &tilt in tilts {
            for &yaw in yaws {
                seed += 1;
                let truth = pose(d, tilt, yaw);
                let img = renderer.render(&scene, &truth, &SensorParams::default(), seed);
                let ft = frame_truth(&camera, &truth, 1.0);
                let res = detector.detect(&img.view()).unwrap();
                let case = format!("d={d} tilt={tilt} yaw={yaw}");
                let Some(det) = res.detection else {
                    misses.push(case);
                    continue;
                };
                let est = det.estimate.marker_to_camera;
                let cle = (det.center_px - ft.center_px.unwrap()).norm() / CENTER_TOL_PX;
                let dd = (det.direction_deg - ft.direction_deg.unwrap() + 540.0).rem_euclid(360.0)
                    - 180.0;
                let pde = dd.abs() / DIRECTION_TOL_DEG;
                let pos = (est.translation - truth.translation).norm()
                    / truth.translation.norm()
                    / POSITION_TOL_RATIO;
                let rot_tol = (ROTATION_TOL_DEG_PER_M * d).max(1.0);
                let rot = est.rotation_error(&truth).to_degrees() / rot_tol;
                let score = cle.max(pde).max(pos).max(rot);
                if score > worst.0 {
                    worst = (
                        score,
                        format!(
                            "{case}: cle {:.3}px pde {:.3}° pos {:.3}% rot {:.3}°",
                            cle * CENTER_TOL_PX,
                            pde * DIRECTION_TOL_DEG,
                            pos * POSITION_TOL_RATIO * 100.0,
                            rot * rot_tol
                        ),
                    );
                }
            }
        }
    }
    eprintln!("worst case: {}", worst.1);
    assert!(misses.is_empty(), "missed: {misses:?}");
    assert!(worst.0 <= 1.0, "worst case over tolerance: {}", worst.1);
}

#[test]
fn detects_square_across_distance_tilt_and_yaw_on_global640() {
    run_grid(
        CameraPreset::Global640.camera().unwrap(),
        &[1.5, 4.0, 9.0],
        &[0.0, 30.0, 50.0],
        &[0.0, 75.0, 200.0],
    );
}
