//! The `sectors` marker's geometry.

use super::*;

#[test]
fn the_layout_holds_the_papers_zones_and_table_6s_keypoints() {
    let m = SectorLayout { side_m: 1.0 };
    let white = |r: f64, deg: f64| {
        let a = deg.to_radians();
        m.is_white(r * a.cos(), r * a.sin())
    };
    // Zone 0: seven white fans and the black one on +X.
    let zone0: Vec<bool> = (0..8).map(|k| white(0.08, k as f64 * 45.0)).collect();
    assert_eq!(zone0, [false, true, true, true, true, true, true, true]);
    // Zone 1: white and black in turn, white on +X.
    let zone1: Vec<bool> = (0..8).map(|k| white(0.22, k as f64 * 45.0)).collect();
    assert_eq!(zone1, [true, false, true, false, true, false, true, false]);
    // Zone 2 at the profile's radius: 14 runs, 7 black; the wide white from 333.4° to 45°.
    let codes: Vec<bool> = (0..3600)
        .map(|k| white(PROFILE_RADIUS, k as f64 / 10.0))
        .collect();
    let changes = (0..3600)
        .filter(|&k| codes[k] != codes[(k + 3599) % 3600])
        .count();
    assert_eq!(changes, 14);
    assert!((3335..3600).chain(0..450).all(|k| codes[k]));
    // Table 6: the boundaries at (±0.175, ±0.35) m, our P4, P6, P12 and P14.
    for (n, want) in [
        (4, (0.175, 0.35)),
        (6, (-0.175, 0.35)),
        (12, (-0.175, -0.35)),
        (14, (0.175, -0.35)),
    ] {
        let (x, y) = m.profile_point_m(n);
        assert!(
            (x - want.0).abs() < 1e-9 && (y - want.1).abs() < 1e-9,
            "P{n}: ({x}, {y})"
        );
    }
    // The wide white between P2 and P3.
    assert!((SectorLayout::boundary_deg(2) - 333.434_948_822_922).abs() < 1e-9);
    assert!((SectorLayout::boundary_deg(3) - 45.0).abs() < 1e-9);
    // Zone 2's rays meet the square's perimeter every S/4, from the middle of the right side.
    for k in 0..16 {
        let a = ray_angle(k);
        let t = 0.5 / a.cos().abs().max(a.sin().abs());
        let (x, y) = (t * a.cos(), t * a.sin());
        // The perimeter's length from (0.5, 0) counter-clockwise to (x, y).
        let along = if x > 0.49999 && y >= -1e-9 {
            y
        } else if y > 0.49999 {
            0.5 + (0.5 - x)
        } else if x < -0.49999 {
            1.5 + (0.5 - y)
        } else if y < -0.49999 {
            2.5 + (x + 0.5)
        } else {
            3.5 + (y + 0.5)
        };
        assert!((along - 0.25 * k as f64).abs() < 1e-9, "ray {k}: {along}");
    }
}

#[test]
fn the_print_and_the_svg_agree_with_the_layout() {
    let m = SectorLayout { side_m: 0.8 };
    let t = m.texture(200);
    assert_eq!((t.width(), t.height()), (200, 200));
    // Texel centres well inside an area are its colour.
    for (c, r) in [
        (100, 100),
        (118, 100),
        (100, 60),
        (130, 130),
        (170, 100),
        (60, 140),
        (5, 5),
    ] {
        let x = (c as f64 + 0.5) / 200.0 * 0.8 - 0.4;
        let y = 0.4 - (r as f64 + 0.5) / 200.0 * 0.8;
        let want = if m.is_white(x, y) { 255 } else { 0 };
        let got = t.view().at(c, r);
        assert!(
            (i32::from(got) - want).abs() <= 64,
            "({c}, {r}): {got} vs {want}"
        );
    }
    let svg = m.svg();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    // One black fan in zone 0, four in zone 1, seven slices in zone 2.
    assert_eq!(svg.matches("<path").count(), 1 + 4 + 7);
    assert!(svg.contains("width=\"800mm\""));
}

#[test]
fn the_drawing_in_docs_is_the_layouts() {
    // README's drawing of the marker (1 m) is this layout's SVG; regenerate it with
    // `cargo test --lib sectors -- --ignored write_the_drawing` after a change.
    let committed = include_str!("../../../docs/sectors.svg");
    assert_eq!(committed, SectorLayout { side_m: 1.0 }.svg());
}

#[test]
#[ignore = "writes docs/sectors.svg"]
fn write_the_drawing() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/sectors.svg");
    std::fs::write(path, SectorLayout { side_m: 1.0 }.svg()).unwrap();
}

#[test]
#[ignore = "writes /tmp/sectors.png"]
fn write_the_print() {
    let print = SectorLayout { side_m: 1.0 }.texture(400);
    crate::image::save_gray(std::path::Path::new("/tmp/sectors.png"), &print).unwrap();
}

