//! How a trained JAL-MTP turns its `N x K` candidates into the final forecasts: the selection
//! rule and the score temperature. Part of a run config (`JalMtpRunConfig::inference`), saved
//! in its `model` section beside the network's sizes (`model.selection`,
//! `model.score_temperature`), as every run since the two settings existed has saved them.
//! Choosing with it ([`InferenceConfig`]'s `select`) is `inference`'s, which re-exports it.

use serde::{Deserialize, Serialize};

use super::selection::Selection;
use crate::error::{ModelError, Result};

/// The final forecasts' rule and probabilities: what a run's validation, the temperature fit
/// and prediction choose with. The network's weights do not depend on it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct InferenceConfig {
    /// How the final forecasts are chosen among the `N x K` candidates
    /// ([`super::selection`]; the paper's plain top-k is [`Selection::TopK`]).
    pub selection: Selection,
    /// Temperature of the final probabilities (`score^(1/T)`, renormalised over the kept):
    /// 1 leaves the scores as they are; `jalmtp train` fits it on the validation set at the end
    /// of a run and stores it here.
    pub score_temperature: f32,
}

impl Default for InferenceConfig {
    fn default() -> Self {
        InferenceConfig {
            selection: Selection::default_rule(),
            score_temperature: 1.0,
        }
    }
}

impl InferenceConfig {
    /// This config with `selection` as its rule.
    pub fn with_selection(self, selection: Selection) -> Self {
        InferenceConfig { selection, ..self }
    }

    /// Checks the rule's parameters and the temperature (finite, > 0).
    pub fn validate(&self) -> Result<()> {
        if !(self.score_temperature.is_finite() && self.score_temperature > 0.0) {
            return Err(ModelError::Config(format!(
                "score_temperature must be finite and > 0 (got {})",
                self.score_temperature
            )));
        }
        self.selection.validate().map_err(ModelError::Config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_bad_values() {
        let d = InferenceConfig::default();
        assert_eq!(d.selection, Selection::KMedians);
        assert_eq!(d.score_temperature, 1.0);
        d.validate().unwrap();
        for t in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            let c = InferenceConfig {
                score_temperature: t,
                ..d
            };
            assert!(c.validate().is_err(), "{t}");
        }
        let c = d.with_selection(Selection::Nms { radius: -1.0 });
        assert!(c.validate().is_err());
    }
}
