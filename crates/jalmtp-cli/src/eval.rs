//! `jalmtp eval`: scores a prediction file against a dataset with the Argoverse metrics and
//! prints a table (or JSON), then the top-1 calibration (ECE, Brier) and collapse share at the
//! largest K.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use jalmtp_data::{Dataset, Protocol};
use jalmtp_eval::io::read_predictions;
use jalmtp_eval::{
    CalibrationReport, EvalConfig, GroundTruth, GroupBy, GroupReport, MetricsReport, Prediction,
    evaluate, evaluate_groups, ground_truth, group_of,
};

/// Arguments of `jalmtp eval`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Dataset folder with ground truth (the focal tracks' futures).
    #[arg(long)]
    pub data: PathBuf,
    /// Predictions: `.jsonl` (JSON lines) or `.parquet` (AV2 submission).
    #[arg(long)]
    pub predictions: PathBuf,
    /// Largest K scored (rows for K = 1 and K = this); predictions may hold at most K
    /// (default: the protocol's, 6).
    #[arg(long)]
    pub k: Option<usize>,
    /// Miss threshold of MR, metres (default: the protocol's, 2).
    #[arg(long)]
    pub miss_threshold: Option<f64>,
    // Every scenario must be of this protocol, and the predictions of its length (a clear
    // error names both otherwise). Default: the data's. `av2` prints its ranking metric,
    // brier-minFDE6, first.
    #[command(flatten)]
    pub protocol: super::ProtocolArg,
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

/// brier-minFDE at the largest K scored and the whole horizon (Argoverse 2's ranking
/// metric at K = 6), if such a row was scored.
pub fn brier_min_fde(r: &MetricsReport) -> Option<f64> {
    let k = r.rows.iter().map(|row| row.k).max()?;
    r.rows
        .iter()
        .filter(|row| row.k == k)
        .max_by_key(|row| row.horizon_steps)
        .map(|row| row.brier_min_fde)
}

