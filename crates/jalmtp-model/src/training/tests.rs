//! Loop, checkpoint and resume tests on a tiny network of their own (an MLP from a
//! constant-velocity history to its future), independent of JAL-MTP.

use std::fs;
use std::path::Path;

use burn::module::Module;
use burn::nn::{Linear, LinearConfig, Relu};
use burn::tensor::{Device, Tensor, TensorData};

use super::*;
use crate::network::LossTerms;

const TP: usize = 4;
const TF: usize = 3;

#[derive(Module, Debug)]
struct Mlp {
    a: Linear,
    b: Linear,
    act: Relu,
}

struct Toy;

/// Item: (history [TP*2], future [TF*2]).
type Item = (Vec<f32>, Vec<f32>);
/// Batch: (B, histories, futures).
type Batch = (usize, Vec<f32>, Vec<f32>);

struct ToySource(usize);

impl ItemSource for ToySource {
    type Item = Item;
    fn len(&self) -> usize {
        self.0
    }
    fn get(&self, i: usize) -> std::result::Result<Item, ItemError> {
        // Velocity from the index, deterministic.
        let vx = 0.5 + (i % 7) as f32 * 0.3;
        let vy = ((i % 5) as f32 - 2.0) * 0.2;
        let h = (0..TP)
            .flat_map(|t| {
                let s = t as f32 - (TP - 1) as f32;
                [vx * s, vy * s]
            })
            .collect();
        let f = (1..=TF)
            .flat_map(|t| [vx * t as f32, vy * t as f32])
            .collect();
        Ok((h, f))
    }
}

fn collate(items: Vec<Item>) -> std::result::Result<Batch, String> {
    let b = items.len();
    let (h, f): (Vec<Vec<f32>>, Vec<Vec<f32>>) = items.into_iter().unzip();
    Ok((b, h.concat(), f.concat()))
}

impl Toy {
    fn forward(&self, m: &Mlp, b: &Batch, device: &Device) -> (Tensor<2>, Tensor<2>) {
        let x = Tensor::<2>::from_data(TensorData::new(b.1.clone(), [b.0, TP * 2]), device);
        let y = Tensor::<2>::from_data(TensorData::new(b.2.clone(), [b.0, TF * 2]), device);
        (m.b.forward(m.act.forward(m.a.forward(x))), y)
    }
}

impl Task for Toy {
    type Model = Mlp;
    type Batch = Batch;
    fn init_model(&self, device: &Device) -> Result<Mlp> {
        Ok(Mlp {
            a: LinearConfig::new(TP * 2, 16).init(device),
            b: LinearConfig::new(16, TF * 2).init(device),
            act: Relu::new(),
        })
    }
    fn loss(&self, m: &Mlp, b: &Batch) -> Result<LossParts> {
        let device = m.a.weight.val().device();
        let (p, y) = self.forward(m, b, &device);
        let total = (p - y).abs().mean();
        let reg = total.clone().into_scalar::<f64>();
        Ok(LossParts {
            total,
            terms: LossTerms {
                reg: Some(reg),
                ..LossTerms::default()
            },
        })
    }
    fn predict(&self, m: &Mlp, b: &Batch) -> Result<ValPredictions> {
        let device = m.a.weight.val().device();
        let (p, _) = self.forward(m, b, &device);
        Ok(ValPredictions {
            batch_size: b.0,
            k: 1,
            horizon: TF,
            trajectories: p.into_data().try_to_vec::<f32>().unwrap(),
            probabilities: vec![1.0; b.0],
            future: b.2.clone(),
            future_mask: vec![1.0; b.0 * TF],
        })
    }
}

fn cfg(epochs: usize) -> TrainConfig {
    TrainConfig {
        epochs: Some(epochs),
        batch_size: 8,
        lr: 1e-2,
        seed: 3,
        schedule: LrSchedule::Step {
            every_epochs: 1.0,
            gamma: 0.5,
        },
        ..TrainConfig::default()
    }
}

fn trainer(cfg: TrainConfig, dir: &Path) -> TrainLoop<Toy> {
    TrainLoop::new(
        Toy,
        cfg,
        RunDir::new(dir),
        "{\"toy\":true}".into(),
        Device::flex(),
    )
}

fn loaders() -> (BatchLoader<ToySource, Batch>, BatchLoader<ToySource, Batch>) {
    (
        BatchLoader::new(ToySource(37), 8, collate),
        BatchLoader::new(ToySource(10), 8, collate),
    )
}

fn final_weights(dir: &Path) -> Vec<u8> {
    fs::read(RunDir::new(dir).last().model_path()).unwrap()
}

