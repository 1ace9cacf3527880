//! The training loop: Adam, global-norm clipping, LR schedule, validation each epoch, the
//! metrics log, best/last checkpoints and exact resume.

use std::sync::Arc;
use std::time::Instant;

use burn::module::Module;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};

use super::clip::clip_global_norm;
use super::loader::{BatchLoader, ItemSource};
use super::val::ValPredictions;
use super::val::{ValAccumulator, ValMetrics};
use crate::network::LossTerms;
use crate::run_config::TrainConfig;
use crate::run_folder::{
    EpochRecord, Result, RunDir, TrainError, TrainState, load_checkpoint_state, load_model_weights,
    save_checkpoint, stable_param_ids, write_atomic,
};

/// The loss of one batch: the total to minimise and its parts for the log (eqs. 9-12 + L_wp
/// for JAL-MTP; a task without some part leaves it `None`).
#[derive(Debug)]
pub struct LossParts {
    /// Scalar total loss `[1]`, on the autodiff device.
    pub total: Tensor<1>,
    /// The terms' values.
    pub terms: LossTerms<Option<f64>>,
}

/// The device `model`'s parameters live on (a task's loss builds its inputs there).
pub(super) fn model_device(model: &impl Module) -> Result<Device> {
    model
        .devices()
        .into_iter()
        .next()
        .ok_or(TrainError::NoParameters)
}

/// What the loop trains: a model, its loss on a batch, and its top-K prediction (validation).
pub trait Task: Send + Sync + 'static {
    /// The network.
    type Model: Module + 'static;
    /// A batch of training data.
    type Batch: Send + 'static;
    /// Builds a freshly initialised model on `device` (the loop seeds the device first).
    fn init_model(&self, device: &Device) -> Result<Self::Model>;
    /// Loss of `model` on `batch` (forward on the autodiff device).
    fn loss(&self, model: &Self::Model, batch: &Self::Batch) -> Result<LossParts>;
    /// Top-K predictions with ground truth for validation (`model` is in inference mode).
    fn predict(&self, model: &Self::Model, batch: &Self::Batch) -> Result<ValPredictions>;
    /// Loss values and gradients of one step, the batch split into `parts` parts
    /// ([`TrainConfig::parts`]; a task may ignore it). The default is [`Task::loss`] and one
    /// backward pass; JAL-MTP runs the parts on threads (`step::gradients_in_parts`). When the
    /// loss is not finite the gradients may be empty: the loop stops before stepping.
    fn gradients(
        &self,
        model: &Self::Model,
        batch: &Self::Batch,
        parts: usize,
    ) -> Result<StepGrads> {
        let _ = parts;
        let parts = self.loss(model, batch)?;
        let loss: f64 = parts.total.clone().into_scalar::<f64>();
        let grads = if loss.is_finite() {
            GradientsParams::from_grads(parts.total.backward(), model)
        } else {
            GradientsParams::new()
        };
        Ok(StepGrads {
            grads,
            loss,
            terms: parts.terms,
        })
    }
}

/// Gradients and loss values of one step.
#[derive(Debug)]
pub struct StepGrads {
    /// Gradients of the total loss, by parameter.
    pub grads: GradientsParams,
    /// Total loss value.
    pub loss: f64,
    /// The terms' values.
    pub terms: LossTerms<Option<f64>>,
}

/// Progress of one optimizer step (for progress bars).
#[derive(Debug, Clone, Copy)]
pub struct StepInfo {
    /// Epoch (1-based).
    pub epoch: usize,
    /// Batch position in the epoch (1-based).
    pub batch: usize,
    /// Batches per epoch.
    pub batches_per_epoch: usize,
    /// Global step after this one.
    pub step: u64,
    /// Loss of this batch.
    pub loss: f64,
    /// Learning rate used.
    pub lr: f64,
    /// Gradient norm before clipping.
    pub grad_norm: f64,
    /// Scenarios per second since the epoch (session) began.
    pub scenarios_per_s: f64,
}

/// Receives progress; the CLI draws a progress bar with it.
pub trait TrainObserver {
    /// After every optimizer step.
    fn on_step(&mut self, _info: &StepInfo) {}
    /// After every logged epoch record (validation included).
    fn on_epoch(&mut self, _record: &EpochRecord) {}
    /// While validating: batches done, batches in total.
    fn on_validate(&mut self, _done: usize, _total: usize) {}
}

impl TrainObserver for () {}

