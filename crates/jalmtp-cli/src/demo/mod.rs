//! `jalmtp demo`: the whole pipeline in one command, on a fresh clone with nothing downloaded:
//! simulate a training and a validation set, run the baselines, train a small JAL-MTP for a
//! time budget, predict, evaluate everything, plot, and print where each file is.
//!
//! Every stage calls the library crates directly (no sub-process). The output folder holds
//! `demo.json` (the settings used); a folder holding it is a previous demo and is cleared
//! before a new one, any other non-empty folder is refused so nothing of the user's is
//! deleted.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use jalmtp_data::{Dataset, Protocol};
use jalmtp_model::JalMtpConfig;
use jalmtp_model::training::{JalMtpRunConfig, LrSchedule, TrainConfig};

mod report;
mod stages;

/// Arguments of `jalmtp demo`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output folder (created; a previous demo's folder is cleared, any other non-empty
    /// folder is refused).
    #[arg(long, default_value = "demo-out")]
    pub out: PathBuf,
    /// Simulated training scenarios (default 2000; 40 with --quick).
    #[arg(long)]
    pub train_scenarios: Option<u64>,
    /// Simulated validation scenarios (default 300; 10 with --quick).
    #[arg(long)]
    pub val_scenarios: Option<u64>,
    /// Training budget in minutes (default 12, so the demo ends in about 13 min on 2 cores).
    #[arg(long)]
    pub minutes: Option<f64>,
    /// Seed of the training set and of the network (the validation set uses seed + 1, so its
    /// maps are different ones).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Tiny sizes (a few seconds): 40/10 scenarios, a tiny network, 3 training steps.
    #[arg(long)]
    pub quick: bool,
    /// Scene images written (default 6; 2 with --quick).
    #[arg(long)]
    pub scenes: Option<usize>,
    // The simulated scenarios' window and the network's lengths (default av1).
    #[command(flatten)]
    pub protocol: crate::ProtocolArg,
    /// Device and batch parts of the training (and of the model's predictions).
    #[command(flatten)]
    pub compute: crate::device::TrainDeviceArgs,
}

/// Sizes and budgets after applying `--quick` and the overrides.
#[derive(Debug, Clone, serde::Serialize)]
struct Plan {
    out: PathBuf,
    train_scenarios: u64,
    val_scenarios: u64,
    train_seed: u64,
    val_seed: u64,
    quick: bool,
    scenes: usize,
    device: jalmtp_model::DeviceSpec,
    run: JalMtpRunConfig,
}

/// Default training budget, minutes: with simulation, baselines, prediction and plots the
/// default demo stays under ~15 minutes on 2 cores.
const DEFAULT_MINUTES: f64 = 12.0;

/// Training throughput of the demo preset on 2 cores, scenarios/s, validation included, used to
/// stretch the cosine schedule over the epochs the time budget will hold. With the fused
/// training ops `bench model --hidden 32` gives 151-152 on this project's machine kind
/// (BENCHMARKS.md, "Fused training ops with a hand-written backward"), and the demo then ran
/// at 174 with validation (63 epochs, the cosine sized for 47: the last quarter at the floor
/// rate). 130 stays below what slower machines reach: an underestimate only leaves the last
/// epochs at the floor rate, an overestimate would stop before the decay ends.
const DEMO_SCENARIOS_PER_S: f64 = 130.0;

/// [`DEMO_SCENARIOS_PER_S`] at `protocol`: Argoverse 2's 50 + 60 steps run the encoder and the
/// decoder 2.2x as many steps, and `bench model --protocol av2 --hidden 32` trains at
/// 0.53-0.61x the av1 rate (BENCHMARKS.md, "The Argoverse 2 protocol: cost"); the lower end,
/// rounded down, as for the av1 rate.
fn demo_scenarios_per_s(protocol: Protocol) -> f64 {
    match protocol {
        Protocol::Av1 => DEMO_SCENARIOS_PER_S,
        Protocol::Av2 => DEMO_SCENARIOS_PER_S * AV2_TRAIN_SPEED,
    }
}

/// Training throughput at av2 over av1 (`jalmtp bench model`, d = 32, B = 32).
const AV2_TRAIN_SPEED: f64 = 0.5;

