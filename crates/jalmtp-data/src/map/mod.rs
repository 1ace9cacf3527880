//! Vector map: lane segments with centerlines and topology, drivable areas, crossings; the lane
//! graph with its spatial index; lane proposals for a focal agent.
//!
//! One type serves both datasets: Argoverse 2 lanes carry left/right boundaries (the centerline
//! is computed from them as the official API does), Argoverse 1 lanes carry only a centerline
//! plus `turn_direction` and `has_traffic_control`.

pub mod centerline;
pub mod graph;
pub mod proposals;

pub use graph::LaneGraph;
pub use proposals::{LaneProposal, ProposalConfig, Proposals};

/// Lane segment id (AV2 `id`, AV1 `lane_id`).
pub type LaneId = u64;

/// A 3D map point, metres. `z` is kept so AV2 maps round-trip; everything planar ignores it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Point3 {
    /// Easting, metres.
    pub x: f64,
    /// Northing, metres.
    pub y: f64,
    /// Height, metres (0 where the format has none).
    pub z: f64,
}

impl Point3 {
    /// Planar part.
    pub fn xy(&self) -> [f64; 2] {
        [self.x, self.y]
    }
}

/// What uses a lane (AV2 `lane_type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum LaneType {
    /// Cars, trucks, buses.
    Vehicle,
    /// Bus-only lane.
    Bus,
    /// Bicycle lane.
    Bike,
}

/// AV1 `turn_direction` tag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum TurnDirection {
    /// Straight or no turn (`NONE`).
    None,
    /// Left turn (`LEFT`).
    Left,
    /// Right turn (`RIGHT`).
    Right,
}

/// One lane segment.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneSegment {
    /// Segment id.
    pub id: LaneId,
    /// Whether the segment lies inside an intersection.
    pub is_intersection: bool,
    /// Who may use it.
    pub lane_type: LaneType,
    /// Centerline in driving direction, map frame, at least 2 points.
    pub centerline: Vec<[f64; 2]>,
    /// Left boundary (AV2; empty for AV1).
    pub left_boundary: Vec<Point3>,
    /// Right boundary (AV2; empty for AV1).
    pub right_boundary: Vec<Point3>,
    /// AV2 `left_lane_mark_type` (kept verbatim so maps round-trip).
    pub left_mark_type: String,
    /// AV2 `right_lane_mark_type`.
    pub right_mark_type: String,
    /// Segments that continue this one.
    pub successors: Vec<LaneId>,
    /// Segments this one continues.
    pub predecessors: Vec<LaneId>,
    /// Lane to the left, same direction, where there is one.
    pub left_neighbor: Option<LaneId>,
    /// Lane to the right, same direction, where there is one.
    pub right_neighbor: Option<LaneId>,
    /// AV1 `turn_direction`; `None` for AV2.
    pub turn_direction: Option<TurnDirection>,
    /// AV1 `has_traffic_control`; `None` for AV2.
    pub has_traffic_control: Option<bool>,
}

impl LaneSegment {
    /// A vehicle lane along `centerline` outside intersections, with no boundaries, marks
    /// (`"NONE"`), topology or AV1 attributes: the start of a lane built in memory (the
    /// simulator's maps, the tests'), the fields it has set after.
    pub fn vehicle(id: LaneId, centerline: Vec<[f64; 2]>) -> LaneSegment {
        LaneSegment {
            id,
            is_intersection: false,
            lane_type: LaneType::Vehicle,
            centerline,
            left_boundary: Vec::new(),
            right_boundary: Vec::new(),
            left_mark_type: "NONE".into(),
            right_mark_type: "NONE".into(),
            successors: Vec::new(),
            predecessors: Vec::new(),
            left_neighbor: None,
            right_neighbor: None,
            turn_direction: None,
            has_traffic_control: None,
        }
    }
}

/// Drivable area polygon (AV2 `drivable_areas`).
#[derive(Debug, Clone, PartialEq)]
pub struct DrivableArea {
    /// Area id.
    pub id: u64,
    /// Closed boundary.
    pub boundary: Vec<Point3>,
}

/// Pedestrian crossing (AV2 `pedestrian_crossings`): two parallel edges.
#[derive(Debug, Clone, PartialEq)]
pub struct PedestrianCrossing {
    /// Crossing id.
    pub id: u64,
    /// First edge.
    pub edge1: Vec<Point3>,
    /// Second edge.
    pub edge2: Vec<Point3>,
}

/// A vector map: lanes sorted by id, plus areas and crossings.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VectorMap {
    /// City or log the map belongs to (informational).
    pub name: String,
    /// Lane segments, sorted by id, ids unique.
    pub lanes: Vec<LaneSegment>,
    /// Drivable areas.
    pub drivable_areas: Vec<DrivableArea>,
    /// Pedestrian crossings.
    pub pedestrian_crossings: Vec<PedestrianCrossing>,
}

