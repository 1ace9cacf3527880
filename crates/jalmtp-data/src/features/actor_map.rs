//! LaneGCN's inputs (Liang et al., ECCV 2020): every actor of the scene with its history and
//! future, and the lane-node graph of the whole local map, in the focal agent's frame (the same
//! [`AgentFrame`] as [`super::extract`]). Plain arrays; the model crate turns them into tensors.
//!
//! - Actors: the focal agent first, then every track of a [`super::is_social_type`] type that is
//!   observed at t = 0 and lies in the box `|x|, |y| <= actor_range` (agent frame), nearest
//!   first, at most `max_actors` in all. Per observed step the displacement from the step
//!   before and a validity flag `(dx, dy, 1)`, over the contiguous observed run that ends at
//!   t = 0 (the first step of the run is `(0, 0, 1)`, steps before it are zero), as LaneGCN's
//!   `ActorNet` reads them. Futures where the scenario has them, for every actor: LaneGCN's loss
//!   reads all of them.
//! - Lane nodes: every lane whose centerline's bounding box (agent frame) overlaps the box
//!   `|x|, |y| <= map_range` is kept whole; each centerline segment is one node, at its midpoint,
//!   with the segment vector as its feature and `(left turn, right turn, traffic control,
//!   intersection)` flags (Argoverse 1 carries all four; Argoverse 2 only the last, the others
//!   are 0). More than `max_nodes` nodes keep the lanes nearest the agent.
//! - Relations: successor (node `i -> i + 1` in a lane, a lane's last node -> its successors'
//!   first nodes) and predecessor (the reverse) at dilations `1, 2, 4, ... 2^(num_scales - 1)`
//!   hops (the nonzeros of the adjacency matrix's powers); left / right: each node to the
//!   nearest node, within `cross_dist`, of the left (right) neighbour lane or of that lane's
//!   predecessors and successors, when their directions differ by less than 45 degrees.
//!
//! An edge `[u, v]` means "node `u` receives from node `v`" (LaneGCN's `index_add_(0, u,
//! W feat[v])`).

use std::collections::BTreeSet;

use crate::error::{DataError, Result};
use crate::geometry;
use crate::map::{LaneGraph, TurnDirection};
use crate::scenario::{ObjectState, Scenario, Track};

use super::{AgentFrame, FeatureConfig};

/// Sizes and radii of the actor and lane-node inputs (LaneGCN's defaults): what the extraction
/// reads, [`ActorMapConfig::new`] of the network's [`ActorMapSizes`] and a run's
/// [`ActorMapSettings`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActorMapConfig {
    /// Observed steps `T_p`.
    pub obs_len: usize,
    /// Predicted steps `T_f`.
    pub fut_len: usize,
    /// Observed displacements averaged for the frame's heading (as [`FeatureConfig`]).
    pub heading_steps: usize,
    /// Actors are kept when their position at t = 0 lies within this half-size of a square box
    /// around the focal agent (agent frame), metres (LaneGCN's `pred_range`: 100).
    pub actor_range: f64,
    /// Most actors per scenario, the focal agent included.
    pub max_actors: usize,
    /// Lanes are kept when their centerline's bounding box overlaps the square box of this
    /// half-size around the focal agent (agent frame), metres (LaneGCN: 100).
    pub map_range: f64,
    /// Most lane nodes per scenario (whole lanes, nearest first, beyond it are dropped).
    pub max_nodes: usize,
    /// Left / right relations reach at most this far, metres (LaneGCN's `cross_dist`: 6).
    pub cross_dist: f64,
    /// Dilations of the predecessor / successor relations: 1, 2, 4, ... hops, this many.
    pub num_scales: usize,
}

impl Default for ActorMapConfig {
    fn default() -> Self {
        ActorMapConfig {
            obs_len: 20,
            fut_len: 30,
            heading_steps: crate::time::HEADING_STEPS,
            actor_range: 100.0,
            max_actors: 128,
            map_range: 100.0,
            max_nodes: 4096,
            cross_dist: 6.0,
            num_scales: 6,
        }
    }
}