fn plan(args: &Args) -> anyhow::Result<Plan> {
    let (train_n, val_n, scenes) = if args.quick {
        (40, 10, 2)
    } else {
        (2000, 300, 6)
    };
    let train_scenarios = args.train_scenarios.unwrap_or(train_n);
    let val_scenarios = args.val_scenarios.unwrap_or(val_n);
    if train_scenarios == 0 || val_scenarios == 0 {
        bail!("--train-scenarios and --val-scenarios must be >= 1");
    }
    if let Some(m) = args.minutes
        && !(m.is_finite() && m > 0.0)
    {
        bail!("--minutes must be > 0, got {m}");
    }
    let protocol = args.protocol.protocol.unwrap_or_default();
    let (model, training) = if args.quick {
        // A tiny network and three steps: the pipeline is exercised, not the accuracy.
        let model = JalMtpConfig::quick();
        let training = TrainConfig {
            epochs: Some(1),
            minutes: args.minutes,
            max_steps: Some(3),
            batch_size: 8,
            seed: args.seed,
            prefetch: false,
            ..TrainConfig::default()
        };
        (model, training)
    } else {
        // The model crate's demo preset (the default network at d = 32, docs/SPEC.md#presets; about
        // 2x faster to train on 2 cores); the time budget ends it. A time budget has no epoch count
        // for a step schedule to count down from, and with a constant rate the validation minFDE6
        // swung by 0.5 m between epochs (8-minute demo: 2.50 best, 3.02 the epoch before): decay
        // along a cosine to 10% over the epochs the budget is expected to hold, so the last
        // checkpoints are the settled ones.
        let minutes = args.minutes.unwrap_or(DEFAULT_MINUTES);
        let expected_epochs =
            (minutes * 60.0 * demo_scenarios_per_s(protocol) / train_scenarios as f64).max(1.0);
        let training = TrainConfig {
            epochs: None,
            minutes: Some(minutes),
            seed: args.seed,
            schedule: LrSchedule::Cosine {
                epochs: Some(expected_epochs),
                min_factor: 0.1,
            },
            ..TrainConfig::default()
        };
        (JalMtpConfig::demo(), training)
    };
    let mut run = JalMtpRunConfig::for_model(model.with_protocol(protocol), training);
    run.training.parts = args.compute.parts()?;
    run.validate().context("demo run config")?;
    Ok(Plan {
        out: args.out.clone(),
        train_scenarios,
        val_scenarios,
        train_seed: args.seed,
        // A different seed gives different procedural maps (map generation is seeded).
        val_seed: args.seed.wrapping_add(1),
        quick: args.quick,
        scenes: args.scenes.unwrap_or(scenes),
        device: args.compute.spec(),
        run,
    })
}

/// Marker of a demo folder (the plan, as JSON).
const MARKER: &str = "demo.json";
/// What the demo writes under its folder (cleared before a new demo).
const OWNED: [&str; 6] = [
    "data",
    "predictions",
    "run",
    "plots",
    "results.md",
    "results.json",
];

