//! `jalmtp proposals`: lane proposals of every scenario's focal agent as JSON lines; and
//! [`focal_proposals`], one scenario's as the model computes them, which the figures of
//! `jalmtp plot`, `plot --compare` and the demo draw.

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, bail};
use jalmtp_data::atomic::AtomicFile;
use jalmtp_data::features::{FeatureConfig, propose_for_focal};
use jalmtp_data::map::LaneGraph;
use jalmtp_data::{Dataset, Scenario};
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
    /// Refuse a dataset with a member that holds no scenario (default: warn and skip it).
    #[arg(long)]
    pub strict: bool,
}

/// Most proposals per scenario a run may ask for.
const MAX_PROPOSALS: usize = 1000;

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
    if args.max_proposals == 0 || args.max_proposals > MAX_PROPOSALS {
        bail!(
            "--max-proposals {}: must be within 1..={MAX_PROPOSALS}",
            args.max_proposals
        );
    }
    let mut cfg = FeatureConfig::default();
    cfg.proposals.max_proposals = args.max_proposals;
    let ds = Dataset::open(&args.data)
        .with_context(|| format!("{}: cannot open dataset", args.data.display()))?;
    let ds = super::safety::check_members(ds, &args.data, args.strict)?;
    if let Some(p) = &args.out {
        super::safety::refuse_dataset_file_as_output(p, "--out", &ds)?;
    }
    // A file output goes to a temporary file renamed into place at the end, so a failure
    // halfway leaves any earlier file as it was.
    let mut file = match &args.out {
        Some(p) => Some(std::io::BufWriter::new(
            AtomicFile::create(p).with_context(|| format!("{}: cannot create", p.display()))?,
        )),
        None => None,
    };
    let mut stdout = std::io::BufWriter::new(std::io::stdout().lock());
    let sink: &mut dyn Write = match &mut file {
        Some(f) => f,
        None => &mut stdout,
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
    if let (Some(f), Some(p)) = (file, &args.out) {
        f.into_inner()
            .map_err(|e| e.into_error())
            .and_then(AtomicFile::commit)
            .with_context(|| format!("{}: cannot write output", p.display()))?;
    }
    bar.finish_and_clear();
    tracing::info!(
        scenarios = ds.len(),
        skipped = ds.skipped.len(),
        "proposals written"
    );
    Ok(())
}

/// The focal agent's lane proposals (resampled nodes, map frame) exactly as the model computes
/// them with `features` (`features::propose_for_focal`: same history window and heading); none
/// when the scenario cannot be featurised (e.g. the focal agent unseen at the last observed
/// step), as the model would refuse it too.
pub(crate) fn focal_proposals(scenario: &Scenario, features: &FeatureConfig) -> Vec<Vec<[f64; 2]>> {
    let graph = LaneGraph::new(Arc::clone(&scenario.map));
    match propose_for_focal(scenario, &graph, features) {
        Ok(p) => p.lanes.into_iter().map(|l| l.nodes).collect(),
        Err(e) => {
            tracing::warn!(scenario = %scenario.id, error = %e, "no lane proposals to draw");
            Vec::new()
        }
    }
}
