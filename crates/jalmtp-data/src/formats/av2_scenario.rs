//! Argoverse 2 scenario parquet (`scenario_<id>.parquet`), read and written with arrow/parquet.

use std::path::Path;
use std::sync::Arc;

use crate::error::Result;
use crate::map::VectorMap;
use crate::scenario::Scenario;

/// Reads one AV2 scenario parquet; `map` is the scenario's log map.
pub fn read_scenario(path: &Path, map: Arc<VectorMap>) -> Result<Scenario> {
    let _ = (path, map);
    todo!("AV2 parquet reader")
}

/// Writes `scenario` as an AV2 scenario parquet with the official schema.
pub fn write_scenario(scenario: &Scenario, path: &Path) -> Result<()> {
    let _ = (scenario, path);
    todo!("AV2 parquet writer")
}
