//! The fuzz targets' bodies (`touchdown::fuzzing`, issue 31) on every seed in `fuzz/seeds/`
//! and every input a campaign once crashed or hung on, kept in `fuzz/regressions/<target>/`:
//! a crash fixed stays fixed, and the harnesses the campaigns run are tested code. The seeds
//! are also checked to reach deep (a frame seed detects its marker, the MAVLink seeds give
//! the link its messages, the chessboard seeds their corners), so that a campaign starts from
//! inputs that exercise the checks after the detection.

use std::path::{Path, PathBuf};

use touchdown::fuzzing;

type Target = fn(&[u8]) -> usize;

const TARGETS: [(&str, Target); 8] = [
    ("camera_file", fuzzing::camera_file),
    ("attitude_csv", fuzzing::attitude_csv),
    ("pnm_stream", fuzzing::pnm_stream),
    ("eval_files", fuzzing::eval_files),
    ("frame_file", fuzzing::frame_file),
    ("frame_pixels", fuzzing::frame_pixels),
    ("mavlink_bytes", fuzzing::mavlink_bytes),
    ("chessboard", fuzzing::chessboard),
];

fn files(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries
        .map(|e| e.expect("a readable entry").path())
        .filter(|p| p.is_file() && p.file_name().is_none_or(|n| n != "README.md"))
        .collect();
    files.sort();
    files
}

fn fuzz_dir(part: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz")
        .join(part)
}

/// Runs `target` on each file of `fuzz/<part>/<name>/`, returning (file, result, seconds).
fn run_timed(part: &str, name: &str, target: Target) -> Vec<(String, usize, f64)> {
    files(&fuzz_dir(part).join(name))
        .into_iter()
        .map(|path| {
            let bytes = std::fs::read(&path).expect("a readable input");
            let file = path.file_name().unwrap().to_string_lossy().into_owned();
            let start = std::time::Instant::now();
            let result = target(&bytes);
            (file, result, start.elapsed().as_secs_f64())
        })
        .collect()
}

/// [`run_timed`] without the times.
fn run(part: &str, name: &str, target: Target) -> Vec<(String, usize)> {
    run_timed(part, name, target)
        .into_iter()
        .map(|(file, result, _)| (file, result))
        .collect()
}

#[test]
fn every_seed_runs_and_each_target_has_seeds() {
    for (name, target) in TARGETS {
        let results = run("seeds", name, target);
        assert!(!results.is_empty(), "no seeds in fuzz/seeds/{name}");
    }
}

#[test]
fn the_frame_seeds_detect_their_markers() {
    for name in ["frame_file", "frame_pixels"] {
        let target = TARGETS.iter().find(|t| t.0 == name).unwrap().1;
        let results = run("seeds", name, target);
        // Every family has a seed, and each is detected (frame_pixels' seeds are two frames).
        assert!(results.len() >= 8, "{name}: {results:?}");
        for (file, detections) in &results {
            // JPEG's loss can cost the smallest patterns their detection; PNG and PGM keep it.
            eprintln!("{name}/{file}: {detections}");
            if !file.ends_with(".jpg") {
                assert!(*detections >= 1, "{name}/{file} detects nothing");
            }
        }
    }
}

#[test]
fn the_mavlink_and_chessboard_seeds_reach_the_state_and_the_corners() {
    for (file, taken) in run("seeds", "mavlink_bytes", fuzzing::mavlink_bytes) {
        if file == "target_system.bin" {
            assert_eq!(taken, 0, "another system's heartbeat pins no peer");
        } else {
            assert!(taken >= 5, "{file}: {taken} messages");
        }
    }
    for (file, corners) in run("seeds", "chessboard", fuzzing::chessboard) {
        assert_eq!(corners, 54, "{file}: the 9×6 board's corners");
    }
}

#[test]
fn every_saved_crash_is_fixed() {
    // fuzz/regressions/<target>/: the inputs campaigns crashed or hung on, each fixed (the
    // times are printed, not asserted: a hang is judged on the fuzz build by `fuzz/run.sh`).
    for (name, target) in TARGETS {
        for (file, _, seconds) in run_timed("regressions", name, target) {
            eprintln!("fuzz/regressions/{name}/{file}: passes in {seconds:.3} s");
        }
    }
}
