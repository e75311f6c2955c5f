//! The `dots` family on small synthetic and rendered scenes.

use super::*;
use crate::detector::{Detector, DetectorParams};
use crate::geometry::MarkerToCamera;
use crate::markers::plug;
use crate::sim::{ColorMode, FrameExtras, Ground, PointPattern, Renderer, Scene, SensorParams};

#[test]
fn the_layout_is_the_renderers_and_an_a4_sheets() {
    let layout = DotLayout {
        side_m: DEFAULT_SIDE_M,
    };
    let c = layout.centers_m();
    assert!(((c[1] - c[0]).norm() - 0.126).abs() < 1e-12, "126 mm apart");
    assert!(
        (layout.dot_radius_m() - 0.021).abs() < 1e-12,
        "42 mm across"
    );
    assert!((PointPattern::Dots.board_side_m() - 0.21).abs() < 1e-12);
    let objects = PointPattern::Dots.objects();
    for ((dot, c), albedo) in objects.dots.iter().zip(c).zip(ALBEDO) {
        assert_eq!(dot.center_m, (c.x, c.y));
        assert!((dot.radius_m - layout.dot_radius_m()).abs() < 1e-15);
        assert_eq!(dot.albedo, albedo);
    }
}

#[test]
fn each_print_colour_passes_its_own_table_and_no_other() {
    let tables = BalancedTables::new(&DotColours::default(), WhiteBalance::NEUTRAL);
    for (k, [r, g, b]) in PRINT_SRGB.iter().copied().enumerate() {
        for (j, table) in tables.colours.iter().enumerate() {
            assert_eq!(
                table.test(r, g, b),
                j == k,
                "{} in {}'s table",
                NAMES[k],
                NAMES[j]
            );
        }
    }
    // White paper, gray, black: none.
    for v in [0u8, 128, 255] {
        assert!(tables.colours.iter().all(|t| !t.test(v, v, v)));
    }
}

#[test]
fn the_cyclic_order_is_that_of_a_view_of_the_front() {
    let marker = DotMarker::new(DEFAULT_SIDE_M, DotParams::default()).unwrap();
    // A face-on view: image x along the marker's x, image y against its y.
    let seen = marker.keypoints.map(|p| Vector2::new(p.x, -p.y));
    assert!(convex_with(&seen, marker.orientation));
    // Seen from behind (mirrored), or with two colours swapped: not the pattern.
    let mirrored = seen.map(|p| Vector2::new(-p.x, p.y));
    assert!(!convex_with(&mirrored, marker.orientation));
    let swapped = [seen[1], seen[0], seen[2], seen[3]];
    assert!(!convex_with(&swapped, marker.orientation));
}

#[test]
fn the_print_is_white_with_the_four_colours_at_their_places() {
    let marker = DotMarker::new(DEFAULT_SIDE_M, DotParams::default()).unwrap();
    let px = 420;
    let rgb = marker.texture_rgb(px).unwrap();
    let s = DEFAULT_SIDE_M;
    let texel = |x: f64, y: f64| {
        (
            ((x + s / 2.0) / s * px as f64) as usize,
            ((s / 2.0 - y) / s * px as f64) as usize,
        )
    };
    for (c, colour) in marker.layout().centers_m().iter().zip(PRINT_SRGB) {
        let (u, v) = texel(c.x, c.y);
        assert_eq!(rgb.get(u, v), Some(colour));
    }
    let (u, v) = texel(0.0, 0.0);
    assert_eq!(rgb.get(u, v), Some([255; 3]));
    assert!(marker.svg().contains("#cb3f3f"));
}

#[test]
fn a_rendered_sheet_is_found_at_its_pose() {
    let camera = crate::geometry::Camera::from_hfov(1280, 720, 70.0).unwrap();
    let scene = Scene::with_points(PointPattern::Dots, Ground::Grass, 3);
    let renderer = Renderer::new(camera.clone(), 2);
    let family = DotMarker::new(DEFAULT_SIDE_M, DotParams::default()).unwrap();
    let mut det = Detector::new(plug(family), camera, DetectorParams::default()).unwrap();
    for (k, (pos, yaw)) in [
        (Vector3::new(0.1, -0.05, 1.0), 0.0),
        (Vector3::new(-0.2, 0.1, 2.0), 1.3),
        (Vector3::new(0.3, 0.2, 1.5), -2.4),
    ]
    .into_iter()
    .enumerate()
    {
        let up = Vector3::new(-f64::sin(yaw), f64::cos(yaw), 0.0);
        let pose = MarkerToCamera::look_at(&pos, &Vector3::new(0.02, 0.0, 0.0), &up).unwrap();
        let image = renderer.render_exposure(
            &scene,
            std::slice::from_ref(&pose),
            &SensorParams::default(),
            k as u64,
            &FrameExtras::default(),
            ColorMode::Rgb,
        );
        let r = det.detect_frame(&image.view_as(ColorMode::Rgb)).unwrap();
        let d = r.detection.unwrap_or_else(|| panic!("pose {k}"));
        let m: &MarkerToCamera = &d.estimate.marker_to_camera;
        let range = pos.norm();
        assert!(
            (m.translation - pose.translation).norm() < 0.01 * range,
            "pose {k}: {:?} vs {:?}",
            m.translation,
            pose.translation
        );
        assert!(m.rotation_error(&pose).to_degrees() < 2.0, "pose {k}");
    }
}

