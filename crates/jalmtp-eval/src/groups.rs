//! Scores split by what kind of scene a scenario is: the focal agent's speed at the last
//! observed step, its manoeuvre over the future, or the city. An average hides where a model
//! loses to a baseline (slow vehicles, braking); the same metrics per group show it
//! (`jalmtp eval --by speed`).
//!
//! The groups come from [`crate::stats`]' measures, so they mean what `jalmtp stats` reports:
//! speed over the last 0.5 s from positions, a turn is a heading change of more than 20 deg over
//! the future while moving, braking a fall of more than 1.5 m/s below the running peak speed.

use std::collections::BTreeMap;
use std::path::Path;
use std::str::FromStr;

use jalmtp_data::Scenario;

use crate::error::Result;
use crate::evaluate::{EvalConfig, Evaluator};
use crate::ground_truth::GroundTruth;
use crate::metrics::MetricsReport;
use crate::prediction::Prediction;
use crate::stats::measure_motion;

/// What scenarios are grouped by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GroupBy {
    /// Focal speed at the last observed step: `< 2`, `2-5`, `5-10`, `>= 10` m/s.
    Speed,
    /// The focal's future: `turn` (heading change > 20 deg), else `braking` (slows by more
    /// than 1.5 m/s), else `straight`.
    Manoeuvre,
    /// The scenario's city name.
    City,
}

impl GroupBy {
    /// Every grouping, in the order `--by` lists them.
    pub const ALL: [GroupBy; 3] = [GroupBy::Speed, GroupBy::Manoeuvre, GroupBy::City];

    /// The name `--by` takes.
    pub fn name(self) -> &'static str {
        match self {
            GroupBy::Speed => "speed",
            GroupBy::Manoeuvre => "manoeuvre",
            GroupBy::City => "city",
        }
    }
}

impl FromStr for GroupBy {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        GroupBy::ALL
            .into_iter()
            .find(|g| g.name() == s)
            .ok_or_else(|| format!("group {s:?}: expected speed, manoeuvre or city"))
    }
}

/// Upper bounds (m/s, exclusive) and names of the speed groups, slowest first; the last group
/// takes every faster scenario.
pub const SPEED_GROUPS: [(f64, &str); 4] = [
    (2.0, "speed < 2 m/s"),
    (5.0, "speed 2-5 m/s"),
    (10.0, "speed 5-10 m/s"),
    (f64::INFINITY, "speed >= 10 m/s"),
];

/// Manoeuvre group names, in report order.
pub const MANOEUVRE_GROUPS: [&str; 3] = ["straight", "turn", "braking"];

/// Name of the group of scenarios whose measure is missing (e.g. a focal with one observed
/// step has no speed).
pub const UNKNOWN_GROUP: &str = "unknown";

/// The group `scenario` belongs to under `by`.
pub fn group_of(scenario: &Scenario, by: GroupBy) -> String {
    if by == GroupBy::City {
        return if scenario.city.is_empty() {
            UNKNOWN_GROUP.to_string()
        } else {
            scenario.city.clone()
        };
    }
    let m = measure_motion(scenario);
    let name = match by {
        GroupBy::Speed => m.get("focal_speed").map(|v| {
            SPEED_GROUPS
                .iter()
                .find(|(hi, _)| v < *hi)
                .map_or(SPEED_GROUPS[3].1, |(_, n)| n)
        }),
        GroupBy::Manoeuvre => match (m.get("turning"), m.get("braking")) {
            (Some(t), _) if t > 0.5 => Some("turn"),
            (_, Some(b)) if b > 0.5 => Some("braking"),
            (Some(_), _) | (_, Some(_)) => Some("straight"),
            (None, None) => None,
        },
        GroupBy::City => None,
    };
    name.unwrap_or(UNKNOWN_GROUP).to_string()
}

/// Rank of a group name in reports: the fixed orders above, then other names (cities)
/// alphabetically, `unknown` last.
fn rank(name: &str) -> (usize, String) {
    let fixed = SPEED_GROUPS
        .iter()
        .map(|(_, n)| *n)
        .chain(MANOEUVRE_GROUPS)
        .position(|n| n == name);
    match (fixed, name) {
        (Some(i), _) => (i, String::new()),
        (None, UNKNOWN_GROUP) => (usize::MAX, String::new()),
        (None, other) => (usize::MAX - 1, other.to_string()),
    }
}

/// The metrics of one group.
#[derive(Debug, Clone, serde::Serialize)]
pub struct GroupReport {
    /// Group name (`speed < 2 m/s`, `turn`, a city).
    pub group: String,
    /// The group's metrics, as [`crate::evaluate()`] reports them for the whole dataset.
    pub report: MetricsReport,
}

