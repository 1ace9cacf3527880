//! `jalmtp plot`: scene images, training curves, error by horizon.
//!
//! Three modes, picked by the flags:
//! - scenes: `--data DIR [--predictions FILE] [--scenario ID ...] [--limit N]`, one image per
//!   scenario in `--out`;
//! - curves: `--curves RUN_DIR/metrics.csv`, one `curves.<ext>` in `--out`;
//! - horizon: `--horizon A.jsonl B.jsonl --data DIR`, one `horizon.<ext>` in `--out`;
//! - calibration: `--calibration A.jsonl B.jsonl --data DIR`, one `calibration.<ext>` in `--out`
//!   (the top-1 reliability diagram of `jalmtp eval`'s calibration table);
//! - compare: `--compare --lanegcn RUN --jalmtp RUN --data DIR`, one `compare.<ext>` in `--out`
//!   (the paper's qualitative figure, `cli/compare.rs`);
//! - sweep: `--sweep TABLE.csv`, metrics against a budget, one `TABLE.<ext>` in `--out`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use jalmtp_data::Dataset;
use jalmtp_data::features::FeatureConfig;
use jalmtp_eval::io::read_predictions as read_prediction_file;
use jalmtp_eval::{CalibrationReport, EvalConfig, MetricsReport, Prediction, evaluate};
use jalmtp_plot::{
    CalibrationPlot, CalibrationSeries, CurvesPlot, HorizonPlot, HorizonSeries, ImageFormat,
    ReliabilityBin, SceneConfig, ScenePlot, SweepPlot, SweepTable, TrainingLog, check_drawable,
    save,
};
use rayon::prelude::*;

/// Arguments of `jalmtp plot`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Dataset folder (AV2 scenario folders, one scenario folder, or AV1 CSVs with a map).
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
    /// Prediction file: JSON lines as `jalmtp predict` writes them (scenario_id, track_id,
    /// trajectories, probabilities) or an AV2 submission `.parquet`.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["curves", "horizon", "calibration"])]
    pub predictions: Option<PathBuf>,
    /// Only these scenario ids (repeat the flag or list several after it).
    #[arg(long = "scenario", value_name = "ID", num_args = 1..)]
    pub scenarios: Vec<String>,
    /// At most this many scenarios (the first N in id order, after --scenario).
    #[arg(long, value_name = "N")]
    pub limit: Option<usize>,
    /// Plot the training curves of a run's metrics log instead of scenes.
    #[arg(long, value_name = "METRICS_CSV", conflicts_with_all = ["data", "horizon", "calibration", "scenarios", "limit"])]
    pub curves: Option<PathBuf>,
    /// Plot metrics against a budget (pre-training steps, dataset size) from a CSV table with
    /// the header `series,<budget>,<metric>,...`: one panel per metric, one line per series,
    /// the budget on a log axis.
    #[arg(long, value_name = "TABLE_CSV", conflicts_with_all = ["data", "curves", "horizon", "calibration", "scenarios", "limit", "compare"])]
    pub sweep: Option<PathBuf>,
    /// Plot minADE/minFDE by horizon (each second) for these prediction files, `.jsonl` or
    /// AV2 submission `.parquet`, scored against --data.
    #[arg(long, value_name = "FILE", num_args = 1..)]
    pub horizon: Vec<PathBuf>,
    /// Draw the top-1 reliability diagram (10 bins, counts below) of these prediction files,
    /// `.jsonl` or AV2 submission `.parquet`, scored against --data.
    #[arg(long, value_name = "FILE", num_args = 1.., conflicts_with = "horizon")]
    pub calibration: Vec<PathBuf>,
    /// K of the minADE/minFDE drawn by --horizon and of the top-1 probability drawn by
    /// --calibration (the top K by probability, renormalised).
    #[arg(long, default_value_t = 6)]
    pub k: usize,
    /// Output folder (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Image format.
    #[arg(long, default_value = "png", value_parser = parse_format)]
    pub format: ImageFormat,
    /// Scene image width, pixels.
    #[arg(long, default_value_t = 900)]
    pub width: u32,
    /// Scene image height, pixels.
    #[arg(long, default_value_t = 900)]
    pub height: u32,
    /// Do not draw the focal agent's lane proposals.
    #[arg(long)]
    pub no_proposals: bool,
    /// Draw the paper's qualitative figure: for one scene of each kind (turn, fork,
    /// intersection, deceleration; picked from --data by rule), LaneGCN's forecasts, JAL-MTP's
    /// N x K candidates and its final six side by side (needs --lanegcn and --jalmtp).
    #[arg(long, requires_all = ["lanegcn", "jalmtp", "data"], conflicts_with_all = ["predictions", "curves", "horizon", "calibration"])]
    pub compare: bool,
    /// --compare: LaneGCN's run folder or checkpoint.
    #[arg(long, value_name = "RUN", requires = "compare")]
    pub lanegcn: Option<PathBuf>,
    /// --compare: JAL-MTP's run folder or checkpoint.
    #[arg(long, value_name = "RUN", requires = "compare")]
    pub jalmtp: Option<PathBuf>,
    /// --compare: scenes per kind (rows of the figure).
    #[arg(long, default_value_t = 1, requires = "compare")]
    pub per_kind: usize,
}

