//! `jalmtp predict`.

/// Arguments of `jalmtp predict`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `jalmtp predict`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let _ = args;
    anyhow::bail!("`jalmtp predict` is not implemented yet")
}
