//! The paper's experiments as one library call: simulate (or take) a training, a validation
//! and a test set, train every configuration Tables I-III need for the same number of
//! optimizer steps and the same schedule, score the test set with `jalmtp_eval`, add the
//! non-learned baselines, and write `results.md`, `results.json` and the figures.
//!
//! Everything lives in one folder and every finished piece is kept, so a run can span several
//! sittings:
//!
//! ```text
//! DIR/experiment.json                settings (a later call must agree) and the step budget
//! DIR/data/{train,val,test}/         simulated sets (a `<split>.done` marker once complete)
//! DIR/baselines/{cv,lane-cv,nn}.json test-set reports of the baselines
//! DIR/runs/<config>/seed-<i>/        a training run folder (checkpoints, metrics.csv) and,
//!                                    once scored, `scores.json`: that run is finished
//! DIR/results.md, DIR/results.json   rewritten after every finished run
//! DIR/plots/horizon.png              minADE6/minFDE6 by horizon, one line per configuration
//! DIR/plots/curves/<config>-seed-<i>.png  training curves
//! ```
//!
//! An interrupted run resumes from its `last/` checkpoint (the trainer's exact resume).

mod claims;
mod error;
mod matrix;
mod report;
mod stats;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use jalmtp_data::features::ActorMapConfig;
use jalmtp_data::{Dataset, Protocol, Scenario};
use jalmtp_eval::baselines::Baseline;
use jalmtp_eval::{GroundTruth, MetricsReport, Prediction};
use jalmtp_model::inference::ModelPredictor;
use jalmtp_model::training::{
    JalMtpRunConfig, LaneGcnRunConfig, LrSchedule, Network, NetworkRunConfig, RunConfig, RunDir,
    TrainConfig, TrainError, TrainObserver, TrainOptions, TrainOutcome,
};
use jalmtp_model::{
    DeviceSpec, InferenceConfig, JalMtpConfig, LaneGcnConfig, NoInference, Selection,
};
use jalmtp_sim::{SimConfig, write_dataset};

use crate::pipeline::{self, BaselineOptions, BaselinePredictor, PipelineError};

pub use claims::{Aggregates, ClaimResult, Verdict};
pub use error::{ExperimentError, Result};
pub use matrix::{Metric, PAPER_ROWS, PaperRow, Table, VARIANTS, Variant, variants_for};
pub use stats::{Comparison, SeedSpread, compare};

/// How long each configuration trains. Either way every configuration gets the same number of
/// optimizer steps: a time budget is turned into steps once, by timing the full model.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Budget {
    /// Optimizer steps per configuration and seed.
    Steps(u64),
    /// Minutes the full model would train on this machine, converted into steps.
    Minutes(f64),
}

/// What the user asked for (`jalmtp experiment paper`'s flags).
#[derive(Debug, Clone)]
pub struct Options {
    /// The experiment folder.
    pub out: PathBuf,
    /// Training budget per configuration (default: [`DEFAULT_STEPS`] steps).
    pub budget: Option<Budget>,
    /// Seeds per configuration (default 2).
    pub seeds: Option<usize>,
    /// Simulated training scenarios (or a limit on `data`).
    pub train_scenarios: Option<u64>,
    /// Simulated validation scenarios.
    pub val_scenarios: Option<u64>,
    /// Simulated test scenarios.
    pub test_scenarios: Option<u64>,
    /// Only the configurations of these tables (empty: all three).
    pub tables: Vec<Table>,
    /// Tiny sizes: the whole pipeline in about a minute.
    pub quick: bool,
    /// An existing training set instead of a simulated one.
    pub data: Option<PathBuf>,
    /// An existing validation set (checkpoint choice only).
    pub val: Option<PathBuf>,
    /// An existing test set.
    pub test: Option<PathBuf>,
    /// Seed of the training set; the validation and test sets use seed + 1 and + 2 (other
    /// maps), the networks seed, seed + 1, ... (one per seed index).
    pub seed: u64,
    /// The protocol: the simulated splits' window and every network's lengths.
    pub protocol: Protocol,
    /// The device every configuration trains and predicts on (a call's own choice: the
    /// folder is not bound to it, its runs' weights do not depend on it up to float rounding).
    pub device: DeviceSpec,
    /// Parts of each training batch (`None`: the machine's, recorded in each run's config).
    pub parts: Option<usize>,
}

