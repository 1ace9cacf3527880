//! `jalmtp simulate`: writes an AV2-layout dataset made by the built-in traffic simulator.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, bail};
use jalmtp_sim::{SimConfig, SimMap, write_dataset};

/// Arguments of `jalmtp simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output folder (one `<id>/` folder per scenario, plus `simulate_config.json`).
    #[arg(long)]
    pub out: PathBuf,
    /// Number of scenarios.
    #[arg(long, default_value_t = 100)]
    pub scenarios: u64,
    /// Dataset seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Simulate on this AV2 log-map JSON instead of procedural maps.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Observed steps of no protocol (overrides the config file; instead of --protocol).
    #[arg(long, conflicts_with = "protocol")]
    pub obs: Option<usize>,
    /// Future steps of no protocol (overrides the config file; instead of --protocol).
    #[arg(long, conflicts_with = "protocol")]
    pub fut: Option<usize>,
    // The scenarios' window: `av2` writes 110 steps (50 observed + 60 future) on maps with
    // longer arms; default: the preset's (20 + 30, av1).
    #[command(flatten)]
    pub protocol: super::ProtocolArg,
    /// JSON file with any `SimConfig` fields (the rest keep the preset's values).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Starting configuration of the traffic: `default`, or `av2` (traffic fitted to the real
    /// Argoverse 2 logs). Either is simulated at --protocol's window.
    #[arg(long, default_value = "default", value_parser = clap::builder::PossibleValuesParser::new(SimConfig::PRESETS))]
    pub preset: String,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Write into `--out` even if it is a folder that already holds files.
    #[arg(long)]
    pub force: bool,
}

/// Most lanes of a `--map` (AV2 log maps have a few hundred).
const MAX_MAP_LANES: usize = 5_000;

/// Runs `jalmtp simulate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    super::safety::check_scenario_count(args.scenarios)?;
    super::safety::refuse_non_empty_dir(&args.out, "--out", args.force)?;
    let base = SimConfig::preset(&args.preset).context("--preset")?;
    let protocol = args.protocol.protocol;
    let base = match protocol {
        Some(p) => base.with_protocol(p),
        None => base,
    };
    let mut cfg = match &args.config {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("reading config {}", p.display()))?;
            let over: serde_json::Value = serde_json::from_str(&text)
                .with_context(|| format!("parsing config {}", p.display()))?;
            if let Some(proto) = protocol
                && let Some(key) = ["num_observed", "num_future"]
                    .into_iter()
                    .find(|k| over.get(k).is_some())
            {
                bail!(
                    "--config {}: sets {key}, and so does --protocol {proto}: give one of them",
                    p.display()
                );
            }
            base.with_overrides(&over)
                .with_context(|| format!("parsing config {}", p.display()))?
        }
        None => base,
    };
    if let Some(o) = args.obs {
        cfg.num_observed = o;
    }
    if let Some(f) = args.fut {
        cfg.num_future = f;
    }
    cfg.validate()
        .context("invalid simulator settings (--config, --obs, --fut)")?;
    let user = match &args.map {
        Some(p) => {
            let map = jalmtp_data::formats::av2_map::read_log_map(p)
                .with_context(|| format!("reading map {}", p.display()))?;
            // Conflict zones are found pairwise: a city-sized map would run for minutes.
            if map.lanes.len() > MAX_MAP_LANES {
                anyhow::bail!(
                    "--map {}: {} lanes exceed the simulator's limit of {MAX_MAP_LANES} (use a \
                     log map, not a city map)",
                    p.display(),
                    map.lanes.len()
                );
            }
            let sm = SimMap::from_vector_map(&cfg, Arc::new(map))
                .with_context(|| format!("preparing map {}", p.display()))?;
            Some((sm, p.display().to_string()))
        }
        None => None,
    };
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(args.scenarios)
    };
    let start = Instant::now();
    let summary = write_dataset(
        &cfg,
        &args.out,
        args.seed,
        args.scenarios,
        user.as_ref().map(|(m, l)| (m, l.as_str())),
        &|| bar.inc(1),
    )
    .with_context(|| format!("writing dataset to {}", args.out.display()))?;
    bar.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    let n = summary.scenarios.max(1) as f64;
    println!(
        "wrote {} scenarios to {} in {secs:.2} s ({:.0} scenarios/s, {} threads)",
        summary.scenarios,
        args.out.display(),
        summary.scenarios as f64 / secs.max(1e-9),
        rayon::current_num_threads()
    );
    println!(
        "focal agents: {:.1}% leave on a non-straight branch, {:.1}% turn > 20 deg, \
         {:.1}% slow behind a leader, {:.1}% slow for a signal or yield",
        100.0 * summary.focal_branch as f64 / n,
        100.0 * summary.focal_turn as f64 / n,
        100.0 * summary.focal_decel_leader as f64 / n,
        100.0 * summary.focal_decel_signal as f64 / n
    );
    Ok(())
}
