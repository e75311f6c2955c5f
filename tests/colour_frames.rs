//! Colour and raw Bayer frames into the gray families: the renderer's RGB and RGGB-mosaic
//! flights are found as often as its gray flight, through the one gray view the detector makes.

use touchdown::detector::{Detector, DetectorParams};
use touchdown::markers::Family;
use touchdown::sim::{CameraPreset, ColorMode, Renderer, Scenario, ScenarioName};

/// Frames found, and the median position error in % of the range, of `family` over every
/// third frame of the landing, delivered as `mode`.
fn fly(family: Family, mode: ColorMode) -> (usize, usize, f64) {
    let camera = CameraPreset::Global640.camera().expect("camera");
    let scenario =
        Scenario::new(ScenarioName::LandingDay, camera.clone(), 90, 15.0, 1).expect("scenario");
    let marker = family.build(1.0).expect("family");
    let scene = scenario.scene(marker.as_ref(), 1024);
    let renderer = Renderer::new(camera.clone(), 2);
    let mut detector = Detector::new(marker, camera, DetectorParams::default()).expect("detector");
    let (mut frames, mut errors) = (0, Vec::new());
    for i in (0..90).step_by(3) {
        let (image, truth) = scenario.render_frame_as(i, &renderer, &scene, mode);
        let view = image.view_as(mode);
        assert_eq!(view.is_colour(), mode != ColorMode::Gray);
        frames += usize::from(truth.detected);
        let r = detector.detect_frame(&view).expect("frame");
        if let Some(d) = r.detection {
            let t = scenario.poses[i].translation;
            errors.push((d.estimate.marker_to_camera.translation - t).norm() / t.norm() * 100.0);
        }
    }
    let found = errors.len();
    errors.sort_by(f64::total_cmp);
    (
        frames,
        found,
        errors.get(found / 2).copied().unwrap_or(f64::NAN),
    )
}

#[test]
fn rgb_and_bayer_flights_are_found_as_often_as_the_gray_flight() {
    for family in [Family::Square, Family::Concentric, Family::Helipad] {
        let (frames, gray, gray_err) = fly(family, ColorMode::Gray);
        assert!(
            gray + 1 >= frames,
            "{}: gray {gray} of {frames}",
            family.name()
        );
        for mode in [ColorMode::Rgb, ColorMode::Bayer] {
            let (_, found, err) = fly(family, mode);
            eprintln!(
                "{} {mode:?}: {found} of {frames} (gray {gray}), median position {err:.3}% \
                 (gray {gray_err:.3}%)",
                family.name()
            );
            assert!(
                found >= gray,
                "{} {mode:?}: {found} < {gray}",
                family.name()
            );
            assert!(
                err < 0.5,
                "{} {mode:?}: median {err:.3}% of range",
                family.name()
            );
        }
    }
}
