//! The command line through the built binary: JSON fields, exit codes, bad input.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Output, Stdio};

use serde_json::Value;
use touchdown::geometry::Camera;
use touchdown::image::{save_gray, GrayImage};
use touchdown::io::write_camera;

fn touchdown(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args(args)
        .output()
        .expect("binary runs")
}

/// `touchdown detect --family square --side-m 1 --camera CAM REST...`
fn detect_square(camera: &Path, rest: &[&str]) -> Output {
    let mut args = vec![
        "detect",
        "--family",
        "square",
        "--side-m",
        "1",
        "--camera",
        s(camera),
    ];
    args.extend_from_slice(rest);
    touchdown(&args)
}

/// Asserts a zero exit status, showing stderr otherwise.
fn assert_ok(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn lines(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn marker_writes_png_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("m.png");
    let svg = dir.path().join("m.svg");
    let out = touchdown(&[
        "marker",
        "square",
        "--side-m",
        "0.5",
        "--px",
        "200",
        "-o",
        s(&png),
        "--svg",
        s(&svg),
    ]);
    assert_ok(&out);
    let img = touchdown::image::load_gray(&png).unwrap();
    assert_eq!((img.width(), img.height()), (200, 200));
    assert!(std::fs::read_to_string(&svg)
        .unwrap()
        .contains("width=\"500mm\""));
    let bad = touchdown(&["marker", "square", "--side-m", "-1", "-o", s(&png)]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("side-m"));
}

#[test]
fn sim_detect_eval_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("flight");
    let out = touchdown(&[
        "sim",
        "--frames",
        "8",
        "--fps",
        "10",
        "--seed",
        "4",
        "-o",
        s(&sim),
    ]);
    assert_ok(&out);
    let det = dir.path().join("det.jsonl");
    let cam = sim.join("camera.yaml");
    let out = detect_square(&cam, &["--track", "--fps", "10", s(&sim), "-o", s(&det)]);
    assert_ok(&out);
    let recs = lines(&det);
    assert_eq!(recs.len(), 8);
    for (i, r) in recs.iter().enumerate() {
        assert_eq!(r["frame"], i);
        assert!(r["source"]
            .as_str()
            .unwrap()
            .ends_with(&format!("frame_{i:05}.png")));
        assert_eq!(r["detected"], true);
        assert_eq!(r["center_px"].as_array().unwrap().len(), 2);
        let dir_deg = r["direction_deg"].as_f64().unwrap();
        assert!((0.0..360.0).contains(&dir_deg));
        assert_eq!(r["rvec"].as_array().unwrap().len(), 3);
        assert!(r["tvec"][2].as_f64().unwrap() > 0.0);
        assert!(r["reproj_err_px"].as_f64().unwrap() < 1.5);
        assert_eq!(r["keypoints_px"].as_array().unwrap().len(), 4);
        assert!(r["elapsed_ms"].as_f64().unwrap() >= 0.0);
        assert_eq!(r["filtered"]["valid"], true);
        assert_eq!(r["filtered"]["velocity_mps"].as_array().unwrap().len(), 3);
        assert!(r.get("error").is_none());
    }
    let out = touchdown(&["eval", "--gt", s(&sim.join("gt.jsonl")), s(&det)]);
    assert!(out.status.success());
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("| TP / FP / FN | 8 / 0 / 0 |"), "{table}");
    // The flight's attitude, a header and a line per frame, read back by `detect`.
    let attitude = sim.join("attitude.csv");
    let text = std::fs::read_to_string(&attitude).unwrap();
    assert_eq!(text.lines().count(), 9, "{text}");
    assert!(text.starts_with("time_s,roll_deg,pitch_deg,yaw_deg\n"));
    let det_up = dir.path().join("det_up.jsonl");
    let out = detect_square(
        &cam,
        &[
            "--attitude",
            s(&attitude),
            "--fps",
            "10",
            s(&sim),
            "-o",
            s(&det_up),
        ],
    );
    assert_ok(&out);
    let recs = lines(&det_up);
    assert_eq!(recs.len(), 8);
    assert!(recs.iter().all(|r| r["detected"] == true));
    let out = touchdown(&["eval", "--json", "--gt", s(&sim.join("gt.jsonl")), s(&det)]);
    let json: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(json[0]["cle_px"]["p95"].as_f64().unwrap() < 0.5);
    assert!(json[0]["position_jitter_m"].as_f64().is_some());
    // Plots: five PNGs a person can look at.
    let plots = dir.path().join("plots");
    let out = touchdown(&[
        "eval",
        "--gt",
        s(&sim.join("gt.jsonl")),
        s(&det),
        "--plots",
        s(&plots),
    ]);
    assert!(out.status.success());
    for name in [
        "errors.png",
        "trajectory.png",
        "timeline.png",
        "rotation.png",
        "timing.png",
    ] {
        let img = touchdown::image::load_rgb(&plots.join(name)).expect(name);
        assert!(img.width() >= 800 && img.height() >= 100, "{name}");
        // Not blank: the series and labels are drawn.
        let distinct: std::collections::HashSet<[u8; 3]> = img.as_slice().iter().copied().collect();
        assert!(distinct.len() >= 4, "{name}: {} colours", distinct.len());
    }
}

