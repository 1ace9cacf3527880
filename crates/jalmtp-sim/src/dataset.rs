//! Writing a simulated dataset in the official Argoverse 2 layout, in parallel and
//! deterministically: `<out>/<id>/scenario_<id>.parquet` + `<out>/<id>/log_map_archive_<id>.json`.

use std::path::{Path, PathBuf};

use jalmtp_data::DataError;
use jalmtp_data::formats::{av2_map, av2_scenario};
use rayon::prelude::*;

use crate::{Cause, SimConfig, SimError, SimMap, SimResult, map_index, scenario_id, simulate_on};

/// Counts over a written dataset (the multimodality shares of the issue).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct DatasetSummary {
    /// Scenarios written.
    pub scenarios: u64,
    /// Focal agents whose future leaves on a branch other than straight ahead.
    pub focal_branch: u64,
    /// Focal agents whose heading changes by more than 20 degrees over the future.
    pub focal_turn: u64,
    /// Focal agents slowing (>= 1.5 m/s) mainly because of a leader.
    pub focal_decel_leader: u64,
    /// Focal agents slowing mainly because of a signal or yielding.
    pub focal_decel_signal: u64,
    /// Focal agents slowing for another reason (curves, noise).
    pub focal_decel_other: u64,
    /// Tracks written, all categories.
    pub tracks: u64,
}

impl DatasetSummary {
    fn add(&mut self, o: &DatasetSummary) {
        self.scenarios += o.scenarios;
        self.focal_branch += o.focal_branch;
        self.focal_turn += o.focal_turn;
        self.focal_decel_leader += o.focal_decel_leader;
        self.focal_decel_signal += o.focal_decel_signal;
        self.focal_decel_other += o.focal_decel_other;
        self.tracks += o.tracks;
    }

    /// Adds one scenario's truth.
    pub fn count(&mut self, s: &jalmtp_data::Scenario, t: &crate::ScenarioTruth) {
        self.scenarios += 1;
        self.tracks += s.tracks.len() as u64;
        self.focal_branch += t.focal_branch as u64;
        self.focal_turn += t.focal_turn as u64;
        match t.focal_decel {
            Some(Cause::Leader) => self.focal_decel_leader += 1,
            Some(Cause::Signal | Cause::Yield) => self.focal_decel_signal += 1,
            Some(_) => self.focal_decel_other += 1,
            None => {}
        }
    }
}

/// Where scenario `id` goes under `out`.
pub fn scenario_paths(out: &Path, id: &str) -> (PathBuf, PathBuf) {
    let dir = out.join(id);
    (
        dir.join(format!("scenario_{id}.parquet")),
        dir.join(format!("log_map_archive_{id}.json")),
    )
}

fn write_one(
    cfg: &SimConfig,
    map: &SimMap,
    out: &Path,
    seed: u64,
    index: u64,
    map_copy_from: &mut Option<PathBuf>,
) -> SimResult<DatasetSummary> {
    let (scenario, truth) = simulate_on(cfg, map, seed, index)?;
    let id = scenario_id(seed, index);
    let (sp, mp) = scenario_paths(out, &id);
    let dir = out.join(&id);
    std::fs::create_dir_all(&dir).map_err(|e| DataError::io(&dir, e))?;
    av2_scenario::write_scenario(&scenario, &sp)?;
    // Scenarios sharing a map get byte-identical copies of its archive.
    match map_copy_from {
        Some(src) => {
            std::fs::copy(&*src, &mp).map_err(|e| DataError::io(&mp, e))?;
        }
        None => {
            av2_map::write_log_map(map.vector_map(), &mp)?;
            *map_copy_from = Some(mp);
        }
    }
    let mut s = DatasetSummary::default();
    s.count(&scenario, &truth);
    Ok(s)
}

/// Simulates scenarios `0..count` of dataset `seed` and writes them under `out` in the AV2
/// layout, plus `simulate_config.json` (config, seed, count, map label) for reproduction.
/// `user_map` replaces the procedural maps; `progress` is called once per scenario written.
/// Output is identical whatever the thread count.
pub fn write_dataset(
    cfg: &SimConfig,
    out: &Path,
    seed: u64,
    count: u64,
    user_map: Option<(&SimMap, &str)>,
    progress: &(dyn Fn() + Sync),
) -> SimResult<DatasetSummary> {
    cfg.validate()?;
    std::fs::create_dir_all(out).map_err(|e| DataError::io(out, e))?;
    let record = serde_json::json!({
        "seed": seed,
        "scenarios": count,
        "map": user_map.map(|(_, label)| label),
        "config": cfg,
    });
    let cfg_path = out.join("simulate_config.json");
    let text = serde_json::to_string_pretty(&record).map_err(|e| {
        SimError::Data(DataError::invalid(
            cfg_path.display().to_string(),
            e.to_string(),
        ))
    })?;
    std::fs::write(&cfg_path, text).map_err(|e| DataError::io(&cfg_path, e))?;
    let chunks: Vec<(u64, u64)> = match user_map {
        // One map for all: chunk only for parallelism.
        Some(_) => (0..count.div_ceil(16))
            .map(|c| (c * 16, ((c + 1) * 16).min(count)))
            .collect(),
        None => {
            let k = cfg.scenarios_per_map.max(1) as u64;
            (0..count.div_ceil(k))
                .map(|c| (c * k, ((c + 1) * k).min(count)))
                .collect()
        }
    };
    let parts: Vec<SimResult<DatasetSummary>> = chunks
        .par_iter()
        .map(|&(lo, hi)| {
            let owned;
            let map = match user_map {
                Some((m, _)) => m,
                None => {
                    owned = SimMap::procedural(cfg, seed, map_index(cfg, lo))?;
                    &owned
                }
            };
            let mut sum = DatasetSummary::default();
            let mut copy_from = None;
            for i in lo..hi {
                sum.add(&write_one(cfg, map, out, seed, i, &mut copy_from)?);
                progress();
            }
            Ok(sum)
        })
        .collect();
    let mut total = DatasetSummary::default();
    for p in parts {
        total.add(&p?);
    }
    Ok(total)
}
