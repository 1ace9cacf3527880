//! Data layer of jalmtp: the scenario model, Argoverse 1 and 2 readers and writers, the lane
//! graph, lane proposals and agent-centric features.
//!
//! Data flows one way: `formats` turn files into [`Scenario`] and [`VectorMap`] values; `map`
//! indexes lanes and proposes the lanes an agent may follow; `features` turns a scenario and its
//! proposals into framework-free arrays for the model, the baselines and the simulator checks.
#![warn(missing_docs)]

pub mod atomic;
pub mod dataset;
pub mod error;
pub mod features;
pub mod formats;
pub mod geometry;
pub mod limits;
pub mod map;
pub mod overlay;
pub mod protocol;
pub mod scenario;
pub mod time;

pub use dataset::Dataset;
pub use error::{DataError, Result};
pub use map::{LaneId, LaneSegment, LaneType, Point3, VectorMap};
pub use protocol::Protocol;
pub use scenario::{ObjectState, ObjectType, Scenario, Track, TrackCategory};
