//! The bodies of the fuzz targets (issue 31): one function per input surface, taking the
//! fuzzer's bytes and panicking only where touchdown breaks a promise (a panic inside
//! touchdown, or a result that violates its contract: a non-finite pose, a marker behind the
//! camera, a non-finite MAVLink field). `fuzz/` runs them under AFL++ (`fuzz/run.sh`);
//! `cargo test` runs them on every seed and every saved crash (`tests/fuzz_inputs.rs`), so a
//! crash once found stays fixed and the harnesses themselves cannot rot.
//!
//! Each function reads its input the way the product does (files through the same decoder
//! and limits, frames through the detector and the tracker as `detect` and `run` drive them:
//! [`FramePipeline`]), and bounds what the input may ask for (frame sizes, counts) so that
//! one execution stays well under the fuzzer's one-second hang limit.

use std::path::Path;
use std::time::{Duration, Instant};

use mavlink::development::MavMessage;
use mavlink::peek_reader::PeekReader;
use mavlink::MavHeader;
use nalgebra::Vector3;

use crate::calibration::chessboard::{BoardSize, ChessboardDetector};
use crate::detector::{Detector, DetectorParams, FrameResult};
use crate::geometry::{Camera, CameraMount, Distortion, MarkerToCamera};
use crate::image::{BayerPattern, Frame, FrameFormat, FrameView, ImageView, Rgb};
use crate::link::connection::{landing_target_message, target_relative_message, ReceivedState};
use crate::link::transport::admit_datagram;
use crate::link::{ardupilot_fields, px4_fields, target_relative, TargetObservation, VehicleState};
use crate::markers::{AnyFamily, Clock, Family, FamilyOptions};
use crate::pipeline::FramePipeline;
use crate::sim::PointPattern;
use crate::tracking::{PoseTracker, TrackParams};

/// Target 3: a camera file's text (ROS camera_info YAML, OpenCV FileStorage, aliases, huge
/// declared sizes) through the parser: an error, or a camera the detector can use. Returns 1
/// for a camera, 0 for an error.
pub fn camera_file(data: &[u8]) -> usize {
    let Ok(text) = std::str::from_utf8(data) else {
        return 0;
    };
    let Ok(camera) = crate::io::camera_yaml::parse_camera(text, Path::new("fuzz.yaml")) else {
        return 0;
    };
    assert!(camera.width() > 0 && camera.height() > 0);
    let _ = camera.project(&Vector3::new(0.0, 0.0, 1.0));
    1
}

/// Target 5: the attitude CSV (`--attitude`) through its parser and its lookups. Returns the
/// lookups that gave an attitude.
pub fn attitude_csv(data: &[u8]) -> usize {
    let Ok(text) = std::str::from_utf8(data) else {
        return 0;
    };
    let Ok(track) = crate::tracking::attitude::AttitudeTrack::parse(text, "fuzz.csv") else {
        return 0;
    };
    let mut found = 0;
    for t in [-1e300, -1.0, 0.0, 0.5, 1.0, 10.0, 1e300, f64::NAN] {
        if let Some((roll, pitch, yaw)) = track.at(t) {
            assert!(roll.is_finite() && pitch.is_finite() && yaw.is_finite());
            found += 1;
        }
    }
    found
}

/// Target 5: the PGM/PPM stream reader (`--source -`), frame after frame: every image read or
/// a clear error, no allocation beyond what the bytes can fill. Returns the frames read.
pub fn pnm_stream(data: &[u8]) -> usize {
    let mut reader = std::io::Cursor::new(data);
    let mut frames = 0;
    while frames < 64 {
        match crate::io::frames::read_pnm(&mut reader) {
            Ok(Some(_)) => frames += 1,
            Ok(None) | Err(_) => break,
        }
    }
    frames
}

