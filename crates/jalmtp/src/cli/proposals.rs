//! `jalmtp proposals`.

/// Arguments of `jalmtp proposals`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `jalmtp proposals`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let _ = args;
    anyhow::bail!("`jalmtp proposals` is not implemented yet")
}
