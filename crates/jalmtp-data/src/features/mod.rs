//! Agent-centric features as `docs/SPEC.md#frame-and-inputs` defines them, in plain arrays (no
//! deep-learning framework), so the model, the baselines and the checks share one implementation.
//!
//! Frame: origin at the focal agent's last observed position, x-axis along its heading. All arrays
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

pub mod actor_map;
mod batch;

pub use actor_map::{
    ActorMapBatch, ActorMapConfig, ActorMapFeatures, ActorMapSettings, ActorMapSizes, LaneNodes,
    extract_actor_map, stack_actor_maps,
};
pub use batch::{FeatureBatch, stack};

/// Sizes of the feature tensors.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FeatureConfig {
    /// Observed steps `T_p`.
    pub obs_len: usize,
    /// Predicted steps `T_f`.
    pub fut_len: usize,
    /// Social agents kept `M`.
    pub max_agents: usize,
    /// Social agents must be within this distance of the focal agent at t = 0, metres.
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
            heading_steps: crate::time::HEADING_STEPS,
            proposals: ProposalConfig::default(),
        }
    }
}

/// The sizes of the feature tensors a network reads (`T_p`, `T_f`, `M`, `N`, `H`) and the
/// S2L relation radius: a network's config is their one source, and [`FeatureConfig::new`]
/// lays them over the [`FeatureSettings`] (the proposals' horizon follows from `fut_len`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureSizes {
    /// Observed steps `T_p`.
    pub obs_len: usize,
    /// Predicted steps `T_f`.
    pub fut_len: usize,
    /// Social agents kept `M`.
    pub max_agents: usize,
    /// Lane proposals `N`.
    pub max_lanes: usize,
    /// Nodes per proposal `H`.
    pub lane_nodes: usize,
    /// S2L relation radius, metres.
    pub relation_radius: f64,
}

/// What a run config's `features` section holds: the feature extraction's own choices, none
/// of them a size of the network (those are [`FeatureSizes`], taken from the model). Every
/// field may be left out.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeatureSettings {
    /// Social agents must be within this distance of the focal agent at t = 0, metres.
    pub agent_radius: f64,
    /// Observed displacements averaged for the heading.
    pub heading_steps: usize,
    /// The lane proposal search's own settings.
    pub proposals: ProposalSettings,
}

/// The proposal search's settings that are not sizes or the horizon (see [`ProposalConfig`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ProposalSettings {
    /// Spacing of resampled nodes, metres.
    pub node_spacing: f64,
    /// Resampled proposals start this far behind the agent's projection, metres.
    pub start_behind: f64,
    /// Seed search box doubles up to this half-size, metres.
    pub max_seed_distance: f64,
}

impl Default for FeatureSettings {
    fn default() -> Self {
        FeatureConfig::default().settings()
    }
}

impl Default for ProposalSettings {
    fn default() -> Self {
        FeatureConfig::default().settings().proposals
    }
}

impl FeatureConfig {
    /// The features of a network of `sizes` with `settings`; the proposals cover the
    /// future's horizon (`fut_len` steps at 10 Hz).
    pub fn new(sizes: &FeatureSizes, settings: &FeatureSettings) -> Self {
        let p = &settings.proposals;
        FeatureConfig {
            obs_len: sizes.obs_len,
            fut_len: sizes.fut_len,
            max_agents: sizes.max_agents,
            agent_radius: settings.agent_radius,
            relation_radius: sizes.relation_radius,
            heading_steps: settings.heading_steps,
            proposals: ProposalConfig {
                max_proposals: sizes.max_lanes,
                nodes: sizes.lane_nodes,
                node_spacing: p.node_spacing,
                start_behind: p.start_behind,
                max_seed_distance: p.max_seed_distance,
                horizon_s: crate::time::seconds(sizes.fut_len),
            },
        }
    }

    /// The sizes in this config.
    pub fn sizes(&self) -> FeatureSizes {
        FeatureSizes {
            obs_len: self.obs_len,
            fut_len: self.fut_len,
            max_agents: self.max_agents,
            max_lanes: self.proposals.max_proposals,
            lane_nodes: self.proposals.nodes,
            relation_radius: self.relation_radius,
        }
    }

    /// The settings in this config (everything but the sizes and the horizon).
    pub fn settings(&self) -> FeatureSettings {
        let p = &self.proposals;
        FeatureSettings {
            agent_radius: self.agent_radius,
            heading_steps: self.heading_steps,
            proposals: ProposalSettings {
                node_spacing: p.node_spacing,
                start_behind: p.start_behind,
                max_seed_distance: p.max_seed_distance,
            },
        }
    }
}

/// Rigid transform between the map frame and an agent-centric frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AgentFrame {
    /// Origin in the map frame (the focal agent's last observed position), metres.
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
    /// True when the only proposal is virtual (no lane near the focal agent).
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
///   within `agent_radius` of the focal agent, nearest first (ties by track order), at most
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

#[cfg(test)]
pub(crate) mod tests;
