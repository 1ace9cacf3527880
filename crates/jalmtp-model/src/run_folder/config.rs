//! The run config file's network and its JSON: [`Network`] (which network a run config
//! describes, its `model.network` key) and [`read_json`], what every reader of a
//! `config.json` (prediction, `--init`, resume) starts from.
//!
//! A run config's network is its `model.network` key: absent (every run folder written before
//! LaneGCN existed, and every JAL-MTP run since) or `"jalmtp"` is JAL-MTP, `"lanegcn"` is
//! LaneGCN. JAL-MTP's config is written exactly as before, so old run folders load and resume
//! unchanged.

use std::path::Path;

use super::error::{Result, TrainError};

/// The networks jalmtp trains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Network {
    /// JAL-MTP (docs/SPEC.md), the default.
    #[serde(rename = "jalmtp")]
    JalMtp,
    /// LaneGCN (Liang et al., ECCV 2020).
    #[serde(rename = "lanegcn")]
    LaneGcn,
}

impl Network {
    /// `"jalmtp"` or `"lanegcn"`, as configs and flags spell it.
    pub fn name(self) -> &'static str {
        match self {
            Network::JalMtp => "jalmtp",
            Network::LaneGcn => "lanegcn",
        }
    }

    /// The network of a run config's JSON (`model.network`; absent: JAL-MTP); `path` names the
    /// file in the error for any other value.
    pub fn of_config(value: &serde_json::Value, path: &Path) -> Result<Network> {
        match value.get("model").and_then(|m| m.get("network")) {
            None => Ok(Network::JalMtp),
            Some(serde_json::Value::String(s)) if s == "jalmtp" => Ok(Network::JalMtp),
            Some(serde_json::Value::String(s)) if s == "lanegcn" => Ok(Network::LaneGcn),
            Some(other) => Err(TrainError::UnknownNetwork {
                path: path.to_path_buf(),
                value: other.to_string(),
            }),
        }
    }

    /// The network of the run config file at `path`.
    pub fn of_config_file(path: &Path) -> Result<Network> {
        Self::of_config(&read_json(path)?, path)
    }
}

/// The JSON in the file at `path`.
pub(crate) fn read_json(path: &Path) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
    serde_json::from_str(&text).map_err(TrainError::json(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_network_is_read_from_the_model_part() {
        let p = Path::new("config.json");
        let of = |s: &str| Network::of_config(&serde_json::from_str(s).unwrap(), p);
        assert_eq!(of("{}").unwrap(), Network::JalMtp);
        assert_eq!(of(r#"{"model": {"hidden": 8}}"#).unwrap(), Network::JalMtp);
        assert_eq!(
            of(r#"{"model": {"network": "jalmtp"}}"#).unwrap(),
            Network::JalMtp
        );
        assert_eq!(
            of(r#"{"model": {"network": "lanegcn"}}"#).unwrap(),
            Network::LaneGcn
        );
        let e = of(r#"{"model": {"network": "tpcn"}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("config.json") && e.contains("tpcn"), "{e}");
    }
}
