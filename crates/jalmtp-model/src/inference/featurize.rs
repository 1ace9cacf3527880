//! A scenario as a network's inputs: the lane graph built on its map, then JAL-MTP's lane
//! proposals and features ([`featurize`]) or LaneGCN's actors and lane nodes
//! ([`featurize_actor_map`]), both in the focal agent's frame. Training's item sources and
//! [`super::ModelPredictor`] featurise through these.

use jalmtp_data::Scenario;
use jalmtp_data::features::{
    self, ActorMapConfig, ActorMapFeatures, FeatureConfig, ScenarioFeatures, extract_actor_map,
};
use jalmtp_data::map::LaneGraph;

/// Features of `scenario`'s focal agent (lane graph built on its map).
pub fn featurize(
    scenario: &Scenario,
    cfg: &FeatureConfig,
) -> jalmtp_data::Result<ScenarioFeatures> {
    let graph = LaneGraph::new(scenario.map.clone());
    features::extract(scenario, &graph, cfg)
}

/// LaneGCN's inputs of `scenario`'s focal agent (lane graph built on its map).
pub fn featurize_actor_map(
    scenario: &Scenario,
    cfg: &ActorMapConfig,
) -> jalmtp_data::Result<ActorMapFeatures> {
    let graph = LaneGraph::new(scenario.map.clone());
    extract_actor_map(scenario, &graph, cfg)
}
