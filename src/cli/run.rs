//! `touchdown run`: the live pipeline. A camera thread delivers frames into a one-slot mailbox
//! (latest frame wins: frames the vision loop has not taken when a newer one arrives are
//! dropped and counted, never queued); the vision loop detects, tracks and hands the target to
//! the link's sender (`crate::link::connection`), which writes it only while its frame is at
//! most `--max-age-ms` old; each frame gives one JSON line (the `detect` contract plus capture
//! time, latency and whether a message was queued).
//!
//! What is sent, when: a target only from a frame whose detection the filter accepted, on a
//! confirmed track (`--confirm-after` consistent measurements since it started or came back
//! after a loss), never from a repeated frame (byte for byte the previous one: a frozen camera
//! or a grabber repeating its last frame is not new evidence), and never later than
//! `--max-age-ms` after the frame's capture; every message is stamped with the capture time in
//! touchdown's clock (the one its TIMESYNC replies use).
//!
//! Sources: `sim:SCENARIO` flies a rendered scenario at its frame rate (frame i exposed at
//! i/fps after the start, or when the renderer delivers it if that is later); image files,
//! folders and videos are played at `--fps` (each frame stamped when it is due, or when it is
//! decoded if that is later); a V4L2 camera (`/dev/videoN`, through ffmpeg) is read as fast as
//! it delivers, each frame stamped with the monotonic clock on arrival, and opened again with
//! back-off when it closes (or when it stays silent for twice `--camera-timeout-s`: its ffmpeg
//! is then stopped). A camera thread that dies ends the run with an error; one that
//! falls silent for `--camera-timeout-s` is reported and the heartbeat says
//! `MAV_STATE_CRITICAL` until frames come again.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use clap::Args;
use serde::Serialize;

use super::family::{one_of, FamilyOptionArgs, FrameArgs};
use crate::detector::{Detector, DetectorParams};
use crate::error::Error;
use crate::geometry::{Camera, CameraMount};
use crate::image::{Frame as Pixels, FrameFormat, GrayImage};
use crate::io::frames::{expand_inputs, is_v4l2_device, FrameReader, LiveVideo};
use crate::io::latest::{LatestSlot, Taken};
use crate::io::{read_camera, DetectRecord};
use crate::link::connection::{
    landing_target_message, target_relative_message, vision_position_message, LinkStats,
    MavlinkLink,
};
use crate::link::{
    ardupilot_fields, px4_fields, target_in_body, target_relative, Autopilot, TargetObservation,
};
use crate::markers::Family;
use crate::pipeline::{FramePipeline, Processed};
use crate::sim::{CameraPreset, ColorMode, RenderedImage, Renderer, Scenario, ScenarioName};
use crate::tracking::attitude::{target_level_ned, wrap_angle, AttitudeTrack, YawOffsetFilter};
use crate::tracking::image_plane::CenterFilter;
use crate::tracking::landing::{LandingInput, LandingLogic, LandingPolicy, Phase};
use crate::tracking::{MissPolicy, PoseTracker, TrackParams};