/// Default optimizer steps per configuration.
pub const DEFAULT_STEPS: u64 = 300;
/// Default seeds per configuration (the spread needs two).
pub const DEFAULT_SEEDS: usize = 2;
/// Most seeds per configuration.
pub const MAX_SEEDS: usize = 100;

/// The settings an experiment folder is bound to: a later call on the same folder must agree
/// on all of them (it may ask for other tables or more seeds).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Settings {
    /// The protocol (folders written before it existed are Argoverse 1's).
    #[serde(default)]
    pub protocol: Protocol,
    /// Tiny sizes.
    pub quick: bool,
    /// Base seed.
    pub seed: u64,
    /// Simulated (or, for given data, at most) training scenarios.
    pub train_scenarios: u64,
    /// Simulated validation scenarios.
    pub val_scenarios: u64,
    /// Simulated test scenarios.
    pub test_scenarios: u64,
    /// Given datasets (`None`: simulated into `DIR/data`).
    pub data: Option<PathBuf>,
    /// Given validation set.
    pub val: Option<PathBuf>,
    /// Given test set.
    pub test: Option<PathBuf>,
    /// The budget as asked.
    pub budget: Budget,
    /// The network every configuration starts from (its switches are the variant's).
    pub model: JalMtpConfig,
    /// LaneGCN's network and inputs (absent in folders made before LaneGCN, which a later call
    /// extends with it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lanegcn: Option<LaneGcnSettings>,
    /// Scenarios per batch.
    pub batch_size: usize,
    /// Final rate of the cosine schedule, as a fraction of the base rate.
    pub lr_min_factor: f64,
    /// Parts of each training batch as asked (`None`: each run's machine's, which its
    /// `config.json` records and a resumed run keeps).
    #[serde(default)]
    pub parts: Option<usize>,
}

impl Settings {
    /// The simulator seeds of the train, validation and test splits: three different seeds,
    /// so three different sets of procedural maps (the test maps are never seen in training).
    pub fn split_seeds(&self) -> [u64; 3] {
        [0, 1, 2].map(|offset| self.seed.wrapping_add(offset))
    }
}

/// The LaneGCN configuration of an experiment: the network and its inputs (the training part
/// is every configuration's).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LaneGcnSettings {
    /// The network.
    pub model: LaneGcnConfig,
    /// Its actor and lane-node inputs.
    pub features: ActorMapConfig,
}

impl LaneGcnSettings {
    /// The full experiment's: the CPU preset ([`LaneGcnRunConfig::cpu`]).
    pub fn cpu() -> Self {
        let c = LaneGcnRunConfig::cpu(TrainConfig::default());
        LaneGcnSettings {
            features: c.feature_config(),
            model: c.model,
        }
    }

    /// `--quick`'s: 8 channels, one lane convolution and one attention block of each kind, two
    /// dilations, lanes within 30 m, 8 actors.
    pub fn quick() -> Self {
        let model = LaneGcnConfig {
            actor_channels: 8,
            map_channels: 8,
            pyramid: vec![4, 4, 8],
            num_scales: 2,
            map_layers: 1,
            fusion_layers: 1,
            ..LaneGcnConfig::default()
        };
        let features = ActorMapConfig {
            num_scales: 2,
            map_range: 30.0,
            max_nodes: 256,
            max_actors: 8,
            ..ActorMapConfig::default()
        };
        LaneGcnSettings { model, features }
    }

    /// These settings at `protocol`'s lengths (the network's and its inputs').
    pub fn with_protocol(mut self, protocol: Protocol) -> Self {
        self.model.obs_len = protocol.obs_len();
        self.model.fut_len = protocol.fut_len();
        self.features.obs_len = protocol.obs_len();
        self.features.fut_len = protocol.fut_len();
        self
    }
}

/// `DIR/experiment.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Plan {
    /// The settings.
    pub settings: Settings,
    /// Optimizer steps per configuration and seed (the budget, resolved once).
    pub steps_per_model: u64,
    /// Seeds per configuration of the latest call.
    pub seeds: usize,
    /// Tables of the latest call.
    pub tables: Vec<Table>,
    /// Device of the latest call.
    #[serde(default)]
    pub device: DeviceSpec,
}

