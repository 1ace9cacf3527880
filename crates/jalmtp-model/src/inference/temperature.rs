//! The score temperature: its fit (how the kept forecasts' scores become probabilities,
//! [`probabilities`], is applied by [`super::selection::select`]; LaneGCN's `focal_top_k`
//! scales its own scores the same way in f64), its fit on validation scenarios ([`fit_temperature`] over the
//! [`TemperatureSample`]s of a [`ModelPredictor`]), and its fit at the end of a training run into
//! the best checkpoint's config (`fit_best_temperature`, [`store_temperature`]).

use std::path::{Path, PathBuf};

use jalmtp_data::Dataset;
use jalmtp_data::Scenario;
use jalmtp_data::features::{ActorMapFeatures, ScenarioFeatures};
use rayon::prelude::*;

use super::ModelPredictor;
use super::config::InferenceConfig;
use super::featurize::{featurize, featurize_actor_map};
use super::model_predictor::{Net, PREDICT_BATCH, RunConfigOf, read_config};
use super::selection::probabilities;
use crate::run_folder::{CHECKPOINT_CONFIG, Result, RunDir, TrainError, rewrite_checkpoint_file};

/// One scenario's sample for the temperature fit: the kept forecasts' raw probabilities and
/// the index of the one that ends nearest the ground truth.
pub type TemperatureSample = (Vec<f32>, usize);

/// A score temperature fitted at the end of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct FittedTemperature {
    /// The temperature stored.
    pub value: f32,
    /// Validation scenarios it was fitted on.
    pub scenarios: usize,
    /// The `config.json` it was stored in.
    pub config_path: PathBuf,
}

/// The temperature that minimises the mean negative log-likelihood of the best kept forecast
/// (the one closest to the ground truth), over `(scores of the kept, index of the best)` pairs
/// of validation scenarios: a grid over `[0.05, 20]` in log steps, then a finer one around its
/// best. Returns 1 when there is nothing to fit on.
pub fn fit_temperature(samples: &[(Vec<f32>, usize)]) -> f32 {
    if samples.is_empty() {
        return 1.0;
    }
    let nll = |t: f32| -> f64 {
        samples
            .iter()
            .map(|(s, best)| {
                let p = probabilities(s, t);
                -f64::from(p.get(*best).copied().unwrap_or(0.0).max(1e-12)).ln()
            })
            .sum::<f64>()
            / samples.len() as f64
    };
    let grid = |lo: f64, hi: f64, n: usize| -> f32 {
        let mut best = (f64::INFINITY, 1.0f32);
        for i in 0..=n {
            let t = (lo.ln() + (hi.ln() - lo.ln()) * i as f64 / n as f64).exp() as f32;
            let v = nll(t);
            if v < best.0 {
                best = (v, t);
            }
        }
        best.1
    };
    let coarse = f64::from(grid(0.05, 20.0, 60));
    grid(coarse / 1.2, coarse * 1.2, 20)
}

/// Validation scenarios featurised at a time for the temperature fit.
const TEMPERATURE_CHUNK: usize = 512;

/// Fits the score temperature of the run's best checkpoint (either network) on the first
/// `max_val` scenarios of `val` (all when `None`), on `device`, and stores it in that
/// checkpoint's config; `None` when there is no best checkpoint.
pub(crate) fn fit_best_temperature(
    run: &Path,
    val: &Dataset,
    max_val: Option<usize>,
    device: &burn::tensor::Device,
) -> Result<Option<FittedTemperature>> {
    let Some(best) = RunDir::new(run).best().resolve() else {
        return Ok(None);
    };
    let n = max_val.unwrap_or(val.len()).min(val.len());
    let predictor = ModelPredictor::load_on(&best.dir, device)?;
    // Chunk by chunk, so that memory does not grow with the validation set (the features of
    // an Argoverse-sized one are gigabytes; the samples are a few numbers a scenario). A
    // scenario that cannot be read or featurised is skipped here as the loader skips it.
    let mut samples = Vec::new();
    let mut scenarios = 0;
    for start in (0..n).step_by(TEMPERATURE_CHUNK) {
        let chunk: Vec<_> = (start..(start + TEMPERATURE_CHUNK).min(n))
            .into_par_iter()
            .filter_map(|i| val.load(i).ok())
            .collect();
        let (chunk_samples, featurised) = predictor.temperature_samples_of(&chunk)?;
        scenarios += featurised;
        samples.extend(chunk_samples);
    }
    let value = fit_temperature(&samples);
    store_temperature(&best.dir, value)?;
    Ok(Some(FittedTemperature {
        value,
        scenarios,
        config_path: best.config_path(),
    }))
}

