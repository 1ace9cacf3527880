//! A dataset on disk: a folder of AV2 scenario folders (the official layout), a single scenario
//! folder, or a folder of AV1 CSVs with a city map.
//!
//! Opening only lists files; scenarios are read on demand ([`Dataset::load`]), in parallel
//! ([`Dataset::load_many`]) or streamed in bounded chunks ([`Dataset::iter`]), so memory does
//! not grow with the dataset.

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rayon::prelude::*;

use crate::error::{DataError, Result};
use crate::formats::{av1_csv, av1_xml, av2_map, av2_scenario};
use crate::map::VectorMap;
use crate::scenario::{Scenario, SourceFormat};

/// Observed steps of the official AV1 forecasting splits (2 s at 10 Hz).
pub const AV1_NUM_OBSERVED: usize = 20;

/// One scenario's files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DatasetEntry {
    /// Scenario id (`scenario_<id>.parquet`'s `<id>`, or the CSV stem).
    pub id: String,
    /// Scenario file (parquet or CSV).
    pub scenario_path: PathBuf,
    /// Map file (AV2 log map JSON or AV1 XML).
    pub map_path: PathBuf,
    /// Format of `scenario_path` ([`SourceFormat::Av2`] or [`SourceFormat::Av1`]).
    pub format: SourceFormat,
}

/// A member of a dataset folder that was not indexed, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SkippedMember {
    /// The file or folder.
    pub path: PathBuf,
    /// Why it holds no scenario (one line).
    pub reason: String,
}

/// Reads an AV2 log-map file; replaceable with [`Dataset::with_map_reader`].
pub type MapReader = fn(&Path) -> Result<VectorMap>;

/// An indexed dataset; scenarios are loaded lazily so memory does not grow with its size.
#[derive(Clone)]
pub struct Dataset {
    /// Entries sorted by id (by dataset, then id, after [`Dataset::concat`]).
    pub entries: Vec<DatasetEntry>,
    /// Members of the dataset folder that hold no scenario (a folder without a scenario
    /// parquet, a nested folder, a stray file), sorted by path. Commands warn with the count,
    /// or refuse under `--strict`.
    pub skipped: Vec<SkippedMember>,
    /// AV1 city map, read once by [`Dataset::open_av1`] and shared by every scenario.
    av1_map: Option<Arc<VectorMap>>,
    /// Reader for AV2 log maps.
    map_reader: MapReader,
    /// Entries of each dataset [`Dataset::concat`] combined, in order (empty: one part).
    parts: Vec<usize>,
}

impl fmt::Debug for Dataset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Dataset")
            .field("entries", &self.entries)
            .field("skipped", &self.skipped)
            .field("av1_map", &self.av1_map.as_ref().map(|m| m.name.as_str()))
            .finish_non_exhaustive()
    }
}

impl Dataset {
    /// Indexes an Argoverse 2 dataset at `path`, which is one of
    /// - a folder of scenario folders (the official layout, `<id>/scenario_<id>.parquet` with
    ///   `<id>/log_map_archive_<id>.json`); sub-folders without a scenario parquet and stray
    ///   files are skipped and listed in [`Dataset::skipped`] (hidden names are ignored);
    /// - one scenario folder (every `scenario_*.parquet` in it, sharing its map);
    /// - one `*.parquet` file, its map in the same folder.
    ///
    /// The map of a folder is `log_map_archive_<id>.json` if present, else its only
    /// `log_map_archive_*.json`; none, or several without an exact match, is an error. So is a
    /// dataset with no scenario, or two scenarios with one id.
    pub fn open(path: &Path) -> Result<Dataset> {
        let meta = std::fs::metadata(path).map_err(|e| DataError::io(path, e))?;
        let mut entries = Vec::new();
        let mut skipped = Vec::new();
        if meta.is_file() {
            entries.push(av2_entry(path)?);
        } else {
            let top = list_dir(path)?;
            let here: Vec<&PathBuf> = top.iter().filter(|p| is_scenario_parquet(p)).collect();
            if here.is_empty() {
                for member in top
                    .iter()
                    .filter(|p| !is_hidden(p) && !is_dataset_side_file(p))
                {
                    if !member.is_dir() {
                        skipped.push(SkippedMember {
                            path: member.clone(),
                            reason: "not a scenario folder".into(),
                        });
                        continue;
                    }
                    let files = list_dir(member)?;
                    let found: Vec<&PathBuf> =
                        files.iter().filter(|p| is_scenario_parquet(p)).collect();
                    if found.is_empty() {
                        let nested = files.iter().any(|p| p.is_dir());
                        skipped.push(SkippedMember {
                            path: member.clone(),
                            reason: if nested {
                                "no scenario_*.parquet (only nested folders: one level too deep?)"
                                    .into()
                            } else {
                                "no scenario_*.parquet".into()
                            },
                        });
                    }
                    for file in found {
                        entries.push(av2_entry(file)?);
                    }
                }
            } else {
                for file in here {
                    entries.push(av2_entry(file)?);
                }
            }
        }
        let mut ds = Self::from_entries(path, entries, None)?;
        ds.skipped = skipped;
        Ok(ds)
    }