/// Why training stopped and where it stands.
#[derive(Debug, Clone)]
pub struct TrainOutcome {
    /// Final state (also in `last/state.json`).
    pub state: TrainState,
    /// Records logged by this session.
    pub records: Vec<EpochRecord>,
    /// Whether the time budget (or `max_steps`) ended the session.
    pub stopped_by_time: bool,
}

/// Trains a [`Task`] into a [`RunDir`].
pub struct TrainLoop<T: Task> {
    task: Arc<T>,
    cfg: TrainConfig,
    run: RunDir,
    config_json: String,
    device: Device,
    init: Option<std::path::PathBuf>,
}

impl<T: Task> TrainLoop<T> {
    /// A trainer writing to `run`; `config_json` is the run config saved as `config.json`
    /// (in the run folder and every checkpoint). `device` is the plain device (the loop adds
    /// autodiff).
    pub fn new(
        task: T,
        cfg: TrainConfig,
        run: RunDir,
        config_json: String,
        device: Device,
    ) -> Self {
        TrainLoop {
            task: Arc::new(task),
            cfg,
            run,
            config_json,
            device,
            init: None,
        }
    }

    /// Starts a new run from the weights in `weights` (a `model.safetensors` of a model of the
    /// same shapes, e.g. another run's best checkpoint) instead of a fresh initialisation; the
    /// optimizer state, schedule and step counter start anew. Ignored by `--resume`, which
    /// continues from the run's own last checkpoint.
    pub fn with_init(mut self, weights: std::path::PathBuf) -> Self {
        self.init = Some(weights);
        self
    }

    /// The task.
    pub fn task(&self) -> &T {
        &self.task
    }

    /// A model initialised from the config's seed, with stable parameter ids.
    pub fn fresh_model(&self) -> Result<T::Model> {
        let device = self.device.clone().autodiff();
        device.seed(self.cfg.seed);
        Ok(stable_param_ids(self.task.init_model(&device)?))
    }

    fn validate<V: ItemSource>(
        &self,
        model: &T::Model,
        val: &BatchLoader<V, T::Batch>,
        observer: &mut dyn TrainObserver,
    ) -> Result<Option<ValMetrics>> {
        let inference = model.valid();
        let mut acc = ValAccumulator::new();
        let total = val.batches_per_epoch();
        for (i, lb) in val.sequential(self.cfg.prefetch).enumerate() {
            if let Some(f) = lb.failure {
                return Err(TrainError::LoaderFailed {
                    role: "validation",
                    message: f,
                });
            }
            for (idx, why) in &lb.skipped {
                tracing::warn!(index = idx, reason = %why, "validation item skipped");
            }
            if let Some(b) = lb.batch {
                acc.update(&self.task.predict(&inference, &b)?);
            }
            observer.on_validate(i + 1, total);
        }
        Ok(acc.finish())
    }

    /// The model, optimizer and state to start from: the run's last checkpoint on `resume`
    /// (the seed's initialisation when it was stopped before its first one), else a fresh
    /// model (or the `with_init` weights) in a folder that holds no run yet.
    fn start(&self, resume: bool) -> Result<(T::Model, ModuleOptimizer, TrainState)> {
        let mut model = self.fresh_model()?;
        let mut optim = self.cfg.adam();
        let mut state = TrainState::new(self.cfg.seed);
        if resume {
            self.run.last().recover()?;
            self.run.best().recover()?;
            match self.run.last().resolve() {
                Some(ck) => {
                    state = load_checkpoint_state(&ck)?;
                    model = load_model_weights(model, &ck.model_path())?;
                    optim = ck.load_optimizer(optim)?;
                    self.run.metrics().truncate_after(state.step)?;
                }
                // The run was stopped (killed) before its first checkpoint: its config is
                // there, so resuming starts it again from the seed, as it began.
                None if self.run.config_path().is_file() => {
                    tracing::warn!(
                        run = %self.run.root.display(),
                        "no checkpoint yet: the run starts again from step 0"
                    );
                    self.run.metrics().truncate_after(0)?;
                }
                None => {
                    return Err(TrainError::Missing {
                        path: self.run.last().dir,
                        hint: "nothing to resume: train without --resume first".into(),
                    });
                }
            }
        } else if RunDir::is_run(&self.run.root) {
            return Err(TrainError::RunExists {
                path: self.run.root.clone(),
            });
        } else if let Some(init) = &self.init {
            model = load_model_weights(model, init)?;
        }
        Ok((model, optim, state))
    }

