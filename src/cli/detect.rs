//! `touchdown detect`: the `detect` contract, one JSON line per input frame.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use crate::detector::{Detector, DetectorParams};
use crate::error::Error;
use crate::geometry::CameraMount;
use crate::io::frames::{expand_inputs, InputItem};
use crate::io::{read_camera, DetectRecord, FrameReader};
use crate::markers::Family;
use crate::pipeline::FramePipeline;
use crate::tracking::attitude::AttitudeTrack;
use crate::tracking::{PoseTracker, TrackParams};

use super::family::{FamilyOptionArgs, FrameArgs};
use super::progress::Progress;

#[derive(Debug, Args)]
pub(crate) struct DetectArgs {
    /// Marker family.
    #[arg(long, value_enum)]
    family: Family,
    /// Side of the printed marker square in metres.
    #[arg(long)]
    side_m: f64,
    /// Camera calibration: ROS camera_info YAML or OpenCV FileStorage YAML.
    #[arg(long)]
    camera: PathBuf,
    /// Filter the pose over time and add the `filtered` fields.
    #[arg(long)]
    track: bool,
    #[command(flatten)]
    options: FamilyOptionArgs,
    #[command(flatten)]
    frames: FrameArgs,
    /// Camera height above the pad in metres from an external source, for the altitude phases
    /// (`helipad`); without it the height of the last detection is used.
    #[arg(long)]
    altitude_m: Option<f64>,
    /// Vehicle attitude: CSV lines time_s,roll_deg,pitch_deg,yaw_deg on the frames' clock
    /// (frame i at i / fps seconds; `touchdown sim` writes one as attitude.csv). The camera is
    /// taken as looking straight down, image top toward the nose; "up" from the attitude
    /// settles the pose's two-fold ambiguity of a level marker (paper 002).
    #[arg(long, value_name = "CSV")]
    attitude: Option<PathBuf>,
    /// Frame rate of the input, for the tracker's timestamps (frame i is at i / fps seconds).
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Write the JSON lines here instead of stdout.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Image files (PNG, JPEG, PGM), folders of them (sorted by name), or video files (needs ffmpeg).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
}

pub(crate) fn write_record(
    out: &mut dyn Write,
    record: &DetectRecord,
    path: &str,
) -> Result<(), Error> {
    serde_json::to_writer(&mut *out, record)
        .map_err(|e| Error::io("cannot write", path, e.into()))?;
    out.write_all(b"\n")
        .map_err(|e| Error::io("cannot write", path, e))
}

pub(crate) fn run(a: &DetectArgs) -> Result<ExitCode, Error> {
    let side = super::positive("side-m", a.side_m)?;
    let fps = super::positive("fps", a.fps)?;
    let camera = read_camera(&a.camera)?;
    let family = a
        .family
        .build_with(side, &a.options.options_for(a.family, &a.inputs)?)?;
    let format = a.frames.format(family.as_ref(), &camera);
    let mut detector = Detector::new(family, camera, DetectorParams::default())?;
    if let Some(alt) = a.altitude_m {
        detector.set_altitude_hint(Some(super::positive("altitude-m", alt)?));
    }
    let mut pipeline = FramePipeline {
        detector,
        tracker: a.track.then(|| PoseTracker::new(TrackParams::default())),
    };
    let attitude = a.attitude.as_deref().map(AttitudeTrack::read).transpose()?;
    let mount = CameraMount::default();
    let (mut out, out_name) = super::open_output(a.output.as_deref())?;
    // A frame count for the progress bar when there are no videos.
    let items = expand_inputs(&a.inputs);
    let total = (!items.iter().any(|i| matches!(i, InputItem::Video(_)))).then_some(items.len());
    let mut progress = Progress::new("detect", total);
    let mut failures = 0usize;
    for frame in FrameReader::from_items(items).with_format(format) {
        let time_s = frame.index as f64 / fps;
        if let Some(track) = &attitude {
            let up = track
                .at(time_s)
                .map(|(roll, pitch, yaw)| mount.up_in_camera(roll, pitch, yaw));
            pipeline.detector.set_up_hint(up);
        }
        let image = frame
            .image
            .as_ref()
            .map(|i| i.view())
            .map_err(|e| e.to_string());
        let record = pipeline
            .process(frame.index, frame.source, time_s, image)
            .record;
        if let Some(e) = &record.error {
            failures += 1;
            progress.clear();
            eprintln!("touchdown: warning: frame {}: {e}", record.frame);
        }
        write_record(out.as_mut(), &record, &out_name)?;
        progress.tick(frame.index + 1);
    }
    out.flush()
        .map_err(|e| Error::io("cannot write", &out_name, e))?;
    progress.clear();
    if failures > 0 {
        eprintln!("touchdown: {failures} frame(s) could not be processed");
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