/// Runs `f` on a private one-thread rayon pool. burn's parallel reductions split work by what
/// rayon threads steal, so two tests sharing the global pool can sum in different orders and
/// differ in the last bit (seen: 1 failure in 4 runs); bit-for-bit comparisons need a pool of
/// their own.
pub(super) fn on_own_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(f)
}

/// The agent frame of the networks' tiny items: an origin away from (0, 0) and a turned
/// heading, so that a forecast left in the local frame shows.
pub(super) const TINY_FRAME: jalmtp_data::features::AgentFrame =
    jalmtp_data::features::AgentFrame {
        origin: [10.0, 20.0],
        heading: 0.5,
    };

/// The training part of the networks' tiny runs (`tests_jalmtp`, `tests_lanegcn`): `epochs`
/// epochs of batches of 4.
pub(super) fn tiny_training(epochs: usize, seed: u64) -> TrainConfig {
    TrainConfig {
        epochs: Some(epochs),
        batch_size: 4,
        seed,
        ..TrainConfig::default()
    }
}

/// `len` synthetic items of a network's tiny test set, item `i` made by `make(i, &config)`.
pub(super) struct Synthetic<C, I> {
    pub len: usize,
    pub config: C,
    pub make: fn(usize, &C) -> I,
}

impl<C: Send + Sync + 'static, I: Send + 'static> ItemSource for Synthetic<C, I> {
    type Item = I;
    fn len(&self) -> usize {
        self.len
    }
    fn get(&self, i: usize) -> std::result::Result<I, ItemError> {
        Ok((self.make)(i, &self.config))
    }
}

/// Fits `task` into `dir` on 8 training and 4 validation items of `make` (batches of 4, each
/// loader collating with a `collate()` of its own), the networks' tiny runs; `config_json` is
/// saved as the run's `config.json`.
pub(super) fn fit_synthetic<T, C, I, K>(
    task: T,
    training: TrainConfig,
    config_json: String,
    dir: &Path,
    resume: bool,
    (config, make): (C, fn(usize, &C) -> I),
    collate: impl Fn() -> K,
) -> Result<TrainOutcome>
where
    T: Task,
    C: Clone + Send + Sync + 'static,
    I: Send + 'static,
    K: Fn(Vec<I>) -> std::result::Result<T::Batch, String> + Send + Sync + 'static,
{
    let t = TrainLoop::new(
        task,
        training,
        RunDir::new(dir),
        config_json,
        Device::flex(),
    );
    let source = |len| Synthetic {
        len,
        config: config.clone(),
        make,
    };
    let tr = BatchLoader::new(source(8), 4, collate());
    let va = BatchLoader::new(source(4), 4, collate());
    t.fit(&tr, &va, resume, &mut ())
}

/// The checks both networks' tiny runs share: two epochs of two batches take 4 steps with a
/// finite loss and validation minFDE, and one epoch resumed for a second ends on the same
/// weights, to the bit, as two straight. `train(dir, epochs, resume)` runs one; `then` gets
/// the straight run's folder and outcome for the network's own checks. All under the RNG lock
/// and, for the bit-for-bit comparison, on a rayon pool of its own (see [`on_own_pool`]).
pub(super) fn trains_and_resumes_exactly(
    train: fn(&Path, usize, bool) -> TrainOutcome,
    then: impl FnOnce(&Path, &TrainOutcome) + Send,
) {
    let _rng = crate::rng_lock();
    on_own_pool(|| {
        let straight = tempfile::tempdir().unwrap();
        let out = train(straight.path(), 2, false);
        assert_eq!(out.state.step, 4);
        let r = &out.records[0];
        assert!(r.train_loss.is_finite());
        assert!(r.val_min_fde6.is_some_and(f64::is_finite));

        let split = tempfile::tempdir().unwrap();
        train(split.path(), 1, false);
        train(split.path(), 2, true);
        let w = |d: &Path| fs::read(RunDir::new(d).last().model_path()).unwrap();
        assert_eq!(w(split.path()), w(straight.path()));
        then(straight.path(), &out);
    });
}

/// The option an [`TrainError::InvalidOption`] names; panics on any other error.
pub(super) fn invalid_option(e: TrainError) -> &'static str {
    match e {
        TrainError::InvalidOption { option, .. } => option,
        other => panic!("expected InvalidOption, got {other:?}"),
    }
}

#[test]
fn two_epochs_equal_one_epoch_resume_one_epoch_bit_for_bit() {
    let _rng = crate::rng_lock();
    on_own_pool(two_epochs_equal_one_epoch_resume_one_epoch)
}