impl ModelPredictor {
    /// The score temperature that makes this JAL-MTP's final probabilities best calibrated on
    /// `feats` (validation scenarios with ground truth at the last step; the others are
    /// skipped): the minimiser of the mean negative log-likelihood of the kept forecast
    /// closest to the ground truth at the last step ([`fit_temperature`]),
    /// with the model's selection rule. 1 when no scenario has ground truth.
    pub fn fit_temperature(&self, feats: &[ScenarioFeatures]) -> Result<f32> {
        let samples = self.temperature_samples(feats)?;
        Ok(fit_temperature(&samples))
    }

    /// What [`Self::fit_temperature`] fits, per scenario of `feats` with ground truth at the
    /// last step: the kept forecasts' raw scores (temperature 1) and which of them ends
    /// closest to the ground truth. A few numbers a scenario, so a large validation set can be
    /// featurised and reduced chunk by chunk, the samples collected, and fitted once.
    pub fn temperature_samples(
        &self,
        feats: &[ScenarioFeatures],
    ) -> Result<Vec<TemperatureSample>> {
        let (model, config, features) = self.jalmtp("fitting on lane-proposal features")?;
        let (k, t) = (self.k, config.model.fut_len);
        // The run's rule at temperature 1: the raw scores the fit scales.
        let raw = InferenceConfig {
            score_temperature: 1.0,
            ..config.inference
        };
        let mut samples = Vec::new();
        for chunk in feats.chunks(PREDICT_BATCH) {
            let (batch, tr, pr) = Self::forward_top_k(model, config, &raw, features, k, chunk)?;
            collect_samples(
                &mut samples,
                &batch.future,
                &batch.future_mask,
                &tr,
                &pr,
                (batch.batch_size, k, t),
            );
        }
        Ok(samples)
    }

    /// [`Self::temperature_samples`] for either network on `scenarios` (featurised here; one
    /// that cannot be featurised is skipped, as the training loader skips it): the samples
    /// and the number of scenarios featurised.
    pub fn temperature_samples_of(
        &self,
        scenarios: &[Scenario],
    ) -> Result<(Vec<TemperatureSample>, usize)> {
        match &self.net {
            Net::JalMtp { features, .. } => {
                let feats: Vec<ScenarioFeatures> = scenarios
                    .par_iter()
                    .filter_map(|s| featurize(s, features).ok())
                    .collect();
                Ok((self.temperature_samples(&feats)?, feats.len()))
            }
            Net::LaneGcn { model, config } => {
                let feats: Vec<ActorMapFeatures> = scenarios
                    .par_iter()
                    .filter_map(|s| featurize_actor_map(s, &config.feature_config()).ok())
                    .collect();
                let (k, t) = (self.k, config.model.fut_len);
                let model = (**model).clone().with_temperature(1.0);
                let mut samples = Vec::new();
                for chunk in feats.chunks(PREDICT_BATCH) {
                    let f = Self::lanegcn_top_k(&model, config, k, chunk)?;
                    collect_samples(
                        &mut samples,
                        &f.future,
                        &f.future_mask,
                        &f.trajectories,
                        &f.probabilities,
                        (chunk.len(), k, t),
                    );
                }
                Ok((samples, feats.len()))
            }
        }
    }

