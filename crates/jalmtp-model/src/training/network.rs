//! What every command needs of a run config ([`NetworkRunConfig`]), so one code path serves
//! JAL-MTP and LaneGCN, and the field-by-field `--config` overlay both networks' configs use.
//! Which network a run config describes is [`Network`] (`crate::run_folder`, the run folder's
//! format).

use std::path::{Path, PathBuf};

use jalmtp_data::{Dataset, Protocol};

use super::options::{TrainOptions, TrainReport};
use super::train_loop::TrainObserver;
use crate::run_config::{RunConfig, TrainConfig, get_path};
use crate::run_folder::{Network, Result, TrainError, read_json};

/// What `jalmtp train`, the demo and the experiment need of a network's run config.
pub trait NetworkRunConfig: Clone + PartialEq + serde::Serialize + Sized {
    /// The network.
    const NETWORK: Network;
    /// Today's defaults at `protocol`: the network's default sizes at the protocol's lengths.
    fn for_protocol(protocol: Protocol) -> Self;
    /// The defaults of `jalmtp train` without `--config` or `--protocol` (Argoverse 1).
    fn defaults() -> Self {
        Self::for_protocol(Protocol::default())
    }
    /// This config at `protocol`: the network's lengths (and its features') set from it.
    fn with_protocol(self, protocol: Protocol) -> Self;
    /// The benchmark protocol of the run (`None`: lengths of no protocol, tests only).
    fn protocol(&self) -> Option<Protocol>;
    /// The network's `(observed, future)` steps.
    fn lengths(&self) -> (usize, usize);
    /// A hand-written `--config` file over `base` (every section merges field by field; the
    /// protocol is `protocol`, the command's flag, else the file's, else `base`'s).
    fn read_over(path: &Path, base: &Self, protocol: Option<Protocol>) -> Result<Self> {
        Self::read_over_value(read_json(path)?, path, base, protocol)
    }
    /// [`Self::read_over`] of JSON already parsed from `path` (named in errors).
    fn read_over_value(
        value: serde_json::Value,
        path: &Path,
        base: &Self,
        protocol: Option<Protocol>,
    ) -> Result<Self>;
    /// A hand-written `--config` file over today's defaults at `protocol`, else at the file's
    /// `protocol`, else at Argoverse 1.
    fn read(path: &Path, protocol: Option<Protocol>) -> Result<Self> {
        Self::read_over(
            path,
            &Self::for_protocol(protocol.unwrap_or_default()),
            protocol,
        )
    }
    /// A config jalmtp saved (a run folder's or a checkpoint's `config.json`).
    fn read_saved(path: &Path) -> Result<Self>;
    /// Each part's checks and the model-features-protocol agreement (each run config's own
    /// `validate` / `check`, in `crate::run_config`, what `inference` checks a loaded config with).
    fn validate(&self) -> Result<()>;
    /// The training part.
    fn training(&self) -> &TrainConfig;
    /// The training part, to change.
    fn training_mut(&mut self) -> &mut TrainConfig;
    /// Whether `other` has the same protocol, network and features settings (a resumed run
    /// keeps them).
    fn same_model_and_features(&self, other: &Self) -> bool;
    /// The weight-shaping fields in which `other` differs (empty: the weights fit).
    fn weight_shape_differences(&self, other: &Self) -> Vec<String>;
    /// The parts a batch's gradients are computed in on `device` (`training.parts`, else the
    /// machine's); `None` for a network that computes each batch in one graph whatever the
    /// setting (LaneGCN).
    fn batch_parts(&self, device: &burn::tensor::Device) -> Option<usize>;
    /// The run config and weights file of a run folder or checkpoint to start a new run from
    /// (`--init`), the score temperature reset to 1 and no init interpolation of its own.
    fn init_from(path: &Path) -> Result<(Self, PathBuf)>;
    /// Trains with this config on `train`, validating on `val`, into the run folder `out` (the
    /// one entry per network: loaders, loop, temperature fit).
    fn train(
        &self,
        train: Dataset,
        val: Dataset,
        out: &Path,
        options: &TrainOptions,
        observer: &mut dyn TrainObserver,
    ) -> Result<TrainReport>;
}

/// A hand-written run config's JSON `value` (read from `path`, named in errors) merged field by
/// field over `base`, what both networks' [`NetworkRunConfig::read_over_value`] do: refused
/// unless it is an object that passes the network's own `checks` and sets none of its
/// `derived` keys (those that follow from another setting, each with where it comes from). The
/// protocol is `protocol` (the command's flag), else the file's, else `base`'s, and sets the
/// lengths before the merge.
pub(super) fn merge_over<M, F, I>(
    mut value: serde_json::Value,
    path: &Path,
    base: &RunConfig<M, F, I>,
    protocol: Option<Protocol>,
    derived: &[(&'static str, &'static str)],
    checks: impl FnOnce(&serde_json::Value) -> Result<()>,
) -> Result<RunConfig<M, F, I>>
where
    RunConfig<M, F, I>: NetworkRunConfig + serde::de::DeserializeOwned,
{
    let json_error = TrainError::json(path);
    if !value.is_object() {
        return Err(json_error(serde::de::Error::custom(format!(
            "expected an object with any of protocol, model, features, training; got {value}"
        ))));
    }
    checks(&value)?;
    if let Some(&(key, from)) = derived
        .iter()
        .find(|(key, _)| get_path(&value, key).is_some())
    {
        return Err(TrainError::DerivedKey {
            path: path.to_path_buf(),
            key,
            from,
        });
    }
    let chosen = take_protocol(&mut value, path, protocol, base.protocol)?;
    let base = match chosen {
        Some(p) => base.clone().with_protocol(p),
        None => base.clone(),
    };
    let mut merged = serde_json::to_value(&base).map_err(&json_error)?;
    jalmtp_data::overlay::overlay(&mut merged, &value);
    let mut cfg: RunConfig<M, F, I> = serde_json::from_value(merged).map_err(&json_error)?;
    cfg.protocol = chosen;
    Ok(cfg)
}

/// Takes the `protocol` key out of a hand-written run config's JSON `value` (read from
/// `path`) and returns the run's protocol: `flag` (the command's), else the file's, else
/// `base`'s; a flag and a file that disagree are refused, naming both.
fn take_protocol(
    value: &mut serde_json::Value,
    path: &Path,
    flag: Option<jalmtp_data::Protocol>,
    base: Option<jalmtp_data::Protocol>,
) -> Result<Option<jalmtp_data::Protocol>> {
    let file: Option<jalmtp_data::Protocol> =
        match value.as_object_mut().and_then(|o| o.remove("protocol")) {
            Some(v) => Some(serde_json::from_value(v).map_err(TrainError::json(path))?),
            None => None,
        };
    match (flag, file) {
        (Some(flag), Some(file)) if flag != file => Err(TrainError::ProtocolConflict {
            path: path.to_path_buf(),
            flag,
            file,
        }),
        (Some(p), _) | (None, Some(p)) => Ok(Some(p)),
        (None, None) => Ok(base),
    }
}
