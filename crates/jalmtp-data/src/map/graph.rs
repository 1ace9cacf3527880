//! Lane graph: topology lookups and an R-tree over lane segments for "lanes near a point".

use std::sync::Arc;

use crate::map::VectorMap;

/// Spatial index and topology over a [`VectorMap`]'s lanes.
#[derive(Debug, Clone)]
pub struct LaneGraph {
    map: Arc<VectorMap>,
}

impl LaneGraph {
    /// Indexes `map`.
    pub fn new(map: Arc<VectorMap>) -> Self {
        LaneGraph { map }
    }

    /// The map.
    pub fn map(&self) -> &VectorMap {
        &self.map
    }

    /// Indices into `map().lanes` of the lanes whose centerline passes within `radius` metres
    /// of `p`, with that distance, nearest first.
    pub fn lanes_near(&self, p: [f64; 2], radius: f64) -> Vec<(usize, f64)> {
        let _ = (p, radius);
        todo!("rstar query")
    }
}