/// The sizes of LaneGCN's inputs that its network fixes: the lengths `T_p`, `T_f` and the
/// dilations of the predecessor / successor relations. The network's config is their one
/// source, and [`ActorMapConfig::new`] lays them over the [`ActorMapSettings`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ActorMapSizes {
    /// Observed steps `T_p`.
    pub obs_len: usize,
    /// Predicted steps `T_f`.
    pub fut_len: usize,
    /// Dilations of the predecessor / successor relations: 1, 2, 4, ... hops, this many.
    pub num_scales: usize,
}

/// What a LaneGCN run config's `features` section holds: the extraction's own choices, none
/// of them a size the network fixes (those are [`ActorMapSizes`], taken from the model). Every
/// field may be left out.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActorMapSettings {
    /// Observed displacements averaged for the frame's heading (as [`FeatureConfig`]).
    pub heading_steps: usize,
    /// Actors are kept when their position at t = 0 lies within this half-size of a square box
    /// around the focal agent (agent frame), metres (LaneGCN's `pred_range`: 100).
    pub actor_range: f64,
    /// Most actors per scenario, the focal agent included.
    pub max_actors: usize,
    /// Lanes are kept when their centerline's bounding box overlaps the square box of this
    /// half-size around the focal agent (agent frame), metres (LaneGCN: 100).
    pub map_range: f64,
    /// Most lane nodes per scenario (whole lanes, nearest first, beyond it are dropped).
    pub max_nodes: usize,
    /// Left / right relations reach at most this far, metres (LaneGCN's `cross_dist`: 6).
    pub cross_dist: f64,
}

impl Default for ActorMapSettings {
    fn default() -> Self {
        ActorMapConfig::default().settings()
    }
}

/// Most actors, lane nodes and scales a config may ask for (bounds on what one scenario can
/// allocate, whatever the map).
pub const MAX_ACTORS: usize = 4096;
/// See [`MAX_ACTORS`].
pub const MAX_NODES: usize = 65_536;
/// See [`MAX_ACTORS`]: 2^15 hops is beyond any local map.
pub const MAX_SCALES: usize = 16;
/// Most edges one relation of one scenario may hold; a denser map is an error naming the
/// scenario rather than an allocation of gigabytes.
pub const MAX_EDGES_PER_RELATION: usize = 4_000_000;

/// Smallest angle between two lane directions for a left / right relation: 45 degrees.
const CROSS_ANGLE: f64 = 0.25 * std::f64::consts::PI;

impl ActorMapConfig {
    /// The inputs of a network of `sizes` with `settings`.
    pub fn new(sizes: &ActorMapSizes, settings: &ActorMapSettings) -> Self {
        ActorMapConfig {
            obs_len: sizes.obs_len,
            fut_len: sizes.fut_len,
            heading_steps: settings.heading_steps,
            actor_range: settings.actor_range,
            max_actors: settings.max_actors,
            map_range: settings.map_range,
            max_nodes: settings.max_nodes,
            cross_dist: settings.cross_dist,
            num_scales: sizes.num_scales,
        }
    }

    /// The sizes in this config.
    pub fn sizes(&self) -> ActorMapSizes {
        ActorMapSizes {
            obs_len: self.obs_len,
            fut_len: self.fut_len,
            num_scales: self.num_scales,
        }
    }

    /// The settings in this config (everything but the sizes).
    pub fn settings(&self) -> ActorMapSettings {
        ActorMapSettings {
            heading_steps: self.heading_steps,
            actor_range: self.actor_range,
            max_actors: self.max_actors,
            map_range: self.map_range,
            max_nodes: self.max_nodes,
            cross_dist: self.cross_dist,
        }
    }

    /// Checks the values (sizes >= 1 and within bounds, radii finite and >= 0).
    pub fn validate(&self) -> Result<()> {
        let bad = |what: String| Err(DataError::invalid("actor-map config", what));
        if self.obs_len == 0 || self.fut_len == 0 {
            return bad("obs_len and fut_len must be at least 1".into());
        }
        if self.obs_len > crate::limits::MAX_TIMESTEPS
            || self.fut_len > crate::limits::MAX_TIMESTEPS
        {
            return bad(format!(
                "obs_len and fut_len must be at most {}",
                crate::limits::MAX_TIMESTEPS
            ));
        }
        if !(1..=MAX_ACTORS).contains(&self.max_actors) {
            return bad(format!(
                "max_actors must be in 1..={MAX_ACTORS}, got {}",
                self.max_actors
            ));
        }
        if !(1..=MAX_NODES).contains(&self.max_nodes) {
            return bad(format!(
                "max_nodes must be in 1..={MAX_NODES}, got {}",
                self.max_nodes
            ));
        }
        if !(1..=MAX_SCALES).contains(&self.num_scales) {
            return bad(format!(
                "num_scales must be in 1..={MAX_SCALES}, got {}",
                self.num_scales
            ));
        }
        for (name, v) in [
            ("actor_range", self.actor_range),
            ("map_range", self.map_range),
            ("cross_dist", self.cross_dist),
        ] {
            if !(v.is_finite() && (0.0..=crate::limits::MAX_COORD).contains(&v)) {
                return bad(format!("{name} must be finite and in [0, 1e7], got {v}"));
            }
        }
        Ok(())
    }

