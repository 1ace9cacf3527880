//! `results.md`, `results.json` and the figures, from whatever runs have finished: rewritten
//! after every run, so a partial experiment always has its tables.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use jalmtp_data::time::seconds;
use jalmtp_eval::MetricsReport;
use jalmtp_plot::{CurvesPlot, HorizonPlot, HorizonSeries, ImageFormat, TrainingLog, save};

use super::claims::{self, Aggregates, ClaimResult};
use super::error::{ExperimentError, Result};
use super::matrix::{self, Metric, Table, Variant};
use super::stats::SeedSpread;
use super::{Budget, Plan, SeedResult, write_json, write_text};

/// What [`write`] produced.
pub(crate) struct Written {
    pub results_md: PathBuf,
    pub results_json: PathBuf,
    pub plots: Vec<PathBuf>,
    pub claims: Vec<ClaimResult>,
    pub markdown: String,
}

/// The metrics row of `report` at `k` and the full horizon `h`.
fn value(report: &MetricsReport, m: Metric, h: usize) -> Option<f64> {
    report.row(m.k(), h).map(|r| m.of(r))
}

/// Mean and spread of every metric over the finished seeds of each configuration.
pub(crate) fn aggregate(done: &BTreeMap<String, Vec<SeedResult>>, h: usize) -> Aggregates {
    let mut agg = Aggregates::new();
    for (id, results) in done {
        let per: BTreeMap<Metric, SeedSpread> = Metric::ALL
            .iter()
            .filter_map(|&m| {
                let vals: Option<Vec<f64>> =
                    results.iter().map(|r| value(&r.top_k, m, h)).collect();
                Some((m, SeedSpread::of(&vals?)?))
            })
            .collect();
        agg.insert(id.clone(), per);
    }
    agg
}

/// The flags that reproduce `plan` (the budget as resolved, in steps).
pub(crate) fn command_line(plan: &Plan, out: &Path) -> String {
    let s = &plan.settings;
    let mut c = format!("jalmtp experiment paper --out {}", out.display());
    if s.quick {
        c.push_str(" --quick");
    }
    match s.budget {
        Budget::Steps(n) => c.push_str(&format!(" --steps-per-model {n}")),
        Budget::Minutes(m) => c.push_str(&format!(" --minutes-per-model {m}")),
    }
    c.push_str(&format!(
        " --seeds {} --seed {} --train-scenarios {} --val-scenarios {} --test-scenarios {}",
        plan.seeds, s.seed, s.train_scenarios, s.val_scenarios, s.test_scenarios
    ));
    for (flag, p) in [("--data", &s.data), ("--val", &s.val), ("--test", &s.test)] {
        if let Some(p) = p {
            c.push_str(&format!(" {flag} {}", p.display()));
        }
    }
    if plan.tables.len() < Table::ALL.len() {
        for t in &plan.tables {
            c.push_str(&format!(
                " --table {}",
                Table::ALL.iter().position(|x| x == t).map_or(0, |i| i + 1)
            ));
        }
    }
    c
}

/// The paper's number as it prints it: two decimals, three where it gives three (MR 0.233).
fn paper_cell(v: Option<f64>) -> String {
    v.map_or("–".to_string(), |x| {
        if ((x * 100.0).round() - x * 100.0).abs() > 1e-9 {
            format!("{x:.3}")
        } else {
            format!("{x:.2}")
        }
    })
}

fn table_md(table: Table, agg: &Aggregates, base: &[(String, MetricsReport)], h: usize) -> String {
    let cols = table.columns();
    let mut s = format!(
        "| row |{}\n|---|",
        cols.iter()
            .map(|m| format!(" {} |", m.label()))
            .collect::<String>()
    );
    s.push_str(&"---:|".repeat(cols.len()));
    s.push('\n');
    for (i, r) in matrix::rows(table).enumerate() {
        if table == Table::Three && (i == 0 || i == matrix::TABLE3_SOCIAL_FROM) {
            let part = if i == 0 {
                "lane attention (social: S2L, selectors on)"
            } else {
                "social (lane attention: RLA, selectors on)"
            };
            s.push_str(&format!("| *{part}* |{}\n", " |".repeat(cols.len())));
        }
        let label = match r.variant {
            Some(id) => format!("{} [`{id}`]", r.label),
            None => r.label.to_string(),
        };
        s.push_str(&format!("| {label} |"));
        for (j, &m) in cols.iter().enumerate() {
            let paper = paper_cell(r.paper[j]);
            let ours = match r.variant {
                None => "not implemented".to_string(),
                Some(id) => agg
                    .get(id)
                    .and_then(|ms| ms.get(&m))
                    .map_or("not run".to_string(), |x| x.text()),
            };
            s.push_str(&format!(" {ours} ({paper}) |"));
        }
        s.push('\n');
    }
    if table == Table::One {
        for (name, report) in base {
            s.push_str(&format!(
                "| {name} (non-learned baseline, not in the paper) |"
            ));
            for &m in cols {
                let v = value(report, m, h).map_or("–".to_string(), |x| format!("{x:.3}"));
                s.push_str(&format!(" {v} |"));
            }
            s.push('\n');
        }
    }
    s
}

