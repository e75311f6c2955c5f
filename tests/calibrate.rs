//! `touchdown calibrate` on real photos (OpenCV's chessboard samples) against what OpenCV
//! computes from the same files (tests/data/opencv_calibration.json, see tests/data/README.md),
//! on rendered boards with known corners, and through the command line.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use nalgebra::{Vector2, Vector3};
use serde_json::Value;
use touchdown::calibration::{
    board_points, calibrate, BoardSize, CalibrationOptions, ChessboardDetector, LensModel,
    ViewInput,
};
use touchdown::geometry::{Camera, Distortion, MarkerToCamera};
use touchdown::image::{load_gray, save_gray, GrayImage};
use touchdown::imgproc::canny::blur5;
use touchdown::sim::{Ground, Renderer, Scene, SensorParams};

const BOARD: BoardSize = BoardSize { cols: 9, rows: 6 };

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

fn photos() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(data_dir().join("calibration"))
        .expect("photo folder")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "jpg"))
        .collect();
    v.sort();
    v
}

fn opencv() -> Value {
    let text = std::fs::read_to_string(data_dir().join("opencv_calibration.json")).expect("file");
    serde_json::from_str(&text).expect("json")
}

fn name(p: &Path) -> String {
    p.file_name().expect("file").to_string_lossy().into_owned()
}

fn detect_all() -> Vec<ViewInput> {
    let mut det = ChessboardDetector::new(BOARD);
    photos()
        .iter()
        .filter_map(|p| {
            let img = load_gray(p).expect("photo");
            det.detect(&img.view()).ok().map(|corners| ViewInput {
                name: name(p),
                corners,
            })
        })
        .collect()
}

fn options() -> CalibrationOptions {
    CalibrationOptions {
        board: BOARD,
        square_m: 0.025,
        model: LensModel::PlumbBob,
        fix_principal_point: false,
        zero_tangential: false,
        fix_k3: false,
    }
}

#[test]
fn finds_every_board_opencv_finds_in_the_same_order() {
    let reference = &opencv()["winsize_7"];
    let views = detect_all();
    let found = reference["found"].as_object().expect("found");
    for (file, ok) in found {
        if ok.as_bool() == Some(true) {
            let view = views
                .iter()
                .find(|v| &v.name == file)
                .unwrap_or_else(|| panic!("OpenCV finds the board in {file}, touchdown does not"));
            // Same first and last corner: the same order.
            let ends = &reference["first_and_last_corner"][file];
            for (k, idx) in [(0, 0), (1, BOARD.corners() - 1)] {
                let want = Vector2::new(
                    ends[k][0].as_f64().expect("u"),
                    ends[k][1].as_f64().expect("v"),
                );
                let d = (view.corners[idx] - want).norm();
                assert!(d < 1.5, "{file} corner {idx}: {d:.2} px from OpenCV's");
            }
        }
    }
    assert_eq!(views.len(), 13);
}

#[test]
fn calibration_of_the_real_photos_matches_opencv() {
    let reference = opencv();
    let views = detect_all();
    let cal = calibrate(&views, 640, 480, &options()).expect("calibration");
    let c = &cal.camera;
    // OpenCV with a cornerSubPix window that fits these squares (its lowest RMS).
    let r = &reference["winsize_7"];
    let f = |k: &str| r[k].as_f64().expect("number");
    for (label, ours, theirs) in [
        ("fx", c.fx(), f("fx")),
        ("fy", c.fy(), f("fy")),
        ("cx", c.cx(), f("cx")),
        ("cy", c.cy(), f("cy")),
    ] {
        let rel = (ours / theirs - 1.0).abs();
        assert!(
            rel < 0.005,
            "{label}: {ours:.3} vs OpenCV {theirs:.3} ({:.2}%)",
            100.0 * rel
        );
    }
    let rms_ratio = cal.rms_px / f("rms_px");
    assert!(
        (rms_ratio - 1.0).abs() < 0.10,
        "RMS {:.4} vs OpenCV {:.4}",
        cal.rms_px,
        f("rms_px")
    );
    // The tutorial's settings (11×11 cornerSubPix) misplace corners of oblique views; touchdown's
    // corners reproject better than those.
    let tutorial = &reference["winsize_11"];
    assert!(cal.rms_px < 0.6 * tutorial["rms_px"].as_f64().expect("rms"));
    assert!((c.fx() / tutorial["fx"].as_f64().expect("fx") - 1.0).abs() < 0.01);
    // Real photos of a good board: no warning.
    assert!(cal.warnings.is_empty(), "{:?}", cal.warnings);
    for v in &cal.views {
        assert!(v.rms_px < 0.3, "{}: {:.3} px", v.name, v.rms_px);
    }
}

