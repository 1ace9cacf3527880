//! The benchmark protocols: how many steps a forecaster observes and predicts, how many
//! forecasts are scored, the miss threshold and the metric a leaderboard ranks by. Every
//! command's `--protocol av1|av2` and a run config's `protocol` field name one of these, and
//! every length and horizon of a run (the network's `T_p` and `T_f`, the features' and the
//! proposals' horizon, the simulator's window, the evaluation's K and threshold) is read from
//! here, so that setting the protocol is one flag.
//!
//! Both protocols sample at 10 Hz ([`crate::time`]):
//! - Argoverse 1 (`av1`): 2 s observed (20 steps), 3 s forecast (30 steps);
//! - Argoverse 2 (`av2`): 5 s observed (50 steps), 6 s forecast (60 steps), the 110-step
//!   scenarios of the official motion-forecasting dataset.
//!
//! Both score K = 6 forecasts with a 2 m miss threshold (argoverse-api's and av2-api's
//! defaults); Argoverse 2's leaderboard ranks by brier-minFDE at K = 6, which `jalmtp eval`
//! then prints first.

use std::fmt;
use std::str::FromStr;

use crate::scenario::Scenario;

/// A benchmark protocol (see the module docs for the numbers).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// Argoverse 1: 20 observed + 30 future steps, K = 6, miss threshold 2 m.
    #[default]
    Av1,
    /// Argoverse 2: 50 observed + 60 future steps, K = 6, miss threshold 2 m; ranked by
    /// brier-minFDE6.
    Av2,
}

/// A protocol name that is neither `av1` nor `av2`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown protocol {0:?} (expected av1 or av2)")]
pub struct UnknownProtocol(pub String);

impl Protocol {
    /// Every protocol, in the order `--help` lists them.
    pub const ALL: [Protocol; 2] = [Protocol::Av1, Protocol::Av2];

    /// The spellings [`Protocol::from_str`] accepts, in the order of [`Protocol::ALL`].
    pub const NAMES: [&'static str; 2] = ["av1", "av2"];

    /// `av1` or `av2`.
    pub const fn name(self) -> &'static str {
        match self {
            Protocol::Av1 => "av1",
            Protocol::Av2 => "av2",
        }
    }

    /// Observed steps `T_p` (the last one is the forecast's origin).
    pub const fn obs_len(self) -> usize {
        match self {
            Protocol::Av1 => 20,
            Protocol::Av2 => 50,
        }
    }

    /// Forecast steps `T_f`.
    pub const fn fut_len(self) -> usize {
        match self {
            Protocol::Av1 => 30,
            Protocol::Av2 => 60,
        }
    }

    /// Forecasts scored per scenario (K of minADE6, minFDE6, MR6, brier-minFDE6).
    pub const fn k(self) -> usize {
        6
    }

    /// Miss threshold of MR, metres (on the final step).
    pub const fn miss_threshold_m(self) -> f64 {
        2.0
    }

    /// Forecast horizon, seconds (`fut_len` at 10 Hz).
    pub fn horizon_s(self) -> f64 {
        crate::time::seconds(self.fut_len())
    }

    /// Steps of one scenario: observed + future (50 and 110).
    pub const fn scenario_len(self) -> usize {
        self.obs_len() + self.fut_len()
    }

    /// Whether `jalmtp eval` leads with brier-minFDE6, the metric Argoverse 2's leaderboard
    /// ranks by (a first line and the first metric column). Argoverse 1 keeps argoverse-api's
    /// table layout (minADE, minFDE, MR first).
    pub const fn ranks_by_brier_min_fde(self) -> bool {
        matches!(self, Protocol::Av2)
    }

    /// The protocol with these lengths, if any.
    pub fn of_lengths(obs_len: usize, fut_len: usize) -> Option<Protocol> {
        Protocol::ALL
            .into_iter()
            .find(|p| p.obs_len() == obs_len && p.fut_len() == fut_len)
    }