#[test]
fn colour_and_mosaic_frames_from_sim_go_straight_into_detect() {
    // The same flight rendered gray, RGB and as the raw RGGB mosaic: every frame found in each,
    // the mosaic read as one with --bayer.
    let dir = tempfile::tempdir().unwrap();
    let mut found = Vec::new();
    for color in ["gray", "rgb", "bayer"] {
        let sim = dir.path().join(color);
        let out = touchdown(&[
            "sim",
            "--frames",
            "6",
            "--seed",
            "3",
            "--color",
            color,
            "-o",
            s(&sim),
        ]);
        assert_ok(&out);
        let det = dir.path().join(format!("{color}.jsonl"));
        let mut rest = vec![s(&sim), "-o", s(&det)];
        if color == "bayer" {
            rest.extend(["--bayer", "RGGB"]);
        }
        assert_ok(&detect_square(&sim.join("camera.yaml"), &rest));
        let recs = lines(&det);
        assert_eq!(recs.len(), 6);
        found.push(recs.iter().filter(|r| r["detected"] == true).count());
    }
    assert_eq!(found, [6, 6, 6]);
    // A pattern that is none of the four is a usage error.
    let out = detect_square(
        &dir.path().join("gray/camera.yaml"),
        &["--bayer", "RGB", "x.png"],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("RGGB"));
}

#[test]
fn empty_scene_gives_no_detection() {
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("empty");
    assert!(
        touchdown(&["sim", "--scenario", "empty", "--frames", "6", "-o", s(&sim)])
            .status
            .success()
    );
    let det = dir.path().join("det.jsonl");
    let out = detect_square(&sim.join("camera.yaml"), &[s(&sim), "-o", s(&det)]);
    assert!(out.status.success());
    assert!(lines(&det)
        .iter()
        .all(|r| r["detected"] == false && r["center_px"].is_null()));
}

fn small_camera(dir: &Path) -> std::path::PathBuf {
    let cam = Camera::from_hfov(64, 48, 60.0).unwrap();
    let p = dir.join("cam.yaml");
    write_camera(&p, &cam, "test").unwrap();
    p
}

#[test]
fn corrupt_and_odd_frames_are_reported_and_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let cam = small_camera(dir.path());
    let good = dir.path().join("a_good.png");
    save_gray(&good, &GrayImage::filled(64, 48, 128)).unwrap();
    let noise = dir.path().join("b_noise.png");
    let mut rng = touchdown::random::SplitMix64::new(3);
    save_gray(
        &noise,
        &GrayImage::from_fn(64, 48, |_, _| rng.below(256) as u8),
    )
    .unwrap();
    let tiny = dir.path().join("c_tiny.png");
    save_gray(&tiny, &GrayImage::filled(1, 1, 0)).unwrap();
    let broken = dir.path().join("d_broken.png");
    std::fs::write(&broken, b"\x89PNG\r\n\x1a\n truncated").unwrap();
    let det = dir.path().join("det.jsonl");
    let out = detect_square(&cam, &["--track", s(dir.path()), s(&good), "-o", s(&det)]);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let recs = lines(&det);
    assert_eq!(recs.len(), 5);
    let errors: Vec<bool> = recs.iter().map(|r| r.get("error").is_some()).collect();
    assert_eq!(errors, [false, false, true, true, false]);
    assert!(recs[2]["error"].as_str().unwrap().contains("1x1"));
    assert!(recs.iter().all(|r| r["detected"] == false));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("warning: frame 3"), "{stderr}");
    assert!(!stderr.contains("panicked"));
}