    /// The frame settings as a [`FeatureConfig`] (the other fields default), so the focal
    /// frame is computed exactly as [`super::extract`] computes it.
    fn frame_config(&self) -> FeatureConfig {
        FeatureConfig {
            obs_len: self.obs_len,
            fut_len: self.fut_len,
            heading_steps: self.heading_steps,
            ..FeatureConfig::default()
        }
    }
}

/// Directed node pairs `[u, v]` (u receives from v), indices into the scenario's nodes.
pub type Edges = Vec<[u32; 2]>;

/// The lane-node graph of LaneGCN's inputs: `V` nodes (centerline segments, agent frame) with
/// their relations. The edges index these nodes: one scenario's in [`ActorMapFeatures`], the
/// concatenated scenarios' in [`ActorMapBatch`].
#[derive(Debug, Clone, PartialEq)]
pub struct LaneNodes {
    /// Node positions (segment midpoints) `[V, 2]`.
    pub ctrs: Vec<f32>,
    /// Node features (segment vectors) `[V, 2]`.
    pub feats: Vec<f32>,
    /// Node flags `[V, 4]`: left turn, right turn, traffic control, intersection.
    pub meta: Vec<f32>,
    /// Predecessor relations, one edge list per dilation (`num_scales`).
    pub pre: Vec<Edges>,
    /// Successor relations, one edge list per dilation.
    pub suc: Vec<Edges>,
    /// Left-neighbour relations.
    pub left: Edges,
    /// Right-neighbour relations.
    pub right: Edges,
}

impl LaneNodes {
    /// No node, and `num_scales` empty predecessor and successor lists.
    pub fn empty(num_scales: usize) -> Self {
        LaneNodes {
            ctrs: Vec::new(),
            feats: Vec::new(),
            meta: Vec::new(),
            pre: vec![Edges::new(); num_scales],
            suc: vec![Edges::new(); num_scales],
            left: Edges::new(),
            right: Edges::new(),
        }
    }

    /// Number of nodes `V` (read from `ctrs`).
    pub fn len(&self) -> usize {
        self.ctrs.len() / 2
    }

    /// Whether there is no node (no lane in range).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every edge list: the predecessors per dilation, the successors per dilation, left,
    /// right.
    pub fn edges(&self) -> impl Iterator<Item = &Edges> {
        self.pre
            .iter()
            .chain(&self.suc)
            .chain([&self.left, &self.right])
    }