/// Scores `predictions` against `ground_truth` once per group: `groups` gives each ground
/// truth's group (same order). The file-level checks are those of [`crate::evaluate()`] (unknown,
/// repeated and missing scenarios are errors); groups come back in report order.
pub fn evaluate_groups(
    ground_truth: Vec<GroundTruth>,
    groups: &[String],
    predictions: impl IntoIterator<Item = Result<Prediction>>,
    cfg: &EvalConfig,
    source: &Path,
) -> Result<Vec<GroupReport>> {
    let group_of_id: std::collections::HashMap<String, usize> = ground_truth
        .iter()
        .zip(groups)
        .enumerate()
        .map(|(i, (g, _))| (g.scenario_id.clone(), i))
        .collect();
    // The whole-dataset evaluator runs beside the groups' so that a file problem is reported
    // exactly as `evaluate` reports it.
    let mut all = Evaluator::new(ground_truth.iter().cloned(), cfg, source)?;
    let mut by_name: BTreeMap<(usize, String), (String, Vec<GroundTruth>)> = BTreeMap::new();
    for (g, name) in ground_truth.into_iter().zip(groups) {
        by_name
            .entry(rank(name))
            .or_insert_with(|| (name.clone(), Vec::new()))
            .1
            .push(g);
    }
    let names: Vec<String> = by_name.values().map(|(n, _)| n.clone()).collect();
    let mut evaluators = by_name
        .into_values()
        .map(|(_, gts)| Evaluator::new(gts, cfg, source))
        .collect::<Result<Vec<_>>>()?;
    let slot: std::collections::HashMap<&str, usize> = names
        .iter()
        .enumerate()
        .map(|(i, n)| (n.as_str(), i))
        .collect();
    for p in predictions {
        let p = p?;
        all.add(&p)?;
        if let Some(&i) = group_of_id.get(&p.scenario_id) {
            evaluators[slot[groups[i].as_str()]].add(&p)?;
        }
    }
    all.finish()?;
    names
        .into_iter()
        .zip(evaluators)
        .map(|(group, ev)| {
            Ok(GroupReport {
                group,
                report: ev.finish()?,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluate::tests::{gt, pred};

    #[test]
    fn each_group_is_scored_on_its_own_scenarios() {
        let gts = vec![gt("a"), gt("b"), gt("c")];
        let groups = ["turn", "straight", "turn"].map(String::from);
        let preds = [pred("a", 1.0), pred("b", 3.0), pred("c", 2.0)];
        let r = evaluate_groups(
            gts,
            &groups,
            preds.into_iter().map(Ok),
            &EvalConfig::default(),
            Path::new("p.jsonl"),
        )
        .unwrap();
        // Report order: straight before turn, whatever the data order.
        assert_eq!(r[0].group, "straight");
        assert_eq!(r[1].group, "turn");
        assert_eq!(r[0].report.num_scenarios, 1);
        assert_eq!(r[1].report.num_scenarios, 2);
        assert_eq!(r[0].report.row(1, 30).unwrap().min_fde, 3.0);
        assert_eq!(r[1].report.row(1, 30).unwrap().min_fde, 1.5);
    }

    #[test]
    fn file_problems_are_reported_as_evaluate_reports_them() {
        let groups = ["turn", "straight"].map(String::from);
        let e = evaluate_groups(
            vec![gt("a"), gt("b")],
            &groups,
            [pred("a", 0.0)].into_iter().map(Ok),
            &EvalConfig::default(),
            Path::new("p.jsonl"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("1 scenario(s)") && e.contains(" b"), "{e}");
    }

    #[test]
    fn names_parse_and_rank() {
        assert_eq!("speed".parse::<GroupBy>(), Ok(GroupBy::Speed));
        assert!("colour".parse::<GroupBy>().unwrap_err().contains("speed"));
        let mut names = vec![
            "unknown",
            "miami",
            "speed >= 10 m/s",
            "speed < 2 m/s",
            "austin",
        ];
        names.sort_by_key(|n| rank(n));
        assert_eq!(
            names,
            [
                "speed < 2 m/s",
                "speed >= 10 m/s",
                "austin",
                "miami",
                "unknown"
            ]
        );
    }

    #[test]
    fn groups_of_the_hand_built_scenario() {
        // The scenario of the statistics' tests (`stats/mod.rs`), whose measures the groups read.
        use crate::stats::tests::scenario;
        let s = scenario();
        assert_eq!(group_of(&s, GroupBy::Speed), "speed >= 10 m/s");
        assert_eq!(group_of(&s, GroupBy::Manoeuvre), "braking");
        assert_eq!(group_of(&s, GroupBy::City), "c");
        // Slower history: 10 m/s scaled to 1.5 m/s puts it in the slowest group.
        let mut slow = scenario();
        for st in &mut slow.tracks[0].states {
            st.position[0] *= 0.15;
        }
        assert_eq!(group_of(&slow, GroupBy::Speed), "speed < 2 m/s");
        // A constant-speed focal that turns by 90 degrees over the future is a turn.
        let mut turn = scenario();
        for st in &mut turn.tracks[0].states {
            let t = st.timestep;
            st.position = if t < 20 {
                [t as f64, 0.0]
            } else {
                let a = (t - 19) as f64 / 30.0 * std::f64::consts::FRAC_PI_2;
                [19.0 + 10.0 * a.sin(), 10.0 - 10.0 * a.cos()]
            };
        }
        assert_eq!(group_of(&turn, GroupBy::Manoeuvre), "turn");
    }
}
