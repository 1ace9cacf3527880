//! `jalmtp train`: trains JAL-MTP (or LaneGCN, `--model lanegcn`) on a dataset folder (e.g.
//! one written by `jalmtp simulate`), validating each epoch, into a run folder with
//! `config.json`, `metrics.csv`, `metrics.jsonl` and the `best/` and `last/` checkpoints.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use jalmtp_data::protocol::describe_lengths;
use jalmtp_data::{Dataset, Protocol};
use jalmtp_model::inference::ModelPredictor;
use jalmtp_model::training::{
    EpochRecord, JalMtpRunConfig, LaneGcnRunConfig, Network, NetworkRunConfig, RunDir, StepInfo,
    TrainConfig, TrainObserver, TrainOptions,
};

/// The network `--model` names (a preset of it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelArg {
    /// JAL-MTP at its default sizes (docs/SPEC.md, "Sizes and defaults"; the default).
    Jalmtp,
    /// LaneGCN at the paper's sizes (128 channels, 100 m map).
    Lanegcn,
    /// LaneGCN's CPU preset: 32 channels, lanes within 50 m, the 32 nearest actors.
    LanegcnCpu,
}

impl ModelArg {
    /// The flag's value (`lanegcn-cpu`).
    pub(crate) fn name(self) -> &'static str {
        match self {
            ModelArg::Jalmtp => "jalmtp",
            ModelArg::Lanegcn => "lanegcn",
            ModelArg::LanegcnCpu => "lanegcn-cpu",
        }
    }

    fn network(self) -> Network {
        match self {
            ModelArg::Jalmtp => Network::JalMtp,
            ModelArg::Lanegcn | ModelArg::LanegcnCpu => Network::LaneGcn,
        }
    }
}

/// `--config`'s help: the layout, and `model.selection`'s values as JSON, one per rule of
/// `jalmtp_model::SELECTION_SPELLINGS` (the rules `predict --selection` spells
/// `k-medians`, `nms-clusters:2`, ...).
fn config_help() -> String {
    let rules: Vec<String> = jalmtp_model::SELECTION_SPELLINGS
        .iter()
        .map(|r| serde_json::to_string(&r.default).unwrap_or_else(|_| r.name.to_string()))
        .collect();
    format!(
        "Run config JSON ({{\"protocol\": \"av1|av2\", \"model\": {{...}}, \"features\": \
         {{...}}, \"training\": {{...}}}}): every part optional, and each merges field by field \
         over the default network and training settings (docs/SPEC.md; with --model: over that \
         preset's; with --init: over that run's; \"model\": {{\"network\": \"lanegcn\", ...}} \
         is LaneGCN). Lengths come from the protocol only: model.obs_len, features.fut_len and \
         the like are refused. model.selection, the rule that keeps the final forecasts \
         (validation and the run's predictions), is one of {} (as predict --selection spells \
         them: {})",
        rules.join(", "),
        jalmtp_model::selection_spellings!()
    )
}

