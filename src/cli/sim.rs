//! `touchdown sim`: renders a scenario to a folder with ground truth.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use crate::error::Error;
use crate::geometry::{Camera, CameraMount};
use crate::image::{load_gray, save_gray, save_rgb};
use crate::io::{read_camera, write_camera, GtRecord};
use crate::markers::Family;
use crate::sim::{
    CameraPreset, ColorMode, GroundPhoto, PointPattern, RenderedImage, Renderer, Scenario,
    ScenarioName,
};

use super::progress::Progress;

#[derive(Debug, Args)]
pub(crate) struct SimArgs {
    /// Scenario to fly.
    #[arg(long, value_enum, default_value = "landing-day")]
    scenario: ScenarioName,
    /// Marker family on the ground.
    #[arg(long, value_enum, default_value = "square")]
    family: Family,
    /// Marker side in metres (default 1; for a point pattern its board at the paper's size:
    /// 0.46 for `ir-leds` and the `leds` family, 0.48 for `balls`, 0.21 for `dots` and the
    /// `dots` family, an A4 sheet's short side).
    #[arg(long)]
    side_m: Option<f64>,
    /// Render a point pattern instead of the family's marker: `ir-leds` (paper 002's four
    /// infrared LEDs on a black board, self-luminous, with bloom), `balls` (its four orange
    /// table-tennis balls on black cardboard) or `dots` (paper 004's red, green, blue and
    /// yellow circles on white paper). The truth is then the pattern's frame, its side the
    /// board's (see `touchdown::sim::points`). The `leds` family renders as `ir-leds`. An
    /// `ir-leds` scene also holds lamps, a decoy of four lamps and by day sunlit glints
    /// round the pattern (`touchdown::sim::clutter::lamp_distractors`), in `empty` too.
    #[arg(long, value_enum)]
    points: Option<PointPattern>,
    /// Camera preset (default: the scenario's own, global640 for most, phantom720 for the
    /// real-ground scenarios, fisheye1280 for night-fisheye; ignored when --camera is given).
    #[arg(long, value_enum)]
    camera_preset: Option<CameraPreset>,
    /// Camera file to render through instead of a preset.
    #[arg(long)]
    camera: Option<PathBuf>,
    /// Number of frames.
    #[arg(long, default_value_t = 60)]
    frames: usize,
    /// Frame rate, frames per second.
    #[arg(long, default_value_t = 15.0)]
    fps: f64,
    /// Seed: the same seed renders the same flight, noise included.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Sub-pixel samples per pixel side (3 means 3×3).
    #[arg(long, default_value_t = 3)]
    supersample: usize,
    /// Resolution of the marker texture, pixels per side.
    #[arg(long, default_value_t = 2048)]
    texture_px: usize,
    /// What the sensor delivers: gray, rgb, or bayer (the raw RGGB mosaic, one 8-bit value
    /// per photosite, R at even rows and columns). Default: rgb for a family that reads colour
    /// (`balls`) and for coloured points (`--points balls|dots`), gray otherwise.
    #[arg(long, value_enum)]
    color: Option<ColorMode>,
    /// A photograph of the ground (any image; its central square, as gray) tiled over the
    /// plane instead of the scenario's procedural ground.
    #[arg(long)]
    ground_photo: Option<PathBuf>,
    /// Ground size of one pixel of --ground-photo, metres.
    #[arg(long, default_value_t = 0.005)]
    ground_m_per_px: f64,
    #[command(flatten)]
    flight: FlightGroundArgs,
    /// Output folder (created if needed): frame_NNNNN.png, gt.jsonl, camera.yaml, and
    /// attitude.csv (the vehicle's roll, pitch and yaw for a camera looking straight down,
    /// image top toward the nose, as `detect --attitude` and `run --attitude` read it; in
    /// `tethered-hover` the yaw is a drifting gyro's, as the autopilot would report it).
    #[arg(short, long)]
    output: PathBuf,
}

/// Where a scenario's real ground comes from and whether its marker is there (`sim` and
/// `demo`).
#[derive(Debug, Args)]
pub(crate) struct FlightGroundArgs {
    /// Folder of the real-ground scenarios' photos (default: $TOUCHDOWN_GROUND_DIR, else the
    /// repository's data/ground).
    #[arg(long)]
    ground_dir: Option<PathBuf>,
    /// Leave the marker out (the scenario's ground, clutter and flight without it), for false
    /// positives.
    #[arg(long)]
    no_marker: bool,
}

impl FlightGroundArgs {
    /// Scenario `name` flown by `camera` with these options.
    pub(crate) fn scenario(
        &self,
        name: ScenarioName,
        camera: Camera,
        frames: usize,
        fps: f64,
        seed: u64,
    ) -> Result<Scenario, Error> {
        let mut scenario =
            Scenario::with_ground_dir(name, camera, frames, fps, seed, self.ground_dir.as_deref())?;
        if self.no_marker {
            scenario.marker_present = false;
        }
        Ok(scenario)
    }
}