/// The settings for `opts` (sizes after `--quick` and the overrides).
pub fn settings(opts: &Options) -> Result<Settings> {
    let (train, val, test) = if opts.quick {
        (40, 10, 10)
    } else {
        (2000, 300, 500)
    };
    let pick = |v: Option<u64>, d: u64, name: &str| -> Result<u64> {
        let v = v.unwrap_or(d);
        if v == 0 || v > jalmtp_data::limits::MAX_SCENARIOS {
            return Err(ExperimentError::Config(format!(
                "{name} must be within 1..={}, got {v}",
                jalmtp_data::limits::MAX_SCENARIOS
            )));
        }
        Ok(v)
    };
    let budget = opts
        .budget
        .unwrap_or(Budget::Steps(if opts.quick { 3 } else { DEFAULT_STEPS }));
    match budget {
        Budget::Steps(0) => {
            return Err(ExperimentError::Config(
                "steps per model must be >= 1".into(),
            ));
        }
        Budget::Minutes(m) if !(m.is_finite() && m > 0.0) => {
            return Err(ExperimentError::Config(format!(
                "minutes per model must be > 0, got {m}"
            )));
        }
        _ => {}
    }
    let model = if opts.quick {
        // A tiny network: the pipeline is exercised, not the accuracy.
        JalMtpConfig::quick()
    } else {
        JalMtpConfig::demo()
    };
    let model = model.with_protocol(opts.protocol);
    Ok(Settings {
        protocol: opts.protocol,
        quick: opts.quick,
        seed: opts.seed,
        train_scenarios: pick(opts.train_scenarios, train, "train scenarios")?,
        val_scenarios: pick(opts.val_scenarios, val, "validation scenarios")?,
        test_scenarios: pick(opts.test_scenarios, test, "test scenarios")?,
        data: opts.data.clone(),
        val: opts.val.clone(),
        test: opts.test.clone(),
        budget,
        model,
        lanegcn: Some(
            if opts.quick {
                LaneGcnSettings::quick()
            } else {
                LaneGcnSettings::cpu()
            }
            .with_protocol(opts.protocol),
        ),
        batch_size: if opts.quick { 8 } else { 32 },
        lr_min_factor: 0.1,
        parts: match opts.parts {
            Some(0) => return Err(ExperimentError::Config("parts must be >= 1".into())),
            p => p,
        },
    })
}

/// Seeds per configuration for `opts`, checked.
fn seeds(opts: &Options) -> Result<usize> {
    let n = opts.seeds.unwrap_or(DEFAULT_SEEDS);
    if n == 0 || n > MAX_SEEDS {
        return Err(ExperimentError::Config(format!(
            "seeds must be within 1..={MAX_SEEDS}, got {n}"
        )));
    }
    Ok(n)
}

/// The training config of one configuration and seed: `steps` optimizer steps, a cosine decay
/// over exactly those steps (`steps / batches_per_epoch` epochs), the same for every row.
pub fn train_config(s: &Settings, steps: u64, batches_per_epoch: usize, seed: u64) -> TrainConfig {
    let bpe = batches_per_epoch.max(1) as u64;
    TrainConfig {
        epochs: Some(steps.div_ceil(bpe) as usize),
        minutes: None,
        max_steps: Some(steps),
        batch_size: s.batch_size,
        seed,
        schedule: LrSchedule::Cosine {
            epochs: Some(steps as f64 / bpe as f64),
            min_factor: s.lr_min_factor,
        },
        prefetch: !s.quick,
        // Given data may hold more than asked for: the first `train_scenarios` are used.
        max_train_scenarios: s.data.as_ref().map(|_| s.train_scenarios as usize),
        parts: s.parts,
        ..TrainConfig::default()
    }
}

/// Batches per epoch of the training set as the trainer will cut it (`train_scenarios` of
/// given data at most, the last batch kept).
fn batches_per_epoch(s: &Settings, sp: &Splits) -> usize {
    let n = match s.data {
        Some(_) => sp.train.len().min(s.train_scenarios as usize),
        None => sp.train.len(),
    };
    n.div_ceil(s.batch_size.max(1))
}

/// Progress reports of a run; the CLI prints them.
pub trait Observer {
    /// A stage begins or a piece finishes.
    fn stage(&mut self, _message: &str) {}
    /// Receives the trainer's progress.
    fn training(&mut self) -> &mut dyn TrainObserver;
}

