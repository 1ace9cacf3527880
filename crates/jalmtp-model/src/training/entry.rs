//! The one way to train each network on datasets ([`train_jalmtp`], [`train_lanegcn`]): what
//! `jalmtp train`, `jalmtp demo` and the experiment commands call, so loaders, trainer and
//! temperature fit are wired in one place ([`NetworkTraining`], the body both share), and each
//! run config's [`NetworkRunConfig`] (here rather than beside the config types, because its
//! `init_from` reads a trained run through `ModelPredictor`, which reads those config types).

use std::path::{Path, PathBuf};

use burn::tensor::Device;
use jalmtp_data::{Dataset, Protocol};

use super::jalmtp::{JalMtpRunConfig, JalMtpTask};
use super::lanegcn::{LaneGcnRunConfig, LaneGcnTask, collate_actor_maps};
use super::loader::{BatchLoader, Mix};
use super::network::NetworkRunConfig;
use super::options::{TrainOptions, TrainReport};
use super::sources::{DatasetSource, Featurizer};
use super::train_loop::{Task, TrainLoop, TrainObserver};
use crate::inference::ModelPredictor;
use crate::inference::temperature::fit_best_temperature;
use crate::run_config::TrainConfig;
use crate::run_folder::{
    CHECKPOINT_MODEL, Network, Result, RunDir, TrainError, check_finite_weights,
    interpolate_weights, load_model_weights, model_to_safetensors, read_json,
    rewrite_checkpoint_files, write_atomic,
};

/// The copy of the `--init` weights a run with `training.init_interpolation` keeps in its
/// folder, so that a resumed run (and anyone checking it) interpolates with the same weights.
pub const INIT_WEIGHTS: &str = "init.safetensors";

/// The best checkpoint's own weights, kept beside the interpolated `model.safetensors` (and
/// listed in its manifest): their presence says the interpolation is done.
pub const FINETUNED_WEIGHTS: &str = "finetuned.safetensors";

/// Trains JAL-MTP with `config` on `train`, validating on `val` each epoch, into the run
/// folder `out` (`config.json`, `metrics.csv`/`.jsonl`, `best/`, `last/`).
///
/// The config is validated and both datasets' first scenario must be of its protocol and have
/// the observed and future steps it needs before step 0 (a run whose every batch fails would otherwise report
/// a NaN loss instead of the reason). `observer` receives progress (`&mut ()` for none).
///
/// A config without `training.parts` gets the machine's ([`super::TrainConfig::machine_parts`]
/// on `options.device`), and the run's `config.json` records the number: the weights depend on
/// it, never on the thread count, so a resume on another machine continues the same run.
///
/// With `training.init_interpolation` (WiSE-FT; it needs `options.init_weights` on a fresh
/// run) the init weights are copied into the run folder ([`INIT_WEIGHTS`]) before step 0,
/// and at the end the best checkpoint's weights are interpolated with them (its own kept as
/// [`FINETUNED_WEIGHTS`]) before the temperature is fitted on the result.
pub fn train_jalmtp(
    config: &JalMtpRunConfig,
    train: Dataset,
    val: Dataset,
    out: &Path,
    options: &TrainOptions,
    observer: &mut dyn TrainObserver,
) -> Result<TrainReport> {
    config.validate()?;
    let device = options.device.device()?;
    let mut config = config.clone();
    config.training.parts = Some(config.training.parts_on(&device));
    let config = &config;
    let spec = NetworkTraining {
        name: "JAL-MTP",
        make_task: || JalMtpTask::new(config.model.clone(), config.inference),
        features: config.feature_config(),
        collate: super::jalmtp::collate_features,
        fit_temperature: options.fit_temperature && config.model.selectors,
        parts: config.training.parts,
    };
    spec.run(config, (train, val), out, options, &device, observer)
}

/// What differs between the networks' training entries ([`train_jalmtp`],
/// [`super::train_lanegcn`]); [`NetworkTraining::run`] is the rest, the same for both.
pub(super) struct NetworkTraining<M, F, C> {
    /// The network's name in the log.
    pub name: &'static str,
    /// Makes the network's task (for the loop, and again for the interpolation).
    pub make_task: M,
    /// Turns one scenario into the network's input.
    pub features: F,
    /// Makes the batch collation from the feature config.
    pub collate: C,
    /// Whether the score temperature is fitted on the best checkpoint.
    pub fit_temperature: bool,
    /// Batch parts, for the log (JAL-MTP's; `None` where the network does not split).
    pub parts: Option<usize>,
}

