//! `jalmtp predict`: forecasts every scenario of a dataset with a baseline or a trained model
//! and writes JSON lines (`.jsonl`) or an AV2 submission parquet (`.parquet`).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use jalmtp::pipeline::{BaselineOptions, BaselinePredictor};
use jalmtp_data::limits;
use jalmtp_data::protocol::describe_lengths;
use jalmtp_data::{Dataset, Protocol};
use jalmtp_eval::Predictor;
use jalmtp_eval::baselines::Baseline;
use jalmtp_eval::io::PredictionWriter;
use rayon::prelude::*;

use super::safety;

/// Arguments of `jalmtp predict`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// `cv` (constant velocity), `lane-cv` (lane-following constant velocity), `nn` (nearest
    /// neighbour on `--train`), `pretrained` (= `pretrained:av1`: the weights compiled into
    /// this binary, see `jalmtp models`), or the path of a trained model's run dir /
    /// checkpoint (`./pretrained` for a folder of that name).
    #[arg(long)]
    pub model: String,
    /// Dataset folder (AV2 layout: one folder per scenario).
    #[arg(long)]
    pub data: PathBuf,
    /// Output file: `.jsonl` for JSON lines, `.parquet` for the AV2 submission format.
    #[arg(long)]
    pub out: PathBuf,
    /// Training dataset for `--model nn`.
    #[arg(long)]
    pub train: Option<PathBuf>,
    /// For `--model nn`: never use a training scenario of the query's focal track id (for
    /// sets cut from one log into overlapping windows, e.g. av2-real-dev).
    #[arg(long)]
    pub nn_exclude_same_track: bool,
    /// Trajectories per scenario (lane-cv, nn and learned models).
    #[arg(long, default_value_t = 6)]
    pub k: usize,
    /// Learned models: how the final forecasts are chosen among the lane x mode candidates,
    /// instead of the checkpoint's rule (the spellings of `jalmtp_model::SELECTION_SPELLINGS`).
    #[arg(long, help = concat!(
        "Learned models: how the final forecasts are chosen among the lane x mode candidates, \
         instead of the checkpoint's rule: ",
        jalmtp_model::selection_spellings!(),
        " (README, \"The six forecasts\")"
    ))]
    pub selection: Option<String>,
    /// Learned models: temperature of the final probabilities instead of the checkpoint's
    /// (fitted by `jalmtp train`; 1 = the raw scores).
    #[arg(long)]
    pub temperature: Option<f32>,
    /// Steps to forecast (default: the protocol's future; without --protocol the scenario's
    /// future length, else 30 for AV1 / 60 for AV2 files).
    #[arg(long)]
    pub horizon: Option<usize>,
    // Every scenario must be of this protocol (a clear error names both otherwise); a learned
    // model must have been trained at it. Default: the model's own (baselines: none).
    #[command(flatten)]
    pub protocol: super::ProtocolArg,
    /// Refuse a dataset with a member that holds no scenario (default: warn and skip it).
    #[arg(long)]
    pub strict: bool,
    /// Learned models: the device.
    #[command(flatten)]
    pub device: super::device::DeviceArgs,
}

/// Options a predictor may need besides its name.
#[derive(Debug, Clone, Default)]
pub struct PredictorOptions {
    /// Training dataset (nearest neighbour).
    pub train: Option<PathBuf>,
    /// Trajectories per scenario.
    pub k: usize,
    /// Fixed horizon.
    pub horizon: Option<usize>,
    /// Nearest neighbour: exclude entries of the query's track id.
    pub nn_exclude_same_track: bool,
    /// Learned models: selection rule (a spelling `Selection`'s `FromStr` reads).
    pub selection: Option<String>,
    /// Learned models: score temperature.
    pub temperature: Option<f32>,
    /// The protocol asked for: a learned model must be of it; the baselines forecast its
    /// future (unless `horizon`), and `nn` compares its observed steps.
    pub protocol: Option<Protocol>,
    /// Learned models: the device the network runs on.
    pub device: jalmtp_model::DeviceSpec,
}