#[test]
fn bad_camera_file_or_flag_stops_with_status_2() {
    let dir = tempfile::tempdir().unwrap();
    let cam = dir.path().join("cam.yaml");
    std::fs::write(
        &cam,
        "image_width: 640\nimage_height: 480\ndistortion_coefficients: [0, 0, 0, 0, 0]\n",
    )
    .unwrap();
    let img = dir.path().join("x.png");
    save_gray(&img, &GrayImage::filled(640, 480, 9)).unwrap();
    let out = detect_square(&cam, &[s(&img)]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("missing camera_matrix"), "{stderr}");
    let out = touchdown(&[
        "detect",
        "--family",
        "nonsense",
        "--side-m",
        "1",
        "--camera",
        s(&cam),
        s(&img),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let out = touchdown(&[
        "detect",
        "--family",
        "square",
        "--side-m",
        "0",
        "--camera",
        s(&cam),
        s(&img),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let out = touchdown(&["sim", "--frames", "0", "-o", s(&dir.path().join("o"))]);
    assert_eq!(out.status.code(), Some(2));
    // A negative attitude noise for the demo: status 2 before anything is rendered.
    let out = touchdown(&["demo", "--frames", "2", "--attitude", "-1"]);
    assert_eq!(out.status.code(), Some(2));
    let out = touchdown(&["demo", "--frames", "2", "--attitude", "1"]);
    assert_ok(&out);
    // An attitude file that is not there, or not attitude lines: one line naming it, status 2.
    let sub = dir.path().join("good");
    std::fs::create_dir(&sub).unwrap();
    let good_cam = small_camera(&sub);
    for attitude in [dir.path().join("missing.csv"), cam.clone()] {
        let out = detect_square(&good_cam, &["--attitude", s(&attitude), s(&img)]);
        assert_eq!(out.status.code(), Some(2), "{attitude:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(stderr.contains(s(&attitude)), "{stderr}");
    }
    // A ground photo that is not there, or not an image: one line, status 2, no output folder.
    for photo in [dir.path().join("missing.jpg"), cam.clone()] {
        let o = dir.path().join("photo_run");
        let out = touchdown(&[
            "sim",
            "--frames",
            "2",
            "--ground-photo",
            s(&photo),
            "-o",
            s(&o),
        ]);
        assert_eq!(out.status.code(), Some(2), "{photo:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(stderr.contains(s(&photo)), "{stderr}");
        assert!(!o.exists());
    }
    let out = touchdown(&[
        "sim",
        "--frames",
        "2",
        "--ground-photo",
        s(&img),
        "--ground-m-per-px",
        "-1",
        "-o",
        s(&dir.path().join("p")),
    ]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn sim_renders_point_patterns_with_their_boards_truth() {
    let dir = tempfile::tempdir().unwrap();
    let mut diags = Vec::new();
    // The colour as given, or by default: rgb for coloured points and colour families.
    for (pattern, color, family, channels) in [
        (None, Some("gray"), None, 1),
        (Some("dots"), Some("rgb"), None, 3),
        (Some("ir-leds"), Some("gray"), None, 1),
        (Some("dots"), None, None, 3),
        (None, None, Some("balls"), 3),
        (None, None, None, 1),
    ] {
        let o = dir
            .path()
            .join(format!("{pattern:?}{color:?}{family:?}").replace(['"', '(', ')'], ""));
        let mut args = vec!["sim", "--scenario", "hover-moving", "--frames", "2"];
        if let Some(c) = color {
            args.extend(["--color", c]);
        }
        if let Some(f) = family {
            args.extend(["--family", f]);
        }
        if let Some(p) = pattern {
            args.extend(["--points", p]);
        }
        args.extend(["-o", s(&o)]);
        assert_ok(&touchdown(&args));
        let gt = lines(&o.join("gt.jsonl"));
        assert_eq!(gt.len(), 2);
        diags.push(gt[0]["marker_diag_px"].as_f64().unwrap());
        let img = image::open(o.join("frame_00000.png")).unwrap();
        assert_eq!(img.color().channel_count(), channels, "{args:?}");
    }
    // The truth measures the pattern's board (0.21 m and 0.46 m), not a 1 m marker.
    assert!((diags[1] / diags[0] - 0.21).abs() < 0.01, "{diags:?}");
    assert!((diags[2] / diags[0] - 0.46).abs() < 0.01, "{diags:?}");
    let out = touchdown(&["sim", "--points", "stars", "-o", s(&dir.path().join("x"))]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn every_subcommand_has_help() {
    for sub in [
        "marker",
        "detect",
        "sim",
        "eval",
        "demo",
        "calibrate",
        "run",
    ] {
        let out = touchdown(&[sub, "--help"]);
        assert!(out.status.success(), "{sub}");
        assert!(
            String::from_utf8_lossy(&out.stdout).contains("Usage"),
            "{sub}"
        );
    }
    assert!(touchdown(&["--version"]).status.success());
}

#[test]
fn closed_stdout_ends_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let cam = small_camera(dir.path());
    let img = dir.path().join("x.png");
    save_gray(&img, &GrayImage::filled(64, 48, 200)).unwrap();
    let mut args: Vec<String> = [
        "detect",
        "--family",
        "square",
        "--side-m",
        "1",
        "--camera",
        s(&cam),
    ]
    .map(String::from)
    .to_vec();
    args.extend(std::iter::repeat_n(s(&img).to_owned(), 20_000));
    let mut child = Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    // The reader is dropped here: the pipe is closed while the program still writes.
    let out = child.wait_with_output().unwrap();
    assert!(first.contains("\"frame\":0"));
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn have_ffmpeg() -> bool {
    Command::new("ffmpeg")
        .arg("-version")
        .output()
        .is_ok_and(|o| o.status.success())
}

#[test]
fn detects_in_a_video_file_through_ffmpeg() {
    // CI installs ffmpeg (.ci/run); without it this test has nothing to run against.
    if !have_ffmpeg() {
        eprintln!("ffmpeg not installed: video decoding not exercised (apt-get install ffmpeg)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let sim = dir.path().join("flight");
    assert!(
        touchdown(&["sim", "--frames", "6", "--seed", "9", "-o", s(&sim)])
            .status
            .success()
    );
    let video = dir.path().join("flight.mkv");
    let enc = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-framerate", "15", "-i"])
        .arg(sim.join("frame_%05d.png"))
        .args(["-c:v", "ffv1", "-pix_fmt", "gray"])
        .arg(&video)
        .output()
        .unwrap();
    assert!(
        enc.status.success(),
        "{}",
        String::from_utf8_lossy(&enc.stderr)
    );
    let det = dir.path().join("det.jsonl");
    let out = detect_square(&sim.join("camera.yaml"), &[s(&video), "-o", s(&det)]);
    assert_ok(&out);
    let recs = lines(&det);
    assert_eq!(recs.len(), 6);
    assert!(recs.iter().all(|r| r["detected"] == true));
    assert!(recs[5]["source"]
        .as_str()
        .unwrap()
        .ends_with("flight.mkv#5"));
    // A file that is not a video: one error line, status 1.
    let fake = dir.path().join("fake.mp4");
    std::fs::write(&fake, b"not a video").unwrap();
    let out = detect_square(&sim.join("camera.yaml"), &[s(&fake)]);
    assert_eq!(out.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("\"error\""), "{stdout}");
}

#[test]
fn huge_declared_sizes_are_refused_before_the_memory_is_taken() {
    let dir = tempfile::tempdir().unwrap();
    // A flight of 10¹² frames: refused at once, not an allocation failure.
    let out = touchdown(&[
        "sim",
        "--frames",
        "1000000000000",
        "--output",
        s(&dir.path().join("f")),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("frames") && err.contains("100000"), "{err}");
    let out = touchdown(&["demo", "--frames", "1000000000000"]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A camera file claiming a 10¹⁰-pixel image.
    let camera = Camera::new(
        640,
        480,
        500.0,
        500.0,
        320.0,
        240.0,
        touchdown::geometry::Distortion::None,
    )
    .unwrap();
    let yaml = dir.path().join("camera.yaml");
    write_camera(&yaml, &camera, "test").unwrap();
    let text = std::fs::read_to_string(&yaml).unwrap();
    let huge = dir.path().join("huge.yaml");
    std::fs::write(
        &huge,
        text.replace("image_width: 640", "image_width: 100000")
            .replace("image_height: 480", "image_height: 100000"),
    )
    .unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    save_gray(&frames.join("b.png"), &GrayImage::filled(640, 480, 128)).unwrap();
    let out = detect_square(&huge, &[s(&frames)]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("image_width") && err.contains("65536"),
        "{err}"
    );
    // A PNG whose header claims 100,000 × 100,000 pixels: that frame is reported and skipped
    // without being decoded, the next one is read.
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend_from_slice(&100_000u32.to_be_bytes());
    ihdr.extend_from_slice(&100_000u32.to_be_bytes());
    ihdr.extend_from_slice(&[8, 0, 0, 0, 0]);
    png.extend_from_slice(&13u32.to_be_bytes());
    png.extend_from_slice(&ihdr);
    png.extend_from_slice(&crc32(&ihdr).to_be_bytes());
    // An IDAT of an empty zlib stream, and the end.
    for chunk in [
        &b"IDAT\x78\x01\x01\x00\x00\xff\xff\x00\x00\x00\x01"[..],
        b"IEND",
    ] {
        png.extend_from_slice(&(chunk.len() as u32 - 4).to_be_bytes());
        png.extend_from_slice(chunk);
        png.extend_from_slice(&crc32(chunk).to_be_bytes());
    }
    std::fs::write(frames.join("a.png"), &png).unwrap();
    let out = detect_square(&yaml, &[s(&frames)]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let records: Vec<Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(records.len(), 2);
    let why = records[0]["error"].as_str().unwrap_or_default();
    assert!(
        why.contains("100000×100000") && why.contains("not decoded"),
        "{why}"
    );
    assert!(records[1]["error"].is_null(), "the next frame is read");
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}