    /// `(field, got, want)` of each array against [`Self::len`] nodes and `num_scales`
    /// dilations, under the flat names (`node_ctrs`, ..., `pre`) that error messages and the
    /// parity fixture's JSON use.
    fn shapes(&self, num_scales: usize) -> [(&'static str, usize, usize); 5] {
        let v = self.len();
        [
            ("node_ctrs", self.ctrs.len(), v * 2),
            ("node_feats", self.feats.len(), v * 2),
            ("node_meta", self.meta.len(), v * 4),
            ("pre", self.pre.len(), num_scales),
            ("suc", self.suc.len(), num_scales),
        ]
    }

    /// Appends `other` (shapes already checked by [`Self::shapes`]) after these nodes, its
    /// edges shifted past them. Errors, naming scenario `id`, when an edge of `other` points
    /// past `other`'s nodes or the nodes would outgrow `u32` indices; `self` is then partly
    /// extended, so the caller drops it.
    fn append(&mut self, other: &LaneNodes, id: &str) -> Result<()> {
        let (base, v) = (self.len(), other.len());
        let shift = |edges: &Edges, into: &mut Edges, field: &str| -> Result<()> {
            for &[u, w] in edges {
                if u as usize >= v || w as usize >= v {
                    return Err(DataError::invalid(
                        id,
                        format!("actor-map field `{field}`: edge [{u}, {w}] past its {v} nodes"),
                    ));
                }
                into.push([(u as usize + base) as u32, (w as usize + base) as u32]);
            }
            Ok(())
        };
        // Not in `edges()`'s order: of several bad edges, the one reported is the first by
        // dilation, predecessors before successors.
        let pre = self.pre.iter_mut().zip(&other.pre);
        let suc = self.suc.iter_mut().zip(&other.suc);
        for ((pre_into, pre), (suc_into, suc)) in pre.zip(suc) {
            shift(pre, pre_into, "pre")?;
            shift(suc, suc_into, "suc")?;
        }
        shift(&other.left, &mut self.left, "left")?;
        shift(&other.right, &mut self.right, "right")?;
        if base + v > u32::MAX as usize {
            return Err(field_error(id, "node_ctrs", base + v, u32::MAX as usize));
        }
        self.ctrs.extend_from_slice(&other.ctrs);
        self.feats.extend_from_slice(&other.feats);
        self.meta.extend_from_slice(&other.meta);
        Ok(())
    }
}

/// The error of an actor-map array `field` of scenario `id` whose length is not the config's.
fn field_error(id: &str, field: &str, got: usize, want: usize) -> DataError {
    DataError::invalid(
        id,
        format!("actor-map field `{field}` has {got} values, the config needs {want}"),
    )
}

/// LaneGCN's inputs of one scenario. `A` actors (focal first), `V` lane nodes, agent frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ActorMapFeatures {
    /// Scenario id.
    pub scenario_id: String,
    /// Focal track id.
    pub track_id: String,
    /// Agent-centric frame (the same as [`super::extract`]'s).
    pub frame: AgentFrame,
    /// Track ids of the actors `[A]`, the focal first.
    pub actor_ids: Vec<String>,
    /// Actor histories `[A, T_p, 3]`: `(dx, dy, valid)` per step.
    pub actors: Vec<f32>,
    /// Actor positions at t = 0 `[A, 2]` (the focal's is (0, 0)).
    pub actor_ctrs: Vec<f32>,
    /// Actor futures `[A, T_f, 2]`, where the scenario has them.
    pub actor_future: Option<Vec<f32>>,
    /// Future validity `[A, T_f]`.
    pub actor_future_mask: Option<Vec<f32>>,
    /// The lane nodes of the local map and their relations.
    pub lane_nodes: LaneNodes,
}

impl ActorMapFeatures {
    /// Number of actors `A` (>= 1: the focal agent).
    pub fn num_actors(&self) -> usize {
        self.actor_ctrs.len() / 2
    }

    /// Number of lane nodes `V` (may be 0: no lane in range).
    pub fn num_nodes(&self) -> usize {
        self.lane_nodes.len()
    }
}

