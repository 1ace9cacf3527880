//! `jalmtp inspect`.

/// Arguments of `jalmtp inspect`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `jalmtp inspect`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let _ = args;
    anyhow::bail!("`jalmtp inspect` is not implemented yet")
}
