//! Lane graph: topology lookups and an R-tree over lane segments for "lanes near a point".
//!
//! Every centerline segment (consecutive pair of centerline points) is one R-tree entry tagged
//! with its lane's index into `map().lanes`, so distance queries measure the true distance to the
//! centerline, not to a lane's bounding box or centroid (which the official API notes is
//! unreliable for long or curved lanes). Successors and predecessors are precomputed as index
//! lists; ids that the map does not contain (AV2 log maps are cut out of a city map, so their
//! border lanes point outside) are dropped.

use std::sync::Arc;

use rstar::primitives::{GeomWithData, Line};
use rstar::{AABB, PointDistance as _, RTree};

use crate::geometry;
use crate::map::VectorMap;

/// One R-tree entry: a centerline segment and the index of its lane.
type SegmentEntry = GeomWithData<Line<[f64; 2]>, usize>;

/// Spatial index and topology over a [`VectorMap`]'s lanes.
#[derive(Debug, Clone)]
pub struct LaneGraph {
    map: Arc<VectorMap>,
    tree: RTree<SegmentEntry>,
    successors: Vec<Vec<usize>>,
    predecessors: Vec<Vec<usize>>,
    lengths: Vec<f64>,
}

impl LaneGraph {
    /// Indexes `map`: one bulk-loaded R-tree over all centerline segments plus adjacency lists.
    /// Linear in the number of centerline points (an AV2 log map of ~200 lanes takes tens of
    /// microseconds).
    pub fn new(map: Arc<VectorMap>) -> Self {
        let mut segments = Vec::new();
        for (i, lane) in map.lanes.iter().enumerate() {
            for w in lane.centerline.windows(2) {
                segments.push(GeomWithData::new(Line::new(w[0], w[1]), i));
            }
        }
        let resolve = |ids: &[crate::map::LaneId]| -> Vec<usize> {
            let mut out: Vec<usize> = ids.iter().filter_map(|&id| map.lane_index(id)).collect();
            out.sort_unstable();
            out.dedup();
            out
        };
        let successors = map.lanes.iter().map(|l| resolve(&l.successors)).collect();
        let predecessors = map.lanes.iter().map(|l| resolve(&l.predecessors)).collect();
        let lengths = map
            .lanes
            .iter()
            .map(|l| geometry::polyline_length(&l.centerline))
            .collect();
        LaneGraph {
            tree: RTree::bulk_load(segments),
            map,
            successors,
            predecessors,
            lengths,
        }
    }

    /// The map.
    pub fn map(&self) -> &VectorMap {
        &self.map
    }

    /// The shared map handle.
    pub fn map_arc(&self) -> &Arc<VectorMap> {
        &self.map
    }

    /// Number of lanes.
    pub fn len(&self) -> usize {
        self.map.lanes.len()
    }

    /// Whether the map has no lanes.
    pub fn is_empty(&self) -> bool {
        self.map.lanes.is_empty()
    }

    /// Indices into `map().lanes` of the lanes whose centerline passes within `radius` metres
    /// of `p`, with that distance, nearest first (ties by index). Empty for a negative or
    /// non-finite radius or point.
    pub fn lanes_near(&self, p: [f64; 2], radius: f64) -> Vec<(usize, f64)> {
        if !(radius >= 0.0 && p.iter().all(|v| v.is_finite())) {
            return Vec::new();
        }
        let radius = radius.min(f64::MAX.sqrt());
        let mut best: Vec<(usize, f64)> = Vec::new();
        for seg in self.tree.locate_within_distance(p, radius * radius) {
            let d = seg.geom().distance_2(&p).sqrt();
            match best.iter_mut().find(|(i, _)| *i == seg.data) {
                Some(entry) => entry.1 = entry.1.min(d),
                None => best.push((seg.data, d)),
            }
        }
        best.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        best
    }

    /// Indices of the lanes with a centerline segment whose bounding box overlaps the square of
    /// half-size `half` around `p` (the official API's Manhattan "bubble" query), sorted.
    pub fn lanes_in_box(&self, p: [f64; 2], half: f64) -> Vec<usize> {
        if !(half >= 0.0 && p.iter().all(|v| v.is_finite())) {
            return Vec::new();
        }
        let env = AABB::from_corners([p[0] - half, p[1] - half], [p[0] + half, p[1] + half]);
        let mut out: Vec<usize> = self
            .tree
            .locate_in_envelope_intersecting(env)
            .map(|s| s.data)
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    }

    /// The lane whose centerline is nearest to `p`, with the distance; `None` on an empty map or
    /// a non-finite point.
    pub fn nearest_lane(&self, p: [f64; 2]) -> Option<(usize, f64)> {
        if !p.iter().all(|v| v.is_finite()) {
            return None;
        }
        self.tree
            .nearest_neighbor_iter_with_distance_2(p)
            .next()
            .map(|(s, d2)| (s.data, d2.sqrt()))
    }

    /// Successor lane indices of lane `i` (empty when `i` is out of range).
    pub fn successors(&self, i: usize) -> &[usize] {
        self.successors.get(i).map_or(&[], Vec::as_slice)
    }

