//! The run config saved as `RUN_DIR/config.json` and read back by prediction, `--init` and
//! resume: [`RunConfig`] with its on-disk layout, the training part ([`TrainConfig`],
//! [`LrSchedule`]), each network's run config ([`JalMtpRunConfig`], [`LaneGcnRunConfig`]: their
//! defaults, checks, feature configs and the reading of a saved config) and the inference part
//! JAL-MTP's holds ([`InferenceConfig`], the [`Selection`] rule and its spellings).
//!
//! It sits between `run_folder` (the folder's format, which it reads through) and `inference`
//! (which loads run configs through it): it imports neither `inference` nor `training`.
//! What only training does with a run config (a hand-written `--config` over a base, `--init`,
//! batch parts, the entries) stays in `training`; how a rule chooses the final forecasts stays
//! in `inference`. Both re-export these names under their old paths (`training::RunConfig`,
//! `inference::InferenceConfig`, ...).

mod config;
mod inference;
mod jalmtp;
mod lanegcn;
mod schedule;
pub mod selection;

pub use config::{NoInference, RunConfig, TrainConfig};
pub use inference::InferenceConfig;
pub use jalmtp::{DERIVED_KEYS, JalMtpRunConfig};
pub use lanegcn::{LANEGCN_DERIVED_KEYS, LaneGcnRunConfig};
pub use schedule::LrSchedule;
pub use selection::{ParseSelectionError, SELECTION_SPELLINGS, Selection, SelectionSpelling};

pub(crate) use config::check_shares;
pub(crate) use jalmtp::ensure_jalmtp;

/// The value at a dotted `key` of a JSON object, if any.
pub(crate) fn get_path<'a>(
    value: &'a serde_json::Value,
    key: &str,
) -> Option<&'a serde_json::Value> {
    key.split('.').try_fold(value, |v, k| v.get(k))
}