fn two_epochs_equal_one_epoch_resume_one_epoch() {
    let (tr, va) = loaders();
    let straight = tempfile::tempdir().unwrap();
    let out = trainer(cfg(2), straight.path())
        .fit(&tr, &va, false, &mut ())
        .unwrap();
    assert_eq!(out.state.epoch, 2);
    assert_eq!(out.state.step, 10);

    let split = tempfile::tempdir().unwrap();
    trainer(cfg(1), split.path())
        .fit(&tr, &va, false, &mut ())
        .unwrap();
    let once = final_weights(split.path());
    assert_ne!(
        once,
        final_weights(straight.path()),
        "one epoch must differ from two"
    );
    let out2 = trainer(cfg(2), split.path())
        .fit(&tr, &va, true, &mut ())
        .unwrap();
    assert_eq!(out2.state.step, 10);
    assert_eq!(final_weights(split.path()), final_weights(straight.path()));
    // Optimizer state equal too: the same step from both restored optimizers gives the same
    // weights (burnpack bytes are not compared: burn orders the record by a HashMap).
    let step_from = |d: &Path| {
        let run = RunDir::new(d);
        let t = trainer(cfg(2), d);
        let m = load_model_weights(t.fresh_model().unwrap(), &run.last().model_path()).unwrap();
        let mut o = run
            .last()
            .load_optimizer(burn::optim::AdamConfig::new().init())
            .unwrap();
        let (tr, _) = loaders();
        let b = tr.sequential(false).next().unwrap().batch.unwrap();
        let loss = Toy.loss(&m, &b).unwrap().total;
        let g = burn::optim::GradientsParams::from_grads(loss.backward(), &m);
        let m = o.step(1e-2, m, g);
        model_to_safetensors(&m).unwrap()
    };
    assert_eq!(step_from(split.path()), step_from(straight.path()));
    // The logs agree except for timings.
    let strip = |d: &Path| {
        RunDir::new(d)
            .metrics()
            .read()
            .unwrap()
            .into_iter()
            .map(|r| (r.epoch, r.step, r.train_loss, r.lr, r.val_min_fde6))
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(split.path()), strip(straight.path()));
}

#[test]
fn resume_mid_epoch_after_a_step_budget_is_exact() {
    let _rng = crate::rng_lock();
    on_own_pool(resume_mid_epoch_after_a_step_budget)
}

fn resume_mid_epoch_after_a_step_budget() {
    let (tr, va) = loaders();
    let straight = tempfile::tempdir().unwrap();
    trainer(cfg(2), straight.path())
        .fit(&tr, &va, false, &mut ())
        .unwrap();

    let split = tempfile::tempdir().unwrap();
    let mut c = cfg(2);
    c.max_steps = Some(3);
    let out = trainer(c, split.path())
        .fit(&tr, &va, false, &mut ())
        .unwrap();
    assert!(out.stopped_by_time);
    assert_eq!(
        (out.state.epoch, out.state.batch_in_epoch, out.state.step),
        (0, 3, 3)
    );
    assert!(out.records[0].partial);
    trainer(cfg(2), split.path())
        .fit(&tr, &va, true, &mut ())
        .unwrap();
    assert_eq!(final_weights(split.path()), final_weights(straight.path()));
}

#[test]
fn training_learns_and_writes_the_run_folder() {
    let _rng = crate::rng_lock();
    let (tr, va) = loaders();
    let dir = tempfile::tempdir().unwrap();
    let mut c = cfg(6);
    c.schedule = LrSchedule::Constant;
    let out = trainer(c, dir.path())
        .fit(&tr, &va, false, &mut ())
        .unwrap();
    let first = out.records.first().unwrap();
    let last = out.records.last().unwrap();
    assert!(
        last.train_loss < 0.5 * first.train_loss,
        "{first:?} {last:?}"
    );
    let run = RunDir::new(dir.path());
    assert_eq!(
        fs::read_to_string(run.config_path()).unwrap(),
        "{\"toy\":true}"
    );
    assert!(run.last().config_path().exists());
    let best = load_checkpoint_state(&run.best()).unwrap();
    let best_fde = out
        .records
        .iter()
        .filter_map(|r| r.val_min_fde6)
        .fold(f64::INFINITY, f64::min);
    assert_eq!(best.best_val_min_fde6, Some(best_fde));
    let csv = fs::read_to_string(run.metrics().csv_path()).unwrap();
    assert!(csv.starts_with("epoch,step,train_loss,"), "{csv}");
    assert_eq!(csv.lines().count(), 7);
    // No staging folders left behind.
    let leftovers: Vec<_> = fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn refuses_to_overwrite_a_run_and_to_resume_nothing() {
    let _rng = crate::rng_lock();
    let (tr, va) = loaders();
    let dir = tempfile::tempdir().unwrap();
    let e = trainer(cfg(1), dir.path())
        .fit(&tr, &va, true, &mut ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("nothing to resume"), "{e}");
    trainer(cfg(1), dir.path())
        .fit(&tr, &va, false, &mut ())
        .unwrap();
    let e = trainer(cfg(1), dir.path())
        .fit(&tr, &va, false, &mut ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("--resume"), "{e}");
}

#[test]
fn resume_with_corrupt_checkpoint_is_a_clear_error() {
    let _rng = crate::rng_lock();
    let (tr, va) = loaders();
    let dir = tempfile::tempdir().unwrap();
    trainer(cfg(1), dir.path())
        .fit(&tr, &va, false, &mut ())
        .unwrap();
    let model = RunDir::new(dir.path()).last().model_path();
    let bytes = fs::read(&model).unwrap();
    fs::write(&model, &bytes[..bytes.len() - 10]).unwrap();
    let e = trainer(cfg(2), dir.path())
        .fit(&tr, &va, true, &mut ())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("model.safetensors") && e.contains("corrupt"),
        "{e}"
    );
}