impl Observer for () {
    fn training(&mut self) -> &mut dyn TrainObserver {
        self
    }
}

/// What a call did.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// `DIR/results.md`.
    pub results_md: PathBuf,
    /// `DIR/results.json`.
    pub results_json: PathBuf,
    /// Figures written.
    pub plots: Vec<PathBuf>,
    /// Runs trained (or resumed) by this call.
    pub trained: usize,
    /// Runs found finished in the folder.
    pub reused: usize,
    /// The claims as they stand.
    pub claims: Vec<ClaimResult>,
    /// The markdown tables and claims (what `results.md` holds).
    pub markdown: String,
}

/// One finished configuration and seed (`scores.json`).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct SeedResult {
    /// Configuration id.
    pub variant: String,
    /// Seed index (0-based).
    pub seed_index: usize,
    /// The network's seed.
    pub seed: u64,
    /// Optimizer steps trained.
    pub steps: u64,
    /// Seconds of training (validation included).
    pub seconds: f64,
    /// Epoch of the best validation minFDE6 (the checkpoint scored).
    pub best_epoch: Option<usize>,
    /// Test-set report with plain top-k selection (the paper's rule).
    pub top_k: MetricsReport,
    /// Test-set report with the default selection (the full model only).
    pub default_selection: Option<MetricsReport>,
}

/// Marker of an experiment folder.
pub const MARKER: &str = "experiment.json";

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| ExperimentError::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| ExperimentError::json(path, e))
}

fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|e| ExperimentError::json(path, e))?;
    write_text(path, &text)
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| ExperimentError::io(dir, e))?;
    }
    jalmtp_data::atomic::write_atomic(path, text.as_bytes())
        .map_err(|e| ExperimentError::io(path, e))
}

/// Opens `out` for `settings`: a new or empty folder, or one holding an experiment with the
/// same settings. Returns the stored plan, if any.
fn open_folder(out: &Path, settings: &Settings) -> Result<Option<Plan>> {
    let folder = |message: String| ExperimentError::Folder {
        path: out.to_path_buf(),
        message,
    };
    if !out.exists() {
        return Ok(None);
    }
    if !out.is_dir() {
        return Err(folder("exists and is not a folder".into()));
    }
    let marker = out.join(MARKER);
    if !marker.is_file() {
        let non_empty = std::fs::read_dir(out)
            .map_err(|e| ExperimentError::io(out, e))?
            .next()
            .is_some();
        if non_empty {
            return Err(folder(format!(
                "not empty and holds no {MARKER} (not an experiment folder); choose another --out"
            )));
        }
        return Ok(None);
    }
    let stored: Plan = read_json(&marker)?;
    let differ = settings_differences(&stored.settings, settings);
    if !differ.is_empty() {
        return Err(folder(format!(
            "holds an experiment with other settings ({}); resume it with the same flags or choose another --out",
            differ.join(", ")
        )));
    }
    Ok(Some(stored))
}

/// The top-level settings that differ, as `name: stored vs asked`.
fn settings_differences(stored: &Settings, asked: &Settings) -> Vec<String> {
    let (Ok(serde_json::Value::Object(a)), Ok(serde_json::Value::Object(b))) =
        (serde_json::to_value(stored), serde_json::to_value(asked))
    else {
        return vec!["unreadable settings".into()];
    };
    a.iter()
        .filter(|(k, v)| b.get(*k) != Some(v))
        .map(|(k, v)| {
            format!(
                "{k}: {} vs {}",
                v,
                b.get(k).unwrap_or(&serde_json::Value::Null)
            )
        })
        .collect()
}

/// The three datasets of the experiment.
struct Splits {
    train: Dataset,
    val: Dataset,
    test: Vec<Scenario>,
    test_gt: Vec<GroundTruth>,
}

fn open_dataset(path: &Path, what: &str) -> Result<Dataset> {
    let ds = Dataset::open(path).map_err(|source| ExperimentError::Data {
        what: format!("{what} set {}", path.display()),
        source,
    })?;
    if ds.is_empty() {
        return Err(ExperimentError::Config(format!(
            "{what} set {}: no scenario found",
            path.display()
        )));
    }
    Ok(ds)
}