/// Extracts LaneGCN's inputs of `scenario`'s focal agent using `graph` (built on the scenario's
/// map). Same frame, and the same errors for the focal agent, as [`super::extract`] (a config
/// out of range, too few observed steps, an invalid scenario, a focal not observed at t = 0 or
/// whose heading cannot be determined); a map so dense that one relation would hold more than
/// [`MAX_EDGES_PER_RELATION`] edges is an error too. Never panics.
pub fn extract_actor_map(
    scenario: &Scenario,
    graph: &LaneGraph,
    cfg: &ActorMapConfig,
) -> Result<ActorMapFeatures> {
    cfg.validate()?;
    let f = super::focal_frame(scenario, graph, &cfg.frame_config())?;
    let frame = f.frame;
    let actors = select_actors(scenario, f.t0, &frame, cfg);
    let (tp, tf) = (cfg.obs_len, cfg.fut_len);
    let a = actors.len();
    let mut hist = vec![0.0f32; a * tp * 3];
    let mut ctrs = vec![0.0f32; a * 2];
    for (i, &ti) in actors.iter().enumerate() {
        let track = &scenario.tracks[ti];
        actor_history(
            track,
            f.first,
            f.t0,
            &frame,
            &mut hist[i * tp * 3..(i + 1) * tp * 3],
        );
        if let Some(s) = track.state_at(f.t0) {
            let q = frame.to_local(s.position);
            ctrs[2 * i] = q[0] as f32;
            ctrs[2 * i + 1] = q[1] as f32;
        }
    }
    let (actor_future, actor_future_mask) = if scenario.num_timesteps > scenario.num_observed {
        let mut fut = vec![0.0f32; a * tf * 2];
        let mut mask = vec![0.0f32; a * tf];
        for (i, &ti) in actors.iter().enumerate() {
            let track = &scenario.tracks[ti];
            for k in 0..tf {
                if let Some(s) = track.state_at(f.t0 + 1 + k) {
                    let q = frame.to_local(s.position);
                    fut[(i * tf + k) * 2] = q[0] as f32;
                    fut[(i * tf + k) * 2 + 1] = q[1] as f32;
                    mask[i * tf + k] = 1.0;
                }
            }
        }
        (Some(fut), Some(mask))
    } else {
        (None, None)
    };
    let nodes = lane_nodes(graph, &frame, cfg);
    let lane_nodes = with_relations(graph, nodes, cfg)
        .map_err(|what| DataError::invalid(&scenario.id, format!("lane-node relations: {what}")))?;
    Ok(ActorMapFeatures {
        scenario_id: scenario.id.clone(),
        track_id: scenario.focal().id.clone(),
        frame,
        actor_ids: actors
            .iter()
            .map(|&i| scenario.tracks[i].id.clone())
            .collect(),
        actors: hist,
        actor_ctrs: ctrs,
        actor_future,
        actor_future_mask,
        lane_nodes,
    })
}

/// Track indices of the actors: the focal first, then the others in the box, nearest first
/// (ties by track order), at most `max_actors` in all.
fn select_actors(
    scenario: &Scenario,
    t0: usize,
    frame: &AgentFrame,
    cfg: &ActorMapConfig,
) -> Vec<usize> {
    let mut others: Vec<(f64, usize)> = scenario
        .tracks
        .iter()
        .enumerate()
        .filter(|(i, t)| *i != scenario.focal_index && super::is_social_type(t.object_type))
        .filter_map(|(i, t)| {
            let s = t.state_at(t0).filter(|s| s.observed)?;
            let q = frame.to_local(s.position);
            let inside = q[0].abs() <= cfg.actor_range && q[1].abs() <= cfg.actor_range;
            inside.then(|| (geometry::dist(s.position, frame.origin), i))
        })
        .collect();
    others.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    std::iter::once(scenario.focal_index)
        .chain(others.into_iter().map(|(_, i)| i))
        .take(cfg.max_actors)
        .collect()
}

/// `(dx, dy, 1)` over the contiguous observed run of `track` that ends at `t0`, written into
/// `out` (`[T_p, 3]`, zeros before the run; the run's first step has zero displacement).
fn actor_history(track: &Track, first: usize, t0: usize, frame: &AgentFrame, out: &mut [f32]) {
    let obs: Vec<&ObjectState> = super::observed_in(track, first, t0).collect();
    // The run: walk back from t0 while the timesteps are consecutive.
    let mut start = obs.len();
    let mut expect = t0;
    while start > 0 && obs[start - 1].timestep == expect {
        start -= 1;
        expect = expect.wrapping_sub(1);
    }
    let mut prev: Option<[f64; 2]> = None;
    for s in &obs[start..] {
        let k = s.timestep - first;
        let q = frame.to_local(s.position);
        let d = prev.map_or([0.0, 0.0], |p| [q[0] - p[0], q[1] - p[1]]);
        out[k * 3] = d[0] as f32;
        out[k * 3 + 1] = d[1] as f32;
        out[k * 3 + 2] = 1.0;
        prev = Some(q);
    }
}

/// The lane nodes of the local map: per kept lane (map order) its segments.
struct Nodes {
    ctrs: Vec<f32>,
    feats: Vec<f32>,
    meta: Vec<f32>,
    /// Lane index (into the map) of each kept lane, in node order.
    lanes: Vec<usize>,
    /// First node of each kept lane, and one past the last node (`lanes.len() + 1` values).
    starts: Vec<usize>,
}

