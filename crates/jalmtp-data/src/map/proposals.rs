//! Lane proposals (candidate centerlines) for a target agent, after the Argoverse map API's
//! `get_candidate_centerlines_for_traj`, made deterministic and ranked.

use crate::map::{LaneGraph, LaneId};

/// Knobs of the proposal search.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProposalConfig {
    /// At most this many proposals (N).
    pub max_proposals: usize,
    /// Nodes per resampled proposal (H).
    pub nodes: usize,
    /// Spacing of resampled nodes, metres.
    pub node_spacing: f64,
    /// Resampled proposals start this far behind the agent's projection, metres.
    pub start_behind: f64,
    /// Seed search box doubles up to this half-size, metres.
    pub max_seed_distance: f64,
    /// Prediction horizon, seconds (the search covers it at the agent's speed).
    pub horizon_s: f64,
}

impl Default for ProposalConfig {
    fn default() -> Self {
        ProposalConfig {
            max_proposals: 6,
            nodes: 50,
            node_spacing: 2.0,
            start_behind: 10.0,
            max_seed_distance: 50.0,
            horizon_s: 3.0,
        }
    }
}

/// One candidate centerline.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneProposal {
    /// Lane segments it follows, in driving order (empty for a virtual proposal).
    pub lane_ids: Vec<LaneId>,
    /// Concatenated centerline, map frame.
    pub polyline: Vec<[f64; 2]>,
    /// `nodes` points at `node_spacing`, from `start_behind` metres behind the agent, map frame.
    pub nodes: Vec<[f64; 2]>,
    /// Ranking score (higher first).
    pub score: f64,
}

/// Ranked proposals for one agent.
#[derive(Debug, Clone, PartialEq)]
pub struct Proposals {
    /// Best first, at most `max_proposals`, never empty.
    pub lanes: Vec<LaneProposal>,
    /// True when no lane was near and the single proposal is a straight line along the heading.
    pub is_virtual: bool,
}

/// Proposes candidate centerlines for an agent with observed positions `history` (map frame,
/// oldest first, at least one point).
pub fn propose(graph: &LaneGraph, history: &[[f64; 2]], cfg: &ProposalConfig) -> Proposals {
    let _ = (graph, history, cfg);
    todo!("proposals")
}
