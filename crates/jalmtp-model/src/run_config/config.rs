//! The training configuration and the run configuration saved as `RUN_DIR/config.json`.

use super::inference::InferenceConfig;
use super::schedule::LrSchedule;
use crate::run_folder::TrainConfigError;

/// Hyper-parameters of a training run (defaults: docs/SPEC.md#sizes-and-defaults).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Epoch budget (`None` with `minutes`: train until the time budget runs out).
    pub epochs: Option<usize>,
    /// Wall-clock budget in minutes (checked between steps); training stops at whichever of
    /// `epochs` and `minutes` comes first.
    pub minutes: Option<f64>,
    /// Stop after this many optimizer steps in total (smoke tests, benchmarks); like the time
    /// budget it may stop mid-epoch, and `--resume` continues from there.
    pub max_steps: Option<u64>,
    /// Scenarios per batch.
    pub batch_size: usize,
    /// Adam base learning rate.
    pub lr: f64,
    /// Adam beta 1.
    pub beta1: f32,
    /// Adam beta 2.
    pub beta2: f32,
    /// Adam epsilon (PyTorch's default 1e-8, not burn's 1e-5, so runs compare with the twin).
    pub epsilon: f32,
    /// Clip the global L2 norm of all gradients to this value (PyTorch `clip_grad_norm_`);
    /// `None` disables clipping.
    pub grad_clip_norm: Option<f32>,
    /// Learning-rate schedule.
    pub schedule: LrSchedule,
    /// Seed of the model init and of every epoch's shuffle.
    pub seed: u64,
    /// Drop the last incomplete batch of an epoch (keeps the batch size constant).
    pub drop_last: bool,
    /// Validate every this many epochs (and at the end).
    pub val_every_epochs: usize,
    /// Use at most this many validation scenarios (the first ones, in index order).
    pub max_val_scenarios: Option<usize>,
    /// Use at most this many training scenarios (the first ones, before shuffling).
    pub max_train_scenarios: Option<usize>,
    /// Load and featurise the next batch on a thread while the current one trains.
    pub prefetch: bool,
    /// Parts each batch is split into, each with its own autodiff graph, run side by side on
    /// up to one thread each (JAL-MTP: `step::gradients_in_parts`). A property of the run, not
    /// of the machine: the same number gives the same weights on any number of threads. A
    /// batch smaller than `parts` is split into one part per scenario.
    ///
    /// `None` (the default): the machine's, [`TrainConfig::machine_parts`], fixed when the run
    /// starts. `training::train_jalmtp` writes the number into the run's `config.json`, so a
    /// resumed run, or the same config on a machine with more cores, keeps it.
    pub parts: Option<usize>,
    /// Shares of each epoch drawn from each training folder, one per `--data` folder in order
    /// (`[1, 1]`: half from each, whatever their sizes; `None`: in proportion to their sizes).
    /// Fine-tuning on a few real scenes keeps what pre-training learned when simulated scenes
    /// stay in every batch (BENCHMARKS.md, "Real roads").
    pub data_shares: Option<Vec<f64>>,
    /// WiSE-FT (Wortsman et al., CVPR 2022) for a run started from other weights (`--init`):
    /// at the end the best checkpoint's weights become `(1 - a) * init + a * fine-tuned`,
    /// parameter by parameter, with `a` this number in (0, 1] (1: the fine-tuned weights).
    /// Fine-tuning on a few hundred scenes of one city learns the city; the interpolation keeps
    /// most of the pre-trained model's skill elsewhere (BENCHMARKS.md, "Real roads").
    pub init_interpolation: Option<f64>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            epochs: Some(30),
            minutes: None,
            max_steps: None,
            batch_size: 32,
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
            grad_clip_norm: Some(5.0),
            schedule: LrSchedule::default(),
            seed: 0,
            drop_last: false,
            val_every_epochs: 1,
            max_val_scenarios: None,
            max_train_scenarios: None,
            prefetch: true,
            parts: None,
            data_shares: None,
            init_interpolation: None,
        }
    }
}

impl TrainConfig {
    /// Adam with this config's betas and epsilon (the learning rate is given per step, the
    /// clipping applied before it: `training::clip_global_norm`).
    pub fn adam(&self) -> burn::optim::ModuleOptimizer {
        burn::optim::AdamConfig::new()
            .with_beta_1(self.beta1)
            .with_beta_2(self.beta2)
            .with_epsilon(self.epsilon)
            .init()
    }

    /// How many parts a batch is split into on `device` when the config does not say: one per
    /// rayon thread on the CPU (each part's graph runs on its own core; at most `batch_size`),
    /// 1 on a GPU (one graph a batch keeps the device's queue full).
    pub fn machine_parts(&self, device: &burn::tensor::Device) -> usize {
        if crate::device::is_cpu(device) {
            rayon::current_num_threads().clamp(1, self.batch_size.max(1))
        } else {
            1
        }
    }

    /// The parts of this run on `device`: `parts` when set, else [`Self::machine_parts`].
    pub fn parts_on(&self, device: &burn::tensor::Device) -> usize {
        self.parts.unwrap_or_else(|| self.machine_parts(device))
    }

