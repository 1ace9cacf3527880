//! The demo's stages that score and show: evaluation, results files, plots, file list.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use jalmtp_data::Scenario;
use jalmtp_eval::io::read_predictions;
use jalmtp_eval::{EvalConfig, GroundTruth, MetricsReport, Prediction};
use jalmtp_model::training::TrainOutcome;
use jalmtp_plot::{
    CalibrationPlot, CalibrationSeries, CurvesPlot, HorizonPlot, HorizonSeries, ImageFormat,
    SceneConfig, ScenePlot, TrainingLog, save,
};
use rayon::prelude::*;

use super::{Dirs, Plan};
use crate::plot::{calibration_series, horizon_series};
use crate::progress::bar;
use crate::proposals::focal_proposals;

/// One model's scores, in the order of the table.
#[derive(Debug, Clone, serde::Serialize)]
pub(super) struct ModelResult {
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

/// Stage 5: scores every model's predictions file against `gts`, printing the table.
pub(super) fn evaluate_models(
    models: &[(String, PathBuf)],
    gts: &[GroundTruth],
    horizon: usize,
    scenarios: usize,
) -> anyhow::Result<Vec<ModelResult>> {
    let mut results = Vec::new();
    for (name, path) in models {
        let p = read_predictions(path).with_context(|| format!("{}", path.display()))?;
        let report = jalmtp::pipeline::score(gts, p, path)?;
        results.push(ModelResult {
            name: name.clone(),
            predictions: path.clone(),
            report,
        });
    }
    println!(
        "\n{scenarios} validation scenarios, horizon {:.1} s, miss threshold {} m:\n\n{}",
        jalmtp_data::time::seconds(horizon),
        EvalConfig::default().miss_threshold,
        results_table(&results, horizon)
    );
    Ok(results)
}

/// Writes `results.md` and `results.json` under `out`; returns their paths.
pub(super) fn write_results(
    plan: &Plan,
    out: &Path,
    outcome: &TrainOutcome,
    results: &[ModelResult],
    horizon: usize,
) -> anyhow::Result<[PathBuf; 2]> {
    let table = results_table(results, horizon);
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
        "plan": plan,
        "train_steps": outcome.state.step,
        "train_seconds": outcome.state.seconds,
        "models": by_model,
    });
    std::fs::write(&json_path, serde_json::to_string_pretty(&json)?)
        .with_context(|| format!("writing {}", json_path.display()))?;
    Ok([md_path, json_path])
}

/// Stage 6: scenes with JAL-MTP's predictions, training curves, metric by horizon and the
/// reliability diagram; returns the files written.
pub(super) fn draw_plots(
    plan: &Plan,
    dirs: &Dirs,
    val: &[Scenario],
    preds: &[Prediction],
    results: &[ModelResult],
) -> anyhow::Result<Vec<PathBuf>> {
    let plot_dir = &dirs.plot;
    std::fs::create_dir_all(plot_dir)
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
        .zip(preds)
        .take(n_scenes)
        .map(|(s, p)| -> anyhow::Result<PathBuf> {
            let plot = ScenePlot::new(s)
                .config(scene_cfg.clone())
                .proposals(focal_proposals(s, &plan.run.feature_config()))
                .predictions(p)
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
    let metrics_csv = dirs.run.join("metrics.csv");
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
    Ok(plots)
}

/// Stage 7: where each file is.
pub(super) fn print_files(
    dirs: &Dirs,
    results: &[ModelResult],
    [md_path, json_path]: &[PathBuf; 2],
    plots: &[PathBuf],
) {
    println!("files:");
    println!("  training set     {}", dirs.train.display());
    println!("  validation set   {}", dirs.val.display());
    for r in results {
        println!("  {:<16} {}", r.name, r.predictions.display());
    }
    println!("  training run     {}", dirs.run.display());
    println!("  results          {}", md_path.display());
    println!("                   {}", json_path.display());
    for p in plots {
        println!("  plot             {}", p.display());
    }
}
