//! `touchdown run` against a real MAVLink peer: pymavlink (tests/peer/mavlink_peer.py) plays
//! the autopilot over UDP and records what arrives; the fields are checked against the ground
//! truth of the rendered flight, in the ArduPilot and the PX4 encoding, and the same bytes are
//! parsed again with the Rust `mavlink` crate.
//!
//! Needs Python 3 with pymavlink (`.ci/run` installs it; the test tries `pip install pymavlink`
//! itself when it is missing). `TOUCHDOWN_PYTHON` names another interpreter.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

use mavlink::development::MavMessage;
use nalgebra::Vector3;
use serde_json::Value;
use touchdown::geometry::CameraMount;
use touchdown::link::{ned_from_body, target_in_body, TargetObservation};
use touchdown::sim::{CameraPreset, Scenario, ScenarioName};

const FRAMES: usize = 30;

/// The flights run one at a time: each renders in real time, and two at once on a small machine
/// would measure each other's load.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}
const FPS: f64 = 5.0;

fn python() -> String {
    std::env::var("TOUCHDOWN_PYTHON").unwrap_or_else(|_| "python3".into())
}

fn ensure_pymavlink() {
    let has = |py: &str| {
        Command::new(py)
            .args(["-c", "import pymavlink"])
            .status()
            .is_ok_and(|s| s.success())
    };
    let py = python();
    if !has(&py) {
        let _ = Command::new(&py)
            .args(["-m", "pip", "install", "--quiet", "pymavlink"])
            .status();
    }
    assert!(
        has(&py),
        "this test needs pymavlink: `{py} -m pip install pymavlink` (or set TOUCHDOWN_PYTHON)"
    );
}

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port()
}

/// Starts the pymavlink peer on `port` for `duration` seconds (as PX4 with `px4`), writing its
/// record to `out`; returns once it says it is ready.
fn start_peer(port: u16, duration: f64, px4: bool, out: &Path) -> std::process::Child {
    let mut peer = Command::new(python())
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peer/mavlink_peer.py"))
        .args([
            "--port",
            &port.to_string(),
            "--duration",
            &duration.to_string(),
        ])
        .args(["--out", out.to_str().expect("utf8")])
        .args(if px4 { vec!["--px4"] } else { vec![] })
        .stdout(Stdio::piped())
        .spawn()
        .expect("peer starts");
    let mut ready = String::new();
    BufReader::new(peer.stdout.take().expect("stdout"))
        .read_line(&mut ready)
        .expect("peer says ready");
    assert_eq!(ready.trim(), "ready");
    peer
}

/// Waits for the peer to end and reads what it recorded.
fn peer_record(mut peer: std::process::Child, out: &Path) -> Value {
    assert!(peer.wait().expect("peer ends").success());
    serde_json::from_str(&std::fs::read_to_string(out).expect("peer output")).expect("json")
}

/// Runs the peer and `touchdown run`; returns the peer's record and the run's JSON lines.
fn fly(autopilot: &str, dir: &Path) -> (Value, Vec<Value>) {
    let _one = serial();
    ensure_pymavlink();
    let port = free_udp_port();
    let out = dir.join(format!("peer_{autopilot}.json"));
    let duration = FRAMES as f64 / FPS + 3.0;
    let peer = start_peer(port, duration, autopilot == "px4", &out);
    let lines = dir.join(format!("run_{autopilot}.jsonl"));
    let run = Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args(["run", "--family", "square", "--side-m", "1"])
        .args([
            "--source",
            "sim:landing-day",
            "--frames",
            &FRAMES.to_string(),
        ])
        .args(["--fps", &FPS.to_string(), "--autopilot", autopilot])
        .args(["--mavlink", &format!("udpout:127.0.0.1:{port}")])
        .args(if autopilot == "ardupilot" {
            vec!["--vision-position"]
        } else {
            vec![]
        })
        .args(["-o", lines.to_str().expect("utf8")])
        .output()
        .expect("run");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let peer = peer_record(peer, &out);
    let lines = std::fs::read_to_string(&lines)
        .expect("run output")
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect();
    (peer, lines)
}