/// Arguments of `jalmtp train`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Training dataset folder (AV2 layout, e.g. from `jalmtp simulate`); give it several times
    /// to train on the union of several folders (e.g. simulated and real), shuffled together.
    #[arg(long, required = true)]
    pub data: Vec<PathBuf>,
    /// Share of each epoch drawn from each `--data` folder, one per folder in order
    /// (`--data sim --data real --data-shares 1,1`: half of every epoch real, whatever the
    /// folders' sizes; default: in proportion to their sizes). Recorded in the run config as
    /// `training.data_shares`.
    #[arg(long, value_delimiter = ',')]
    pub data_shares: Option<Vec<f64>>,
    /// Validation dataset folder.
    #[arg(long)]
    pub val: PathBuf,
    /// Run folder to write (config, metrics log, checkpoints).
    #[arg(long)]
    pub out: PathBuf,
    /// Run config JSON (`{"protocol": "av1|av2", "model": {...}, "features": {...},
    /// "training": {...}}`): every part optional, and each merges field by field over
    /// the default network and training settings (docs/SPEC.md; with --model: over that preset's;
    /// with --init: over that run's; `"model": {"network": "lanegcn", ...}` is LaneGCN). Lengths
    /// come from the protocol only: `model.obs_len`, `features.fut_len` and the like are refused.
    /// The help (`config_help`) also lists `model.selection`'s values.
    #[arg(long, help = config_help())]
    pub config: Option<PathBuf>,
    /// The network to train: `jalmtp` (default), `lanegcn` (the paper's sizes) or
    /// `lanegcn-cpu` (LaneGCN's CPU preset). With --config, the file merges over the preset;
    /// with --resume or --init the network is the run's, and a different --model is an error.
    #[arg(long, value_enum)]
    pub model: Option<ModelArg>,
    // The run's lengths: a new run's (default av1, or the config's `protocol`); a resumed or
    // fine-tuned run keeps its own, and a different --protocol is refused.
    #[command(flatten)]
    pub protocol: super::ProtocolArg,
    /// Train this many epochs in total (a resumed run counts the epochs already done).
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Train for this many minutes in this session (stops between steps, checkpoints, and
    /// can be resumed); with --epochs, whichever ends first.
    #[arg(long)]
    pub minutes: Option<f64>,
    /// Stop after this many optimizer steps in total (smoke tests).
    #[arg(long)]
    pub max_steps: Option<u64>,
    /// Continue the run in --out exactly where its last checkpoint stopped (weights, Adam
    /// state, schedule, epoch order, position in the epoch): bit for bit the same weights as an
    /// uninterrupted run, on any thread count (the batch is split into `training.parts` parts
    /// whatever the cores, and their gradients are summed in a fixed order).
    #[arg(long)]
    pub resume: bool,
    /// Seed of the initialisation and of every epoch's shuffle.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Start a new run from the weights of this run folder (its best checkpoint) or
    /// checkpoint, e.g. to fine-tune a simulator-trained model on real data. The protocol,
    /// model and features settings are that run's, with `--config` merged over them (the
    /// weights' shapes must still match: a clear error names the fields that differ); the
    /// optimizer, schedule and step counter start anew.
    #[arg(long, conflicts_with = "resume")]
    pub init: Option<PathBuf>,
    /// With --init: at the end, the best checkpoint's weights become `(1 - A) * init + A *
    /// fine-tuned` (WiSE-FT), A in (0, 1]; what keeps a model fine-tuned on one city good in
    /// the next (README, "Training on real data"). Recorded as `training.init_interpolation`;
    /// the best checkpoint keeps its own weights as `finetuned.safetensors`.
    #[arg(long, value_name = "A", requires = "init")]
    pub interpolate: Option<f64>,
    /// Worker threads for data loading and the network (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Refuse a dataset with a member that holds no scenario (default: warn and skip it).
    #[arg(long)]
    pub strict: bool,
    /// Device and batch parts.
    #[command(flatten)]
    pub compute: super::device::TrainDeviceArgs,
}

/// The `--config` file, read once (it may be a pipe).
struct GivenConfig {
    path: PathBuf,
    value: serde_json::Value,
}

impl GivenConfig {
    fn read(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading run config {}", path.display()))?;
        let value = serde_json::from_str(&text)
            .with_context(|| format!("reading run config {}: invalid JSON", path.display()))?;
        Ok(GivenConfig {
            path: path.to_path_buf(),
            value,
        })
    }

    /// The config as a `C`, merged field by field over `base` at the protocol `flag`, else
    /// the file's, else `base`'s.
    fn parse<C: NetworkRunConfig>(&self, base: &C, flag: Option<Protocol>) -> anyhow::Result<C> {
        C::read_over_value(self.value.clone(), &self.path, base, flag)
            .with_context(|| format!("reading run config {}", self.path.display()))
    }
}

/// The network `args` train: the run's on `--resume` and `--init`, else `--config`'s
/// `model.network`, else `--model`'s (JAL-MTP without either); a `--model` that disagrees is an
/// error.
fn network_of(args: &Args, given: Option<&GivenConfig>) -> anyhow::Result<Network> {
    let (found, source) = if args.resume {
        let path = RunDir::new(&args.out).config_path();
        if !path.is_file() {
            bail!(
                "--resume: {} not found: nothing to resume (train without --resume first)",
                path.display()
            );
        }
        let n = Network::of_config_file(&path)
            .with_context(|| format!("reading the run's config {}", path.display()))?;
        (Some(n), path.display().to_string())
    } else if let Some(init) = &args.init {
        let n = ModelPredictor::load(init)
            .with_context(|| {
                format!(
                    "--init {}: loading the weights to start from",
                    init.display()
                )
            })?
            .network();
        (Some(n), format!("--init {}", init.display()))
    } else if let Some(g) = given {
        let declared = g
            .value
            .get("model")
            .and_then(|m| m.get("network"))
            .is_some();
        let n = Network::of_config(&g.value, &g.path)?;
        (
            declared.then_some(n),
            format!("--config {}", g.path.display()),
        )
    } else {
        (None, String::new())
    };
    match (found, args.model) {
        (Some(n), Some(m)) if m.network() != n => bail!(
            "--model {}: {source} is a {} run",
            m.network().name(),
            n.name()
        ),
        (Some(n), _) => Ok(n),
        (None, Some(m)) => Ok(m.network()),
        (None, None) => Ok(Network::JalMtp),
    }
}

