//! The `jalmtp` command-line tool: a thin layer over the library crates. One module per
//! subcommand, each parsing its arguments and calling the library.

mod bench;
mod compare;
mod demo;
mod device;
mod eval;
mod experiment;
mod inspect;
mod models;
mod plot;
mod predict;
mod progress;
mod proposals;
mod protocol;
mod safety;
mod simulate;
mod stats;
mod train;

use protocol::ProtocolArg;

/// mimalloc instead of glibc malloc: measured faster on the many small, short-lived allocations
/// of parsing and of burn's tensors (BENCHMARKS.md).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// mimalloc's `purge_delay` option: its index in mimalloc v3's `mi_option_t` (the C library
/// `libmimalloc-sys` builds), which the crate has no constant for. A test pins it.
const MI_OPTION_PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

/// Keeps freed memory mapped instead of returning it to the OS. A training step allocates its
/// activations (~1.4 GB at the default size, B = 32) and frees them after backward; with
/// mimalloc's default purge (after 1 s) every step faulted them in again and the kernel zeroed
/// them: 20% of a step (BENCHMARKS.md). The peak resident size does not change. An explicit
/// `MIMALLOC_PURGE_DELAY` in the environment wins (and reproduces the old behaviour).
fn keep_freed_memory() {
    if std::env::var_os("MIMALLOC_PURGE_DELAY").is_some() {
        return;
    }
    // SAFETY: sets a process-global integer option; it takes no pointers and mimalloc allows
    // it at any time.
    unsafe { libmimalloc_sys::mi_option_set(MI_OPTION_PURGE_DELAY, -1) }
}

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
    Inspect(inspect::Args),
    /// Write lane proposals for every scenario as JSON lines.
    Proposals(proposals::Args),
    /// Generate Argoverse 2 scenarios with the built-in traffic simulator.
    Simulate(simulate::Args),
    /// Compare datasets: motion, scene, noise and map statistics side by side.
    Stats(stats::Args),
    /// Score predictions against a dataset with the Argoverse metrics.
    Eval(eval::Args),
    /// Predict trajectories with a baseline or a trained model.
    Predict(predict::Args),
    /// Train a JAL-MTP or a LaneGCN network (`--model lanegcn|lanegcn-cpu`).
    Train(train::Args),
    /// The pretrained weights in this binary: data, recipe, hash, scores.
    Models(models::Args),
    /// Plot scenes, predictions and training curves.
    Plot(plot::Args),
    /// Run the built-in benchmarks and print a table.
    Bench(bench::Args),
    /// Simulate, train, evaluate and plot in one go (the README's main command).
    Demo(demo::Args),
    /// Run the paper's experiments (Tables I-III) and check its claims.
    Experiment(experiment::Args),
}

fn main() -> std::process::ExitCode {
    // Panics the readers catch (a third-party decoder on corrupt data) become errors naming
    // the file; the default hook would print a "panicked at" line before that error. Printed
    // with RUST_BACKTRACE; an uncaught panic is reported below as an internal error.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if std::env::var_os("RUST_BACKTRACE").is_some_and(|v| v != "0") {
            default_hook(info);
        }
    }));
    let result = match std::panic::catch_unwind(run) {
        Ok(r) => r,
        Err(payload) => {
            eprintln!(
                "error: internal error (a bug, please report it): {}",
                jalmtp_data::atomic::panic_text(&*payload)
            );
            return std::process::ExitCode::from(101);
        }
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // One line, outermost context first (`file: field: what`), so a log or a script
            // sees the whole reason on the first line; `RUST_BACKTRACE=1` adds the chain
            // and backtrace below it.
            eprintln!("error: {e:#}");
            if std::env::var_os("RUST_BACKTRACE").is_some_and(|v| v != "0") {
                eprintln!("\n{e:?}");
            }
            std::process::ExitCode::FAILURE
        }
    }
}

fn run() -> anyhow::Result<()> {
    keep_freed_memory();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Command::Inspect(a) => inspect::run(a),
        Command::Proposals(a) => proposals::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Stats(a) => stats::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Predict(a) => predict::run(a),
        Command::Train(a) => train::run(a),
        Command::Models(a) => models::run(a),
        Command::Plot(a) => plot::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Experiment(a) => experiment::run(a),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Index 15 is `purge_delay`: its documented default (1000 ms in mimalloc v3) before, and
    /// the value set after. A renumbered enum in a new mimalloc fails here, not silently.
    #[test]
    fn purge_delay_option_is_the_one_set() {
        if std::env::var_os("MIMALLOC_PURGE_DELAY").is_some() {
            return; // The environment overrides the default this test checks.
        }
        // SAFETY: reads and sets process-global integer options.
        let before = unsafe { libmimalloc_sys::mi_option_get(MI_OPTION_PURGE_DELAY) };
        assert_eq!(before, 1000, "option 15 is not purge_delay");
        keep_freed_memory();
        let after = unsafe { libmimalloc_sys::mi_option_get(MI_OPTION_PURGE_DELAY) };
        assert_eq!(after, -1);
    }
}