fn truth_in_body(frame: usize) -> Vector3<f64> {
    let camera = CameraPreset::Global640.camera().expect("camera");
    let scenario =
        Scenario::new(ScenarioName::LandingDay, camera, FRAMES, FPS, 1).expect("scenario");
    let obs = TargetObservation {
        pose: scenario.poses[frame],
        position_cov_camera: None,
        side_m: 1.0,
    };
    target_in_body(&obs, &CameraMount::default()).0
}

fn messages<'a>(peer: &'a Value, name: &str) -> Vec<&'a Value> {
    peer["records"]
        .as_array()
        .expect("records")
        .iter()
        .filter(|r| r["name"] == name)
        .collect()
}

fn f(v: &Value, key: &str) -> f64 {
    v["fields"][key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} in {v}"))
}

/// The raw bytes of a record, parsed by the `mavlink` crate.
fn parse_raw(record: &Value) -> MavMessage {
    let bytes: Vec<u8> = (0..record["raw_hex"].as_str().expect("hex").len() / 2)
        .map(|i| {
            u8::from_str_radix(
                &record["raw_hex"].as_str().expect("hex")[2 * i..2 * i + 2],
                16,
            )
            .expect("hex byte")
        })
        .collect();
    let mut reader = mavlink::peek_reader::PeekReader::new(&bytes[..]);
    mavlink::read_v2_msg::<MavMessage, _>(&mut reader)
        .expect("the mavlink crate parses the bytes")
        .1
}

fn check_heartbeats_and_rate(peer: &Value, lines: &[Value]) {
    let beats = messages(peer, "HEARTBEAT");
    assert!(
        beats.len() >= (FRAMES as f64 / FPS) as usize - 1,
        "{} heartbeats",
        beats.len()
    );
    for b in &beats {
        assert_eq!(b["sysid"], 1);
        assert_eq!(b["compid"], 191);
        assert_eq!(b["fields"]["type"], 18, "MAV_TYPE_ONBOARD_CONTROLLER");
    }
    let sent = lines.iter().filter(|l| l["queued"] == true).count();
    let targets = messages(peer, "LANDING_TARGET");
    assert_eq!(targets.len(), sent, "every message sent arrived");
    // All but the frames that confirm the track (--confirm-after 3 by default).
    assert!(
        sent >= FRAMES * 9 / 10 - 2,
        "{sent} of {FRAMES} frames sent"
    );
    // At the frame rate: the time stamps step by 1/fps.
    let stamps: Vec<f64> = targets.iter().map(|t| f(t, "time_usec")).collect();
    let span_s = (stamps[stamps.len() - 1] - stamps[0]) / 1e6;
    let rate = (stamps.len() - 1) as f64 / span_s;
    assert!((rate - FPS).abs() < 0.5, "LANDING_TARGET at {rate:.2} Hz");
}

