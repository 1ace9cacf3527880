//! The demo's stages that make data and models: simulate, baselines, train, predict.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use jalmtp_data::{Dataset, Scenario};
use jalmtp_eval::Prediction;
use jalmtp_eval::baselines::Baseline;
use jalmtp_eval::io::PredictionWriter;
use jalmtp_model::Selection;
use jalmtp_model::inference::ModelPredictor;
use jalmtp_model::training::{TrainOptions, TrainOutcome, train_jalmtp};
use jalmtp_sim::{SimConfig, write_dataset};
use rayon::prelude::*;

use super::{Dirs, Plan};
use crate::predict::{PredictorOptions, build_baseline};
use crate::progress::bar;

/// Loads every scenario of `ds` in parallel (the validation set is small; it is reused by
/// every predictor, the evaluation and the plots).
pub(super) fn load_all(ds: &Dataset, what: &str) -> anyhow::Result<Vec<Scenario>> {
    let pb = bar(ds.len() as u64, what);
    let out = jalmtp::pipeline::load_all(ds, &|| pb.inc(1)).context(what.to_string());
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

/// Stage 1: simulates the training set (seed S) and the validation set (seed S + 1, other maps);
/// returns the simulator config used.
pub(super) fn simulate_sets(plan: &Plan, dirs: &Dirs) -> anyhow::Result<SimConfig> {
    let sim = SimConfig::default().with_protocol(plan.run.protocol.unwrap_or_default());
    let model_cfg = &plan.run.model;
    if sim.num_observed != model_cfg.obs_len || sim.num_future != model_cfg.fut_len {
        // Both follow the plan's protocol: checked rather than assumed.
        bail!(
            "simulator window {}+{} differs from the network's {}+{}",
            sim.num_observed,
            sim.num_future,
            model_cfg.obs_len,
            model_cfg.fut_len
        );
    }
    for (dir, seed, n, what) in [
        (&dirs.train, plan.train_seed, plan.train_scenarios, "train"),
        (&dirs.val, plan.val_seed, plan.val_scenarios, "val"),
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
    Ok(sim)
}

/// Stage 2: the baselines (cv, lane-cv, nn on the training set) on `val`: (name, predictions file).
pub(super) fn run_baselines(
    plan: &Plan,
    dirs: &Dirs,
    val: &[Scenario],
) -> anyhow::Result<NamedFiles> {
    std::fs::create_dir_all(&dirs.pred)
        .with_context(|| format!("creating {}", dirs.pred.display()))?;
    let opts = PredictorOptions {
        train: Some(dirs.train.clone()),
        k: 6,
        horizon: None,
        // Train and val are separate simulations: a shared track id is a coincidence.
        nn_exclude_same_track: false,
        protocol: plan.run.protocol,
        ..PredictorOptions::default()
    };
    let mut models: NamedFiles = Vec::new();
    for baseline in Baseline::ALL {
        let name = baseline.name();
        let predictor = build_baseline(baseline, &opts)?;
        let pb = bar(val.len() as u64, &format!("predicting {name}"));
        let preds = jalmtp::pipeline::predict_all(&predictor, val, &|| pb.inc(1));
        pb.finish_and_clear();
        let preds = preds?;
        let path = dirs.pred.join(format!("{name}.jsonl"));
        write_predictions(&path, &preds)?;
        models.push((name.to_string(), path));
    }
    Ok(models)
}

/// The header of the training stage: its budget and the network's width.
pub(super) fn training_title(plan: &Plan) -> String {
    format!(
        "training JAL-MTP ({}, hidden {})",
        match (plan.run.training.minutes, plan.run.training.max_steps) {
            (_, Some(s)) => format!("{s} steps"),
            (Some(m), None) => format!("{m} min"),
            (None, None) => "epochs".to_string(),
        },
        plan.run.model.hidden
    )
}

/// Stage 3: trains JAL-MTP through the library's training entry, as `jalmtp train` does.
pub(super) fn train_model(
    plan: &Plan,
    dirs: &Dirs,
    val_ds: Dataset,
) -> anyhow::Result<TrainOutcome> {
    let train_ds =
        Dataset::open(&dirs.train).with_context(|| format!("{}", dirs.train.display()))?;
    let mut progress = crate::train::Progress::default();
    let outcome = train_jalmtp(
        &plan.run,
        train_ds,
        val_ds,
        &dirs.run,
        &TrainOptions {
            device: plan.device,
            ..TrainOptions::default()
        },
        &mut progress,
    )
    .with_context(|| format!("training into {}", dirs.run.display()))?
    .outcome;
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
    Ok(outcome)
}

/// Predictions files, each with the model name it is scored under.
pub(super) type NamedFiles = Vec<(String, PathBuf)>;

/// Stage 4: predicts `val` with the trained model (its best checkpoint, else the last), once
/// with the checkpoint's selection rule (`jalmtp`) and once with the paper's plain top-k
/// (`jalmtp-top-k`, what the default selection adds). The checkpoint is loaded and `val`
/// featurised once for both. Returns the first's predictions and both files, named.
pub(super) fn predict_jalmtp(
    dirs: &Dirs,
    val: &[Scenario],
    device: jalmtp_model::DeviceSpec,
) -> anyhow::Result<(Vec<Prediction>, NamedFiles)> {
    let model = device
        .device()
        .map_err(Into::into)
        .and_then(|d| ModelPredictor::load_on(&dirs.run, &d))
        .with_context(|| {
            format!(
                "loading the trained model from {} on {device}",
                dirs.run.display()
            )
        })?;
    let pb = bar(val.len() as u64, "featurising for jalmtp");
    let feats = val
        .par_iter()
        .map(|s| {
            let f = model
                .featurize(s)
                .with_context(|| format!("scenario {}: features for JAL-MTP", s.id));
            pb.inc(1);
            f
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    pb.finish_and_clear();
    let predict =
        |model: &ModelPredictor, name: &str| -> anyhow::Result<(Vec<Prediction>, PathBuf)> {
            let preds = model
                .predict_features(&feats)
                .with_context(|| format!("predicting with {name}"))?;
            let path = dirs.pred.join(format!("{name}.jsonl"));
            write_predictions(&path, &preds)?;
            Ok((preds, path))
        };
    let (preds, path) = predict(&model, "jalmtp")?;
    let top_k = model
        .with_selection(Selection::TopK)
        .context("selection top-k")?;
    let (_, top_k_path) = predict(&top_k, "jalmtp-top-k")?;
    let files = vec![
        ("jalmtp".to_string(), path),
        ("jalmtp-top-k".to_string(), top_k_path),
    ];
    Ok((preds, files))
}
