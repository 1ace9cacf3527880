//! The selection rules a run config names (`model.selection`): [`Selection`], its parameters
//! checks and its spellings, one table ([`SELECTION_SPELLINGS`]) that `FromStr`, `Display`
//! and every help text are generated from. How a rule keeps the final `k` forecasts of a
//! network output is `inference::selection` (which re-exports these names).

use serde::{Deserialize, Serialize};

/// How the final forecasts are chosen among the candidates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Selection {
    /// The `k` highest scores (the paper's top-k).
    TopK,
    /// The best mode of each lane, lanes in order of probability, then the rest by score.
    LaneFirst,
    /// Non-maximum suppression on endpoints within `radius` metres, then the rest by score.
    Nms {
        /// Suppression radius, metres.
        radius: f32,
    },
    /// [`Selection::Nms`], then each kept forecast scored by the mass of its cluster (the
    /// scores of every candidate whose endpoint is nearer to it than to any other kept one,
    /// `inference::selection::Candidates::cluster_masses`) instead of its own score: the most probable forecast is
    /// then the one standing for the most probability, which is what minFDE1 rewards.
    NmsClusters {
        /// Suppression radius, metres.
        radius: f32,
    },
    /// Greedy weighted k-medians on the endpoints (`inference::selection::Candidates::k_medians`): the first
    /// forecast is the candidate with the least expected endpoint error under the scores (the
    /// weighted medoid, the best single forecast for FDE), each next one the candidate that
    /// lowers the expected error of the nearest kept forecast most. Scored by cluster mass like
    /// [`Selection::NmsClusters`], the first raised just above the largest so that it stays
    /// the first forecast.
    KMedians,
    /// [`Selection::LaneFirst`] among lanes with `P(lane) >= min_lane_prob`, then
    /// [`Selection::Nms`] with `radius` over every candidate left.
    LaneFirstNms {
        /// Lanes less probable than this get no guaranteed slot.
        min_lane_prob: f32,
        /// Suppression radius of the second stage, metres.
        radius: f32,
    },
}

impl Default for Selection {
    /// [`Selection::default_rule`].
    fn default() -> Self {
        Selection::default_rule()
    }
}

/// One rule as the command line (`jalmtp predict --selection`) and the Python module spell it:
/// its name, then its parameters after colons, all or none (none: the defaults of `default`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SelectionSpelling {
    /// The rule's name (`nms-clusters`).
    pub name: &'static str,
    /// Its parameters in the order they are written, as the help names them (`RADIUS`).
    pub params: &'static [&'static str],
    /// The rule with its default parameters (what the bare name means).
    pub default: Selection,
    /// What the rule keeps, in a few words (for the help).
    pub summary: &'static str,
}

/// Writes the table of spellings, [`SELECTION_SPELLINGS`], and the macro
/// `selection_spellings!()` that expands to the same spellings as one string literal, so that
/// the parser and every help text (`#[doc = concat!(..)]` of the Python module, clap's
/// `help = concat!(..)`) are generated from one list.
macro_rules! spellings {
    (
        $first:literal $([$($first_param:literal),+])? => $first_default:expr, $first_summary:literal;
        $($name:literal $([$($param:literal),+])? => $default:expr, $summary:literal;)*
    ) => {
        /// Every rule's spelling, in the order the help lists them; [`Selection`]'s `FromStr`
        /// and `Display` read it, and a test fails if a rule has no row.
        pub const SELECTION_SPELLINGS: &[SelectionSpelling] = &[
            SelectionSpelling {
                name: $first,
                params: &[$($($first_param),+)?],
                default: $first_default,
                summary: $first_summary,
            },
            $(SelectionSpelling {
                name: $name,
                params: &[$($($param),+)?],
                default: $default,
                summary: $summary,
            }),*
        ];

        /// The selection rules' spellings as one string literal (`k-medians,
        /// nms-clusters[:RADIUS], ...`), generated from the table of
        /// [`SELECTION_SPELLINGS`](crate::run_config::selection::SELECTION_SPELLINGS), for help
        /// texts that must be literals (doc attributes: `#[doc = concat!(..)]`).
        #[macro_export]
        macro_rules! selection_spellings {
            () => {
                concat!(
                    $first, $("[", $(":", $first_param),+, "]",)?
                    $(", ", $name, $("[", $(":", $param),+, "]",)?)*
                )
            };
        }
    };
}