/// `cfg`'s protocol in words (`av2 (50 observed + 60 future steps)`).
fn protocol_of<C: NetworkRunConfig>(cfg: &C) -> String {
    let (obs, fut) = cfg.lengths();
    describe_lengths(obs, fut)
}

/// The run config for `args`: the saved one on `--resume` (a `--config` and a `--protocol`
/// must agree with it on the protocol, the model and the features); with `--init`, that run's
/// settings with `--config` merged over them (fine-tuning keeps the protocol); else `preset`
/// (`--model`'s) or today's defaults, at `--protocol`, with `--config` merged over them; then
/// the budget, seed, interpolation, data-share and parts flags.
fn effective_config<C: NetworkRunConfig>(
    args: &Args,
    given: Option<&GivenConfig>,
    preset: Option<C>,
) -> anyhow::Result<C> {
    let run = RunDir::new(&args.out);
    let flag = args.protocol.protocol;
    let mut cfg = if args.resume {
        let saved_path = run.config_path();
        if !saved_path.is_file() {
            bail!(
                "--resume: {} not found: nothing to resume (train without --resume first)",
                saved_path.display()
            );
        }
        let saved = C::read_saved(&saved_path)
            .with_context(|| format!("reading the run's config {}", saved_path.display()))?;
        if let Some(p) = flag
            && saved.protocol() != Some(p)
        {
            bail!(
                "--protocol {p}: the run in {} is {}, and a resumed run keeps its protocol",
                args.out.display(),
                protocol_of(&saved)
            );
        }
        if let Some(g) = given {
            let given: C = g.parse(&saved, flag)?;
            if !given.same_model_and_features(&saved) {
                bail!(
                    "--config {}: its protocol/model/features settings differ from the run's {}; a resumed run keeps them",
                    g.path.display(),
                    saved_path.display()
                );
            }
        }
        let t = saved.training();
        if let Some(shares) = &args.data_shares
            && Some(shares) != t.data_shares.as_ref()
        {
            bail!(
                "--data-shares {shares:?}: the run was started with {:?} and a resumed run keeps them",
                t.data_shares
            );
        }
        if let Some(s) = args.seed
            && s != t.seed
        {
            bail!(
                "--seed {s}: the run was started with seed {} and a resumed run keeps it",
                t.seed
            );
        }
        if let Some(p) = args.compute.parts()?
            && t.parts.is_some_and(|s| s != p)
        {
            bail!(
                "--parts {p}: the run was started with {} parts and a resumed run keeps them (its weights depend on the number)",
                t.parts.unwrap_or_default()
            );
        }
        saved
    } else if let Some(init) = &args.init {
        let (from, _) = load_init::<C>(init)?;
        let mut base = from.clone();
        *base.training_mut() = TrainConfig::default();
        let given = match (given, flag) {
            (Some(g), _) => g.parse(&base, flag)?,
            (None, Some(p)) => base.with_protocol(p),
            (None, None) => base,
        };
        if given.protocol() != from.protocol() {
            bail!(
                "--init {}: that run is {}, this one would be {}: fine-tuning keeps the protocol",
                init.display(),
                protocol_of(&from),
                protocol_of(&given)
            );
        }
        let diff = given.weight_shape_differences(&from);
        if !diff.is_empty() {
            bail!(
                "--config {} and --init {}: the weights do not fit the network ({}; --config vs --init)",
                args.config
                    .as_deref()
                    .map_or("(none)".into(), |p| p.display().to_string()),
                init.display(),
                diff.join(", ")
            );
        }
        given
    } else {
        let base = match (preset, flag) {
            (Some(p), Some(f)) => p.with_protocol(f),
            (Some(p), None) => p,
            (None, f) => C::for_protocol(f.unwrap_or_default()),
        };
        match given {
            Some(g) => g.parse(&base, flag)?,
            None => base,
        }
    };
    let t = cfg.training_mut();
    if args.epochs.is_some() || args.minutes.is_some() {
        t.epochs = args.epochs;
        t.minutes = args.minutes;
    }
    if args.max_steps.is_some() {
        t.max_steps = args.max_steps;
    }
    if let Some(s) = args.seed {
        t.seed = s;
    }
    if args.interpolate.is_some() {
        t.init_interpolation = args.interpolate;
    }
    if let Some(shares) = &args.data_shares {
        if shares.len() != args.data.len() {
            bail!(
                "--data-shares: {} share(s) for {} --data folder(s); give one per folder",
                shares.len(),
                args.data.len()
            );
        }
        t.data_shares = Some(shares.clone());
    }
    if let Some(p) = args.compute.parts()? {
        if C::NETWORK == Network::LaneGcn {
            bail!(
                "--parts {p}: LaneGCN computes each batch's gradients in one graph (batch parts are JAL-MTP's)"
            );
        }
        t.parts = Some(p);
    }
    let source = if args.resume {
        run.config_path().display().to_string()
    } else {
        match &args.config {
            Some(p) => p.display().to_string(),
            None => "the default config".into(),
        }
    };
    cfg.validate()
        .with_context(|| format!("invalid run config ({source} with the command's flags)"))?;
    Ok(cfg)
}