#[derive(Debug, Args)]
pub(crate) struct RunArgs {
    /// Marker family.
    #[arg(long, value_enum)]
    family: Family,
    /// Side of the printed marker square in metres.
    #[arg(long)]
    side_m: f64,
    /// Camera calibration (ROS or OpenCV YAML); not used with a sim: source, which has its own.
    #[arg(long)]
    camera: Option<PathBuf>,
    /// sim:SCENARIO, a V4L2 camera /dev/videoN (through ffmpeg), an image file, a folder of
    /// frames or a video file.
    #[arg(long, long_help = source_help())]
    source: String,
    /// MAVLink link: udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or
    /// serial:/dev/ttyX:BAUD. Without it, only the JSON lines are written.
    #[arg(long, value_name = "URL")]
    mavlink: Option<String>,
    /// Which autopilot reads the messages (their LANDING_TARGET encodings differ).
    #[arg(long, value_enum, default_value = "ardupilot")]
    autopilot: Autopilot,
    /// Frame rate: the sim scenario's, or the playback rate of files and videos. A live camera
    /// is read as fast as it delivers; for it this is only the rate the default bounds
    /// (--max-age-ms, --camera-timeout-s) are counted in.
    #[arg(long, default_value_t = 10.0)]
    fps: f64,
    /// A target message is written only while its frame is at most this old (capture to write,
    /// the monotonic clock); older ones are dropped and counted. Default: three frame periods.
    #[arg(long)]
    max_age_ms: Option<f64>,
    /// A track is sent only after this many consistent measurements since it started or came
    /// back after a loss (1: every accepted measurement).
    #[arg(long, default_value_t = 3)]
    confirm_after: usize,
    /// No frame from the camera for this long is reported, and the heartbeat says
    /// MAV_STATE_CRITICAL until frames come again. Default: ten frame periods, at least 1 s.
    #[arg(long)]
    camera_timeout_s: Option<f64>,
    /// A live camera that closes is opened again (0.5 s, backing off to 5 s) at most this many
    /// times; forever without it.
    #[arg(long)]
    max_reopen: Option<u64>,
    /// Frames of a sim scenario.
    #[arg(long, default_value_t = 100)]
    frames: usize,
    /// Camera of a sim scenario (default: the scenario's own, global640 for most, phantom720
    /// for the real-ground scenarios, fisheye1280 for night-fisheye).
    #[arg(long, value_enum)]
    camera_preset: Option<CameraPreset>,
    /// Seed of a sim scenario.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// How files, videos and a sim: source are played: `realtime` at --fps (a pipeline slower
    /// than that drops frames, as on the vehicle), or `every-frame`: each frame as soon as the
    /// one before was taken, none dropped, still stamped index/fps (replays for tuning, tests).
    #[arg(long, value_enum, default_value = "realtime")]
    pace: Pace,
    /// Rotation of the image about the optical axis: its top points this many degrees
    /// clockwise (seen from above) from the nose. The camera looks straight down.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    camera_yaw_deg: f64,
    /// Camera position in body forward,right,down axes from the vehicle's origin, metres.
    #[arg(
        long,
        value_name = "X,Y,Z",
        default_value = "0,0,0",
        allow_negative_numbers = true
    )]
    camera_offset_m: String,
    /// The estimate is invalid (and nothing is sent) this long after the last detection.
    #[arg(long, default_value_t = 0.5)]
    timeout_s: f64,
    /// A frame without an accepted measurement: `predict` coasts on the filter's velocity,
    /// `inflate` updates with the last (or the rejected) measurement at 100× its noise, as
    /// paper 000 does.
    #[arg(long, value_enum, default_value = "predict")]
    on_miss: OnMiss,
    /// Landing phases: paper000 (hover at 1.5 m, descend after 10 s within 15 cm) or paper003
    /// (altitude phases in units of --delta-m).
    #[arg(long, value_enum, default_value = "paper000")]
    landing: LandingRule,
    #[command(flatten)]
    options: FamilyOptionArgs,
    #[command(flatten)]
    frame_args: FrameArgs,
    /// MAVLink system id (usually the vehicle's).
    #[arg(long, default_value_t = 1)]
    sysid: u8,
    /// MAVLink component id (191 = MAV_COMP_ID_ONBOARD_COMPUTER).
    #[arg(long, default_value_t = 191)]
    compid: u8,
    /// The autopilot's system id: vehicle state (ATTITUDE, LOCAL_POSITION_NED) is taken only
    /// from the autopilot that sends a HEARTBEAT first, of this system when given, and a
    /// udpin link sends only to that autopilot's address.
    #[arg(long)]
    target_system: Option<u8>,
    /// Write the JSON lines here instead of stdout.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Also send VISION_POSITION_ESTIMATE (the vehicle in the landing site's NED frame, from
    /// the filtered pose) with every target message.
    #[arg(long)]
    vision_position: bool,
    /// Vehicle attitude for replays: CSV lines time_s,roll_deg,pitch_deg,yaw_deg on the frames'
    /// clock. Without it, the autopilot's ATTITUDE from --mavlink is used when it is fresh.
    /// Either also tells the detector which way is up (through the camera mount), settling
    /// the pose's two-fold ambiguity of a level marker (paper 002).
    #[arg(long, value_name = "CSV")]
    attitude: Option<PathBuf>,
    /// Draw each processed frame with the detected marker, its axes, centre, direction, phase
    /// and latency into this folder (frame_NNNNN.png), like paper 001's fig. 14.
    #[arg(long, value_name = "DIR")]
    overlay: Option<PathBuf>,
}

/// How a replay is played.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Pace {
    /// At the frame rate, dropping what the pipeline cannot keep up with.
    Realtime,
    /// Every frame, as fast as the pipeline takes them.
    EveryFrame,
}

/// The miss policies on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum OnMiss {
    /// Constant-velocity prediction.
    Predict,
    /// Paper 000: measurement noise × 100.
    Inflate,
}

/// The landing policies on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum LandingRule {
    /// Paper 000: hover, then descend.
    Paper000,
    /// Paper 003: altitude phases.
    Paper003,
}

/// A frame from the camera thread.
struct Captured {
    index: usize,
    source: String,
    time_s: f64,
    capture: Instant,
    image: Result<Pixels, String>,
}

/// One JSON line of `touchdown run`.
#[derive(Serialize)]
struct RunRecord {
    #[serde(flatten)]
    detect: DetectRecord,
    /// Capture time, seconds since the start.
    capture_s: f64,
    /// Capture to message sent (or to the end of processing without a link), milliseconds.
    latency_ms: f64,
    /// Frames dropped so far because a newer one arrived first.
    dropped: u64,
    /// Landing phase after this frame.
    phase: Phase,
    /// The marker centre through paper 001's image-plane Kalman filter, pixels (by day; at
    /// night, the family's `light` note says, the centre as measured: the paper filters by
    /// day only).
    center_filtered_px: Option<[f64; 2]>,
    /// With an attitude source: the level-frame target and the yaw offset and correction.
    #[serde(skip_serializing_if = "Option::is_none")]
    attitude: Option<AttitudeRecord>,
    /// Whether this frame's target messages were handed to the link's sender (which writes
    /// them unless a newer frame's replace them first or they grow older than --max-age-ms;
    /// the summary counts both).
    queued: bool,
    /// Why not, when a detection was not queued.
    #[serde(skip_serializing_if = "Option::is_none")]
    not_sent: Option<&'static str>,
    /// The frame is byte for byte the one before (a frozen camera): not processed.
    repeated: bool,
}