#[test]
fn ardupilot_encoding_matches_the_flight_through_pymavlink() {
    let dir = tempfile::tempdir().expect("tmp");
    let (peer, lines) = fly("ardupilot", dir.path());
    check_heartbeats_and_rate(&peer, &lines);
    // VISION_POSITION_ESTIMATE with every target: the vehicle in the marker's NED frame.
    let vision = messages(&peer, "VISION_POSITION_ESTIMATE");
    assert_eq!(vision.len(), messages(&peer, "LANDING_TARGET").len());
    let camera = CameraPreset::Global640.camera().expect("camera");
    let scenario =
        Scenario::new(ScenarioName::LandingDay, camera, FRAMES, FPS, 1).expect("scenario");
    for v in &vision {
        let frame = (f(v, "usec") * FPS / 1e6).round() as usize;
        let b = scenario.poses[frame].body_ned(&CameraMount::default());
        let got = Vector3::new(f(v, "x"), f(v, "y"), f(v, "z"));
        let want = Vector3::new(b.north_m, b.east_m, b.down_m);
        // The vehicle's position in the marker's frame is −Rᵀt: the rotation's error times the
        // range (a few tenths of a degree at 10 m, more on the first, unfiltered frame).
        let range = want.norm();
        assert!(
            (got - want).norm() < 0.05 * range,
            "frame {frame}: {got} vs {want}"
        );
        assert!((f(v, "yaw") - b.yaw).abs() < 0.02 || (f(v, "yaw") - b.yaw).abs() > 6.2);
    }
    // The descent from 10 m to 1.2 m: approach, then hover at paper 000's 1.5 m.
    assert_eq!(lines[0]["phase"], "approach");
    assert_eq!(lines[lines.len() - 1]["phase"], "hover");
    for t in messages(&peer, "LANDING_TARGET") {
        // touchdown's clock: frame i is exposed i/fps after the start.
        let frame = (f(t, "time_usec") * FPS / 1e6).round() as usize;
        assert!((f(t, "time_usec") - frame as f64 * 1e6 / FPS).abs() < 1.0);
        let truth = truth_in_body(frame);
        let got = Vector3::new(f(t, "x"), f(t, "y"), f(t, "z"));
        let range = truth.norm();
        assert!(
            (got - truth).norm() < 0.01 * range + 0.01,
            "frame {frame}: {got} vs {truth}"
        );
        assert_eq!(t["fields"]["frame"], 12, "MAV_FRAME_BODY_FRD");
        assert_eq!(t["fields"]["position_valid"], 1);
        assert!((f(t, "distance") - got.norm()).abs() < 1e-3 * range);
        // ArduPilot's fallback line of sight agrees with x, y, z.
        let los = Vector3::new(-f(t, "angle_y").tan(), f(t, "angle_x").tan(), 1.0).normalize();
        assert!((los - got / got.norm()).norm() < 1e-4);
        assert!((f(t, "size_x") - 2.0 * (0.5 / got.norm()).atan()).abs() < 1e-4);
        match parse_raw(t) {
            MavMessage::LANDING_TARGET(m) => {
                assert_eq!(m.time_usec as f64, f(t, "time_usec"));
                assert!((m.x as f64 - f(t, "x")).abs() < 1e-5);
                assert_eq!(m.position_valid, 1);
            }
            other => panic!("expected LANDING_TARGET, got {other:?}"),
        }
    }
}

#[test]
fn px4_encoding_uses_the_vehicle_state_and_the_autopilot_clock() {
    let dir = tempfile::tempdir().expect("tmp");
    let (peer, lines) = fly("px4", dir.path());
    check_heartbeats_and_rate(&peer, &lines);
    let ned = peer["vehicle_ned"].as_array().expect("ned");
    let rpy = peer["vehicle_rpy"].as_array().expect("rpy");
    let g = |a: &Vec<Value>, i: usize| a[i].as_f64().expect("number");
    let vehicle = Vector3::new(g(ned, 0), g(ned, 1), g(ned, 2));
    let r = ned_from_body(g(rpy, 0), g(rpy, 1), g(rpy, 2));
    // touchdown answered the peer's TIMESYNC requests.
    assert!(!peer["timesync_replies"]
        .as_array()
        .expect("replies")
        .is_empty());
    let targets = messages(&peer, "LANDING_TARGET");
    let converged = targets
        .iter()
        .filter(|t| t["px4_converged"] == true)
        .count();
    assert!(
        converged >= targets.len() / 2,
        "{converged} of {} targets after the peer's time sync converged",
        targets.len()
    );
    for t in &targets {
        assert_eq!(t["fields"]["frame"], 1, "MAV_FRAME_LOCAL_NED");
        // Stamped in touchdown's clock, which PX4 converts into its own (the peer, a Python
        // process playing PX4's conversion, 1000 s ahead of touchdown's clock): after the
        // conversion the stamp is the frame's capture, before its arrival (up to the time
        // sync's error: the peer reads its socket every 20 ms, later when the machine is
        // loaded) and not long before. A stamp already in PX4's clock would be 1000 s ahead.
        let stamp = t["px4_stamp_us"].as_f64().expect("converted stamp");
        let arrival = t["recv_peer_us"].as_f64().expect("arrival");
        assert!(
            stamp <= arrival + 60_000.0 && arrival - stamp < 1_500_000.0,
            "converted stamp {stamp} vs arrival {arrival}"
        );
        let frame = (f(t, "time_usec") * FPS / 1e6).round() as usize;
        assert!((f(t, "time_usec") - frame as f64 * 1e6 / FPS).abs() < 1.0);
        let expected = vehicle + r * truth_in_body(frame);
        let got = Vector3::new(f(t, "x"), f(t, "y"), f(t, "z"));
        let range = truth_in_body(frame).norm();
        assert!(
            (got - expected).norm() < 0.01 * range + 0.01,
            "frame {frame}: {got} vs {expected}"
        );
    }
    // TARGET_RELATIVE (id 511) is not in pymavlink's dialects: the Rust crate parses it.
    let relative = messages(&peer, "UNKNOWN_511");
    assert_eq!(relative.len(), targets.len());
    for rec in relative {
        match parse_raw(rec) {
            MavMessage::TARGET_RELATIVE(m) => {
                assert!(m.z > 0.5 && m.pos_std.iter().all(|s| s.is_finite() && *s >= 0.0));
                let n: f32 = m.q_sensor.iter().map(|v| v * v).sum();
                assert!((n - 1.0).abs() < 1e-4);
            }
            other => panic!("expected TARGET_RELATIVE, got {other:?}"),
        }
    }
}

