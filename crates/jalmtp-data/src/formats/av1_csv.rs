//! Argoverse 1 forecasting CSV (`TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME`).

use std::path::Path;
use std::sync::Arc;

use crate::error::Result;
use crate::map::VectorMap;
use crate::scenario::Scenario;

/// Reads one AV1 sequence; `num_observed` is 20 for the official splits; `map` is the city map.
pub fn read_av1_csv(path: &Path, num_observed: usize, map: Arc<VectorMap>) -> Result<Scenario> {
    let _ = (path, num_observed, map);
    todo!("AV1 CSV reader")
}