/// A printed 10×7-square board of 25 mm squares on a white sheet, as a square texture
/// (the renderer's marker texture), and its side in metres.
fn board_texture(px: usize) -> (GrayImage, f64) {
    let side_m = 0.3;
    let square = 0.025;
    let img = GrayImage::from_fn(px, px, |c, r| {
        // Texture pixel → marker-plane metres (origin at the centre, +y toward the top).
        let x = ((c as f64 + 0.5) / px as f64 - 0.5) * side_m;
        let y = (0.5 - (r as f64 + 0.5) / px as f64) * side_m;
        // The board's inner corner (0, 0) at (−0.1, +0.0625), columns to +x, rows to −y.
        let (i, j) = ((x + 0.125) / square, (0.0875 - y) / square);
        let inside = (0.0..10.0).contains(&i) && (0.0..7.0).contains(&j);
        if inside && ((i.floor() as i64 + j.floor() as i64) % 2 == 0) {
            20
        } else {
            235
        }
    });
    (img, side_m)
}

/// The board's inner corners in the marker frame, in board order.
fn board_corners_marker_frame() -> Vec<Vector3<f64>> {
    board_points(BOARD, 0.025)
        .iter()
        .map(|p| Vector3::new(-0.1 + p.x, 0.0625 - p.y, 0.0))
        .collect()
}

#[test]
fn rendered_boards_give_sub_pixel_corners_at_steep_angles_and_blur_and_calibrate() {
    let truth = Camera::new(
        800,
        600,
        620.0,
        618.0,
        404.0,
        297.0,
        Distortion::PlumbBob {
            k1: -0.25,
            k2: 0.07,
            p1: 0.0005,
            p2: -0.0003,
            k3: 0.0,
        },
    )
    .expect("camera");
    let (texture, side_m) = board_texture(2048);
    let scene = Scene {
        marker: Some(touchdown::sim::MipMap::from_print(&texture)),
        side_m,
        ground: Ground::Concrete,
        ground_seed: 3,
        decals: Vec::new(),
        ground_photo: None,
        points: Default::default(),
    };
    let renderer = Renderer::new(truth.clone(), 3);
    let corners_m = board_corners_marker_frame();
    let mut det = ChessboardDetector::new(BOARD);
    let mut views = Vec::new();
    let mut worst = 0.0f64;
    // Camera positions around the board: tilts from 10° to 60°, distances 0.35–0.6 m.
    for k in 0..12 {
        let az = k as f64 * 0.52;
        let tilt = (10.0 + 4.5 * k as f64).to_radians();
        let dist = 0.35 + 0.02 * k as f64;
        let eye = Vector3::new(
            dist * tilt.sin() * az.cos(),
            dist * tilt.sin() * az.sin(),
            dist * tilt.cos(),
        );
        let target = Vector3::new(0.03 * az.sin(), 0.02 * az.cos(), 0.0);
        let up = Vector3::new(-az.sin(), az.cos(), 0.0);
        let pose = MarkerToCamera::look_at(&eye, &target, &up).expect("pose");
        let mut frame = renderer.render(&scene, &pose, &SensorParams::default(), k as u64);
        // Every third view out of focus: two binomial blurs, σ ≈ 1.4 px.
        if k % 3 == 1 {
            let (mut tmp, mut out) = (Vec::new(), GrayImage::new(0, 0));
            for _ in 0..2 {
                blur5(&frame.view(), &mut tmp, &mut out);
                std::mem::swap(&mut frame, &mut out);
            }
        }
        let corners = det
            .detect(&frame.view())
            .unwrap_or_else(|m| panic!("view {k} (tilt {:.0}°): {m}", tilt.to_degrees()));
        // Compare with the projected truth, in either of the board's two orders (the rendered
        // sheet has the black corner square where the texture puts it).
        let truth_px: Vec<Vector2<f64>> = corners_m
            .iter()
            .map(|p| truth.project(&pose.apply(p)).expect("visible"))
            .collect();
        let forward: f64 = corners
            .iter()
            .zip(&truth_px)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        let backward: f64 = corners
            .iter()
            .zip(truth_px.iter().rev())
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        let err = forward.min(backward);
        assert!(
            err < 0.25,
            "view {k} (tilt {:.0}°): worst corner {err:.3} px",
            tilt.to_degrees()
        );
        worst = worst.max(err);
        views.push(ViewInput {
            name: format!("view{k}"),
            corners,
        });
    }
    let cal = calibrate(&views, 800, 600, &options()).expect("calibration");
    let c = &cal.camera;
    assert!(
        (c.fx() / truth.fx() - 1.0).abs() < 0.005,
        "fx {:.2}",
        c.fx()
    );
    assert!(
        (c.fy() / truth.fy() - 1.0).abs() < 0.005,
        "fy {:.2}",
        c.fy()
    );
    assert!((c.cx() - truth.cx()).abs() < 3.0, "cx {:.2}", c.cx());
    assert!((c.cy() - truth.cy()).abs() < 3.0, "cy {:.2}", c.cy());
    assert!(
        cal.rms_px < 0.15,
        "rms {:.3}, worst corner {worst:.3}",
        cal.rms_px
    );
}