#[test]
fn run_rejects_bad_links_sources_and_mounts() {
    let bin = env!("CARGO_BIN_EXE_touchdown");
    for args in [
        vec!["--source", "sim:landing-day", "--mavlink", "udp:1.2.3.4"],
        vec!["--source", "sim:moon-landing"],
        vec!["--source", "sim:landing-day", "--camera-offset-m", "1,2"],
        vec!["--source", "frames/"],
        // A frame period of 1e300 s once made the camera thread panic (and the run hang).
        vec!["--source", "sim:landing-day", "--fps", "1e-300"],
        vec!["--source", "sim:landing-day", "--max-age-ms", "0"],
        vec!["--source", "sim:landing-day", "--confirm-after", "0"],
        vec!["--source", "sim:landing-day", "--camera-timeout-s", "nan"],
        vec!["--source", "sim:landing-day", "--max-age-ms", "1e300"],
    ] {
        let out = Command::new(bin)
            .args([
                "run", "--family", "square", "--side-m", "1", "--frames", "2",
            ])
            .args(&args)
            .output()
            .expect("run");
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(!out.stderr.is_empty());
    }
}

#[test]
fn hostile_bytes_on_the_link_neither_crash_nor_stall_nor_fake_a_state() {
    use mavlink::development::{ATTITUDE_DATA, LOCAL_POSITION_NED_DATA};
    use mavlink::MavHeader;
    let _one = serial();
    let dir = tempfile::tempdir().expect("tmp");
    let port = free_udp_port();
    let lines = dir.path().join("run.jsonl");
    let mut child = Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args(["run", "--family", "square", "--side-m", "1"])
        .args([
            "--source",
            "sim:landing-day",
            "--frames",
            "15",
            "--fps",
            "5",
        ])
        .args([
            "--mavlink",
            &format!("udpin:127.0.0.1:{port}"),
            "--autopilot",
            "px4",
        ])
        .args(["-o", lines.to_str().expect("utf8")])
        .stderr(Stdio::piped())
        .spawn()
        .expect("run starts");
    // Well-formed packets with poisoned values: NaN attitude, infinite position.
    let header = MavHeader {
        system_id: 1,
        component_id: 1,
        sequence: 0,
    };
    let mut poisoned = Vec::new();
    for msg in [
        MavMessage::ATTITUDE(ATTITUDE_DATA {
            roll: f32::NAN,
            ..ATTITUDE_DATA::DEFAULT
        }),
        MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            x: f32::INFINITY,
            ..LOCAL_POSITION_NED_DATA::DEFAULT
        }),
    ] {
        let mut buf = Vec::new();
        mavlink::write_v2_msg(&mut buf, header, &msg).expect("encode");
        poisoned.push(buf);
    }
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
    let mut rng = touchdown::random::SplitMix64::new(7);
    let until = std::time::Instant::now() + std::time::Duration::from_millis(3500);
    let mut sent = 0;
    while std::time::Instant::now() < until {
        let len = rng.below(300);
        let mut bytes: Vec<u8> = (0..len).map(|_| rng.below(256) as u8).collect();
        match sent % 4 {
            // A MAVLink 2 start byte and a plausible length, then garbage or a cut packet.
            0 if !bytes.is_empty() => bytes[0] = 0xFD,
            1 => bytes = poisoned[sent % 2].clone(),
            2 => bytes = poisoned[0][..poisoned[0].len() / 2].to_vec(),
            _ => {}
        }
        let _ = sock.send_to(&bytes, ("127.0.0.1", port));
        sent += 1;
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    let status = child.wait().expect("run ends");
    assert!(status.success(), "run failed under hostile input");
    let text = std::fs::read_to_string(&lines).expect("lines");
    let records: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    assert!(
        records.len() >= 12,
        "the vision loop kept going: {} lines",
        records.len()
    );
    for r in &records {
        // No valid vehicle state ever arrived, so nothing may be sent.
        assert_eq!(r["queued"], false);
        if r["detected"] == true {
            let why = r["not_sent"].as_str().expect("reason");
            assert!(
                why.contains("LOCAL_POSITION_NED") || why.contains("not confirmed"),
                "{why}"
            );
        }
    }
    assert!(sent > 1000);
}

