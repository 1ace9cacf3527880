//! A run's [`InferenceConfig`] (the selection rule and the score temperature, defined with the
//! run config in `crate::run_config` and re-exported here under its old path) and how it
//! chooses a network output's final forecasts ([`InferenceConfig::select`]).

pub use crate::run_config::InferenceConfig;

use super::selection::Selected;
use crate::error::Result;
use crate::network::Output;

impl InferenceConfig {
    /// The final `k` forecasts of `out` by this rule and temperature
    /// ([`super::selection::select`]).
    pub fn select(&self, out: &Output, k: usize) -> Result<Selected> {
        super::selection::select(out, k, self.selection, self.score_temperature)
    }
}