fn default_selection_md(done: &BTreeMap<String, Vec<SeedResult>>, h: usize) -> Option<String> {
    let full = done.get(matrix::FULL)?;
    let cols = [
        Metric::MinFde6,
        Metric::MinAde6,
        Metric::Mr6,
        Metric::PMinFde6,
        Metric::BrierMinFde6,
        Metric::MinFde1,
    ];
    let mut s = format!(
        "| selection |{}\n|---|{}\n",
        cols.iter()
            .map(|m| format!(" {} |", m.label()))
            .collect::<String>(),
        "---:|".repeat(cols.len())
    );
    let rows: [(&str, Vec<Option<&MetricsReport>>); 2] = [
        (
            "top-k (the paper's; used in the tables)",
            full.iter().map(|r| Some(&r.top_k)).collect(),
        ),
        (
            "NMS 2 m scored by cluster mass (`nms-clusters`, jalmtp's default)",
            full.iter().map(|r| r.default_selection.as_ref()).collect(),
        ),
    ];
    for (name, reports) in rows {
        s.push_str(&format!("| {name} |"));
        for &m in &cols {
            let vals: Option<Vec<f64>> = reports.iter().map(|r| value((*r)?, m, h)).collect();
            let cell = vals
                .and_then(|v| SeedSpread::of(&v))
                .map_or("–".to_string(), |x| x.text());
            s.push_str(&format!(" {cell} |"));
        }
        s.push('\n');
    }
    Some(s)
}

fn horizon_series(
    variants: &[&Variant],
    done: &BTreeMap<String, Vec<SeedResult>>,
    base: &[(String, MetricsReport)],
) -> Vec<HorizonSeries> {
    // Mean over seeds of the K = 6 rows at each horizon.
    let of = |name: String, reports: &[&MetricsReport]| -> Option<HorizonSeries> {
        let first = reports.first()?;
        let mut hs: Vec<usize> = first
            .rows
            .iter()
            .filter(|r| r.k == 6)
            .map(|r| r.horizon_steps)
            .collect();
        hs.sort_unstable();
        hs.dedup();
        let mut series = HorizonSeries {
            name,
            horizons_s: Vec::new(),
            min_ade: Vec::new(),
            min_fde: Vec::new(),
        };
        for h in hs {
            let rows: Option<Vec<_>> = reports.iter().map(|r| r.row(6, h)).collect();
            let rows = rows?;
            let n = rows.len() as f64;
            series.horizons_s.push(rows[0].horizon_s);
            series
                .min_ade
                .push(rows.iter().map(|r| r.min_ade).sum::<f64>() / n);
            series
                .min_fde
                .push(rows.iter().map(|r| r.min_fde).sum::<f64>() / n);
        }
        Some(series)
    };
    let mut out = Vec::new();
    for v in variants {
        if let Some(rs) = done.get(v.id) {
            let reports: Vec<&MetricsReport> = rs.iter().map(|r| &r.top_k).collect();
            out.extend(of(v.id.to_string(), &reports));
        }
    }
    for (name, r) in base {
        out.extend(of(name.clone(), &[r]));
    }
    out
}

