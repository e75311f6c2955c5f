//! End to end: each family on rendered scenes, over a grid of distance × tilt × yaw.

use nalgebra::Vector3;
use touchdown::detector::{Detector, DetectorParams};
use touchdown::geometry::{Camera, MarkerToCamera};
use touchdown::markers::Family;
use touchdown::sim::{
    frame_truth, CameraPreset, Ground, Renderer, Scenario, ScenarioName, Scene, SensorParams,
};

const CENTER_TOL_PX: f64 = 0.5;
const DIRECTION_TOL_DEG: f64 = 1.0;
const POSITION_TOL_RATIO: f64 = 0.02;
/// Rotation from a few planar keypoints weakens with range: the perspective that reveals the
/// tilt shrinks with the marker's image, and near a fronto-parallel view the image changes only
/// with the cosine of the tilt (a 6° tilt of a 40 px marker moves its points by 0.2 px).
/// Tolerance: this many degrees per metre of range, at least 1°.
const ROTATION_TOL_DEG_PER_M: f64 = 1.0;

fn pose(distance: f64, tilt_deg: f64, yaw_deg: f64) -> MarkerToCamera {
    let tilt = tilt_deg.to_radians();
    let yaw = yaw_deg.to_radians();
    let pos = Vector3::new(distance * tilt.sin(), 0.0, distance * tilt.cos());
    let up = Vector3::new(-yaw.sin(), yaw.cos(), 0.0);
    MarkerToCamera::look_at(&pos, &Vector3::new(0.0, 0.0, 0.0), &up).unwrap()
}

