//! The family's unit tests: each stage on small synthetic ellipses and images.

use super::*;

/// A circle of radius `r` at (300 + x, 200 + y) fitted to contour `contour`.
fn circle(x: f64, y: f64, r: f64, contour: usize) -> ContourEllipse {
    ContourEllipse {
        ellipse: Ellipse {
            center: Vector2::new(300.0 + x, 200.0 + y),
            a: r,
            b: r,
            angle: 0.0,
        },
        contour,
    }
}

#[test]
fn texture_has_the_documented_layout() {
    let m = ConcentricMarker::new(1.0, ConcentricParams::default()).unwrap();
    let black = |x: f64, y: f64| m.is_black(x, y);
    let r = OUTER_RADIUS_RATIO;
    assert!(!black(0.49, 0.0), "margin");
    assert!(black(0.93 * r, 0.0), "ring");
    assert!(!black(0.8 * r, 0.0), "paper inside the ring");
    let off = INNER_OFFSET_RATIO * r;
    assert!(black(-off, off) && black(off, off) && black(off, -off) && black(-off, -off));
    assert!(black(0.31 * r, 0.0), "central disk");
    // The replica: its ring and inner circles are white.
    let r1 = NEST_RATIO * r;
    assert!(!black(0.93 * r1, 0.0));
    assert!(!black(-INNER_OFFSET_RATIO * r1, INNER_OFFSET_RATIO * r1));
    assert!(black(0.6 * r1, 0.0));
    // The top-left circle is the biggest.
    assert!(black(-off - 0.18 * r, off) && !black(off + 0.18 * r, off));
    assert!(m.svg().contains("<circle"));
}

#[test]
fn a_new_level_joins_after_ten_frames_and_a_lone_level_is_used_at_once() {
    let (outer, inner, both) = (1u8, 2u8, 3u8);
    let mut switch = LevelSwitch::default();
    let frame = |switch: &mut LevelSwitch, visible: Option<u8>| {
        let used = visible.map(|v| switch.take(v));
        switch.commit(visible.is_some());
        used
    };
    // The first frame uses what it sees.
    assert_eq!(frame(&mut switch, Some(outer)), Some(outer));
    // The replica comes into view: nine frames stay on the outer level, the tenth uses both.
    for _ in 0..LEVEL_SWITCH_FRAMES - 1 {
        assert_eq!(frame(&mut switch, Some(both)), Some(outer));
    }
    assert_eq!(frame(&mut switch, Some(both)), Some(both));
    // The outer ring leaves the frame: the replica alone at once.
    assert_eq!(frame(&mut switch, Some(inner)), Some(inner));
    // The outer ring flickers back for a few frames: the pose stays on the replica.
    for visible in [both, both, inner, both, both] {
        assert_eq!(frame(&mut switch, Some(visible)), Some(inner));
    }
    // A missed frame breaks the run of agreeing frames.
    assert_eq!(frame(&mut switch, Some(inner)), Some(inner));
    for _ in 0..LEVEL_SWITCH_FRAMES - 1 {
        frame(&mut switch, Some(both));
    }
    frame(&mut switch, None);
    assert_eq!(frame(&mut switch, Some(both)), Some(inner));
    // Only the outer level seen: used at once, even while the replica was in use.
    assert_eq!(frame(&mut switch, Some(outer)), Some(outer));
}