/// Target 5: `eval`'s ground truth and predictions (the truth's text, a NUL, the
/// predictions'), parsed line by line, scored, tabled and charted as SVG. Returns the reports
/// scored.
pub fn eval_files(data: &[u8]) -> usize {
    use crate::eval::plots::{render_svg, Chart, Run};
    use crate::eval::{evaluate_with_symmetry, markdown_table};
    use crate::io::{DetectRecord, GtRecord};

    fn lines<T: for<'de> serde::Deserialize<'de>>(text: &str) -> Option<Vec<T>> {
        text.lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| serde_json::from_str(l).ok())
            .collect()
    }
    let Ok(text) = std::str::from_utf8(data) else {
        return 0;
    };
    let (gt_text, pred_text) = text.split_once('\0').unwrap_or((text, ""));
    let (Some(gt), Some(pred)) = (lines::<GtRecord>(gt_text), lines::<DetectRecord>(pred_text))
    else {
        return 0;
    };
    let mut scored = 0;
    for symmetry in [1, 2] {
        let Ok(report) = evaluate_with_symmetry("fuzz", &gt, &pred, symmetry) else {
            continue;
        };
        scored += 1;
        let _ = markdown_table(&[report]);
        if gt.len() <= 64 {
            let runs = [Run::new("fuzz", &gt, &pred, symmetry)];
            for chart in Chart::ALL {
                let _ = render_svg(chart, &runs);
            }
        }
    }
    scored
}

/// The largest side of a frame [`frame_file`] decodes (a file declaring more is refused as a
/// camera of this size refuses it) and [`frame_pixels`] builds.
pub const MAX_FRAME_SIDE: usize = 2048;

/// The most pixels one input of [`frame_pixels`] asks for, all its frames together: two
/// megapixels (a 1920 × 1080 frame), so that one execution of the instrumented build stays
/// under the fuzzer's one-second hang limit (the release build runs three to four times
/// faster).
pub const MAX_INPUT_PIXELS: usize = 1 << 21;

/// The family picked by a byte's bits 0–2 (7 is the first family again).
fn family_of(byte: u8) -> Family {
    Family::ALL[usize::from(byte & 7) % Family::ALL.len()]
}

/// The marker side a family is flown with by default (the point patterns' boards at their
/// papers' sizes, as `touchdown sim` draws them; 1 m otherwise).
fn side_of(family: Family) -> f64 {
    PointPattern::of_family(family).map_or(1.0, PointPattern::board_side_m)
}

/// `family` with its defaults, the clock fixed at noon (an input replays the same whenever it
/// runs).
fn build(family: Family) -> Box<dyn AnyFamily> {
    let options = FamilyOptions {
        clock: Clock::At(12 * 60),
        ..FamilyOptions::default()
    };
    family
        .build_with(side_of(family), &options)
        .expect("every family builds with its defaults")
}

/// A detector for `family` through `camera`.
fn detector(family: Box<dyn AnyFamily>, camera: Camera) -> Detector {
    Detector::new(family, camera, DetectorParams::default()).expect("the default parameters")
}

/// The checks every detection passes: a finite pose with the marker in front of the camera,
/// a finite reprojection error, and finite fields in the messages of both autopilots
/// (ArduPilot's body-frame LANDING_TARGET, PX4's local-NED one and TARGET_RELATIVE).
fn check_detection(result: &FrameResult, side_m: f64) {
    let Some(d) = &result.detection else {
        return;
    };
    check_pose(&d.estimate.marker_to_camera, "detection");
    assert!(d.estimate.reproj_err_px.is_finite(), "{:?}", d.estimate);
    assert!(
        d.center_px.iter().all(|v| v.is_finite()),
        "{:?}",
        d.center_px
    );
    assert!(d.direction_deg.is_finite(), "{}", d.direction_deg);
    for k in d.keypoints.iter() {
        assert!(k.image_px.iter().all(|v| v.is_finite()), "{k:?}");
    }
    check_messages(&TargetObservation {
        pose: d.estimate.marker_to_camera,
        position_cov_camera: d
            .estimate
            .covariance
            .map(|c| c.fixed_view::<3, 3>(0, 0).into_owned()),
        side_m,
    });
}

/// Whether every number of `pose` is finite.
fn is_finite_pose(pose: &MarkerToCamera) -> bool {
    pose.translation.iter().all(|v| v.is_finite())
        && pose.rotation.matrix().iter().all(|v| v.is_finite())
}

fn check_pose(pose: &MarkerToCamera, what: &str) {
    assert!(is_finite_pose(pose), "{what}: a non-finite pose {pose:?}");
    assert!(
        pose.translation.z > 0.0,
        "{what}: the marker behind the camera {pose:?}"
    );
}