/// Most trajectories per scenario a predictor may be asked for.
const MAX_K: usize = 1000;

/// The predictor named by `spec` (a baseline through [`build_baseline`], the pretrained weights
/// or a trained run) and the protocol every scenario must be of: `opts.protocol`, else a
/// learned model's own (baselines without a flag: none).
pub fn load_predictor_and_protocol(
    spec: &str,
    opts: &PredictorOptions,
) -> anyhow::Result<(Box<dyn Predictor>, Option<Protocol>)> {
    if opts.k == 0 {
        bail!("--k must be at least 1");
    }
    if let Some(h) = opts.horizon {
        if h == 0 {
            bail!("--horizon must be at least 1 step");
        }
        if h > limits::MAX_TIMESTEPS {
            bail!(
                "--horizon {h} exceeds the limit of {} steps",
                limits::MAX_TIMESTEPS
            );
        }
    }
    if opts.k > MAX_K {
        bail!("--k {} exceeds the limit of {MAX_K}", opts.k);
    }
    let mut protocol = opts.protocol;
    let predictor: Box<dyn Predictor> = match spec.parse::<Baseline>() {
        Ok(baseline) => Box::new(build_baseline(baseline, opts)?),
        Err(_) if jalmtp::pretrained::is_pretrained(spec) => {
            let name = spec;
            let model = jalmtp::pretrained::find(name)
                .and_then(|p| p.load_on(opts.device))
                .with_context(|| format!("--model {name}"))?;
            let (model, trained) = configure_learned(model, name, opts)?;
            protocol = trained;
            model
        }
        Err(_) => {
            let path = spec;
            if !Path::new(path).exists() {
                bail!(
                    "--model {path}: not a baseline ({}), not pretrained weights \
                     (pretrained, pretrained:av1) and no such file or folder",
                    Baseline::names()
                );
            }
            let device = opts
                .device
                .device()
                .with_context(|| format!("--model {path}: --device"))?;
            let model = jalmtp_model::inference::ModelPredictor::load_on(Path::new(path), &device)
                .with_context(|| format!("--model {path}: loading the learned model"))?;
            let (model, trained) = configure_learned(model, path, opts)?;
            protocol = trained;
            model
        }
    };
    Ok((predictor, protocol))
}

/// A learned model with `opts`' k, selection and temperature, checked against `opts`'
/// protocol and horizon; with the protocol it was trained at.
fn configure_learned(
    model: jalmtp_model::inference::ModelPredictor,
    name: &str,
    opts: &PredictorOptions,
) -> anyhow::Result<(Box<dyn Predictor>, Option<Protocol>)> {
    let mut model = model
        .with_k(opts.k)
        .with_context(|| format!("--model {name}: --k"))?;
    if let Some(sel) = &opts.selection {
        let rule: jalmtp_model::Selection = sel.parse().context("--selection")?;
        model = model.with_selection(rule).context("--selection")?;
    }
    if let Some(t) = opts.temperature {
        model = model.with_temperature(t).context("--temperature")?;
    }
    let trained = model.protocol();
    if let Some(p) = opts.protocol
        && trained != Some(p)
    {
        bail!(
            "--model {name} was trained at {}, not --protocol {}",
            describe_lengths(model.obs_len(), model.fut_len()),
            p.describe()
        );
    }
    let fut_len = model.fut_len();
    if let Some(h) = opts.horizon
        && h != fut_len
    {
        bail!("--model {name}: the model predicts {fut_len} steps, not --horizon {h}");
    }
    Ok((Box::new(model), trained))
}

