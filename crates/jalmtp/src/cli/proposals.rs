//! `jalmtp proposals`: lane proposals of every scenario's focal agent as JSON lines.

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use jalmtp_data::Dataset;
use jalmtp_data::features::{FeatureConfig, propose_for_focal};
use jalmtp_data::map::LaneGraph;
use rayon::prelude::*;

/// Arguments of `jalmtp proposals`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Dataset folder (or a single scenario folder).
    #[arg(long)]
    pub data: PathBuf,
    /// Output JSON-lines file (stdout without it).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// At most this many proposals per scenario.
    #[arg(long, default_value_t = 6)]
    pub max_proposals: usize,
}

/// One output line.
#[derive(Debug, serde::Serialize)]
struct Line<'a> {
    scenario_id: &'a str,
    focal_track_id: &'a str,
    /// Resampled nodes of each proposal, map frame, best first.
    proposals: Vec<&'a [[f64; 2]]>,
    #[serde(rename = "virtual")]
    is_virtual: bool,
}

/// Scenarios processed in parallel per chunk; output stays in dataset order.
const CHUNK: usize = 64;

/// Runs `jalmtp proposals`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut cfg = FeatureConfig::default();
    cfg.proposals.max_proposals = args.max_proposals.max(1);
    let ds = Dataset::open(&args.data)
        .with_context(|| format!("{}: cannot open dataset", args.data.display()))?;
    let mut sink: Box<dyn Write> = match &args.out {
        Some(p) => Box::new(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("{}: cannot create", p.display()))?,
        )),
        None => Box::new(std::io::BufWriter::new(std::io::stdout().lock())),
    };
    let bar = if args.out.is_some() {
        indicatif::ProgressBar::new(ds.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    let idx: Vec<usize> = (0..ds.len()).collect();
    for chunk in idx.chunks(CHUNK) {
        let lines: Vec<anyhow::Result<String>> = chunk
            .par_iter()
            .map(|&i| {
                let e = &ds.entries[i];
                let sc = ds.load(i).with_context(|| {
                    format!("{}: cannot read scenario", e.scenario_path.display())
                })?;
                let graph = LaneGraph::new(Arc::clone(&sc.map));
                let props = propose_for_focal(&sc, &graph, &cfg)
                    .with_context(|| format!("{}: no proposals", e.scenario_path.display()))?;
                let line = Line {
                    scenario_id: &sc.id,
                    focal_track_id: &sc.focal().id,
                    proposals: props.lanes.iter().map(|l| l.nodes.as_slice()).collect(),
                    is_virtual: props.is_virtual,
                };
                Ok(serde_json::to_string(&line)?)
            })
            .collect();
        for l in lines {
            writeln!(sink, "{}", l?).context("cannot write output")?;
        }
        bar.inc(chunk.len() as u64);
    }
    sink.flush().context("cannot write output")?;
    bar.finish_and_clear();
    Ok(())
}
