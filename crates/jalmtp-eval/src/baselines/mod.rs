//! Non-learned baselines: constant velocity, lane-following constant velocity and nearest
//! neighbour on a training set.

pub mod cv;
pub mod lane_cv;
pub mod nn;

pub use cv::{ConstantVelocity, CvConfig};
pub use lane_cv::{LaneCv, LaneCvConfig};
pub use nn::{NearestNeighbor, NnConfig, NnIndex};

#[cfg(test)]
pub(crate) mod test_util {
    use std::sync::Arc;

    use jalmtp_data::scenario::SourceFormat;
    use jalmtp_data::{ObjectState, ObjectType, Scenario, Track, TrackCategory, VectorMap};

    /// A one-track scenario (focal id "focal", empty map) whose positions fill the timesteps
    /// that end at `positions.len() - 1`; `num_observed` of `num_timesteps` are observed.
    pub fn scenario_with_map(
        positions: &[[f64; 2]],
        num_observed: usize,
        num_timesteps: usize,
        map: VectorMap,
    ) -> Scenario {
        let first = num_observed.saturating_sub(positions.len().min(num_observed));
        let first = if positions.len() > num_observed {
            0
        } else {
            first
        };
        let states = positions
            .iter()
            .enumerate()
            .map(|(i, &p)| ObjectState {
                timestep: first + i,
                observed: first + i < num_observed,
                position: p,
                heading: None,
                velocity: None,
            })
            .collect();
        Scenario {
            id: "scn".into(),
            city: "test".into(),
            tracks: vec![Track {
                id: "focal".into(),
                object_type: ObjectType::Vehicle,
                category: TrackCategory::Focal,
                states,
            }],
            focal_index: 0,
            num_observed,
            num_timesteps,
            start_timestamp_ns: 0.0,
            end_timestamp_ns: 0.0,
            map_id: None,
            slice_id: None,
            source: SourceFormat::Memory,
            map: Arc::new(map),
        }
    }

    /// [`scenario_with_map`] with an empty map.
    pub fn scenario_from_positions(
        positions: &[[f64; 2]],
        num_observed: usize,
        num_timesteps: usize,
    ) -> Scenario {
        scenario_with_map(positions, num_observed, num_timesteps, VectorMap::default())
    }
}