/// What the vehicle's attitude adds to a frame.
#[derive(Serialize)]
struct AttitudeRecord {
    /// `file` or `mavlink`.
    source: &'static str,
    /// The attitude used, degrees.
    rpy_deg: [f64; 3],
    /// North, east, down metres from the vehicle to the marker in the autopilot's frame (its
    /// attitude, yaw included, applied to the target in body axes); null without a valid
    /// estimate.
    target_ned_m: Option<[f64; 3]>,
    /// Autopilot yaw minus the vision yaw relative to the marker, filtered (paper 004): the
    /// marker's heading in the autopilot's frame plus the gyro's drift.
    yaw_offset_deg: Option<f64>,
    /// The vehicle's heading relative to the marker from the autopilot's yaw less the offset:
    /// drift-free like the vision yaw, smooth like the gyro's, and kept between detections.
    /// VISION_POSITION_ESTIMATE sends it.
    yaw_corrected_deg: Option<f64>,
}

/// The summary on stderr at the end.
#[derive(Serialize)]
struct Summary {
    processed: usize,
    dropped: u64,
    /// Frames identical to the one before, not processed.
    repeated: usize,
    detected: usize,
    /// Detections whose target messages were queued.
    queued: usize,
    /// Detections not sent because their track was not confirmed yet.
    unconfirmed: usize,
    /// Detections whose frame was already older than --max-age-ms when processed.
    stale: usize,
    /// Times the camera fell silent for --camera-timeout-s.
    camera_stalls: u64,
    /// Times a live camera was opened again after it closed.
    camera_reopened: u64,
    latency_median_ms: f64,
    latency_p95_ms: f64,
    link: Option<LinkStats>,
}

/// The overlay of one frame: the frame in gray, the keypoints (green), the marker's axes from
/// the filtered pose (x red, y green, z blue, half a side long), the centre and direction
/// (yellow), and a status line.
fn overlay(
    image: &GrayImage,
    camera: &Camera,
    detection: Option<&crate::detector::Detection>,
    track: Option<&crate::tracking::TrackEstimate>,
    side: f64,
    status: &str,
) -> crate::image::RgbImage {
    use crate::image::draw::{draw_circle, draw_cross, draw_line, draw_text};
    let mut out = crate::image::rgb_from_gray(&image.view());
    if let Some(d) = detection {
        for c in d.keypoints.iter() {
            draw_circle(&mut out, (c.image_px.x, c.image_px.y), 4.0, [0, 230, 0]);
        }
        let c = d.center_px;
        draw_cross(&mut out, (c.x, c.y), 8.0, [255, 230, 0]);
        let a = d.direction_deg.to_radians();
        let len = 40.0;
        draw_line(
            &mut out,
            (c.x, c.y),
            (c.x + len * a.cos(), c.y - len * a.sin()),
            [255, 230, 0],
        );
    }
    if let Some(t) = track.filter(|t| t.valid) {
        let p = t.marker_to_camera;
        let origin = camera.project(&p.translation);
        let h = 0.5 * side;
        for (axis, color) in [
            (nalgebra::Vector3::new(h, 0.0, 0.0), [255, 40, 40]),
            (nalgebra::Vector3::new(0.0, h, 0.0), [40, 255, 40]),
            (nalgebra::Vector3::new(0.0, 0.0, h), [60, 120, 255]),
        ] {
            if let (Some(o), Some(e)) = (origin, camera.project(&p.apply(&axis))) {
                draw_line(&mut out, (o.x, o.y), (e.x, e.y), color);
            }
        }
    }
    let height = 14 * (image.width() / 480).clamp(1, 4) as u32;
    draw_text(&mut out, (6, 6), status, height, [255, 255, 255]);
    out
}

fn mount(a: &RunArgs) -> Result<CameraMount, Error> {
    let parts: Vec<f64> = a
        .camera_offset_m
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            Error::Usage(format!(
                "--camera-offset-m must be X,Y,Z in metres, got `{}`",
                a.camera_offset_m
            ))
        })?;
    if parts.len() != 3 || parts.iter().any(|v| !v.is_finite()) || !a.camera_yaw_deg.is_finite() {
        return Err(Error::Usage(format!(
            "--camera-offset-m must be three finite numbers X,Y,Z, got `{}`",
            a.camera_offset_m
        )));
    }
    let base = CameraMount::default();
    let yaw = nalgebra::Rotation3::from_axis_angle(
        &nalgebra::Vector3::z_axis(),
        a.camera_yaw_deg.to_radians(),
    );
    Ok(CameraMount {
        camera_from_body: (yaw * base.camera_from_body.inverse()).inverse(),
        camera_offset_body_m: nalgebra::Vector3::new(parts[0], parts[1], parts[2]),
    })
}

/// `--source`'s long help, its scenarios from the list they name.
fn source_help() -> String {
    format!(
        "sim:SCENARIO (a rendered flight: {}), a V4L2 camera /dev/videoN (through ffmpeg), an \
         image file, a folder of frames or a video file",
        one_of(<ScenarioName as clap::ValueEnum>::value_variants())
    )
}