#[test]
fn run_without_a_link_writes_lines_and_an_overlay_per_frame() {
    let _one = serial();
    let dir = tempfile::tempdir().expect("tmp");
    let overlay = dir.path().join("overlay");
    let out = Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args([
            "run", "--family", "square", "--side-m", "1", "--frames", "8", "--fps", "8",
        ])
        .args(["--source", "sim:landing-day", "--landing", "paper003"])
        .args(["--overlay", overlay.to_str().expect("utf8")])
        .output()
        .expect("run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    let frames: Vec<u64> = lines
        .iter()
        .map(|l| l["frame"].as_u64().expect("frame"))
        .collect();
    assert!(
        frames.windows(2).all(|w| w[0] < w[1]),
        "in order, none twice: {frames:?}"
    );
    assert_eq!(
        lines.len() as u64 + lines[lines.len() - 1]["dropped"].as_u64().expect("n"),
        8
    );
    for l in &lines {
        assert_eq!(l["queued"], false);
        if l["detected"] == true {
            assert_eq!(l["not_sent"], "no --mavlink link");
            assert!(l["center_filtered_px"].is_array());
        }
        assert!(l["latency_ms"].as_f64().expect("latency") >= 0.0);
    }
    // 10 m → 1.2 m: paper 003's phases from approach (above 8 m) to descend (below 3 m).
    assert_eq!(lines[0]["phase"], "approach");
    assert_eq!(lines[lines.len() - 1]["phase"], "descend");
    let pngs = std::fs::read_dir(&overlay).expect("overlay").count();
    assert_eq!(pngs, lines.len());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("latency_median_ms"), "{stderr}");
}

#[test]
fn run_on_a_folder_reports_a_corrupt_frame_and_goes_on() {
    use touchdown::image::save_gray;
    let _one = serial();
    let dir = tempfile::tempdir().expect("tmp");
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).expect("dir");
    let camera = CameraPreset::Global640.camera().expect("camera");
    let scenario =
        Scenario::new(ScenarioName::LandingDay, camera.clone(), 4, 10.0, 2).expect("scenario");
    let family = touchdown::markers::Family::Square
        .build(1.0)
        .expect("family");
    let scene = scenario.scene(family.as_ref(), 512);
    let renderer = touchdown::sim::Renderer::new(camera.clone(), 1);
    for i in 0..4 {
        let (img, _) = scenario.render_frame(i, &renderer, &scene);
        save_gray(&frames.join(format!("f{i}.png")), &img).expect("png");
    }
    std::fs::write(frames.join("f2.png"), b"\x89PNG broken").expect("corrupt");
    let cam_yaml = dir.path().join("cam.yaml");
    touchdown::io::write_camera(&cam_yaml, &camera, "test").expect("yaml");
    let out = Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args(["run", "--family", "square", "--side-m", "1", "--fps", "20"])
        .args(["--camera", cam_yaml.to_str().expect("utf8")])
        .args(["--source", frames.to_str().expect("utf8")])
        .output()
        .expect("run");
    // Status 1: a frame failed; the others were processed.
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    assert_eq!(lines.len(), 4);
    assert!(lines[2]["error"]
        .as_str()
        .is_some_and(|e| e.contains("f2.png")));
    assert_eq!(lines.iter().filter(|l| l["detected"] == true).count(), 3);
    assert!(String::from_utf8_lossy(&out.stderr).contains("frame 2"));
}

