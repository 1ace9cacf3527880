//! The configuration matrix of the paper's Tables I-III: which network each row is, and the
//! paper's published numbers beside it (Wang et al., Argoverse 1 validation set, K = 6 unless
//! the column says K = 1).

use jalmtp_model::training::Network;
use jalmtp_model::{JalMtpConfig, LaneAttention, Social};

/// One of the paper's three tables.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum Table {
    /// Table I: comparison with published methods.
    One,
    /// Table II: modules added one by one.
    Two,
    /// Table III: one part of the full model swapped.
    Three,
}

impl Table {
    /// All three, in the paper's order.
    pub const ALL: [Table; 3] = [Table::One, Table::Two, Table::Three];

    /// `1`, `2` or `3` (the `--table` spelling).
    pub fn parse(n: u8) -> Option<Table> {
        match n {
            1 => Some(Table::One),
            2 => Some(Table::Two),
            3 => Some(Table::Three),
            _ => None,
        }
    }

    /// Roman numeral, as the paper numbers its tables.
    pub fn roman(self) -> &'static str {
        match self {
            Table::One => "I",
            Table::Two => "II",
            Table::Three => "III",
        }
    }

    /// The metrics the paper prints in this table, in its column order.
    pub fn columns(self) -> &'static [Metric] {
        match self {
            Table::One => &[
                Metric::MinFde1,
                Metric::MinAde1,
                Metric::MinFde6,
                Metric::MinAde6,
                Metric::Mr6,
            ],
            Table::Two => &[
                Metric::MinFde6,
                Metric::MinAde6,
                Metric::Mr6,
                Metric::PMinFde6,
                Metric::BrierMinFde6,
            ],
            Table::Three => &[Metric::MinFde6, Metric::MinAde6, Metric::Mr6],
        }
    }
}

/// A metric of the tables, at the full horizon (all lower is better).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// minFDE at K = 1.
    MinFde1,
    /// minADE at K = 1.
    MinAde1,
    /// minFDE at K = 6.
    MinFde6,
    /// minADE at K = 6.
    MinAde6,
    /// Miss rate (2 m) at K = 6.
    Mr6,
    /// Probability-weighted minFDE at K = 6 (argoverse's p-minFDE).
    PMinFde6,
    /// Brier-minFDE at K = 6.
    BrierMinFde6,
}

impl Metric {
    /// Every metric, in a stable order.
    pub const ALL: [Metric; 7] = [
        Metric::MinFde1,
        Metric::MinAde1,
        Metric::MinFde6,
        Metric::MinAde6,
        Metric::Mr6,
        Metric::PMinFde6,
        Metric::BrierMinFde6,
    ];

    /// Column header.
    pub fn label(self) -> &'static str {
        match self {
            Metric::MinFde1 => "minFDE1",
            Metric::MinAde1 => "minADE1",
            Metric::MinFde6 => "minFDE6",
            Metric::MinAde6 => "minADE6",
            Metric::Mr6 => "MR6",
            Metric::PMinFde6 => "p-minFDE6",
            Metric::BrierMinFde6 => "brier-minFDE6",
        }
    }

    /// The K it is scored at.
    pub fn k(self) -> usize {
        match self {
            Metric::MinFde1 | Metric::MinAde1 => 1,
            _ => 6,
        }
    }

    /// Its value in a metrics row of the matching K.
    pub fn of(self, row: &jalmtp_eval::MetricsRow) -> f64 {
        match self {
            Metric::MinFde1 | Metric::MinFde6 => row.min_fde,
            Metric::MinAde1 | Metric::MinAde6 => row.min_ade,
            Metric::Mr6 => row.mr,
            Metric::PMinFde6 => row.p_min_fde,
            Metric::BrierMinFde6 => row.brier_min_fde,
        }
    }
}

/// One trained configuration: a switch setting of [`JalMtpConfig`] (or LaneGCN, whose
/// settings are the experiment's `lanegcn` part) that one or more table rows need. Each is
/// trained once per seed, however many rows show it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Variant {
    /// Folder name and key in `results.json`.
    pub id: &'static str,
    /// What the network is, for the tables' notes.
    pub description: &'static str,
    /// The network (the switches below are JAL-MTP's; LaneGCN ignores them).
    pub network: Network,
    /// Lane attention of the decoder.
    pub lane_attention: LaneAttention,
    /// How social agents enter.
    pub social: Social,
    /// Lane and trajectory selectors on.
    pub selectors: bool,
}