/// A frame of the `night` flight (about 5 lx, the lamp's light falling off to the left) and
/// one of the day's, at 640×480.
fn night_and_day_frames() -> (GrayImage, GrayImage, crate::geometry::Camera) {
    use crate::sim::{CameraPreset, Renderer, Scenario, ScenarioName};
    let camera = CameraPreset::Global640.camera().unwrap();
    let family = crate::markers::Family::Sectors.build(1.0).unwrap();
    let renderer = Renderer::new(camera.clone(), 1);
    let frame = |name| {
        let scenario = Scenario::new(name, camera.clone(), 20, 15.0, 1).unwrap();
        let scene = scenario.scene(family.as_ref(), 512);
        scenario.render_frame(8, &renderer, &scene).0
    };
    (
        frame(ScenarioName::Night),
        frame(ScenarioName::LandingDay),
        camera,
    )
}

#[test]
fn night_is_where_the_clock_says_night_and_the_frame_is_dark() {
    use crate::detector::{Detector, DetectorParams};
    let (night, day, camera) = night_and_day_frames();
    let run = |mode, clock, frame: &GrayImage| {
        let family = SectorMarker::new(
            1.0,
            SectorParams {
                mode,
                clock,
                ..SectorParams::default()
            },
        )
        .unwrap();
        let mut det = Detector::new(
            crate::markers::plug(family),
            camera.clone(),
            DetectorParams::default(),
        )
        .unwrap();
        let r = det.detect(&frame.view()).unwrap();
        (
            r.detection.is_some(),
            r.notes.text("light").unwrap(),
            r.notes.text("search").unwrap(),
        )
    };
    let at = |h: u16| Clock::At(h * 60);
    // Night by the clock (19:00 to 06:00 by default) and dark: the night path, over the whole
    // frame.
    assert_eq!(
        run(LightMode::Auto, at(23), &night),
        (true, "night", "night_acquired")
    );
    assert_eq!(run(LightMode::Auto, at(3), &night).1, "night");
    // Day by the clock, or a light frame: the day path (which reads this night too).
    assert_eq!(
        run(LightMode::Auto, at(12), &night),
        (true, "day", "acquired")
    );
    assert_eq!(run(LightMode::Auto, at(23), &day).1, "day");
    // Forced either way.
    assert_eq!(run(LightMode::Night, at(12), &night).1, "night");
    assert_eq!(run(LightMode::Night, at(12), &day).1, "night");
    assert_eq!(run(LightMode::Day, at(23), &night).1, "day");
}

#[test]
fn the_night_path_finds_the_marker_tracked_and_not() {
    use crate::detector::{Detector, DetectorParams};
    let (night, _, camera) = night_and_day_frames();
    let family = SectorMarker::new(
        1.0,
        SectorParams {
            mode: LightMode::Night,
            ..SectorParams::default()
        },
    )
    .unwrap();
    let mut det = Detector::new(
        crate::markers::plug(family),
        camera,
        DetectorParams::default(),
    )
    .unwrap();
    let first = det.detect(&night.view()).unwrap();
    let second = det.detect(&night.view()).unwrap();
    assert_eq!(first.notes.text("search"), Some("night_acquired"));
    assert_eq!(second.notes.text("search"), Some("night_tracked"));
    let (a, b) = (first.detection.unwrap(), second.detection.unwrap());
    assert!((a.center_px - b.center_px).norm() < 0.05);
    assert!(
        a.estimate.reproj_err_px < 0.5,
        "{}",
        a.estimate.reproj_err_px
    );
}

/// The print at `px`×`px` (the marker filling it) with zone 1 turned by `turn_deg` about the
/// centre.
fn print_with_zone1_turned(px: usize, turn_deg: f64) -> GrayImage {
    let m = SectorLayout { side_m: 1.0 };
    let (sn, cs) = turn_deg.to_radians().sin_cos();
    GrayImage::from_fn(px, px, |c, r| {
        let x = (c as f64 + 0.5) / px as f64 - 0.5;
        let y = 0.5 - (r as f64 + 0.5) / px as f64;
        let rad = x.hypot(y);
        let white = if (R1..R2).contains(&rad) {
            m.is_white(cs * x + sn * y, -sn * x + cs * y)
        } else {
            m.is_white(x, y)
        };
        if white {
            230
        } else {
            25
        }
    })
}

#[test]
fn zone_1s_edges_must_lie_where_zone_2s_put_them() {
    let marker = SectorMarker::new(1.0, SectorParams::default()).unwrap();
    let mut own = SectorScratch::default();
    let mut read = search::ReadScratch::default();
    let centre = nalgebra::Vector2::new(99.5, 99.5);
    let mut reads = |turn: f64| {
        let image = print_with_zone1_turned(200, turn);
        let found = search::read_at(
            &image.view(),
            centre,
            (0.9 * R2 * 200.0, 1.05 * R3 * 200.0),
            &mut read,
        )
        .expect("zone 2 reads whatever zone 1 holds");
        marker.zone1_reads(&image.view(), &found, &mut own)
    };
    // The marker as printed; zone 1 turned 3° (within the blur's shifts) still reads.
    assert!(reads(0.0));
    assert!(reads(3.0));
    // Turned 12° or 15° (its edges where a chessboard read as the marker had them): not it.
    assert!(!reads(12.0));
    assert!(!reads(-15.0));
}
