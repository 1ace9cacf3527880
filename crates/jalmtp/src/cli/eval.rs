//! `jalmtp eval`: scores a prediction file against a dataset with the Argoverse metrics and
//! prints a table (or JSON), then the top-1 calibration (ECE, Brier) and collapse share at the
//! largest K.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use jalmtp_data::Dataset;
use jalmtp_eval::io::read_predictions;
use jalmtp_eval::{
    CalibrationReport, EvalConfig, GroundTruth, MetricsReport, evaluate, ground_truth,
};
use rayon::prelude::*;

/// Arguments of `jalmtp eval`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Dataset folder with ground truth (the focal tracks' futures).
    #[arg(long)]
    pub data: PathBuf,
    /// Predictions: `.jsonl` (JSON lines) or `.parquet` (AV2 submission).
    #[arg(long)]
    pub predictions: PathBuf,
    /// Largest K scored (rows for K = 1 and K = this); predictions may hold at most K.
    #[arg(long, default_value_t = 6)]
    pub k: usize,
    /// Miss threshold of MR, metres.
    #[arg(long, default_value_t = 2.0)]
    pub miss_threshold: f64,
    /// Steps scored (default: the whole future).
    #[arg(long)]
    pub horizon: Option<usize>,
    /// Per-horizon rows every this many steps (10 = every second; 0: none).
    #[arg(long, default_value_t = jalmtp_data::time::STEPS_PER_SECOND)]
    pub horizon_step: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Refuse a dataset with a member that holds no scenario (default: warn and skip it).
    #[arg(long)]
    pub strict: bool,
}

/// Formats a report as an aligned text table.
pub fn format_table(r: &MetricsReport) -> String {
    let mut s = format!(
        "{:>3} {:>6} {:>8} {:>8} {:>6} {:>9} {:>9} {:>6} {:>13} {:>13}\n",
        "K",
        "t(s)",
        "minADE",
        "minFDE",
        "MR",
        "p-minADE",
        "p-minFDE",
        "p-MR",
        "brier-minADE",
        "brier-minFDE"
    );
    for row in &r.rows {
        s.push_str(&format!(
            "{:>3} {:>6.1} {:>8.3} {:>8.3} {:>6.3} {:>9.3} {:>9.3} {:>6.3} {:>13.3} {:>13.3}\n",
            row.k,
            row.horizon_s,
            row.min_ade,
            row.min_fde,
            row.mr,
            row.p_min_ade,
            row.p_min_fde,
            row.p_mr,
            row.brier_min_ade,
            row.brier_min_fde
        ));
    }
    s.push_str(&format!(
        "{} scenarios, miss threshold {} m\n",
        r.num_scenarios,
        r.rows.first().map_or(0.0, |row| row.miss_threshold)
    ));
    if let Some(c) = &r.calibration {
        s.push_str(&format_calibration(c));
    }
    s
}

/// The top-1 calibration and collapse lines under the table.
pub fn format_calibration(c: &CalibrationReport) -> String {
    format!(
        "top-1 (K = {}, {:.1} s): ECE {:.3} (10 bins), Brier {:.3}, accuracy {:.3}, mean p {:.3}; \
         collapsed (all endpoints within {} m) {:.1}%\n",
        c.k,
        c.horizon_s,
        c.ece,
        c.top1_brier,
        c.top1_accuracy,
        c.mean_top1_probability,
        c.collapse_radius_m,
        100.0 * c.collapse_share
    )
}

/// Reads the focal tracks' futures of every scenario under `data`, in parallel, with a
/// progress bar; errors name the scenario file.
pub fn load_ground_truth(data: &Path, strict: bool) -> anyhow::Result<Vec<GroundTruth>> {
    let ds = Dataset::open(data).with_context(|| format!("{}", data.display()))?;
    let ds = super::safety::check_members(ds, data, strict)?;
    if ds.is_empty() {
        bail!("{}: no scenario found", data.display());
    }
    let pb = ProgressBar::new(ds.len() as u64);
    if let Ok(style) = ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} [{elapsed}<{eta}]")
    {
        pb.set_style(style);
    }
    pb.set_message("reading ground truth");
    let gts = (0..ds.len())
        .into_par_iter()
        .map(|i| {
            let path = &ds.entries[i].scenario_path;
            let s = ds.load(i).with_context(|| format!("{}", path.display()))?;
            let g = ground_truth(&s).with_context(|| format!("{}: ground truth", path.display()));
            pb.inc(1);
            g
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    pb.finish_and_clear();
    Ok(gts)
}

/// Runs `jalmtp eval`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.k == 0 {
        bail!("--k must be at least 1");
    }
    if !(args.miss_threshold.is_finite() && args.miss_threshold > 0.0) {
        bail!(
            "--miss-threshold {}: must be a positive number of metres",
            args.miss_threshold
        );
    }
    if let Some(h) = args.horizon
        && (h == 0 || h > jalmtp_data::limits::MAX_TIMESTEPS)
    {
        bail!(
            "--horizon {h}: must be within 1..={}",
            jalmtp_data::limits::MAX_TIMESTEPS
        );
    }
    let gts = load_ground_truth(&args.data, args.strict)?;
    let mut ks = vec![1, args.k];
    ks.dedup();
    let cfg = EvalConfig {
        ks,
        max_k: args.k,
        exact_k: None,
        horizon: args.horizon,
        horizon_step: args.horizon_step,
        miss_threshold: args.miss_threshold,
    };
    let preds = read_predictions(&args.predictions)
        .with_context(|| format!("{}", args.predictions.display()))?;
    let report = evaluate(gts, preds, &cfg, &args.predictions)
        .with_context(|| format!("{}: evaluating", args.predictions.display()))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", format_table(&report));
    }
    Ok(())
}
