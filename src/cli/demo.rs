//! `touchdown demo`: sim → detect --track → eval on an embedded default, printed as a table.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;

use crate::detector::{Detector, DetectorParams, StageTimings};
use crate::error::Error;
use crate::eval::report::{command_line, write_report, ReportContext, ReportRun};
use crate::eval::{evaluate_with_symmetry, markdown_table, Stats};
use crate::geometry::CameraMount;
use crate::image::{save_gray, save_rgb};
use crate::io::{write_camera, GtRecord};
use crate::markers::Family;
use crate::pipeline::{FramePipeline, Processed};
use crate::random::SplitMix64;
use crate::sim::{CameraPreset, ColorMode, RenderedImage, Renderer, ScenarioName};
use crate::tracking::{PoseTracker, TrackParams};

use super::detect::write_record;
use super::family::FamilyOptionArgs;
use super::progress::Progress;
use super::sim::FlightGroundArgs;

#[derive(Debug, Args)]
pub(crate) struct DemoArgs {
    /// Scenario to fly.
    #[arg(long, value_enum, default_value = "landing-day")]
    scenario: ScenarioName,
    /// Marker family.
    #[arg(long, value_enum, default_value = "square")]
    family: Family,
    #[command(flatten)]
    options: FamilyOptionArgs,
    /// Camera preset (default: the scenario's own, global640 for most, phantom720 for the
    /// real-ground scenarios, fisheye1280 for night-fisheye).
    #[arg(long, value_enum)]
    camera_preset: Option<CameraPreset>,
    #[command(flatten)]
    flight: FlightGroundArgs,
    /// What the camera delivers, and so what the detector is given: gray, rgb, or bayer (the
    /// raw RGGB mosaic, which a gray family reads through its gray view).
    #[arg(long, value_enum, default_value = "gray")]
    color: ColorMode,
    /// Number of frames.
    #[arg(long, default_value_t = 90)]
    frames: usize,
    /// Frame rate, frames per second.
    #[arg(long, default_value_t = 15.0)]
    fps: f64,
    /// Seed of the flight and the noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Also write the frames, gt.jsonl, detections.jsonl and camera.yaml to this folder.
    #[arg(long)]
    keep: Option<PathBuf>,
    /// Also write a report of the flight, DIR/index.html (the table, the charts, the worst
    /// frames), as `touchdown eval --report` does.
    #[arg(long, value_name = "DIR")]
    report: Option<PathBuf>,
    /// Tell the detector the flight's attitude, as `run` does from the autopilot: the true one
    /// with this many degrees of Gaussian noise added to roll and pitch, as a real one has.
    #[arg(long, value_name = "NOISE_DEG")]
    attitude: Option<f64>,
}

/// Marker size of the demo.
const DEMO_SIDE_M: f64 = 1.0;

