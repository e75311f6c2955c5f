//! `touchdown run` on a live camera played by a fake ffmpeg (tests/peer/fake_ffmpeg.sh, through
//! `TOUCHDOWN_FFMPEG`): a rendered flight written as PGM frames and piped at 30 fps, with a
//! repeat mode (a frozen camera) and a stall (a camera that falls silent, then closes). What is
//! checked: frames read as fast as they come and stamped on arrival (not paced at --fps), a
//! repeated frame never sent, a silent camera reported with the heartbeat's state, a closed
//! camera opened again, a stalled one stopped and opened again. Needs bash, awk, seq and sleep (any Linux or macOS machine).

use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use mavlink::development::{MavMessage, MavState};
use serde_json::Value;

/// Renders `frames` frames of the day landing for the square and writes them as binary PGM
/// (the fake camera's frames) and the camera file; returns the camera file.
fn render(dir: &Path, frames: usize) -> PathBuf {
    let flight = dir.join("flight");
    let out = Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args(["sim", "--family", "square", "--scenario", "landing-day"])
        .args(["--frames", &frames.to_string(), "-o"])
        .arg(&flight)
        .output()
        .expect("sim runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let pgm = dir.join("pgm");
    std::fs::create_dir_all(&pgm).expect("folder");
    for i in 0..frames {
        let png = flight.join(format!("frame_{i:05}.png"));
        let img = touchdown::image::load_gray(&png).expect("frame");
        let mut bytes = format!("P5\n{} {}\n255\n", img.width(), img.height()).into_bytes();
        bytes.extend_from_slice(img.as_slice());
        std::fs::write(pgm.join(format!("{i:05}.pgm")), bytes).expect("pgm");
    }
    flight.join("camera.yaml")
}

fn fake_ffmpeg() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peer/fake_ffmpeg.sh")
}

/// `touchdown run` on the fake camera /dev/video0 with `env` for the fake and `args`.
fn run_live(dir: &Path, camera: &Path, env: &[(&str, &str)], args: &[&str]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_touchdown"));
    cmd.args(["run", "--family", "square", "--side-m", "1"])
        .args(["--source", "/dev/video0", "--camera"])
        .arg(camera)
        .args(args)
        .env("TOUCHDOWN_FFMPEG", fake_ffmpeg())
        .env("FAKE_FRAMES", dir.join("pgm"));
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("run")
}

fn lines(out: &Output) -> Vec<Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect()
}

/// The JSON summary `touchdown run` writes on stderr.
fn summary(out: &Output) -> Value {
    let err = String::from_utf8_lossy(&out.stderr);
    let line = err
        .lines()
        .find_map(|l| l.strip_prefix("touchdown run: "))
        .unwrap_or_else(|| panic!("no summary in {err}"));
    serde_json::from_str(line).expect("summary json")
}

#[test]
fn a_live_camera_is_read_as_it_delivers_and_stamped_on_arrival() {
    let dir = tempfile::tempdir().expect("tmp");
    let camera = render(dir.path(), 30);
    // 30 frames at 30 fps; --fps stays at its default 10, which must not pace a camera.
    let t = Instant::now();
    let out = run_live(
        dir.path(),
        &camera,
        &[("FAKE_FPS", "30")],
        &["--max-reopen", "0"],
    );
    let wall = t.elapsed().as_secs_f64();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = lines(&out);
    let s = summary(&out);
    assert_eq!(
        lines.len() as u64 + s["dropped"].as_u64().expect("dropped"),
        30,
        "every frame processed or counted as dropped: {s}"
    );
    let last = &lines[lines.len() - 1];
    let (index, capture) = (
        last["frame"].as_u64().expect("frame") as f64,
        last["capture_s"].as_f64().expect("capture"),
    );
    // Paced at --fps, frame 29 would be stamped 2.9 s and delivered then; read as it comes, it
    // arrives about 1 s after the start (30 frames at 30 fps).
    assert!(
        capture < 0.75 * index / 10.0,
        "frame {index} stamped {capture} s (paced at 10 fps it would be {} s)",
        index / 10.0
    );
    assert!(
        capture <= wall,
        "stamped {capture} s, the run took {wall} s"
    );
    let stamps: Vec<f64> = lines
        .iter()
        .map(|l| l["capture_s"].as_f64().unwrap())
        .collect();
    assert!(stamps.windows(2).all(|w| w[0] < w[1]), "{stamps:?}");
    for l in &lines {
        // Capture to the end of processing: a frame is never seconds old.
        assert!(l["latency_ms"].as_f64().expect("latency") < 500.0, "{l}");
    }
    assert!(lines.iter().filter(|l| l["detected"] == true).count() >= lines.len() / 2);
}