    /// Checks the values, naming the offending field.
    pub fn validate(&self) -> Result<(), TrainConfigError> {
        let bad = |field, message| Err(TrainConfigError { field, message });
        if self.epochs.is_none() && self.minutes.is_none() {
            return bad(
                "epochs",
                "set epochs or minutes (a run needs a budget)".into(),
            );
        }
        if self.epochs == Some(0) {
            return bad("epochs", "epochs must be >= 1".into());
        }
        if let Some(m) = self.minutes
            && !(m.is_finite() && m > 0.0)
        {
            return bad("minutes", format!("minutes must be > 0, got {m}"));
        }
        if self.batch_size == 0 {
            return bad("batch_size", "batch_size must be >= 1".into());
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad("lr", format!("lr must be > 0, got {}", self.lr));
        }
        if !(0.0..1.0).contains(&self.beta1) || !(0.0..1.0).contains(&self.beta2) {
            return bad("beta1", "beta1 and beta2 must be in [0, 1)".into());
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return bad(
                "epsilon",
                format!("epsilon must be > 0, got {}", self.epsilon),
            );
        }
        if let Some(c) = self.grad_clip_norm
            && !(c.is_finite() && c > 0.0)
        {
            return bad(
                "grad_clip_norm",
                format!("grad_clip_norm must be > 0, got {c}"),
            );
        }
        if self.parts == Some(0) {
            return bad("parts", "parts must be >= 1".into());
        }
        if let Some(shares) = &self.data_shares
            && let Err(message) = check_shares(&vec![1; shares.len()], shares)
        {
            return bad("data_shares", message);
        }
        if let Some(a) = self.init_interpolation
            && !(a > 0.0 && a <= 1.0)
        {
            return bad(
                "init_interpolation",
                format!("init_interpolation must be in (0, 1], got {a}"),
            );
        }
        if self.val_every_epochs == 0 {
            return bad("val_every_epochs", "val_every_epochs must be >= 1".into());
        }
        self.schedule
            .validate(self.epochs)
            .map_err(|message| TrainConfigError {
                field: "schedule",
                message,
            })
    }
}

/// Errors unless `shares` fit training parts of `lens` items, what `training::Mix` draws each
/// epoch by: one share per part, finite and >= 0, not all 0, and none for a part with no items.
/// The message says what is wrong.
pub(crate) fn check_shares(lens: &[usize], shares: &[f64]) -> Result<(), String> {
    if lens.len() != shares.len() {
        return Err(format!(
            "{} share(s) for {} training part(s) (one per --data folder)",
            shares.len(),
            lens.len()
        ));
    }
    if let Some(s) = shares.iter().find(|s| !(s.is_finite() && **s >= 0.0)) {
        return Err(format!("shares must be finite and >= 0, got {s}"));
    }
    let sum: f64 = shares.iter().sum();
    if sum <= 0.0 {
        return Err("shares must not all be 0".into());
    }
    if let Some(i) = (0..lens.len()).find(|&i| lens[i] == 0 && shares[i] > 0.0) {
        return Err(format!("part {i} has a share but no items"));
    }
    Ok(())
}

/// Everything that made a run, saved as `config.json` beside the weights: the protocol, the
/// model config, the feature settings, the training config and how the trained network's
/// final forecasts are chosen (one struct, so a checkpoint can always be reloaded with the
/// config that produced it).
///
/// Each part may be left out of a `--config` file, and each part merges field by field over
/// the run's base (today's defaults at the protocol, or the `--init` run's config). The
/// lengths come from `protocol` alone. `F` is the network's features section: JAL-MTP's
/// settings (the default; its sizes and the proposals' horizon are not stored but derived from
/// the model, `JalMtpRunConfig::feature_config`) or LaneGCN's actor and lane-node settings (its
/// lengths and dilations likewise the model's, `LaneGcnRunConfig::feature_config`). `I` is
/// JAL-MTP's [`InferenceConfig`] (LaneGCN has none:
/// [`NoInference`]).
///
/// On disk (`config.json`) the inference settings sit in the `model` object beside the
/// network's own keys (`model.selection`, `model.score_temperature`), where every run
/// folder, checkpoint and hand-written config has them (the private `RunConfigFile` is that
/// layout).
#[derive(Debug, Clone, PartialEq)]
pub struct RunConfig<M, F = jalmtp_data::features::FeatureSettings, I = InferenceConfig> {
    /// The benchmark protocol whose lengths the network has; `None` only for networks built
    /// in code with lengths of no protocol (tests with a few steps). A config saved before the
    /// field existed gets the protocol of its lengths on load.
    pub protocol: Option<jalmtp_data::Protocol>,
    /// Network configuration (the one source of every size).
    pub model: M,
    /// The feature extraction's own settings (JAL-MTP: radii, heading steps, proposal
    /// spacing; LaneGCN: its boxes, caps and relations).
    pub features: F,
    /// Training hyper-parameters.
    pub training: TrainConfig,
    /// How the trained network's final forecasts are chosen (saved in the `model` object).
    pub inference: I,
}

