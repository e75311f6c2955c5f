//! Each stage of the `concentric` family's detection on the benchmarks' rendered frame, median
//! of many runs: `cargo run --release --example concentric_stages -- [640|1280] [runs]`.
//! The whole frame's search at full resolution is timed piece by piece (blur, Canny, junctions,
//! contours, then the ellipse fits as the rest of `find_ellipses`); candidates (the coarse
//! search first, `ConcentricParams::coarse_first`), keypoints and pose come from the
//! detector's own stage timings.

#[path = "../benches/common/mod.rs"]
mod common;

use std::time::Instant;
use touchdown::detector::{Detector, DetectorParams};
use touchdown::imgproc::canny::{blur5, canny, split_junctions_of};
use touchdown::markers::concentric::{find_ellipses, ConcentricParams};
use touchdown::markers::{Family, Scratch};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let width: usize = args.get(1).map_or(Ok(640), |s| s.parse())?;
    let runs: usize = args.get(2).map_or(Ok(300), |s| s.parse())?;
    if runs == 0 {
        return Err("runs must be at least 1".into());
    }
    let camera = common::camera(width);
    let frame = common::family_frame(Family::Concentric, &camera);
    let params = ConcentricParams::default();
    let mut s = Scratch::default();
    let mut t: [Vec<f64>; 5] = Default::default();
    for _ in 0..runs {
        let a = Instant::now();
        blur5(&frame.view(), &mut s.blur_tmp, &mut s.blurred);
        let b = Instant::now();
        canny(
            &s.blurred.view(),
            &params.canny,
            &mut s.canny,
            &mut s.binary,
        );
        let c = Instant::now();
        split_junctions_of(&mut s.binary, s.canny.edge_pixels(), &mut s.junctions);
        let d = Instant::now();
        s.contours
            .find_listed(&s.binary.view(), s.canny.edge_pixels_in_raster_order());
        let e = Instant::now();
        find_ellipses(&frame.view(), &params, &mut s);
        let f = Instant::now();
        for (k, (x, y)) in [(a, b), (b, c), (c, d), (d, e), (e, f)].iter().enumerate() {
            t[k].push((*y - *x).as_secs_f64() * 1e3);
        }
    }
    let [blur, edges, junctions, contours, candidates] = t.map(median);
    let mut detector = Detector::new(
        Family::Concentric.build(1.0)?,
        camera,
        DetectorParams::default(),
    )?;
    let mut st: [Vec<f64>; 4] = Default::default();
    for _ in 0..runs {
        let tm = detector.detect(&frame.view())?.timings;
        for (k, v) in [tm.candidates_ms, tm.keypoints_ms, tm.pose_ms, tm.total_ms]
            .into_iter()
            .enumerate()
        {
            st[k].push(v);
        }
    }
    let [candidates_ms, keypoints, pose, total] = st.map(median);
    let fits = candidates - blur - edges - junctions - contours;
    println!(
        "concentric {}x{}, medians of {runs} runs; the whole frame's search at full resolution:",
        frame.width(),
        frame.height()
    );
    for (name, ms) in [
        ("blur", blur),
        ("canny", edges),
        ("junctions", junctions),
        ("contours (with their sort)", contours),
        ("ellipse fits", fits),
    ] {
        println!("  {name:<28} {ms:.3} ms");
    }
    println!("the detector (the coarse search first, as it runs by default):");
    for (name, ms) in [
        ("candidates", candidates_ms),
        ("keypoints", keypoints),
        ("pose", pose),
    ] {
        println!("  {name:<28} {ms:.3} ms  {:5.1}%", 100.0 * ms / total);
    }
    println!("  {:<28} {total:.3} ms", "detect (total)");
    Ok(())
}