/// A given split, or the simulated one (simulated again if an earlier call was interrupted
/// while writing it).
fn split(
    out: &Path,
    given: &Option<PathBuf>,
    (name, seed, count): (&str, u64, u64),
    sim: &SimConfig,
    observer: &mut dyn Observer,
) -> Result<Dataset> {
    if let Some(p) = given {
        return open_dataset(p, name);
    }
    let dir = out.join("data").join(name);
    let done = out.join("data").join(format!("{name}.done"));
    if !done.is_file() {
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|e| ExperimentError::io(&dir, e))?;
        }
        observer.stage(&format!(
            "simulating the {name} set: {count} scenarios, seed {seed}"
        ));
        write_dataset(sim, &dir, seed, count, None, &|| {}).map_err(|source| {
            ExperimentError::Sim {
                path: dir.clone(),
                source,
            }
        })?;
        write_text(&done, &format!("{count} scenarios, seed {seed}\n"))?;
    }
    open_dataset(&dir, name)
}

/// `source` as an experiment error about `what` (a set or a model).
fn pipeline_error(what: &str) -> impl FnOnce(PipelineError) -> ExperimentError + '_ {
    move |source| ExperimentError::Pipeline {
        what: what.to_string(),
        source: Box::new(source),
    }
}

fn splits(out: &Path, s: &Settings, observer: &mut dyn Observer) -> Result<Splits> {
    let [train_seed, val_seed, test_seed] = s.split_seeds();
    let sim = SimConfig::default().with_protocol(s.protocol);
    // Each set: the one given, else simulated (name, seed, scenarios) into the folder.
    let mut set =
        |given: &Option<PathBuf>, which: (&str, u64, u64)| split(out, given, which, &sim, observer);
    let train = set(&s.data, ("train", train_seed, s.train_scenarios))?;
    let val = set(&s.val, ("val", val_seed, s.val_scenarios))?;
    let test_ds = set(&s.test, ("test", test_seed, s.test_scenarios))?;
    let test = pipeline::load_all(&test_ds, &|| {}).map_err(pipeline_error("test set"))?;
    let test_gt = pipeline::ground_truths(&test).map_err(pipeline_error("test set"))?;
    Ok(Splits {
        train,
        val,
        test,
        test_gt,
    })
}

/// Scores `preds` on the test set with the standard evaluation (K = 1 and 6, every second).
fn score(gt: &[GroundTruth], preds: &[Prediction], source: &Path) -> Result<MetricsReport> {
    pipeline::score(gt, preds.iter().cloned().map(Ok), source).map_err(pipeline_error("test set"))
}

/// The baselines' test-set reports, computed once per folder.
fn baselines(
    out: &Path,
    s: &Settings,
    sp: &Splits,
    observer: &mut dyn Observer,
) -> Result<Vec<(String, MetricsReport)>> {
    // Each scenario's own future; nn compares the protocol's observed steps. Train and test are
    // separate simulations: a shared track id is chance, so it is not excluded.
    let opts = BaselineOptions {
        obs_steps: Some(s.protocol.obs_len()),
        ..BaselineOptions::default()
    };
    let mut res = Vec::new();
    for baseline in Baseline::ALL {
        let name = baseline.name();
        let path = out.join("baselines").join(format!("{name}.json"));
        if path.is_file() {
            res.push((name.to_string(), read_json(&path)?));
            continue;
        }
        observer.stage(&format!("baseline {name} on the test set"));
        let predictor = BaselinePredictor::build(baseline, &opts, Some(&sp.train), &|| {})
            .map_err(pipeline_error(name))?;
        let preds =
            pipeline::predict_all(&predictor, &sp.test, &|| {}).map_err(pipeline_error(name))?;
        let report = score(&sp.test_gt, &preds, &path)?;
        write_json(&path, &report)?;
        res.push((name.to_string(), report));
    }
    Ok(res)
}

