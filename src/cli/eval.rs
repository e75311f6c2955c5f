//! `touchdown eval`: scores detect output against ground truth.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use crate::error::Error;
use crate::eval::plots::{write_plots, Run};
use crate::eval::report::{
    command_line, frames_in, write_report, FrameSource, ReportContext, ReportRun,
};
use crate::eval::{evaluate_with_symmetry, markdown_table, EvalReport};
use crate::io::jsonl::read_jsonl;
use crate::io::{DetectRecord, GtRecord};

#[derive(Debug, Args)]
pub(crate) struct EvalArgs {
    /// Ground truth written by `touchdown sim` (gt.jsonl).
    #[arg(long)]
    gt: PathBuf,
    /// Print the reports as JSON instead of a markdown table.
    #[arg(long)]
    json: bool,
    /// Draw the charts (timeline.png, errors.png, rotation.png, trajectory.png, timing.png)
    /// into this folder, every prediction file in each.
    #[arg(long, value_name = "DIR")]
    plots: Option<PathBuf>,
    /// Write a report, DIR/index.html: the summary table, the charts and the worst frames, one
    /// self-contained page.
    #[arg(long, value_name = "DIR")]
    report: Option<PathBuf>,
    /// The frames' folder (the ground truth's `source` names the files), for the report's
    /// thumbnails of the worst frames.
    #[arg(long, value_name = "DIR", requires = "report")]
    frames: Option<PathBuf>,
    /// The marker looks the same after turns of 360°/N about its normal: rotation and direction
    /// errors are taken up to those turns (2 for `helipad`, whose "H" has a half-turn symmetry).
    #[arg(long, default_value_t = 1)]
    symmetry: usize,
    /// One or more `touchdown detect` outputs to compare.
    #[arg(required = true)]
    predictions: Vec<PathBuf>,
}

pub(crate) fn run(a: &EvalArgs) -> Result<ExitCode, Error> {
    let gt: Vec<GtRecord> = read_jsonl(&a.gt)?;
    let mut reports: Vec<EvalReport> = Vec::with_capacity(a.predictions.len());
    let mut runs: Vec<(String, Vec<DetectRecord>)> = Vec::with_capacity(a.predictions.len());
    for p in &a.predictions {
        let pred: Vec<DetectRecord> = read_jsonl(p)?;
        let mut name = p.file_name().map_or_else(
            || p.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        // Two files of one name (a/det.jsonl, b/det.jsonl) are told apart by their paths.
        if runs.iter().any(|(n, _)| *n == name) {
            name = p.display().to_string();
        }
        reports.push(evaluate_with_symmetry(&name, &gt, &pred, a.symmetry)?);
        runs.push((name, pred));
    }
    if let Some(dir) = &a.plots {
        std::fs::create_dir_all(dir).map_err(|e| Error::io("cannot create folder", dir, e))?;
        let plot_runs: Vec<Run> = runs
            .iter()
            .map(|(name, pred)| Run::new(name, &gt, pred, a.symmetry))
            .collect();
        write_plots(dir, &plot_runs)?;
    }
    if let Some(dir) = &a.report {
        let report_runs: Vec<ReportRun> = runs
            .iter()
            .zip(&reports)
            .map(|((name, pred), report)| ReportRun {
                name,
                predictions: pred,
                report,
            })
            .collect();
        let frames = a.frames.as_deref().map(frames_in);
        let page = write_report(
            dir,
            &gt,
            &report_runs,
            &ReportContext {
                title: "touchdown eval",
                command: &command_line(),
                symmetry: a.symmetry,
            },
            frames.as_ref().map(|f| f as &FrameSource),
        )?;
        eprintln!("report: {}", page.display());
    }
    let text = if a.json {
        serde_json::to_string_pretty(&reports)
            .map_err(|e| Error::io("cannot write", "stdout", e.into()))?
            + "\n"
    } else {
        markdown_table(&reports)
    };
    std::io::stdout()
        .lock()
        .write_all(text.as_bytes())
        .map_err(|e| Error::io("cannot write", "stdout", e))?;
    Ok(ExitCode::SUCCESS)
}