#[test]
fn a_repeated_frame_is_never_sent() {
    let dir = tempfile::tempdir().expect("tmp");
    let camera = render(dir.path(), 12);
    // A UDP "autopilot" that takes whatever comes (nobody needs to read it for the sends).
    let peer = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let url = format!(
        "udpout:127.0.0.1:{}",
        peer.local_addr().expect("addr").port()
    );
    // Each frame three times in a row, as a grabber repeating its last frame delivers it.
    let out = run_live(
        dir.path(),
        &camera,
        &[("FAKE_FPS", "20"), ("FAKE_REPEAT", "3")],
        &[
            "--max-reopen",
            "0",
            "--mavlink",
            &url,
            "--confirm-after",
            "1",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = lines(&out);
    let repeated: Vec<&Value> = lines.iter().filter(|l| l["repeated"] == true).collect();
    assert!(
        repeated.len() >= 12,
        "{} of {} lines repeated",
        repeated.len(),
        lines.len()
    );
    for l in &repeated {
        assert_eq!(l["queued"], false, "{l}");
        assert_eq!(l["detected"], false, "{l}");
    }
    // The new frames were detected and sent.
    let queued = lines.iter().filter(|l| l["queued"] == true).count();
    assert!(queued >= 8, "{queued} frames queued");
    assert_eq!(
        summary(&out)["repeated"].as_u64(),
        Some(repeated.len() as u64)
    );
}

#[test]
fn a_silent_camera_is_reported_and_a_closed_one_opened_again() {
    let dir = tempfile::tempdir().expect("tmp");
    let camera = render(dir.path(), 5);
    let peer = UdpSocket::bind("127.0.0.1:0").expect("bind");
    peer.set_read_timeout(Some(Duration::from_millis(200)))
        .expect("timeout");
    let url = format!(
        "udpout:127.0.0.1:{}",
        peer.local_addr().expect("addr").port()
    );
    // The peer listens to the heartbeats while the run goes on.
    let listener = std::thread::spawn(move || {
        let mut states = Vec::new();
        let mut buf = [0u8; 512];
        let deadline = Instant::now() + Duration::from_secs(20);
        while Instant::now() < deadline {
            let Ok(n) = peer.recv(&mut buf) else {
                continue;
            };
            let mut reader = mavlink::peek_reader::PeekReader::new(&buf[..n]);
            if let Ok((_, MavMessage::HEARTBEAT(h))) =
                mavlink::read_v2_msg::<MavMessage, _>(&mut reader)
            {
                states.push(h.system_status);
            }
        }
        states
    });
    // Five frames, 2.5 s of silence, the camera closes; opened again once, the same again.
    let out = run_live(
        dir.path(),
        &camera,
        &[("FAKE_FPS", "20"), ("FAKE_STALL_S", "2.5")],
        &[
            "--max-reopen",
            "1",
            "--mavlink",
            &url,
            "--camera-timeout-s",
            "1",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(&out);
    assert_eq!(s["camera_reopened"], 1, "{s}");
    assert!(s["camera_stalls"].as_u64().expect("stalls") >= 2, "{s}");
    let lines = lines(&out);
    assert_eq!(
        lines.len() as u64 + s["dropped"].as_u64().expect("dropped"),
        10,
        "{s}"
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no frame from the camera"), "{err}");
    assert!(err.contains("opening it again"), "{err}");
    let states = listener.join().expect("listener");
    assert!(
        states.contains(&MavState::MAV_STATE_ACTIVE)
            && states.contains(&MavState::MAV_STATE_CRITICAL),
        "heartbeat states {states:?}"
    );
}

#[test]
fn a_camera_that_stays_silent_is_stopped_and_opened_again() {
    let dir = tempfile::tempdir().expect("tmp");
    let camera = render(dir.path(), 5);
    // Five frames, then an ffmpeg that stays alive and silent for 30 s (a stalled grabber):
    // stopped after twice --camera-timeout-s, opened again once, stopped again.
    let t = Instant::now();
    let out = run_live(
        dir.path(),
        &camera,
        &[("FAKE_FPS", "20"), ("FAKE_STALL_S", "30")],
        &["--max-reopen", "1", "--camera-timeout-s", "0.5"],
    );
    let wall = t.elapsed();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(wall < Duration::from_secs(20), "the run took {wall:?}");
    let s = summary(&out);
    assert_eq!(s["camera_reopened"], 1, "{s}");
    let lines = lines(&out);
    assert_eq!(
        lines.len() as u64 + s["dropped"].as_u64().expect("dropped"),
        10,
        "{s}"
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("ffmpeg stopped"), "{err}");
}
