//! Training of the helipad's validator (paper 003, section 5.2.3) with candle, on samples
//! rendered by [`crate::training::helipad`]. Built with the `train` feature only; the
//! product runs the trained network with its own inference ([`crate::markers::helipad::cnn`]).
//!
//! As in the paper: cross-entropy loss, Adam with a learning rate of 0.001, dropout 0.4 after
//! Fire4. The paper trained 100 epochs with batches of 4 on 300 photographs; with thousands of
//! rendered samples, batches of 32 and a few tens of epochs reach the same point in minutes on
//! two CPU cores. Initialisation (He-uniform), shuffling and the dropout masks come from
//! seeded generators, so a run is repeatable on a given machine (up to the order of float
//! additions in candle's matrix products, which may change with the thread count).

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{Conv2d, Conv2dConfig, Module, Optimizer, ParamsAdamW};

use crate::markers::helipad::ann::{LetterClassifier, HIDDEN, PATCH};
use crate::markers::helipad::cnn::{Validator, ValidatorScratch, INPUT, LAYERS};
use crate::random::SplitMix64;
use crate::training::helipad::{render_letter_samples, render_samples, Sample};

/// Training settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrainConfig {
    /// Rendered training samples (half positives).
    pub train_samples: usize,
    /// Rendered held-out samples, from another seed.
    pub test_samples: usize,
    /// Passes over the training set.
    pub epochs: usize,
    /// Samples per step.
    pub batch: usize,
    /// Adam's learning rate.
    pub learning_rate: f64,
    /// Seed of everything.
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            train_samples: 4000,
            test_samples: 1000,
            epochs: 30,
            batch: 32,
            learning_rate: 1e-3,
            seed: 3,
        }
    }
}

/// What a training run measured.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainReport {
    /// Mean training loss of each epoch.
    pub epoch_loss: Vec<f64>,
    /// Accuracy of the final weights on the training set, through our inference.
    pub train_accuracy: f64,
    /// Accuracy on the held-out set, through our inference.
    pub test_accuracy: f64,
}

/// Errors of a training run.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// candle failed.
    #[error("training failed: {0}")]
    Candle(#[from] candle_core::Error),
    /// The exported weights did not load.
    #[error("exported weights are invalid: {0}")]
    Export(String),
}

/// The network in candle, with its variables in [`LAYERS`] order.
struct Net {
    convs: Vec<Conv2d>,
    vars: Vec<Var>,
}

impl Net {
    fn new(seed: u64, dev: &Device) -> Result<Self, TrainError> {
        let mut rng = SplitMix64::new(seed);
        let mut convs = Vec::new();
        let mut vars = Vec::new();
        for &(_, cin, cout, k, stride) in &LAYERS {
            let fan_in = (cin * k * k) as f64;
            let bound = (6.0 / fan_in).sqrt();
            let w: Vec<f32> = (0..cout * cin * k * k)
                .map(|_| {
                    ((rng.below(1 << 24) as f64 / (1u64 << 24) as f64 * 2.0 - 1.0) * bound) as f32
                })
                .collect();
            let w = Var::from_tensor(&Tensor::from_vec(w, (cout, cin, k, k), dev)?)?;
            let b = Var::from_tensor(&Tensor::zeros(cout, DType::F32, dev)?)?;
            let cfg = Conv2dConfig {
                padding: k / 2,
                stride,
                ..Default::default()
            };
            convs.push(Conv2d::new(
                w.as_tensor().clone(),
                Some(b.as_tensor().clone()),
                cfg,
            ));
            vars.push(w);
            vars.push(b);
        }
        Ok(Self { convs, vars })
    }

    fn fire(&self, i: usize, x: &Tensor) -> candle_core::Result<Tensor> {
        let s = self.convs[i].forward(x)?.relu()?;
        let e1 = self.convs[i + 1].forward(&s)?.relu()?;
        let e3 = self.convs[i + 2].forward(&s)?.relu()?;
        Tensor::cat(&[&e1, &e3], 1)
    }

    /// Logits (batch × 2); `dropout` is the mask after Fire4 (already scaled), when training.
    fn forward(&self, x: &Tensor, dropout: Option<&Tensor>) -> candle_core::Result<Tensor> {
        let x = self.convs[0].forward(x)?.relu()?.max_pool2d(2)?;
        let x = self.fire(1, &x)?;
        let x = self.fire(4, &x)?.max_pool2d(2)?;
        let x = self.fire(7, &x)?.max_pool2d(2)?;
        let mut x = self.fire(10, &x)?;
        if let Some(m) = dropout {
            x = x.broadcast_mul(m)?;
        }
        self.convs[13].forward(&x)?.mean((2, 3))
    }

    fn export(&self) -> Result<Vec<f32>, TrainError> {
        let mut out = Vec::new();
        for v in &self.vars {
            out.extend(v.as_tensor().flatten_all()?.to_vec1::<f32>()?);
        }
        Ok(out)
    }
}