/// What `run` sends for `obs`, for both autopilots, every field finite on the wire (f32).
fn check_messages(obs: &TargetObservation) {
    let mount = CameraMount::default();
    let vehicle = VehicleState {
        position_ned: Vector3::new(10.0, -2.0, -5.0),
        roll_pitch_yaw: (0.05, -0.1, 1.5),
    };
    let (p, std, q_target, q_sensor) = target_relative(obs, &mount);
    for message in [
        landing_target_message(&ardupilot_fields(obs, &mount), 1),
        landing_target_message(&px4_fields(obs, &mount, &vehicle), 1),
        target_relative_message(&p, std, q_target, q_sensor, 1),
    ] {
        check_message(&message);
    }
}

fn check_message(message: &MavMessage) {
    let finite = match message {
        MavMessage::LANDING_TARGET(t) => [
            t.angle_x, t.angle_y, t.distance, t.size_x, t.size_y, t.x, t.y, t.z,
        ]
        .iter()
        .chain(&t.q)
        .all(|v| v.is_finite()),
        MavMessage::TARGET_RELATIVE(t) => [t.x, t.y, t.z]
            .iter()
            .chain(&t.pos_std)
            .chain(&t.q_target)
            .chain(&t.q_sensor)
            .all(|v| v.is_finite()),
        _ => true,
    };
    assert!(finite, "a non-finite field on the wire: {message:?}");
    // And it encodes.
    let mut bytes = Vec::new();
    mavlink::write_v2_msg(&mut bytes, MavHeader::default(), message).expect("encodes");
}