pub(crate) fn run(a: &DemoArgs) -> Result<ExitCode, Error> {
    let started = Instant::now();
    let camera = a
        .camera_preset
        .unwrap_or(a.scenario.camera_preset())
        .camera()?;
    let scenario = a
        .flight
        .scenario(a.scenario, camera.clone(), a.frames, a.fps, a.seed)?;
    let options = a.options.options()?;
    // A point family is its points on the paper's board (the LEDs self-luminous, the balls
    // as spheres).
    let points = crate::sim::PointPattern::of_family(a.family);
    let side = points.map_or(DEMO_SIDE_M, crate::sim::PointPattern::board_side_m);
    let family = a.family.build_with(side, &options)?;
    let symmetry = family.rotational_symmetry();
    let mut scene = scenario.scene(family.as_ref(), 2048);
    if let Some(p) = points {
        scene = scenario.with_points(scene, p, side);
    }
    // A family that reads colour is shown colour frames.
    let color = match a.color {
        ColorMode::Gray if family.reads().colour() => ColorMode::Rgb,
        c => c,
    };
    let renderer = Renderer::new(camera.clone(), 3);
    let mut pipeline = FramePipeline {
        detector: Detector::new(
            a.family.build_with(side, &options)?,
            camera.clone(),
            DetectorParams::default(),
        )?,
        tracker: Some(PoseTracker::new(TrackParams::default())),
    };
    let mut keep_out = match &a.keep {
        Some(dir) => {
            std::fs::create_dir_all(dir).map_err(|e| Error::io("cannot create folder", dir, e))?;
            write_camera(&dir.join("camera.yaml"), &camera, "touchdown-demo")?;
            let p = dir.join("detections.jsonl");
            Some((
                std::fs::File::create(&p).map_err(|e| Error::io("cannot create", &p, e))?,
                p,
            ))
        }
        None => None,
    };
    let mut gts = Vec::with_capacity(a.frames);
    let mut preds = Vec::with_capacity(a.frames);
    let mut stages: Vec<StageTimings> = Vec::with_capacity(a.frames);
    let mut progress = Progress::new("demo", Some(a.frames));
    let mut render_s = 0.0;
    let attitude_noise = match a.attitude {
        Some(deg) if !(deg.is_finite() && deg >= 0.0) => {
            return Err(Error::Usage(format!(
                "--attitude must be a noise of 0 degrees or more, got {deg}"
            )))
        }
        other => other.map(f64::to_radians),
    };
    let mount = CameraMount::default();
    let mut noise = SplitMix64::new(a.seed ^ 0xa771_7d0e);
    for i in 0..a.frames {
        if let Some(sigma) = attitude_noise {
            // The flight is over level ground: its attitude is the camera's against the marker.
            let ned = scenario.poses[i].body_ned(&mount);
            let mut jitter = || noise.gaussian() * sigma;
            let (roll, pitch, yaw) = (ned.roll + jitter(), ned.pitch + jitter(), ned.yaw);
            pipeline
                .detector
                .set_up_hint(Some(mount.up_in_camera(roll, pitch, yaw)));
        }
        let t = Instant::now();
        let (image, truth) = scenario.render_frame_as(i, &renderer, &scene, color);
        render_s += t.elapsed().as_secs_f64();
        let name = format!("frame_{i:05}.png");
        let pose = scenario.marker_present.then_some(&scenario.poses[i]);
        gts.push(GtRecord::new(
            i,
            name.clone(),
            scenario.time_s(i),
            &truth,
            pose,
        ));
        let view = image.view_as(color);
        let Processed { record, result, .. } =
            pipeline.process(i, name.clone(), scenario.time_s(i), Ok(view));
        if let Some(r) = result {
            stages.push(r.timings);
        }
        if let (Some((file, path)), Some(dir)) = (&mut keep_out, &a.keep) {
            match &image {
                RenderedImage::Gray(g) => save_gray(&dir.join(&name), g)?,
                RenderedImage::Rgb(c) => save_rgb(&dir.join(&name), c)?,
            }
            write_record(file, &record, &path.display().to_string())?;
        }
        preds.push(record);
        progress.tick(i + 1);
    }
    progress.clear();
    if let (Some(dir), Some(_)) = (&a.keep, &keep_out) {
        let p = dir.join("gt.jsonl");
        let text: String = gts
            .iter()
            .map(|g| serde_json::to_string(g).map(|s| s + "\n"))
            .collect::<Result<_, _>>()
            .map_err(|e| Error::io("cannot write", &p, e.into()))?;
        std::fs::write(&p, text).map_err(|e| Error::io("cannot write", &p, e))?;
    }
    let name = format!("{}, detect --track", a.family.name());
    let report = evaluate_with_symmetry(&name, &gts, &preds, symmetry)?;
    if let Some(dir) = &a.report {
        // The worst frames rendered again (each frame's render is a function of its index).
        let frames = |g: &GtRecord| -> Result<crate::image::RgbImage, String> {
            if g.frame >= a.frames {
                return Err(format!("frame {} is not in the flight", g.frame));
            }
            Ok(
                match scenario
                    .render_frame_as(g.frame, &renderer, &scene, color)
                    .0
                {
                    RenderedImage::Gray(g) => crate::image::rgb_from_gray(&g.view()),
                    RenderedImage::Rgb(c) => c,
                },
            )
        };
        let title = format!(
            "touchdown demo: {} over {}, {} frames",
            a.family.name(),
            a.scenario.name(),
            a.frames
        );
        let page = write_report(
            dir,
            &gts,
            &[ReportRun {
                name: &name,
                predictions: &preds,
                report: &report,
            }],
            &ReportContext {
                title: &title,
                command: &command_line(),
                symmetry,
            },
            Some(&frames),
        )?;
        eprintln!("report: {}", page.display());
    }
    let mut text = format!(
        "touchdown demo: scenario {}, {} frames at {} fps, camera {}x{} ({:.0}° horizontal), family {} of side {} m\n\n",
        a.scenario.name(),
        a.frames,
        a.fps,
        camera.width(),
        camera.height(),
        camera.hfov_deg(),
        a.family.name(),
        side,
    );
    text.push_str(&markdown_table(&[report]));
    text.push_str(&stage_summary(&stages));
    text.push_str(&format!(
        "\nrendering took {:.1} s, the whole demo {:.1} s\n",
        render_s,
        started.elapsed().as_secs_f64()
    ));
    std::io::stdout()
        .lock()
        .write_all(text.as_bytes())
        .map_err(|e| Error::io("cannot write", "stdout", e))?;
    Ok(ExitCode::SUCCESS)
}

/// Median time of each detector stage and its share of the total.
fn stage_summary(stages: &[StageTimings]) -> String {
    let median = |f: &dyn Fn(&StageTimings) -> f64| {
        let mut v: Vec<f64> = stages.iter().map(f).collect();
        Stats::of(&mut v).map_or(0.0, |s| s.median)
    };
    let total = median(&|s| s.total_ms);
    let rows = [
        ("candidates", median(&|s| s.candidates_ms)),
        ("identify", median(&|s| s.identify_ms)),
        ("keypoints", median(&|s| s.keypoints_ms)),
        ("pose", median(&|s| s.pose_ms)),
    ];
    let mut out = format!("\ndetector stages, median per frame (total {total:.3} ms):\n");
    for (name, ms) in rows {
        let share = if total > 0.0 { 100.0 * ms / total } else { 0.0 };
        out.push_str(&format!("  {name:<11} {ms:>8.3} ms  {share:>5.1}%\n"));
    }
    out
}