/// Resolves the step budget: as given, or by timing a few steps of the full model.
fn resolve_steps(
    out: &Path,
    s: &Settings,
    sp: &Splits,
    device: DeviceSpec,
    observer: &mut dyn Observer,
) -> Result<u64> {
    let minutes = match s.budget {
        Budget::Steps(n) => return Ok(n),
        Budget::Minutes(m) => m,
    };
    let probe_steps: u64 = if s.quick { 2 } else { 10 };
    observer.stage(&format!(
        "timing {probe_steps} steps of the full model to turn {minutes} min into steps"
    ));
    let dir = out.join("probe");
    if dir.exists() {
        std::fs::remove_dir_all(&dir).map_err(|e| ExperimentError::io(&dir, e))?;
    }
    let full = matrix::variant(matrix::FULL)
        .ok_or_else(|| ExperimentError::Config("the full model is missing".into()))?;
    let tc = train_config(s, probe_steps, batches_per_epoch(s, sp), s.seed);
    let t = std::time::Instant::now();
    let options = TrainOptions {
        device,
        ..TrainOptions::default()
    };
    let outcome = fit(&dir, full, s, tc, sp, &options, &mut ())?;
    let secs = t.elapsed().as_secs_f64();
    let rate = outcome
        .records
        .iter()
        .filter_map(|r| r.scenarios_per_s)
        .next_back()
        .map(|sps| sps / s.batch_size as f64)
        .unwrap_or(outcome.state.step as f64 / secs.max(1e-9));
    std::fs::remove_dir_all(&dir).map_err(|e| ExperimentError::io(&dir, e))?;
    Ok(((minutes * 60.0 * rate).floor() as u64).max(1))
}

/// The run config of JAL-MTP `variant`: the settings' network with the variant's switches,
/// chosen by the paper's plain top-k (its rows are top-k, not jalmtp's default k-medians).
fn jalmtp_run_config(variant: &Variant, s: &Settings, tc: TrainConfig) -> JalMtpRunConfig {
    JalMtpRunConfig {
        inference: InferenceConfig::default().with_selection(Selection::TopK),
        ..JalMtpRunConfig::for_model(variant.apply(&s.model), tc)
    }
}

/// Trains (or, with `options.resume`, resumes) `variant` into `dir` with `tc`, through the
/// library's training entry of its network (the one `jalmtp train` and `jalmtp demo` call).
fn fit(
    dir: &Path,
    variant: &Variant,
    s: &Settings,
    tc: TrainConfig,
    sp: &Splits,
    options: &TrainOptions,
    observer: &mut dyn TrainObserver,
) -> Result<TrainOutcome> {
    match variant.network {
        Network::JalMtp => {
            let run = jalmtp_run_config(variant, s, tc);
            fit_run(dir, variant, run, sp, options, observer)
        }
        Network::LaneGcn => {
            let l = s.lanegcn.clone().ok_or_else(|| {
                ExperimentError::Config("the experiment's settings have no LaneGCN part".into())
            })?;
            let run: LaneGcnRunConfig = RunConfig {
                protocol: Protocol::of_lengths(l.model.obs_len, l.model.fut_len),
                model: l.model,
                features: l.features.settings(),
                training: tc,
                inference: NoInference {},
            };
            fit_run(dir, variant, run, sp, options, observer)
        }
    }
}

/// [`fit`] with the run config built.
fn fit_run<C: NetworkRunConfig>(
    dir: &Path,
    variant: &Variant,
    mut run: C,
    sp: &Splits,
    options: &TrainOptions,
    observer: &mut dyn TrainObserver,
) -> Result<TrainOutcome> {
    let what = || format!("training {} into {}", variant.id, dir.display());
    if options.resume {
        let saved_path = RunDir::new(dir).config_path();
        let saved = C::read_saved(&saved_path).map_err(|source| ExperimentError::Train {
            what: what(),
            source,
        })?;
        // The parts the run started with (its machine's, when none were asked for): the
        // resumed run must keep them to continue the same weights.
        if run.training().parts.is_none() {
            run.training_mut().parts = saved.training().parts;
        }
        if saved != run {
            return Err(ExperimentError::Folder {
                path: dir.to_path_buf(),
                message: "holds a run with another config than this experiment's; remove it to train it again".into(),
            });
        }
    }
    run.train(sp.train.clone(), sp.val.clone(), dir, options, observer)
        .map(|r| r.outcome)
        .map_err(|source| ExperimentError::Train {
            what: what(),
            source,
        })
}