fn plots(
    out: &Path,
    variants: &[&Variant],
    done: &BTreeMap<String, Vec<SeedResult>>,
    base: &[(String, MetricsReport)],
) -> Result<Vec<PathBuf>> {
    let dir = out.join("plots");
    let mut files = Vec::new();
    let series = horizon_series(variants, done, base);
    if !series.is_empty() {
        std::fs::create_dir_all(&dir).map_err(|e| ExperimentError::io(&dir, e))?;
        let file = dir.join("horizon.png");
        let plot = HorizonPlot::new(&series).map_err(|source| ExperimentError::Plot {
            path: file.clone(),
            source,
        })?;
        save(&plot, &file, ImageFormat::Png).map_err(|source| ExperimentError::Plot {
            path: file.clone(),
            source,
        })?;
        files.push(file);
    }
    let curves = dir.join("curves");
    for results in done.values() {
        for r in results {
            let file = curves.join(format!("{}-seed-{}.png", r.variant, r.seed_index));
            if !file.is_file() {
                let csv = out
                    .join("runs")
                    .join(&r.variant)
                    .join(format!("seed-{}", r.seed_index))
                    .join("metrics.csv");
                let log = TrainingLog::read(&csv).map_err(|source| ExperimentError::Plot {
                    path: csv.clone(),
                    source,
                })?;
                std::fs::create_dir_all(&curves).map_err(|e| ExperimentError::io(&curves, e))?;
                let title = format!("{} seed {}", r.variant, r.seed_index);
                save(&CurvesPlot::new(&log, title), &file, ImageFormat::Png).map_err(|source| {
                    ExperimentError::Plot {
                        path: file.clone(),
                        source,
                    }
                })?;
            }
            files.push(file);
        }
    }
    Ok(files)
}

/// Writes `results.md`, `results.json` and the figures for the runs in `done`.
pub(crate) fn write(
    out: &Path,
    plan: &Plan,
    variants: &[&Variant],
    done: &BTreeMap<String, Vec<SeedResult>>,
    base: &[(String, MetricsReport)],
) -> Result<Written> {
    let h = plan.settings.model.fut_len;
    let agg = aggregate(done, h);
    let claims = claims::check(&agg);
    let plots = plots(out, variants, done, base)?;
    let mut md = header_md(out, plan);
    md.push_str(&partial_md(plan, variants, done));
    md.push_str("## Claims\n\n");
    for c in &claims {
        md.push_str(&format!(
            "- **{}**: {}. {}\n",
            c.verdict.text(),
            c.statement,
            c.detail
        ));
    }
    md.push('\n');
    for t in &plan.tables {
        let title = match t {
            Table::One => "Table I: comparison (K = 1 and 6)",
            Table::Two => "Table II: modules added one by one (K = 6)",
            Table::Three => "Table III: one part of the full model swapped (K = 6)",
        };
        md.push_str(&format!("## {title}\n\n{}\n", table_md(*t, &agg, base, h)));
    }
    if let Some(t) = default_selection_md(done, h) {
        md.push_str(&format!(
            "## The full model with jalmtp's default selection\n\nSame checkpoints, test set scored with both selection rules:\n\n{t}\n"
        ));
    }
    md.push_str(&configurations_md(variants, done));
    md.push_str("\n## Figures\n\n");
    for p in &plots {
        if let Ok(rel) = p.strip_prefix(out) {
            md.push_str(&format!("- `{}`\n", rel.display()));
        }
    }

    let results_md = out.join("results.md");
    write_text(&results_md, &md)?;
    let results_json = out.join("results.json");
    let baselines: BTreeMap<&str, &MetricsReport> =
        base.iter().map(|(n, r)| (n.as_str(), r)).collect();
    let json = serde_json::json!({
        "command": command_line(plan, out),
        "plan": plan,
        "configs": configs_json(variants, done, &agg),
        "tables": tables_json(plan, &agg),
        "baselines": baselines,
        "claims": claims,
    });
    write_json(&results_json, &json)?;
    Ok(Written {
        results_md,
        results_json,
        plots,
        claims,
        markdown: md,
    })
}

