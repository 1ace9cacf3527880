//! `jalmtp experiment paper`: parses the flags, runs `jalmtp::experiment::run_paper` and prints
//! the claims and where the files are. The logic lives in the library.

use std::path::PathBuf;

use anyhow::{Context, bail};
use jalmtp::experiment::{self, Budget, Observer, Table};
use jalmtp_model::training::TrainObserver;

/// Arguments of `jalmtp experiment`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub which: Which,
}

/// The experiments there are.
#[derive(Debug, clap::Subcommand)]
pub enum Which {
    /// The paper's Tables I, II and III and the horizon figure: trains every configuration
    /// for the same number of optimizer steps, scores a held-out test set, checks each of the
    /// paper's claims. Resumable: rerun the same command to continue an interrupted run.
    Paper(PaperArgs),
}

/// Arguments of `jalmtp experiment paper`.
#[derive(Debug, clap::Args)]
pub struct PaperArgs {
    /// Experiment folder (created; an existing one with the same settings is continued).
    #[arg(long)]
    pub out: PathBuf,
    /// Training budget per configuration in minutes of the full model on this machine,
    /// turned once into optimizer steps that every configuration then gets.
    #[arg(long, conflicts_with = "steps_per_model")]
    pub minutes_per_model: Option<f64>,
    /// Optimizer steps per configuration and seed (default 300; 3 with --quick).
    #[arg(long)]
    pub steps_per_model: Option<u64>,
    /// Seeds per configuration (default 2; the spread needs at least 2).
    #[arg(long)]
    pub seeds: Option<usize>,
    /// Simulated training scenarios (default 2000; 40 with --quick); with --data, a limit.
    #[arg(long)]
    pub train_scenarios: Option<u64>,
    /// Simulated validation scenarios (default 300; 10 with --quick).
    #[arg(long)]
    pub val_scenarios: Option<u64>,
    /// Simulated test scenarios (default 500; 10 with --quick).
    #[arg(long)]
    pub test_scenarios: Option<u64>,
    /// Only the configurations of this table (1, 2 or 3); may be given several times.
    #[arg(long)]
    pub table: Vec<u8>,
    /// Tiny sizes: everything in about a minute (what the CLI test runs).
    #[arg(long)]
    pub quick: bool,
    /// An existing training set (AV2 layout) instead of a simulated one.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// An existing validation set (used only to pick each run's checkpoint).
    #[arg(long)]
    pub val: Option<PathBuf>,
    /// An existing test set.
    #[arg(long)]
    pub test: Option<PathBuf>,
    /// Seed of the training set (validation: + 1, test: + 2) and of the first network.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    // The simulated splits' window and every network's lengths (default av1; a folder is
    // bound to its protocol like to its other settings).
    #[command(flatten)]
    pub protocol: crate::ProtocolArg,
    /// Device and batch parts of every configuration's training.
    #[command(flatten)]
    pub compute: super::device::TrainDeviceArgs,
}

/// Stage lines on stderr and the training progress bar of `jalmtp train`.
#[derive(Default)]
struct Printer {
    progress: super::train::Progress,
}

impl Observer for Printer {
    fn stage(&mut self, message: &str) {
        eprintln!("== {message}");
    }

    fn training(&mut self) -> &mut dyn TrainObserver {
        &mut self.progress
    }
}

fn options(a: &PaperArgs) -> anyhow::Result<experiment::Options> {
    let budget = match (a.minutes_per_model, a.steps_per_model) {
        (Some(m), _) => Some(Budget::Minutes(m)),
        (None, Some(s)) => Some(Budget::Steps(s)),
        (None, None) => None,
    };
    let mut tables = Vec::new();
    for &t in &a.table {
        let Some(table) = Table::parse(t) else {
            bail!("--table {t}: the paper has tables 1, 2 and 3");
        };
        if !tables.contains(&table) {
            tables.push(table);
        }
    }
    tables.sort();
    for (flag, p) in [("--data", &a.data), ("--val", &a.val), ("--test", &a.test)] {
        if let Some(p) = p
            && !p.exists()
        {
            bail!("{flag} {}: no such file or folder", p.display());
        }
    }
    Ok(experiment::Options {
        out: a.out.clone(),
        budget,
        seeds: a.seeds,
        train_scenarios: a.train_scenarios,
        val_scenarios: a.val_scenarios,
        test_scenarios: a.test_scenarios,
        tables,
        quick: a.quick,
        data: a.data.clone(),
        val: a.val.clone(),
        test: a.test.clone(),
        seed: a.seed,
        protocol: a.protocol.protocol.unwrap_or_default(),
        device: a.compute.spec(),
        parts: a.compute.parts()?,
    })
}

/// Runs `jalmtp experiment`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let Which::Paper(a) = args.which;
    let opts = options(&a)?;
    let t = std::time::Instant::now();
    let outcome = experiment::run_paper(&opts, &mut Printer::default())
        .with_context(|| format!("experiment in {}", a.out.display()))?;
    println!("{}", outcome.markdown);
    println!(
        "experiment finished in {:.0} s: {} run(s) trained, {} found finished",
        t.elapsed().as_secs_f64(),
        outcome.trained,
        outcome.reused
    );
    println!("  results  {}", outcome.results_md.display());
    println!("           {}", outcome.results_json.display());
    for p in &outcome.plots {
        println!("  plot     {}", p.display());
    }
    Ok(())
}