/// Formats a report as an aligned text table. For Argoverse 2 its ranking metric
/// (brier-minFDE6) is the first line and the first metric column; Argoverse 1 and no protocol
/// keep argoverse-api's layout.
pub fn format_table(r: &MetricsReport, protocol: Option<Protocol>) -> String {
    let brier_first = protocol.is_some_and(Protocol::ranks_by_brier_min_fde);
    let mut s = String::new();
    if let Some(p) = protocol.filter(|p| p.ranks_by_brier_min_fde())
        && let Some(v) = brier_min_fde(r)
    {
        let k = r.rows.iter().map(|row| row.k).max().unwrap_or(p.k());
        s.push_str(&format!(
            "protocol {}: brier-minFDE{k} {v:.3} (the leaderboard's ranking metric)\n",
            p.describe()
        ));
    }
    let first = if brier_first {
        format!(" {:>13}", "brier-minFDE")
    } else {
        String::new()
    };
    let last = if brier_first {
        String::new()
    } else {
        format!(" {:>13}", "brier-minFDE")
    };
    s.push_str(&format!(
        "{:>3} {:>6}{first} {:>8} {:>8} {:>6} {:>9} {:>9} {:>6} {:>13}{last}\n",
        "K", "t(s)", "minADE", "minFDE", "MR", "p-minADE", "p-minFDE", "p-MR", "brier-minADE",
    ));
    for row in &r.rows {
        let brier = format!(" {:>13.3}", row.brier_min_fde);
        let (first, last) = if brier_first {
            (brier.as_str(), "")
        } else {
            ("", brier.as_str())
        };
        s.push_str(&format!(
            "{:>3} {:>6.1}{first} {:>8.3} {:>8.3} {:>6.3} {:>9.3} {:>9.3} {:>6.3} {:>13.3}{last}\n",
            row.k,
            row.horizon_s,
            row.min_ade,
            row.min_fde,
            row.mr,
            row.p_min_ade,
            row.p_min_fde,
            row.p_mr,
            row.brier_min_ade,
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
    Ok(load_truth(data, strict, None, &[])?.0)
}

/// What [`load_truth`] reads: the ground truths, the data's protocol, and each scenario's
/// group under every grouping asked for (one list per grouping, one name per ground truth).
type Truth = (Vec<GroundTruth>, Option<Protocol>, Vec<Vec<String>>);

/// [`load_ground_truth`], the data's protocol (every scenario must be of `protocol` when one
/// is given; otherwise the protocol of the first scenario, kept when all are of it) and the
/// scenarios' groups under `by`.
fn load_truth(
    data: &Path,
    strict: bool,
    protocol: Option<Protocol>,
    by: &[GroupBy],
) -> anyhow::Result<Truth> {
    let ds = Dataset::open(data).with_context(|| format!("{}", data.display()))?;
    let ds = super::safety::check_members(ds, data, strict)?;
    if ds.is_empty() {
        bail!("{}: no scenario found", data.display());
    }
    let pb = crate::progress::bar(ds.len() as u64, "reading ground truth");
    let read = jalmtp::pipeline::read_each(
        &ds,
        |path, s| -> anyhow::Result<_> {
            if let Some(p) = protocol {
                p.check_scenario(&s)
                    .with_context(|| format!("{}: --protocol", path.display()))?;
            }
            let g = ground_truth(&s).with_context(|| format!("{}: ground truth", path.display()));
            let groups: Vec<String> = by.iter().map(|&b| group_of(&s, b)).collect();
            Ok((g?, Protocol::of_scenario(&s), groups))
        },
        &|| pb.inc(1),
    )?;
    pb.finish_and_clear();
    let first = read.first().and_then(|r| r.1);
    let all = read.iter().all(|r| r.1 == first);
    let found = protocol.or(if all { first } else { None });
    let mut per_by: Vec<Vec<String>> = vec![Vec::with_capacity(read.len()); by.len()];
    let gts = read
        .into_iter()
        .map(|(g, _, groups)| {
            for (list, name) in per_by.iter_mut().zip(groups) {
                list.push(name);
            }
            g
        })
        .collect();
    Ok((gts, found, per_by))
}

/// Predictions of `path` that must be `protocol`'s length: the first of the other
/// protocol's length is an error naming both, before the evaluator's own check would report
/// the bare lengths.
fn of_length(
    preds: Box<dyn Iterator<Item = jalmtp_eval::Result<Prediction>>>,
    protocol: Option<Protocol>,
    path: &Path,
) -> impl Iterator<Item = jalmtp_eval::Result<Prediction>> {
    let path = path.to_path_buf();
    preds.map(move |r| {
        let p = r?;
        // Only another protocol's length: any other length is the evaluator's to report.
        if let Some(proto) = protocol
            && p.horizon() != proto.fut_len()
            && Protocol::ALL.iter().any(|q| q.fut_len() == p.horizon())
        {
            return Err(jalmtp_eval::EvalError::Mismatch {
                path: path.clone(),
                message: format!(
                    "scenario {}: forecasts of {} steps ({} s), but the data is {}",
                    p.scenario_id,
                    p.horizon(),
                    jalmtp_data::time::seconds(p.horizon()),
                    proto.describe()
                ),
            });
        }
        Ok(p)
    })
}

/// `jalmtp eval --json`: for Argoverse 2 the protocol and its ranking metric first, then the
/// report.
#[derive(serde::Serialize)]
struct JsonReport<'a> {
    #[serde(skip_serializing_if = "Option::is_none")]
    protocol: Option<Protocol>,
    #[serde(skip_serializing_if = "Option::is_none")]
    ranking: Option<Ranking>,
    #[serde(flatten)]
    report: &'a MetricsReport,
    /// `--by`: per grouping, the groups' reports.
    #[serde(skip_serializing_if = "Option::is_none")]
    groups: Option<std::collections::BTreeMap<&'static str, &'a [GroupReport]>>,
}

/// A protocol's ranking metric, its K and its value.
#[derive(serde::Serialize)]
struct Ranking {
    metric: &'static str,
    k: usize,
    value: f64,
}

/// Runs `jalmtp eval`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.k == Some(0) {
        bail!("--k must be at least 1");
    }
    if let Some(m) = args.miss_threshold
        && !(m.is_finite() && m > 0.0)
    {
        bail!("--miss-threshold {m}: must be a positive number of metres");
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
    let (gts, protocol, groups) = load_truth(&args.data, args.strict, args.protocol.protocol, &by)?;
    let defaults = protocol.unwrap_or_default();
    let k = args.k.unwrap_or(defaults.k());
    let mut ks = vec![1, k];
    ks.dedup();
    let cfg = EvalConfig {
        ks,
        max_k: k,
        exact_k: None,
        horizon: args.horizon,
        horizon_step: args.horizon_step,
        miss_threshold: args.miss_threshold.unwrap_or(defaults.miss_threshold_m()),
    };
    let read = || -> anyhow::Result<_> {
        let preds = read_predictions(&args.predictions)
            .with_context(|| format!("{}", args.predictions.display()))?;
        Ok(of_length(preds, protocol, &args.predictions))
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
    let k = report.rows.iter().map(|row| row.k).max().unwrap_or(k);
    if args.json {
        // Argoverse 2's ranking metric leads its report; av1 keeps the report as it was.
        let ranked = protocol.filter(|p| p.ranks_by_brier_min_fde());
        let out = JsonReport {
            protocol: ranked,
            ranking: ranked.and_then(|_| {
                brier_min_fde(&report).map(|value| Ranking {
                    metric: "brier-minFDE",
                    k: report.rows.iter().map(|row| row.k).max().unwrap_or(6),
                    value,
                })
            }),
            report: &report,
            groups: (!per_group.is_empty()).then(|| {
                per_group
                    .iter()
                    .map(|(b, r)| (b.name(), r.as_slice()))
                    .collect()
            }),
        };
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        print!("{}", format_table(&report, protocol));
        for (b, r) in &per_group {
            print!("{}", format_groups(*b, r, k));
        }
    }
    Ok(())
}
