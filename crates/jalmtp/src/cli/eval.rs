//! `jalmtp eval`: scores a prediction file against a dataset with the Argoverse metrics and
//! prints a table (or JSON), then the top-1 calibration (ECE, Brier) and collapse share at the
//! largest K.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use jalmtp_data::Dataset;
use jalmtp_eval::io::read_predictions;
use jalmtp_eval::{
    CalibrationReport, EvalConfig, GroundTruth, GroupBy, GroupReport, MetricsReport, evaluate,
    evaluate_groups, ground_truth, group_of,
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
    /// Also score each group of scenarios apart: `speed` (focal speed at the last observed
    /// step: < 2, 2-5, 5-10, >= 10 m/s), `manoeuvre` (turn, braking, straight over the future)
    /// or `city`; may be given several times. JSON output then holds `groups`.
    #[arg(long)]
    pub by: Vec<GroupBy>,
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

/// The short table of per-group rows: the columns that tell where a model loses.
pub fn format_groups(by: GroupBy, groups: &[GroupReport], k: usize) -> String {
    let mut s = format!(
        "\nby {}:\n{:>18} {:>5} {:>8} {:>8} {:>6} {:>8} {:>8} {:>6} {:>13}\n",
        by.name(),
        "group",
        "n",
        "minADE1",
        "minFDE1",
        "MR1",
        format!("minADE{k}"),
        format!("minFDE{k}"),
        format!("MR{k}"),
        format!("brier-minFDE{k}")
    );
    let cell =
        |v: Option<f64>, w: usize| v.map_or(format!("{:>w$}", "-"), |v| format!("{v:>w$.3}"));
    for g in groups {
        let r = &g.report;
        let full = r.rows.first().map_or(0, |row| row.horizon_steps);
        let (one, many) = (r.row(1, full), r.row(k, full));
        s.push_str(&format!(
            "{:>18} {:>5} {} {} {} {} {} {} {}\n",
            g.group,
            r.num_scenarios,
            cell(one.map(|x| x.min_ade), 8),
            cell(one.map(|x| x.min_fde), 8),
            cell(one.map(|x| x.mr), 6),
            cell(many.map(|x| x.min_ade), 8),
            cell(many.map(|x| x.min_fde), 8),
            cell(many.map(|x| x.mr), 6),
            cell(many.map(|x| x.brier_min_fde), 13),
        ));
    }
    s
}

/// Reads the focal tracks' futures of every scenario under `data`, in parallel, with a
/// progress bar; errors name the scenario file.
pub fn load_ground_truth(data: &Path, strict: bool) -> anyhow::Result<Vec<GroundTruth>> {
    Ok(load_ground_truth_grouped(data, strict, &[])?.0)
}

/// [`load_ground_truth`], plus each scenario's group under every grouping of `by` (outer:
/// one list per grouping, in `by` order; inner: one name per ground truth).
pub fn load_ground_truth_grouped(
    data: &Path,
    strict: bool,
    by: &[GroupBy],
) -> anyhow::Result<(Vec<GroundTruth>, Vec<Vec<String>>)> {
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
            let g =
                ground_truth(&s).with_context(|| format!("{}: ground truth", path.display()))?;
            let groups: Vec<String> = by.iter().map(|&b| group_of(&s, b)).collect();
            pb.inc(1);
            Ok((g, groups))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    pb.finish_and_clear();
    let mut per_by: Vec<Vec<String>> = vec![Vec::with_capacity(gts.len()); by.len()];
    let gts = gts
        .into_iter()
        .map(|(g, groups)| {
            for (list, name) in per_by.iter_mut().zip(groups) {
                list.push(name);
            }
            g
        })
        .collect();
    Ok((gts, per_by))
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
    let mut by = args.by.clone();
    by.dedup();
    let (gts, groups) = load_ground_truth_grouped(&args.data, args.strict, &by)?;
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
    let read = || {
        read_predictions(&args.predictions)
            .with_context(|| format!("{}", args.predictions.display()))
    };
    let context = || format!("{}: evaluating", args.predictions.display());
    let per_group = by
        .iter()
        .zip(&groups)
        .map(|(&b, names)| {
            let r = evaluate_groups(gts.clone(), names, read()?, &cfg, &args.predictions)
                .with_context(context)?;
            Ok((b, r))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let report = evaluate(gts, read()?, &cfg, &args.predictions).with_context(context)?;
    if args.json {
        let mut v = serde_json::to_value(&report)?;
        if let (Some(obj), false) = (v.as_object_mut(), per_group.is_empty()) {
            let groups: serde_json::Map<String, serde_json::Value> = per_group
                .iter()
                .map(|(b, r)| Ok((b.name().to_string(), serde_json::to_value(r)?)))
                .collect::<anyhow::Result<_>>()?;
            obj.insert("groups".into(), groups.into());
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", format_table(&report));
        for (b, r) in &per_group {
            print!("{}", format_groups(*b, r, args.k));
        }
    }
    Ok(())
}