fn parse_format(s: &str) -> Result<ImageFormat, String> {
    s.parse().map_err(|e: jalmtp_plot::PlotError| e.to_string())
}

/// Runs `jalmtp plot`.
pub fn run(args: Args) -> anyhow::Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating output folder {}", args.out.display()))?;
    if let Some(log) = &args.curves {
        return run_curves(log, &args);
    }
    if let Some(table) = &args.sweep {
        return run_sweep(table, &args);
    }
    if !args.horizon.is_empty() {
        return run_horizon(&args);
    }
    if !args.calibration.is_empty() {
        return run_calibration(&args);
    }
    if args.compare
        && let (Some(data), Some(lanegcn), Some(jalmtp)) = (&args.data, &args.lanegcn, &args.jalmtp)
    {
        return super::compare::run(&super::compare::CompareArgs {
            data,
            lanegcn,
            jalmtp,
            per_kind: args.per_kind,
            out: &args.out,
            format: args.format,
            panel: (args.width / 2, args.height / 2),
        });
    }
    run_scenes(&args)
}

fn run_sweep(path: &Path, args: &Args) -> anyhow::Result<()> {
    let table = SweepTable::read(path)?;
    if !table.skipped.is_empty() {
        tracing::info!("skipping non-numeric columns: {}", table.skipped.join(", "));
    }
    let stem = path
        .file_stem()
        .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned());
    let file = args.out.join(format!("{stem}.{}", args.format.extension()));
    save(&SweepPlot::new(&table, &stem), &file, args.format)
        .with_context(|| format!("plotting {}", path.display()))?;
    println!("{}", file.display());
    Ok(())
}

fn run_curves(path: &Path, args: &Args) -> anyhow::Result<()> {
    let log = TrainingLog::read(path)?;
    if !log.skipped.is_empty() {
        tracing::info!("skipping non-numeric columns: {}", log.skipped.join(", "));
    }
    let title = path.parent().and_then(|p| p.file_name()).map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let file = args.out.join(format!("curves.{}", args.format.extension()));
    save(
        &CurvesPlot::new(&log, format!("training run {title}")),
        &file,
        args.format,
    )
    .with_context(|| format!("plotting {}", path.display()))?;
    println!("{}", file.display());
    Ok(())
}

/// Scores each of `files` against `--data` at K = `--k` (rows every `horizon_step` steps) and
/// names each report after its file's stem.
fn score_files(
    args: &Args,
    files: &[PathBuf],
    flag: &str,
    horizon_step: usize,
) -> anyhow::Result<Vec<(String, MetricsReport)>> {
    let Some(data) = &args.data else {
        bail!("{flag} needs --data DIR (the ground truth the prediction files are scored on)");
    };
    if args.k == 0 {
        bail!("--k must be at least 1");
    }
    for f in files {
        if !f.is_file() {
            bail!("{}: prediction file not found", f.display());
        }
    }
    let gts = crate::eval::load_ground_truth(data, false)?;
    let cfg = EvalConfig {
        ks: vec![args.k],
        max_k: args.k,
        exact_k: None,
        horizon: None,
        horizon_step,
        miss_threshold: jalmtp_eval::metrics::DEFAULT_MISS_THRESHOLD,
    };
    let mut out = Vec::with_capacity(files.len());
    for f in files {
        let preds = read_prediction_file(f).with_context(|| format!("{}", f.display()))?;
        let report = evaluate(gts.iter().cloned(), preds, &cfg, f)
            .with_context(|| format!("{}: evaluating", f.display()))?;
        let name = f.file_stem().map_or_else(
            || f.display().to_string(),
            |s| s.to_string_lossy().into_owned(),
        );
        out.push((name, report));
    }
    Ok(out)
}

fn run_horizon(args: &Args) -> anyhow::Result<()> {
    let series: Vec<HorizonSeries> = score_files(args, &args.horizon, "--horizon", 10)?
        .into_iter()
        .map(|(name, report)| horizon_series(name, &report, args.k))
        .collect();
    let file = args
        .out
        .join(format!("horizon.{}", args.format.extension()));
    let plot = HorizonPlot::new(&series).context("plotting by horizon")?;
    save(&plot, &file, args.format).with_context(|| format!("writing {}", file.display()))?;
    println!("{}", file.display());
    Ok(())
}

