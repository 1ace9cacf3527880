//! The `jalmtp` command-line tool: a thin layer over the library crates.

mod cli;

/// mimalloc instead of glibc malloc: measured faster on the many small, short-lived allocations
/// of parsing and of burn's tensors (BENCHMARKS.md).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use clap::{Parser, Subcommand};

/// Multimodal motion forecasting of road agents (JAL-MTP).
#[derive(Debug, Parser)]
#[command(name = "jalmtp", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print a readable summary of a scenario or a dataset.
    Inspect(cli::inspect::Args),
    /// Write lane proposals for every scenario as JSON lines.
    Proposals(cli::proposals::Args),
    /// Generate Argoverse 2 scenarios with the built-in traffic simulator.
    Simulate(cli::simulate::Args),
    /// Score predictions against a dataset with the Argoverse metrics.
    Eval(cli::eval::Args),
    /// Predict trajectories with a baseline or a trained model.
    Predict(cli::predict::Args),
    /// Train a JAL-MTP network.
    Train(cli::train::Args),
    /// Plot scenes, predictions and training curves.
    Plot(cli::plot::Args),
    /// Run the built-in benchmarks and print a table.
    Bench(cli::bench::Args),
    /// Simulate, train, evaluate and plot in one go (the README's main command).
    Demo(cli::demo::Args),
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Command::Inspect(a) => cli::inspect::run(a),
        Command::Proposals(a) => cli::proposals::run(a),
        Command::Simulate(a) => cli::simulate::run(a),
        Command::Eval(a) => cli::eval::run(a),
        Command::Predict(a) => cli::predict::run(a),
        Command::Train(a) => cli::train::run(a),
        Command::Plot(a) => cli::plot::run(a),
        Command::Bench(a) => cli::bench::run(a),
        Command::Demo(a) => cli::demo::run(a),
    }
}