/// Renders every view of the grid and checks detection and accuracy; a view in `may_miss`
/// (distance, tilt, yaw) may go undetected (a detection there is still checked).
fn run_grid(
    kind: Family,
    camera: Camera,
    distances: &[f64],
    tilts: &[f64],
    yaws: &[f64],
    may_miss: &[(f64, f64, f64)],
) {
    let family = kind.build(1.0).unwrap();
    let scene = Scene::with_marker(family.as_ref(), 2048, Ground::Grass, 7);
    let renderer = Renderer::new(camera.clone(), 3);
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
                // Unrelated views: a detector of its own each, with no state from the last.
                let mut detector = Detector::new(
                    kind.build(1.0).unwrap(),
                    camera.clone(),
                    DetectorParams::default(),
                )
                .unwrap();
                let res = detector.detect(&img.view()).unwrap();
                let case = format!("d={d} tilt={tilt} yaw={yaw}");
                let Some(det) = res.detection else {
                    if !may_miss.contains(&(d, tilt, yaw)) {
                        misses.push(case);
                    }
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
    eprintln!("{}: worst case: {}", kind.name(), worst.1);
    assert!(misses.is_empty(), "missed: {misses:?}");
    assert!(worst.0 <= 1.0, "worst case over tolerance: {}", worst.1);
}

#[test]
fn detects_square_across_distance_tilt_and_yaw_on_global640() {
    run_grid(
        Family::Square,
        CameraPreset::Global640.camera().unwrap(),
        &[1.5, 4.0, 9.0],
        &[0.0, 30.0, 50.0],
        &[0.0, 75.0, 200.0],
        &[],
    );
}

#[test]
fn detects_concentric_across_distance_tilt_and_yaw_on_phantom720() {
    run_grid(
        Family::Concentric,
        CameraPreset::Phantom720.camera().unwrap(),
        &[1.5, 4.0, 9.0],
        &[0.0, 30.0, 50.0],
        &[0.0, 75.0, 200.0],
        // At 9 m and 50° with this yaw the marker is found in 11 of 30 noise draws (14 of 30
        // with the renderer before its speed-up; 30 of 30 at yaw 0 or 75, or at 30° tilt): a
        // known gap of the family's range (issue 4), not a property of one noise draw.
        &[(9.0, 50.0, 200.0)],
    );
}

#[test]
fn detects_concentric_through_a_140_degree_fisheye() {
    // Ellipses are fitted to undistorted edge points, never to an undistorted frame.
    run_grid(
        Family::Concentric,
        CameraPreset::Fisheye1280.camera().unwrap(),
        &[1.2, 3.0],
        &[0.0, 40.0],
        &[30.0, 250.0],
        &[],
    );
}

#[test]
fn concentric_finds_nothing_on_empty_ground_or_a_square_marker() {
    let camera = CameraPreset::Phantom720.camera().unwrap();
    let concentric = Family::Concentric.build(1.0).unwrap();
    let mut detector = Detector::new(
        Family::Concentric.build(1.0).unwrap(),
        camera.clone(),
        DetectorParams::default(),
    )
    .unwrap();
    let renderer = Renderer::new(camera.clone(), 2);
    let empty = Scenario::new(ScenarioName::Empty, camera.clone(), 12, 10.0, 5).unwrap();
    let scene = empty.scene(concentric.as_ref(), 256);
    for i in 0..empty.poses.len() {
        let (img, _) = empty.render_frame(i, &renderer, &scene);
        let res = detector.detect(&img.view()).unwrap();
        assert!(res.detection.is_none(), "false positive on empty frame {i}");
    }
    let square = Family::Square.build(1.0).unwrap();
    let scene = Scene::with_marker(square.as_ref(), 1024, Ground::Concrete, 2);
    for d in [1.5, 4.0] {
        let img = renderer.render(&scene, &pose(d, 20.0, 30.0), &SensorParams::default(), 3);
        assert!(
            detector.detect(&img.view()).unwrap().detection.is_none(),
            "square marker at {d} m taken for concentric"
        );
    }
}

/// The concentric marker on grass (texture seed `seed`) and a 3×3 renderer of `preset`.
fn concentric_scene(preset: CameraPreset, seed: u32) -> (Scene, Renderer) {
    let family = Family::Concentric.build(1.0).unwrap();
    let scene = Scene::with_marker(family.as_ref(), 2048, Ground::Grass, seed);
    (scene, Renderer::new(preset.camera().unwrap(), 3))
}

/// The concentric marker with `params`, detected by a fresh detector on the view `truth` of
/// `scene` (noise draw `seed`).
fn detect_view(
    renderer: &Renderer,
    scene: &Scene,
    truth: &MarkerToCamera,
    seed: u64,
    params: touchdown::markers::ConcentricParams,
) -> Option<touchdown::detector::Detection> {
    let img = renderer.render(scene, truth, &SensorParams::default(), seed);
    let marker = touchdown::markers::ConcentricMarker::new(1.0, params).unwrap();
    let camera = renderer.camera().clone();
    let mut detector = Detector::new(
        touchdown::markers::plug(marker),
        camera,
        DetectorParams::default(),
    )
    .unwrap();
    detector.detect(&img.view()).unwrap().detection
}

#[test]
fn perspective_correction_of_circle_centres_improves_the_pose() {
    use touchdown::markers::ConcentricParams;
    let (scene, renderer) = concentric_scene(CameraPreset::Phantom720, 4);
    let mut errors = [Vec::new(), Vec::new()];
    for (k, correct) in [false, true].into_iter().enumerate() {
        let params = ConcentricParams {
            correct_perspective_bias: correct,
            ..Default::default()
        };
        for (i, (d, tilt, yaw)) in [
            (1.2, 45.0, 10.0),
            (2.0, 50.0, 100.0),
            (1.5, 35.0, 230.0),
            (3.0, 45.0, 300.0),
        ]
        .into_iter()
        .enumerate()
        {
            let truth = pose(d, tilt, yaw);
            let det = detect_view(&renderer, &scene, &truth, i as u64, params)
                .unwrap_or_else(|| panic!("not found at {d} m, correction {correct}"));
            let e = det.estimate.marker_to_camera;
            errors[k].push((
                (e.translation - truth.translation).norm() / truth.translation.norm() * 100.0,
                det.estimate.reproj_err_px,
            ));
        }
    }
    let mean = |v: &Vec<(f64, f64)>, f: fn(&(f64, f64)) -> f64| {
        v.iter().map(f).sum::<f64>() / v.len() as f64
    };
    let (raw_pos, raw_rep) = (mean(&errors[0], |e| e.0), mean(&errors[0], |e| e.1));
    let (cor_pos, cor_rep) = (mean(&errors[1], |e| e.0), mean(&errors[1], |e| e.1));
    eprintln!("ellipse centres as is: position {raw_pos:.3}% reprojection {raw_rep:.3} px; corrected: {cor_pos:.3}% {cor_rep:.3} px");
    assert!(
        cor_rep < 0.5 * raw_rep,
        "reprojection {raw_rep} -> {cor_rep}"
    );
    assert!(cor_pos < raw_pos, "position {raw_pos}% -> {cor_pos}%");
}

#[test]
fn replica_is_paired_with_its_own_ring_not_the_central_disk() {
    // The central disk's edge (0.33 R) and the replica's outer edge (0.30 R) are concentric too,
    // with a ratio (0.91) close to the ring's (0.86).
    use touchdown::markers::concentric::Work;
    use touchdown::markers::{ConcentricMarker, ConcentricParams, Input, MarkerFamily};
    let camera = CameraPreset::Phantom720.camera().unwrap();
    let family = ConcentricMarker::new(1.0, ConcentricParams::default()).unwrap();
    let scene = Scene::with_marker(
        Family::Concentric.build(1.0).unwrap().as_ref(),
        2048,
        Ground::Grass,
        7,
    );
    let img = Renderer::new(camera.clone(), 3).render(
        &scene,
        &pose(1.5, 0.0, 0.0),
        &SensorParams::default(),
        1,
    );
    let mut scratch = Work::default();
    let mut cands = Vec::new();
    family.candidates(&Input::gray(img.view()), &mut scratch, &mut cands);
    let two_levels: Vec<_> = cands
        .iter()
        .filter_map(|cc| cc.levels[1].map(|l1| (cc.levels[0].unwrap(), l1)))
        .collect();
    assert_eq!(two_levels.len(), 1, "one candidate holds both levels");
    let (l0, l1) = two_levels[0];
    let r0 = l0.ring[0].ellipse.mean_radius();
    let r1 = l1.ring[0].ellipse.mean_radius();
    assert!(
        (r1 / r0 - 0.30).abs() < 0.01,
        "replica ring at {:.3} of the outer ring",
        r1 / r0
    );
    assert!((l1.ring[1].ellipse.mean_radius() / r1 - 0.86).abs() < 0.02);
}

#[test]
fn concentric_survives_an_occluder_across_the_ring() {
    // A dark bar (a shadow or a foot) across one side of the outer ring, clear of the inner
    // circles, over ten noise draws per view. Fronto-parallel at 3 m it is always found; at
    // 4 m and 30° of tilt the bar also cuts the ring's inner edge on a foreshortened side,
    // and the detector finds it in about two draws of three (13 and 14 of 20 draws measured
    // on 2026-12-13, before and after the renderer's noise changed), so at least half must be.
    let camera = CameraPreset::Phantom720.camera().unwrap();
    let family = Family::Concentric.build(1.0).unwrap();
    let scene = Scene::with_marker(family.as_ref(), 2048, Ground::Grass, 7);
    let renderer = Renderer::new(camera.clone(), 3);
    for (d, tilt, yaw, min_found) in [(3.0, 0.0, 20.0, 10), (4.0, 30.0, 140.0, 5)] {
        let truth = pose(d, tilt, yaw);
        let ft = frame_truth(&camera, &truth, 1.0);
        let c = ft.center_px.unwrap();
        let r = ft.marker_diag_px / (2.0 * 2f64.sqrt()) * 0.96; // outer ring radius in pixels, roughly
        let (u0, u1) = ((c.x + 0.75 * r) as usize, (c.x + 1.2 * r) as usize);
        let (v0, v1) = ((c.y - 0.3 * r) as usize, (c.y + 0.3 * r) as usize);
        let mut found = 0;
        for seed in 0..10 {
            let mut img = renderer.render(&scene, &truth, &SensorParams::default(), seed);
            for v in v0..v1 {
                for u in u0..u1 {
                    img.set(u, v, 40);
                }
            }
            // One detector per draw: the draws are unrelated frames, not a stream.
            let mut detector = Detector::new(
                Family::Concentric.build(1.0).unwrap(),
                camera.clone(),
                DetectorParams::default(),
            )
            .unwrap();
            if let Some(det) = detector.detect(&img.view()).unwrap().detection {
                let err = (det.center_px - c).norm();
                assert!(err < 1.0, "centre off by {err} px at d={d}, draw {seed}");
                found += 1;
            }
        }
        assert!(
            found >= min_found,
            "found in {found} of 10 draws at d={d} tilt={tilt}"
        );
    }
}

#[test]
fn tracked_region_search_matches_the_full_frame_and_falls_back() {
    let camera = CameraPreset::Phantom720.camera().unwrap();
    for kind in [Family::Square, Family::Concentric] {
        let family = kind.build(1.0).unwrap();
        let scene = Scene::with_marker(family.as_ref(), 2048, Ground::Grass, 5);
        let truth = pose(5.0, 25.0, 40.0);
        let img =
            Renderer::new(camera.clone(), 3).render(&scene, &truth, &SensorParams::default(), 2);
        let mut detector = Detector::new(
            kind.build(1.0).unwrap(),
            camera.clone(),
            DetectorParams::default(),
        )
        .unwrap();
        let full = detector
            .detect(&img.view())
            .unwrap()
            .detection
            .expect("found in the full frame");
        // Expected a little off, as a tracker's prediction would be.
        let mut expected = truth;
        expected.translation += Vector3::new(0.15, -0.1, 0.3);
        let near = detector
            .detect_near(&img.view(), Some(&expected))
            .unwrap()
            .detection
            .expect("found near");
        assert!(
            (near.center_px - full.center_px).norm() < 0.05,
            "{}: {} vs {}",
            kind.name(),
            near.center_px,
            full.center_px
        );
        let dt = (near.estimate.marker_to_camera.translation
            - full.estimate.marker_to_camera.translation)
            .norm();
        assert!(
            dt < 0.005 * truth.translation.norm(),
            "{}: {dt} m apart",
            kind.name()
        );
        // A prediction that puts the marker elsewhere: the full frame is searched after the region.
        let mut wrong = truth;
        wrong.translation += Vector3::new(2.5, 1.5, 0.0);
        let again = detector
            .detect_near(&img.view(), Some(&wrong))
            .unwrap()
            .detection
            .expect("found after fallback");
        assert!((again.center_px - full.center_px).norm() < 1e-9);
        // A frame of the wrong size while tracking is an error, not a panic.
        let small = touchdown::image::GrayImage::new(64, 48);
        assert!(detector.detect_near(&small.view(), Some(&truth)).is_err());
    }
}

#[test]
fn look_alikes_on_the_ground_are_not_taken_for_the_marker() {
    let camera = CameraPreset::Global640.camera().expect("camera");
    let scenario =
        Scenario::new(ScenarioName::Clutter, camera.clone(), 40, 15.0, 1).expect("scenario");
    for kind in [Family::Square, Family::Concentric] {
        let family = kind.build(1.0).expect("family");
        let scene = scenario.scene(family.as_ref(), 1024);
        assert_eq!(scene.decals.len(), 6);
        let renderer = Renderer::new(camera.clone(), 2);
        let mut detector =
            Detector::new(family, camera.clone(), DetectorParams::default()).expect("detector");
        let mut found = 0;
        // The first frames, from 10 m down to about 8 m: every look-alike in view.
        for i in [0, 4, 8] {
            let (image, truth) = scenario.render_frame(i, &renderer, &scene);
            let Some(d) = detector.detect(&image.view()).expect("frame").detection else {
                continue;
            };
            let c = truth.center_px.expect("centre");
            let off = (d.center_px - c).norm();
            assert!(
                off <= truth.marker_diag_px / 8.0,
                "{kind:?} frame {i}: detection {off:.1} px from the marker (a look-alike?)"
            );
            found += 1;
        }
        if kind == Family::Square {
            assert_eq!(found, 3);
        }
    }
}

#[test]
fn a_newly_visible_level_joins_the_pose_after_ten_frames() {
    use touchdown::markers::concentric::MarkerLevel;
    let camera = CameraPreset::Phantom720.camera().unwrap();
    let family = Family::Concentric.build(1.0).unwrap();
    let scene = Scene::with_marker(family.as_ref(), 2048, Ground::Grass, 7);
    let renderer = Renderer::new(camera.clone(), 2);
    let mut detector = Detector::new(family, camera.clone(), DetectorParams::default()).unwrap();
    let mut level_at = |d: f64, seed: u64| {
        let img = renderer.render(&scene, &pose(d, 10.0, 30.0), &SensorParams::default(), seed);
        let res = detector.detect(&img.view()).unwrap();
        assert!(res.detection.is_some(), "{d} m: not detected");
        res.notes.text("marker_level")
    };
    // At 6 m the replica is too small to find: the outer level alone.
    let level = |l: MarkerLevel| Some(l.name());
    assert_eq!(level_at(6.0, 1), level(MarkerLevel::Outer));
    // At 1.2 m both are in view: nine frames stay on the outer level, the tenth takes both.
    let levels: Vec<_> = (0..10).map(|k| level_at(1.2, 2 + k)).collect();
    assert_eq!(levels[..9], [level(MarkerLevel::Outer); 9]);
    assert_eq!(levels[9], level(MarkerLevel::Both));
    // At 0.5 m the outer ring is out of the frame: the replica alone, at once.
    assert_eq!(level_at(0.5, 20), level(MarkerLevel::Inner));
}

#[test]
fn circle_edges_make_the_far_rotation_accurate() {
    // From 6 to 9.5 m with small tilts the four centres leave the tilt loose (the table of
    // issue 4: a median of 1.5° on landing-day); the circles' whole outlines pin it.
    use touchdown::markers::ConcentricParams;
    let (scene, renderer) = concentric_scene(CameraPreset::Global640, 5);
    let mut rotation = [Vec::new(), Vec::new()];
    let mut position = [Vec::new(), Vec::new()];
    for (k, edges) in [false, true].into_iter().enumerate() {
        let params = ConcentricParams {
            fit_circle_edges: edges,
            ..Default::default()
        };
        let mut seed = 0;
        for d in [6.0, 8.0, 9.5] {
            for tilt in [5.0, 15.0] {
                for yaw in [20.0, 140.0, 260.0] {
                    seed += 1;
                    let truth = pose(d, tilt, yaw);
                    let Some(det) = detect_view(&renderer, &scene, &truth, seed, params) else {
                        eprintln!("missed d={d} tilt={tilt} yaw={yaw} (edges {edges})");
                        continue;
                    };
                    let e = det.estimate.marker_to_camera;
                    rotation[k].push(e.rotation_error(&truth).to_degrees());
                    position[k].push(
                        (e.translation - truth.translation).norm() / truth.translation.norm()
                            * 100.0,
                    );
                }
            }
        }
    }
    // At 9.5 m a view may go undetected (the family's range, issue 4), but not many.
    assert!(
        rotation.iter().all(|r| r.len() >= 15),
        "found {} and {} of 18",
        rotation[0].len(),
        rotation[1].len()
    );
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (rot_centres, rot_edges) = (median(&mut rotation[0]), median(&mut rotation[1]));
    let (pos_centres, pos_edges) = (median(&mut position[0]), median(&mut position[1]));
    eprintln!(
        "median rotation {rot_centres:.2}° from the centres, {rot_edges:.2}° with the edges; \
         position {pos_centres:.3}% / {pos_edges:.3}% of range"
    );
    // Measured: 3.64° → 1.12°, 0.40% → 0.16% (the landing-day sequence, from 10 m down, has
    // a median of 0.35° with the edges).
    assert!(rot_edges <= 1.5, "rotation {rot_edges}°");
    assert!(
        rot_edges < 0.5 * rot_centres,
        "rotation {rot_centres}° -> {rot_edges}°"
    );
    assert!(pos_edges <= 0.5, "position {pos_edges}% of range");
}

/// A rendered flight of the concentric marker on global640: scenario, scene and renderer.
fn concentric_flight(
    name: ScenarioName,
    frames: usize,
    fps: f64,
    seed: u64,
) -> (Scenario, Scene, Renderer) {
    let camera = CameraPreset::Global640.camera().unwrap();
    let family = Family::Concentric.build(1.0).unwrap();
    let flight = Scenario::new(name, camera.clone(), frames, fps, seed).unwrap();
    let scene = flight.scene(family.as_ref(), 2048);
    (flight, scene, Renderer::new(camera, 3))
}

fn concentric_detector(camera: &Camera) -> Detector {
    Detector::new(
        Family::Concentric.build(1.0).unwrap(),
        camera.clone(),
        DetectorParams::default(),
    )
    .unwrap()
}

#[test]
fn the_far_landing_frames_are_all_found() {
    // The first frames of the demo's landing (10 m down to 9.4 m on global640): in frame 2 the
    // smallest inner circle's edge touches the ring's inner edge and the two make one outer
    // border; the circle's hole border stands in for it (that frame was missed before).
    let (landing, scene, renderer) = concentric_flight(ScenarioName::LandingDay, 90, 15.0, 1);
    let mut missed = Vec::new();
    for i in 0..6 {
        let (img, _) = landing.render_frame(i, &renderer, &scene);
        let mut detector = concentric_detector(&landing.camera);
        if detector.detect(&img.view()).unwrap().detection.is_none() {
            missed.push(i);
        }
    }
    assert!(missed.is_empty(), "missed frames {missed:?}");
}

#[test]
fn a_blurred_small_circle_stands_on_its_hole_border() {
    // `blur` frames 10 (7.3 m) and 49 (4.4 m): the motion blur tears the outer side of a small
    // inner circle's edge loop (a notch, a spur), which fits no ellipse; its inner side, the
    // hole border, is round. Both frames were missed while a hole border was taken only inside
    // an outer border twice its size.
    let (flight, scene, renderer) = concentric_flight(ScenarioName::Blur, 90, 15.0, 1);
    let mut missed = Vec::new();
    for i in [10, 49] {
        let (img, truth) = flight.render_frame(i, &renderer, &scene);
        assert!(truth.detected);
        let mut detector = concentric_detector(&flight.camera);
        let Some(det) = detector.detect(&img.view()).unwrap().detection else {
            missed.push(i);
            continue;
        };
        let pose = flight.poses[i];
        let err = (det.estimate.marker_to_camera.translation - pose.translation).norm();
        assert!(
            err < 0.02 * pose.translation.norm(),
            "frame {i}: {err} m off"
        );
    }
    assert!(missed.is_empty(), "missed frames {missed:?}");
}

#[test]
fn concentric_lands_from_10_m_to_0_3_m() {
    // The whole landing (`touchdown`): the outer level far away, both between about 1.5 m and
    // 0.8 m, the replica alone below, where less than 60% of the marker is in view.
    use touchdown::markers::concentric::MarkerLevel;
    let (flight, scene, renderer) = concentric_flight(ScenarioName::Touchdown, 30, 5.0, 2);
    let mut detector = concentric_detector(&flight.camera);
    let mut last = None;
    let (mut missed, mut errors, mut inner_only) = (Vec::new(), Vec::new(), 0);
    for i in 0..flight.poses.len() {
        let (img, truth) = flight.render_frame(i, &renderer, &scene);
        let pose = flight.poses[i];
        let res = detector.detect_near(&img.view(), last.as_ref()).unwrap();
        last = res.detection.as_ref().map(|d| d.estimate.marker_to_camera);
        let Some(det) = res.detection else {
            if truth.center_px.is_some() {
                missed.push(i);
            }
            continue;
        };
        let e = det.estimate.marker_to_camera;
        errors.push((e.translation - pose.translation).norm() / pose.translation.norm() * 100.0);
        if res.notes.text("marker_level") == Some(MarkerLevel::Inner.name()) && !truth.detected {
            inner_only += 1;
        }
    }
    errors.sort_by(f64::total_cmp);
    let (median, worst) = (errors[errors.len() / 2], errors[errors.len() - 1]);
    eprintln!(
        "missed {missed:?}; position error median {median:.3}%, worst {worst:.3}% of range; \
         {inner_only} frames on the replica alone"
    );
    // Measured: none missed, median 0.02%, worst 0.96% (at 10 m).
    assert!(missed.is_empty(), "missed frames {missed:?}");
    assert!(
        median < 0.2 && worst < 2.0,
        "median {median}%, worst {worst}%"
    );
    assert!(inner_only >= 3, "{inner_only} frames on the replica alone");
}

#[test]
fn the_coarse_search_matches_the_whole_frame_and_falls_back() {
    use touchdown::markers::concentric::coarse_region;
    use touchdown::markers::concentric::{ConcentricScratch, EdgeSearch, Work};
    use touchdown::markers::{ConcentricMarker, ConcentricParams};
    let edge_search = |detector: &Detector| {
        detector
            .family_scratch::<ConcentricScratch>()
            .expect("concentric")
            .notes
            .edge_search
    };
    let whole = ConcentricParams {
        coarse_first: false,
        ..Default::default()
    };
    let detect = |img: &touchdown::image::GrayImage, camera: &Camera, params| {
        let marker = ConcentricMarker::new(1.0, params).unwrap();
        let mut detector = Detector::new(
            touchdown::markers::plug(marker),
            camera.clone(),
            DetectorParams::default(),
        )
        .unwrap();
        let r = detector.detect(&img.view()).unwrap();
        (r.detection, edge_search(&detector))
    };
    // Near, with both levels in view, the half-resolution ellipses are the candidate; farther
    // (the replica too small to find at half resolution), the full resolution round them; at
    // 9.5 m the ring's two edges are a pixel apart at half resolution and the whole frame's
    // strong edges are searched.
    use EdgeSearch::{HalfResolution, Region, StrongEdges};
    for (preset, d, tilt, yaw, search) in [
        (CameraPreset::Global640, 1.2, 10.0, 30.0, HalfResolution),
        (CameraPreset::Global640, 2.0, 10.0, 30.0, Region),
        (CameraPreset::Global640, 6.0, 35.0, 200.0, Region),
        (CameraPreset::Global640, 9.5, 5.0, 120.0, StrongEdges),
        (CameraPreset::Phantom720, 1.0, 20.0, 300.0, Region),
        (CameraPreset::Phantom720, 5.0, 20.0, 10.0, Region),
    ] {
        let (scene, renderer) = concentric_scene(preset, 6);
        let truth = pose(d, tilt, yaw);
        let img = renderer.render(&scene, &truth, &SensorParams::default(), 3);
        let camera = renderer.camera();
        if search == EdgeSearch::Region {
            // The region holds the marker, and from mid range on is a small part of the frame.
            let region = coarse_region(
                &img.view(),
                &ConcentricParams::default(),
                &mut Work::default(),
            );
            let (col, row, w, h) = region.unwrap_or_else(|| panic!("no coarse region at {d} m"));
            let centre = camera.project(&truth.translation).unwrap();
            assert!(
                (col as f64..(col + w) as f64).contains(&centre.x)
                    && (row as f64..(row + h) as f64).contains(&centre.y),
                "{d} m: region {:?} misses the centre {centre}",
                (col, row, w, h)
            );
            if d >= 5.0 {
                assert!(
                    w * h < img.width() * img.height() / 10,
                    "{d} m: region {w}x{h}"
                );
            }
        }
        let (coarse, used) = detect(&img, camera, ConcentricParams::default());
        assert_eq!(used, Some(search), "{d} m");
        let coarse = coarse.unwrap_or_else(|| panic!("{d} m: not found with the coarse search"));
        let (full, used) = detect(&img, camera, whole);
        assert_eq!(used, Some(EdgeSearch::WholeFrame));
        let full = full.unwrap_or_else(|| panic!("{d} m: not found in the whole frame"));
        // The same marker, its keypoints a little different (other edges, or Canny's
        // thresholds adapted to the region rather than the frame).
        assert!(
            (coarse.center_px - full.center_px).norm() < 0.1,
            "{d} m: {} vs {}",
            coarse.center_px,
            full.center_px
        );
        let dt = (coarse.estimate.marker_to_camera.translation
            - full.estimate.marker_to_camera.translation)
            .norm();
        assert!(dt < 0.005 * d, "{d} m: {dt} m apart");
    }
    // A candidate of the region whose pose fails the reprojection check (here any pose fails
    // it): the whole frame is searched again before the frame is given up.
    let (scene, renderer) = concentric_scene(CameraPreset::Global640, 6);
    let img = renderer.render(&scene, &pose(6.0, 35.0, 200.0), &SensorParams::default(), 3);
    let strict = DetectorParams {
        max_reproj_err_px: 1e-9,
        ..DetectorParams::default()
    };
    let marker = ConcentricMarker::new(1.0, ConcentricParams::default()).unwrap();
    let mut detector = Detector::new(
        touchdown::markers::plug(marker),
        renderer.camera().clone(),
        strict,
    )
    .unwrap();
    let r = detector.detect(&img.view()).unwrap();
    assert!(r.detection.is_none());
    assert_eq!(edge_search(&detector), Some(EdgeSearch::WholeFrame));
    // A faint print (a tenth of the contrast): too faint for the strong edges at either
    // resolution, so all the whole frame's are searched, as without the coarse pass.
    let (scene, renderer) = concentric_scene(CameraPreset::Global640, 6);
    let truth = pose(3.0, 20.0, 70.0);
    let mut img = renderer.render(&scene, &truth, &SensorParams::default(), 3);
    for v in img.as_mut_slice() {
        *v = (120.0 + (f64::from(*v) - 120.0) / 10.0).round() as u8;
    }
    let (coarse, used) = detect(&img, renderer.camera(), ConcentricParams::default());
    assert_eq!(used, Some(EdgeSearch::WholeFrame));
    let full = detect(&img, renderer.camera(), whole)
        .0
        .expect("found in the whole frame");
    let coarse = coarse.expect("found after the coarse pass");
    assert!((coarse.center_px - full.center_px).norm() < 1e-9);
}

/// A board lying just above the marker over inner circle `k` (TL, TR, BR, BL) of the outer
/// level, its straight edge across the marker between that circle (covered to a third of its
/// radius beyond its edge) and the centre, the other three and the central disk clear.
fn board_over_inner_circle(k: usize) -> touchdown::sim::Occluder {
    use touchdown::markers::concentric::{INNER_RADIUS_RATIOS, OUTER_RADIUS_RATIO};
    let family = Family::Concentric.build(1.0).unwrap();
    let centre = family.keypoints_m()[k].xy();
    let edge = centre.norm() - 1.3 * INNER_RADIUS_RATIOS[k] * OUTER_RADIUS_RATIO;
    let half = 1.0;
    let mid = centre.normalize() * (edge + half);
    touchdown::sim::Occluder {
        center_m: (mid.x, mid.y),
        half_size_m: (half, half),
        angle_rad: centre.y.atan2(centre.x),
        height_m: 0.02,
        albedo: 0.35,
    }
}

/// The views of the hidden-circle tests: 4.5 to 6 m, where the replica's inner circles are
/// too small to stand in.
const HIDDEN_CIRCLE_VIEWS: [(f64, f64, f64); 3] =
    [(4.5, 0.0, 20.0), (5.0, 20.0, 140.0), (6.0, 10.0, 250.0)];

#[test]
fn a_board_over_one_inner_circle_leaves_three_that_name_it() {
    // Each inner circle in turn under a board: the other three at consecutive corners, their
    // sizes, say which is hidden; the pose stands on three centres, the ring's and their edges.
    let (scene, renderer) = concentric_scene(CameraPreset::Global640, 7);
    let camera = renderer.camera().clone();
    let mut worst = (0.0f64, 0.0f64);
    for (i, &(d, tilt, yaw)) in HIDDEN_CIRCLE_VIEWS.iter().enumerate() {
        let truth = pose(d, tilt, yaw);
        for k in 0..4 {
            let extras = touchdown::sim::FrameExtras {
                occluders: vec![board_over_inner_circle(k)],
                ..Default::default()
            };
            let seed = (4 * i + k) as u64;
            let img = renderer.render_with(&scene, &truth, &SensorParams::default(), seed, &extras);
            let det = concentric_detector(&camera)
                .detect(&img.view())
                .unwrap()
                .detection
                .unwrap_or_else(|| panic!("circle {k} hidden at d={d} tilt={tilt}: missed"));
            // Three inner centres and the ring's.
            assert_eq!(
                det.keypoints.len(),
                4,
                "circle {k} hidden at d={d} tilt={tilt}"
            );
            let est = det.estimate.marker_to_camera;
            let rot = est.rotation_error(&truth).to_degrees();
            let pos = 100.0 * (est.translation - truth.translation).norm() / d;
            assert!(
                rot < 2.0 && pos < 1.0,
                "circle {k} hidden at d={d} tilt={tilt}: rotation {rot:.2}°, position {pos:.2}%"
            );
            worst = (worst.0.max(rot), worst.1.max(pos));
        }
    }
    eprintln!(
        "hidden circle: worst rotation {:.2}°, position {:.2}%",
        worst.0, worst.1
    );
}

/// Paints, gray 128 with hard edges, a strip over inner circle `k` (TL, TR, BR, BL) of the
/// outer level in `img` seen from `pose`: reaching in from beyond the ring (a leg, a pole),
/// as wide as the circle and a third more, its square end that much past the circle's centre.
fn paint_strip_over_inner_circle(
    img: &mut touchdown::image::GrayImage,
    camera: &Camera,
    pose: &MarkerToCamera,
    k: usize,
) {
    use touchdown::markers::concentric::{INNER_RADIUS_RATIOS, OUTER_RADIUS_RATIO};
    let family = Family::Concentric.build(1.0).unwrap();
    let c = family.keypoints_m()[k];
    let r = 1.3 * INNER_RADIUS_RATIOS[k] * OUTER_RADIUS_RATIO;
    let u = c.normalize();
    let v = Vector3::new(-u.y, u.x, 0.0);
    let end = c - u * r;
    let corners = [
        end + v * r,
        end - v * r,
        c + u * 0.9 - v * r,
        c + u * 0.9 + v * r,
    ]
    .map(|m| camera.project(&pose.apply(&m)).unwrap());
    let cross = |a: nalgebra::Vector2<f64>, b: nalgebra::Vector2<f64>| a.x * b.y - a.y * b.x;
    for row in 0..img.height() {
        for col in 0..img.width() {
            let p = nalgebra::Vector2::new(col as f64, row as f64);
            let sides = (0..4).map(|i| cross(corners[(i + 1) % 4] - corners[i], p - corners[i]));
            let (neg, pos) = sides.fold((false, false), |(n, q), s| (n || s < 0.0, q || s > 0.0));
            if !(neg && pos) {
                img.set(col, row, 128);
            }
        }
    }
}

#[test]
fn a_strip_over_one_inner_circle_is_not_taken_for_it() {
    // `landing-day` frames from 6.5 to 4.5 m with a strip painted over each inner circle in
    // turn: the strip's end, inside the ring, closes an outline about the circle's size and
    // place, and the four "circles" fit no turn well (over the smallest, in frame 44, the
    // best-fitting turn was 90° off); dropping the one whose place is covered leaves three
    // that fit.
    let (flight, scene, renderer) = concentric_flight(ScenarioName::LandingDay, 90, 15.0, 1);
    let mut found = [0; 4];
    for i in [36, 44, 50, 56] {
        for (k, n) in found.iter_mut().enumerate() {
            let (mut img, _) = flight.render_frame(i, &renderer, &scene);
            paint_strip_over_inner_circle(&mut img, &flight.camera, &flight.poses[i], k);
            let detector = &mut concentric_detector(&flight.camera);
            let Some(det) = detector.detect(&img.view()).unwrap().detection else {
                continue;
            };
            *n += 1;
            let truth = &flight.poses[i];
            let rot = det
                .estimate
                .marker_to_camera
                .rotation_error(truth)
                .to_degrees();
            assert!(
                rot < 3.0,
                "frame {i}, circle {k} under the strip: {rot:.1}° off"
            );
        }
    }
    eprintln!("strip over each circle (TL, TR, BR, BL): found in {found:?} of 4 frames");
    assert!(found.iter().all(|&n| n >= 3), "found {found:?} of 4");
}

#[test]
fn a_print_without_one_inner_circle_is_not_the_marker() {
    // The same views with the circle printed away (bare paper where it should be): three
    // circles at the marker's corners, but the fourth's place is open paper, not hidden.
    use touchdown::markers::concentric::{INNER_RADIUS_RATIOS, OUTER_RADIUS_RATIO};
    let family = Family::Concentric.build(1.0).unwrap();
    let renderer = Renderer::new(CameraPreset::Global640.camera().unwrap(), 3);
    let camera = renderer.camera().clone();
    let px = 2048;
    for (k, ratio) in INNER_RADIUS_RATIOS.iter().enumerate() {
        let mut print = family.texture(px);
        let c = family.keypoints_m()[k];
        let r = 1.05 * ratio * OUTER_RADIUS_RATIO;
        // Texture row 0 is the marker's top (+y), column 0 its left (−x).
        for row in 0..px {
            for col in 0..px {
                let (x, y) = (col as f64 / px as f64 - 0.5, 0.5 - row as f64 / px as f64);
                if (x - c.x).hypot(y - c.y) <= r {
                    print.set(col, row, 255);
                }
            }
        }
        let mut scene = Scene::with_marker(family.as_ref(), px, Ground::Grass, 7);
        scene.marker = Some(touchdown::sim::MipMap::from_print(&print));
        for (i, &(d, tilt, yaw)) in HIDDEN_CIRCLE_VIEWS.iter().enumerate() {
            let truth = pose(d, tilt, yaw);
            let img = renderer.render(&scene, &truth, &SensorParams::default(), i as u64);
            let found = concentric_detector(&camera)
                .detect(&img.view())
                .unwrap()
                .detection;
            assert!(
                found.is_none(),
                "circle {k} printed away, d={d} tilt={tilt}: detected"
            );
        }
    }
}

#[test]
fn the_occlusion_flight_is_found_in_95_percent_of_the_frames_that_show_the_marker() {
    // Issue 4's recall target on `occlusion` (global640, 90 frames at 15 fps, tracked as
    // `demo` runs it): a board crosses the marker; in frames 30 and 59 its edge (or its
    // shadow's) is over one inner circle, and the other three with the ring make the pose.
    use touchdown::tracking::{PoseTracker, TrackParams};
    let (flight, scene, renderer) = concentric_flight(ScenarioName::Occlusion, 90, 15.0, 1);
    let mut detector = concentric_detector(&flight.camera);
    let mut tracker = PoseTracker::new(TrackParams::default());
    let (mut visible, mut rotations, mut missed) = (0, Vec::new(), Vec::new());
    for i in 0..90 {
        let (img, truth) = flight.render_frame(i, &renderer, &scene);
        let t = flight.time_s(i);
        let expected = tracker.predict(t);
        let det = detector
            .detect_near(&img.view(), expected.as_ref())
            .unwrap()
            .detection;
        let meas = det
            .as_ref()
            .map(|d| (d.estimate.marker_to_camera, d.estimate.covariance));
        tracker.step(t, meas.as_ref().map(|(p, c)| (p, c.as_ref())));
        if !truth.detected {
            assert!(det.is_none(), "frame {i}: detected with the marker covered");
            continue;
        }
        visible += 1;
        match det {
            Some(d) => rotations.push(
                d.estimate
                    .marker_to_camera
                    .rotation_error(&flight.poses[i])
                    .to_degrees(),
            ),
            None => missed.push(i),
        }
    }
    let found = rotations.len();
    rotations.sort_by(f64::total_cmp);
    let median = rotations[found / 2];
    eprintln!(
        "occlusion: {found} of {visible} found, missed {missed:?}, rotation median {median:.2}°"
    );
    assert!(
        100 * found >= 95 * visible,
        "found {found} of {visible}, missed {missed:?}"
    );
    assert!(median <= 1.0, "rotation median {median:.2}°");
}

#[test]
fn look_alike_posters_are_not_the_concentric_marker() {
    // A ring with four equal dots and a central disk (the marker without its size pattern),
    // its inverted print (the replica's look), and a poster of polka dots of random sizes,
    // each alone where the marker would lie, seen from 2-4 m: no detection; the marker
    // itself in the same views: found.
    use touchdown::sim::clutter::clutter_prints;
    use touchdown::sim::{Decal, MipMap};
    let prints = clutter_prints();
    let views = [(2.0, 10.0, 30.0), (3.0, 25.0, 200.0), (4.0, 5.0, 120.0)];
    let (marker_scene, renderer) = concentric_scene(CameraPreset::Global640, 6);
    let found = |scene: &Scene, (d, tilt, yaw): (f64, f64, f64)| {
        detect_view(&renderer, scene, &pose(d, tilt, yaw), 5, Default::default()).is_some()
    };
    for name in ["ring4", "ring4-inverted", "polka"] {
        let (_, print) = prints.iter().find(|(n, _)| *n == name).unwrap();
        let mut scene = marker_scene.clone();
        scene.marker = None;
        scene.decals = vec![Decal {
            texture: std::sync::Arc::new(MipMap::from_print(print)),
            center_m: (0.0, 0.0),
            side_m: 1.0,
            angle_rad: 0.3,
        }];
        for view in views {
            assert!(
                !found(&scene, view),
                "{name} at {} m taken for the marker",
                view.0
            );
        }
    }
    for view in views {
        assert!(
            found(&marker_scene, view),
            "the marker at {} m not found",
            view.0
        );
    }
}

#[test]
fn a_dark_slab_with_a_bright_logo_is_not_the_square_marker() {
    // A phone face down (a dark slab twice as long as wide with a bright logo near one end, on
    // gray): any quadrilateral is the image of a square seen from somewhere, and the slab's
    // logo lies in one quadrant; but the lit spot there has not the orientation square's
    // shape. The marker in like views is found.
    use touchdown::sim::clutter::clutter_prints;
    use touchdown::sim::{Decal, MipMap};
    let prints = clutter_prints();
    let (_, phone) = prints.iter().find(|(n, _)| *n == "phone").unwrap();
    let camera = CameraPreset::Phantom720.camera().unwrap();
    let renderer = Renderer::new(camera.clone(), 3);
    let square = Family::Square.build(1.0).unwrap();
    let mut scene = Scene::with_marker(square.as_ref(), 2048, Ground::Grass, 2);
    let marker_scene = scene.clone();
    scene.marker = None;
    scene.decals = vec![Decal {
        texture: std::sync::Arc::new(MipMap::from_print(phone)),
        center_m: (0.0, 0.0),
        side_m: 0.5,
        angle_rad: 0.0,
    }];
    let detect = |scene: &Scene, truth: &MarkerToCamera| {
        let img = renderer.render(scene, truth, &SensorParams::default(), 4);
        let mut det = Detector::new(
            Family::Square.build(1.0).unwrap(),
            camera.clone(),
            DetectorParams::default(),
        )
        .unwrap();
        det.detect(&img.view()).unwrap().detection
    };
    // Views in which the slab was taken for the marker before its orientation square's shape
    // was checked.
    let view = |d: f64, tilt_deg: f64, off: f64| {
        let tilt = tilt_deg.to_radians();
        let pos = Vector3::new(off, -d * tilt.sin(), d * tilt.cos());
        MarkerToCamera::look_at(&pos, &Vector3::zeros(), &Vector3::new(0.3, 1.0, 0.0)).unwrap()
    };
    for (d, tilt, off) in [
        (6.0, 0.0, 0.0),
        (6.0, 15.0, 3.0),
        (6.0, 30.0, 0.0),
        (8.0, 0.0, 0.0),
        (8.0, 30.0, 3.0),
    ] {
        assert!(
            detect(&scene, &view(d, tilt, off)).is_none(),
            "the phone at {d} m, {tilt}°, {off} m aside taken for the marker"
        );
        assert!(
            detect(&marker_scene, &view(d, tilt, off)).is_some(),
            "the marker at {d} m, {tilt}°, {off} m aside not found"
        );
    }
}
