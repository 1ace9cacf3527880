//! Argoverse 1 city vector map XML (`pruned_argoverse_*_vector_map.xml`), read with quick-xml;
//! also written, since the real city maps cannot be shipped.

use std::path::Path;

use crate::error::Result;
use crate::map::VectorMap;

/// Reads an AV1 vector-map XML.
pub fn read_vector_map_xml(path: &Path) -> Result<VectorMap> {
    let _ = path;
    todo!("AV1 XML reader")
}

/// Writes `map`'s centerlines and topology as an AV1 vector-map XML.
pub fn write_vector_map_xml(map: &VectorMap, path: &Path) -> Result<()> {
    let _ = (map, path);
    todo!("AV1 XML writer")
}
