//! A dataset on disk: a folder of AV2 scenario folders (the official layout), a single scenario
//! folder, or a folder of AV1 CSVs with a city map.

use std::path::{Path, PathBuf};

use crate::error::Result;
use crate::scenario::Scenario;

/// One scenario's files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DatasetEntry {
    /// Scenario id (folder name or CSV stem).
    pub id: String,
    /// Scenario file (parquet or CSV).
    pub scenario_path: PathBuf,
    /// Map file (AV2 log map JSON or AV1 XML).
    pub map_path: PathBuf,
}

/// An indexed dataset; scenarios are loaded lazily so memory does not grow with its size.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// Entries sorted by id.
    pub entries: Vec<DatasetEntry>,
}

impl Dataset {
    /// Indexes `path`.
    pub fn open(path: &Path) -> Result<Dataset> {
        let _ = path;
        todo!("dataset index")
    }

    /// Number of scenarios.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Reads scenario `i` and its map.
    pub fn load(&self, i: usize) -> Result<Scenario> {
        let _ = i;
        todo!("dataset load")
    }
}
