//! `touchdown run`: the live pipeline. A camera thread delivers frames into a one-slot mailbox
//! (latest frame wins: frames the vision loop has not taken when a newer one arrives are
//! dropped and counted, never queued); the vision loop detects, tracks and sends the target to
//! the autopilot over MAVLink; each processed frame gives one JSON line (the `detect` contract
//! plus capture time, latency and whether a message went out).
//!
//! Sources: `sim:SCENARIO` flies a rendered scenario at its frame rate (frame i exposed at
//! i/fps after the start; a renderer slower than that delivers late, which shows in the
//! latency); image files, folders and videos are played at `--fps`.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

use clap::Args;
use serde::Serialize;

use super::detect::{FramePipeline, Processed};
use super::family::{one_of, FamilyOptionArgs, FrameArgs};
use crate::detector::{Detector, DetectorParams};
use crate::error::Error;
use crate::geometry::{Camera, CameraMount};
use crate::image::{Frame as Pixels, FrameFormat, GrayImage};
use crate::io::frames::{expand_inputs, FrameReader};
use crate::io::latest::LatestSlot;
use crate::io::{read_camera, DetectRecord};
use crate::link::connection::{LinkStats, MavlinkLink};
use crate::link::{
    ardupilot_fields, px4_fields, target_in_body, target_relative, Autopilot, TargetObservation,
};
use crate::markers::Family;
use crate::sim::{CameraPreset, Renderer, Scenario, ScenarioName};
use crate::tracking::attitude::{target_level_ned, AttitudeTrack, YawOffsetFilter};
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
    /// Frame rate: the sim scenario's, or the playback rate of files and videos.
    #[arg(long, default_value_t = 10.0)]
    fps: f64,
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
    /// The marker centre through paper 001's image-plane Kalman filter, pixels.
    center_filtered_px: Option<[f64; 2]>,
    /// With an attitude source and a valid estimate: the level-frame target and the yaw offset.
    #[serde(skip_serializing_if = "Option::is_none")]
    attitude: Option<AttitudeRecord>,
    /// Whether a target message went out for this frame.
    sent: bool,
    /// Why not, when a detection was not sent.
    #[serde(skip_serializing_if = "Option::is_none")]
    not_sent: Option<&'static str>,
}

/// What the vehicle's attitude adds to a frame.
#[derive(Serialize)]
struct AttitudeRecord {
    /// `file` or `mavlink`.
    source: &'static str,
    /// The attitude used, degrees.
    rpy_deg: [f64; 3],
    /// North, east, down metres from the vehicle to the marker.
    target_ned_m: [f64; 3],
    /// Autopilot yaw minus the vision yaw relative to the marker, filtered (paper 004).
    yaw_offset_deg: Option<f64>,
}