/// The inference settings of a network that has none (LaneGCN: its score temperature is part
/// of its model config). Adds no key to the `model` object.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct NoInference {}

/// A [`RunConfig`] as `config.json` lays it out: the inference settings flattened into the
/// `model` object.
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RunConfigFile<Mo, F> {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    protocol: Option<jalmtp_data::Protocol>,
    #[serde(default)]
    model: Option<Mo>,
    #[serde(default)]
    features: F,
    #[serde(default)]
    training: TrainConfig,
}

/// The `model` object written: the network's keys, then the inference settings'.
#[derive(serde::Serialize)]
struct ModelOut<'a, M, I> {
    #[serde(flatten)]
    network: &'a M,
    #[serde(flatten)]
    inference: &'a I,
}

impl<M, F, I> RunConfig<M, F, I> {
    /// Errors unless the network's `(observed, future)` steps are its protocol's, naming each
    /// length that differs and the protocol's (a run of no protocol passes).
    pub(crate) fn check_protocol_lengths(
        &self,
        (obs_len, fut_len): (usize, usize),
    ) -> crate::run_folder::Result<()> {
        let Some(p) = self.protocol else {
            return Ok(());
        };
        let bad: Vec<String> = [
            ("model.obs_len", obs_len, p.obs_len()),
            ("model.fut_len", fut_len, p.fut_len()),
        ]
        .iter()
        .filter(|(_, a, b)| a != b)
        .map(|(n, a, b)| format!("{n} {a}, but protocol {p} has {b}"))
        .collect();
        if bad.is_empty() {
            Ok(())
        } else {
            Err(crate::run_folder::TrainError::ConfigMismatch { fields: bad })
        }
    }
}

impl<M, F, I> serde::Serialize for RunConfig<M, F, I>
where
    M: serde::Serialize,
    F: serde::Serialize,
    I: serde::Serialize,
{
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        RunConfigFile {
            protocol: self.protocol,
            model: Some(ModelOut {
                network: &self.model,
                inference: &self.inference,
            }),
            features: &self.features,
            training: self.training.clone(),
        }
        .serialize(serializer)
    }
}

impl<'de, M, F, I> serde::Deserialize<'de> for RunConfig<M, F, I>
where
    M: serde::de::DeserializeOwned + Default,
    F: serde::Deserialize<'de> + Default,
    I: serde::Serialize + serde::de::DeserializeOwned + Default,
{
    /// The `model` object is split: the inference settings' keys (those `I` serialises to)
    /// are taken out for `I`, the rest is the network's, so a network config that refuses
    /// unknown keys (LaneGCN's) still refuses a misspelt one.
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let file = RunConfigFile::<serde_json::Value, F>::deserialize(deserializer)?;
        let (model, inference) = match file.model {
            None => (M::default(), I::default()),
            Some(serde_json::Value::Object(mut all)) => {
                let keys = match serde_json::to_value(I::default()).map_err(D::Error::custom)? {
                    serde_json::Value::Object(o) => o.keys().cloned().collect(),
                    _ => Vec::new(),
                };
                let mut own = serde_json::Map::new();
                for key in keys {
                    if let Some(v) = all.remove(&key) {
                        own.insert(key, v);
                    }
                }
                let inference = serde_json::from_value(serde_json::Value::Object(own))
                    .map_err(D::Error::custom)?;
                let model = serde_json::from_value(serde_json::Value::Object(all))
                    .map_err(D::Error::custom)?;
                (model, inference)
            }
            Some(other) => {
                return Err(D::Error::custom(format!(
                    "model: expected an object, got {other}"
                )));
            }
        };
        Ok(RunConfig {
            protocol: file.protocol,
            model,
            features: file.features,
            training: file.training,
            inference,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_match_model_md() {
        let c = TrainConfig::default();
        assert!(c.validate().is_ok());
        assert_eq!(c.batch_size, 32);
        assert_eq!(c.lr, 1e-3);
        assert_eq!(c.grad_clip_norm, Some(5.0));
    }

    #[test]
    fn invalid_values_are_named() {
        let mut c = TrainConfig {
            batch_size: 0,
            ..TrainConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "batch_size");
        c.batch_size = 4;
        c.epochs = None;
        assert!(c.validate().unwrap_err().to_string().contains("budget"));
        c.minutes = Some(-1.0);
        assert_eq!(c.validate().unwrap_err().field, "minutes");
        c.minutes = Some(1.0);
        c.lr = f64::NAN;
        assert_eq!(c.validate().unwrap_err().field, "lr");
    }

    #[test]
    fn unknown_fields_are_rejected() {
        let e = serde_json::from_str::<TrainConfig>(r#"{"batch_sise": 3}"#).unwrap_err();
        assert!(e.to_string().contains("batch_sise"));
        let c: TrainConfig = serde_json::from_str(r#"{"batch_size": 3}"#).unwrap();
        assert_eq!(c.batch_size, 3);
        assert_eq!(c.lr, 1e-3);
    }
}