impl<M, F, C> NetworkTraining<M, F, C> {
    /// Trains on `data` (training, validation) into `out` with the loop, the checkpoints,
    /// `training.data_shares`, `training.init_interpolation` and the temperature fit, after
    /// checking that both datasets fit `config`'s protocol and lengths; `config` is saved as
    /// the run's `config.json`.
    pub fn run<T, K>(
        self,
        config: &impl super::network::NetworkRunConfig,
        (train, val): (Dataset, Dataset),
        out: &Path,
        options: &TrainOptions,
        device: &burn::tensor::Device,
        observer: &mut dyn TrainObserver,
    ) -> Result<TrainReport>
    where
        T: Task,
        M: Fn() -> T,
        F: Featurizer + Clone,
        C: Fn(F) -> K,
        K: Fn(Vec<F::Features>) -> std::result::Result<T::Batch, String> + Send + Sync + 'static,
    {
        let t = config.training();
        check_fits(&train, "training", config.lengths(), config.protocol())?;
        check_fits(&val, "validation", config.lengths(), config.protocol())?;
        let feats = &self.features;
        let mix = training_mix(&train, t)?;
        let train_loader = BatchLoader::new(
            DatasetSource::new(train, feats.clone()),
            t.batch_size,
            (self.collate)(feats.clone()),
        )
        .drop_last(t.drop_last)
        .limit(t.max_train_scenarios)
        .mix(mix);
        let val_loader = BatchLoader::new(
            DatasetSource::new(val.clone(), feats.clone()),
            t.batch_size,
            (self.collate)(feats.clone()),
        )
        .limit(t.max_val_scenarios);
        tracing::info!(
            train = train_loader.len(),
            val = val_loader.len(),
            batches_per_epoch = train_loader.batches_per_epoch(),
            device = %options.device,
            parts = self.parts,
            out = %out.display(),
            "training {}", self.name
        );
        let json = serde_json::to_string_pretty(config)
            .map_err(TrainError::json(RunDir::new(out).config_path()))?;
        let mut trainer = TrainLoop::new(
            (self.make_task)(),
            t.clone(),
            RunDir::new(out),
            json,
            device.clone(),
        );
        if let Some(w) = &options.init_weights {
            trainer = trainer.with_init(w.clone());
        }
        if t.init_interpolation.is_some() && !options.resume {
            keep_init_weights(out, options.init_weights.as_deref())?;
        }
        let outcome = trainer.fit(&train_loader, &val_loader, options.resume, observer)?;
        let interpolated = match t.init_interpolation {
            Some(alpha) => {
                interpolate_best(out, &(self.make_task)(), device, alpha)?.then_some(alpha)
            }
            None => None,
        };
        let temperature = if self.fit_temperature {
            fit_best_temperature(out, &val, t.max_val_scenarios, device)?
        } else {
            None
        };
        Ok(TrainReport {
            outcome,
            temperature,
            interpolated,
        })
    }
}

/// Copies the init weights into the run folder as [`INIT_WEIGHTS`] (an error without them:
/// there is nothing to interpolate with).
pub(super) fn keep_init_weights(out: &Path, init: Option<&Path>) -> Result<()> {
    let Some(init) = init else {
        return Err(TrainError::InvalidOption {
            option: "init_interpolation",
            message: "interpolates with the weights the run starts from: give --init".into(),
        });
    };
    if RunDir::is_run(out) {
        // Checked here as well as by the loop: the copy must not replace an older run's.
        return Err(TrainError::RunExists {
            path: out.to_path_buf(),
        });
    }
    let bytes = std::fs::read(init).map_err(|e| TrainError::io(init, e))?;
    check_finite_weights(&bytes, init)?;
    std::fs::create_dir_all(out).map_err(|e| TrainError::io(out, e))?;
    write_atomic(&out.join(INIT_WEIGHTS), &bytes)
}

/// Replaces the weights of the run's best checkpoint by `(1 - alpha) * init + alpha * best`
/// (the init weights from [`INIT_WEIGHTS`]), keeping the best's own as [`FINETUNED_WEIGHTS`]
/// in the same swap; `task` builds the network (either: the interpolation is parameter by
/// parameter). `false` when there is no best checkpoint or it is already interpolated (a
/// resumed run that found no better checkpoint); a new best written by the loop is a new
/// folder without [`FINETUNED_WEIGHTS`].
pub(super) fn interpolate_best<T: Task>(
    out: &Path,
    task: &T,
    device: &burn::tensor::Device,
    alpha: f64,
) -> Result<bool> {
    let Some(best) = RunDir::new(out).best().resolve() else {
        return Ok(false);
    };
    if best.dir.join(FINETUNED_WEIGHTS).exists() {
        return Ok(false);
    }
    let init_path = out.join(INIT_WEIGHTS);
    if !init_path.exists() {
        return Err(TrainError::Missing {
            path: init_path,
            hint: "training.init_interpolation interpolates with the init weights the run \
                   copied when it started; start the run again with --init"
                .into(),
        });
    }
    let init = load_model_weights(task.init_model(device)?, &init_path)?;
    let tuned_path = best.model_path();
    let tuned_bytes = std::fs::read(&tuned_path).map_err(|e| TrainError::io(&tuned_path, e))?;
    let tuned = load_model_weights(task.init_model(device)?, &tuned_path)?;
    let mixed = interpolate_weights(tuned, &init, &init_path, alpha)?;
    let bytes = model_to_safetensors(&mixed)?;
    tracing::info!(alpha, checkpoint = %best.dir.display(), "interpolated the best weights with the init weights (WiSE-FT)");
    rewrite_checkpoint_files(
        &best.dir,
        &[
            (CHECKPOINT_MODEL, &bytes),
            (FINETUNED_WEIGHTS, &tuned_bytes),
        ],
    )?;
    Ok(true)
}