/// Creates `out`, or clears a previous demo in it; refuses a foreign non-empty folder.
fn prepare_out(out: &Path) -> anyhow::Result<()> {
    if out.exists() {
        if !out.is_dir() {
            bail!("--out {}: exists and is not a folder", out.display());
        }
        let non_empty = std::fs::read_dir(out)
            .with_context(|| format!("--out {}: reading the folder", out.display()))?
            .next()
            .is_some();
        if non_empty && !out.join(MARKER).is_file() {
            bail!(
                "--out {}: folder is not empty and holds no {MARKER} (not a demo folder); \
                 choose another --out",
                out.display()
            );
        }
        for name in OWNED {
            let p = out.join(name);
            if p.is_dir() {
                std::fs::remove_dir_all(&p)
                    .with_context(|| format!("clearing the previous demo's {}", p.display()))?;
            } else if p.is_file() {
                std::fs::remove_file(&p)
                    .with_context(|| format!("clearing the previous demo's {}", p.display()))?;
            }
        }
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    Ok(())
}

fn stage(n: usize, what: &str) -> Instant {
    eprintln!("\n== [{n}/7] {what}");
    Instant::now()
}

/// The folders of a demo under its `--out`.
pub(super) struct Dirs {
    train: PathBuf,
    val: PathBuf,
    pred: PathBuf,
    run: PathBuf,
    plot: PathBuf,
}

impl Dirs {
    fn new(out: &Path) -> Self {
        Dirs {
            train: out.join("data/train"),
            val: out.join("data/val"),
            pred: out.join("predictions"),
            run: out.join("run"),
            plot: out.join("plots"),
        }
    }
}

/// Runs `jalmtp demo`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let total = Instant::now();
    let plan = plan(&args)?;
    let out = plan.out.clone();
    prepare_out(&out)?;
    let marker = out.join(MARKER);
    std::fs::write(&marker, serde_json::to_string_pretty(&plan)?)
        .with_context(|| format!("writing {}", marker.display()))?;
    let dirs = Dirs::new(&out);
    let mut timings: Vec<(&str, f64)> = Vec::new();

    let t = stage(1, "simulating the training and validation sets");
    let sim = stages::simulate_sets(&plan, &dirs)?;
    timings.push(("simulate", t.elapsed().as_secs_f64()));
    let val_ds = Dataset::open(&dirs.val).with_context(|| format!("{}", dirs.val.display()))?;
    let val = stages::load_all(&val_ds, "loading validation set")?;
    let gts = jalmtp::pipeline::ground_truths(&val).context("validation set")?;

    let t = stage(2, "baselines on the validation set (cv, lane-cv, nn)");
    let mut models = stages::run_baselines(&plan, &dirs, &val)?;
    timings.push(("baselines", t.elapsed().as_secs_f64()));

    let t = stage(3, &stages::training_title(&plan));
    let outcome = stages::train_model(&plan, &dirs, val_ds)?;
    timings.push(("train", t.elapsed().as_secs_f64()));

    let t = stage(4, "predicting the validation set with JAL-MTP");
    let (preds, files) = stages::predict_jalmtp(&dirs, &val, plan.device)?;
    models.extend(files);
    timings.push(("predict", t.elapsed().as_secs_f64()));

    let t = stage(5, "evaluating (K = 1 and 6)");
    let results = report::evaluate_models(&models, &gts, sim.num_future, val.len())?;
    let written = report::write_results(&plan, &out, &outcome, &results, sim.num_future)?;
    timings.push(("evaluate", t.elapsed().as_secs_f64()));

    let t = stage(6, "plotting");
    let plots = report::draw_plots(&plan, &dirs, &val, &preds, &results)?;
    timings.push(("plots", t.elapsed().as_secs_f64()));

    stage(7, "summary");
    println!("demo finished in {:.0} s", total.elapsed().as_secs_f64());
    for (what, secs) in &timings {
        println!("  {what:<10} {secs:>7.1} s");
    }
    report::print_files(&dirs, &results, &written, &plots);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(quick: bool) -> Args {
        Args {
            out: PathBuf::from("x"),
            train_scenarios: None,
            val_scenarios: None,
            minutes: None,
            seed: 3,
            quick,
            scenes: None,
            protocol: Default::default(),
            compute: crate::device::TrainDeviceArgs {
                device: crate::device::DeviceArgs {
                    device: jalmtp_model::DeviceSpec::Cpu,
                },
                parts: None,
            },
        }
    }

    #[test]
    fn plans_follow_quick_and_overrides() {
        let p = plan(&args(false)).unwrap();
        assert_eq!((p.train_scenarios, p.val_scenarios), (2000, 300));
        assert_eq!(p.run.training.minutes, Some(DEFAULT_MINUTES));
        // 12 min x 60 s x 130 scenarios/s over 2000 scenarios: the cosine spans 46.8 epochs.
        match p.run.training.schedule {
            LrSchedule::Cosine { epochs, min_factor } => {
                assert!((epochs.unwrap() - 46.8).abs() < 1e-9, "{epochs:?}");
                assert_eq!(min_factor, 0.1);
            }
            other => panic!("expected a cosine schedule, got {other:?}"),
        }
        assert_eq!((p.train_seed, p.val_seed), (3, 4));
        let q = plan(&args(true)).unwrap();
        assert_eq!((q.train_scenarios, q.val_scenarios), (40, 10));
        assert_eq!(q.run.training.max_steps, Some(3));
        assert_eq!(q.run.feature_config().proposals.max_proposals, 2);
        assert_eq!(q.run.protocol, Some(Protocol::Av1));
        let mut a = args(true);
        a.protocol.protocol = Some(Protocol::Av2);
        let p = plan(&a).unwrap();
        assert_eq!((p.run.model.obs_len, p.run.model.fut_len), (50, 60));
        assert_eq!(p.run.protocol, Some(Protocol::Av2));
        let mut a = args(false);
        a.minutes = Some(0.0);
        assert!(plan(&a).is_err());
        let mut a = args(true);
        a.val_scenarios = Some(0);
        assert!(plan(&a).is_err());
    }

    #[test]
    fn foreign_folders_are_refused_and_demo_folders_cleared() {
        let dir = tempfile::tempdir().unwrap();
        let foreign = dir.path().join("mine");
        std::fs::create_dir_all(&foreign).unwrap();
        std::fs::write(foreign.join("thesis.tex"), "x").unwrap();
        let e = format!("{:#}", prepare_out(&foreign).unwrap_err());
        assert!(e.contains("not a demo folder"), "{e}");
        assert!(foreign.join("thesis.tex").is_file());

        let demo = dir.path().join("demo");
        std::fs::create_dir_all(demo.join("run/last")).unwrap();
        std::fs::write(demo.join(MARKER), "{}").unwrap();
        std::fs::write(demo.join("results.md"), "old").unwrap();
        std::fs::write(demo.join("notes.txt"), "keep").unwrap();
        prepare_out(&demo).unwrap();
        assert!(!demo.join("run").exists() && !demo.join("results.md").exists());
        assert!(demo.join("notes.txt").is_file());

        let file = dir.path().join("f");
        std::fs::write(&file, "x").unwrap();
        assert!(prepare_out(&file).is_err());
    }
}