#[test]
fn vision_position_estimate_carries_the_drift_corrected_yaw_of_a_tethered_hover() {
    // Paper 004 through the link: the `dots` sheet under a tethered hover whose autopilot yaw
    // (attitude.csv, written by `sim`) drifts 1°/min plus a random walk. What ArduPilot gets
    // as VISION_POSITION_ESTIMATE's yaw is the run's corrected yaw (the gyro's less the
    // vision-filtered offset): close to the truth, where the gyro's has drifted away.
    use touchdown::geometry::MarkerToCamera;
    let _one = serial();
    ensure_pymavlink();
    let exe = env!("CARGO_BIN_EXE_touchdown");
    let dir = tempfile::tempdir().expect("tmp");
    let flight = dir.path().join("flight");
    // 4 minutes at one frame every 4 s.
    let sim = Command::new(exe)
        .args(["sim", "--scenario", "tethered-hover", "--family", "dots"])
        .args([
            "--camera-preset",
            "phantom720",
            "--frames",
            "60",
            "--fps",
            "0.25",
        ])
        .args(["--supersample", "1", "--seed", "5", "-o"])
        .arg(&flight)
        .output()
        .expect("sim");
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    let port = free_udp_port();
    let out = dir.path().join("peer.json");
    let peer = start_peer(port, 12.0, false, &out);
    let run = Command::new(exe)
        .args([
            "run", "--family", "dots", "--side-m", "0.21", "--fps", "0.25",
        ])
        .args([
            "--pace",
            "every-frame",
            "--autopilot",
            "ardupilot",
            "--vision-position",
        ])
        // Frames 4 s apart, beyond the tracker's timeout: each accepted one confirms.
        .args(["--confirm-after", "1"])
        .args(["--mavlink", &format!("udpout:127.0.0.1:{port}")])
        .arg("--source")
        .arg(&flight)
        .arg("--camera")
        .arg(flight.join("camera.yaml"))
        .arg("--attitude")
        .arg(flight.join("attitude.csv"))
        .output()
        .expect("run");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let peer = peer_record(peer, &out);
    let gt: Vec<Value> = std::fs::read_to_string(flight.join("gt.jsonl"))
        .expect("gt")
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    let v3 = |v: &Value| {
        let a: Vec<f64> = (0..3).map(|k| v[k].as_f64().expect("number")).collect();
        Vector3::new(a[0], a[1], a[2])
    };
    let wrap = |a: f64| {
        (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    };
    // Per queued frame: its corrected yaw, the gyro's and the truth, radians.
    let mount = CameraMount::default();
    let queued: Vec<(f64, f64, f64)> = String::from_utf8_lossy(&run.stdout)
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).expect("json line"))
        .filter(|l| l["queued"] == true)
        .map(|l| {
            let i = l["frame"].as_u64().expect("frame") as usize;
            let truth = MarkerToCamera::from_rvec_tvec(&v3(&gt[i]["rvec"]), &v3(&gt[i]["tvec"]))
                .body_ned(&mount)
                .yaw;
            let a = &l["attitude"];
            let corrected = a["yaw_corrected_deg"].as_f64().expect("corrected yaw");
            let gyro = a["rpy_deg"][2].as_f64().expect("gyro yaw");
            (corrected.to_radians(), gyro.to_radians(), truth)
        })
        .collect();
    assert!(queued.len() >= 50, "{} of 60 frames queued", queued.len());
    let vision = messages(&peer, "VISION_POSITION_ESTIMATE");
    assert!(!vision.is_empty());
    let (mut corrected_worst, mut gyro_last) = (0.0f64, 0.0f64);
    for v in &vision {
        let yaw = f(v, "yaw");
        // A float on the wire: the frame whose corrected yaw it is.
        let &(_, gyro, truth) = queued
            .iter()
            .find(|(c, _, _)| wrap(c - yaw).abs() < 1e-5)
            .unwrap_or_else(|| panic!("yaw {yaw} is no frame's corrected yaw"));
        corrected_worst = corrected_worst.max(wrap(yaw - truth).abs());
        gyro_last = wrap(gyro - truth);
    }
    eprintln!(
        "{} VISION_POSITION_ESTIMATE: yaw within {:.3}° of the truth; the gyro's {:.2}° off at \
         the last",
        vision.len(),
        corrected_worst.to_degrees(),
        gyro_last.to_degrees()
    );
    assert!(corrected_worst.to_degrees() <= 1.0);
    assert!(gyro_last.abs().to_degrees() >= 2.0, "the gyro drifts");
}