/// The run config and the weights file of the checkpoint `--init` names.
fn load_init<C: NetworkRunConfig>(init: &Path) -> anyhow::Result<(C, PathBuf)> {
    C::init_from(init).with_context(|| {
        format!(
            "--init {}: loading the weights to start from",
            init.display()
        )
    })
}

/// The training set: one folder, or the union of several (ids must not repeat).
fn open_training_data(paths: &[PathBuf], strict: bool) -> anyhow::Result<Dataset> {
    let mut sets = Vec::with_capacity(paths.len());
    for p in paths {
        sets.push(open_dataset(p, "data", strict)?);
    }
    Dataset::concat(sets).context("--data: combining the training folders")
}

fn open_dataset(path: &Path, what: &str, strict: bool) -> anyhow::Result<Dataset> {
    if !path.exists() {
        bail!("--{what} {}: no such file or folder", path.display());
    }
    let ds = Dataset::open(path).with_context(|| format!("--{what} {}", path.display()))?;
    let ds = super::safety::check_members(ds, path, strict)?;
    if ds.is_empty() {
        bail!("--{what} {}: no scenario found", path.display());
    }
    Ok(ds)
}

/// Progress bar per epoch with loss, learning rate and throughput; one line per epoch, and
/// one when the first step is done (how long the start took: listing the data, the first
/// batch). Shared with `jalmtp demo`.
pub(crate) struct Progress {
    bar: Option<ProgressBar>,
    epoch: usize,
    started: Instant,
    first_step: bool,
}

impl Default for Progress {
    fn default() -> Self {
        Progress {
            bar: None,
            epoch: 0,
            started: Instant::now(),
            first_step: true,
        }
    }
}

impl Progress {
    /// Counts the start from `started` (the command's start) instead of now.
    pub(crate) fn since(started: Instant) -> Self {
        Progress {
            started,
            ..Progress::default()
        }
    }
}

impl Progress {
    fn bar(&mut self, info: &StepInfo) -> &ProgressBar {
        if self.epoch != info.epoch || self.bar.is_none() {
            if let Some(b) = self.bar.take() {
                b.finish_and_clear();
            }
            let b = ProgressBar::new(info.batches_per_epoch as u64);
            let style = ProgressStyle::with_template(
                "epoch {prefix} [{bar:30}] {pos}/{len} {msg} ({elapsed} < {eta})",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
            b.set_style(style);
            b.set_prefix(info.epoch.to_string());
            self.bar = Some(b);
            self.epoch = info.epoch;
        }
        // Just set above when absent.
        self.bar.get_or_insert_with(ProgressBar::hidden)
    }
}

impl TrainObserver for Progress {
    fn on_step(&mut self, info: &StepInfo) {
        if std::mem::take(&mut self.first_step) {
            let secs = self.started.elapsed().as_secs_f64();
            let line = format!(
                "first step (batch {}) done {secs:.1} s after the start",
                info.batch
            );
            match &self.bar {
                Some(b) => b.println(line),
                None => eprintln!("{line}"),
            }
        }
        let b = self.bar(info);
        b.set_position(info.batch as u64);
        b.set_message(format!(
            "loss {:.4} lr {:.2e} {:.1} scenarios/s",
            info.loss, info.lr, info.scenarios_per_s
        ));
    }