    /// The score temperature of either network fitted on `scenarios`
    /// ([`Self::temperature_samples_of`]): the temperature and the number of scenarios it was
    /// fitted on.
    pub fn fit_temperature_on(&self, scenarios: &[Scenario]) -> Result<(f32, usize)> {
        let (samples, n) = self.temperature_samples_of(scenarios)?;
        Ok((fit_temperature(&samples), n))
    }
}

/// Appends `(kept probabilities, index of the kept forecast nearest the truth at the last
/// step)` of every scenario of a batch with ground truth at its last step; `dims` = `(B, k,
/// T_f)`.
fn collect_samples(
    samples: &mut Vec<TemperatureSample>,
    future: &[f32],
    future_mask: &[f32],
    tr: &[f32],
    pr: &[f32],
    dims: (usize, usize, usize),
) {
    let (batch, k, t) = dims;
    for b in 0..batch {
        if future_mask[b * t + t - 1] <= 0.0 {
            continue;
        }
        let g = &future[(b * t + t - 1) * 2..(b * t + t) * 2];
        let fde = |m: usize| {
            let i = ((b * k + m) * t + t - 1) * 2;
            (tr[i] - g[0]).hypot(tr[i + 1] - g[1])
        };
        let best = (0..k)
            .min_by(|&x, &y| fde(x).total_cmp(&fde(y)))
            .unwrap_or(0);
        samples.push((pr[b * k..(b + 1) * k].to_vec(), best));
    }
}

/// Stores `temperature` as the score temperature in the config of the checkpoint folder
/// `checkpoint` (its `config.json`, rewritten atomically; the run's own `config.json`, which
/// `--resume` compares against, is left alone). Either network.
pub fn store_temperature(checkpoint: &Path, temperature: f32) -> Result<()> {
    let path = checkpoint.join(CHECKPOINT_CONFIG);
    let invalid = |e: TrainError| TrainError::CheckpointConfig {
        path: path.clone(),
        source: Box::new(e),
    };
    let json = match read_config(&path)? {
        RunConfigOf::JalMtp(mut cfg) => {
            cfg.inference.score_temperature = temperature;
            cfg.validate().map_err(invalid)?;
            serde_json::to_string_pretty(&cfg)
        }
        RunConfigOf::LaneGcn(mut cfg) => {
            cfg.model.score_temperature = temperature;
            cfg.check().map_err(invalid)?;
            serde_json::to_string_pretty(&cfg)
        }
    }
    .map_err(TrainError::json(&path))?;
    rewrite_checkpoint_file(checkpoint, CHECKPOINT_CONFIG, json.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn probabilities_follow_the_temperature() {
        let p = probabilities(&[0.6, 0.3, 0.1], 1.0);
        assert!((p[0] - 0.6).abs() < 1e-6 && (p[2] - 0.1).abs() < 1e-6);
        let sharp = probabilities(&[0.6, 0.3, 0.1], 0.5);
        // (0.36, 0.09, 0.01) / 0.46
        assert!((sharp[0] - 0.36 / 0.46).abs() < 1e-6, "{sharp:?}");
        let flat = probabilities(&[0.6, 0.3, 0.1], 1e6);
        assert!(flat.iter().all(|v| (v - 1.0 / 3.0).abs() < 1e-4));
        assert_eq!(probabilities(&[0.0, 0.0], 1.0), vec![0.5, 0.5]);
        let tiny = probabilities(&[1e-20, 1e-25], 0.05);
        assert!((tiny[0] - 1.0).abs() < 1e-6, "no underflow: {tiny:?}");
    }

    #[test]
    fn fitted_temperature_sharpens_an_underconfident_model() {
        // The first forecast is the best 90% of the time but gets only 40%: T < 1 helps.
        let mut samples = Vec::new();
        for i in 0..100 {
            samples.push((vec![0.4, 0.3, 0.3], if i < 90 { 0 } else { 1 }));
        }
        let t = fit_temperature(&samples);
        assert!(t < 0.5, "{t}");
        let p = probabilities(&[0.4, 0.3, 0.3], t);
        assert!((p[0] - 0.9).abs() < 0.03, "{p:?}");
        assert_eq!(fit_temperature(&[]), 1.0);
    }
}