#[test]
fn a_ring_whose_edges_are_lost_stands_on_its_inner_edge_or_the_central_disk() {
    let r = 100.0;
    let off = INNER_OFFSET_RATIO * r;
    let mut marker = vec![
        circle(0.0, 0.0, RING_INNER_RATIO * r, 1),
        circle(-off, -off, INNER_RADIUS_RATIOS[0] * r, 2),
        circle(off, -off, INNER_RADIUS_RATIOS[1] * r, 3),
        circle(off, off, INNER_RADIUS_RATIOS[2] * r, 4),
        circle(-off, off, INNER_RADIUS_RATIOS[3] * r, 5),
        circle(0.0, 0.0, CENTRAL_RATIO * r, 6),
    ];
    let params = ConcentricParams::default();
    let mut levels = Vec::new();
    let ring_of = |out: &[ConcentricCandidate]| -> Vec<[ContourEllipse; 2]> {
        out.iter().map(|c| c.levels[0].unwrap().ring).collect()
    };
    // Without the outer edge: one level, its outer edge implied at R by the inner one.
    let mut out = Vec::new();
    group_levels(&mut marker.clone(), &params, &mut levels, &mut out);
    let rings = ring_of(&out);
    assert_eq!(rings.len(), 1, "{rings:?}");
    assert_eq!(rings[0][0].contour, NO_CONTOUR);
    assert!((rings[0][0].ellipse.mean_radius() - r).abs() < 1e-9);
    assert_eq!(rings[0][1].contour, 1);
    // Without either ring edge (an occluder across both): the central disk stands for the
    // ring, both edges implied.
    let mut no_ring: Vec<_> = marker.iter().filter(|c| c.contour != 1).copied().collect();
    let mut out = Vec::new();
    group_levels(&mut no_ring, &params, &mut levels, &mut out);
    let rings = ring_of(&out);
    assert_eq!(rings.len(), 1, "{rings:?}");
    assert_eq!(
        (rings[0][0].contour, rings[0][1].contour),
        (NO_CONTOUR, NO_CONTOUR)
    );
    assert!((rings[0][0].ellipse.mean_radius() - r).abs() < 1e-9);
    assert!((rings[0][1].ellipse.mean_radius() - RING_INNER_RATIO * r).abs() < 1e-9);
    // With it: the real edge, and the inner edge makes no second candidate.
    marker.push(circle(0.0, 0.0, r, 0));
    let mut out = Vec::new();
    group_levels(&mut marker, &params, &mut levels, &mut out);
    let rings = ring_of(&out);
    assert_eq!(rings.len(), 1, "{rings:?}");
    assert_eq!((rings[0][0].contour, rings[0][1].contour), (0, 1));
}

#[test]
fn three_inner_circles_make_a_level_with_a_placeholder_for_the_fourth() {
    let r = 100.0;
    let off = INNER_OFFSET_RATIO * r;
    // Image slots round the square (y down), the bottom-left circle (contour 5) hidden.
    let marker = vec![
        circle(0.0, 0.0, r, 0),
        circle(0.0, 0.0, RING_INNER_RATIO * r, 1),
        circle(-off, -off, INNER_RADIUS_RATIOS[0] * r, 2),
        circle(off, -off, INNER_RADIUS_RATIOS[1] * r, 3),
        circle(off, off, INNER_RADIUS_RATIOS[2] * r, 4),
        circle(0.0, 0.0, CENTRAL_RATIO * r, 6),
    ];
    let params = ConcentricParams::default();
    let mut levels = Vec::new();
    let levels_of = |ellipses: &[ContourEllipse], levels: &mut Vec<_>| -> Vec<LevelFits> {
        let mut out = Vec::new();
        group_levels(&mut ellipses.to_vec(), &params, levels, &mut out);
        out.iter()
            .map(|c| {
                assert!(c.levels[1].is_none(), "a level of three is never merged");
                c.levels[0].unwrap()
            })
            .collect()
    };
    let hidden_at = Vector2::new(300.0 - off, 200.0 + off);
    let check = |found: &[LevelFits], ring: (usize, usize)| {
        assert_eq!(found.len(), 1, "{found:?}");
        let slot = found[0].missing().expect("a placeholder");
        let placeholder = found[0].inner[slot];
        assert!((placeholder.ellipse.center - hidden_at).norm() < 1e-9);
        assert_eq!(placeholder.ellipse.area(), 0.0);
        let contours = (found[0].ring[0].contour, found[0].ring[1].contour);
        assert_eq!(contours, ring);
        assert!((found[0].ring[0].ellipse.mean_radius() - r).abs() < 1e-9);
    };
    // With the ring's two edges.
    check(&levels_of(&marker, &mut levels), (0, 1));
    // With the inner edge alone (taken for the outer edge, the circles' spacing is 16%
    // off), and with the central disk alone.
    let inner_edge: Vec<_> = marker.iter().filter(|c| c.contour != 0).copied().collect();
    check(&levels_of(&inner_edge, &mut levels), (NO_CONTOUR, 1));
    let disk: Vec<_> = marker.iter().filter(|c| c.contour > 1).copied().collect();
    check(&levels_of(&disk, &mut levels), (NO_CONTOUR, NO_CONTOUR));
    // Not where a ring has four: a whole marker elsewhere is the only level.
    let mut with_whole = marker.clone();
    with_whole.extend(marker.iter().map(|c| ContourEllipse {
        ellipse: Ellipse {
            center: c.ellipse.center + Vector2::new(400.0, 0.0),
            ..c.ellipse
        },
        contour: c.contour + 10,
    }));
    with_whole.push(circle(400.0 - off, off, INNER_RADIUS_RATIOS[3] * r, 15));
    let found = levels_of(&with_whole, &mut levels);
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!(found[0].missing(), None);
    // Two circles make nothing, nor three whose spacing fits neither ring edge nor the
    // central disk (a third closer together).
    let two: Vec<_> = marker.iter().filter(|c| c.contour != 4).copied().collect();
    assert!(levels_of(&two, &mut levels).is_empty());
    let shrunk: Vec<_> = marker
        .iter()
        .map(|c| match c.contour {
            2..=4 => ContourEllipse {
                ellipse: Ellipse {
                    center: Vector2::new(300.0, 200.0)
                        + (c.ellipse.center - Vector2::new(300.0, 200.0)) / 1.35,
                    ..c.ellipse
                },
                ..*c
            },
            _ => *c,
        })
        .collect();
    assert!(levels_of(&shrunk, &mut levels).is_empty());
}