    /// One line for a command's summary: how many scenarios were indexed and how many members
    /// were skipped (with the first few names), e.g. `5 scenarios, 1 skipped (x: no ...)`.
    pub fn summary(&self) -> String {
        let mut s = format!("{} scenarios", self.entries.len());
        if !self.skipped.is_empty() {
            let shown: Vec<String> = self
                .skipped
                .iter()
                .take(3)
                .map(|m| format!("{}: {}", m.path.display(), m.reason))
                .collect();
            let more = self.skipped.len().saturating_sub(shown.len());
            s.push_str(&format!(
                ", {} member(s) skipped ({}{})",
                self.skipped.len(),
                shown.join("; "),
                if more > 0 {
                    format!("; {more} more")
                } else {
                    String::new()
                }
            ));
        }
        s
    }

    /// Indexes an Argoverse 1 forecasting dataset: `dir_or_csv` is a folder of `*.csv` (not
    /// searched recursively) or one CSV; `map_xml` is the city vector map, read once here and
    /// shared by every scenario. AV1 ids are numbers, so entries sort numerically where the
    /// stems are numbers (`2` before `10`), after any non-numeric stems in string order.
    pub fn open_av1(dir_or_csv: &Path, map_xml: &Path) -> Result<Dataset> {
        let meta = std::fs::metadata(dir_or_csv).map_err(|e| DataError::io(dir_or_csv, e))?;
        let files = if meta.is_file() {
            vec![dir_or_csv.to_path_buf()]
        } else {
            list_dir(dir_or_csv)?
                .into_iter()
                .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "csv"))
                .collect()
        };
        let entries: Vec<DatasetEntry> = files
            .into_iter()
            .map(|p| DatasetEntry {
                id: stem(&p),
                scenario_path: p,
                map_path: map_xml.to_path_buf(),
                format: SourceFormat::Av1,
            })
            .collect();
        if entries.is_empty() {
            // Same error as from_entries, before the (costly) map read.
            return Self::from_entries(dir_or_csv, entries, None);
        }
        if !map_xml.is_file() {
            return Err(DataError::invalid(
                map_xml.display().to_string(),
                "AV1 city map XML not found",
            ));
        }
        let map = Arc::new(av1_xml::read_vector_map_xml(map_xml)?);
        Self::from_entries(dir_or_csv, entries, Some(map))
    }

    fn from_entries(
        root: &Path,
        mut entries: Vec<DatasetEntry>,
        av1_map: Option<Arc<VectorMap>>,
    ) -> Result<Dataset> {
        if entries.is_empty() {
            return Err(DataError::invalid(
                root.display().to_string(),
                "no scenarios found",
            ));
        }
        entries.sort_by(|a, b| sort_key(&a.id).cmp(&sort_key(&b.id)));
        if let Some(w) = entries.windows(2).find(|w| w[0].id == w[1].id) {
            return Err(DataError::invalid(
                root.display().to_string(),
                format!(
                    "scenario id {} appears twice: {} and {}",
                    w[0].id,
                    w[0].scenario_path.display(),
                    w[1].scenario_path.display()
                ),
            ));
        }
        Ok(Dataset {
            entries,
            skipped: Vec::new(),
            av1_map,
            map_reader: av2_map::read_log_map,
            parts: Vec::new(),
        })
    }

    /// The union of several datasets, entries in the order given (one dataset is returned as
    /// it is). Errors on an empty list, on an id present in two of them (the same folder given
    /// twice, say) and on Argoverse 1 datasets, whose shared city map is per dataset.
    pub fn concat(sets: Vec<Dataset>) -> Result<Dataset> {
        if sets.len() == 1 {
            return sets
                .into_iter()
                .next()
                .ok_or_else(|| DataError::invalid("dataset", "no dataset to combine"));
        }
        let parts: Vec<usize> = sets.iter().flat_map(Dataset::part_lengths).collect();
        let mut it = sets.into_iter();
        let Some(mut first) = it.next() else {
            return Err(DataError::invalid("dataset", "no dataset to combine"));
        };
        first.parts = parts;
        let mut seen: std::collections::HashSet<String> =
            first.entries.iter().map(|e| e.id.clone()).collect();
        for d in it {
            if first.av1_map.is_some() || d.av1_map.is_some() {
                return Err(DataError::invalid(
                    "dataset",
                    "Argoverse 1 datasets cannot be combined (each has its own city map)",
                ));
            }
            for e in d.entries {
                if !seen.insert(e.id.clone()) {
                    return Err(DataError::invalid(
                        "dataset",
                        format!(
                            "scenario id {} is in two of the datasets combined ({})",
                            e.id,
                            e.scenario_path.display()
                        ),
                    ));
                }
                first.entries.push(e);
            }
            first.skipped.extend(d.skipped);
        }
        Ok(first)
    }

    /// How many entries each dataset combined by [`Dataset::concat`] gave, in entry order
    /// (one part, the whole dataset, otherwise), so training can draw from each at its own
    /// share. Entries changed by hand after combining make it one part again.
    pub fn part_lengths(&self) -> Vec<usize> {
        if self.parts.iter().sum::<usize>() == self.entries.len() && !self.parts.is_empty() {
            self.parts.clone()
        } else {
            vec![self.entries.len()]
        }
    }

    /// Replaces the AV2 log-map reader (for maps in another format, a cache, or tests).
    pub fn with_map_reader(mut self, reader: MapReader) -> Dataset {
        self.map_reader = reader;
        self
    }

    /// Number of scenarios.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Reads scenario `i` and its map; an `i` past the end is an error.
    pub fn load(&self, i: usize) -> Result<Scenario> {
        let entry = self.entries.get(i).ok_or_else(|| {
            DataError::invalid(
                "dataset",
                format!("index {i} out of range ({} scenarios)", self.entries.len()),
            )
        })?;
        match entry.format {
            SourceFormat::Av1 => {
                let map = match &self.av1_map {
                    Some(m) => Arc::clone(m),
                    None => Arc::new(av1_xml::read_vector_map_xml(&entry.map_path)?),
                };
                av1_csv::read_av1_csv(&entry.scenario_path, AV1_NUM_OBSERVED, map)
            }
            SourceFormat::Av2 | SourceFormat::Memory => {
                let map = Arc::new((self.map_reader)(&entry.map_path)?);
                av2_scenario::read_scenario(&entry.scenario_path, map)
            }
        }
    }

    /// Reads the scenarios at `indices` in parallel (rayon), results in the order of `indices`.
    /// Holds all of them at once: pass chunks, or use [`Dataset::iter`], for a whole split.
    pub fn load_many(&self, indices: &[usize]) -> Vec<Result<Scenario>> {
        indices.par_iter().map(|&i| self.load(i)).collect()
    }

    /// Every scenario in order, read in parallel chunks of `chunk` (at least 1) so that at
    /// most `chunk` scenarios are in memory at once.
    pub fn iter(&self, chunk: usize) -> impl Iterator<Item = Result<Scenario>> + '_ {
        let chunk = chunk.max(1);
        let indices: Vec<usize> = (0..self.len()).collect();
        let chunks: Vec<Vec<usize>> = indices.chunks(chunk).map(<[usize]>::to_vec).collect();
        chunks.into_iter().flat_map(move |c| self.load_many(&c))
    }
}

