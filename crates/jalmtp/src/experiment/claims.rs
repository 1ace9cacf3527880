//! The paper's claims, each checked against our numbers with the seed spread deciding.

use std::collections::BTreeMap;

use super::matrix::{FULL, GRU_ED, LANEGCN, Metric};
use super::stats::{Comparison, SeedSpread, compare};

/// Our numbers: configuration id -> metric -> mean and spread over the seeds finished.
pub type Aggregates = BTreeMap<String, BTreeMap<Metric, SeedSpread>>;

/// Whether a claim holds here.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Every comparison it makes is resolved in its favour.
    Holds,
    /// A comparison is resolved against it.
    DoesNotHold,
    /// No comparison against it is resolved, but not all for it either (inside the spread,
    /// or fewer than two seeds).
    NotResolved,
    /// A configuration it needs has not been trained (yet) in this folder.
    NotRun,
}

impl Verdict {
    /// The word printed in `results.md`.
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::DoesNotHold => "does not hold",
            Verdict::NotResolved => "not resolved",
            Verdict::NotRun => "not run",
        }
    }
}

/// One claim and what we found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ClaimResult {
    /// Short key in `results.json`.
    pub id: &'static str,
    /// The paper's claim.
    pub statement: &'static str,
    /// Whether it holds here.
    pub verdict: Verdict,
    /// The numbers behind the verdict.
    pub detail: String,
}

/// The paper's JAL-MTP / GRU ED minFDE6 ratio (Table II: 1.07 / 1.71).
pub const PAPER_FDE_RATIO: f64 = 1.07 / 1.71;
/// The paper's JAL-MTP / GRU ED MR6 ratio (Table II: 0.098 / 0.233).
pub const PAPER_MR_RATIO: f64 = 0.098 / 0.233;

fn get(agg: &Aggregates, id: &str, m: Metric) -> Option<SeedSpread> {
    agg.get(id).and_then(|ms| ms.get(&m)).copied()
}

fn word(c: Comparison) -> &'static str {
    match c {
        Comparison::Lower => "improves",
        Comparison::Higher => "worsens",
        Comparison::NotResolved => "not resolved",
    }
}

/// `after` should be lower than `before` on `m` for each pair: holds when every pair is a
/// resolved improvement, does not hold when any is a resolved worsening.
fn improvements(agg: &Aggregates, steps: &[(&str, &str, &str)], m: Metric) -> (Verdict, String) {
    let mut parts = Vec::new();
    let mut missing = Vec::new();
    let mut cmps = Vec::new();
    for &(what, before, after) in steps {
        match (get(agg, before, m), get(agg, after, m)) {
            (Some(b), Some(a)) => {
                let c = compare(&a, &b);
                cmps.push(c);
                parts.push(format!(
                    "{what}: {} {} -> {} ({})",
                    m.label(),
                    b.text(),
                    a.text(),
                    word(c)
                ));
            }
            _ => {
                for id in [before, after] {
                    if get(agg, id, m).is_none() && !missing.contains(&id) {
                        missing.push(id);
                    }
                }
            }
        }
    }
    if !missing.is_empty() {
        return (
            Verdict::NotRun,
            format!("not trained yet: {}", missing.join(", ")),
        );
    }
    let verdict = verdict(
        cmps.contains(&Comparison::Higher),
        cmps.iter().all(|&c| c == Comparison::Lower),
    );
    (verdict, parts.join("; "))
}

/// A claim's verdict from its evidence: any resolved difference against it decides, then it
/// holds only when every part resolved in its favour.
fn verdict(against: bool, all_for: bool) -> Verdict {
    if against {
        Verdict::DoesNotHold
    } else if all_for {
        Verdict::Holds
    } else {
        Verdict::NotResolved
    }
}

/// Our ratio of two means with its spread propagated from the relative spreads, against the
/// paper's.
fn ratio(agg: &Aggregates, m: Metric, paper: f64) -> Option<(Verdict, String)> {
    let a = get(agg, FULL, m)?;
    let b = get(agg, GRU_ED, m)?;
    if b.mean <= 0.0 {
        return Some((
            Verdict::NotResolved,
            format!("{}: GRU ED is {}, no ratio", m.label(), b.text()),
        ));
    }
    let r = a.mean / b.mean;
    let rel_a = if a.mean > 0.0 { a.spread / a.mean } else { 0.0 };
    let s = r * (rel_a.powi(2) + (b.spread / b.mean).powi(2)).sqrt();
    let (verdict, how) = if a.n < 2 || b.n < 2 {
        (Verdict::NotResolved, "fewer than two seeds")
    } else if (r - paper).abs() <= s {
        (Verdict::Holds, "the paper's ratio is inside our spread")
    } else if r < paper {
        (
            Verdict::DoesNotHold,
            "smaller: JAL-MTP gains more over GRU ED here",
        )
    } else {
        (
            Verdict::DoesNotHold,
            "larger: JAL-MTP gains less over GRU ED here",
        )
    };
    Some((
        verdict,
        format!(
            "{} ratio {r:.3} ± {s:.3} (paper {paper:.2}; {how}; JAL-MTP vs GRU ED: {})",
            m.label(),
            word(compare(&a, &b))
        ),
    ))
}