#[test]
fn empty_training_set_and_bad_config_are_errors() {
    let _rng = crate::rng_lock();
    let va = BatchLoader::new(ToySource(10), 8, collate);
    let empty = BatchLoader::new(ToySource(0), 8, collate);
    let dir = tempfile::tempdir().unwrap();
    let e = trainer(cfg(1), dir.path())
        .fit(&empty, &va, false, &mut ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("no batch"), "{e}");
    let mut c = cfg(1);
    c.lr = -1.0;
    let (tr, va) = loaders();
    let e = trainer(c, dir.path())
        .fit(&tr, &va, false, &mut ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("lr"), "{e}");
}

struct PanickingSource;

impl ItemSource for PanickingSource {
    type Item = Item;
    fn len(&self) -> usize {
        16
    }
    fn get(&self, i: usize) -> std::result::Result<Item, ItemError> {
        if i == 9 {
            panic!("not yet implemented: features")
        }
        ToySource(16).get(i)
    }
}

#[test]
fn a_panicking_loader_is_an_error_not_a_short_epoch() {
    let _rng = crate::rng_lock();
    let tr = BatchLoader::new(PanickingSource, 8, collate);
    let va = BatchLoader::new(ToySource(4), 8, collate);
    let dir = tempfile::tempdir().unwrap();
    let e = trainer(cfg(1), dir.path())
        .fit(&tr, &va, false, &mut ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("panicked") && e.contains("features"), "{e}");
}

/// The toy items with a NaN in the history of item `bad`: a feature gone wrong.
struct NanSource {
    len: usize,
    bad: usize,
}

impl ItemSource for NanSource {
    type Item = Item;
    fn len(&self) -> usize {
        self.len
    }
    fn get(&self, i: usize) -> std::result::Result<Item, ItemError> {
        let (mut h, f) = ToySource(self.len).get(i)?;
        if i == self.bad {
            h[0] = f32::NAN;
        }
        Ok((h, f))
    }
    fn id(&self, i: usize) -> String {
        format!("toy-{i}")
    }
}

/// A NaN loss stops the run with the step, the epoch and the batch's item ids, before any
/// optimizer step or checkpoint: the last checkpoint is the one of the last good epoch.
#[test]
fn a_non_finite_loss_names_the_step_and_the_batch_and_keeps_the_checkpoint() {
    let _rng = crate::rng_lock();
    let dir = tempfile::tempdir().unwrap();
    let va = BatchLoader::new(ToySource(4), 8, collate);
    let clean = BatchLoader::new(ToySource(16), 8, collate);
    trainer(cfg(1), dir.path())
        .fit(&clean, &va, false, &mut ())
        .unwrap();
    let good = final_weights(dir.path());
    let state_path = RunDir::new(dir.path()).last().state_path();
    let good_state = fs::read(&state_path).unwrap();

    let bad = BatchLoader::new(NanSource { len: 16, bad: 11 }, 8, collate);
    let e = trainer(cfg(2), dir.path())
        .fit(&bad, &va, true, &mut ())
        .unwrap_err();
    let TrainError::NonFiniteLoss {
        step,
        epoch,
        value,
        scenarios,
    } = &e
    else {
        panic!("expected NonFiniteLoss, got {e}");
    };
    // Epoch 2's order is a seeded shuffle: the NaN item lands in its first or second batch.
    assert!(*step == 2 || *step == 3, "{e}");
    assert_eq!(*epoch, 2);
    assert!(value.is_nan());
    assert_eq!(scenarios.len(), 8);
    assert!(scenarios.iter().any(|s| s == "toy-11"), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("toy-11") && msg.contains(&format!("step {step}")),
        "{msg}"
    );
    assert_eq!(
        final_weights(dir.path()),
        good,
        "the last good weights are kept"
    );
    assert_eq!(fs::read(&state_path).unwrap(), good_state);
}