/// What the camera thread tells the vision loop beyond its frames.
#[derive(Default)]
struct SourceState {
    /// Why the thread died, if it did.
    failure: Mutex<Option<String>>,
    /// Times a live camera was opened again.
    reopened: AtomicU64,
}

/// Runs a camera thread's `body`; however it ends (a panic included) the mailbox is closed, and
/// a panic is recorded as the source's failure, so the vision loop never waits forever on a
/// dead camera.
fn run_source(slot: &LatestSlot<Captured>, state: &SourceState, body: impl FnOnce()) {
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(body));
    if let Err(payload) = outcome {
        let why = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown cause".into());
        if let Ok(mut f) = state.failure.lock() {
            *f = Some(format!("the camera thread panicked: {why}"));
        }
    }
    slot.close();
}

/// When a frame due `time_s` after `start` (its time on the replay's clock) is delivered into
/// `slot`: at `Realtime`, at that time, waiting for it, or now if that is later (a renderer or
/// a decoder slower than the frame rate delivers late, and the frame is as old as its
/// delivery); at `EveryFrame`, now, once the frame before has been taken.
fn deliver<T>(pace: Pace, slot: &LatestSlot<T>, start: Instant, time_s: f64) -> Instant {
    if pace == Pace::EveryFrame {
        while slot.has_value() {
            std::thread::sleep(Duration::from_micros(200));
        }
        return Instant::now();
    }
    let due = Duration::try_from_secs_f64(time_s)
        .ok()
        .and_then(|d| start.checked_add(d));
    let now = Instant::now();
    match due.map(|d| (d, d.checked_duration_since(now))) {
        Some((due, Some(wait))) => {
            std::thread::sleep(wait);
            due
        }
        _ => now,
    }
}

fn spawn_sim(
    name: ScenarioName,
    a: &RunArgs,
    family: Family,
    side: f64,
    slot: Arc<LatestSlot<Captured>>,
    state: Arc<SourceState>,
    start: Instant,
) -> Result<Camera, Error> {
    let camera = a.camera_preset.unwrap_or(name.camera_preset()).camera()?;
    let scenario = Scenario::new(name, camera.clone(), a.frames, a.fps, a.seed)?;
    let marker = family.build(side)?;
    // A point family sees its points, a family that reads colour colour frames (as `sim`).
    let points = crate::sim::PointPattern::of_family(family);
    let color = if marker.reads().colour() {
        ColorMode::Rgb
    } else {
        ColorMode::Gray
    };
    let pace = a.pace;
    std::thread::spawn(move || {
        run_source(&slot, &state, || {
            let renderer = Renderer::new(scenario.camera.clone(), 2);
            let mut scene = scenario.scene(marker.as_ref(), 1024);
            if let Some(p) = points {
                scene = scenario.with_points(scene, p, side);
            }
            for i in 0..scenario.poses.len() {
                let image = match scenario.render_frame_as(i, &renderer, &scene, color).0 {
                    RenderedImage::Gray(g) => Pixels::Gray(g),
                    RenderedImage::Rgb(c) => Pixels::Rgb(c),
                };
                let capture = deliver(pace, &slot, start, scenario.time_s(i));
                slot.put(Captured {
                    index: i,
                    source: format!("sim:{}#{i}", scenario.name.name()),
                    time_s: scenario.time_s(i),
                    capture,
                    image: Ok(image),
                });
            }
        });
    });
    Ok(camera)
}

/// Files, folders and video files, played at `--fps`.
fn spawn_files(
    a: &RunArgs,
    format: FrameFormat,
    slot: Arc<LatestSlot<Captured>>,
    state: Arc<SourceState>,
    start: Instant,
) {
    let items = expand_inputs(&[PathBuf::from(&a.source)]);
    let (fps, pace) = (a.fps, a.pace);
    std::thread::spawn(move || {
        run_source(&slot, &state, || {
            for frame in FrameReader::from_items(items).with_format(format) {
                let time_s = frame.index as f64 / fps;
                let capture = deliver(pace, &slot, start, time_s);
                slot.put(Captured {
                    index: frame.index,
                    source: frame.source,
                    time_s,
                    capture,
                    image: frame.image.map_err(|e| e.to_string()),
                });
            }
        });
    });
}

/// First and longest wait before a live camera that closed is opened again.
const REOPEN_FIRST: Duration = Duration::from_millis(500);
const REOPEN_MAX: Duration = Duration::from_secs(5);