/// The summary on stderr at the end.
#[derive(Serialize)]
struct Summary {
    processed: usize,
    dropped: u64,
    detected: usize,
    sent: usize,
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
    let mut out = crate::image::RgbImage::from_fn(image.width(), image.height(), |c, r| {
        let g = image.view().at(c, r);
        [g, g, g]
    });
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
    let scale = (image.width() / 480).clamp(1, 4);
    draw_text(&mut out, (6, 6), status, scale, [255, 255, 255]);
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

fn spawn_sim(
    name: ScenarioName,
    a: &RunArgs,
    family: Family,
    side: f64,
    slot: Arc<LatestSlot<Captured>>,
    start: Instant,
) -> Result<Camera, Error> {
    let camera = a.camera_preset.unwrap_or(name.camera_preset()).camera()?;
    let scenario = Scenario::new(name, camera.clone(), a.frames, a.fps, a.seed)?;
    let marker = family.build(side)?;
    std::thread::spawn(move || {
        let renderer = Renderer::new(scenario.camera.clone(), 2);
        let scene = scenario.scene(marker.as_ref(), 1024);
        for i in 0..scenario.poses.len() {
            let (image, _) = scenario.render_frame(i, &renderer, &scene);
            let capture = start + Duration::from_secs_f64(scenario.time_s(i));
            if let Some(wait) = capture.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
            slot.put(Captured {
                index: i,
                source: format!("sim:{}#{i}", scenario.name.name()),
                time_s: scenario.time_s(i),
                capture,
                image: Ok(Pixels::Gray(image)),
            });
        }
        slot.close();
    });
    Ok(camera)
}

fn spawn_files(a: &RunArgs, format: FrameFormat, slot: Arc<LatestSlot<Captured>>, start: Instant) {
    let items = expand_inputs(&[PathBuf::from(&a.source)]);
    let fps = a.fps;
    std::thread::spawn(move || {
        for frame in FrameReader::from_items(items).with_format(format) {
            let time_s = frame.index as f64 / fps;
            let capture = start + Duration::from_secs_f64(time_s);
            if let Some(wait) = capture.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
            slot.put(Captured {
                index: frame.index,
                source: frame.source,
                time_s,
                capture,
                image: frame.image.map_err(|e| e.to_string()),
            });
        }
        slot.close();
    });
}

pub(crate) fn run(a: &RunArgs) -> Result<ExitCode, Error> {
    let side = super::positive("side-m", a.side_m)?;
    super::positive("fps", a.fps)?;
    super::positive("timeout-s", a.timeout_s)?;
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
    let family = a.family.build_with(side, &a.options.options()?)?;
    let start = Instant::now();
    let slot = Arc::new(LatestSlot::<Captured>::default());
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
            spawn_sim(scenario, a, a.family, side, slot.clone(), start)?
        }
        None => {
            let path = a.camera.as_ref().ok_or_else(|| {
                Error::Usage("--camera is required for a file, folder or video source".into())
            })?;
            let camera = read_camera(path)?;
            spawn_files(a, a.frame_args.format(family.as_ref()), slot.clone(), start);
            camera
        }
    };
    let link = match &a.mavlink {
        Some(url) => Some(
            MavlinkLink::open(url, a.autopilot, a.sysid, a.compid, start)
                .map_err(|e| Error::Usage(e.to_string()))?,
        ),
        None => None,
    };
    let mut pipeline = FramePipeline {
        detector: Detector::new(family, camera, DetectorParams::default())?,
        tracker: Some(PoseTracker::new(TrackParams {
            timeout_s: a.timeout_s,
            on_miss: match a.on_miss {
                OnMiss::Predict => MissPolicy::Predict,
                OnMiss::Inflate => MissPolicy::InflateNoise { k: 100.0 },
            },
            ..TrackParams::default()
        })),
    };
    // Flushed after every line: a live consumer sees each frame as it is processed.
    let (mut out, out_name) = super::open_output(a.output.as_deref())?;
    let mut yaw_offset = YawOffsetFilter::default();
    let mut center_filter = CenterFilter::new();
    let mut latencies = Vec::new();
    let (mut processed, mut detected, mut sent_count, mut failures) =
        (0usize, 0usize, 0usize, 0usize);
    while let Some(frame) = slot.take() {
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
        processed += 1;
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
        let mut sent = false;
        let mut not_sent = None;
        if detection.is_some() {
            detected += 1;
            match (&link, track.zip(observation)) {
                (None, _) => not_sent = Some("no --mavlink link"),
                (Some(_), None) => not_sent = Some("measurement rejected by the filter"),
                (Some(link), Some((t, obs))) => {
                    if a.vision_position {
                        link.send_vision_position(
                            &t.marker_to_camera.body_ned(&mount),
                            link.local_time_usec(frame.capture),
                        );
                    }
                    match a.autopilot {
                        Autopilot::Ardupilot => {
                            let fields = ardupilot_fields(&obs, &mount);
                            sent = link
                                .send_landing_target(&fields, link.local_time_usec(frame.capture));
                            if !sent {
                                not_sent = Some("send failed (link down)");
                            }
                        }
                        Autopilot::Px4 => match (
                            link.vehicle_state(),
                            link.autopilot_time_usec(frame.capture),
                        ) {
                            (None, _) => {
                                not_sent = Some(
                                    "no fresh LOCAL_POSITION_NED and ATTITUDE from the autopilot",
                                )
                            }
                            (_, None) => {
                                not_sent = Some("no TIMESYNC answer from the autopilot yet")
                            }
                            (Some(vehicle), Some(usec)) => {
                                let fields = px4_fields(&obs, &mount, &vehicle);
                                let (p, std, q_target, q_sensor) = target_relative(&obs, &mount);
                                sent = link.send_landing_target(&fields, usec)
                                    & link.send_target_relative(&p, std, q_target, q_sensor, usec);
                                if !sent {
                                    not_sent = Some("send failed (link down)");
                                }
                            }
                        },
                    }
                }
            }
        }
        if sent {
            sent_count += 1;
        }
        let center = center_filter
            .step(detection.map(|d| d.center_px), 0.0)
            .map(|c| [c.x, c.y]);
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
        let attitude = match (attitude, estimate.zip(observation)) {
            (Some((source, rpy)), Some((t, obs))) => {
                let (body, _) = target_in_body(&obs, &mount);
                let ned = target_level_ned(&body, rpy);
                let vision_yaw = t.marker_to_camera.body_ned(&mount).yaw;
                let offset = if t.measurement_accepted {
                    yaw_offset.step(frame.time_s, vision_yaw, rpy.2)
                } else {
                    yaw_offset.offset()
                };
                Some(AttitudeRecord {
                    source,
                    rpy_deg: [rpy.0.to_degrees(), rpy.1.to_degrees(), rpy.2.to_degrees()],
                    target_ned_m: [ned.x, ned.y, ned.z],
                    yaw_offset_deg: offset.map(f64::to_degrees),
                })
            }
            _ => None,
        };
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
                if sent { " sent" } else { "" }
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
            sent,
            not_sent,
        };
        serde_json::to_writer(&mut out, &line)
            .map_err(|e| Error::io("cannot write", &out_name, e.into()))?;
        out.write_all(b"\n")
            .map_err(|e| Error::io("cannot write", &out_name, e))?;
        out.flush()
            .map_err(|e| Error::io("cannot write", &out_name, e))?;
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
        detected,
        sent: sent_count,
        latency_median_ms: pick(0.5),
        latency_p95_ms: pick(0.95),
        link: link.as_ref().map(|l| l.stats()),
    };
    eprintln!(
        "touchdown run: {}",
        serde_json::to_string(&summary).unwrap_or_default()
    );
    Ok(if failures > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
