//! `touchdown eval`: scores detect output against ground truth.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use crate::error::Error;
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
    /// Draw errors.png, trajectory.png and timeline.png into this folder (one subfolder per
    /// prediction file when there are several).
    #[arg(long, value_name = "DIR")]
    plots: Option<PathBuf>,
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
    for p in &a.predictions {
        let pred: Vec<DetectRecord> = read_jsonl(p)?;
        let name = p.file_name().map_or_else(
            || p.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        reports.push(evaluate_with_symmetry(&name, &gt, &pred, a.symmetry)?);
        if let Some(dir) = &a.plots {
            let dir = if a.predictions.len() > 1 {
                dir.join(&name)
            } else {
                dir.clone()
            };
            std::fs::create_dir_all(&dir)
                .map_err(|e| Error::io("cannot create folder", &dir, e))?;
            crate::eval::plots::write_plots(&dir, &gt, &pred)?;
        }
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