/// A live camera: read as fast as it delivers (the mailbox keeps the newest frame), each frame
/// stamped on arrival, opened again with back-off when it closes (`max_reopen` times at most).
/// A watchdog stops an ffmpeg that stays silent for `stall` (a stalled grabber, a camera
/// unplugged under a live process), which then counts as a close.
fn spawn_live(
    path: PathBuf,
    format: FrameFormat,
    (max_reopen, stall): (Option<u64>, Duration),
    slot: Arc<LatestSlot<Captured>>,
    state: Arc<SourceState>,
    start: Instant,
) {
    std::thread::spawn(move || {
        run_source(&slot, &state, || {
            let mut index = 0usize;
            let mut wait = REOPEN_FIRST;
            loop {
                let mut delivered = false;
                match LiveVideo::open(&path, format) {
                    Ok(mut video) => {
                        // Microseconds since the start of the last frame (or of the opening).
                        let last = Arc::new(AtomicU64::new(start.elapsed().as_micros() as u64));
                        let done = Arc::new(AtomicBool::new(false));
                        let stalled = Arc::new(AtomicBool::new(false));
                        let watchdog = {
                            let (last, done, stalled, stop) =
                                (last.clone(), done.clone(), stalled.clone(), video.stopper());
                            std::thread::spawn(move || {
                                while !done.load(Ordering::Relaxed) {
                                    std::thread::sleep(Duration::from_millis(50));
                                    let since = Duration::from_micros(last.load(Ordering::Relaxed));
                                    if start.elapsed().saturating_sub(since) > stall {
                                        stalled.store(true, Ordering::Relaxed);
                                        stop.stop();
                                        break;
                                    }
                                }
                            })
                        };
                        while let Some((source, image)) = video.next_frame() {
                            let capture = Instant::now();
                            last.store(
                                capture.saturating_duration_since(start).as_micros() as u64,
                                Ordering::Relaxed,
                            );
                            // The end of an ffmpeg the watchdog stopped is no frame error.
                            if image.is_err() && stalled.load(Ordering::Relaxed) {
                                break;
                            }
                            delivered |= image.is_ok();
                            slot.put(Captured {
                                index,
                                source,
                                time_s: capture.saturating_duration_since(start).as_secs_f64(),
                                capture,
                                image: image.map_err(|e| e.to_string()),
                            });
                            index += 1;
                        }
                        done.store(true, Ordering::Relaxed);
                        let _ = watchdog.join();
                        if stalled.load(Ordering::Relaxed) {
                            eprintln!(
                                "touchdown: warning: camera {} silent for {:.1} s: ffmpeg stopped",
                                path.display(),
                                stall.as_secs_f64()
                            );
                        }
                    }
                    Err(e) => {
                        slot.put(Captured {
                            index,
                            source: path.display().to_string(),
                            time_s: start.elapsed().as_secs_f64(),
                            capture: Instant::now(),
                            image: Err(e.to_string()),
                        });
                        index += 1;
                    }
                }
                let reopened = state.reopened.load(Ordering::Relaxed);
                if max_reopen.is_some_and(|m| reopened >= m) {
                    break;
                }
                if delivered {
                    wait = REOPEN_FIRST;
                }
                eprintln!(
                    "touchdown: warning: camera {} closed; opening it again in {:.1} s",
                    path.display(),
                    wait.as_secs_f64()
                );
                std::thread::sleep(wait);
                wait = (wait * 2).min(REOPEN_MAX);
                state.reopened.fetch_add(1, Ordering::Relaxed);
            }
        });
    });
}

/// Tells a frame that is byte for byte the one before (a frozen camera, a grabber or ffmpeg
/// repeating its last frame) from a new one; the previous frame's bytes are kept in a reused
/// buffer.
#[derive(Default)]
struct RepeatCheck {
    last: Vec<u8>,
    shape: Option<(usize, usize, u8)>,
}

impl RepeatCheck {
    /// Whether `frame` repeats the previous one; remembers it.
    fn repeats(&mut self, frame: &Pixels) -> bool {
        let (bytes, w, h, kind): (&[u8], usize, usize, u8) = match frame {
            Pixels::Gray(g) => (g.as_slice(), g.width(), g.height(), 0),
            Pixels::Rgb(c) => (c.as_slice().as_flattened(), c.width(), c.height(), 1),
            Pixels::Bayer(g, p) => (g.as_slice(), g.width(), g.height(), 2 + *p as u8),
        };
        let shape = Some((w, h, kind));
        let same = self.shape == shape && self.last.as_slice() == bytes;
        if !same {
            self.last.clear();
            self.last.extend_from_slice(bytes);
            self.shape = shape;
        }
        same
    }
}

/// Writes one JSON line and flushes it (a live consumer sees each frame as it is processed).
fn write_line(out: &mut dyn Write, name: &str, line: &RunRecord) -> Result<(), Error> {
    serde_json::to_writer(&mut *out, line)
        .map_err(|e| Error::io("cannot write", name, e.into()))?;
    out.write_all(b"\n")
        .map_err(|e| Error::io("cannot write", name, e))?;
    out.flush().map_err(|e| Error::io("cannot write", name, e))
}

/// Frame rates outside this range are refused (a period of days, or of nanoseconds, is a typo).
const FPS_RANGE: std::ops::RangeInclusive<f64> = 0.01..=10_000.0;