/// Trains, scores and records one configuration and seed; a finished one is read back.
fn run_one(
    out: &Path,
    plan: &Plan,
    variant: &Variant,
    seed_index: usize,
    sp: &Splits,
    observer: &mut dyn Observer,
) -> Result<(SeedResult, bool)> {
    let dir = out
        .join("runs")
        .join(variant.id)
        .join(format!("seed-{seed_index}"));
    let scores = dir.join("scores.json");
    if scores.is_file() {
        return Ok((read_json(&scores)?, false));
    }
    let s = &plan.settings;
    let seed = s.seed.wrapping_add(seed_index as u64);
    let tc = train_config(s, plan.steps_per_model, batches_per_epoch(s, sp), seed);
    // Resume only from a checkpoint; a run stopped before its first one starts over.
    let resume = RunDir::new(&dir).last().resolve().is_some();
    observer.stage(&format!(
        "{} {} (seed {seed}): {} steps",
        if resume { "resuming" } else { "training" },
        variant.id,
        plan.steps_per_model
    ));
    let options = TrainOptions {
        resume,
        device: plan.device,
        ..TrainOptions::default()
    };
    let outcome = fit(&dir, variant, s, tc, sp, &options, observer.training())?;
    // The best checkpoint (else the last), scored with the paper's top-k and, for the full
    // model, with jalmtp's default selection too.
    let load = |rule: Selection, what: &str| -> Result<ModelPredictor> {
        plan.device
            .device()
            .map_err(TrainError::from)
            .and_then(|d| ModelPredictor::load_on(&dir, &d))
            .and_then(|m| m.with_selection(rule))
            .map_err(|source| ExperimentError::Train {
                what: format!(
                    "loading the trained {} from {} ({what})",
                    variant.id,
                    dir.display()
                ),
                source,
            })
    };
    let predict = |p: &ModelPredictor, what: &str| -> Result<Vec<Prediction>> {
        let mut preds = Vec::with_capacity(sp.test.len());
        for chunk in sp.test.chunks(64) {
            for (r, sc) in p.predict_many(chunk).into_iter().zip(chunk) {
                preds.push(r.map_err(|source| ExperimentError::Eval {
                    what: format!(
                        "{} ({what}): predicting test scenario {}",
                        variant.id, sc.id
                    ),
                    source,
                })?);
            }
        }
        Ok(preds)
    };
    let top_k = score(
        &sp.test_gt,
        &predict(&load(Selection::TopK, "top-k")?, "top-k")?,
        &dir,
    )?;
    let default_selection = if variant.id == matrix::FULL {
        let rule = Selection::default_rule();
        let m = load(rule, "default selection")?;
        Some(score(
            &sp.test_gt,
            &predict(&m, "default selection")?,
            &dir,
        )?)
    } else {
        None
    };
    let result = SeedResult {
        variant: variant.id.to_string(),
        seed_index,
        seed,
        steps: outcome.state.step,
        seconds: outcome.state.seconds,
        best_epoch: outcome.state.best_epoch,
        top_k,
        default_selection,
    };
    write_json(&scores, &result)?;
    Ok((result, true))
}