/// The run config and weights file of the run folder or checkpoint `path`, to start a new
/// run from ([`TrainOptions::init_weights`]); the score temperature is reset to 1, as a new
/// run fits its own.
pub fn init_from(path: &Path) -> Result<(JalMtpRunConfig, PathBuf)> {
    let (mut cfg, weights) = init_run_from(path, ModelPredictor::jalmtp_config)?;
    cfg.inference.score_temperature = 1.0;
    Ok((cfg, weights))
}

/// The run config of the run folder or checkpoint `path`, as `config_of` reads it from the
/// loaded predictor (`None`: a run of another network than `C`'s), and its weights file: what
/// [`init_from`] and [`init_lanegcn_from`] share.
fn init_run_from<C: NetworkRunConfig>(
    path: &Path,
    config_of: impl Fn(&ModelPredictor) -> Option<&C>,
) -> Result<(C, PathBuf)> {
    let p = ModelPredictor::load(path)?;
    let mut cfg = config_of(&p).cloned().ok_or(TrainError::WrongNetwork {
        what: match C::NETWORK {
            Network::JalMtp => "--init with a JAL-MTP config",
            Network::LaneGcn => "--init with a LaneGCN config",
        },
        needed: C::NETWORK.name(),
        found: p.network().name(),
    })?;
    // How the init run started (from other weights) is not how a run from it starts.
    cfg.training_mut().init_interpolation = None;
    Ok((cfg, p.weights().to_path_buf()))
}

/// The [`Mix`] of `config.data_shares` over the folders `train` combines.
pub(super) fn training_mix(train: &Dataset, config: &super::TrainConfig) -> Result<Option<Mix>> {
    let Some(shares) = &config.data_shares else {
        return Ok(None);
    };
    if config.max_train_scenarios.is_some() {
        return Err(TrainError::InvalidOption {
            option: "data_shares",
            message: "cannot be combined with max_train_scenarios".into(),
        });
    }
    Mix::new(&train.part_lengths(), shares)
        .map(Some)
        .map_err(|message| TrainError::InvalidOption {
            option: "data_shares",
            message,
        })
}

/// Errors unless the first scenario of `ds` is of `protocol` (when the run has one) and has
/// the `(observed, future)` steps a run config needs.
pub(super) fn check_fits(
    ds: &Dataset,
    role: &'static str,
    steps: (usize, usize),
    protocol: Option<jalmtp_data::Protocol>,
) -> Result<()> {
    let Some(entry) = ds.entries.first() else {
        return Err(TrainError::EmptyDataset { role });
    };
    let path = entry.scenario_path.clone();
    let s = ds.load(0).map_err(|source| TrainError::Scenario {
        path: path.clone(),
        source,
    })?;
    if let Some(p) = protocol {
        p.check_scenario(&s)?;
    }
    let checks = [
        ("observed", "model.obs_len", s.num_observed, steps.0),
        ("future", "model.fut_len", s.num_future(), steps.1),
    ];
    for (what, field, have, need) in checks {
        if have < need {
            return Err(TrainError::DataTooShort {
                path,
                what,
                field,
                have,
                need,
            });
        }
    }
    Ok(())
}