/// The title and the paragraphs that say how the tables were made (data, network, budget,
/// selection) and how to read them.
fn header_md(out: &Path, plan: &Plan) -> String {
    let s = &plan.settings;
    let [train_seed, val_seed, test_seed] = s.split_seeds();
    let data = |given: &Option<PathBuf>, n: u64, seed: u64| match given {
        Some(p) => format!("`{}`", p.display()),
        None => format!("{n} simulated (seed {seed})"),
    };
    let mut md =
        String::from("# The paper's experiments (JAL-MTP, Tables I-III) on this benchmark\n\n");
    md.push_str(&format!(
        "Made by `{}`.\n\n\
         Data: training {}, validation {} (checkpoint choice only), test {}; the three are \
         simulated from different seeds, so different procedural maps. Network: d = {}, \
         {} lanes x {} modes, every configuration trained for {} optimizer steps (batch {}, \
         Adam lr {} with a cosine decay to {}x over those steps), {} seed(s) each; the \
         checkpoint with the best validation minFDE6 is scored on the test set, horizon {:.1} s, \
         miss threshold 2 m. Final selection: plain top-k of the lane x mode scores, as the \
         paper (jalmtp's default is NMS scored by cluster mass; see below), probabilities untempered.\n\n\
         Each cell: ours, mean ± sample standard deviation over the seeds finished (paper, \
         Argoverse 1 validation set). A claim's difference counts as resolved only when the \
         means differ by more than the two spreads together. The paper's numbers are on real \
         Argoverse 1 data with d = 64 and long training: compare directions and ratios, not \
         values.\n\n",
        command_line(plan, out),
        data(&s.data, s.train_scenarios, train_seed),
        data(&s.val, s.val_scenarios, val_seed),
        data(&s.test, s.test_scenarios, test_seed),
        s.model.hidden,
        s.model.max_lanes,
        s.model.modes,
        plan.steps_per_model,
        s.batch_size,
        super::train_config(s, 1, 1, s.seed).lr,
        s.lr_min_factor,
        plan.seeds,
        seconds(s.model.fut_len),
    ));
    if let Some(l) = &s.lanegcn {
        md.push_str(&format!(
            "LaneGCN (Table I): {} actor / {} lane-node channels, pyramid {:?}, {} dilations, \
             lanes whose centerline comes within {:.0} m of the agent along both axes (at most \
             {} nodes), the {} nearest actors, trained on every actor with a future; the same \
             data, steps, batch, schedule and seeds as JAL-MTP, its six modes ranked by score.\n\n",
            l.model.actor_channels,
            l.model.map_channels,
            l.model.pyramid,
            l.model.num_scales,
            l.features.map_range,
            l.features.max_nodes,
            l.features.max_actors,
        ));
    }
    md
}

/// A line naming the configurations with seeds still to run, or nothing when all finished.
fn partial_md(
    plan: &Plan,
    variants: &[&Variant],
    done: &BTreeMap<String, Vec<SeedResult>>,
) -> String {
    let missing: Vec<String> = variants
        .iter()
        .filter_map(|v| {
            let n = done.get(v.id).map_or(0, Vec::len);
            (n < plan.seeds).then(|| format!("`{}` {n}/{}", v.id, plan.seeds))
        })
        .collect();
    if missing.is_empty() {
        return String::new();
    }
    format!(
        "**Partial**: seeds finished of the configurations still running: {}. Rerun the \
             command above to continue.\n\n",
        missing.join(", ")
    )
}

/// The table of configurations: seeds finished, steps and mean training time.
fn configurations_md(variants: &[&Variant], done: &BTreeMap<String, Vec<SeedResult>>) -> String {
    let mut md = String::from(
        "## Configurations\n\n| id | network | seeds finished | steps | mean training s |\n|---|---|---:|---:|---:|\n",
    );
    for v in variants {
        let rs = done.get(v.id).map(Vec::as_slice).unwrap_or(&[]);
        let secs = if rs.is_empty() {
            "–".to_string()
        } else {
            format!(
                "{:.0}",
                rs.iter().map(|r| r.seconds).sum::<f64>() / rs.len() as f64
            )
        };
        let steps = rs.first().map_or("–".to_string(), |r| r.steps.to_string());
        md.push_str(&format!(
            "| `{}` | {} | {} | {steps} | {secs} |\n",
            v.id,
            v.description,
            rs.len()
        ));
    }
    md
}

/// `results.json`'s `configs`: each configuration's switches, summary and per-seed results.
fn configs_json(
    variants: &[&Variant],
    done: &BTreeMap<String, Vec<SeedResult>>,
    agg: &Aggregates,
) -> BTreeMap<&'static str, serde_json::Value> {
    variants
        .iter()
        .map(|v| {
            (
                v.id,
                serde_json::json!({
                    "description": v.description,
                    "lane_attention": v.lane_attention,
                    "social": v.social,
                    "selectors": v.selectors,
                    "network": v.network,
                    "summary": agg.get(v.id),
                    "seeds": done.get(v.id),
                }),
            )
        })
        .collect()
}