fn lane_nodes(graph: &LaneGraph, frame: &AgentFrame, cfg: &ActorMapConfig) -> Nodes {
    let r = cfg.map_range;
    // The box in the agent frame is rotated in the map frame: search the square that holds it.
    let candidates = graph.lanes_in_box(frame.origin, r * std::f64::consts::SQRT_2);
    let mut kept: Vec<(usize, f64, Vec<[f64; 2]>)> = candidates
        .into_iter()
        .filter_map(|i| {
            let local: Vec<[f64; 2]> = graph
                .centerline(i)
                .iter()
                .map(|p| frame.to_local(*p))
                .collect();
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for p in &local {
                for d in 0..2 {
                    lo[d] = lo[d].min(p[d]);
                    hi[d] = hi[d].max(p[d]);
                }
            }
            let overlaps = (0..2).all(|d| hi[d] >= -r && lo[d] <= r);
            if !(overlaps && local.len() >= 2) {
                return None;
            }
            let near = geometry::project(&local, [0.0, 0.0]).map_or(f64::INFINITY, |p| p.distance);
            Some((i, near, local))
        })
        .collect();
    let total: usize = kept.iter().map(|k| k.2.len() - 1).sum();
    if total > cfg.max_nodes {
        kept.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        let mut used = 0;
        kept.retain(|k| {
            let n = k.2.len() - 1;
            let fits = used + n <= cfg.max_nodes;
            if fits {
                used += n;
            }
            fits
        });
        kept.sort_by_key(|k| k.0);
    }
    let mut nodes = Nodes {
        ctrs: Vec::new(),
        feats: Vec::new(),
        meta: Vec::new(),
        lanes: Vec::with_capacity(kept.len()),
        starts: vec![0],
    };
    for (i, _, local) in &kept {
        let lane = &graph.map().lanes[*i];
        let turn = lane.turn_direction.unwrap_or(TurnDirection::None);
        let flags = [
            f32::from(u8::from(turn == TurnDirection::Left)),
            f32::from(u8::from(turn == TurnDirection::Right)),
            f32::from(u8::from(lane.has_traffic_control.unwrap_or(false))),
            f32::from(u8::from(lane.is_intersection)),
        ];
        for w in local.windows(2) {
            nodes.ctrs.push(((w[0][0] + w[1][0]) / 2.0) as f32);
            nodes.ctrs.push(((w[0][1] + w[1][1]) / 2.0) as f32);
            nodes.feats.push((w[1][0] - w[0][0]) as f32);
            nodes.feats.push((w[1][1] - w[0][1]) as f32);
            nodes.meta.extend_from_slice(&flags);
        }
        nodes.lanes.push(*i);
        nodes
            .starts
            .push(nodes.starts.last().copied().unwrap_or(0) + local.len() - 1);
    }
    nodes
}

/// The lane-node graph of `nodes`: their relations (see the module's doc) added.
fn with_relations(
    graph: &LaneGraph,
    nodes: Nodes,
    cfg: &ActorMapConfig,
) -> std::result::Result<LaneNodes, String> {
    let v = nodes.starts.last().copied().unwrap_or(0);
    // Kept lane of each map lane index.
    let slot = |lane: usize| nodes.lanes.binary_search(&lane).ok();
    // Successor lists at one hop.
    let mut next: Vec<Vec<u32>> = vec![Vec::new(); v];
    for (j, &lane) in nodes.lanes.iter().enumerate() {
        let (s, e) = (nodes.starts[j], nodes.starts[j + 1]);
        for (u, n) in next
            .iter_mut()
            .enumerate()
            .take(e.saturating_sub(1))
            .skip(s)
        {
            n.push((u + 1) as u32);
        }
        for &succ in graph.successors(lane) {
            if let Some(k) = slot(succ) {
                next[e - 1].push(nodes.starts[k] as u32);
            }
        }
    }
    for n in &mut next {
        n.sort_unstable();
        n.dedup();
    }
    let mut suc = Vec::with_capacity(cfg.num_scales);
    let mut pre = Vec::with_capacity(cfg.num_scales);
    let mut hop = next;
    for scale in 0..cfg.num_scales {
        if scale > 0 {
            hop = square(&hop)?;
        }
        let edges: Edges = hop
            .iter()
            .enumerate()
            .flat_map(|(u, vs)| vs.iter().map(move |&w| [u as u32, w]))
            .collect();
        if edges.len() > MAX_EDGES_PER_RELATION {
            return Err(format!(
                "{} successor pairs at dilation {} exceed the limit of {MAX_EDGES_PER_RELATION}",
                edges.len(),
                1usize << scale
            ));
        }
        let mut reversed: Edges = edges.iter().map(|&[a, b]| [b, a]).collect();
        reversed.sort_unstable();
        suc.push(edges);
        pre.push(reversed);
    }
    let left = cross(graph, &nodes, |l| graph.map().lanes[l].left_neighbor, cfg);
    let right = cross(graph, &nodes, |l| graph.map().lanes[l].right_neighbor, cfg);
    Ok(LaneNodes {
        ctrs: nodes.ctrs,
        feats: nodes.feats,
        meta: nodes.meta,
        pre,
        suc,
        left,
        right,
    })
}

