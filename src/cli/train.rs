//! `touchdown train-validator`: trains the helipad's CNN validator on rendered samples and
//! writes the weights file (needs the `train` feature: `cargo run --release --features train`).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use crate::error::Error;

#[derive(Debug, Args)]
pub(crate) struct TrainArgs {
    /// Rendered training samples (half of them the pad).
    #[arg(long, default_value_t = 4000)]
    samples: usize,
    /// Rendered held-out samples, from another seed.
    #[arg(long, default_value_t = 1000)]
    test_samples: usize,
    /// Passes over the training set.
    #[arg(long, default_value_t = 30)]
    epochs: usize,
    /// Adam's learning rate.
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    /// Samples per optimisation step.
    #[arg(long, default_value_t = 32)]
    batch: usize,
    /// Seed of the samples, the initial weights, the shuffling and the dropout.
    #[arg(long, default_value_t = 3)]
    seed: u64,
    /// Where to write the weights (the committed file is src/markers/helipad/validator.bin).
    #[arg(short, long)]
    output: PathBuf,
}

#[cfg(feature = "train")]
pub(crate) fn run(a: &TrainArgs) -> Result<ExitCode, Error> {
    use crate::train::{train_validator, TrainConfig};
    if a.samples < 2 || a.epochs == 0 {
        return Err(Error::Usage(
            "--samples must be at least 2 and --epochs at least 1".into(),
        ));
    }
    let cfg = TrainConfig {
        train_samples: a.samples,
        test_samples: a.test_samples.max(2),
        epochs: a.epochs,
        batch: a.batch.max(1),
        learning_rate: a.lr,
        seed: a.seed,
        ..TrainConfig::default()
    };
    let start = std::time::Instant::now();
    let (v, report) = train_validator(&cfg, |e, loss| {
        eprintln!("epoch {:>3}: loss {loss:.4}", e + 1);
    })
    .map_err(|e| Error::Usage(e.to_string()))?;
    std::fs::write(&a.output, v.to_bytes()).map_err(|e| Error::io("cannot write", &a.output, e))?;
    println!(
        "train accuracy {:.4}, held-out accuracy {:.4} ({} samples), {:.1} s; weights in {}",
        report.train_accuracy,
        report.test_accuracy,
        cfg.test_samples,
        start.elapsed().as_secs_f64(),
        a.output.display()
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(not(feature = "train"))]
pub(crate) fn run(_a: &TrainArgs) -> Result<ExitCode, Error> {
    Err(Error::Usage(
        "this build has no trainer: run `cargo run --release --features train -- train-validator ...`"
            .into(),
    ))
}