/// `results.json`'s `tables`: every paper row of the tables run, the paper's number beside ours.
fn tables_json(plan: &Plan, agg: &Aggregates) -> Vec<serde_json::Value> {
    matrix::PAPER_ROWS
        .iter()
        .filter(|r| plan.tables.contains(&r.table))
        .map(|r| {
            let cells: BTreeMap<&str, serde_json::Value> = r
                .table
                .columns()
                .iter()
                .zip(r.paper)
                .map(|(m, p)| {
                    let ours = r
                        .variant
                        .and_then(|id| agg.get(id))
                        .and_then(|ms| ms.get(m));
                    (m.label(), serde_json::json!({ "paper": p, "ours": ours }))
                })
                .collect();
            serde_json::json!({
                "table": r.table.roman(),
                "row": r.label,
                "config": r.variant,
                "cells": cells,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(fde6: f64) -> MetricsReport {
        let row = |k: usize, h: usize, v: f64| jalmtp_eval::MetricsRow {
            k,
            horizon_steps: h,
            horizon_s: h as f64 / 10.0,
            miss_threshold: 2.0,
            count: 10,
            min_ade: v / 2.0,
            min_fde: v,
            mr: v / 10.0,
            p_min_ade: v,
            p_min_fde: v + 1.0,
            p_mr: v,
            brier_min_ade: v,
            brier_min_fde: v + 0.5,
        };
        MetricsReport {
            num_scenarios: 10,
            rows: vec![
                row(1, 30, 2.0 * fde6),
                row(6, 10, fde6 / 3.0),
                row(6, 30, fde6),
            ],
            calibration: None,
        }
    }

    fn result(id: &str, i: usize, fde6: f64) -> SeedResult {
        SeedResult {
            variant: id.into(),
            seed_index: i,
            seed: i as u64,
            steps: 3,
            seconds: 1.0,
            best_epoch: Some(1),
            top_k: report(fde6),
            default_selection: None,
        }
    }

    #[test]
    fn aggregates_pick_the_full_horizon_row_of_each_k() {
        let mut done = BTreeMap::new();
        done.insert(
            "full".to_string(),
            vec![result("full", 0, 1.0), result("full", 1, 3.0)],
        );
        let agg = aggregate(&done, 30);
        let m = &agg["full"];
        assert_eq!(m[&Metric::MinFde6].mean, 2.0);
        assert_eq!(m[&Metric::MinFde1].mean, 4.0);
        assert_eq!(m[&Metric::PMinFde6].mean, 3.0);
        assert!((m[&Metric::MinFde6].spread - 2f64.sqrt()).abs() < 1e-12);
        // No row at that horizon: nothing rather than a wrong number.
        assert!(aggregate(&done, 20)["full"].is_empty());
    }

    #[test]
    fn tables_show_ours_beside_the_paper() {
        let mut done = BTreeMap::new();
        done.insert(
            "gru-ed".to_string(),
            vec![result("gru-ed", 0, 2.0), result("gru-ed", 1, 2.0)],
        );
        let agg = aggregate(&done, 30);
        let md = table_md(Table::One, &agg, &[("cv".into(), report(5.0))], 30);
        let gru = md.lines().find(|l| l.starts_with("| GRU ED")).unwrap();
        assert!(gru.contains("2.000 ± 0.000 (1.71)"), "{gru}");
        assert_eq!(paper_cell(Some(3.0)), "3.00");
        assert_eq!(paper_cell(Some(0.233)), "0.233");
        let tpcn = md.lines().find(|l| l.starts_with("| TPCN")).unwrap();
        assert!(tpcn.contains("not implemented (2.95)"), "{tpcn}");
        let mtpla = md.lines().find(|l| l.starts_with("| MTPLA")).unwrap();
        assert!(
            mtpla.contains("not run (2.06)") && mtpla.contains("not run (–)"),
            "{mtpla}"
        );
        assert!(
            md.lines()
                .any(|l| l.starts_with("| cv (non-learned") && l.contains("5.000"))
        );
        let t3 = table_md(Table::Three, &agg, &[], 30);
        assert!(t3.contains("*social (lane attention: RLA"));
    }
}