impl Variant {
    /// `base` with this variant's switches.
    pub fn apply(&self, base: &JalMtpConfig) -> JalMtpConfig {
        JalMtpConfig {
            lane_attention: self.lane_attention,
            social: self.social,
            selectors: self.selectors,
            ..base.clone()
        }
    }
}

/// The full model (RLA + S2L + selectors), the paper's JAL-MTP.
pub const FULL: &str = "full";
/// No module: the plain GRU encoder-decoder.
pub const GRU_ED: &str = "gru-ed";
/// LaneGCN, the paper's strongest GNN-based competitor.
pub const LANEGCN: &str = "lanegcn";

/// Every configuration the three tables need, the full model first (it anchors every table,
/// so a partial run has it before the others).
pub const VARIANTS: [Variant; 11] = [
    Variant {
        id: FULL,
        description: "JAL-MTP: RLA lane attention, S2L, selectors",
        network: Network::JalMtp,
        lane_attention: LaneAttention::Rla,
        social: Social::S2l,
        selectors: true,
    },
    Variant {
        id: GRU_ED,
        description: "plain GRU encoder-decoder: no lane attention, no social agents, no selectors",
        network: Network::JalMtp,
        lane_attention: LaneAttention::None,
        social: Social::None,
        selectors: false,
    },
    Variant {
        id: "la-window",
        description: "+ lane attention over the window A..B (no R), no social agents, no selectors",
        network: Network::JalMtp,
        lane_attention: LaneAttention::WindowNoR,
        social: Social::None,
        selectors: false,
    },
    Variant {
        id: "la-rla",
        description: "+ position R (RLA), no social agents, no selectors",
        network: Network::JalMtp,
        lane_attention: LaneAttention::Rla,
        social: Social::None,
        selectors: false,
    },
    Variant {
        id: "rla-s2l",
        description: "+ S2L (RLA, S2L), no selectors",
        network: Network::JalMtp,
        lane_attention: LaneAttention::Rla,
        social: Social::S2l,
        selectors: false,
    },
    Variant {
        id: "la-mtpla",
        description: "full model with MTPLA-style lane attention (one max-pooled vector per lane)",
        network: Network::JalMtp,
        lane_attention: LaneAttention::Pooled,
        social: Social::S2l,
        selectors: true,
    },
    Variant {
        id: "la-lapred",
        description: "full model with LaPred-style lane attention (one GRU-encoded vector per lane)",
        network: Network::JalMtp,
        lane_attention: LaneAttention::RecurrentVector,
        social: Social::S2l,
        selectors: true,
    },
    Variant {
        id: "la-overall",
        description: "full model with attention over all lane nodes (with R)",
        network: Network::JalMtp,
        lane_attention: LaneAttention::Overall,
        social: Social::S2l,
        selectors: true,
    },
    Variant {
        id: "la-wimp",
        description: "full model with WIMP-style lane attention (window A..B without R)",
        network: Network::JalMtp,
        lane_attention: LaneAttention::WindowNoR,
        social: Social::S2l,
        selectors: true,
    },
    Variant {
        id: "social-gat",
        description: "full model with social agents by GAT (separately from the lanes) instead of S2L",
        network: Network::JalMtp,
        lane_attention: LaneAttention::Rla,
        social: Social::Gat,
        selectors: true,
    },
    Variant {
        id: LANEGCN,
        description: "LaneGCN (Liang et al. 2020): ActorNet, MapNet over the local lane graph, four fusion blocks, 6 regressed modes; CPU preset",
        network: Network::LaneGcn,
        lane_attention: LaneAttention::None,
        social: Social::None,
        selectors: false,
    },
];

/// The variant called `id`.
pub fn variant(id: &str) -> Option<&'static Variant> {
    VARIANTS.iter().find(|v| v.id == id)
}

/// A row of one of the paper's tables.
#[derive(Debug, Clone, Copy)]
pub struct PaperRow {
    /// The table.
    pub table: Table,
    /// Row label, saying what our row is where it stands in for a published model.
    pub label: &'static str,
    /// The configuration that gives our numbers (`None`: not implemented here).
    pub variant: Option<&'static str>,
    /// The paper's numbers, in the table's column order (`None`: not published).
    pub paper: &'static [Option<f64>],
}