/// The selectors claim: on (full) against off (rla-s2l), the p- and brier- metrics must be
/// lower and the plain ones unresolved.
fn selectors(agg: &Aggregates) -> (Verdict, String) {
    let score = |m: Metric| Some((get(agg, "rla-s2l", m)?, get(agg, FULL, m)?));
    let prob = [Metric::PMinFde6, Metric::BrierMinFde6];
    let plain = [Metric::MinFde6, Metric::MinAde6, Metric::Mr6];
    let mut parts = Vec::new();
    let mut prob_c = Vec::new();
    let mut plain_c = Vec::new();
    let mut missing = false;
    for (set, list) in [(&prob[..], &mut prob_c), (&plain[..], &mut plain_c)] {
        for &m in set {
            match score(m) {
                Some((off, on)) => {
                    let c = compare(&on, &off);
                    list.push(c);
                    parts.push(format!(
                        "{}: {} -> {} ({})",
                        m.label(),
                        off.text(),
                        on.text(),
                        word(c)
                    ));
                }
                None => missing = true,
            }
        }
    }
    if missing {
        (
            Verdict::NotRun,
            "not trained yet: rla-s2l and/or full".to_string(),
        )
    } else {
        let against = prob_c.contains(&Comparison::Higher)
            || plain_c.iter().any(|&c| c != Comparison::NotResolved);
        let verdict = verdict(against, prob_c.iter().all(|&c| c == Comparison::Lower));
        (verdict, parts.join("; "))
    }
}

/// How close "similar performance" is: JAL-MTP and LaneGCN within this fraction of LaneGCN's
/// mean on every Table I column. The paper's own gaps are 1-3% (minFDE6 1.07 vs 1.08, minADE6
/// 0.73 vs 0.71, MR6 0.10 vs 0.11, minFDE1 3.00 vs 2.97); 10% leaves room for our noisier
/// short runs.
pub const SIMILAR_WITHIN: f64 = 0.10;

/// The similarity claim: on every Table I column, JAL-MTP's mean within [`SIMILAR_WITHIN`] of
/// LaneGCN's. A column against it: the two differ by more than that, and by more than the two
/// spreads (resolved). A column for it: within the band, and both spreads inside it too (so the
/// closeness is not just noise).
fn similar(agg: &Aggregates) -> (Verdict, String) {
    let cols = [
        Metric::MinFde1,
        Metric::MinAde1,
        Metric::MinFde6,
        Metric::MinAde6,
        Metric::Mr6,
    ];
    let mut parts = Vec::new();
    let (mut against, mut all_for) = (false, true);
    for m in cols {
        let (Some(j), Some(l)) = (get(agg, FULL, m), get(agg, LANEGCN, m)) else {
            return (
                Verdict::NotRun,
                "not trained yet: full and/or lanegcn".to_string(),
            );
        };
        let band = SIMILAR_WITHIN * l.mean.abs();
        let gap = j.mean - l.mean;
        let resolved = compare(&j, &l) != Comparison::NotResolved;
        against |= resolved && gap.abs() > band;
        all_for &=
            gap.abs() <= band && j.n >= 2 && l.n >= 2 && j.spread <= band && l.spread <= band;
        let rel = if l.mean.abs() > 0.0 {
            format!("{:+.0}%", 100.0 * gap / l.mean)
        } else {
            "–".to_string()
        };
        parts.push(format!(
            "{}: JAL-MTP {} vs LaneGCN {} ({rel}, {})",
            m.label(),
            j.text(),
            l.text(),
            word(compare(&j, &l))
        ));
    }
    (verdict(against, all_for), parts.join("; "))
}