    /// Predecessor lane indices of lane `i` (empty when `i` is out of range).
    pub fn predecessors(&self, i: usize) -> &[usize] {
        self.predecessors.get(i).map_or(&[], Vec::as_slice)
    }

    /// Centerline length of lane `i`, metres (0 when out of range).
    pub fn lane_length(&self, i: usize) -> f64 {
        self.lengths.get(i).copied().unwrap_or(0.0)
    }

    /// Centerline of lane `i` (empty when out of range).
    pub fn centerline(&self, i: usize) -> &[[f64; 2]] {
        self.map
            .lanes
            .get(i)
            .map_or(&[], |l| l.centerline.as_slice())
    }

    /// Direction (radians) of lane `i`'s centerline at the foot of `p`'s projection.
    pub fn lane_direction_at(&self, i: usize, p: [f64; 2]) -> Option<f64> {
        let cl = self.centerline(i);
        let proj = geometry::project(cl, p)?;
        let cum = geometry::cumulative_lengths(cl);
        Some(geometry::heading_at(cl, &cum, proj.s))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::map::{LaneId, LaneSegment};

    /// A lane with a centerline and topology, for in-memory test maps.
    pub(crate) fn lane(
        id: LaneId,
        centerline: Vec<[f64; 2]>,
        successors: Vec<LaneId>,
        predecessors: Vec<LaneId>,
    ) -> LaneSegment {
        LaneSegment {
            successors,
            predecessors,
            ..LaneSegment::vehicle(id, centerline)
        }
    }

    pub(crate) fn map(lanes: Vec<LaneSegment>) -> Arc<VectorMap> {
        Arc::new(VectorMap::new("test", lanes, Vec::new(), Vec::new(), "test").unwrap())
    }

    /// A T junction: lane 1 runs along +x from x=0 to 50, then continues straight (lane 2, to
    /// x=100) or turns left (lane 3, up to y=50); lane 9 lies parallel 3.5 m to the left; lane
    /// 1 has a predecessor 0 from x=-50 and a successor id 77 missing from the map.
    pub(crate) fn t_junction() -> Arc<VectorMap> {
        map(vec![
            lane(0, vec![[-50.0, 0.0], [0.0, 0.0]], vec![1], vec![]),
            lane(
                1,
                vec![[0.0, 0.0], [25.0, 0.0], [50.0, 0.0]],
                vec![2, 3, 77],
                vec![0],
            ),
            lane(2, vec![[50.0, 0.0], [100.0, 0.0]], vec![], vec![1]),
            lane(
                3,
                vec![
                    [50.0, 0.0],
                    [55.0, 1.5],
                    [58.5, 5.0],
                    [60.0, 10.0],
                    [60.0, 50.0],
                ],
                vec![],
                vec![1],
            ),
            lane(9, vec![[0.0, 3.5], [100.0, 3.5]], vec![], vec![]),
        ])
    }

    #[test]
    fn near_and_nearest_queries_measure_distance_to_the_centerline() {
        let g = LaneGraph::new(t_junction());
        assert_eq!(g.len(), 5);
        // Point above lane 1's middle: lane 1 at 1 m, lane 9 at 2.5 m; lane 0 ends at x=0.
        let near = g.lanes_near([25.0, 1.0], 3.0);
        let idx1 = g.map().lane_index(1).unwrap();
        let idx9 = g.map().lane_index(9).unwrap();
        assert_eq!(near.len(), 2);
        assert_eq!(near[0].0, idx1);
        assert!((near[0].1 - 1.0).abs() < 1e-12);
        assert_eq!(near[1].0, idx9);
        assert!((near[1].1 - 2.5).abs() < 1e-12);
        assert_eq!(g.lanes_near([25.0, 1.0], 0.5), vec![]);
        assert_eq!(g.nearest_lane([25.0, 1.0]), Some((idx1, 1.0)));
        assert!(g.lanes_near([f64::NAN, 0.0], 10.0).is_empty());
        assert!(g.lanes_near([0.0, 0.0], -1.0).is_empty());
        assert!(g.lanes_in_box([25.0, 1.0], 1.5).contains(&idx1));
        assert!(!g.lanes_in_box([25.0, 1.0], 1.5).contains(&idx9));
    }

    #[test]
    fn topology_ignores_missing_ids() {
        let g = LaneGraph::new(t_junction());
        let i = |id| g.map().lane_index(id).unwrap();
        assert_eq!(g.successors(i(1)), &[i(2), i(3)]);
        assert_eq!(g.predecessors(i(1)), &[i(0)]);
        assert_eq!(g.predecessors(i(3)), &[i(1)]);
        assert!(g.successors(999).is_empty());
        assert!((g.lane_length(i(1)) - 50.0).abs() < 1e-12);
        let dir = g.lane_direction_at(i(3), [60.0, 30.0]).unwrap();
        assert!((dir - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    }

    #[test]
    fn empty_map_answers_nothing() {
        let g = LaneGraph::new(Arc::new(VectorMap::default()));
        assert!(g.is_empty());
        assert_eq!(g.nearest_lane([0.0, 0.0]), None);
        assert!(g.lanes_near([0.0, 0.0], 100.0).is_empty());
        assert_eq!(g.lane_direction_at(0, [0.0, 0.0]), None);
    }
}
