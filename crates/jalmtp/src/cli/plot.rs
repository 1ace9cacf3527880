//! `jalmtp plot`.

/// Arguments of `jalmtp plot`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `jalmtp plot`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let _ = args;
    anyhow::bail!("`jalmtp plot` is not implemented yet")
}
