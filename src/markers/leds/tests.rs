//! The `leds` family on rendered scenes.

use super::*;
use crate::detector::{Detector, DetectorParams};
use crate::markers::plug;
use crate::sim::{CameraPreset, Ground, PointPattern, Renderer, Scene, SensorParams};

#[test]
fn the_layout_is_isosceles_and_the_renderers() {
    let layout = LedLayout { side_m: 0.46 };
    let [l, m, r, _] = layout.centers_m();
    assert!(((m - l).norm() - (m - r).norm()).abs() < 1e-12);
    assert!(((r - l).norm() - 0.38).abs() < 1e-12, "38 cm across");
    let objects = PointPattern::IrLeds.objects();
    for (led, c) in objects.leds.iter().zip(layout.centers_m()) {
        assert_eq!(Vector3::from(led.position_m), c);
        assert!((led.radius_m - layout.led_radius_m()).abs() < 1e-15);
    }
}

#[test]
fn a_rendered_pattern_is_found_with_its_pose() {
    let camera = CameraPreset::Global640.camera().unwrap();
    let side = DEFAULT_SIDE_M;
    let scene = Scene::with_points(PointPattern::IrLeds, Ground::Concrete, 3);
    let renderer = Renderer::new(camera.clone(), 2);
    let family = LedMarker::new(side, LedParams::default()).unwrap();
    let mut det = Detector::new(plug(family), camera, DetectorParams::default()).unwrap();
    for (k, (pos, yaw)) in [
        (Vector3::new(0.2, -0.1, 3.0), 0.0),
        (Vector3::new(-0.5, 0.4, 6.0), 1.3),
        (Vector3::new(1.0, 0.8, 2.0), -2.4),
        (Vector3::new(0.0, 0.0, 9.0), 3.0),
    ]
    .into_iter()
    .enumerate()
    {
        let up = Vector3::new(-f64::sin(yaw), f64::cos(yaw), 0.0);
        let truth = MarkerToCamera::look_at(&pos, &Vector3::new(0.05, 0.0, 0.0), &up).unwrap();
        let img = renderer.render(&scene, &truth, &SensorParams::default(), 7 + k as u64);
        let r = det.detect(&img.view()).unwrap();
        let d = r
            .detection
            .unwrap_or_else(|| panic!("case {k}: not found, {:?}", r.notes));
        let range = pos.norm();
        let err = (d.estimate.marker_to_camera.translation - truth.translation).norm();
        // A 26-pixel pattern at 6 m: 0.2 px on its spots is 0.8% of the range.
        assert!(err < 0.02 * range, "case {k}: {err} m at {range} m");
        // Seen nearly face-on, four points barely show the tilt (a degree of it moves them by a
        // few hundredths of a pixel at 3 m); the yaw they show well.
        // Where the base spans over 40 px the tilt is within a few degrees.
        let rot = d
            .estimate
            .marker_to_camera
            .rotation_error(&truth)
            .to_degrees();
        let base = (d.keypoints[2].image_px - d.keypoints[0].image_px).norm();
        assert!(base < 40.0 || rot < 3.0, "case {k}: {rot}° ({base} px)");
        let (_, yaw) = crate::detector::center_and_direction(det.camera(), &truth, side).unwrap();
        let dyaw = (d.direction_deg - yaw + 540.0).rem_euclid(360.0) - 180.0;
        assert!(dyaw.abs() < 3.0, "case {k}: yaw off by {dyaw}°");
        let c = r.notes.get("confidence");
        assert!(matches!(c, Some(NoteValue::Number(c)) if c > 0.1), "{c:?}");
    }
}

#[test]
fn a_far_pattern_is_found_in_the_raw_mosaic() {
    // At 9 m each LED is about a photosite wide: the mosaic keeps its saturated peak, which
    // the gray view's filter would spread below bright ground (sunlit concrete).
    use crate::sim::{ColorMode, FrameExtras};
    let camera = CameraPreset::Global640.camera().unwrap();
    let scene = Scene::with_points(PointPattern::IrLeds, Ground::Concrete, 5);
    let renderer = Renderer::new(camera.clone(), 2);
    let family = LedMarker::new(DEFAULT_SIDE_M, LedParams::default()).unwrap();
    let mut det = Detector::new(plug(family), camera, DetectorParams::default()).unwrap();
    assert_eq!(det.family().reads(), crate::markers::Reads::GrayOrMosaic);
    let pos = Vector3::new(0.3, -0.2, 9.0);
    let truth = MarkerToCamera::look_at(&pos, &Vector3::zeros(), &Vector3::y()).unwrap();
    let frame = renderer.render_exposure(
        &scene,
        std::slice::from_ref(&truth),
        &SensorParams::default(),
        11,
        &FrameExtras::default(),
        ColorMode::Bayer,
    );
    let r = det.detect_frame(&frame.view_as(ColorMode::Bayer)).unwrap();
    let d = r.detection.expect("found in the mosaic");
    let err = (d.estimate.marker_to_camera.translation - truth.translation).norm();
    // Each LED a photosite or two, its centre within about half a pixel on a 23-pixel base:
    // the range within a few percent.
    assert!(err < 0.04 * pos.norm(), "{err} m at {} m", pos.norm());
}
