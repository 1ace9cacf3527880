//! Argoverse 2 log-map JSON (`log_map_archive_<id>.json`), read and written with serde.

use std::path::Path;

use crate::error::Result;
use crate::map::VectorMap;

/// Reads an AV2 log-map archive; centerlines are computed from the boundaries as the official
/// API does.
pub fn read_log_map(path: &Path) -> Result<VectorMap> {
    let _ = path;
    todo!("AV2 map reader")
}

/// Writes `map` as an AV2 log-map archive.
pub fn write_log_map(map: &VectorMap, path: &Path) -> Result<()> {
    let _ = (map, path);
    todo!("AV2 map writer")
}
