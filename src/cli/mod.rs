//! The command line: one module per subcommand.
//!
//! Exit status: 0 when everything worked; 1 when some frames could not be read or processed
//! (each got an `error` line and the run went on); 2 for bad input that stops the run (a bad
//! camera file, flag or value), with a one-line message on stderr.

mod calibrate;
mod demo;
mod detect;
mod eval;
mod family;
mod marker;
mod progress;
mod run;
mod sim;
mod train;

use std::ffi::OsString;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::error::Error;

/// Precision landing on printed markers from a downward camera.
#[derive(Debug, Parser)]
#[command(
    name = "touchdown",
    version,
    about = "Precision landing on printed markers: detect the marker, estimate the camera's 6-DoF pose, filter it.",
    long_about = "touchdown finds a printed landing marker in camera frames, estimates the camera's pose \
relative to it and filters that pose over time.\n\n\
Start with `touchdown demo`, which renders a synthetic landing, detects and tracks the marker and \
prints an accuracy table. Print a marker with `touchdown marker`, run it on your frames with \
`touchdown detect`, and score detections against ground truth with `touchdown sim` + `touchdown eval`. \
Calibrate your camera first with `touchdown calibrate`."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Write a printable marker (PNG, and SVG with --svg).
    Marker(marker::MarkerArgs),
    /// Detect the marker in images, folders of images or video files; one JSON line per frame.
    Detect(detect::DetectArgs),
    /// Render a synthetic flight with ground truth (frames, gt.jsonl, camera.yaml).
    Sim(sim::SimArgs),
    /// Score detect output against ground truth (markdown table or JSON).
    Eval(eval::EvalArgs),
    /// Render a landing, detect and track the marker, and print the accuracy table.
    Demo(demo::DemoArgs),
    /// Calibrate a camera from chessboard photos (writes camera.yaml for detect).
    Calibrate(calibrate::CalibrateArgs),
    /// The live pipeline: camera or sim → detect → track → MAVLink to ArduPilot or PX4.
    Run(run::RunArgs),
    /// Train the helipad's CNN validator on rendered samples (needs the `train` feature).
    TrainValidator(train::TrainArgs),
}

/// Runs the command line `args` (program name first).
pub fn run<I, T>(args: I) -> Result<ExitCode, Error>
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            // Help and version go to stdout with status 0; usage errors to stderr with 2.
            let _ = e.print();
            return Ok(ExitCode::from(if e.use_stderr() { 2 } else { 0 }));
        }
    };
    match cli.command {
        Command::Marker(a) => marker::run(&a),
        Command::Detect(a) => detect::run(&a),
        Command::Sim(a) => sim::run(&a),
        Command::Eval(a) => eval::run(&a),
        Command::Demo(a) => demo::run(&a),
        Command::TrainValidator(a) => train::run(&a),
        Command::Calibrate(a) => calibrate::run(&a),
        Command::Run(a) => run::run(&a),
    }
}

/// True when the error is a write to a closed pipe (`touchdown detect … | head`), which ends
/// the program quietly.
pub fn is_broken_pipe(e: &Error) -> bool {
    matches!(e, Error::Io { source, .. } if source.kind() == std::io::ErrorKind::BrokenPipe)
}

/// The JSON-lines destination: the file `path` (created), or stdout; with its name for errors.
pub(crate) fn open_output(
    path: Option<&std::path::Path>,
) -> Result<(Box<dyn std::io::Write>, String), Error> {
    use std::io::BufWriter;
    Ok(match path {
        Some(p) => (
            Box::new(BufWriter::new(
                std::fs::File::create(p).map_err(|e| Error::io("cannot create", p, e))?,
            )),
            p.display().to_string(),
        ),
        None => (
            Box::new(BufWriter::new(std::io::stdout().lock())),
            "stdout".into(),
        ),
    })
}

/// Checks a user-given positive number.
pub(crate) fn positive(name: &str, value: f64) -> Result<f64, Error> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::Usage(format!(
            "--{name} must be a positive number, got {value}"
        )))
    }
}