#[test]
fn a_ring_edge_off_the_inner_circles_scale_is_left_out() {
    // Inner centres round a square of side 2·k·R about (100, 80), R = 50 px, slightly
    // foreshortened along y (the affine scale is the geometric mean).
    let (r, squash) = (50.0, 0.8f64);
    let a = INNER_OFFSET_RATIO * r;
    let mut centres = [Vector2::new(100.0, 80.0); 6];
    for (c, (sx, sy)) in centres.iter_mut().zip(INNER_SIGNS) {
        *c += Vector2::new(sx * a, sy * a * squash);
    }
    let mean_r = r * squash.sqrt();
    let radii = |outer: f64, inner: f64| [0.0, 0.0, 0.0, 0.0, outer, inner];
    let inner = RING_INNER_RATIO * mean_r;
    assert_eq!(ring_edges_ok(&centres, &radii(mean_r, inner)), [true, true]);
    // The replica's outer edge taken for the central disk's (0.33 / 0.30).
    assert_eq!(
        ring_edges_ok(&centres, &radii(1.1 * mean_r, inner)),
        [false, true]
    );
    // Both edges on the same one.
    assert_eq!(
        ring_edges_ok(&centres, &radii(mean_r, mean_r)),
        [true, false]
    );
}

#[test]
fn perspective_bias_vanishes_fronto_parallel() {
    let cam = Camera::from_hfov(640, 480, 60.0).unwrap();
    let pose = MarkerToCamera::look_at(
        &Vector3::new(0.0, 0.0, 3.0),
        &Vector3::zeros(),
        &Vector3::y(),
    )
    .unwrap();
    let h = ideal_homography(&cam, &pose);
    let b = centre_bias(&h, Vector2::new(0.1, 0.2), 0.05).unwrap();
    assert!(b.norm() < 1e-9);
    let tilted = MarkerToCamera::look_at(
        &Vector3::new(2.0, 0.0, 2.0),
        &Vector3::zeros(),
        &Vector3::y(),
    )
    .unwrap();
    let h = ideal_homography(&cam, &tilted);
    assert!(centre_bias(&h, Vector2::zeros(), 0.45).unwrap().norm() > 0.5);
}

#[test]
fn four_circles_name_their_turn_only_with_the_markers_sizes() {
    // The outer level seen face on, 100 px to the level's radius, y down in the image.
    let r = 100.0;
    let off = INNER_OFFSET_RATIO * r;
    let slots = [(-off, -off), (off, -off), (off, off), (-off, off)];
    let mut centres = [Vector2::new(300.0, 200.0); 6];
    for (c, (x, y)) in centres.iter_mut().zip(slots) {
        *c = Vector2::new(300.0 + x, 200.0 + y);
    }
    let area = |radius_px: f64| std::f64::consts::PI * radius_px * radius_px;
    // The marker's sizes, turned by one slot: the biggest circle (TL) at image slot 1.
    let mut areas = [0.0; 6];
    for j in 0..4 {
        areas[j] = area(INNER_RADIUS_RATIOS[(j + 3) % 4] * r);
    }
    let (turn, err, second) = best_rotation(1.0, 0, &centres, &areas, None).unwrap();
    assert_eq!(turn, 1);
    assert!(err < 1e-6 && second - err > 1.5, "{err} {second}");
    // Four of one size fit every turn alike: no turn is named.
    let areas = [area(0.136 * r); 6];
    let (_, err, second) = best_rotation(1.0, 0, &centres, &areas, None).unwrap();
    assert!(second - err < FOUR_AREA_MARGIN, "{err} {second}");
}