/// Sort key: numeric ids by value (after non-numeric ones), the rest as strings.
fn sort_key(id: &str) -> (Option<u64>, &str) {
    (id.parse::<u64>().ok(), id)
}

fn list_dir(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| DataError::io(dir, e))? {
        out.push(entry.map_err(|e| DataError::io(dir, e))?.path());
    }
    out.sort();
    Ok(out)
}

fn is_scenario_parquet(p: &Path) -> bool {
    p.is_file()
        && p.extension().is_some_and(|e| e == "parquet")
        && p.file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with("scenario_"))
}

fn is_hidden(p: &Path) -> bool {
    p.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.starts_with('.'))
}

/// Files the tools themselves put at a dataset's top level (the simulator's config, a README),
/// which are not members.
fn is_dataset_side_file(p: &Path) -> bool {
    p.is_file()
        && p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
            matches!(
                n,
                "simulate_config.json" | "README.md" | "README" | "LICENSE"
            )
        })
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Entry for one AV2 parquet: id from `scenario_<id>.parquet`, map from its folder.
fn av2_entry(parquet: &Path) -> Result<DatasetEntry> {
    let s = stem(parquet);
    let id = s.strip_prefix("scenario_").unwrap_or(&s).to_string();
    let dir = match parquet.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let exact = dir.join(format!("log_map_archive_{id}.json"));
    let map_path = if exact.is_file() {
        exact
    } else {
        let maps: Vec<PathBuf> = list_dir(&dir)?
            .into_iter()
            .filter(|p| {
                p.is_file()
                    && p.extension().is_some_and(|e| e == "json")
                    && p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("log_map_archive_"))
            })
            .collect();
        match maps.as_slice() {
            [one] => one.clone(),
            [] => {
                return Err(DataError::invalid(
                    parquet.display().to_string(),
                    format!("no log_map_archive_*.json map in {}", dir.display()),
                ));
            }
            many => {
                let names: Vec<String> = many.iter().map(|p| stem(p)).collect();
                return Err(DataError::invalid(
                    parquet.display().to_string(),
                    format!(
                        "several map files and none is log_map_archive_{id}.json: {}",
                        names.join(", ")
                    ),
                ));
            }
        }
    };
    Ok(DatasetEntry {
        id,
        scenario_path: parquet.to_path_buf(),
        map_path,
        format: SourceFormat::Av2,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn memory_entry(id: &str) -> DatasetEntry {
        DatasetEntry {
            id: id.into(),
            scenario_path: PathBuf::from(format!("{id}.parquet")),
            map_path: PathBuf::from("map.json"),
            format: SourceFormat::Av2,
        }
    }

    fn memory_set(ids: &[&str]) -> Dataset {
        Dataset {
            entries: ids.iter().map(|id| memory_entry(id)).collect(),
            skipped: Vec::new(),
            av1_map: None,
            map_reader: av2_map::read_log_map,
            parts: Vec::new(),
        }
    }

    #[test]
    fn concat_keeps_every_entry_and_refuses_repeated_ids() {
        let d = Dataset::concat(vec![memory_set(&["a", "b"]), memory_set(&["c"])]).unwrap();
        let ids: Vec<&str> = d.entries.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(ids, ["a", "b", "c"]);
        assert_eq!(d.part_lengths(), [2, 1]);
        let nested = Dataset::concat(vec![d, memory_set(&["d", "e", "f"])]).unwrap();
        assert_eq!(nested.part_lengths(), [2, 1, 3]);
        assert_eq!(memory_set(&["x", "y"]).part_lengths(), [2]);
        let err = Dataset::concat(vec![memory_set(&["a"]), memory_set(&["a"])]).unwrap_err();
        assert!(err.to_string().contains("scenario id a"), "{err}");
        assert!(Dataset::concat(vec![]).is_err());
        assert_eq!(Dataset::concat(vec![memory_set(&["x"])]).unwrap().len(), 1);
    }

    #[test]
    fn ids_sort_numerically_after_non_numeric() {
        let mut ids = vec!["10", "2", "b", "a", "1"];
        ids.sort_by_key(|id| sort_key(id));
        assert_eq!(ids, ["a", "b", "1", "2", "10"]);
    }
}