/// `baseline` with `opts`' k, horizon (else the protocol's future) and, for nn, the protocol's
/// observed steps, indexing the training set `opts.train` (read in parallel).
pub fn build_baseline(
    baseline: Baseline,
    opts: &PredictorOptions,
) -> anyhow::Result<BaselinePredictor> {
    let at = BaselineOptions::at(opts.protocol);
    let bopts = BaselineOptions {
        k: opts.k,
        horizon: opts.horizon.or(at.horizon),
        exclude_same_track: opts.nn_exclude_same_track,
        ..at
    };
    if baseline != Baseline::Nn {
        return Ok(BaselinePredictor::build(baseline, &bopts, None, &|| {})?);
    }
    let Some(train) = &opts.train else {
        bail!("--model nn needs --train DIR (the training dataset to search)");
    };
    let ds = Dataset::open(train).with_context(|| format!("{}: training set", train.display()))?;
    let ds = safety::check_members(ds, train, false)?;
    let pb = crate::progress::bar(ds.len() as u64, "indexing training set");
    let nn = BaselinePredictor::build(baseline, &bopts, Some(&ds), &|| pb.inc(1))
        .with_context(|| format!("{}: training set", train.display()))?;
    pb.finish_and_clear();
    if let BaselinePredictor::Nn { model, skipped } = &nn {
        tracing::info!(
            entries = model.index.len(),
            skipped,
            "nearest-neighbour index built from {}",
            train.display()
        );
    }
    Ok(nn)
}

/// Scenarios predicted in parallel before being written in order.
const CHUNK: usize = 256;

/// Runs `jalmtp predict`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let opts = PredictorOptions {
        train: args.train.clone(),
        k: args.k,
        horizon: args.horizon,
        nn_exclude_same_track: args.nn_exclude_same_track,
        selection: args.selection.clone(),
        temperature: args.temperature,
        protocol: args.protocol.protocol,
        device: args.device.device,
    };
    let ds = Dataset::open(&args.data).with_context(|| format!("{}", args.data.display()))?;
    let ds = safety::check_members(ds, &args.data, args.strict)?;
    if ds.is_empty() {
        bail!("{}: no scenario found", args.data.display());
    }
    // Before anything is created: the writer's rename would replace the input.
    safety::refuse_dataset_file_as_output(&args.out, "--out", &ds)?;
    if let Some(train) = &args.train
        && let Ok(train_ds) = Dataset::open(train)
    {
        safety::refuse_dataset_file_as_output(&args.out, "--out", &train_ds)?;
    }
    safety::refuse_input_as_output(&args.out, "--out", [Path::new(&args.model)])?;
    let (predictor, protocol) = load_predictor_and_protocol(&args.model, &opts)?;
    let mut writer = PredictionWriter::create(&args.out)
        .with_context(|| format!("{}: creating the prediction file", args.out.display()))?;
    let pb = crate::progress::bar(ds.len() as u64, "predicting");
    let indices: Vec<usize> = (0..ds.len()).collect();
    for chunk in indices.chunks(CHUNK) {
        let preds: Vec<anyhow::Result<_>> = chunk
            .par_iter()
            .map(|&i| {
                let path = &ds.entries[i].scenario_path;
                let s = ds.load(i).with_context(|| format!("{}", path.display()))?;
                if let Some(proto) = protocol {
                    proto
                        .check_scenario(&s)
                        .with_context(|| format!("{}: --model {}", path.display(), args.model))?;
                }
                let p = predictor.predict(&s).with_context(|| {
                    format!("{}: predicting with {}", path.display(), predictor.name())
                })?;
                pb.inc(1);
                Ok(p)
            })
            .collect();
        for p in preds {
            writer
                .write(&p?)
                .with_context(|| format!("{}: writing", args.out.display()))?;
        }
    }
    writer
        .finish()
        .with_context(|| format!("{}: finishing", args.out.display()))?;
    pb.finish_and_clear();
    tracing::info!(
        scenarios = ds.len(),
        skipped = ds.skipped.len(),
        model = predictor.name(),
        "predictions written to {}",
        args.out.display()
    );
    Ok(())
}