    /// One optimizer step on `batch` at learning rate `lr`: the loss values and the gradient
    /// norm before clipping. A non-finite loss stops before the step (`ids` name the batch).
    fn step(
        &self,
        model: T::Model,
        optim: &mut ModuleOptimizer,
        batch: &T::Batch,
        lr: f64,
        at: (u64, usize, &[String]),
    ) -> Result<(T::Model, StepGrads, f64)> {
        let mut parts = self
            .task
            .gradients(&model, batch, self.cfg.parts_on(&self.device))?;
        let (step, epoch, ids) = at;
        if !parts.loss.is_finite() {
            return Err(TrainError::NonFiniteLoss {
                step,
                epoch,
                value: parts.loss,
                scenarios: ids.to_vec(),
            });
        }
        let mut grads = std::mem::replace(&mut parts.grads, GradientsParams::new());
        let grad_norm = match self.cfg.grad_clip_norm {
            Some(c) => clip_global_norm(&model, &mut grads, c),
            None => f64::NAN,
        };
        Ok((optim.step(lr, model, grads), parts, grad_norm))
    }

    /// Checks the config and that the training set yields a batch, then opens the run folder:
    /// a fresh model (or the `--init` weights) or the `last/` checkpoint when resuming, with the
    /// run's `config.json` written.
    fn prepare<S: ItemSource>(
        &self,
        train: &BatchLoader<S, T::Batch>,
        resume: bool,
    ) -> Result<(T::Model, ModuleOptimizer, TrainState)> {
        self.cfg.validate()?;
        if train.batches_per_epoch() == 0 {
            return Err(TrainError::NoBatch {
                scenarios: train.len(),
                batch_size: train.batch_size(),
                drop_last: self.cfg.drop_last,
            });
        }
        std::fs::create_dir_all(&self.run.root).map_err(|e| TrainError::io(&self.run.root, e))?;
        let started = self.start(resume)?;
        write_atomic(&self.run.config_path(), self.config_json.as_bytes())?;
        Ok(started)
    }

    /// Trains from scratch (`resume = false`; the run folder must not hold a run yet) or
    /// continues the run in the folder exactly where its `last/` checkpoint stopped
    /// (`resume = true`): same data order, optimizer moments, LR schedule and step counter.
    pub fn fit<S: ItemSource, V: ItemSource>(
        &self,
        train: &BatchLoader<S, T::Batch>,
        val: &BatchLoader<V, T::Batch>,
        resume: bool,
        observer: &mut dyn TrainObserver,
    ) -> Result<TrainOutcome> {
        let (mut model, mut optim, mut state) = self.prepare(train, resume)?;
        let bpe = train.batches_per_epoch();
        let session = Instant::now();
        let seconds_before = state.seconds;
        let budget = self.cfg.minutes.map(|m| m * 60.0);
        let mut records = Vec::new();
        let mut stopped_by_time = false;
        let mut lr = self.cfg.lr;

        let out_of_budget = |step: u64| {
            budget.is_some_and(|b| session.elapsed().as_secs_f64() >= b)
                || self.cfg.max_steps.is_some_and(|m| step >= m)
        };
        while self.cfg.epochs.is_none_or(|e| state.epoch < e) {
            if out_of_budget(state.step) {
                stopped_by_time = true;
                break;
            }
            let epoch = state.epoch; // 0-based epoch in progress
            let epoch_start = Instant::now();
            let mut tally = EpochTally::default();
            for lb in train.epoch(
                state.shuffle_seed,
                epoch,
                state.batch_in_epoch,
                self.cfg.prefetch,
            ) {
                if out_of_budget(state.step) {
                    stopped_by_time = true;
                    break;
                }
                if let Some(f) = lb.failure {
                    return Err(TrainError::LoaderFailed {
                        role: "training",
                        message: f,
                    });
                }
                tally.skipped += lb.skipped.len();
                for (idx, why) in &lb.skipped {
                    tracing::warn!(index = idx, reason = %why, "training item skipped");
                }
                if let Some(batch) = lb.batch {
                    lr = self.cfg.schedule.lr(
                        self.cfg.lr,
                        state.step as f64 / bpe as f64,
                        self.cfg.epochs,
                    );
                    let at = (state.step, epoch + 1, lb.ids.as_slice());
                    let (next, parts, grad_norm) = self.step(model, &mut optim, &batch, lr, at)?;
                    model = next;
                    state.step += 1;
                    tally.scenarios += lb.size;
                    tally.add(&parts);
                    observer.on_step(&StepInfo {
                        epoch: epoch + 1,
                        batch: lb.position + 1,
                        batches_per_epoch: bpe,
                        step: state.step,
                        loss: parts.loss,
                        lr,
                        grad_norm,
                        scenarios_per_s: tally.scenarios as f64
                            / epoch_start.elapsed().as_secs_f64().max(1e-9),
                    });
                }
                state.batch_in_epoch = lb.position + 1;
            }
            if !stopped_by_time && state.batch_in_epoch < bpe {
                // Defensive: the loader yields every batch unless it failed (handled above).
                return Err(TrainError::EpochCutShort {
                    epoch: epoch + 1,
                    done: state.batch_in_epoch,
                    expected: bpe,
                });
            }
            if tally.counts[0] == 0 && stopped_by_time {
                // The budget ran out before this epoch's first step: nothing new to log or save.
                break;
            }
            let partial = state.batch_in_epoch < bpe;
            if !partial {
                state.epoch += 1;
                state.batch_in_epoch = 0;
            }
            let epoch_secs = epoch_start.elapsed().as_secs_f64();
            let done = self.cfg.epochs.is_some_and(|e| state.epoch >= e) || stopped_by_time;
            let val_metrics =
                if (!partial && state.epoch.is_multiple_of(self.cfg.val_every_epochs)) || done {
                    self.validate(&model, val, observer)?
                } else {
                    None
                };
            state.seconds = seconds_before + session.elapsed().as_secs_f64();
            let rec = tally.record(epoch + 1, &state, lr, val_metrics, epoch_secs, partial);
            self.save(&model, &optim, &mut state, &rec, val_metrics)?;
            observer.on_epoch(&rec);
            records.push(rec);
            if stopped_by_time {
                break;
            }
        }
        Ok(TrainOutcome {
            state,
            records,
            stopped_by_time,
        })
    }

