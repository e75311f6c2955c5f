//! `touchdown train-validator`: trains the helipad's CNN validator on rendered samples and
//! writes the weights file (needs the `train` feature: `cargo run --release --features train`).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use crate::error::Error;

/// Which network to train.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum Network {
    /// Paper 003's CNN validator (night and day, node 4): src/markers/helipad/validator.bin.
    Cnn,
    /// Paper 002's component classifier (day path): src/markers/helipad/letter.bin.
    Letter,
}

#[derive(Debug, Args)]
pub(crate) struct TrainArgs {
    /// The CNN validator or the day path's component classifier.
    #[arg(long, value_enum, default_value_t = Network::Cnn)]
    network: Network,
    /// Rendered training samples (half of them the pad; for `letter`, rendered views, each giving
    /// up to four components).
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
    /// Where to write the weights (the committed files are src/markers/helipad/validator.bin and
    /// letter.bin).
    #[arg(short, long)]
    output: PathBuf,
}

#[cfg(feature = "train")]
pub(crate) fn run(a: &TrainArgs) -> Result<ExitCode, Error> {
    use crate::training::candle::{train_letter_classifier, train_validator, TrainConfig};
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
    };
    let start = std::time::Instant::now();
    let log = |e: usize, loss: f64| eprintln!("epoch {:>3}: loss {loss:.4}", e + 1);
    let (bytes, report) = match a.network {
        Network::Cnn => train_validator(&cfg, log).map(|(v, r)| (v.to_bytes(), r)),
        Network::Letter => train_letter_classifier(&cfg, log).map(|(v, r)| (v.to_bytes(), r)),
    }
    .map_err(|e| Error::Usage(e.to_string()))?;
    std::fs::write(&a.output, bytes).map_err(|e| Error::io("cannot write", &a.output, e))?;
    println!(
        "train accuracy {:.4}, held-out accuracy {:.4} ({} views), {:.1} s; weights in {}",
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