    /// The protocol a scenario was cut for: its observed steps are the protocol's, and its
    /// future is the protocol's or absent (a test split). `None` for other lengths.
    pub fn of_scenario(s: &Scenario) -> Option<Protocol> {
        let fut = s.num_future();
        Protocol::ALL
            .into_iter()
            .find(|p| s.num_observed == p.obs_len() && (fut == p.fut_len() || fut == 0))
    }

    /// `av2 (50 observed + 60 future steps)`.
    pub fn describe(self) -> String {
        describe_lengths(self.obs_len(), self.fut_len())
    }

    /// Errors unless `scenario` is of this protocol ([`Protocol::of_scenario`]), naming both.
    pub fn check_scenario(self, scenario: &Scenario) -> Result<(), ProtocolMismatch> {
        if Protocol::of_scenario(scenario) == Some(self) {
            return Ok(());
        }
        Err(ProtocolMismatch {
            expected: self,
            found: describe_lengths(scenario.num_observed, scenario.num_future()),
            what: format!("scenario {}", scenario.id),
        })
    }
}

/// `av2 (50 observed + 60 future steps)` for a protocol's lengths, else the bare lengths.
pub fn describe_lengths(obs_len: usize, fut_len: usize) -> String {
    let steps = format!("{obs_len} observed + {fut_len} future steps");
    match Protocol::of_lengths(obs_len, fut_len) {
        Some(p) => format!("{} ({steps})", p.name()),
        None => format!("no protocol ({steps})"),
    }
}

/// Data of one protocol given to something made for the other (or data of no protocol).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "{what} is {found}, but this is set up for {}: use data and a model of one protocol \
     (--protocol av1|av2)",
    expected.describe()
)]
pub struct ProtocolMismatch {
    /// The protocol of the model or the command.
    pub expected: Protocol,
    /// What the data is ([`describe_lengths`]: `av2 (50 observed + 60 future steps)`).
    pub found: String,
    /// What was of the other protocol (`scenario <id>`, a predictions file).
    pub what: String,
}

impl fmt::Display for Protocol {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Protocol {
    type Err = UnknownProtocol;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Protocol::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| UnknownProtocol(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_numbers_of_both_protocols() {
        let a = Protocol::Av1;
        assert_eq!((a.obs_len(), a.fut_len(), a.k()), (20, 30, 6));
        assert_eq!((a.horizon_s(), a.miss_threshold_m()), (3.0, 2.0));
        let b = Protocol::Av2;
        assert_eq!((b.obs_len(), b.fut_len(), b.k()), (50, 60, 6));
        assert_eq!((b.horizon_s(), b.scenario_len()), (6.0, 110));
        assert!(b.ranks_by_brier_min_fde() && !a.ranks_by_brier_min_fde());
        assert_eq!(Protocol::default(), Protocol::Av1);
    }

    #[test]
    fn names_parse_and_round_trip() {
        for (p, n) in Protocol::ALL.into_iter().zip(Protocol::NAMES) {
            assert_eq!(n.parse::<Protocol>().unwrap(), p);
            assert_eq!(p.to_string(), n);
            assert_eq!(serde_json::to_string(&p).unwrap(), format!("\"{n}\""));
        }
        let e = "av3".parse::<Protocol>().unwrap_err().to_string();
        assert!(e.contains("av3") && e.contains("av1 or av2"), "{e}");
        assert!(serde_json::from_str::<Protocol>("\"AV2\"").is_err());
    }

    #[test]
    fn lengths_name_their_protocol() {
        assert_eq!(Protocol::of_lengths(50, 60), Some(Protocol::Av2));
        assert_eq!(Protocol::of_lengths(20, 30), Some(Protocol::Av1));
        assert_eq!(Protocol::of_lengths(20, 60), None);
        assert_eq!(
            describe_lengths(4, 3),
            "no protocol (4 observed + 3 future steps)"
        );
        let e = ProtocolMismatch {
            expected: Protocol::Av1,
            found: Protocol::Av2.describe(),
            what: "scenario x".into(),
        }
        .to_string();
        assert!(
            e.contains("scenario x is av2 (50 observed + 60 future steps)")
                && e.contains("set up for av1 (20 observed + 30 future steps)"),
            "{e}"
        );
    }
}
