//! The `balls` family on rendered scenes.

use super::*;
use crate::detector::{Detector, DetectorParams};
use crate::markers::plug;
use crate::sim::{
    CameraPreset, ColorMode, FrameExtras, Ground, PointPattern, Renderer, Scene, SensorParams,
};

#[test]
fn the_layout_is_the_leds_at_40_cm_and_the_renderers() {
    let layout = BallLayout {
        side_m: DEFAULT_SIDE_M,
    };
    let [l, _, r, _] = layout.centers_m();
    assert!(((r - l).norm() - 0.40).abs() < 1e-12, "40 cm across");
    assert!((layout.ball_radius_m() - 0.02).abs() < 1e-12, "40 mm balls");
    assert!(
        (l.z - 0.02).abs() < 1e-12,
        "centres a radius above the board"
    );
    let objects = PointPattern::Balls.objects();
    for (ball, c) in objects.balls.iter().zip(layout.centers_m()) {
        assert_eq!(ball.center_m, (c.x, c.y));
        assert!((ball.radius_m - layout.ball_radius_m()).abs() < 1e-15);
    }
}

#[test]
fn a_rendered_pattern_is_found_in_rgb_and_in_the_mosaic() {
    // Paper 002's camera: 640×480, 48° across the diagonal (a ball 3 px in radius at 6 m).
    let camera = crate::geometry::Camera::from_hfov(640, 480, 39.2).unwrap();
    let scene = Scene::with_points(PointPattern::Balls, Ground::Grass, 3);
    let renderer = Renderer::new(camera.clone(), 2);
    let family = BallMarker::new(DEFAULT_SIDE_M, BallParams::default()).unwrap();
    let mut det = Detector::new(plug(family), camera, DetectorParams::default()).unwrap();
    for (k, (pos, yaw)) in [
        (Vector3::new(0.2, -0.1, 2.0), 0.0),
        (Vector3::new(-0.3, 0.2, 4.0), 1.3),
        (Vector3::new(0.4, 0.3, 1.2), -2.4),
        (Vector3::new(0.0, 0.0, 5.5), 3.0),
    ]
    .into_iter()
    .enumerate()
    {
        let up = Vector3::new(-f64::sin(yaw), f64::cos(yaw), 0.0);
        let truth = MarkerToCamera::look_at(&pos, &Vector3::new(0.05, 0.0, 0.0), &up).unwrap();
        for mode in [ColorMode::Rgb, ColorMode::Bayer] {
            let frame = renderer.render_exposure(
                &scene,
                std::slice::from_ref(&truth),
                &SensorParams::default(),
                7 + k as u64,
                &FrameExtras::default(),
                mode,
            );
            let r = det.detect_frame(&frame.view_as(mode)).unwrap();
            let d = r
                .detection
                .unwrap_or_else(|| panic!("case {k} {mode:?}: not found, {:?}", r.notes));
            let range = pos.norm();
            let err = (d.estimate.marker_to_camera.translation - truth.translation).norm();
            assert!(
                err < 0.02 * range,
                "case {k} {mode:?}: {err} m at {range} m"
            );
            let c = r.notes.get("confidence");
            assert!(matches!(c, Some(NoteValue::Number(c)) if c > 0.4), "{c:?}");
        }
    }
}

#[test]
fn a_gray_frame_is_refused() {
    let camera = CameraPreset::Global640.camera().unwrap();
    let family = BallMarker::new(DEFAULT_SIDE_M, BallParams::default()).unwrap();
    let mut det = Detector::new(plug(family), camera, DetectorParams::default()).unwrap();
    let gray = GrayImage::new(640, 480);
    assert!(det.detect(&gray.view()).is_err());
}

#[test]
fn the_sphere_correction_moves_the_centre_outward_near_the_edge() {
    // A ball half a metre away near the corner of a wide lens (the last moments of a
    // landing): its outline's centre lies farther out than its centre's image, by more than
    // a pixel; the correction gives it back.
    let camera = crate::geometry::Camera::from_hfov(640, 480, 100.0).unwrap();
    let centre = Vector3::new(0.3, 0.2, 0.3);
    let rho = 0.02;
    let truth = camera.project(&centre).unwrap();
    // The outline's radial extremes: the rays tangent to the sphere in the radial plane.
    let axis = centre.normalize();
    let alpha = (rho / centre.norm()).asin();
    let radial = Vector3::new(centre.x, centre.y, 0.0).normalize();
    let perp = (radial - axis * axis.dot(&radial)).normalize();
    let tilt = |s: f64| axis * alpha.cos() + perp * (s * alpha.sin());
    let (p1, p2) = (
        camera.project(&tilt(-1.0)).unwrap(),
        camera.project(&tilt(1.0)).unwrap(),
    );
    let outline_centre = 0.5 * (p1 + p2);
    let outline_radius = 0.5 * (p2 - p1).norm();
    assert!(
        (outline_centre - truth).norm() > 1.0,
        "{}",
        (outline_centre - truth).norm()
    );
    let fixed = sphere_center(&camera, outline_centre, outline_radius).unwrap();
    assert!((fixed - truth).norm() < 0.01, "{}", (fixed - truth).norm());
}

#[test]
fn the_print_is_orange_discs_on_black_at_the_balls_places() {
    let marker = BallMarker::new(DEFAULT_SIDE_M, BallParams::default()).unwrap();
    let px = 460;
    let rgb = marker.texture_rgb(px).expect("a coloured print");
    let gray = marker.texture(px);
    assert_eq!((rgb.width(), rgb.height()), (px, px));
    // Texel (c, r) covers X = (c + 0.5)/N·S − S/2, Y = S/2 − (r + 0.5)/N·S.
    let texel = |x: f64, y: f64| {
        let s = DEFAULT_SIDE_M;
        let c = ((x + s / 2.0) / s * px as f64).floor() as usize;
        let r = ((s / 2.0 - y) / s * px as f64).floor() as usize;
        (c, r)
    };
    for c in marker.layout().centers_m() {
        let (u, v) = texel(c.x, c.y);
        assert_eq!(rgb.get(u, v), Some(BALL_PRINT_SRGB), "a ball at {c:?}");
        assert!(gray.get(u, v).unwrap() > 100);
        // A radius and a half away: the board.
        let (u, v) = texel(c.x + 1.5 * marker.layout().ball_radius_m(), c.y);
        assert_eq!(rgb.get(u, v), Some([0, 0, 0]));
    }
    // The print's orange is the family's own colour.
    let table = ColourTable::new(&HsvRange::default());
    let [r, g, b] = BALL_PRINT_SRGB;
    assert!(table.test(r, g, b));
}
