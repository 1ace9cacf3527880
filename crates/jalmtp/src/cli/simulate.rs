//! `jalmtp simulate`.

/// Arguments of `jalmtp simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Runs `jalmtp simulate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let _ = args;
    anyhow::bail!("`jalmtp simulate` is not implemented yet")
}
