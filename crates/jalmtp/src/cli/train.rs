//! `jalmtp train`.

/// Arguments of `jalmtp train`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `jalmtp train`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let _ = args;
    anyhow::bail!("`jalmtp train` is not implemented yet")
}
