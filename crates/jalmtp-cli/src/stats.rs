//! `jalmtp stats`: the statistics that tell datasets apart, one column per dataset, with the
//! Wasserstein-1 and Kolmogorov-Smirnov distance of each later dataset to the first.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context;
use jalmtp_data::Dataset;
use jalmtp_data::map::LaneGraph;
use jalmtp_eval::stats::{DatasetStats, STATS, StatRow, compare, measure};
use jalmtp_plot::{HistogramPlot, HistogramSeries, ImageFormat};
use rayon::prelude::*;

/// Arguments of `jalmtp stats`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Dataset folder; repeat for more columns (distances are to the first).
    #[arg(long, required = true)]
    pub data: Vec<PathBuf>,
    /// Column name per `--data`, in order (default: the folder names).
    #[arg(long)]
    pub name: Vec<String>,
    /// Measure at most this many scenarios per dataset (the first, in id order).
    #[arg(long)]
    pub limit: Option<usize>,
    /// Print JSON (every statistic's summaries and distances) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write one overlaid histogram per statistic into this folder (`<key>.png`).
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Scenarios read and measured in parallel per chunk.
const CHUNK: usize = 64;

fn measure_dataset(path: &Path, name: &str, limit: Option<usize>) -> anyhow::Result<DatasetStats> {
    let ds =
        Dataset::open(path).with_context(|| format!("{}: cannot open dataset", path.display()))?;
    let n = limit.map_or(ds.len(), |l| l.min(ds.len()));
    let mut out = DatasetStats::new(name);
    let idx: Vec<usize> = (0..n).collect();
    for chunk in idx.chunks(CHUNK) {
        let part: Vec<anyhow::Result<_>> = chunk
            .par_iter()
            .map(|&i| {
                let sc = ds.load(i).with_context(|| {
                    format!(
                        "{}: cannot read scenario",
                        ds.entries[i].scenario_path.display()
                    )
                })?;
                let graph = LaneGraph::new(Arc::clone(&sc.map));
                Ok(measure(&sc, &graph))
            })
            .collect();
        for p in part {
            out.push(&p?);
        }
    }
    Ok(out)
}

fn fmt(v: Option<f64>) -> String {
    match v {
        None => "-".into(),
        Some(v) if v.abs() >= 100.0 => format!("{v:.0}"),
        Some(v) if v.abs() >= 10.0 => format!("{v:.1}"),
        Some(v) if v.abs() >= 0.1 || v == 0.0 => format!("{v:.2}"),
        Some(v) => format!("{v:.3}"),
    }
}

/// The markdown table: mean per dataset (for continuous statistics the median in brackets),
/// then W1 and KS of each later dataset to the first.
fn table(datasets: &[DatasetStats], rows: &[StatRow]) -> String {
    let mut head = "| statistic |".to_string();
    let mut rule = "| --- |".to_string();
    for d in datasets {
        head += &format!(" {} |", d.name);
        rule += " --: |";
    }
    for d in datasets.iter().skip(1) {
        head += &format!(" W1 {} | KS {} |", d.name, d.name);
        rule += " --: | --: |";
    }
    let mut out = format!("{head}\n{rule}\n");
    let counts: Vec<String> = datasets.iter().map(|d| d.scenarios.to_string()).collect();
    out += &format!("| scenarios | {} |", counts.join(" | "));
    out += &" - | - |".repeat(datasets.len().saturating_sub(1));
    out += "\n";
    for r in rows {
        let unit = if r.def.unit.is_empty() {
            String::new()
        } else {
            format!(" ({})", r.def.unit)
        };
        let mut line = format!("| {}{unit} |", r.def.label);
        for s in &r.summaries {
            if r.def.share {
                line += &format!(" {} |", fmt(s.mean));
            } else {
                line += &format!(" {} [{}] |", fmt(s.mean), fmt(s.median));
            }
        }
        for (w, k) in r.wasserstein1.iter().zip(&r.ks) {
            line += &format!(" {} | {} |", fmt(*w), fmt(*k));
        }
        out += &line;
        out += "\n";
    }
    out
}

fn plot(dir: &Path, datasets: &[DatasetStats]) -> anyhow::Result<usize> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let mut written = 0;
    for (i, def) in STATS.iter().enumerate() {
        let series: Vec<HistogramSeries> = datasets
            .iter()
            .map(|d| HistogramSeries {
                name: d.name.clone(),
                values: d.samples[i].clone(),
            })
            .collect();
        let x = if def.unit.is_empty() {
            def.label.to_string()
        } else {
            format!("{} ({})", def.label, def.unit)
        };
        // A statistic no dataset has (e.g. 3 s errors on 2 s futures) has nothing to draw.
        let Ok(fig) = HistogramPlot::new(def.label, &x, &series) else {
            continue;
        };
        let fig = if def.share { fig.bins(2) } else { fig };
        let path = dir.join(format!("{}.png", def.key));
        jalmtp_plot::save(&fig, &path, ImageFormat::Png)
            .with_context(|| format!("{}: cannot write histogram", path.display()))?;
        written += 1;
    }
    Ok(written)
}

/// Runs `jalmtp stats`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if !args.name.is_empty() && args.name.len() != args.data.len() {
        anyhow::bail!(
            "--name given {} times but --data {} times (one name per dataset, or none)",
            args.name.len(),
            args.data.len()
        );
    }
    let mut datasets = Vec::new();
    for (k, path) in args.data.iter().enumerate() {
        let name = match args.name.get(k) {
            Some(n) => n.clone(),
            None => path.file_name().map_or_else(
                || path.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            ),
        };
        datasets.push(measure_dataset(path, &name, args.limit)?);
    }
    let rows = compare(&datasets);
    if args.json {
        let doc = serde_json::json!({
            "datasets": datasets
                .iter()
                .zip(&args.data)
                .map(|(d, p)| serde_json::json!({
                    "name": d.name,
                    "path": p.display().to_string(),
                    "scenarios": d.scenarios,
                }))
                .collect::<Vec<_>>(),
            "statistics": rows,
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        print!("{}", table(&datasets, &rows));
    }
    if let Some(dir) = &args.plot {
        let n = plot(dir, &datasets)?;
        eprintln!("wrote {n} histograms to {}", dir.display());
    }
    Ok(())
}