    fn on_validate(&mut self, done: usize, total: usize) {
        if let Some(b) = &self.bar {
            b.set_message(format!("validating {done}/{total}"));
        }
    }

    fn on_epoch(&mut self, r: &EpochRecord) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
        let o = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
        eprintln!(
            "epoch {}{} step {}: loss {:.4} | val minADE6 {} minFDE6 {} MR6 {} minFDE1 {} | {:.1} scenarios/s, {:.0} s",
            r.epoch,
            if r.partial { " (partial)" } else { "" },
            r.step,
            r.train_loss,
            o(r.val_min_ade6),
            o(r.val_min_fde6),
            o(r.val_mr6),
            o(r.val_min_fde1),
            r.scenarios_per_s.unwrap_or(f64::NAN),
            r.seconds
        );
    }
}

/// Runs `jalmtp train`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(t) = args.threads {
        if t == 0 {
            bail!("--threads must be >= 1");
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .context("--threads: setting up the thread pool")?;
    }
    let started = Instant::now();
    let given = args.config.as_deref().map(GivenConfig::read).transpose()?;
    let given = given.as_ref();
    match network_of(&args, given)? {
        Network::JalMtp => {
            let preset = args
                .model
                .map(|_| <JalMtpRunConfig as NetworkRunConfig>::defaults());
            train_with(&args, given, preset, started)
        }
        Network::LaneGcn => {
            let preset = match args.model {
                Some(ModelArg::LanegcnCpu) => Some(LaneGcnRunConfig::cpu(TrainConfig::default())),
                Some(_) => Some(<LaneGcnRunConfig as NetworkRunConfig>::defaults()),
                None => None,
            };
            train_with(&args, given, preset, started)
        }
    }
}

/// Trains the network of run config type `C` (`preset`: the `--model` preset, if any;
/// `started`: when the command started, for the first-step line).
fn train_with<C: NetworkRunConfig>(
    args: &Args,
    given: Option<&GivenConfig>,
    preset: Option<C>,
    started: Instant,
) -> anyhow::Result<()> {
    let cfg: C = effective_config(args, given, preset)?;
    // Resolved here too so that a device this build or machine lacks fails before the listing.
    let spec = args.compute.spec();
    let device = spec.device().context("--device")?;
    let train_ds = open_training_data(&args.data, args.strict)?;
    let val_ds = open_dataset(&args.val, "val", args.strict)?;
    let parts = match cfg.batch_parts(&device) {
        Some(n) => format!("{n} parts per batch"),
        None => format!("one graph per batch ({})", C::NETWORK.name()),
    };
    eprintln!(
        "{} training and {} validation scenarios listed in {:.1} s; training on {spec}, {parts}",
        train_ds.len(),
        val_ds.len(),
        started.elapsed().as_secs_f64(),
    );
    let options = TrainOptions {
        resume: args.resume,
        init_weights: match &args.init {
            Some(init) => Some(load_init::<C>(init)?.1),
            None => None,
        },
        fit_temperature: true,
        device: spec,
    };
    let mut progress = Progress::since(started);
    let report = cfg
        .train(train_ds, val_ds, &args.out, &options, &mut progress)
        .with_context(|| format!("training into {}", args.out.display()))?;
    if let Some(a) = report.interpolated {
        eprintln!(
            "best weights interpolated with the init weights: {a} x fine-tuned + {} x init (its own kept as {})",
            1.0 - a,
            jalmtp_model::training::FINETUNED_WEIGHTS
        );
    }
    if let Some(t) = &report.temperature {
        eprintln!(
            "score temperature {:.3} fitted on {} validation scenarios, stored in {}",
            t.value,
            t.scenarios,
            t.config_path.display()
        );
    }
    let out = &report.outcome;
    let s = &out.state;
    eprintln!(
        "{} after epoch {} (step {}, {:.0} s); best val minFDE6 {} at epoch {}; run in {}",
        if out.stopped_by_time {
            "stopped by budget"
        } else {
            "done"
        },
        s.epoch,
        s.step,
        s.seconds,
        s.best_val_min_fde6
            .map_or("-".into(), |v| format!("{v:.3}")),
        s.best_epoch.map_or("-".into(), |e| e.to_string()),
        args.out.display()
    );
    Ok(())
}