/// Sub-heading of Table III's two parts: rows before index 5 swap the lane attention, the
/// rest the social part.
pub const TABLE3_SOCIAL_FROM: usize = 5;

/// The paper's rows, tables in order.
pub const PAPER_ROWS: [PaperRow; 19] = [
    PaperRow {
        table: Table::One,
        label: "GRU ED",
        variant: Some(GRU_ED),
        paper: &[Some(3.75), Some(1.64), Some(1.71), Some(0.97), Some(0.23)],
    },
    PaperRow {
        table: Table::One,
        label: "MTPLA (stand-in: LA-MTPLA, MTPLA-style lane attention inside JAL-MTP)",
        variant: Some("la-mtpla"),
        paper: &[Some(3.27), Some(1.46), Some(2.06), Some(1.05), None],
    },
    PaperRow {
        table: Table::One,
        label: "LaPred (stand-in: LA-LaPred, LaPred-style lane attention inside JAL-MTP)",
        variant: Some("la-lapred"),
        paper: &[Some(3.29), Some(1.48), Some(1.44), Some(0.71), None],
    },
    PaperRow {
        table: Table::One,
        label: "WIMP (stand-in: LA-WIMP, WIMP-style lane attention inside JAL-MTP)",
        variant: Some("la-wimp"),
        paper: &[Some(3.19), Some(1.45), Some(1.14), Some(0.75), Some(0.12)],
    },
    PaperRow {
        table: Table::One,
        label: "TPCN (not implemented here: its voxel branch needs sparse convolutions, which burn lacks)",
        variant: None,
        paper: &[Some(2.95), Some(1.34), Some(1.15), Some(0.73), Some(0.11)],
    },
    PaperRow {
        table: Table::One,
        label: "LaneGCN (CPU preset: 32 channels, 50 m map)",
        variant: Some(LANEGCN),
        paper: &[Some(2.97), Some(1.35), Some(1.08), Some(0.71), Some(0.11)],
    },
    PaperRow {
        table: Table::One,
        label: "JAL-MTP",
        variant: Some(FULL),
        paper: &[Some(3.00), Some(1.39), Some(1.07), Some(0.73), Some(0.10)],
    },
    PaperRow {
        table: Table::Two,
        label: "none (GRU ED)",
        variant: Some(GRU_ED),
        paper: &[Some(1.71), Some(0.97), Some(0.233), Some(3.50), Some(2.40)],
    },
    PaperRow {
        table: Table::Two,
        label: "+ lane attention (window A..B, no R)",
        variant: Some("la-window"),
        paper: &[Some(1.27), Some(0.80), Some(0.138), Some(3.06), Some(1.96)],
    },
    PaperRow {
        table: Table::Two,
        label: "+ position (R): RLA",
        variant: Some("la-rla"),
        paper: &[Some(1.20), Some(0.77), Some(0.122), Some(2.99), Some(1.89)],
    },
    PaperRow {
        table: Table::Two,
        label: "+ S2L",
        variant: Some("rla-s2l"),
        paper: &[Some(1.07), Some(0.73), Some(0.098), Some(2.87), Some(1.77)],
    },
    PaperRow {
        table: Table::Two,
        label: "+ selectors (JAL-MTP)",
        variant: Some(FULL),
        paper: &[Some(1.07), Some(0.73), Some(0.098), Some(2.73), Some(1.71)],
    },
    PaperRow {
        table: Table::Three,
        label: "LA-MTPLA (MTPLA-style pooled lane vector inside JAL-MTP)",
        variant: Some("la-mtpla"),
        paper: &[Some(1.24), Some(0.81), Some(0.121)],
    },
    PaperRow {
        table: Table::Three,
        label: "LA-LaPred (LaPred-style recurrent lane vector inside JAL-MTP)",
        variant: Some("la-lapred"),
        paper: &[Some(1.21), Some(0.78), Some(0.122)],
    },
    PaperRow {
        table: Table::Three,
        label: "LA-overall (attention over all lane nodes inside JAL-MTP)",
        variant: Some("la-overall"),
        paper: &[Some(1.15), Some(0.75), Some(0.112)],
    },
    PaperRow {
        table: Table::Three,
        label: "LA-WIMP (WIMP-style lane attention inside JAL-MTP)",
        variant: Some("la-wimp"),
        paper: &[Some(1.12), Some(0.75), Some(0.104)],
    },
    PaperRow {
        table: Table::Three,
        label: "RLA (JAL-MTP)",
        variant: Some(FULL),
        paper: &[Some(1.07), Some(0.73), Some(0.098)],
    },
    PaperRow {
        table: Table::Three,
        label: "social separately by GAT",
        variant: Some("social-gat"),
        paper: &[Some(1.20), Some(0.78), Some(0.123)],
    },
    PaperRow {
        table: Table::Three,
        label: "social jointly by S2L (JAL-MTP)",
        variant: Some(FULL),
        paper: &[Some(1.07), Some(0.73), Some(0.098)],
    },
];

