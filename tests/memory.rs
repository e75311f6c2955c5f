//! Memory stays flat over a long run: frames are streamed, nothing accumulates per frame.
//! Its own test binary, because the measure (peak RSS of all children) spans the process.

use std::path::Path;
use std::process::{Command, Stdio};

use touchdown::geometry::Camera;
use touchdown::image::{save_gray, GrayImage};
use touchdown::io::write_camera;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Peak resident memory of all waited-for children, kilobytes (Linux).
fn children_max_rss_kb() -> i64 {
    let mut usage = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: getrusage writes a complete rusage into the pointer it is given.
    let rc = unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, usage.as_mut_ptr()) };
    assert_eq!(rc, 0);
    // SAFETY: initialised by the successful call above.
    unsafe { usage.assume_init() }.ru_maxrss
}

#[test]
fn memory_stays_flat_over_10000_frames() {
    let dir = tempfile::tempdir().unwrap();
    let cam = dir.path().join("cam.yaml");
    write_camera(&cam, &Camera::from_hfov(64, 48, 60.0).unwrap(), "test").unwrap();
    let img = dir.path().join("x.png");
    save_gray(&img, &GrayImage::filled(64, 48, 90)).unwrap();
    let run = |n: usize| {
        let mut args: Vec<String> = [
            "detect",
            "--family",
            "square",
            "--side-m",
            "1",
            "--camera",
            s(&cam),
            "--track",
        ]
        .map(String::from)
        .to_vec();
        args.extend(std::iter::repeat_n(s(&img).to_owned(), n));
        let out = Command::new(env!("CARGO_BIN_EXE_touchdown"))
            .args(&args)
            .stdout(Stdio::null())
            .output()
            .unwrap();
        assert!(out.status.success());
        children_max_rss_kb()
    };
    let small = run(100);
    let big = run(10_000);
    // getrusage reports the maximum over all children: it grows only if the long run peaked
    // higher. The 10 000 paths themselves take about 1.5 MB; a leak of 1 kB per frame would
    // add 10 MB.
    eprintln!("peak RSS: {small} kB after 100 frames, {big} kB after 10000");
    assert!(
        big - small < 8 * 1024,
        "peak RSS {small} kB for 100 frames, {big} kB for 10000"
    );
}