/// The two ratio claims (minFDE6 and MR6 of JAL-MTP over GRU ED) as one verdict.
fn ratios(agg: &Aggregates) -> (Verdict, String) {
    let ratios = [
        ratio(agg, Metric::MinFde6, PAPER_FDE_RATIO),
        ratio(agg, Metric::Mr6, PAPER_MR_RATIO),
    ];
    if ratios.iter().any(Option::is_none) {
        (
            Verdict::NotRun,
            "not trained yet: full and/or gru-ed".to_string(),
        )
    } else {
        let rs: Vec<_> = ratios.into_iter().flatten().collect();
        let verdict = verdict(
            rs.iter().any(|r| r.0 == Verdict::DoesNotHold),
            rs.iter().all(|r| r.0 == Verdict::Holds),
        );
        let text: Vec<_> = rs.into_iter().map(|r| r.1).collect();
        (verdict, text.join("; "))
    }
}

/// Checks every claim against `agg`.
pub fn check(agg: &Aggregates) -> Vec<ClaimResult> {
    let mut out = Vec::new();

    let (verdict, detail) = improvements(
        agg,
        &[
            ("lane attention", GRU_ED, "la-window"),
            ("position R", "la-window", "la-rla"),
            ("S2L", "la-rla", "rla-s2l"),
        ],
        Metric::MinFde6,
    );
    out.push(ClaimResult {
        id: "table2_modules_improve_min_fde6",
        statement: "each module of Table II (lane attention, position R, S2L) improves minFDE6",
        verdict,
        detail,
    });

    let selectors = selectors(agg);
    out.push(ClaimResult {
        id: "selectors_improve_only_p_and_brier",
        statement: "the selectors improve only the p- and brier-metrics (minFDE6, minADE6, MR6 unchanged)",
        verdict: selectors.0,
        detail: selectors.1,
    });

    let (verdict, detail) = improvements(
        agg,
        &[
            ("vs LA-MTPLA", "la-mtpla", FULL),
            ("vs LA-LaPred", "la-lapred", FULL),
            ("vs LA-overall", "la-overall", FULL),
            ("vs LA-WIMP", "la-wimp", FULL),
        ],
        Metric::MinFde6,
    );
    out.push(ClaimResult {
        id: "rla_best_lane_attention",
        statement: "RLA is the best lane attention (lowest minFDE6 of Table III's lane-attention rows)",
        verdict,
        detail,
    });

    let (verdict, detail) =
        improvements(agg, &[("S2L vs GAT", "social-gat", FULL)], Metric::MinFde6);
    out.push(ClaimResult {
        id: "s2l_beats_gat",
        statement: "S2L (agents and lanes jointly) beats GAT (separately) on minFDE6",
        verdict,
        detail,
    });

    let (verdict, detail) = ratios(agg);
    out.push(ClaimResult {
        id: "jalmtp_over_gru_ed_ratios",
        statement: "JAL-MTP / GRU ED: minFDE6 ratio 0.63, MR6 ratio 0.42",
        verdict,
        detail,
    });

    let (verdict, detail) = similar(agg);
    out.push(ClaimResult {
        id: "similar_to_lanegcn",
        statement: "JAL-MTP achieves similar performance to the GNN-based models (LaneGCN): within 10% on every Table I column",
        verdict,
        detail,
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn agg(rows: &[(&str, Metric, f64, f64)]) -> Aggregates {
        let mut a = Aggregates::new();
        for &(id, m, mean, spread) in rows {
            a.entry(id.to_string())
                .or_default()
                .insert(m, SeedSpread { mean, spread, n: 2 });
        }
        a
    }

    fn verdict(claims: &[ClaimResult], id: &str) -> Verdict {
        claims.iter().find(|c| c.id == id).unwrap().verdict
    }

    #[test]
    fn nothing_trained_is_not_run() {
        for c in check(&Aggregates::new()) {
            assert_eq!(c.verdict, Verdict::NotRun, "{}", c.id);
        }
    }

    #[test]
    fn table2_chain_follows_the_spread() {
        let m = Metric::MinFde6;
        let mut rows = vec![
            (GRU_ED, m, 2.0, 0.05),
            ("la-window", m, 1.6, 0.05),
            ("la-rla", m, 1.4, 0.05),
            ("rla-s2l", m, 1.2, 0.05),
        ];
        let c = check(&agg(&rows));
        assert_eq!(
            verdict(&c, "table2_modules_improve_min_fde6"),
            Verdict::Holds
        );
        // S2L inside the spread: not resolved.
        rows[3].2 = 1.35;
        let c = check(&agg(&rows));
        assert_eq!(
            verdict(&c, "table2_modules_improve_min_fde6"),
            Verdict::NotResolved
        );
        // S2L clearly worse: does not hold.
        rows[3].2 = 1.8;
        let c = check(&agg(&rows));
        let claim = c
            .iter()
            .find(|c| c.id == "table2_modules_improve_min_fde6")
            .unwrap();
        assert_eq!(claim.verdict, Verdict::DoesNotHold);
        assert!(
            claim.detail.contains("S2L") && claim.detail.contains("worsens"),
            "{}",
            claim.detail
        );
    }

    #[test]
    fn selectors_must_leave_the_plain_metrics_alone() {
        let mut rows = Vec::new();
        for (id, p) in [("rla-s2l", 3.0), (FULL, 2.5)] {
            rows.push((id, Metric::PMinFde6, p, 0.05));
            rows.push((id, Metric::BrierMinFde6, p - 1.0, 0.05));
            rows.push((id, Metric::MinFde6, 1.2, 0.05));
            rows.push((id, Metric::MinAde6, 0.7, 0.05));
            rows.push((id, Metric::Mr6, 0.1, 0.01));
        }
        let c = check(&agg(&rows));
        assert_eq!(
            verdict(&c, "selectors_improve_only_p_and_brier"),
            Verdict::Holds
        );
        // The selectors also move minFDE6 by a resolved amount: "only" fails.
        rows[7].2 = 1.0;
        let c = check(&agg(&rows));
        assert_eq!(
            verdict(&c, "selectors_improve_only_p_and_brier"),
            Verdict::DoesNotHold
        );
    }

    #[test]
    fn ratios_match_within_the_spread() {
        let rows = [
            (FULL, Metric::MinFde6, 1.07, 0.02),
            (GRU_ED, Metric::MinFde6, 1.71, 0.02),
            (FULL, Metric::Mr6, 0.098, 0.005),
            (GRU_ED, Metric::Mr6, 0.233, 0.005),
        ];
        let c = check(&agg(&rows));
        assert_eq!(verdict(&c, "jalmtp_over_gru_ed_ratios"), Verdict::Holds);
        let rows = [
            (FULL, Metric::MinFde6, 1.5, 0.01),
            (GRU_ED, Metric::MinFde6, 1.71, 0.01),
            (FULL, Metric::Mr6, 0.098, 0.005),
            (GRU_ED, Metric::Mr6, 0.233, 0.005),
        ];
        let c = check(&agg(&rows));
        let r = c
            .iter()
            .find(|c| c.id == "jalmtp_over_gru_ed_ratios")
            .unwrap();
        assert_eq!(r.verdict, Verdict::DoesNotHold);
        assert!(r.detail.contains("gains less"), "{}", r.detail);
    }

    #[test]
    fn similarity_needs_every_column_inside_the_band() {
        let cols = [
            (Metric::MinFde1, 3.0),
            (Metric::MinAde1, 1.4),
            (Metric::MinFde6, 1.1),
            (Metric::MinAde6, 0.7),
            (Metric::Mr6, 0.1),
        ];
        let mut rows = Vec::new();
        for (m, v) in cols {
            rows.push((FULL, m, v * 1.03, v * 0.02));
            rows.push((LANEGCN, m, v, v * 0.02));
        }
        let c = check(&agg(&rows));
        assert_eq!(verdict(&c, "similar_to_lanegcn"), Verdict::Holds);
        // JAL-MTP 30% worse on minFDE1, resolved: not similar.
        rows[0].2 = 3.9;
        let c = check(&agg(&rows));
        let r = c.iter().find(|c| c.id == "similar_to_lanegcn").unwrap();
        assert_eq!(r.verdict, Verdict::DoesNotHold);
        assert!(r.detail.contains("+30%"), "{}", r.detail);
        // Close means but spreads wider than the band: not resolved.
        rows[0].2 = 3.09;
        rows[0].3 = 0.5;
        let c = check(&agg(&rows));
        assert_eq!(verdict(&c, "similar_to_lanegcn"), Verdict::NotResolved);
        assert_eq!(
            verdict(&check(&agg(&rows[..9])), "similar_to_lanegcn"),
            Verdict::NotRun
        );
    }

    #[test]
    fn rla_and_s2l_claims() {
        let m = Metric::MinFde6;
        let rows = [
            (FULL, m, 1.0, 0.02),
            ("la-mtpla", m, 1.3, 0.02),
            ("la-lapred", m, 1.2, 0.02),
            ("la-overall", m, 1.1, 0.02),
            ("la-wimp", m, 0.9, 0.02),
            ("social-gat", m, 1.01, 0.02),
        ];
        let c = check(&agg(&rows));
        assert_eq!(verdict(&c, "rla_best_lane_attention"), Verdict::DoesNotHold);
        assert_eq!(verdict(&c, "s2l_beats_gat"), Verdict::NotResolved);
    }
}