/// Adam (candle's AdamW without weight decay) at learning rate `lr`.
fn adam(vars: Vec<Var>, lr: f64) -> candle_core::Result<candle_nn::AdamW> {
    candle_nn::AdamW::new(
        vars,
        ParamsAdamW {
            lr,
            weight_decay: 0.0,
            ..Default::default()
        },
    )
}

/// Fisher–Yates shuffle with a seeded generator.
fn shuffle(order: &mut [usize], rng: &mut SplitMix64) {
    for i in (1..order.len()).rev() {
        order.swap(i, rng.below(i + 1));
    }
}

/// Accuracy of `v` on `samples` (probability ≥ 0.5 means marker).
pub fn accuracy(v: &Validator, samples: &[Sample]) -> f64 {
    let mut s = ValidatorScratch::default();
    accuracy_of(samples, |input| v.marker_probability(input, &mut s))
}

/// The fraction of `samples` whose class `probability` (≥ 0.5: positive) gets right.
fn accuracy_of(samples: &[Sample], mut probability: impl FnMut(&[f32]) -> f32) -> f64 {
    let right = samples
        .iter()
        .filter(|x| (probability(&x.input) >= 0.5) == x.marker)
        .count();
    right as f64 / samples.len().max(1) as f64
}

/// The loop both trainers share: per epoch a seeded shuffle of the `samples` indices, then one
/// Adam step per batch on the loss that `batch_loss` computes from the batch's indices (it gets
/// the same generator, for augmentation and dropout). Returns each epoch's mean loss, also told
/// to `progress`.
fn train_epochs(
    cfg: &TrainConfig,
    samples: usize,
    opt: &mut candle_nn::AdamW,
    rng: &mut SplitMix64,
    mut progress: impl FnMut(usize, f64),
    mut batch_loss: impl FnMut(&[usize], &mut SplitMix64) -> Result<Tensor, TrainError>,
) -> Result<Vec<f64>, TrainError> {
    let mut order: Vec<usize> = (0..samples).collect();
    let mut epoch_loss = Vec::new();
    for epoch in 0..cfg.epochs {
        shuffle(&mut order, rng);
        let (mut sum, mut n) = (0.0, 0);
        for chunk in order.chunks(cfg.batch.max(1)) {
            let loss = batch_loss(chunk, rng)?;
            opt.backward_step(&loss)?;
            sum += loss.to_scalar::<f32>()? as f64 * chunk.len() as f64;
            n += chunk.len();
        }
        let mean = sum / n.max(1) as f64;
        progress(epoch, mean);
        epoch_loss.push(mean);
    }
    Ok(epoch_loss)
}

/// Renders the sets, trains, and returns the weights with what was measured; `progress` is
/// told each epoch's mean loss.
pub fn train_validator(
    cfg: &TrainConfig,
    progress: impl FnMut(usize, f64),
) -> Result<(Validator, TrainReport), TrainError> {
    let dev = Device::Cpu;
    let train = render_samples(cfg.train_samples, cfg.seed);
    let test = render_samples(cfg.test_samples, cfg.seed.wrapping_add(1_000_003));
    let net = Net::new(cfg.seed, &dev)?;
    let mut opt = adam(net.vars.clone(), cfg.learning_rate)?;
    let mut rng = SplitMix64::new(cfg.seed ^ 0x5EED);
    let area = INPUT * INPUT;
    let epoch_loss = train_epochs(
        cfg,
        train.len(),
        &mut opt,
        &mut rng,
        progress,
        |chunk, rng| {
            let mut xs = Vec::with_capacity(chunk.len() * area);
            let mut ys = Vec::with_capacity(chunk.len());
            for &i in chunk {
                // Augmentation: a random flip and quarter turn (the pad's look is unchanged by
                // either; backgrounds and look-alikes gain variety).
                let (flip, turn) = (rng.below(2) == 1, rng.below(4));
                for k in 0..area {
                    let (mut c, mut r) = (k % INPUT, k / INPUT);
                    for _ in 0..turn {
                        (c, r) = (INPUT - 1 - r, c);
                    }
                    if flip {
                        c = INPUT - 1 - c;
                    }
                    xs.push(train[i].input[r * INPUT + c]);
                }
                ys.push(u32::from(train[i].marker));
            }
            let x = Tensor::from_vec(xs, (chunk.len(), 1, INPUT, INPUT), &dev)?;
            let y = Tensor::from_vec(ys, chunk.len(), &dev)?;
            // Dropout 0.4 after Fire4 (96 × 3 × 3), scaled to keep the mean.
            let keep: Vec<f32> = (0..chunk.len() * 96 * 9)
                .map(|_| if rng.below(10) < 4 { 0.0 } else { 1.0 / 0.6 })
                .collect();
            let mask = Tensor::from_vec(keep, (chunk.len(), 96, 3, 3), &dev)?;
            let logits = net.forward(&x, Some(&mask))?;
            Ok(candle_nn::loss::cross_entropy(&logits, &y)?)
        },
    )?;
    let v =
        Validator::from_values(&net.export()?).map_err(|e| TrainError::Export(e.to_string()))?;
    let report = TrainReport {
        epoch_loss,
        train_accuracy: accuracy(&v, &train),
        test_accuracy: accuracy(&v, &test),
    };
    Ok((v, report))
}