/// Runs (or continues) the paper's experiments in `opts.out`.
pub fn run_paper(opts: &Options, observer: &mut dyn Observer) -> Result<Outcome> {
    let s = settings(opts)?;
    let seeds = seeds(opts)?;
    let tables = if opts.tables.is_empty() {
        Table::ALL.to_vec()
    } else {
        opts.tables.clone()
    };
    let out = opts.out.as_path();
    let stored = open_folder(out, &s)?;
    std::fs::create_dir_all(out).map_err(|e| ExperimentError::io(out, e))?;
    let sp = splits(out, &s, observer)?;
    let steps_per_model = match &stored {
        Some(p) => p.steps_per_model,
        None => resolve_steps(out, &s, &sp, opts.device, observer)?,
    };
    let plan = Plan {
        settings: s,
        steps_per_model,
        seeds,
        tables: tables.clone(),
        device: opts.device,
    };
    write_json(&out.join(MARKER), &plan)?;
    let base = baselines(out, &plan.settings, &sp, observer)?;

    let variants = variants_for(&tables);
    let mut done: BTreeMap<String, Vec<SeedResult>> = BTreeMap::new();
    let (mut trained, mut reused) = (0, 0);
    // Written before the first run too, so the folder has its tables (baselines) at once.
    report::write(out, &plan, &variants, &done, &base)?;
    // Seed-major: every configuration gets its first seed before any gets a second, so a
    // partial run has the widest table.
    for seed_index in 0..seeds {
        for v in &variants {
            let (r, new) = run_one(out, &plan, v, seed_index, &sp, observer)?;
            done.entry(v.id.to_string()).or_default().push(r);
            if new {
                trained += 1;
                let w = report::write(out, &plan, &variants, &done, &base)?;
                observer.stage(&format!(
                    "{} seed {seed_index} scored; {} updated",
                    v.id,
                    w.results_md.display()
                ));
            } else {
                reused += 1;
            }
        }
    }
    let written = report::write(out, &plan, &variants, &done, &base)?;
    Ok(Outcome {
        results_md: written.results_md,
        results_json: written.results_json,
        plots: written.plots,
        trained,
        reused,
        claims: written.claims,
        markdown: written.markdown,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(quick: bool) -> Options {
        Options {
            out: PathBuf::from("x"),
            budget: None,
            seeds: None,
            train_scenarios: None,
            val_scenarios: None,
            test_scenarios: None,
            tables: vec![],
            quick,
            data: None,
            val: None,
            test: None,
            seed: 0,
            protocol: Protocol::Av1,
            device: DeviceSpec::Cpu,
            parts: None,
        }
    }

    #[test]
    fn settings_follow_quick_and_check_values() {
        let s = settings(&opts(false)).unwrap();
        assert_eq!(
            (s.train_scenarios, s.val_scenarios, s.test_scenarios),
            (2000, 300, 500)
        );
        assert_eq!(s.budget, Budget::Steps(DEFAULT_STEPS));
        let full = matrix::variant(matrix::FULL).unwrap();
        let run = jalmtp_run_config(full, &s, TrainConfig::default());
        assert_eq!(run.inference.selection, Selection::TopK);
        assert_eq!(s.model.hidden, 32);
        let q = settings(&opts(true)).unwrap();
        assert_eq!((q.train_scenarios, q.budget), (40, Budget::Steps(3)));
        let mut o = opts(false);
        o.budget = Some(Budget::Minutes(-1.0));
        assert!(settings(&o).is_err());
        o.budget = Some(Budget::Steps(0));
        assert!(settings(&o).is_err());
        let mut o = opts(false);
        o.test_scenarios = Some(0);
        assert!(settings(&o).is_err());
        let mut o = opts(false);
        o.seeds = Some(0);
        assert!(seeds(&o).is_err());
    }

    #[test]
    fn every_configuration_gets_the_same_steps_and_schedule() {
        let s = settings(&opts(false)).unwrap();
        let a = train_config(&s, 300, 63, 0);
        let b = train_config(&s, 300, 63, 1);
        assert_eq!(a.max_steps, Some(300));
        assert_eq!(a.epochs, Some(5), "enough epochs to reach the step budget");
        assert_eq!(a.schedule, b.schedule);
        match a.schedule {
            LrSchedule::Cosine { epochs, min_factor } => {
                assert!((epochs.unwrap() * 63.0 - 300.0).abs() < 1e-9);
                assert_eq!(min_factor, 0.1);
            }
            other => panic!("expected a cosine schedule, got {other:?}"),
        }
        assert_ne!(a.seed, b.seed);
    }

    #[test]
    fn folders_are_checked() {
        let dir = tempfile::tempdir().unwrap();
        let s = settings(&opts(true)).unwrap();
        assert!(open_folder(&dir.path().join("new"), &s).unwrap().is_none());
        std::fs::write(dir.path().join("thesis.tex"), "x").unwrap();
        let e = open_folder(dir.path(), &s).unwrap_err().to_string();
        assert!(e.contains("not an experiment folder"), "{e}");

        let exp = dir.path().join("exp");
        std::fs::create_dir_all(&exp).unwrap();
        let plan = Plan {
            settings: s.clone(),
            steps_per_model: 7,
            seeds: 2,
            tables: vec![Table::Two],
            device: DeviceSpec::Cpu,
        };
        write_json(&exp.join(MARKER), &plan).unwrap();
        assert_eq!(open_folder(&exp, &s).unwrap().unwrap().steps_per_model, 7);
        let other = Settings {
            test_scenarios: 11,
            ..s
        };
        let e = open_folder(&exp, &other).unwrap_err().to_string();
        assert!(e.contains("test_scenarios: 10 vs 11"), "{e}");
    }
}