fn touchdown(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args(args)
        .output()
        .expect("runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn cli_skips_bad_photos_and_writes_both_formats_and_plots() {
    let dir = tempfile::tempdir().expect("tmp");
    let photos_dir = dir.path().join("photos");
    std::fs::create_dir(&photos_dir).expect("dir");
    for p in photos().iter().take(6) {
        std::fs::copy(p, photos_dir.join(name(p))).expect("copy");
    }
    std::fs::write(photos_dir.join("broken.jpg"), b"not a jpeg").expect("write");
    save_gray(
        &photos_dir.join("small.png"),
        &GrayImage::filled(320, 240, 90),
    )
    .expect("png");
    let yaml = dir.path().join("cam.yaml");
    let cv = dir.path().join("cam_opencv.yaml");
    let plots = dir.path().join("plots");
    let out = touchdown(&[
        "calibrate",
        "--chessboard",
        "9x6",
        "--square-m",
        "0.025",
        "-o",
        yaml.to_str().expect("utf8"),
        "--opencv-yaml",
        cv.to_str().expect("utf8"),
        "--plots",
        plots.to_str().expect("utf8"),
        "--json",
        photos_dir.to_str().expect("utf8"),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let report: Value = serde_json::from_slice(&out.stdout).expect("json report");
    assert_eq!(report["views"].as_array().expect("views").len(), 6);
    let rejected = report["rejected"].as_array().expect("rejected");
    let reasons: Vec<String> = rejected
        .iter()
        .map(|r| format!("{}: {}", r["file"], r["reason"]))
        .collect();
    assert_eq!(rejected.len(), 2, "{reasons:?}");
    assert!(reasons
        .iter()
        .any(|r| r.contains("broken.jpg") && r.contains("cannot read")));
    assert!(reasons
        .iter()
        .any(|r| r.contains("small.png") && r.contains("no chessboard")));
    assert!(report["rms_px"].as_f64().expect("rms") < 0.3);
    assert_eq!(
        report["views"][0]["corners_px"]
            .as_array()
            .expect("corners")
            .len(),
        54
    );
    // Both files are cameras touchdown reads back, with the same intrinsics.
    let ros = touchdown::io::read_camera(&yaml).expect("ros yaml");
    let ocv = touchdown::io::read_camera(&cv).expect("opencv yaml");
    assert_eq!(ros, ocv);
    assert!((ros.fx() - report["fx"].as_f64().expect("fx")).abs() < 1e-9);
    assert_eq!(std::fs::read_dir(&plots).expect("plots").count(), 6);
    // Six views: the text report warns that more would be better.
    let text = touchdown(&[
        "calibrate",
        "--chessboard",
        "9x6",
        "--square-m",
        "0.025",
        "-o",
        yaml.to_str().expect("utf8"),
        photos_dir.to_str().expect("utf8"),
    ]);
    let stdout = String::from_utf8_lossy(&text.stdout);
    assert!(stdout.contains("RMS reprojection error"), "{stdout}");
    assert!(stdout.contains("warning: only 6 views"), "{stdout}");
    assert!(stdout.contains("broken.jpg"), "{stdout}");
}

#[test]
fn cli_explains_a_wrong_board_size_and_missing_boards() {
    let dir = tempfile::tempdir().expect("tmp");
    let yaml = dir.path().join("cam.yaml");
    let y = yaml.to_str().expect("utf8");
    let photos_dir = data_dir().join("calibration");
    let p = photos_dir.to_str().expect("utf8");
    let out = touchdown(&[
        "calibrate",
        "--chessboard",
        "7x5",
        "--square-m",
        "0.025",
        "-o",
        y,
        p,
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("try --chessboard 9x6"),
        "{}",
        stderr(&out)
    );
    assert!(!yaml.exists());

    let blank = dir.path().join("blank.png");
    save_gray(&blank, &GrayImage::filled(200, 100, 128)).expect("png");
    let b = blank.to_str().expect("utf8");
    let out = touchdown(&[
        "calibrate",
        "--chessboard",
        "9x6",
        "--square-m",
        "0.025",
        "-o",
        y,
        b,
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("no complete 9x6 chessboard"),
        "{}",
        stderr(&out)
    );

    let two: Vec<String> = photos()
        .iter()
        .take(2)
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let out = touchdown(&[
        "calibrate",
        "--chessboard",
        "9x6",
        "--square-m",
        "0.025",
        "-o",
        y,
        &two[0],
        &two[1],
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("at least 3"), "{}", stderr(&out));

    for bad in [
        vec![
            "calibrate",
            "--chessboard",
            "9",
            "--square-m",
            "0.025",
            "-o",
            y,
            p,
        ],
        vec![
            "calibrate",
            "--chessboard",
            "9x6",
            "--square-m",
            "0",
            "-o",
            y,
            p,
        ],
        vec![
            "calibrate",
            "--chessboard",
            "9x6",
            "--square-m",
            "0.025",
            "--model",
            "fish",
            "-o",
            y,
            p,
        ],
        vec!["calibrate", "--chessboard", "9x6", "--square-m", "0.025", p],
    ] {
        let out = touchdown(&bad);
        assert_eq!(out.status.code(), Some(2), "{bad:?}");
        assert!(!stderr(&out).is_empty());
    }
}