spellings! {
    "k-medians" => Selection::KMedians,
        "the default: weighted k-medians on the endpoints, the weighted medoid first";
    "nms-clusters" ["RADIUS"] => Selection::NmsClusters { radius: 2.0 },
        "NMS on endpoints within RADIUS metres (2), scored by cluster mass";
    "nms" ["RADIUS"] => Selection::Nms { radius: 2.0 },
        "NMS on endpoints within RADIUS metres (2)";
    "top-k" => Selection::TopK, "the k highest scores (the paper's)";
    "lane-first" => Selection::LaneFirst,
        "the best mode of every lane first";
    "lane-first-nms" ["MIN_LANE_PROB", "RADIUS"] =>
        Selection::LaneFirstNms { min_lane_prob: 0.05, radius: 2.0 },
        "lane-first over lanes with P(lane) >= MIN_LANE_PROB (0.05), then NMS within RADIUS (2)";
}

/// A `--selection` text that names no rule, has the wrong number of parameters, or
/// parameters out of range; the message names the text and lists the spellings.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ParseSelectionError(String);

impl std::str::FromStr for Selection {
    type Err = ParseSelectionError;

    /// Parses a spelling of [`SELECTION_SPELLINGS`] (`nms-clusters`, `nms:3.5`,
    /// `lane-first-nms:0.1:2`), checking the parameters ([`Selection::validate`]).
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let mut it = text.split(':');
        let name = it.next().unwrap_or_default();
        let args: Vec<&str> = it.collect();
        let Some(row) = SELECTION_SPELLINGS.iter().find(|r| r.name == name) else {
            return Err(ParseSelectionError(format!(
                "selection {text:?}: expected one of {}",
                Selection::spellings()
            )));
        };
        let rule = if args.is_empty() {
            row.default
        } else if args.len() == row.params.len() {
            let mut values = Vec::with_capacity(args.len());
            for (arg, what) in args.iter().zip(row.params) {
                values.push(arg.parse::<f32>().map_err(|_| {
                    ParseSelectionError(format!(
                        "selection {text:?}: {what} {arg:?} is not a number"
                    ))
                })?);
            }
            row.default.with_params(&values)
        } else {
            return Err(ParseSelectionError(format!(
                "selection {text:?}: {} takes {}",
                row.name,
                row.spelling()
            )));
        };
        rule.validate()
            .map_err(|e| ParseSelectionError(format!("selection {text:?}: {e}")))?;
        Ok(rule)
    }
}

impl std::fmt::Display for Selection {
    /// The spelling [`FromStr`](std::str::FromStr) reads back: the name, and the parameters
    /// when the rule has any (`nms-clusters:2`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.spelling_row().name)?;
        for p in self.params() {
            write!(f, ":{p}")?;
        }
        Ok(())
    }
}

impl SelectionSpelling {
    /// How the help writes this rule: `nms-clusters[:RADIUS]`, `top-k`.
    pub fn spelling(&self) -> String {
        if self.params.is_empty() {
            self.name.to_string()
        } else {
            format!("{}[:{}]", self.name, self.params.join(":"))
        }
    }
}

impl Selection {
    /// The default rule: [`Selection::KMedians`]. On simulated and real data (BENCHMARKS.md,
    /// "Real roads") it lowers minFDE1 (its first forecast is the weighted medoid, not the
    /// heaviest cluster's best) and minFDE6 against [`Selection::NmsClusters`] at 2 m, the
    /// earlier default, at about the same MR6 and brier-minFDE6. Runs trained before keep the
    /// rule their `config.json` names.
    pub fn default_rule() -> Self {
        Selection::KMedians
    }

