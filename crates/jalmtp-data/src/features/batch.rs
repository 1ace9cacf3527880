//! Stacking per-scenario features into one batch along a leading axis `B`.

use super::{AgentFrame, FeatureConfig, ScenarioFeatures};
use crate::error::{DataError, Result};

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
    let (tp, tf, m, n, h) = (
        cfg.obs_len,
        cfg.fut_len,
        cfg.max_agents,
        cfg.proposals.max_proposals,
        cfg.proposals.nodes,
    );
    let b = items.len();
    let mut out = FeatureBatch {
        batch_size: b,
        scenario_ids: Vec::with_capacity(b),
        track_ids: Vec::with_capacity(b),
        frames: Vec::with_capacity(b),
        history: Vec::with_capacity(b * tp * 2),
        history_mask: Vec::with_capacity(b * tp),
        future: Vec::with_capacity(b * tf * 2),
        future_mask: Vec::with_capacity(b * tf),
        agents: Vec::with_capacity(b * m * tp * 2),
        agents_mask: Vec::with_capacity(b * m * tp),
        rollouts: Vec::with_capacity(b * m * tf * 2),
        lanes: Vec::with_capacity(b * n * h * 2),
        lanes_mask: Vec::with_capacity(b * n),
        relation_mask: Vec::with_capacity(b * n * h * m),
        relation_offset: Vec::with_capacity(b * n * h * m * 2),
    };
    for it in items {
        let check = |field: &str, got: usize, want: usize| -> Result<()> {
            if got == want {
                Ok(())
            } else {
                Err(DataError::invalid(
                    &it.scenario_id,
                    format!("features field `{field}` has {got} values, the config needs {want}"),
                ))
            }
        };
        check("history", it.history.len(), tp * 2)?;
        check("history_mask", it.history_mask.len(), tp)?;
        if let Some(f) = &it.future {
            check("future", f.len(), tf * 2)?;
        }
        if let Some(f) = &it.future_mask {
            check("future_mask", f.len(), tf)?;
        }
        check("agents", it.agents.len(), m * tp * 2)?;
        check("agents_mask", it.agents_mask.len(), m * tp)?;
        check("rollouts", it.rollouts.len(), m * tf * 2)?;
        check("lanes", it.lanes.len(), n * h * 2)?;
        check("lanes_mask", it.lanes_mask.len(), n)?;
        check("relation_mask", it.relation_mask.len(), n * h * m)?;
        check("relation_offset", it.relation_offset.len(), n * h * m * 2)?;
        out.scenario_ids.push(it.scenario_id.clone());
        out.track_ids.push(it.track_id.clone());
        out.frames.push(it.frame);
        out.history.extend_from_slice(&it.history);
        out.history_mask.extend_from_slice(&it.history_mask);
        match (&it.future, &it.future_mask) {
            (Some(f), Some(fm)) => {
                out.future.extend_from_slice(f);
                out.future_mask.extend_from_slice(fm);
            }
            _ => {
                out.future.extend(std::iter::repeat_n(0.0, tf * 2));
                out.future_mask.extend(std::iter::repeat_n(0.0, tf));
            }
        }
        out.agents.extend_from_slice(&it.agents);
        out.agents_mask.extend_from_slice(&it.agents_mask);
        out.rollouts.extend_from_slice(&it.rollouts);
        out.lanes.extend_from_slice(&it.lanes);
        out.lanes_mask.extend_from_slice(&it.lanes_mask);
        out.relation_mask.extend_from_slice(&it.relation_mask);
        out.relation_offset.extend_from_slice(&it.relation_offset);
    }
    Ok(out)
}