pub(crate) fn run(a: &SimArgs) -> Result<ExitCode, Error> {
    // A point family is its points: rendered as the point pattern.
    let points = a.points.or(crate::sim::PointPattern::of_family(a.family));
    let side = super::positive(
        "side-m",
        a.side_m
            .unwrap_or(points.map_or(1.0, PointPattern::board_side_m)),
    )?;
    if !(1..=8).contains(&a.supersample) {
        return Err(Error::Usage(format!(
            "--supersample must be 1 to 8, got {}",
            a.supersample
        )));
    }
    if !(16..=8192).contains(&a.texture_px) {
        return Err(Error::Usage(format!(
            "--texture-px must be 16 to 8192, got {}",
            a.texture_px
        )));
    }
    let camera = match &a.camera {
        Some(p) => read_camera(p)?,
        None => a
            .camera_preset
            .unwrap_or(a.scenario.camera_preset())
            .camera()?,
    };
    let family = a.family.build(side)?;
    let coloured = matches!(points, Some(PointPattern::Balls | PointPattern::Dots));
    let color = a.color.unwrap_or(if coloured || family.reads().colour() {
        ColorMode::Rgb
    } else {
        ColorMode::Gray
    });
    let scenario = a
        .flight
        .scenario(a.scenario, camera.clone(), a.frames, a.fps, a.seed)?;
    let photo = match &a.ground_photo {
        Some(path) => {
            let m_per_px = super::positive("ground-m-per-px", a.ground_m_per_px)?;
            Some(GroundPhoto::new(&load_gray(path)?, m_per_px))
        }
        None => None,
    };
    std::fs::create_dir_all(&a.output)
        .map_err(|e| Error::io("cannot create folder", &a.output, e))?;
    write_camera(&a.output.join("camera.yaml"), &camera, "touchdown-sim")?;
    let gt_path = a.output.join("gt.jsonl");
    let mut gt = BufWriter::new(
        File::create(&gt_path).map_err(|e| Error::io("cannot create", &gt_path, e))?,
    );
    let att_path = a.output.join("attitude.csv");
    let mut att = BufWriter::new(
        File::create(&att_path).map_err(|e| Error::io("cannot create", &att_path, e))?,
    );
    writeln!(att, "time_s,roll_deg,pitch_deg,yaw_deg")
        .map_err(|e| Error::io("cannot write", &att_path, e))?;
    if !scenario.gyro_yaw_drift.is_empty() {
        writeln!(
            att,
            "# the yaw is a drifting gyro's ({}°/min of bias, a random walk of {}°/√s); the true one is gt.jsonl's rvec",
            crate::sim::scenario::GYRO_YAW_BIAS_DEG_PER_S * 60.0,
            crate::sim::scenario::GYRO_YAW_WALK_DEG_PER_SQRT_S
        )
        .map_err(|e| Error::io("cannot write", &att_path, e))?;
    }
    let mount = CameraMount::default();
    let renderer = Renderer::new(camera, a.supersample);
    let mut scene = scenario.scene(family.as_ref(), a.texture_px);
    if let Some(pattern) = points {
        scene = scenario.with_points(scene, pattern, side);
    }
    if photo.is_some() {
        scene.ground_photo = photo;
    }
    let mut progress = Progress::new("sim", Some(a.frames));
    for i in 0..a.frames {
        let (image, truth) = scenario.render_frame_as(i, &renderer, &scene, color);
        let name = format!("frame_{i:05}.png");
        match &image {
            RenderedImage::Gray(g) => save_gray(&a.output.join(&name), g)?,
            RenderedImage::Rgb(rgb) => save_rgb(&a.output.join(&name), rgb)?,
        }
        let pose = scenario.marker_present.then_some(&scenario.poses[i]);
        let record = GtRecord::new(i, name, scenario.time_s(i), &truth, pose);
        serde_json::to_writer(&mut gt, &record)
            .map_err(|e| Error::io("cannot write", &gt_path, e.into()))?;
        gt.write_all(b"\n")
            .map_err(|e| Error::io("cannot write", &gt_path, e))?;
        // The flight is over level ground with or without the marker: its frame is the
        // landing site's.
        let ned = scenario.poses[i].body_ned(&mount);
        let yaw = ned.yaw + scenario.gyro_yaw_drift.get(i).copied().unwrap_or(0.0);
        writeln!(
            att,
            "{},{},{},{}",
            scenario.time_s(i),
            ned.roll.to_degrees(),
            ned.pitch.to_degrees(),
            yaw.to_degrees()
        )
        .map_err(|e| Error::io("cannot write", &att_path, e))?;
        progress.tick(i + 1);
    }
    gt.flush()
        .map_err(|e| Error::io("cannot write", &gt_path, e))?;
    att.flush()
        .map_err(|e| Error::io("cannot write", &att_path, e))?;
    Ok(ExitCode::SUCCESS)
}
