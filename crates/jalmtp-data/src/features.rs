//! Agent-centric features as `MODEL.md` defines them, in plain arrays (no deep-learning
//! framework), so the model, the baselines and the checks share one implementation.
//!
//! Frame: origin at the target's last observed position, x-axis along its heading. All arrays
//! are row-major `f32` with the shape given in each field's doc.

use crate::error::Result;
use crate::map::{LaneGraph, ProposalConfig};
use crate::scenario::Scenario;

/// Sizes of the feature tensors.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FeatureConfig {
    /// Observed steps `T_p`.
    pub obs_len: usize,
    /// Predicted steps `T_f`.
    pub fut_len: usize,
    /// Social agents kept `M`.
    pub max_agents: usize,
    /// Social agents must be within this distance of the target at t = 0, metres.
    pub agent_radius: f64,
    /// Lane node and agent are related when the rollout passes within this distance, metres.
    pub relation_radius: f64,
    /// Observed displacements averaged for the heading.
    pub heading_steps: usize,
    /// Lane proposal search (N = `max_proposals`, H = `nodes`).
    pub proposals: ProposalConfig,
}

impl Default for FeatureConfig {
    fn default() -> Self {
        FeatureConfig {
            obs_len: 20,
            fut_len: 30,
            max_agents: 16,
            agent_radius: 50.0,
            relation_radius: 7.5,
            heading_steps: 5,
            proposals: ProposalConfig::default(),
        }
    }
}

/// Rigid transform between the map frame and an agent-centric frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AgentFrame {
    /// Origin in the map frame (target's last observed position), metres.
    pub origin: [f64; 2],
    /// Heading of the local x-axis in the map frame, radians.
    pub heading: f64,
}

impl AgentFrame {
    /// Map frame -> agent frame.
    pub fn to_local(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.heading.sin_cos();
        let d = [p[0] - self.origin[0], p[1] - self.origin[1]];
        [c * d[0] + s * d[1], -s * d[0] + c * d[1]]
    }

    /// Agent frame -> map frame.
    pub fn to_global(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.heading.sin_cos();
        [
            self.origin[0] + c * p[0] - s * p[1],
            self.origin[1] + s * p[0] + c * p[1],
        ]
    }
}

/// Features of one scenario for its focal agent. Shapes use `T_p`, `T_f`, `M`, `N`, `H` of the
/// [`FeatureConfig`]; padded entries are zero with a zero mask.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioFeatures {
    /// Scenario id.
    pub scenario_id: String,
    /// Focal track id.
    pub track_id: String,
    /// Agent-centric frame.
    pub frame: AgentFrame,
    /// Target history `[T_p, 2]`, local frame; last row is (0, 0).
    pub history: Vec<f32>,
    /// Target history validity `[T_p]` (missing steps are filled by the nearest valid one).
    pub history_mask: Vec<f32>,
    /// Ground-truth future `[T_f, 2]`, local frame, where the scenario has one.
    pub future: Option<Vec<f32>>,
    /// Ground-truth validity `[T_f]`.
    pub future_mask: Option<Vec<f32>>,
    /// Social agent histories `[M, T_p, 2]`, local frame.
    pub agents: Vec<f32>,
    /// Social agent validity per step `[M, T_p]`.
    pub agents_mask: Vec<f32>,
    /// Constant-acceleration rollouts of social agents `[M, T_f, 2]`, local frame.
    pub rollouts: Vec<f32>,
    /// Lane proposals `[N, H, 2]`, local frame.
    pub lanes: Vec<f32>,
    /// Lane validity `[N]`.
    pub lanes_mask: Vec<f32>,
    /// True when the only proposal is virtual (no lane near the target).
    pub lanes_virtual: bool,
    /// S2L relation mask `[N, H, M]`: 1 where agent m's rollout passes within the relation
    /// radius of node h of lane n.
    pub relation_mask: Vec<f32>,
    /// S2L offsets `[N, H, M, 2]`: lane node minus the nearest rollout point, local frame.
    pub relation_offset: Vec<f32>,
}

/// Extracts the focal agent's features from `scenario` using `graph` (built on the scenario's
/// map).
pub fn extract(
    scenario: &Scenario,
    graph: &LaneGraph,
    cfg: &FeatureConfig,
) -> Result<ScenarioFeatures> {
    let _ = (scenario, graph, cfg);
    todo!("features")
}

/// Features of many scenarios stacked along a leading batch axis `B`, same layout as
/// [`ScenarioFeatures`] with `B` prepended (e.g. `lanes` is `[B, N, H, 2]`). Every scenario of a
/// batch has the same `T_p, T_f, M, N, H` (the config's), so stacking is a concatenation.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureBatch {
    /// Batch size `B`.
    pub batch_size: usize,
    /// Scenario ids `[B]`.
    pub scenario_ids: Vec<String>,
    /// Focal track ids `[B]`.
    pub track_ids: Vec<String>,
    /// Frames `[B]`.
    pub frames: Vec<AgentFrame>,
    /// `[B, T_p, 2]`.
    pub history: Vec<f32>,
    /// `[B, T_p]`.
    pub history_mask: Vec<f32>,
    /// `[B, T_f, 2]`, zeros where a scenario has no ground truth.
    pub future: Vec<f32>,
    /// `[B, T_f]`, zeros where a scenario has no ground truth.
    pub future_mask: Vec<f32>,
    /// `[B, M, T_p, 2]`.
    pub agents: Vec<f32>,
    /// `[B, M, T_p]`.
    pub agents_mask: Vec<f32>,
    /// `[B, M, T_f, 2]`.
    pub rollouts: Vec<f32>,
    /// `[B, N, H, 2]`.
    pub lanes: Vec<f32>,
    /// `[B, N]`.
    pub lanes_mask: Vec<f32>,
    /// `[B, N, H, M]`.
    pub relation_mask: Vec<f32>,
    /// `[B, N, H, M, 2]`.
    pub relation_offset: Vec<f32>,
}

/// Stacks per-scenario features into one batch (errors if their shapes differ).
pub fn stack(items: &[ScenarioFeatures], cfg: &FeatureConfig) -> Result<FeatureBatch> {
    let _ = (items, cfg);
    todo!("batching")
}