/// The rows of `table`.
pub fn rows(table: Table) -> impl Iterator<Item = &'static PaperRow> {
    PAPER_ROWS.iter().filter(move |r| r.table == table)
}

/// The configurations `tables` need, in [`VARIANTS`] order (no repeats).
pub fn variants_for(tables: &[Table]) -> Vec<&'static Variant> {
    VARIANTS
        .iter()
        .filter(|v| {
            PAPER_ROWS
                .iter()
                .any(|r| tables.contains(&r.table) && r.variant == Some(v.id))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_row_names_a_known_variant_and_fills_its_columns() {
        for r in &PAPER_ROWS {
            assert_eq!(r.paper.len(), r.table.columns().len(), "{}", r.label);
            if let Some(id) = r.variant {
                assert!(variant(id).is_some(), "{id}");
            }
        }
        // Every variant is used by some row, and ids are unique.
        for v in &VARIANTS {
            assert!(
                PAPER_ROWS.iter().any(|r| r.variant == Some(v.id)),
                "{}",
                v.id
            );
            assert_eq!(VARIANTS.iter().filter(|w| w.id == v.id).count(), 1);
        }
    }

    #[test]
    fn variants_differ_from_the_full_model_in_what_their_row_says() {
        let full = variant(FULL).unwrap();
        assert_eq!(
            (full.lane_attention, full.social, full.selectors),
            (LaneAttention::Rla, Social::S2l, true)
        );
        let gru = variant(GRU_ED).unwrap();
        assert_eq!(
            (gru.lane_attention, gru.social, gru.selectors),
            (LaneAttention::None, Social::None, false)
        );
        assert_eq!(variant(LANEGCN).unwrap().network, Network::LaneGcn);
        assert!(
            VARIANTS
                .iter()
                .filter(|v| v.id != LANEGCN)
                .all(|v| v.network == Network::JalMtp)
        );
        // Table III rows change exactly one part of the full model.
        for r in rows(Table::Three) {
            let v = variant(r.variant.unwrap()).unwrap();
            let changed = [
                v.lane_attention != full.lane_attention,
                v.social != full.social,
                v.selectors != full.selectors,
            ];
            assert!(changed.iter().filter(|&&c| c).count() <= 1, "{}", r.label);
        }
        // Table II adds one module per row.
        let ids: Vec<_> = rows(Table::Two).map(|r| r.variant.unwrap()).collect();
        assert_eq!(ids, [GRU_ED, "la-window", "la-rla", "rla-s2l", FULL]);
        let base = JalMtpConfig::demo();
        let c = variant("social-gat").unwrap().apply(&base);
        assert_eq!((c.social, c.hidden), (Social::Gat, 32));
    }

    #[test]
    fn tables_select_their_variants() {
        let one: Vec<_> = variants_for(&[Table::One]).iter().map(|v| v.id).collect();
        assert_eq!(
            one,
            [FULL, GRU_ED, "la-mtpla", "la-lapred", "la-wimp", LANEGCN]
        );
        assert_eq!(variants_for(&Table::ALL).len(), VARIANTS.len());
        assert_eq!(variants_for(&[Table::Three]).len(), 6);
        let full2 = rows(Table::Two).find(|r| r.variant == Some(FULL)).unwrap();
        assert_eq!(full2.paper[3], Some(2.73), "p-minFDE6 of the full model");
    }
}
