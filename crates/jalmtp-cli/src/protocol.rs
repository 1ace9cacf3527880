//! `--protocol`, the flag every subcommand that has lengths shares.

/// `--protocol av1|av2`, the one flag that sets every length and horizon of a subcommand
/// (flattened into the arguments of simulate, train, predict, eval, demo, experiment and
/// bench).
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct ProtocolArg {
    /// Benchmark protocol: `av1` (Argoverse 1: 20 observed + 30 future steps, 2 s + 3 s) or
    /// `av2` (Argoverse 2: 50 observed + 60 future steps, 5 s + 6 s); both at 10 Hz, K = 6,
    /// miss threshold 2 m. Sets the network's, the features' and the simulator's lengths and
    /// the forecast horizon. Default: the run's or the data's protocol, else av1.
    #[arg(long, value_parser = parse_protocol)]
    pub protocol: Option<jalmtp_data::Protocol>,
}

fn parse_protocol(
    s: &str,
) -> Result<jalmtp_data::Protocol, jalmtp_data::protocol::UnknownProtocol> {
    s.parse()
}
