//! `touchdown eval`: scores detect output against ground truth.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use crate::error::Error;
use crate::eval::{evaluate, markdown_table, EvalReport};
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
        reports.push(evaluate(&name, &gt, &pred)?);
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