#[test]
fn the_perspective_bias_of_the_dots_centres_is_corrected_once_a_pose_is_known() {
    // Close and steep (0.3 m away, 55° from the sheet's normal): a dot's centroid, the centre
    // of its image ellipse, lies off the image of its centre by a good part of a pixel. With
    // the correction the keypoints are the images of the centres.
    let camera = crate::geometry::Camera::from_hfov(1280, 720, 70.0).unwrap();
    let scene = Scene::with_points(PointPattern::Dots, Ground::Concrete, 3);
    let renderer = Renderer::new(camera.clone(), 4);
    let tilt = 55f64.to_radians();
    let pos = Vector3::new(0.0, -0.3 * tilt.sin(), 0.3 * tilt.cos());
    let pose = MarkerToCamera::look_at(&pos, &Vector3::zeros(), &Vector3::y()).unwrap();
    let image = renderer.render_exposure(
        &scene,
        std::slice::from_ref(&pose),
        &SensorParams {
            read_noise_e: 0.0,
            ..SensorParams::default()
        },
        1,
        &FrameExtras::default(),
        ColorMode::Rgb,
    );
    let mut worst = [0.0f64; 2];
    for (k, correct) in [false, true].into_iter().enumerate() {
        let params = DotParams {
            correct_perspective: correct,
            ..DotParams::default()
        };
        let family = DotMarker::new(DEFAULT_SIDE_M, params).unwrap();
        let mut det =
            Detector::new(plug(family), camera.clone(), DetectorParams::default()).unwrap();
        let r = det.detect_frame(&image.view_as(ColorMode::Rgb)).unwrap();
        let d = r.detection.expect("the sheet");
        for c in d.keypoints.iter() {
            let truth = camera.project(&pose.apply(&c.marker_m)).unwrap();
            worst[k] = worst[k].max((c.image_px - truth).norm());
        }
    }
    eprintln!(
        "keypoint error, worst of four: {:.3} px raw, {:.3} px corrected",
        worst[0], worst[1]
    );
    assert!(worst[0] > 0.3, "the bias shows: {worst:?}");
    assert!(worst[1] < 0.5 * worst[0], "{worst:?}");
}

#[test]
fn a_shadows_straight_edge_splits_the_paper_and_a_patchwork_does_not() {
    // The nine samples of a square sheet 20 px across: centre, sides' middles, inner points.
    let at = [
        (0.0, 0.0),
        (0.0, -10.0),
        (10.0, 0.0),
        (0.0, 10.0),
        (-10.0, 0.0),
        (-3.3, -3.3),
        (3.3, -3.3),
        (3.3, 3.3),
        (-3.3, 3.3),
    ]
    .map(|(x, y)| Vector2::new(x, y));
    let with = |value: &dyn Fn(Vector2<f64>) -> f64| at.map(|p| (p, value(p)));
    // A diagonal edge: lit above the line x + y = 4, half as bright below.
    let shadowed = with(&|p| if p.x + p.y > 4.0 { 230.0 } else { 115.0 });
    assert_eq!(shadow_split(&shadowed), Some(230.0));
    // The same two levels in a checker: no straight edge between them.
    let checker = with(&|p| {
        if (p.x > 0.0) == (p.y > 0.0) {
            230.0
        } else {
            115.0
        }
    });
    assert_eq!(shadow_split(&checker), None);
    // A shade too deep for sunlit paper, or a side itself uneven.
    let deep = with(&|p| if p.x + p.y > 4.0 { 230.0 } else { 30.0 });
    assert_eq!(shadow_split(&deep), None);
    let uneven = with(&|p| {
        if p.x + p.y > 4.0 {
            230.0
        } else {
            80.0 + 4.0 * (p.x + 10.0)
        }
    });
    assert_eq!(shadow_split(&uneven), None);
}
