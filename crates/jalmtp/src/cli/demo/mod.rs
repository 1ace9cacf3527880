//! `jalmtp demo`: the whole pipeline in one command, on a fresh clone with nothing downloaded:
//! simulate a training and a validation set, run the baselines, train a small JAL-MTP for a
//! time budget, predict, evaluate everything, plot, and print where each file is.
//!
//! Every stage calls the library crates directly (no sub-process). The output folder holds
//! `demo.json` (the settings used); a folder holding it is a previous demo and is cleared
//! before a new one, any other non-empty folder is refused so nothing of the user's is
//! deleted.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use jalmtp_data::{Dataset, Scenario};
use jalmtp_eval::io::{PredictionWriter, read_predictions};
use jalmtp_eval::{EvalConfig, GroundTruth, MetricsReport, Prediction, evaluate, ground_truth};
use jalmtp_model::JalMtpConfig;
use jalmtp_model::burn::tensor::Device;
use jalmtp_model::training::{
    BatchLoader, JalMtpRunConfig, JalMtpTask, LrSchedule, ModelPredictor, RunDir,
    ScenarioFeatureSource, TrainConfig, Trainer, collate_features,
};
use jalmtp_plot::{
    CalibrationPlot, CalibrationSeries, CurvesPlot, HorizonPlot, HorizonSeries, ImageFormat,
    PredictionSet, SceneConfig, ScenePlot, TrainingLog, save,
};
use jalmtp_sim::{SimConfig, write_dataset};
use rayon::prelude::*;

use super::plot::{calibration_series, horizon_series};
use super::predict::{PredictorOptions, load_predictor};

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
    run: JalMtpRunConfig,
}

/// Default training budget, minutes: with simulation, baselines, prediction and plots the
/// default demo stays under ~15 minutes on 2 cores.
const DEFAULT_MINUTES: f64 = 12.0;

/// Training throughput of the demo preset on 2 cores, scenarios/s, validation included, used to
/// stretch the cosine schedule over the epochs the time budget will hold. The demo measured
/// 62-67 when `bench model --hidden 32` gave ~64; with only the best lane decoded in training
/// the bench gives ~128 (BENCHMARKS.md, issue 10). 100 allows for loading and validation
/// until a demo run measures it: an underestimate only leaves the last epochs at the floor
/// rate, an overestimate would stop before the decay ends.
const DEMO_SCENARIOS_PER_S: f64 = 100.0;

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
    let (model, training) = if args.quick {
        // A tiny network and three steps: the pipeline is exercised, not the accuracy.
        let model = JalMtpConfig {
            hidden: 8,
            max_agents: 4,
            max_lanes: 2,
            lane_nodes: 20,
            window_max: 6,
            ..JalMtpConfig::default()
        };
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
        // The model crate's demo preset (MODEL.md's network at d = 32, about 2x faster to
        // train on 2 cores); the time budget ends it.
        // A time budget has no epoch count for a step schedule to count down from, and with a
        // constant rate the validation minFDE6 swung by 0.5 m between epochs (8-minute demo:
        // 2.50 best, 3.02 the epoch before): decay along a cosine to 10% over the epochs the
        // budget is expected to hold, so the last checkpoints are the settled ones.
        let minutes = args.minutes.unwrap_or(DEFAULT_MINUTES);
        let expected_epochs =
            (minutes * 60.0 * DEMO_SCENARIOS_PER_S / train_scenarios as f64).max(1.0);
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
    let run = JalMtpRunConfig::for_model(model, training);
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

fn bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    if let Ok(style) = ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} [{elapsed}<{eta}]")
    {
        pb.set_style(style);
    }
    pb.set_message(what.to_string());
    pb
}

/// Loads every scenario of `ds` in parallel (the validation set is small; it is reused by
/// every predictor, the evaluation and the plots).
fn load_all(ds: &Dataset, what: &str) -> anyhow::Result<Vec<Scenario>> {
    let pb = bar(ds.len() as u64, what);
    let out = (0..ds.len())
        .into_par_iter()
        .map(|i| {
            let s = ds
                .load(i)
                .with_context(|| format!("{}", ds.entries[i].scenario_path.display()));
            pb.inc(1);
            s
        })
        .collect::<anyhow::Result<Vec<_>>>();
    pb.finish_and_clear();
    out
}

fn write_predictions(path: &Path, preds: &[Prediction]) -> anyhow::Result<()> {
    let mut w = PredictionWriter::create(path).with_context(|| format!("{}", path.display()))?;
    for p in preds {
        w.write(p)
            .with_context(|| format!("{}: writing {}", path.display(), p.scenario_id))?;
    }
    w.finish()
        .with_context(|| format!("{}: finishing", path.display()))
}