pub(crate) fn run(a: &RunArgs) -> Result<ExitCode, Error> {
    let side = super::positive("side-m", a.side_m)?;
    let fps = super::positive("fps", a.fps)?;
    if !FPS_RANGE.contains(&fps) {
        return Err(Error::Usage(format!(
            "--fps must be between {} and {}, got {fps}",
            FPS_RANGE.start(),
            FPS_RANGE.end()
        )));
    }
    super::positive("timeout-s", a.timeout_s)?;
    let max_age = match a.max_age_ms {
        Some(ms) => super::positive("max-age-ms", ms)? / 1000.0,
        None => 3.0 / fps,
    };
    let max_age = Duration::try_from_secs_f64(max_age)
        .map_err(|_| Error::Usage(format!("--max-age-ms is too large: {max_age} s")))?;
    let camera_timeout = match a.camera_timeout_s {
        Some(s) => super::positive("camera-timeout-s", s)?,
        None => (10.0 / fps).max(1.0),
    };
    let camera_timeout = Duration::try_from_secs_f64(camera_timeout)
        .map_err(|_| Error::Usage(format!("--camera-timeout-s is too large: {camera_timeout}")))?;
    if a.confirm_after == 0 {
        return Err(Error::Usage("--confirm-after must be at least 1".into()));
    }
    let mut landing = LandingLogic::new(match a.landing {
        LandingRule::Paper000 => LandingPolicy::paper000(),
        LandingRule::Paper003 => {
            LandingPolicy::paper003(super::positive("delta-m", a.options.delta_m)?)
        }
    });
    let mount = mount(a)?;
    // Everything a user can get wrong is checked before the camera thread starts.
    let attitude_track = a.attitude.as_deref().map(AttitudeTrack::read).transpose()?;
    if let Some(dir) = &a.overlay {
        std::fs::create_dir_all(dir).map_err(|e| Error::io("cannot create folder", dir, e))?;
    }
    let family = a.family.build_with(
        side,
        &a.options
            .options_for(a.family, &[PathBuf::from(&a.source)])?,
    )?;
    let start = Instant::now();
    let slot = Arc::new(LatestSlot::<Captured>::default());
    let source_state = Arc::new(SourceState::default());
    let camera = match a.source.strip_prefix("sim:") {
        Some(name) => {
            if a.camera.is_some() {
                return Err(Error::Usage(
                    "a sim: source has its own camera; choose it with --camera-preset, not --camera".into(),
                ));
            }
            let scenario =
                <ScenarioName as clap::ValueEnum>::from_str(name, true).map_err(|_| {
                    Error::Usage(format!(
                        "unknown scenario `{name}` in --source; one of {}",
                        one_of(<ScenarioName as clap::ValueEnum>::value_variants())
                    ))
                })?;
            spawn_sim(
                scenario,
                a,
                a.family,
                side,
                slot.clone(),
                source_state.clone(),
                start,
            )?
        }
        None => {
            let path = a.camera.as_ref().ok_or_else(|| {
                Error::Usage("--camera is required for a file, folder or video source".into())
            })?;
            let camera = read_camera(path)?;
            let format = a.frame_args.format(family.as_ref(), &camera);
            if is_v4l2_device(Path::new(&a.source)) {
                spawn_live(
                    PathBuf::from(&a.source),
                    format,
                    (a.max_reopen, camera_timeout.saturating_mul(2)),
                    slot.clone(),
                    source_state.clone(),
                    start,
                );
            } else {
                spawn_files(a, format, slot.clone(), source_state.clone(), start);
            }
            camera
        }
    };
    let link = match &a.mavlink {
        Some(url) => Some(
            MavlinkLink::open(url, a.sysid, a.compid, start, max_age, a.target_system)
                .map_err(|e| Error::Usage(e.to_string()))?,
        ),
        None => None,
    };
    let mut pipeline = FramePipeline {
        detector: Detector::new(family, camera, DetectorParams::default())?,
        tracker: Some(PoseTracker::new(TrackParams {
            timeout_s: a.timeout_s,
            confirm_after: a.confirm_after,
            on_miss: match a.on_miss {
                OnMiss::Predict => MissPolicy::Predict,
                OnMiss::Inflate => MissPolicy::InflateNoise { k: 100.0 },
            },
            ..TrackParams::default()
        })),
    };
    let (mut out, out_name) = super::open_output(a.output.as_deref())?;
    let mut yaw_offset = YawOffsetFilter::default();
    let mut center_filter = CenterFilter::new();
    let mut repeat = RepeatCheck::default();
    let mut latencies = Vec::new();
    let (mut processed, mut detected, mut queued_count, mut failures) =
        (0usize, 0usize, 0usize, 0usize);
    let (mut repeated, mut unconfirmed, mut stale) = (0usize, 0usize, 0usize);
    let (mut stalled, mut stalls) = (false, 0u64);
    loop {
        let frame = match slot.take_timeout(camera_timeout) {
            Taken::Value(f) => f,
            Taken::Closed => break,
            Taken::TimedOut => {
                if !stalled {
                    stalled = true;
                    stalls += 1;
                    if let Some(l) = &link {
                        l.set_camera_ok(false);
                    }
                    eprintln!(
                        "touchdown: warning: no frame from the camera for {:.1} s{}",
                        camera_timeout.as_secs_f64(),
                        if link.is_some() {
                            "; the heartbeat says MAV_STATE_CRITICAL until frames come again"
                        } else {
                            ""
                        }
                    );
                }
                continue;
            }
        };
        if stalled {
            stalled = false;
            if let Some(l) = &link {
                l.set_camera_ok(true);
            }
            eprintln!("touchdown: the camera delivers frames again");
        }
        processed += 1;
        // A frame identical to the one before is no new evidence: not processed, not sent.
        if frame.image.as_ref().is_ok_and(|img| repeat.repeats(img)) {
            repeated += 1;
            let line = RunRecord {
                detect: DetectRecord::skipped(frame.index, frame.source, None),
                capture_s: frame.time_s,
                latency_ms: frame.capture.elapsed().as_secs_f64() * 1000.0,
                dropped: slot.dropped(),
                phase: landing.phase(),
                center_filtered_px: None,
                attitude: None,
                queued: false,
                not_sent: Some("repeated frame (frozen camera): not new evidence"),
                repeated: true,
            };
            write_line(&mut out, &out_name, &line)?;
            continue;
        }
        let image = frame
            .image
            .as_ref()
            .map(|i| i.view())
            .map_err(|e| e.clone());
        // The vehicle's attitude at this frame, from the replay's file or the autopilot.
        let attitude = match (&attitude_track, &link) {
            (Some(track), _) => track.at(frame.time_s).map(|rpy| ("file", rpy)),
            (None, Some(l)) => l.attitude().map(|rpy| ("mavlink", rpy)),
            (None, None) => None,
        };
        // "Up" in the camera settles the pose's two-fold ambiguities (paper 002).
        pipeline.detector.set_up_hint(
            attitude.map(|(_, (roll, pitch, yaw))| mount.up_in_camera(roll, pitch, yaw)),
        );
        let Processed {
            record,
            result,
            track: estimate,
        } = pipeline.process(frame.index, frame.source, frame.time_s, image);
        // The valid estimate of this frame, and the observation built from it once.
        let estimate = estimate.filter(|t| t.valid);
        if let Some(e) = &record.error {
            failures += 1;
            eprintln!("touchdown: warning: frame {}: {e}", record.frame);
        }
        let detection = result.as_ref().and_then(|r| r.detection.as_ref());
        let observation = estimate.map(|t| TargetObservation {
            pose: t.marker_to_camera,
            position_cov_camera: detection
                .and_then(|d| d.estimate.covariance)
                .map(|c| c.fixed_view::<3, 3>(0, 0).into_owned()),
            side_m: side,
        });
        let track = estimate.filter(|t| t.measurement_accepted);
        // Paper 004: the vision heading of an accepted measurement against the autopilot's
        // drifting yaw; the corrected yaw is what VISION_POSITION_ESTIMATE sends.
        if let (Some((_, rpy)), Some(t)) = (attitude, track) {
            yaw_offset.step(frame.time_s, t.marker_to_camera.body_ned(&mount).yaw, rpy.2);
        }
        let yaw_corrected = attitude
            .zip(yaw_offset.offset())
            .map(|((_, rpy), offset)| wrap_angle(rpy.2 - offset));
        let mut queued = false;
        let mut not_sent = None;
        if detection.is_some() {
            detected += 1;
            match (&link, track.zip(observation)) {
                (None, _) => not_sent = Some("no --mavlink link"),
                (Some(_), None) => not_sent = Some("measurement rejected by the filter"),
                (Some(_), Some((t, _))) if !t.confirmed => {
                    unconfirmed += 1;
                    not_sent = Some("track not confirmed yet (--confirm-after)");
                }
                (Some(_), Some(_)) if frame.capture.elapsed() > max_age => {
                    stale += 1;
                    not_sent = Some("frame older than --max-age-ms");
                }
                (Some(link), Some((t, obs))) => {
                    // Stamped with the capture time in touchdown's clock (PX4 converts it).
                    let usec = link.local_time_usec(frame.capture);
                    let vision = a.vision_position.then(|| {
                        let mut body = t.marker_to_camera.body_ned(&mount);
                        if let Some(yaw) = yaw_corrected {
                            body.yaw = yaw;
                        }
                        vision_position_message(&body, usec)
                    });
                    let messages = match a.autopilot {
                        Autopilot::Ardupilot => Some([
                            Some(landing_target_message(
                                &ardupilot_fields(&obs, &mount),
                                usec,
                            )),
                            vision,
                            None,
                        ]),
                        Autopilot::Px4 => match link.vehicle_state() {
                            None => {
                                not_sent = Some(
                                    "no fresh LOCAL_POSITION_NED and ATTITUDE from the autopilot",
                                );
                                None
                            }
                            Some(vehicle) => {
                                let fields = px4_fields(&obs, &mount, &vehicle);
                                let (p, std, q_target, q_sensor) = target_relative(&obs, &mount);
                                Some([
                                    Some(landing_target_message(&fields, usec)),
                                    Some(target_relative_message(
                                        &p, std, q_target, q_sensor, usec,
                                    )),
                                    vision,
                                ])
                            }
                        },
                    };
                    if let Some(messages) = messages {
                        queued = link.queue(frame.capture, messages);
                        if !queued {
                            not_sent = Some("link down");
                        }
                    }
                }
            }
        }
        if queued {
            queued_count += 1;
        }
        // Paper 001 filters the centre by day only: at night (a family's `light` note) the
        // measured centre as it is, and the filter starts afresh when day comes back.
        let night = result
            .as_ref()
            .is_some_and(|r| r.notes.text("light") == Some("night"));
        let center = if night {
            center_filter = CenterFilter::new();
            detection.map(|d| [d.center_px.x, d.center_px.y])
        } else {
            center_filter
                .step(detection.map(|d| d.center_px), 0.0)
                .map(|c| [c.x, c.y])
        };
        let phase = landing.step(
            frame.time_s,
            estimate.map(|t| {
                let p = t.marker_to_camera.camera_position_m();
                LandingInput {
                    altitude_m: p.z,
                    horizontal_error_m: p.xy().norm(),
                }
            }),
        );
        let attitude = attitude.map(|(source, rpy)| {
            let target = observation.map(|obs| {
                let ned = target_level_ned(&target_in_body(&obs, &mount).0, rpy);
                [ned.x, ned.y, ned.z]
            });
            AttitudeRecord {
                source,
                rpy_deg: [rpy.0.to_degrees(), rpy.1.to_degrees(), rpy.2.to_degrees()],
                target_ned_m: target,
                yaw_offset_deg: yaw_offset.offset().map(f64::to_degrees),
                yaw_corrected_deg: yaw_corrected.map(f64::to_degrees),
            }
        });
        let latency_ms = frame.capture.elapsed().as_secs_f64() * 1000.0;
        latencies.push(latency_ms);
        if let (Some(dir), Ok(pixels)) = (&a.overlay, &frame.image) {
            let converted;
            let image = match pixels {
                Pixels::Gray(g) => g,
                other => {
                    let mut g = GrayImage::default();
                    other.view().gray_into(&mut Vec::new(), &mut g);
                    converted = g;
                    &converted
                }
            };
            let alt = estimate.map_or("-".to_string(), |t| {
                format!("{:.2} m", t.marker_to_camera.camera_position_m().z)
            });
            let status = format!(
                "#{} {:?} alt {alt} lat {latency_ms:.1} ms drop {}{}",
                frame.index,
                phase,
                slot.dropped(),
                if queued { " sent" } else { "" }
            );
            let img = overlay(
                image,
                pipeline.detector.camera(),
                detection,
                estimate.as_ref(),
                side,
                &status,
            );
            let path = dir.join(format!("frame_{:05}.png", frame.index));
            if let Err(e) = crate::image::save_rgb(&path, &img) {
                eprintln!("touchdown: warning: {e}");
            }
        }
        let line = RunRecord {
            detect: record,
            capture_s: frame.time_s,
            latency_ms,
            dropped: slot.dropped(),
            phase,
            center_filtered_px: center,
            attitude,
            queued,
            not_sent,
            repeated: false,
        };
        write_line(&mut out, &out_name, &line)?;
    }
    if let Some(l) = &link {
        l.flush(Duration::from_secs(1));
    }
    latencies.sort_by(f64::total_cmp);
    let pick = |q: f64| {
        latencies
            .get(((latencies.len() as f64 - 1.0) * q).round() as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    let summary = Summary {
        processed,
        dropped: slot.dropped(),
        repeated,
        detected,
        queued: queued_count,
        unconfirmed,
        stale,
        camera_stalls: stalls,
        camera_reopened: source_state.reopened.load(Ordering::Relaxed),
        latency_median_ms: pick(0.5),
        latency_p95_ms: pick(0.95),
        link: link.as_ref().map(|l| l.stats()),
    };
    eprintln!(
        "touchdown run: {}",
        serde_json::to_string(&summary).unwrap_or_default()
    );
    let failure = source_state.failure.lock().ok().and_then(|f| f.clone());
    if let Some(why) = failure {
        return Err(Error::Usage(format!("the camera source failed: {why}")));
    }
    Ok(if failures > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panicking_camera_thread_closes_the_mailbox_and_says_why() {
        let slot = Arc::new(LatestSlot::<Captured>::default());
        let state = Arc::new(SourceState::default());
        let (s, st) = (slot.clone(), state.clone());
        let thread = std::thread::spawn(move || {
            run_source(&s, &st, || {
                let fps = 1e-300;
                // What `--fps 1e-300` did to the old reader: a Duration out of range.
                let _ = Duration::from_secs_f64(1.0 / fps);
            })
        });
        thread.join().expect("the panic is caught");
        assert!(matches!(
            slot.take_timeout(Duration::from_secs(5)),
            Taken::Closed
        ));
        let why = state.failure.lock().unwrap().clone().expect("failure");
        assert!(why.contains("panicked"), "{why}");
    }

    #[test]
    fn repeats_are_byte_for_byte_and_per_shape() {
        let mut check = RepeatCheck::default();
        let a = Pixels::Gray(GrayImage::from_vec(2, 2, vec![1, 2, 3, 4]).unwrap());
        let b = Pixels::Gray(GrayImage::from_vec(2, 2, vec![1, 2, 3, 5]).unwrap());
        let c = Pixels::Gray(GrayImage::from_vec(4, 1, vec![1, 2, 3, 5]).unwrap());
        assert!(!check.repeats(&a));
        assert!(check.repeats(&a));
        assert!(!check.repeats(&b));
        assert!(!check.repeats(&c), "same bytes, another shape");
        assert!(check.repeats(&c));
    }
}