/// [`NetworkRunConfig`] for a [`RunConfig`](crate::run_config::RunConfig) of a network: what reads
/// the same fields whatever the network is written once here; each network names its own
/// `read_over_value`, `read_saved`, `validate`, `batch_parts`, `init_from` and `train`.
macro_rules! network_run_config {
    ($config:ty, $network:expr, {
        read_over_value: $read_over_value:expr,
        read_saved: $read_saved:expr,
        validate: $validate:expr,
        batch_parts: $batch_parts:expr,
        init_from: $init_from:expr,
        train: $train:expr $(,)?
    }) => {
        impl NetworkRunConfig for $config {
            const NETWORK: Network = $network;

            fn for_protocol(protocol: Protocol) -> Self {
                <$config>::for_protocol(protocol)
            }

            fn with_protocol(self, protocol: Protocol) -> Self {
                <$config>::with_protocol(self, protocol)
            }

            fn protocol(&self) -> Option<Protocol> {
                self.protocol
            }

            fn lengths(&self) -> (usize, usize) {
                (self.model.obs_len, self.model.fut_len)
            }

            fn read_over_value(
                value: serde_json::Value,
                path: &Path,
                base: &Self,
                protocol: Option<Protocol>,
            ) -> Result<Self> {
                $read_over_value(value, path, base, protocol)
            }

            fn read_saved(path: &Path) -> Result<Self> {
                $read_saved(path)
            }

            fn validate(&self) -> Result<()> {
                $validate(self)
            }

            fn training(&self) -> &TrainConfig {
                &self.training
            }

            fn training_mut(&mut self) -> &mut TrainConfig {
                &mut self.training
            }

            fn same_model_and_features(&self, other: &Self) -> bool {
                self.protocol == other.protocol
                    && self.model == other.model
                    && self.features == other.features
            }

            fn weight_shape_differences(&self, other: &Self) -> Vec<String> {
                self.model.weight_shape_differences(&other.model)
            }

            fn batch_parts(&self, device: &Device) -> Option<usize> {
                $batch_parts(self, device)
            }

            fn init_from(path: &Path) -> Result<(Self, PathBuf)> {
                $init_from(path)
            }

            fn train(
                &self,
                train: Dataset,
                val: Dataset,
                out: &Path,
                options: &TrainOptions,
                observer: &mut dyn TrainObserver,
            ) -> Result<TrainReport> {
                $train(self, train, val, out, options, observer)
            }
        }
    };
}

network_run_config!(JalMtpRunConfig, Network::JalMtp, {
    read_over_value: JalMtpRunConfig::overlay_json,
    read_saved: JalMtpRunConfig::read_saved,
    validate: JalMtpRunConfig::validate,
    batch_parts: jalmtp_batch_parts,
    init_from: init_from,
    train: train_jalmtp,
});

network_run_config!(LaneGcnRunConfig, Network::LaneGcn, {
    read_over_value: LaneGcnRunConfig::overlay_json,
    read_saved: read_saved_lanegcn,
    validate: LaneGcnRunConfig::check,
    batch_parts: lanegcn_batch_parts,
    init_from: init_lanegcn_from,
    train: train_lanegcn,
});

/// JAL-MTP's batch parts on `device`: `training.parts`, else the machine's.
fn jalmtp_batch_parts(config: &JalMtpRunConfig, device: &Device) -> Option<usize> {
    Some(config.training.parts_on(device))
}

/// None: LaneGCN computes each batch's gradients in one graph whatever `training.parts` says.
fn lanegcn_batch_parts(_: &LaneGcnRunConfig, _: &Device) -> Option<usize> {
    None
}

/// A LaneGCN run config that jalmtp saved at `path`.
fn read_saved_lanegcn(path: &Path) -> Result<LaneGcnRunConfig> {
    LaneGcnRunConfig::from_saved_json(read_json(path)?, path)
}

/// [`init_from`] for LaneGCN: the run config and weights file of a LaneGCN run folder or
/// checkpoint, the score temperature reset to 1.
fn init_lanegcn_from(path: &Path) -> Result<(LaneGcnRunConfig, PathBuf)> {
    let (mut cfg, weights) = init_run_from(path, ModelPredictor::lanegcn_config)?;
    cfg.model.score_temperature = 1.0;
    Ok((cfg, weights))
}

/// Trains LaneGCN with `config` on `train`, validating on `val` each epoch, into the run
/// folder `out`, exactly as [`super::train_jalmtp`] does for JAL-MTP (same loop, checkpoints,
/// resume, metrics log, protocol check, `options.device`, `training.data_shares`,
/// `training.init_interpolation` and temperature fit). `training.parts` is JAL-MTP's: LaneGCN
/// computes each batch's gradients in one graph, so the number does not change its weights and
/// is left as the config has it.
pub fn train_lanegcn(
    config: &LaneGcnRunConfig,
    train: Dataset,
    val: Dataset,
    out: &Path,
    options: &TrainOptions,
    observer: &mut dyn TrainObserver,
) -> Result<TrainReport> {
    config.check()?;
    let device = options.device.device()?;
    let spec = NetworkTraining {
        name: "LaneGCN",
        make_task: || LaneGcnTask::new(config.model.clone()),
        features: config.feature_config(),
        collate: collate_actor_maps,
        fit_temperature: options.fit_temperature,
        parts: None,
    };
    spec.run(config, (train, val), out, options, &device, observer)
}