/// One model's scores, in the order of the table.
#[derive(Debug, Clone, serde::Serialize)]
struct ModelResult {
    name: String,
    predictions: PathBuf,
    report: MetricsReport,
}

/// Markdown table of the full-horizon K = 1 and K = 6 rows, one row per model, then the top-1
/// calibration at K = 6 (ECE, Brier of "the top-ranked is the best") and the share of
/// scenarios whose six endpoints lie within 5 m of each other.
fn results_table(results: &[ModelResult], horizon: usize) -> String {
    let mut s = String::from(
        "| model | minADE1 | minFDE1 | MR1 | minADE6 | minFDE6 | MR6 | p-minFDE6 | brier-minFDE6 \
         | top-1 ECE | top-1 Brier | collapsed |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in results {
        let one = r.report.row(1, horizon);
        let six = r.report.row(6, horizon);
        let cal = r.report.calibration.as_ref();
        let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.name,
            f(one.map(|r| r.min_ade)),
            f(one.map(|r| r.min_fde)),
            f(one.map(|r| r.mr)),
            f(six.map(|r| r.min_ade)),
            f(six.map(|r| r.min_fde)),
            f(six.map(|r| r.mr)),
            f(six.map(|r| r.p_min_fde)),
            f(six.map(|r| r.brier_min_fde)),
            f(cal.map(|c| c.ece)),
            f(cal.map(|c| c.top1_brier)),
            f(cal.map(|c| c.collapse_share)),
        ));
    }
    s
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
    let train_dir = out.join("data/train");
    let val_dir = out.join("data/val");
    let pred_dir = out.join("predictions");
    let run_dir = out.join("run");
    let plot_dir = out.join("plots");
    let mut timings: Vec<(&str, f64)> = Vec::new();

    // 1. Simulate.
    let t = stage(1, "simulating the training and validation sets");
    let sim = SimConfig::default();
    let model_cfg = &plan.run.model;
    if sim.num_observed != model_cfg.obs_len || sim.num_future != model_cfg.fut_len {
        // Invariant of the defaults (20 + 30 steps, AV1 style), checked rather than assumed.
        bail!(
            "simulator window {}+{} differs from the network's {}+{}",
            sim.num_observed,
            sim.num_future,
            model_cfg.obs_len,
            model_cfg.fut_len
        );
    }
    for (dir, seed, n, what) in [
        (&train_dir, plan.train_seed, plan.train_scenarios, "train"),
        (&val_dir, plan.val_seed, plan.val_scenarios, "val"),
    ] {
        let pb = bar(n, &format!("simulating {what}"));
        let summary = write_dataset(&sim, dir, seed, n, None, &|| pb.inc(1))
            .with_context(|| format!("simulating into {}", dir.display()))?;
        pb.finish_and_clear();
        eprintln!(
            "{what}: {} scenarios (seed {seed}) in {}, {:.0}% of focal agents leave on a branch",
            summary.scenarios,
            dir.display(),
            100.0 * summary.focal_branch as f64 / summary.scenarios.max(1) as f64
        );
    }
    timings.push(("simulate", t.elapsed().as_secs_f64()));

    let val_ds = Dataset::open(&val_dir).with_context(|| format!("{}", val_dir.display()))?;
    let val = load_all(&val_ds, "loading validation set")?;
    let gts: Vec<GroundTruth> = val
        .iter()
        .map(|s| ground_truth(s).with_context(|| format!("scenario {}: ground truth", s.id)))
        .collect::<anyhow::Result<_>>()?;

    // 2. Baselines.
    let t = stage(2, "baselines on the validation set (cv, lane-cv, nn)");
    std::fs::create_dir_all(&pred_dir)
        .with_context(|| format!("creating {}", pred_dir.display()))?;
    let opts = PredictorOptions {
        train: Some(train_dir.clone()),
        k: 6,
        horizon: None,
        // Train and val are separate simulations: a shared track id is a coincidence.
        nn_exclude_same_track: false,
        ..PredictorOptions::default()
    };
    let mut models: Vec<(String, PathBuf)> = Vec::new();
    for name in ["cv", "lane-cv", "nn"] {
        let predictor = load_predictor(name, &opts)?;
        let pb = bar(val.len() as u64, &format!("predicting {name}"));
        let preds = val
            .par_iter()
            .map(|s| {
                let p = predictor
                    .predict(s)
                    .with_context(|| format!("scenario {}: predicting with {name}", s.id));
                pb.inc(1);
                p
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        pb.finish_and_clear();
        let path = pred_dir.join(format!("{name}.jsonl"));
        write_predictions(&path, &preds)?;
        models.push((name.to_string(), path));
    }
    timings.push(("baselines", t.elapsed().as_secs_f64()));

    // 3. Train.
    let t = stage(
        3,
        &format!(
            "training JAL-MTP ({}, hidden {})",
            match (plan.run.training.minutes, plan.run.training.max_steps) {
                (_, Some(s)) => format!("{s} steps"),
                (Some(m), None) => format!("{m} min"),
                (None, None) => "epochs".to_string(),
            },
            model_cfg.hidden
        ),
    );
    let train_ds = Dataset::open(&train_dir).with_context(|| format!("{}", train_dir.display()))?;
    let tc = &plan.run.training;
    let feats = plan.run.features.clone();
    let train_loader = BatchLoader::new(
        ScenarioFeatureSource::new(train_ds, feats.clone()),
        tc.batch_size,
        collate_features(feats.clone()),
    )
    .drop_last(tc.drop_last)
    .limit(tc.max_train_scenarios);
    let val_loader = BatchLoader::new(
        ScenarioFeatureSource::new(val_ds, feats.clone()),
        tc.batch_size,
        collate_features(feats),
    )
    .limit(tc.max_val_scenarios);
    let json = serde_json::to_string_pretty(&plan.run).context("serialising the run config")?;
    let trainer = Trainer::new(
        JalMtpTask::new(model_cfg.clone()),
        tc.clone(),
        RunDir::new(&run_dir),
        json,
        Device::flex(),
    );
    let mut progress = super::train::Progress::default();
    let outcome = trainer
        .fit(&train_loader, &val_loader, false, &mut progress)
        .with_context(|| format!("training into {}", run_dir.display()))?;
    eprintln!(
        "trained {} steps ({} epochs, {:.0} s); best val minFDE6 {}",
        outcome.state.step,
        outcome.state.epoch,
        outcome.state.seconds,
        outcome
            .state
            .best_val_min_fde6
            .map_or("-".into(), |v| format!("{v:.3}"))
    );
    timings.push(("train", t.elapsed().as_secs_f64()));

    // 4. Predict with the trained model (its best checkpoint, else the last).
    let t = stage(4, "predicting the validation set with JAL-MTP");
    let model = ModelPredictor::load(&run_dir)
        .with_context(|| format!("loading the trained model from {}", run_dir.display()))?;
    let pb = bar(val.len() as u64, "predicting jalmtp");
    let mut preds = Vec::with_capacity(val.len());
    for chunk in val.chunks(64) {
        for (p, s) in model.predict_many(chunk).into_iter().zip(chunk) {
            preds.push(p.with_context(|| format!("scenario {}: predicting with JAL-MTP", s.id))?);
        }
        pb.inc(chunk.len() as u64);
    }
    pb.finish_and_clear();
    let jal_path = pred_dir.join("jalmtp.jsonl");
    write_predictions(&jal_path, &preds)?;
    models.push(("jalmtp".to_string(), jal_path.clone()));
    timings.push(("predict", t.elapsed().as_secs_f64()));

    // 5. Evaluate.
    let t = stage(5, "evaluating (K = 1 and 6)");
    let cfg = EvalConfig::default();
    let horizon = sim.num_future;
    let mut results = Vec::new();
    for (name, path) in &models {
        let p = read_predictions(path).with_context(|| format!("{}", path.display()))?;
        let report = evaluate(gts.iter().cloned(), p, &cfg, path)
            .with_context(|| format!("{}: evaluating", path.display()))?;
        results.push(ModelResult {
            name: name.clone(),
            predictions: path.clone(),
            report,
        });
    }
    let table = results_table(&results, horizon);
    println!(
        "\n{} validation scenarios, horizon {:.1} s, miss threshold {} m:\n\n{table}",
        val.len(),
        horizon as f64 / 10.0,
        cfg.miss_threshold
    );
    let md_path = out.join("results.md");
    let md = format!(
        "# jalmtp demo results\n\n{} training / {} validation scenarios (simulated, seeds {} / {}), \
         JAL-MTP trained {} steps ({:.0} s).\n\n{table}",
        plan.train_scenarios,
        plan.val_scenarios,
        plan.train_seed,
        plan.val_seed,
        outcome.state.step,
        outcome.state.seconds
    );
    std::fs::write(&md_path, md).with_context(|| format!("writing {}", md_path.display()))?;
    let json_path = out.join("results.json");
    let by_model: BTreeMap<&str, &ModelResult> =
        results.iter().map(|r| (r.name.as_str(), r)).collect();
    let json = serde_json::json!({
        "plan": &plan,
        "train_steps": outcome.state.step,
        "train_seconds": outcome.state.seconds,
        "models": by_model,
    });
    std::fs::write(&json_path, serde_json::to_string_pretty(&json)?)
        .with_context(|| format!("writing {}", json_path.display()))?;
    timings.push(("evaluate", t.elapsed().as_secs_f64()));

    // 6. Plots.
    let t = stage(6, "plotting");
    std::fs::create_dir_all(&plot_dir)
        .with_context(|| format!("creating {}", plot_dir.display()))?;
    let mut plots = Vec::new();
    let scene_cfg = SceneConfig {
        width: 800,
        height: 800,
        ..SceneConfig::default()
    };
    let n_scenes = plan.scenes.min(val.len());
    let pb = bar(n_scenes as u64, "scene plots");
    let scene_files = val
        .par_iter()
        .zip(&preds)
        .take(n_scenes)
        .map(|(s, p)| -> anyhow::Result<PathBuf> {
            let set = PredictionSet {
                trajectories: p.trajectories.clone(),
                probabilities: p.probabilities.clone(),
            };
            let plot = ScenePlot::new(s)
                .config(scene_cfg.clone())
                .proposals(super::plot::target_proposals(s))
                .predictions(&set)
                .with_context(|| format!("scenario {}: predictions to plot", s.id))?;
            let file = plot_dir.join(format!("scene_{}.png", s.id));
            save(&plot, &file, ImageFormat::Png)
                .with_context(|| format!("plotting scenario {}", s.id))?;
            pb.inc(1);
            Ok(file)
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    pb.finish_and_clear();
    plots.extend(scene_files);
    let metrics_csv = run_dir.join("metrics.csv");
    match TrainingLog::read(&metrics_csv) {
        Ok(log) => {
            let file = plot_dir.join("curves.png");
            save(
                &CurvesPlot::new(&log, "jalmtp demo training"),
                &file,
                ImageFormat::Png,
            )
            .with_context(|| format!("plotting {}", metrics_csv.display()))?;
            plots.push(file);
        }
        // A run stopped before its first logged record has no curve to draw: say so.
        Err(e) => eprintln!("no training curves: {e}"),
    }
    let series: Vec<HorizonSeries> = results
        .iter()
        .map(|r| horizon_series(r.name.clone(), &r.report, 6))
        .collect();
    let file = plot_dir.join("horizon.png");
    save(
        &HorizonPlot::new(&series).context("metric-by-horizon chart")?,
        &file,
        ImageFormat::Png,
    )
    .context("plotting the metric-by-horizon chart")?;
    plots.push(file);
    let series: Vec<CalibrationSeries> = results
        .iter()
        .filter_map(|r| {
            let c = r.report.calibration.as_ref()?;
            Some(calibration_series(r.name.clone(), c))
        })
        .collect();
    let file = plot_dir.join("calibration.png");
    save(
        &CalibrationPlot::new(&series).context("reliability diagram")?,
        &file,
        ImageFormat::Png,
    )
    .context("plotting the reliability diagram")?;
    plots.push(file);
    timings.push(("plots", t.elapsed().as_secs_f64()));

    // 7. Summary.
    stage(7, "summary");
    println!("demo finished in {:.0} s", total.elapsed().as_secs_f64());
    for (what, secs) in &timings {
        println!("  {what:<10} {secs:>7.1} s");
    }
    println!("files:");
    println!("  training set     {}", train_dir.display());
    println!("  validation set   {}", val_dir.display());
    for r in &results {
        println!("  {:<16} {}", r.name, r.predictions.display());
    }
    println!("  training run     {}", run_dir.display());
    println!("  results          {}", md_path.display());
    println!("                   {}", json_path.display());
    for p in &plots {
        println!("  plot             {}", p.display());
    }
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
        }
    }

    #[test]
    fn plans_follow_quick_and_overrides() {
        let p = plan(&args(false)).unwrap();
        assert_eq!((p.train_scenarios, p.val_scenarios), (2000, 300));
        assert_eq!(p.run.training.minutes, Some(DEFAULT_MINUTES));
        // 12 min x 60 s x 100 scenarios/s over 2000 scenarios: the cosine spans 36 epochs.
        match p.run.training.schedule {
            LrSchedule::Cosine { epochs, min_factor } => {
                assert!((epochs.unwrap() - 36.0).abs() < 1e-9, "{epochs:?}");
                assert_eq!(min_factor, 0.1);
            }
            other => panic!("expected a cosine schedule, got {other:?}"),
        }
        assert_eq!((p.train_seed, p.val_seed), (3, 4));
        let q = plan(&args(true)).unwrap();
        assert_eq!((q.train_scenarios, q.val_scenarios), (40, 10));
        assert_eq!(q.run.training.max_steps, Some(3));
        assert_eq!(q.run.features.proposals.max_proposals, 2);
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