/// Trains paper 002's component classifier ([`crate::markers::helipad::ann`]) on the
/// components of `cfg.train_samples` rendered views (and tests it on `cfg.test_samples` views
/// of another seed): Adam, cross-entropy, seeded initialisation and shuffling, no dropout.
pub fn train_letter_classifier(
    cfg: &TrainConfig,
    progress: impl FnMut(usize, f64),
) -> Result<(LetterClassifier, TrainReport), TrainError> {
    let dev = Device::Cpu;
    let train = render_letter_samples(cfg.train_samples, cfg.seed);
    let test = render_letter_samples(cfg.test_samples, cfg.seed.wrapping_add(1_000_003));
    let mut rng = SplitMix64::new(cfg.seed);
    let n_in = PATCH * PATCH;
    let mut uniform = |n: usize, fan_in: usize| -> Vec<f32> {
        let bound = (6.0 / fan_in as f64).sqrt();
        (0..n)
            .map(|_| ((rng.below(1 << 24) as f64 / (1u64 << 24) as f64 * 2.0 - 1.0) * bound) as f32)
            .collect()
    };
    let w1 = Var::from_tensor(&Tensor::from_vec(
        uniform(HIDDEN * n_in, n_in),
        (HIDDEN, n_in),
        &dev,
    )?)?;
    let b1 = Var::from_tensor(&Tensor::zeros(HIDDEN, DType::F32, &dev)?)?;
    let w2 = Var::from_tensor(&Tensor::from_vec(
        uniform(2 * HIDDEN, HIDDEN),
        (2, HIDDEN),
        &dev,
    )?)?;
    let b2 = Var::from_tensor(&Tensor::zeros(2, DType::F32, &dev)?)?;
    let l1 = candle_nn::Linear::new(w1.as_tensor().clone(), Some(b1.as_tensor().clone()));
    let l2 = candle_nn::Linear::new(w2.as_tensor().clone(), Some(b2.as_tensor().clone()));
    let vars = vec![w1, b1, w2, b2];
    let mut opt = adam(vars.clone(), cfg.learning_rate)?;
    let mut shuffle_rng = SplitMix64::new(cfg.seed ^ 0x5EED);
    let epoch_loss = train_epochs(
        cfg,
        train.len(),
        &mut opt,
        &mut shuffle_rng,
        progress,
        |chunk, _| {
            let xs: Vec<f32> = chunk
                .iter()
                .flat_map(|&i| train[i].input.iter().copied())
                .collect();
            let ys: Vec<u32> = chunk.iter().map(|&i| u32::from(train[i].marker)).collect();
            let x = Tensor::from_vec(xs, (chunk.len(), n_in), &dev)?;
            let y = Tensor::from_vec(ys, chunk.len(), &dev)?;
            let logits = l2.forward(&l1.forward(&x)?.relu()?)?;
            Ok(candle_nn::loss::cross_entropy(&logits, &y)?)
        },
    )?;
    let mut values = Vec::new();
    for v in &vars {
        values.extend(v.as_tensor().flatten_all()?.to_vec1::<f32>()?);
    }
    let c =
        LetterClassifier::from_values(&values).map_err(|e| TrainError::Export(e.to_string()))?;
    let report = TrainReport {
        epoch_loss,
        train_accuracy: accuracy_of(&train, |input| c.letter_probability(input)),
        test_accuracy: accuracy_of(&test, |input| c.letter_probability(input)),
    };
    Ok((c, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn our_inference_matches_candle_on_the_same_weights() {
        let dev = Device::Cpu;
        let net = Net::new(11, &dev).unwrap();
        let v = Validator::from_values(&net.export().unwrap()).unwrap();
        let mut rng = SplitMix64::new(5);
        let input: Vec<f32> = (0..INPUT * INPUT)
            .map(|_| rng.below(1000) as f32 / 1000.0)
            .collect();
        let x = Tensor::from_vec(input.clone(), (1, 1, INPUT, INPUT), &dev).unwrap();
        let logits = net.forward(&x, None).unwrap().to_vec2::<f32>().unwrap();
        let (bg, mk) = (logits[0][0] as f64, logits[0][1] as f64);
        let want = 1.0 / (1.0 + (bg - mk).exp());
        let got = v.marker_probability(&input, &mut ValidatorScratch::default()) as f64;
        assert!((got - want).abs() < 1e-5, "{got} vs {want}");
    }
}