fn run_calibration(args: &Args) -> anyhow::Result<()> {
    let mut series = Vec::with_capacity(args.calibration.len());
    for (name, report) in score_files(args, &args.calibration, "--calibration", 0)? {
        let Some(c) = &report.calibration else {
            bail!("{name}: the evaluation has no calibration table");
        };
        println!("{name}: {}", crate::eval::format_calibration(c).trim_end());
        series.push(calibration_series(name, c));
    }
    let file = args
        .out
        .join(format!("calibration.{}", args.format.extension()));
    let plot = CalibrationPlot::new(&series).context("plotting the reliability diagram")?;
    save(&plot, &file, args.format).with_context(|| format!("writing {}", file.display()))?;
    println!("{}", file.display());
    Ok(())
}

/// An evaluation's reliability table as one diagram series called `name`.
pub(crate) fn calibration_series(name: String, c: &CalibrationReport) -> CalibrationSeries {
    CalibrationSeries {
        name,
        ece: Some(c.ece),
        bins: c
            .bins
            .iter()
            .map(|b| ReliabilityBin {
                lo: b.lo,
                hi: b.hi,
                count: b.count,
                mean_p: b.mean_p,
                observed: b.observed,
            })
            .collect(),
    }
}

/// The K rows of `report` at each scored horizon (each second and the full one), as one chart
/// line called `name`.
pub(crate) fn horizon_series(name: String, report: &MetricsReport, k: usize) -> HorizonSeries {
    let mut rows: Vec<_> = report.rows.iter().filter(|r| r.k == k).collect();
    rows.sort_by_key(|r| r.horizon_steps);
    rows.dedup_by_key(|r| r.horizon_steps);
    HorizonSeries {
        name,
        horizons_s: rows.iter().map(|r| r.horizon_s).collect(),
        min_ade: rows.iter().map(|r| r.min_ade).collect(),
        min_fde: rows.iter().map(|r| r.min_fde).collect(),
    }
}

/// Reads a prediction file (JSON lines or an AV2 submission parquet, by its extension, through
/// jalmtp-eval's readers as `eval` does) into `scenario_id -> prediction`. A
/// repeated scenario id is an error (which one would be plotted?).
fn read_predictions(path: &Path) -> anyhow::Result<HashMap<String, Prediction>> {
    let mut out = HashMap::new();
    let records = read_prediction_file(path)
        .with_context(|| format!("opening prediction file {}", path.display()))?;
    for (i, p) in records.enumerate() {
        // The reader's error already names the file and the line.
        let p = p?;
        check_drawable(&p).with_context(|| {
            format!(
                "{}: record {}: scenario {}: bad trajectories/probabilities",
                path.display(),
                i + 1,
                p.scenario_id
            )
        })?;
        let id = p.scenario_id.clone();
        if out.insert(id.clone(), p).is_some() {
            bail!(
                "{}: record {}: scenario {id} appears twice",
                path.display(),
                i + 1
            );
        }
    }
    if out.is_empty() {
        bail!("{}: prediction file has no records", path.display());
    }
    Ok(out)
}

