//! `jalmtp bench`.

/// Arguments of `jalmtp bench`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `jalmtp bench`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let _ = args;
    anyhow::bail!("`jalmtp bench` is not implemented yet")
}
