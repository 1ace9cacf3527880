//! `jalmtp eval`.

/// Arguments of `jalmtp eval`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `jalmtp eval`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let _ = args;
    anyhow::bail!("`jalmtp eval` is not implemented yet")
}