impl VectorMap {
    /// Builds a map, sorting lanes by id. Errors on duplicate ids, on lanes whose centerline has
    /// fewer than 2 points and on non-finite coordinates; `context` names the source file.
    pub fn new(
        name: impl Into<String>,
        mut lanes: Vec<LaneSegment>,
        drivable_areas: Vec<DrivableArea>,
        pedestrian_crossings: Vec<PedestrianCrossing>,
        context: &str,
    ) -> crate::Result<Self> {
        if lanes.len() > crate::limits::MAX_LANES {
            return Err(crate::DataError::invalid(
                context,
                format!(
                    "{} lanes exceed the limit of {}",
                    lanes.len(),
                    crate::limits::MAX_LANES
                ),
            ));
        }
        lanes.sort_by_key(|l| l.id);
        for w in lanes.windows(2) {
            if w[0].id == w[1].id {
                return Err(crate::DataError::invalid(
                    context,
                    format!("lane {} appears twice", w[0].id),
                ));
            }
        }
        for l in &lanes {
            if l.centerline.len() < 2 {
                return Err(crate::DataError::invalid(
                    context,
                    format!(
                        "lane {}: centerline has {} point(s), needs at least 2",
                        l.id,
                        l.centerline.len()
                    ),
                ));
            }
            let finite = l.centerline.iter().flatten().all(|v| v.is_finite())
                && l.left_boundary
                    .iter()
                    .chain(&l.right_boundary)
                    .all(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite());
            if !finite {
                return Err(crate::DataError::invalid(
                    context,
                    format!("lane {}: non-finite coordinate", l.id),
                ));
            }
            check_polyline(
                context,
                &format!("lane {}: left boundary", l.id),
                &l.left_boundary,
            )?;
            check_polyline(
                context,
                &format!("lane {}: right boundary", l.id),
                &l.right_boundary,
            )?;
            if let Some(p) = l
                .centerline
                .iter()
                .find(|p| !p.iter().all(|&v| crate::limits::plausible_coord(v)))
            {
                return Err(crate::DataError::invalid(
                    context,
                    format!(
                        "lane {}: centerline point ({:e}, {:e}) is beyond the plausible bound \
                         of {:e} m",
                        l.id,
                        p[0],
                        p[1],
                        crate::limits::MAX_COORD
                    ),
                ));
            }
        }
        for a in &drivable_areas {
            check_polyline(context, &format!("drivable area {}", a.id), &a.boundary)?;
        }
        for c in &pedestrian_crossings {
            check_polyline(context, &format!("pedestrian crossing {}", c.id), &c.edge1)?;
            check_polyline(context, &format!("pedestrian crossing {}", c.id), &c.edge2)?;
        }
        Ok(VectorMap {
            name: name.into(),
            lanes,
            drivable_areas,
            pedestrian_crossings,
        })
    }

    /// Lane by id.
    pub fn lane(&self, id: LaneId) -> Option<&LaneSegment> {
        self.lanes
            .binary_search_by_key(&id, |l| l.id)
            .ok()
            .map(|i| &self.lanes[i])
    }

    /// How many references name no lane of this map: (successors + predecessors,
    /// left/right neighbours). Log maps are cut out of city maps, so real files have dangling
    /// successors at the cut; a dangling neighbour is rarer and worth a look.
    pub fn dangling_references(&self) -> (usize, usize) {
        let missing = |id: &LaneId| self.lane(*id).is_none();
        let links = self
            .lanes
            .iter()
            .map(|l| {
                l.successors.iter().filter(|id| missing(id)).count()
                    + l.predecessors.iter().filter(|id| missing(id)).count()
            })
            .sum();
        let neighbours = self
            .lanes
            .iter()
            .map(|l| {
                [l.left_neighbor, l.right_neighbor]
                    .iter()
                    .flatten()
                    .filter(|id| missing(id))
                    .count()
            })
            .sum();
        (links, neighbours)
    }

    /// Index into `lanes` of a lane id.
    pub fn lane_index(&self, id: LaneId) -> Option<usize> {
        self.lanes.binary_search_by_key(&id, |l| l.id).ok()
    }
}

/// Errors unless `points` has at most [`crate::limits::MAX_POINTS`] points, each finite and
/// within [`crate::limits::MAX_COORD`]; `what` names the polyline in the message.
fn check_polyline(context: &str, what: &str, points: &[Point3]) -> crate::Result<()> {
    if points.len() > crate::limits::MAX_POINTS {
        return Err(crate::DataError::invalid(
            context,
            format!(
                "{what}: {} points exceed the limit of {}",
                points.len(),
                crate::limits::MAX_POINTS
            ),
        ));
    }
    let bad = |v: f64| !crate::limits::plausible_coord(v);
    if let Some(p) = points.iter().find(|p| bad(p.x) || bad(p.y) || bad(p.z)) {
        return Err(crate::DataError::invalid(
            context,
            format!(
                "{what}: point ({:e}, {:e}, {:e}) is non-finite or beyond the plausible bound \
                 of {:e} m",
                p.x,
                p.y,
                p.z,
                crate::limits::MAX_COORD
            ),
        ));
    }
    Ok(())
}
