//! Times `Detector::detect` on the benchmarks' rendered frame, to compare two builds run one
//! after the other on a noisy machine: `cargo run --release --example detect_timing --
//! [square|concentric|helipad] [640|1280] [runs]` prints the median and 10th percentile.

#[path = "../benches/common/mod.rs"]
mod common;

use std::time::Instant;
use touchdown::detector::{Detector, DetectorParams};
use touchdown::markers::Family;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let family = match args.get(1).map(String::as_str).unwrap_or("helipad") {
        "square" => Family::Square,
        "concentric" => Family::Concentric,
        "helipad" => Family::Helipad,
        other => return Err(format!("unknown family {other:?}").into()),
    };
    let width: usize = args.get(2).map_or(Ok(1280), |s| s.parse())?;
    let runs: usize = args.get(3).map_or(Ok(300), |s| s.parse())?;
    if runs == 0 {
        return Err("runs must be at least 1".into());
    }
    let camera = common::camera(width);
    let frame = common::family_frame(family, &camera);
    let mut detector = Detector::new(family.build(1.0)?, camera, DetectorParams::default())?;
    let mut times = Vec::with_capacity(runs);
    for _ in 0..runs {
        let start = Instant::now();
        std::hint::black_box(detector.detect(&frame.view())?);
        times.push(start.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "{} {}x{}: median {:.3} ms, p10 {:.3} ms over {runs} runs",
        family.name(),
        frame.width(),
        frame.height(),
        times[runs / 2],
        times[runs / 10]
    );
    Ok(())
}