/// Entry indices to plot: the listed ids (all must exist) or every entry, then the first N.
fn select(dataset: &Dataset, ids: &[String], limit: Option<usize>) -> anyhow::Result<Vec<usize>> {
    let mut chosen: Vec<usize> = if ids.is_empty() {
        (0..dataset.len()).collect()
    } else {
        let index: HashMap<&str, usize> = dataset
            .entries
            .iter()
            .enumerate()
            .map(|(i, e)| (e.id.as_str(), i))
            .collect();
        let unknown: Vec<&str> = ids
            .iter()
            .map(String::as_str)
            .filter(|id| !index.contains_key(id))
            .collect();
        if !unknown.is_empty() {
            bail!(
                "unknown scenario id(s) in the dataset: {}",
                unknown.join(", ")
            );
        }
        let mut v: Vec<usize> = ids.iter().map(|id| index[id.as_str()]).collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    if let Some(n) = limit {
        chosen.truncate(n);
    }
    Ok(chosen)
}

/// A file name from a scenario id: anything but ASCII letters, digits, `-`, `_` and `.`
/// becomes `_`, so an id cannot escape the output folder.
fn file_stem(id: &str) -> String {
    let s: String = id
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.trim_matches('.').is_empty() {
        format!("scenario_{s}")
    } else {
        s
    }
}

fn run_scenes(args: &Args) -> anyhow::Result<()> {
    let Some(data) = &args.data else {
        bail!(
            "nothing to plot: give --data DIR (scenes), --curves FILE, --sweep FILE, --horizon \
             FILES or --calibration FILES"
        );
    };
    let dataset =
        Dataset::open(data).with_context(|| format!("opening dataset {}", data.display()))?;
    let dataset = crate::safety::check_members(dataset, data, false)?;
    if dataset.is_empty() {
        bail!("dataset {} has no scenarios", data.display());
    }
    let chosen = select(&dataset, &args.scenarios, args.limit)?;
    if chosen.is_empty() {
        bail!("--limit 0: nothing to plot");
    }
    let predictions = match &args.predictions {
        Some(p) => {
            let preds = read_predictions(p)?;
            let matched = chosen
                .iter()
                .filter(|&&i| preds.contains_key(&dataset.entries[i].id))
                .count();
            if matched == 0 {
                bail!(
                    "{}: no prediction for any of the {} selected scenario(s) of {}: is it \
                     for another dataset?",
                    p.display(),
                    chosen.len(),
                    data.display()
                );
            }
            if matched < chosen.len() {
                tracing::warn!(
                    "{} of {} scenario(s) have no prediction in {}; they are drawn without",
                    chosen.len() - matched,
                    chosen.len(),
                    p.display()
                );
            }
            Some(preds)
        }
        None => None,
    };
    let config = SceneConfig {
        width: args.width,
        height: args.height,
        ..SceneConfig::default()
    };
    let bar = ProgressBar::new(chosen.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} scenes {elapsed_precise} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    chosen.par_iter().try_for_each(|&i| -> anyhow::Result<()> {
        let entry = &dataset.entries[i];
        let scenario = dataset.load(i).with_context(|| {
            format!(
                "loading scenario {} ({})",
                entry.id,
                entry.scenario_path.display()
            )
        })?;
        let pred = match &predictions {
            Some(map) => match map.get(&scenario.id) {
                Some(p) => {
                    if p.track_id != scenario.focal().id {
                        bail!(
                            "scenario {}: predictions are for track {}, but the focal \
                             track is {}",
                            scenario.id,
                            p.track_id,
                            scenario.focal().id
                        );
                    }
                    Some(p)
                }
                None => None,
            },
            None => None,
        };
        let proposals = if args.no_proposals {
            Vec::new()
        } else {
            crate::proposals::focal_proposals(&scenario, &FeatureConfig::default())
        };
        let mut plot = ScenePlot::new(&scenario)
            .config(config.clone())
            .proposals(proposals);
        if let Some(p) = pred {
            plot = plot.predictions(p)?;
        }
        let file = args.out.join(format!(
            "{}.{}",
            file_stem(&scenario.id),
            args.format.extension()
        ));
        save(&plot, &file, args.format)
            .with_context(|| format!("plotting scenario {}", scenario.id))?;
        bar.inc(1);
        Ok(())
    })?;
    bar.finish_and_clear();
    println!("wrote {} image(s) to {}", chosen.len(), args.out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_stems_stay_in_the_folder() {
        assert_eq!(file_stem("0a1b-c_2.x"), "0a1b-c_2.x");
        assert_eq!(file_stem("../etc/passwd"), ".._etc_passwd");
        assert_eq!(file_stem(".."), "scenario_..");
        assert_eq!(file_stem("a b/c"), "a_b_c");
    }

    #[test]
    fn prediction_file_errors_name_the_line_or_record() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("p.jsonl");
        let good = r#"{"scenario_id":"s1","track_id":"t","trajectories":[[[0,0],[1,1]]],"probabilities":[1.0]}"#;
        std::fs::write(&p, format!("{good}\n\n")).unwrap();
        let m = read_predictions(&p).unwrap();
        assert_eq!(m["s1"].track_id, "t");
        assert_eq!(m["s1"].trajectories[0][1], [1.0, 1.0]);

        std::fs::write(&p, format!("{good}\n{good}\n")).unwrap();
        let e = format!("{:#}", read_predictions(&p).unwrap_err());
        assert!(e.contains("record 2") && e.contains("twice"), "{e}");

        std::fs::write(&p, "{\"scenario_id\": 3}\n").unwrap();
        let e = format!("{:#}", read_predictions(&p).unwrap_err());
        assert!(e.contains("line 1"), "{e}");

        let bad = r#"{"scenario_id":"s1","track_id":"t","trajectories":[[[0,0]]],"probabilities":[1.0, 0.0]}"#;
        std::fs::write(&p, bad).unwrap();
        let e = format!("{:#}", read_predictions(&p).unwrap_err());
        assert!(e.contains("1 trajectories but 2 probabilities"), "{e}");

        std::fs::write(&p, "\n").unwrap();
        assert!(read_predictions(&p).is_err());
    }
}