/// Nodes reachable in twice the hops of `hop` (the nonzeros of the squared adjacency).
fn square(hop: &[Vec<u32>]) -> std::result::Result<Vec<Vec<u32>>, String> {
    let mut total = 0usize;
    let mut out = Vec::with_capacity(hop.len());
    for vs in hop {
        let set: BTreeSet<u32> = vs
            .iter()
            .flat_map(|&w| hop[w as usize].iter().copied())
            .collect();
        total += set.len();
        if total > MAX_EDGES_PER_RELATION {
            return Err(format!(
                "more than {MAX_EDGES_PER_RELATION} dilated successor pairs"
            ));
        }
        out.push(set.into_iter().collect());
    }
    Ok(out)
}

/// Left (or right, by `neighbour`) relations: each node to the nearest node within
/// `cross_dist` of the neighbour lane, its predecessors and its successors, when the two
/// segment directions differ by less than [`CROSS_ANGLE`].
fn cross(
    graph: &LaneGraph,
    nodes: &Nodes,
    neighbour: impl Fn(usize) -> Option<crate::map::LaneId>,
    cfg: &ActorMapConfig,
) -> Edges {
    let map = graph.map();
    let slot = |lane: usize| nodes.lanes.binary_search(&lane).ok();
    let at = |n: usize| [nodes.ctrs[2 * n], nodes.ctrs[2 * n + 1]];
    let dir = |n: usize| f64::from(nodes.feats[2 * n + 1]).atan2(f64::from(nodes.feats[2 * n]));
    let mut edges = Edges::new();
    for (j, &lane) in nodes.lanes.iter().enumerate() {
        let Some(nb) = neighbour(lane).and_then(|id| map.lane_index(id)) else {
            continue;
        };
        let mut targets: Vec<usize> = std::iter::once(nb)
            .chain(graph.predecessors(nb).iter().copied())
            .chain(graph.successors(nb).iter().copied())
            .filter_map(slot)
            .collect();
        targets.sort_unstable();
        targets.dedup();
        if targets.is_empty() {
            continue;
        }
        for u in nodes.starts[j]..nodes.starts[j + 1] {
            let p = at(u);
            let mut best: Option<(f32, usize)> = None;
            for &k in &targets {
                for w in nodes.starts[k]..nodes.starts[k + 1] {
                    let q = at(w);
                    let d = (p[0] - q[0]).hypot(p[1] - q[1]);
                    if best.is_none_or(|b| d < b.0) {
                        best = Some((d, w));
                    }
                }
            }
            let Some((d, w)) = best else { continue };
            if f64::from(d) >= cfg.cross_dist {
                continue;
            }
            let mut dt = (dir(u) - dir(w)).abs();
            if dt > std::f64::consts::PI {
                dt = (dt - 2.0 * std::f64::consts::PI).abs();
            }
            if dt < CROSS_ANGLE {
                edges.push([u as u32, w as u32]);
            }
        }
    }
    edges
}

/// [`ActorMapFeatures`] of many scenarios concatenated: actors and nodes of scenario `b` are
/// rows `actor_offsets[b]..actor_offsets[b + 1]` and `node_offsets[b]..node_offsets[b + 1]`,
/// edges index the concatenated nodes. Scenario `b`'s focal agent is actor `actor_offsets[b]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ActorMapBatch {
    /// Scenarios `B`.
    pub batch_size: usize,
    /// Scenario ids `[B]`.
    pub scenario_ids: Vec<String>,
    /// Focal track ids `[B]`.
    pub track_ids: Vec<String>,
    /// Frames `[B]`.
    pub frames: Vec<AgentFrame>,
    /// `[B + 1]`.
    pub actor_offsets: Vec<usize>,
    /// `[A, T_p, 3]`.
    pub actors: Vec<f32>,
    /// `[A, 2]`.
    pub actor_ctrs: Vec<f32>,
    /// `[A, T_f, 2]`, zeros where a scenario has no ground truth.
    pub actor_future: Vec<f32>,
    /// `[A, T_f]`, zeros where a scenario has no ground truth.
    pub actor_future_mask: Vec<f32>,
    /// `[B + 1]`.
    pub node_offsets: Vec<usize>,
    /// The scenarios' lane nodes concatenated (`V` = `node_offsets[B]`), the edges indexing
    /// the concatenated nodes.
    pub lane_nodes: LaneNodes,
}