    /// Every rule's spelling, `k-medians, nms-clusters[:RADIUS], ...`, as the help lists
    /// them ([`SELECTION_SPELLINGS`]).
    pub fn spellings() -> String {
        let all: Vec<String> = SELECTION_SPELLINGS.iter().map(|r| r.spelling()).collect();
        all.join(", ")
    }

    /// This rule's row of [`SELECTION_SPELLINGS`] (the one of its variant).
    fn spelling_row(&self) -> &'static SelectionSpelling {
        let me = std::mem::discriminant(self);
        SELECTION_SPELLINGS
            .iter()
            .find(|r| std::mem::discriminant(&r.default) == me)
            // The test `every_rule_has_a_spelling` holds the table to the variants.
            .unwrap_or(&SELECTION_SPELLINGS[0])
    }

    /// The parameters in the order the spelling writes them.
    fn params(&self) -> Vec<f32> {
        match *self {
            Selection::TopK | Selection::LaneFirst | Selection::KMedians => vec![],
            Selection::Nms { radius } | Selection::NmsClusters { radius } => vec![radius],
            Selection::LaneFirstNms {
                min_lane_prob,
                radius,
            } => vec![min_lane_prob, radius],
        }
    }

    /// This rule with `values` as its parameters, in the spelling's order (as many as the
    /// rule has: the parser checks the count).
    fn with_params(self, values: &[f32]) -> Self {
        let at = |i: usize, was: f32| values.get(i).copied().unwrap_or(was);
        match self {
            Selection::TopK | Selection::LaneFirst | Selection::KMedians => self,
            Selection::Nms { radius } => Selection::Nms {
                radius: at(0, radius),
            },
            Selection::NmsClusters { radius } => Selection::NmsClusters {
                radius: at(0, radius),
            },
            Selection::LaneFirstNms {
                min_lane_prob,
                radius,
            } => Selection::LaneFirstNms {
                min_lane_prob: at(0, min_lane_prob),
                radius: at(1, radius),
            },
        }
    }

    /// Whether the kept forecasts are scored by their clusters' mass
    /// ([`Selection::NmsClusters`], [`Selection::KMedians`]) rather than by their own scores.
    pub fn scores_clusters(&self) -> bool {
        matches!(self, Selection::NmsClusters { .. } | Selection::KMedians)
    }

    /// Checks the parameters (finite, radius >= 0, probability in [0, 1]).
    pub fn validate(&self) -> Result<(), String> {
        let radius_ok = |r: f32| r.is_finite() && r >= 0.0;
        match *self {
            Selection::TopK | Selection::LaneFirst | Selection::KMedians => Ok(()),
            Selection::Nms { radius } | Selection::NmsClusters { radius } if radius_ok(radius) => {
                Ok(())
            }
            Selection::LaneFirstNms {
                min_lane_prob,
                radius,
            } if radius_ok(radius) && (0.0..=1.0).contains(&min_lane_prob) => Ok(()),
            other => Err(format!("selection parameters out of range: {other:?}")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Selection, ParseSelectionError> {
        text.parse()
    }

    /// The names serde gives `Selection`'s variants (`top_k`, ...), read off its derived
    /// `Deserialize`, so the list is complete whatever rules are added.
    fn serde_variants() -> &'static [&'static str] {
        struct Names(Option<&'static [&'static str]>);
        impl<'de> serde::Deserializer<'de> for &mut Names {
            type Error = serde::de::value::Error;
            fn deserialize_any<V: serde::de::Visitor<'de>>(
                self,
                _: V,
            ) -> Result<V::Value, Self::Error> {
                Err(serde::de::Error::custom("only enums"))
            }
            fn deserialize_enum<V: serde::de::Visitor<'de>>(
                self,
                _: &'static str,
                variants: &'static [&'static str],
                _: V,
            ) -> Result<V::Value, Self::Error> {
                self.0 = Some(variants);
                Err(serde::de::Error::custom("names read"))
            }
            serde::forward_to_deserialize_any! {
                bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes
                byte_buf option unit unit_struct newtype_struct seq tuple tuple_struct map
                struct identifier ignored_any
            }
        }
        let mut names = Names(None);
        let _ = Selection::deserialize(&mut names);
        names.0.expect("Selection deserializes as an enum")
    }

    #[test]
    fn every_rule_has_a_spelling() {
        let variants = serde_variants();
        assert_eq!(variants.len(), SELECTION_SPELLINGS.len(), "{variants:?}");
        for v in variants {
            let name = v.replace('_', "-");
            let row = SELECTION_SPELLINGS
                .iter()
                .find(|r| r.name == name)
                .unwrap_or_else(|| panic!("rule {v} has no row in SELECTION_SPELLINGS"));
            // The row's default is of its own variant (serde names it), and reads back.
            let json = serde_json::to_value(row.default).unwrap();
            let tag = json
                .as_str()
                .map(str::to_string)
                .or_else(|| json.as_object().and_then(|o| o.keys().next().cloned()));
            assert_eq!(tag.as_deref(), Some(*v), "{row:?}");
            assert_eq!(row.default.params().len(), row.params.len(), "{row:?}");
            assert_eq!(parse(row.name), Ok(row.default));
            assert_eq!(parse(&row.default.to_string()), Ok(row.default));
        }
        // The literal the help texts use is the table's.
        assert_eq!(selection_spellings!(), Selection::spellings());
        assert!(Selection::spellings().starts_with("k-medians, nms-clusters[:RADIUS], "));
    }

    #[test]
    fn display_reads_back() {
        for rule in [
            Selection::Nms { radius: 3.5 },
            Selection::NmsClusters { radius: 0.0 },
            Selection::LaneFirstNms {
                min_lane_prob: 0.1,
                radius: 2.0,
            },
        ] {
            assert_eq!(parse(&rule.to_string()), Ok(rule));
        }
        assert_eq!(
            Selection::NmsClusters { radius: 2.0 }.to_string(),
            "nms-clusters:2"
        );
    }

    #[test]
    fn parses_the_cli_spelling() {
        assert_eq!(parse("top-k"), Ok(Selection::TopK));
        assert_eq!(parse("nms:3.5"), Ok(Selection::Nms { radius: 3.5 }));
        assert_eq!(
            parse("lane-first-nms:0.1:2"),
            Ok(Selection::LaneFirstNms {
                min_lane_prob: 0.1,
                radius: 2.0
            })
        );
        assert_eq!(
            parse("lane-first-nms"),
            Ok(Selection::LaneFirstNms {
                min_lane_prob: 0.05,
                radius: 2.0
            })
        );
        assert_eq!(Selection::default(), Selection::KMedians);
        assert_eq!(
            parse("nms-clusters:3"),
            Ok(Selection::NmsClusters { radius: 3.0 })
        );
        assert!(parse("nms-clusters").is_ok_and(|s| s.scores_clusters()));
        assert_eq!(parse("k-medians"), Ok(Selection::KMedians));
        for bad in [
            "",
            "topk",
            "nms:x",
            "nms:-1",
            "lane-first:1",
            "lane-first-nms:0.1",
        ] {
            assert!(parse(bad).is_err(), "{bad}");
        }
        let e = parse("topk").unwrap_err().to_string();
        assert!(
            e.contains("\"topk\"") && e.contains(&Selection::spellings()),
            "{e}"
        );
        let e = parse("nms:x").unwrap_err().to_string();
        assert!(e.contains("RADIUS \"x\" is not a number"), "{e}");
        let e = parse("lane-first-nms:0.1").unwrap_err().to_string();
        assert!(e.contains("lane-first-nms[:MIN_LANE_PROB:RADIUS]"), "{e}");
    }

    #[test]
    fn validation_names_bad_parameters() {
        assert!(Selection::default_rule().validate().is_ok());
        assert!(Selection::Nms { radius: -1.0 }.validate().is_err());
        assert!(
            Selection::LaneFirstNms {
                min_lane_prob: 2.0,
                radius: 1.0
            }
            .validate()
            .is_err()
        );
    }
}
