//! Agent-centric features as `MODEL.md` defines them, in plain arrays (no deep-learning
//! framework), so the model, the baselines and the checks share one implementation.
//!
//! Frame: origin at the target's last observed position, x-axis along its heading. All arrays
//! are row-major `f32` with the shape given in each field's doc.

use std::sync::Arc;

use rayon::prelude::*;

use crate::error::{DataError, Result};
use crate::geometry;
use crate::map::proposals::{
    LANE_HALF_WIDTH, STATIONARY_DISPLACEMENT, STEP_S, estimate_heading, propose_with_heading,
};
use crate::map::{LaneGraph, ProposalConfig, Proposals, VectorMap};
use crate::scenario::{ObjectState, ObjectType, Scenario, Track};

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

    /// A whole local trajectory, flat `[T, 2]` `f32` as the feature arrays hold it (a trailing
    /// odd value is ignored), to map-frame points.
    pub fn trajectory_to_global(&self, xy: &[f32]) -> Vec<[f64; 2]> {
        xy.chunks_exact(2)
            .map(|c| self.to_global([f64::from(c[0]), f64::from(c[1])]))
            .collect()
    }

    /// Map-frame points to a flat local `[T, 2]` `f32` trajectory.
    pub fn trajectory_to_local(&self, pts: &[[f64; 2]]) -> Vec<f32> {
        pts.iter()
            .flat_map(|p| {
                let q = self.to_local(*p);
                [q[0] as f32, q[1] as f32]
            })
            .collect()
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

/// Object types kept as social agents: everything that moves on its own (vehicles, buses,
/// motorcyclists, cyclists, pedestrians) plus `Unknown`, which is how Argoverse 1 labels every
/// non-focal object. Static, background, construction objects and riderless bicycles are
/// scenery, not agents.
pub fn is_social_type(t: ObjectType) -> bool {
    !matches!(
        t,
        ObjectType::Static
            | ObjectType::Background
            | ObjectType::Construction
            | ObjectType::RiderlessBicycle
    )
}

/// Finite-difference accelerations are clamped to this magnitude, m/s^2: positions are labelled
/// or tracked with centimetre noise, which a second difference over half a second amplifies to
/// accelerations no road user reaches.
pub const MAX_ROLLOUT_ACCEL: f64 = 4.0;

/// Extracts the focal agent's features from `scenario` using `graph` (built on the scenario's
/// map).
///
/// - t = 0 is the scenario's last observed step (`num_observed - 1`); the history window is the
///   `obs_len` steps ending there. Steps where a track is not observed are filled with its
///   nearest observed position in time (earlier on ties) and masked 0.
/// - Frame heading: [`estimate_heading`] over the focal's observed window with the track's
///   heading field at t = 0 as hint (motion, then lane direction, then heading field).
/// - Social agents: tracks of a [`is_social_type`] type (any category), observed at t = 0,
///   within `agent_radius` of the target, nearest first (ties by track order), at most
///   `max_agents`.
/// - Rollouts: constant acceleration from finite differences over `heading_steps`-step spans
///   (velocity only with two observed states in the window, the velocity field or rest with
///   one); acceleration clamped to [`MAX_ROLLOUT_ACCEL`]; a decelerating rollout stops where
///   its speed reaches zero instead of reversing.
/// - Relations: node `h` of lane `n` and agent `m` are related when one of the `fut_len`
///   rollout points lies within `relation_radius`; the offset is node minus the nearest rollout
///   point for related pairs and zero otherwise.
///
/// Errors (never panics): an invalid config (zero `obs_len` or `max_proposals` or `nodes`),
/// `num_observed < obs_len`, an invalid scenario (see [`Scenario::validate`]), a focal track not
/// observed at t = 0, and a focal whose heading cannot be determined (it does not move, no lane
/// within 3.8 m, no heading field).
pub fn extract(
    scenario: &Scenario,
    graph: &LaneGraph,
    cfg: &FeatureConfig,
) -> Result<ScenarioFeatures> {
    let FocalFrame {
        frame,
        history: hist_pts,
        t0,
        first,
    } = focal_frame(scenario, graph, cfg)?;
    let focal = scenario.focal();
    let s0_position = frame.origin;

    // Target history and future.
    let (history, history_mask) = window(focal, first, cfg.obs_len, &frame);
    let (future, future_mask) = if scenario.num_timesteps > scenario.num_observed {
        let mut fut = vec![0.0f32; cfg.fut_len * 2];
        let mut mask = vec![0.0f32; cfg.fut_len];
        for k in 0..cfg.fut_len {
            if let Some(s) = focal.state_at(t0 + 1 + k) {
                let q = frame.to_local(s.position);
                fut[2 * k] = q[0] as f32;
                fut[2 * k + 1] = q[1] as f32;
                mask[k] = 1.0;
            }
        }
        (Some(fut), Some(mask))
    } else {
        (None, None)
    };

    // Social agents.
    let mut social: Vec<(f64, usize)> = scenario
        .tracks
        .iter()
        .enumerate()
        .filter(|(i, t)| *i != scenario.focal_index && is_social_type(t.object_type))
        .filter_map(|(i, t)| {
            let s = t.state_at(t0).filter(|s| s.observed)?;
            let d = geometry::dist(s.position, s0_position);
            (d <= cfg.agent_radius).then_some((d, i))
        })
        .collect();
    social.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    social.truncate(cfg.max_agents);
    let (m_max, tp, tf) = (cfg.max_agents, cfg.obs_len, cfg.fut_len);
    let mut agents = vec![0.0f32; m_max * tp * 2];
    let mut agents_mask = vec![0.0f32; m_max * tp];
    let mut rollouts = vec![0.0f32; m_max * tf * 2];
    let mut rollouts_local: Vec<Vec<[f64; 2]>> = Vec::with_capacity(social.len());
    for (m, &(_, i)) in social.iter().enumerate() {
        let track = &scenario.tracks[i];
        let (h, mask) = window(track, first, tp, &frame);
        agents[m * tp * 2..(m + 1) * tp * 2].copy_from_slice(&h);
        agents_mask[m * tp..(m + 1) * tp].copy_from_slice(&mask);
        let roll: Vec<[f64; 2]> = rollout(track, t0, first, tf, cfg.heading_steps)
            .into_iter()
            .map(|p| frame.to_local(p))
            .collect();
        for (k, q) in roll.iter().enumerate() {
            rollouts[(m * tf + k) * 2] = q[0] as f32;
            rollouts[(m * tf + k) * 2 + 1] = q[1] as f32;
        }
        rollouts_local.push(roll);
    }

    // Lanes.
    let props = propose_with_heading(graph, &hist_pts, Some(frame.heading), &cfg.proposals);
    let (n_max, hn) = (cfg.proposals.max_proposals, cfg.proposals.nodes);
    let mut lanes = vec![0.0f32; n_max * hn * 2];
    let mut lanes_mask = vec![0.0f32; n_max];
    let mut relation_mask = vec![0.0f32; n_max * hn * m_max];
    let mut relation_offset = vec![0.0f32; n_max * hn * m_max * 2];
    let r2 = cfg.relation_radius * cfg.relation_radius;
    for (n, lane) in props.lanes.iter().take(n_max).enumerate() {
        lanes_mask[n] = 1.0;
        for (h, p) in lane.nodes.iter().take(hn).enumerate() {
            let q = frame.to_local(*p);
            lanes[(n * hn + h) * 2] = q[0] as f32;
            lanes[(n * hn + h) * 2 + 1] = q[1] as f32;
            for (m, roll) in rollouts_local.iter().enumerate() {
                let nearest = roll
                    .iter()
                    .map(|r| ((q[0] - r[0]).powi(2) + (q[1] - r[1]).powi(2), r))
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                if let Some((d2, r)) = nearest
                    && d2 <= r2
                {
                    let idx = (n * hn + h) * m_max + m;
                    relation_mask[idx] = 1.0;
                    relation_offset[idx * 2] = (q[0] - r[0]) as f32;
                    relation_offset[idx * 2 + 1] = (q[1] - r[1]) as f32;
                }
            }
        }
    }

    Ok(ScenarioFeatures {
        scenario_id: scenario.id.clone(),
        track_id: focal.id.clone(),
        frame,
        history,
        history_mask,
        future,
        future_mask,
        agents,
        agents_mask,
        rollouts,
        lanes,
        lanes_mask,
        lanes_virtual: props.is_virtual,
        relation_mask,
        relation_offset,
    })
}

/// The focal agent's frame and observed window, shared by [`extract`] and
/// [`propose_for_focal`].
struct FocalFrame {
    frame: AgentFrame,
    history: Vec<[f64; 2]>,
    t0: usize,
    first: usize,
}

fn focal_frame(scenario: &Scenario, graph: &LaneGraph, cfg: &FeatureConfig) -> Result<FocalFrame> {
    check_config(cfg)?;
    scenario.validate()?;
    let ctx = scenario.id.as_str();
    if scenario.num_observed < cfg.obs_len {
        return Err(DataError::invalid(
            ctx,
            format!(
                "{} observed steps, but the features need obs_len = {}",
                scenario.num_observed, cfg.obs_len
            ),
        ));
    }
    let t0 = scenario.num_observed - 1;
    let first = t0 + 1 - cfg.obs_len;
    let focal = scenario.focal();
    let Some(s0) = focal.state_at(t0).filter(|s| s.observed) else {
        return Err(DataError::invalid(
            ctx,
            format!(
                "focal track {} is not observed at the last observed step {t0}",
                focal.id
            ),
        ));
    };
    let hist_pts: Vec<[f64; 2]> = observed_in(focal, first, t0).map(|s| s.position).collect();
    let Some((heading, _)) = estimate_heading(graph, &hist_pts, cfg.heading_steps, s0.heading)
    else {
        return Err(DataError::invalid(
            ctx,
            format!(
                "focal track {}: cannot determine its heading ({} observed step(s), moved less \
                 than {STATIONARY_DISPLACEMENT} m, no lane within {} m, no heading field)",
                focal.id,
                hist_pts.len(),
                2.0 * LANE_HALF_WIDTH
            ),
        ));
    };
    Ok(FocalFrame {
        frame: AgentFrame {
            origin: s0.position,
            heading,
        },
        history: hist_pts,
        t0,
        first,
    })
}

/// The focal agent's lane proposals exactly as [`extract`] computes them (same window, same
/// heading), map frame; same errors as [`extract`].
pub fn propose_for_focal(
    scenario: &Scenario,
    graph: &LaneGraph,
    cfg: &FeatureConfig,
) -> Result<Proposals> {
    let f = focal_frame(scenario, graph, cfg)?;
    Ok(propose_with_heading(
        graph,
        &f.history,
        Some(f.frame.heading),
        &cfg.proposals,
    ))
}

/// The focal agent's position at the scenario's last step, when that step is in the future and
/// the focal is seen then: the target of [`crate::map::proposals::proposal_recall`].
pub fn focal_final_position(scenario: &Scenario) -> Option<[f64; 2]> {
    let last = scenario.num_timesteps.checked_sub(1)?;
    if last < scenario.num_observed {
        return None;
    }
    scenario
        .tracks
        .get(scenario.focal_index)?
        .state_at(last)
        .map(|s| s.position)
}

/// [`extract`] for many scenarios in parallel (rayon), results in input order. Scenarios that
/// share a map (`Arc` identity, as AV1 city maps do) share one [`LaneGraph`].
pub fn extract_many(scenarios: &[Scenario], cfg: &FeatureConfig) -> Vec<Result<ScenarioFeatures>> {
    let mut maps: Vec<&Arc<VectorMap>> = Vec::new();
    let slot: Vec<usize> = scenarios
        .iter()
        .map(|s| match maps.iter().position(|m| Arc::ptr_eq(m, &s.map)) {
            Some(k) => k,
            None => {
                maps.push(&s.map);
                maps.len() - 1
            }
        })
        .collect();
    let graphs: Vec<LaneGraph> = maps
        .par_iter()
        .map(|m| LaneGraph::new(Arc::clone(m)))
        .collect();
    scenarios
        .par_iter()
        .zip(slot.par_iter())
        .map(|(s, &k)| extract(s, &graphs[k], cfg))
        .collect()
}

fn check_config(cfg: &FeatureConfig) -> Result<()> {
    let bad = |what: &str| Err(DataError::invalid("feature config", what.to_string()));
    if cfg.obs_len == 0 {
        return bad("obs_len must be at least 1");
    }
    if cfg.proposals.max_proposals == 0 || cfg.proposals.nodes == 0 {
        return bad("proposals.max_proposals and proposals.nodes must be at least 1");
    }
    let finite = [
        cfg.agent_radius,
        cfg.relation_radius,
        cfg.proposals.node_spacing,
        cfg.proposals.start_behind,
        cfg.proposals.max_seed_distance,
        cfg.proposals.horizon_s,
    ];
    if finite.iter().any(|v| !v.is_finite() || *v < 0.0) {
        return bad(
            "radii, spacing, start_behind, max_seed_distance and horizon_s must be finite and >= 0",
        );
    }
    Ok(())
}

/// Observed states of `track` with `first <= timestep <= last`.
fn observed_in(track: &Track, first: usize, last: usize) -> impl Iterator<Item = &ObjectState> {
    let lo = track.states.partition_point(|s| s.timestep < first);
    track.states[lo..]
        .iter()
        .take_while(move |s| s.timestep <= last)
        .filter(|s| s.observed)
}

/// Local positions `[len, 2]` and mask `[len]` of `track`'s observed states at timesteps
/// `first..first + len`; gaps take the nearest observed position in time (earlier on ties) with
/// mask 0; all zeros when the track has no observed state in the window.
fn window(track: &Track, first: usize, len: usize, frame: &AgentFrame) -> (Vec<f32>, Vec<f32>) {
    let obs: Vec<&ObjectState> = observed_in(track, first, first + len - 1).collect();
    let mut pos = vec![0.0f32; len * 2];
    let mut mask = vec![0.0f32; len];
    if obs.is_empty() {
        return (pos, mask);
    }
    for k in 0..len {
        let ts = first + k;
        let j = obs.partition_point(|s| s.timestep < ts);
        let s = if j < obs.len() && obs[j].timestep == ts {
            mask[k] = 1.0;
            obs[j]
        } else if j == 0 {
            obs[0]
        } else if j == obs.len() || ts - obs[j - 1].timestep <= obs[j].timestep - ts {
            obs[j - 1]
        } else {
            obs[j]
        };
        let q = frame.to_local(s.position);
        pos[2 * k] = q[0] as f32;
        pos[2 * k + 1] = q[1] as f32;
    }
    (pos, mask)
}

/// Constant-acceleration rollout of `track` for `steps` steps after `t0` (map frame), from its
/// observed states in `first..=t0` (the state at `t0` must exist; callers check).
fn rollout(track: &Track, t0: usize, first: usize, steps: usize, span: usize) -> Vec<[f64; 2]> {
    let span = span.max(1);
    let obs: Vec<&ObjectState> = observed_in(track, first, t0).collect();
    let Some(&s0) = obs.last() else {
        return Vec::new();
    };
    let p0 = s0.position;
    let before = &obs[..obs.len() - 1];
    // Latest state at least `span` steps before `at`, else the earliest one before it.
    let pick = |states: &[&ObjectState], at: usize| -> Option<ObjectState> {
        let earlier: Vec<&&ObjectState> = states.iter().filter(|s| s.timestep < at).collect();
        earlier
            .iter()
            .rev()
            .find(|s| s.timestep + span <= at)
            .or(earlier.first())
            .map(|s| ***s)
    };
    let diff = |a: [f64; 2], b: [f64; 2], dt: f64| [(a[0] - b[0]) / dt, (a[1] - b[1]) / dt];
    let (v0, acc) = match pick(before, s0.timestep) {
        None => (s0.velocity.unwrap_or([0.0, 0.0]), [0.0, 0.0]),
        Some(s1) => {
            let dt1 = (s0.timestep - s1.timestep) as f64 * STEP_S;
            let v_now = diff(p0, s1.position, dt1);
            let acc = match pick(before, s1.timestep) {
                None => [0.0, 0.0],
                Some(s2) => {
                    let dt2 = (s1.timestep - s2.timestep) as f64 * STEP_S;
                    let v_prev = diff(s1.position, s2.position, dt2);
                    let mut a = diff(v_now, v_prev, 0.5 * (dt1 + dt2));
                    let norm = (a[0] * a[0] + a[1] * a[1]).sqrt();
                    if norm > MAX_ROLLOUT_ACCEL {
                        a = [
                            a[0] * MAX_ROLLOUT_ACCEL / norm,
                            a[1] * MAX_ROLLOUT_ACCEL / norm,
                        ];
                    }
                    a
                }
            };
            // v_now is the mean velocity over the last span, i.e. at its midpoint.
            let v0 = [v_now[0] + acc[0] * 0.5 * dt1, v_now[1] + acc[1] * 0.5 * dt1];
            (v0, acc)
        }
    };
    let along = v0[0] * acc[0] + v0[1] * acc[1];
    let v2 = v0[0] * v0[0] + v0[1] * v0[1];
    let t_stop = if along < 0.0 {
        -v2 / along
    } else {
        f64::INFINITY
    };
    (1..=steps)
        .map(|j| {
            let t = (j as f64 * STEP_S).min(t_stop);
            [
                p0[0] + v0[0] * t + 0.5 * acc[0] * t * t,
                p0[1] + v0[1] * t + 0.5 * acc[1] * t * t,
            ]
        })
        .collect()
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::graph::tests::{lane, map};
    use crate::scenario::{SourceFormat, TrackCategory};

    const TOL: f32 = 1e-4;

    /// A track with one state per timestep in `steps`, `pos(t)` giving the position.
    fn track(
        id: &str,
        object_type: ObjectType,
        steps: impl IntoIterator<Item = usize>,
        num_observed: usize,
        pos: impl Fn(usize) -> [f64; 2],
    ) -> Track {
        Track {
            id: id.into(),
            object_type,
            category: TrackCategory::Scored,
            states: steps
                .into_iter()
                .map(|t| ObjectState {
                    timestep: t,
                    observed: t < num_observed,
                    position: pos(t),
                    heading: Some(0.0),
                    velocity: None,
                })
                .collect(),
        }
    }

    fn scenario(
        tracks: Vec<Track>,
        num_observed: usize,
        num_timesteps: usize,
        m: Arc<VectorMap>,
    ) -> Scenario {
        Scenario {
            id: "s".into(),
            city: "test".into(),
            tracks,
            focal_index: 0,
            num_observed,
            num_timesteps,
            start_timestamp_ns: 0.0,
            end_timestamp_ns: 0.0,
            map_id: None,
            slice_id: None,
            source: SourceFormat::Memory,
            map: m,
        }
    }

    /// Focal drives +x at 10 m/s (1 m per step) on a straight +x lane, at x = t - 19, so it is at
    /// the origin at t = 19. A social car 5 m ahead accelerates at 2 m/s^2; a pedestrian stands
    /// 20 m left; a static object and a car 80 m away are ignored.
    fn straight_scene() -> Scenario {
        let m = map(vec![lane(
            1,
            vec![[-200.0, 0.0], [200.0, 0.0]],
            vec![],
            vec![],
        )]);
        // x(t0) = 5, v(t0) = 10 m/s, a = 2 m/s^2.
        let car = |t: usize| {
            let d = t as f64 * 0.1 - 1.9;
            [5.0 + 10.0 * d + d * d, 0.0]
        };
        scenario(
            vec![
                track("focal", ObjectType::Vehicle, 0..50, 20, |t| {
                    [t as f64 - 19.0, 0.0]
                }),
                track("ped", ObjectType::Pedestrian, 10..20, 20, |_| [0.0, 20.0]),
                track("car", ObjectType::Vehicle, 0..50, 20, car),
                track("cone", ObjectType::Static, 0..50, 20, |_| [1.0, 1.0]),
                track("far", ObjectType::Vehicle, 0..50, 20, |_| [80.0, 0.0]),
            ],
            20,
            50,
            m,
        )
    }

    fn row(v: &[f32], i: usize) -> [f32; 2] {
        [v[2 * i], v[2 * i + 1]]
    }

    #[test]
    fn straight_driving_on_a_straight_lane() {
        let sc = straight_scene();
        let cfg = FeatureConfig::default();
        let g = LaneGraph::new(Arc::clone(&sc.map));
        let f = extract(&sc, &g, &cfg).unwrap();
        assert_eq!(f.frame.origin, [0.0, 0.0]);
        assert!(f.frame.heading.abs() < 1e-12);
        // History on the x-axis, 1 m apart, ending at the origin.
        for k in 0..20 {
            let p = row(&f.history, k);
            assert!(
                (p[0] - (k as f32 - 19.0)).abs() < TOL && p[1].abs() < TOL,
                "{k}: {p:?}"
            );
        }
        assert!(f.history_mask.iter().all(|&m| m == 1.0));
        let fut = f.future.as_ref().unwrap();
        assert!((row(fut, 0)[0] - 1.0).abs() < TOL && (row(fut, 29)[0] - 30.0).abs() < TOL);
        assert!(f.future_mask.as_ref().unwrap().iter().all(|&m| m == 1.0));
        // Social agents: car (5 m) then pedestrian (20 m); cone and far car excluded.
        assert_eq!(&f.agents_mask[..20], &[1.0; 20]);
        assert_eq!(
            &f.agents_mask[20..30],
            &[0.0; 10],
            "pedestrian appears at t = 10"
        );
        assert_eq!(&f.agents_mask[30..40], &[1.0; 10]);
        assert!(f.agents_mask[40..].iter().all(|&m| m == 0.0));
        assert!((row(&f.agents, 19)[0] - 5.0).abs() < TOL);
        // Pedestrian's missing early steps take its first observed position.
        assert_eq!(row(&f.agents, 20), [0.0, 20.0]);
        // Car rollout: constant acceleration 2 m/s^2 from v(t0) = 10 m/s, exact for a parabola.
        let v0 = 10.0;
        for k in [0usize, 9, 29] {
            let t = (k + 1) as f64 * 0.1;
            let want = 5.0 + v0 * t + 0.5 * 2.0 * t * t;
            let got = row(&f.rollouts, k)[0];
            assert!((f64::from(got) - want).abs() < 1e-3, "{k}: {got} vs {want}");
        }
        // Pedestrian stands: rollout stays put.
        assert_eq!(row(&f.rollouts, 30), [0.0, 20.0]);
        // One lane along x from 10 m behind, 2 m spacing; the rest masked.
        assert_eq!(f.lanes_mask, vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert!(!f.lanes_virtual);
        for h in 0..50 {
            let p = row(&f.lanes, h);
            assert!((p[0] - (-10.0 + 2.0 * h as f32)).abs() < TOL && p[1].abs() < TOL);
        }
        // Relations: node at x = -10 is > 7.5 m from the car's rollout (starts at x > 6.3);
        // node at x = 10 is on it; the pedestrian (20 m left) is never related.
        let rel = |h: usize, m: usize| f.relation_mask[h * 16 + m];
        assert_eq!(rel(0, 0), 0.0);
        assert_eq!(rel(10, 0), 1.0);
        assert!((0..50).all(|h| rel(h, 1) == 0.0));
        let off = [
            f.relation_offset[(10 * 16) * 2],
            f.relation_offset[(10 * 16) * 2 + 1],
        ];
        assert!(off[0].abs() < 1.0 && off[1].abs() < TOL, "{off:?}");
        // Inverse transform.
        let g2 = f.frame.trajectory_to_global(fut);
        assert_eq!(g2.len(), 30);
        assert!((g2[29][0] - 30.0).abs() < 1e-4);
        assert_eq!(f.frame.trajectory_to_local(&g2).len(), 60);
    }

    #[test]
    fn rotated_frame_and_short_history_padding() {
        // Focal drives +y, only observed from t = 15 (5 steps of 20), no map at all.
        let sc = scenario(
            vec![track("focal", ObjectType::Vehicle, 15..50, 20, |t| {
                [3.0, t as f64]
            })],
            20,
            50,
            Arc::new(VectorMap::default()),
        );
        let cfg = FeatureConfig::default();
        let f = extract(&sc, &LaneGraph::new(Arc::clone(&sc.map)), &cfg).unwrap();
        assert!((f.frame.heading - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(f.frame.origin, [3.0, 19.0]);
        assert_eq!(&f.history_mask[..15], &[0.0; 15]);
        assert_eq!(&f.history_mask[15..], &[1.0; 5]);
        // Padded with the earliest valid (4 m behind), then along local x.
        assert!((row(&f.history, 0)[0] + 4.0).abs() < TOL);
        assert!((row(&f.history, 16)[0] + 3.0).abs() < TOL && row(&f.history, 16)[1].abs() < TOL);
        assert!(f.lanes_virtual);
        assert_eq!(f.lanes_mask, vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert!((row(&f.lanes, 0)[0] + 10.0).abs() < TOL && row(&f.lanes, 0)[1].abs() < TOL);
        assert!(f.agents_mask.iter().all(|&m| m == 0.0));
    }

    #[test]
    fn test_split_scenario_has_no_future_and_stacks_with_zeros() {
        let mut sc = straight_scene();
        for t in &mut sc.tracks {
            t.states.retain(|s| s.timestep < 20);
        }
        sc.num_timesteps = 20;
        let cfg = FeatureConfig::default();
        let g = LaneGraph::new(Arc::clone(&sc.map));
        let f = extract(&sc, &g, &cfg).unwrap();
        assert!(f.future.is_none() && f.future_mask.is_none());
        let full = extract(&straight_scene(), &g, &cfg).unwrap();
        let b = stack(&[full.clone(), f.clone()], &cfg).unwrap();
        assert_eq!(b.batch_size, 2);
        assert_eq!(b.future.len(), 2 * 30 * 2);
        assert!(b.future_mask[30..].iter().all(|&m| m == 0.0));
        assert_eq!(&b.lanes[..600], &full.lanes[..]);
        assert_eq!(b.relation_offset.len(), 2 * 6 * 50 * 16 * 2);
        let mut bad = f;
        bad.lanes.pop();
        let err = stack(&[full, bad], &cfg).unwrap_err().to_string();
        assert!(err.contains("lanes"), "{err}");
        assert_eq!(stack(&[], &cfg).unwrap().batch_size, 0);
    }

    #[test]
    fn extract_many_matches_extract_in_order() {
        let a = straight_scene();
        let mut b = straight_scene();
        b.id = "b".into();
        b.tracks.swap(0, 2);
        b.focal_index = 2;
        let cfg = FeatureConfig::default();
        let many = extract_many(&[a.clone(), b.clone()], &cfg);
        let g = LaneGraph::new(Arc::clone(&a.map));
        assert_eq!(many[0].as_ref().unwrap(), &extract(&a, &g, &cfg).unwrap());
        assert_eq!(many[1].as_ref().unwrap().scenario_id, "b");
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let cfg = FeatureConfig::default();
        let sc = straight_scene();
        let g = LaneGraph::new(Arc::clone(&sc.map));
        // Fewer observed steps than obs_len.
        let mut short = sc.clone();
        short.num_observed = 10;
        let e = extract(&short, &g, &cfg).unwrap_err().to_string();
        assert!(e.contains("obs_len = 20"), "{e}");
        // Focal not observed at t0.
        let mut gap = sc.clone();
        gap.tracks[0].states.retain(|s| s.timestep != 19);
        let e = extract(&gap, &g, &cfg).unwrap_err().to_string();
        assert!(
            e.contains("not observed at the last observed step 19"),
            "{e}"
        );
        // Focal with a single observed step, no map and no heading field: no heading.
        let mut one = scenario(
            vec![track("focal", ObjectType::Vehicle, [19], 20, |_| {
                [0.0, 0.0]
            })],
            20,
            20,
            Arc::new(VectorMap::default()),
        );
        one.tracks[0].states[0].heading = None;
        let e = extract(&one, &LaneGraph::new(Arc::clone(&one.map)), &cfg)
            .unwrap_err()
            .to_string();
        assert!(e.contains("cannot determine its heading"), "{e}");
        // ... with a heading field it works (padded history, virtual lane along it).
        one.tracks[0].states[0].heading = Some(1.0);
        let f = extract(&one, &LaneGraph::new(Arc::clone(&one.map)), &cfg).unwrap();
        assert_eq!(f.frame.heading, 1.0);
        assert_eq!(f.history_mask.iter().sum::<f32>(), 1.0);
        // Invalid focal index and invalid config.
        let mut idx = sc.clone();
        idx.focal_index = 99;
        assert!(extract(&idx, &g, &cfg).is_err());
        let zero = FeatureConfig {
            obs_len: 0,
            ..FeatureConfig::default()
        };
        assert!(
            extract(&sc, &g, &zero)
                .unwrap_err()
                .to_string()
                .contains("obs_len")
        );
        // Non-finite position.
        let mut nan = sc;
        nan.tracks[2].states[3].position[0] = f64::NAN;
        assert!(
            extract(&nan, &g, &cfg)
                .unwrap_err()
                .to_string()
                .contains("non-finite")
        );
    }
}