impl ActorMapBatch {
    /// The focal agents' ground truth `[B, T_f, 2]` and validity `[B, T_f]` (`T_f` = `fut_len`).
    pub fn focal_future(&self, fut_len: usize) -> (Vec<f32>, Vec<f32>) {
        let mut fut = Vec::with_capacity(self.batch_size * fut_len * 2);
        let mut mask = Vec::with_capacity(self.batch_size * fut_len);
        for b in 0..self.batch_size {
            let a = self.actor_offsets[b];
            fut.extend_from_slice(&self.actor_future[a * fut_len * 2..(a + 1) * fut_len * 2]);
            mask.extend_from_slice(&self.actor_future_mask[a * fut_len..(a + 1) * fut_len]);
        }
        (fut, mask)
    }
}

/// Concatenates per-scenario inputs into one batch; errors (naming the scenario and the field)
/// when an item's arrays do not have the config's shapes or an edge points past its nodes.
pub fn stack_actor_maps(items: &[ActorMapFeatures], cfg: &ActorMapConfig) -> Result<ActorMapBatch> {
    let (tp, tf, scales) = (cfg.obs_len, cfg.fut_len, cfg.num_scales);
    let mut out = ActorMapBatch {
        batch_size: items.len(),
        scenario_ids: Vec::with_capacity(items.len()),
        track_ids: Vec::with_capacity(items.len()),
        frames: Vec::with_capacity(items.len()),
        actor_offsets: vec![0],
        actors: Vec::new(),
        actor_ctrs: Vec::new(),
        actor_future: Vec::new(),
        actor_future_mask: Vec::new(),
        node_offsets: vec![0],
        lane_nodes: LaneNodes::empty(scales),
    };
    for it in items {
        let bad =
            |field: &str, got: usize, want: usize| field_error(&it.scenario_id, field, got, want);
        let a = it.num_actors();
        let checks = [
            ("actor_ctrs", it.actor_ctrs.len(), a * 2),
            ("actors", it.actors.len(), a * tp * 3),
        ];
        if a == 0 {
            return Err(DataError::invalid(
                &it.scenario_id,
                "actor-map features without an actor (the focal agent is actor 0)".to_string(),
            ));
        }
        for (field, got, want) in checks.into_iter().chain(it.lane_nodes.shapes(scales)) {
            if got != want {
                return Err(bad(field, got, want));
            }
        }
        if let (Some(f), Some(m)) = (&it.actor_future, &it.actor_future_mask) {
            if f.len() != a * tf * 2 {
                return Err(bad("actor_future", f.len(), a * tf * 2));
            }
            if m.len() != a * tf {
                return Err(bad("actor_future_mask", m.len(), a * tf));
            }
        }
        out.lane_nodes.append(&it.lane_nodes, &it.scenario_id)?;
        out.scenario_ids.push(it.scenario_id.clone());
        out.track_ids.push(it.track_id.clone());
        out.frames.push(it.frame);
        out.actors.extend_from_slice(&it.actors);
        out.actor_ctrs.extend_from_slice(&it.actor_ctrs);
        match (&it.actor_future, &it.actor_future_mask) {
            (Some(f), Some(m)) => {
                out.actor_future.extend_from_slice(f);
                out.actor_future_mask.extend_from_slice(m);
            }
            _ => {
                out.actor_future
                    .extend(std::iter::repeat_n(0.0, a * tf * 2));
                out.actor_future_mask
                    .extend(std::iter::repeat_n(0.0, a * tf));
            }
        }
        out.actor_offsets
            .push(out.actor_offsets.last().copied().unwrap_or(0) + a);
        out.node_offsets.push(out.lane_nodes.len());
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