    /// Logs `rec`, then writes the best checkpoint (when `val` improved on it) and the last.
    /// Log first, then checkpoint: a crash in between is repaired on resume, which drops log
    /// rows newer than the checkpoint.
    fn save(
        &self,
        model: &T::Model,
        optim: &ModuleOptimizer,
        state: &mut TrainState,
        rec: &EpochRecord,
        val: Option<ValMetrics>,
    ) -> Result<()> {
        self.run.metrics().append(rec)?;
        if let Some(m) = val
            && state.best_val_min_fde6.is_none_or(|b| m.min_fde6 < b)
        {
            state.best_val_min_fde6 = Some(m.min_fde6);
            state.best_epoch = Some(rec.epoch);
            save_checkpoint(&self.run.best().dir, model, optim, state, &self.config_json)?;
        }
        save_checkpoint(&self.run.last().dir, model, optim, state, &self.config_json)
    }
}

/// Sums of one epoch's loss values (total, reg, lane, traj, wp) for its log record.
#[derive(Default)]
struct EpochTally {
    sums: [f64; 5],
    counts: [usize; 5],
    scenarios: usize,
    skipped: usize,
}

impl EpochTally {
    fn add(&mut self, p: &StepGrads) {
        let [reg, lane, traj, wp] = p.terms.into_array();
        for (i, v) in [Some(p.loss), reg, lane, traj, wp].into_iter().enumerate() {
            if let Some(v) = v {
                self.sums[i] += v;
                self.counts[i] += 1;
            }
        }
    }

    fn mean(&self, i: usize) -> Option<f64> {
        (self.counts[i] > 0).then(|| self.sums[i] / self.counts[i] as f64)
    }

    fn record(
        &self,
        epoch: usize,
        state: &TrainState,
        lr: f64,
        val: Option<ValMetrics>,
        epoch_secs: f64,
        partial: bool,
    ) -> EpochRecord {
        EpochRecord {
            epoch,
            step: state.step,
            train_loss: self.mean(0).unwrap_or(f64::NAN),
            train_loss_reg: self.mean(1),
            train_loss_lane: self.mean(2),
            train_loss_traj: self.mean(3),
            train_loss_wp: self.mean(4),
            lr,
            val_min_ade1: val.map(|m| m.min_ade1),
            val_min_fde1: val.map(|m| m.min_fde1),
            val_min_ade6: val.map(|m| m.min_ade6),
            val_min_fde6: val.map(|m| m.min_fde6),
            val_mr6: val.map(|m| m.mr6),
            val_brier_min_fde6: val.map(|m| m.brier_min_fde6),
            seconds: state.seconds,
            scenarios_per_s: Some(self.scenarios as f64 / epoch_secs.max(1e-9)),
            skipped: self.skipped,
            partial,
        }
    }
}