/// Runs `frames` (one or more views of the camera's size) through `detector`, tracked or
/// not, as `detect` and `run` drive it ([`FramePipeline`]); checks every result, the filtered
/// pose, and that the contract's line serialises. Returns the detections.
fn detect_frames(detector: Detector, frames: &[FrameView<'_>], track: bool) -> usize {
    let mut detections = 0;
    let side_m = detector.family().side_m();
    let mut pipeline = FramePipeline {
        detector,
        tracker: track.then(|| PoseTracker::new(TrackParams::default())),
    };
    for (i, frame) in frames.iter().enumerate() {
        // A frame the family cannot read (gray for a colour family) gives a record with a
        // clear error.
        let processed = pipeline.process(i, String::new(), i as f64 / 15.0, Ok(*frame));
        if let Some(result) = &processed.result {
            check_detection(result, side_m);
            detections += usize::from(result.detection.is_some());
        }
        if let Some(e) = processed.track {
            let finite =
                is_finite_pose(&e.marker_to_camera) && e.velocity_mps.iter().all(|v| v.is_finite());
            assert!(finite, "a non-finite filtered pose {e:?}");
        }
        serde_json::to_string(&processed.record).expect("the detect line serialises");
    }
    detections
}

/// Target 1: a frame file's bytes (PNG, JPEG, PGM/PPM, gray, colour or a Bayer mosaic) through
/// the decoder and into a family's detector, as `touchdown detect` reads a file. The first
/// byte picks the family (bits 0–2), whether a gray file is a raw RGGB mosaic (bit 3)
/// and whether the detector tracks (bit 4); the rest is the file. The camera is the decoded
/// frame's size (90° across), so every frame that decodes reaches the family's own code.
/// Returns the detections.
pub fn frame_file(data: &[u8]) -> usize {
    let Some((&select, file)) = data.split_first() else {
        return 0;
    };
    let family = build(family_of(select));
    let format = FrameFormat {
        colour: family.reads().colour(),
        bayer: (select & 8 != 0).then_some(BayerPattern::Rggb),
        max_size: Some((MAX_FRAME_SIDE, MAX_FRAME_SIDE)),
    };
    let Ok(frame) = crate::image::decode_frame(file, format) else {
        return 0;
    };
    let Ok(camera) = Camera::from_hfov(frame.width(), frame.height(), 90.0) else {
        return 0;
    };
    detect_frames(detector(family, camera), &[frame.view()], select & 16 != 0)
}

/// Target 2: a frame's pixels and size straight into a family's detector, any content, from
/// 1 × 1 to [`MAX_FRAME_SIDE`] a side and [`MAX_INPUT_PIXELS`] in all, through a camera of
/// that size (a pinhole, a plumb-bob or a fisheye lens, 30° to 170° across), gray, RGB or a
/// Bayer mosaic, one to four frames (as many as fit), tracked or not. Bytes: family, flags
/// (bits 0–1 the form: gray, RGB, Bayer; bit 2 tracked; bits 3–4 the frames less one; bits
/// 5–6 the lens), width and height (two bytes each, little endian, taken modulo the largest
/// side), the field of view; the rest are the pixels, repeated to fill the frame (each
/// further frame starts one byte further on). Returns the detections.
pub fn frame_pixels(data: &[u8]) -> usize {
    let Some((head, pixels)) = data.split_first_chunk::<7>() else {
        return 0;
    };
    let [select, flags, w0, w1, h0, h1, fov] = *head;
    let family = family_of(select);
    let side = |lo: u8, hi: u8| usize::from(u16::from_le_bytes([lo, hi])) % MAX_FRAME_SIDE + 1;
    // Two megapixels an input at most (a frame taller than that leaves is cut; two frames of
    // one, four of half a megapixel), so that an execution of the instrumented build stays
    // under the hang limit.
    let w = side(w0, w1);
    let h = side(h0, h1).min(MAX_INPUT_PIXELS / w);
    let hfov = 30.0 + 140.0 * f64::from(fov) / 255.0;
    let lens = match (flags >> 5) & 3 {
        0 | 1 => Distortion::None,
        2 => Distortion::PlumbBob {
            k1: -0.3,
            k2: 0.1,
            p1: 0.001,
            p2: -0.001,
            k3: 0.0,
        },
        _ => Distortion::Equidistant {
            k1: -0.01,
            k2: 0.002,
            k3: 0.0,
            k4: 0.0,
        },
    };
    let Ok(camera) = Camera::from_hfov_with_lens(w, h, hfov, lens) else {
        return 0;
    };
    let count = (1 + usize::from((flags >> 3) & 3)).min(MAX_INPUT_PIXELS / (w * h));
    let form = flags & 3;
    let channels = if form == 1 { 3 } else { 1 };
    let fill = |start: usize| -> Vec<u8> {
        if pixels.is_empty() {
            return vec![0; w * h * channels];
        }
        (0..w * h * channels)
            .map(|i| pixels[(start + i) % pixels.len()])
            .collect()
    };
    let buffers: Vec<Vec<u8>> = (0..count).map(fill).collect();
    let views: Vec<FrameView<'_>> = buffers
        .iter()
        .map(|b| match form {
            1 => {
                let (rgb, _) = b.as_chunks::<3>();
                let rgb: &[Rgb] = rgb;
                FrameView::Rgb(ImageView::from_slice(w, h, w, rgb).expect("w·h pixels"))
            }
            2 | 3 => FrameView::Bayer(
                ImageView::from_slice(w, h, w, b).expect("w·h pixels"),
                BayerPattern::Rggb,
            ),
            _ => FrameView::Gray(ImageView::from_slice(w, h, w, b).expect("w·h pixels")),
        })
        .collect();
    detect_frames(detector(build(family), camera), &views, flags & 4 != 0)
}

/// Target 4: MAVLink bytes into the link's receive path and the vehicle state it keeps, as a
/// pure function of (bytes, arrival times). The first byte's bit 0 says whether a
/// `--target-system` is given (the second byte then is it); the rest is a series of
/// datagrams, each its length (one byte), its sender (one of four addresses) and the
/// milliseconds since the last (one byte each), then its bytes, taken as the `udpin`
/// transport takes them; the same bytes, concatenated, are also read as a serial or TCP stream.
/// Every reply is a TIMESYNC that encodes; the vehicle state kept is finite, and PX4's
/// LANDING_TARGET from it has finite fields. Returns the messages the `udpin` path took.
pub fn mavlink_bytes(data: &[u8]) -> usize {
    let Some((&flags, mut rest)) = data.split_first() else {
        return 0;
    };
    let target = if flags & 1 != 0 {
        let Some((&t, r)) = rest.split_first() else {
            return 0;
        };
        rest = r;
        Some(t)
    } else {
        None
    };
    let start = Instant::now();
    let mut now = start;
    let mut udp = ReceivedState::default();
    let mut peer: Option<u8> = None;
    let mut stream_bytes = Vec::new();
    let mut taken = 0;
    while let Some((&[len, from, dt_ms], r)) = rest.split_first_chunk::<3>() {
        let take = usize::from(len).min(r.len());
        let (datagram, r) = r.split_at(take);
        rest = r;
        now += Duration::from_millis(dt_ms.into());
        stream_bytes.extend_from_slice(datagram);
        if let Some(messages) = admit_datagram(&mut peer, from % 4, datagram, target) {
            taken += messages.len();
            for (header, msg) in &messages {
                receive_checked(&mut udp, header, msg, start, now, target);
            }
        }
    }
    let mut stream = ReceivedState::default();
    let mut reader = PeekReader::new(stream_bytes.as_slice());
    let mut messages = 0;
    while let Ok((header, msg)) = mavlink::read_v2_msg::<MavMessage, _>(&mut reader) {
        messages += 1;
        receive_checked(&mut stream, &header, &msg, start, now, target);
        if messages > 4096 {
            break;
        }
    }
    taken
}

fn receive_checked(
    state: &mut ReceivedState,
    header: &MavHeader,
    msg: &MavMessage,
    start: Instant,
    now: Instant,
    target: Option<u8>,
) {
    let clock_ns = now.duration_since(start).as_nanos() as i64;
    let got = state.receive(header, msg, now, clock_ns, target);
    if let Some(reply) = &got.reply {
        assert!(matches!(reply, MavMessage::TIMESYNC(t) if t.tc1 == clock_ns));
        check_message(reply);
    }
    if let Some((roll, pitch, yaw)) = state.attitude(now) {
        assert!(roll.is_finite() && pitch.is_finite() && yaw.is_finite());
    }
    if let Some(vehicle) = state.vehicle_state(now) {
        assert!(vehicle.position_ned.iter().all(|v| v.is_finite()));
        let obs = TargetObservation {
            pose: MarkerToCamera {
                rotation: nalgebra::Rotation3::identity(),
                translation: Vector3::new(0.5, -1.0, 5.0),
            },
            position_cov_camera: None,
            side_m: 1.0,
        };
        let fields = px4_fields(&obs, &CameraMount::default(), &vehicle);
        // The state is f32 on the wire in and out: a position near f32's largest plus the
        // target's few metres stays finite.
        check_message(&landing_target_message(&fields, 1));
    }
}

/// Target 6: a chessboard photo into `calibrate`'s corner finder. The first byte picks the
/// board (3 to 10 inner corners a row, bits 0–2; 3 to 10 a column, bits 3–5); the rest is the
/// image file, read as gray (as `calibrate` reads its photos; here up to [`MAX_FRAME_SIDE`] a
/// side, to bound an execution).
/// Corners found are as many as the board has, finite and inside the image. Returns the
/// corners found.
pub fn chessboard(data: &[u8]) -> usize {
    let Some((&select, file)) = data.split_first() else {
        return 0;
    };
    let size = BoardSize {
        cols: 3 + usize::from(select & 7),
        rows: 3 + usize::from((select >> 3) & 7),
    };
    let format = FrameFormat {
        max_size: Some((MAX_FRAME_SIDE, MAX_FRAME_SIDE)),
        ..FrameFormat::default()
    };
    let Ok(Frame::Gray(image)) = crate::image::decode_frame(file, format) else {
        return 0;
    };
    let mut finder = ChessboardDetector::new(size);
    let Ok(corners) = finder.detect(&image.view()) else {
        return 0;
    };
    assert_eq!(corners.len(), size.corners());
    let (w, h) = (image.width() as f64, image.height() as f64);
    for c in &corners {
        assert!(
            c.x.is_finite() && c.y.is_finite() && c.x >= -0.5 && c.y >= -0.5,
            "{c:?}"
        );
        assert!(c.x <= w - 0.5 && c.y <= h - 0.5, "{c:?} outside {w}×{h}");
    }
    corners.len()
}
