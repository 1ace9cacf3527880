//! Checkpoints: a folder holding `model.safetensors` (weights, burn-store), `optimizer.bpk`
//! (Adam moments and step counts, burn's burnpack optimizer record), `state.json` (epoch, step,
//! shuffle seed, best metric) and `config.json` (the run config, so the folder is
//! self-contained).
//!
//! Writes are atomic at two levels: every file is written to a temporary file in the same
//! folder, fsynced and renamed; the whole checkpoint is staged in a sibling folder and swapped
//! in by renames, so a crash leaves either the old or the new checkpoint, never a mix.
//!
//! Optimizer state is keyed by burn `ParamId`s, which are random at init. [`stable_param_ids`]
//! renumbers a model's parameters in visiting order, so a model rebuilt from its config on
//! resume has the ids its optimizer record refers to.

use std::fs;
use std::path::{Path, PathBuf};

use burn::module::{Module, ModuleMapper, Param, ParamId};
use burn::optim::ModuleOptimizer;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use burn::tensor::{Bytes, Tensor};

use super::error::{Result, TrainError};

/// Weights file name inside a checkpoint folder.
pub const CHECKPOINT_MODEL: &str = "model.safetensors";
/// Optimizer state file name inside a checkpoint folder.
pub const CHECKPOINT_OPTIMIZER: &str = "optimizer.bpk";
/// Training state file name inside a checkpoint folder.
pub const CHECKPOINT_STATE: &str = "state.json";
/// Run config file name (in the run folder and in every checkpoint folder).
pub const CHECKPOINT_CONFIG: &str = "config.json";
/// Manifest file name: the SHA-256 of every other file of the checkpoint, written last.
pub const CHECKPOINT_MANIFEST: &str = "manifest.json";

/// Where training stands; saved as `state.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrainState {
    /// Layout version of this file.
    pub format_version: u32,
    /// Epochs completed.
    pub epoch: usize,
    /// Batches completed in the epoch in progress (0 at an epoch boundary); a resume skips
    /// them in the same shuffled order.
    pub batch_in_epoch: usize,
    /// Optimizer steps taken in total.
    pub step: u64,
    /// Seed of every epoch's shuffle (the shuffle of epoch e is a pure function of it and e,
    /// so no live RNG state needs saving).
    pub shuffle_seed: u64,
    /// Best validation minFDE6 so far.
    pub best_val_min_fde6: Option<f64>,
    /// Epoch of the best validation minFDE6.
    pub best_epoch: Option<usize>,
    /// Training seconds spent so far (all sessions).
    pub seconds: f64,
}

impl TrainState {
    /// Current layout version.
    pub const FORMAT_VERSION: u32 = 1;

    /// The state before the first step.
    pub fn new(shuffle_seed: u64) -> Self {
        TrainState {
            format_version: Self::FORMAT_VERSION,
            epoch: 0,
            batch_in_epoch: 0,
            step: 0,
            shuffle_seed,
            best_val_min_fde6: None,
            best_epoch: None,
            seconds: 0.0,
        }
    }
}

/// The files of one checkpoint folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Checkpoint {
    /// The folder.
    pub dir: PathBuf,
}

impl Checkpoint {
    /// A checkpoint at `dir` (nothing is read).
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Checkpoint { dir: dir.into() }
    }

    /// Weights file.
    pub fn model_path(&self) -> PathBuf {
        self.dir.join(CHECKPOINT_MODEL)
    }

    /// Optimizer state file.
    pub fn optimizer_path(&self) -> PathBuf {
        self.dir.join(CHECKPOINT_OPTIMIZER)
    }

    /// Training state file.
    pub fn state_path(&self) -> PathBuf {
        self.dir.join(CHECKPOINT_STATE)
    }

    /// Run config file.
    pub fn config_path(&self) -> PathBuf {
        self.dir.join(CHECKPOINT_CONFIG)
    }

    /// The folder to read: `dir` itself, or the previous copy left by a swap interrupted by a
    /// crash.
    pub fn resolve(&self) -> Option<Checkpoint> {
        if self.dir.is_dir() {
            return Some(self.clone());
        }
        let old = sibling(&self.dir, "old");
        old.is_dir().then(|| Checkpoint::new(old))
    }

    /// Repairs what a crash inside a checkpoint write left beside `dir`: a previous copy
    /// whose swap stopped between its two renames is put back as `dir`; a leftover previous
    /// copy (the swap was done) and a staging folder (never swapped in) are removed.
    pub fn recover(&self) -> Result<()> {
        let old = sibling(&self.dir, "old");
        if old.is_dir() {
            if self.dir.is_dir() {
                fs::remove_dir_all(&old).map_err(|e| TrainError::io(&old, e))?;
            } else {
                fs::rename(&old, &self.dir).map_err(|e| TrainError::io(&old, e))?;
            }
        }
        let staging = sibling(&self.dir, "tmp");
        if staging.exists() {
            fs::remove_dir_all(&staging).map_err(|e| TrainError::io(&staging, e))?;
        }
        Ok(())
    }

    /// Reads the optimizer state into `optim` (built from the same config).
    pub fn load_optimizer(&self, optim: ModuleOptimizer) -> Result<ModuleOptimizer> {
        let path = self.optimizer_path();
        let bytes = fs::read(&path).map_err(|e| TrainError::io(&path, e))?;
        optim
            .from_bytes(Bytes::from_bytes_vec(bytes))
            .map_err(|e| TrainError::checkpoint(&path, format!("corrupt optimizer state: {e}")))
    }
}

/// `.NAME.SUFFIX` beside `dir`.
fn sibling(dir: &Path, suffix: &str) -> PathBuf {
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "checkpoint".into());
    dir.with_file_name(format!(".{name}.{suffix}"))
}

fn fsync_dir(dir: &Path) -> Result<()> {
    jalmtp_data::atomic::sync_dir(dir).map_err(|e| TrainError::io(dir, e))
}

/// Writes `bytes` to `path` atomically and durably: a temporary file in the same folder,
/// fsync, rename, fsync of the folder (`jalmtp_data::atomic::write_atomic_durable`).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    jalmtp_data::atomic::write_atomic_durable(path, bytes).map_err(|e| TrainError::io(path, e))
}

/// Serialises the weights of `model` as safetensors bytes.
pub fn model_to_safetensors<M: Module>(model: &M) -> Result<Vec<u8>> {
    // One metadata key only: burn's default metadata is a HashMap whose order varies between
    // runs, which would make identical weights give different bytes.
    let mut store = SafetensorsStore::from_bytes(None)
        .clear_metadata()
        .metadata("producer", "jalmtp");
    model.save_into(&mut store).map_err(|e| {
        TrainError::checkpoint("<memory>", format!("cannot serialise weights: {e}"))
    })?;
    store
        .get_bytes()
        .map_err(|e| TrainError::checkpoint("<memory>", format!("cannot serialise weights: {e}")))
}

/// Loads safetensors weights from `path` into `model`, which must have been built from the
/// config that produced them: a truncated or corrupt file, a missing or unexpected tensor and
/// a shape mismatch are errors naming the tensors.
///
/// Before anything is loaded, the checkpoint's [`CHECKPOINT_MANIFEST`] (when there is one:
/// checkpoints written before it existed have none) must match every file it lists, so a
/// flipped byte or an edited `config.json` is refused; and every float weight must be finite.
pub fn load_model_weights<M: Module>(model: M, path: &Path) -> Result<M> {
    let bytes = fs::read(path).map_err(|e| TrainError::io(path, e))?;
    verify_manifest(path)?;
    load_model_weights_from_bytes(model, bytes, path)
}

/// [`load_model_weights`] from weights in memory (e.g. compiled into the binary); `path`
/// names them in errors. There is no manifest to check here: the caller checks the bytes.
pub fn load_model_weights_from_bytes<M: Module>(
    mut model: M,
    bytes: Vec<u8>,
    path: &Path,
) -> Result<M> {
    check_finite_weights(&bytes, path)?;
    let mut store = SafetensorsStore::from_bytes(Some(bytes))
        .validate(false)
        .allow_partial(true);
    let res = model.load_from(&mut store).map_err(|e| {
        TrainError::checkpoint(
            path,
            format!("not a readable safetensors file (truncated or corrupt?): {e}"),
        )
    })?;
    let mut problems = Vec::new();
    for e in &res.errors {
        problems.push(e.to_string());
    }
    if !res.missing.is_empty() {
        let names: Vec<&str> = res.missing.iter().map(|(p, _)| p.as_str()).collect();
        problems.push(format!("missing tensors: {}", names.join(", ")));
    }
    if !res.unused.is_empty() {
        problems.push(format!("unexpected tensors: {}", res.unused.join(", ")));
    }
    if !problems.is_empty() {
        return Err(TrainError::checkpoint(
            path,
            format!(
                "weights do not fit the model config (config.json and weights from different runs?): {}",
                problems.join("; ")
            ),
        ));
    }
    Ok(model)
}

/// Reads and checks `state.json` of a checkpoint.
pub fn load_checkpoint_state(ckpt: &Checkpoint) -> Result<TrainState> {
    let path = ckpt.state_path();
    let text = fs::read_to_string(&path).map_err(|e| TrainError::io(&path, e))?;
    let state: TrainState = parse_json(&text, &path)?;
    let versions = (state.format_version, TrainState::FORMAT_VERSION);
    check_format_version(&path, "state format_version", versions)?;
    Ok(state)
}

/// `text`, read from `path` (named in the error), as the JSON of a `T`.
fn parse_json<T: serde::de::DeserializeOwned>(text: &str, path: &Path) -> Result<T> {
    serde_json::from_str(text).map_err(TrainError::json(path))
}

/// Errors unless a checkpoint file's `(found, expected)` format versions agree, naming the
/// file and its `field`: a file of another layout is refused, not misread.
fn check_format_version(path: &Path, field: &str, (found, expected): (u32, u32)) -> Result<()> {
    if found == expected {
        return Ok(());
    }
    Err(TrainError::checkpoint(
        path,
        format!("{field} {found} is not supported (expected {expected})"),
    ))
}

/// Environment variable of the crash tests: milliseconds to sleep after each file and each
/// rename of a checkpoint write, so a test's `kill -9` can land inside one reliably. Unset
/// (the normal case) it costs one environment lookup per checkpoint.
pub const CHECKPOINT_PAUSE_ENV: &str = "JALMTP_TEST_CHECKPOINT_PAUSE_MS";

/// Sleeps for [`CHECKPOINT_PAUSE_ENV`] milliseconds when it is set to a number.
fn crash_test_pause() {
    if let Some(ms) = std::env::var(CHECKPOINT_PAUSE_ENV)
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
    {
        std::thread::sleep(std::time::Duration::from_millis(ms.min(10_000)));
    }
}

/// Writes `files` (name, content) and their [`Manifest`] into a fresh staging folder beside
/// `dir` and swaps it in, so `dir` holds either its previous content or all of `files`.
fn write_checkpoint_files(dir: &Path, files: &[(&str, &[u8])]) -> Result<()> {
    let staging = sibling(dir, "tmp");
    let old = sibling(dir, "old");
    // A crash between the two renames of an earlier swap left only `.dir.old`: put it back
    // first, so that at every instant below one complete checkpoint is where resolve looks.
    if old.exists() && !dir.exists() {
        fs::rename(&old, dir).map_err(|e| TrainError::io(&old, e))?;
    }
    if staging.exists() {
        fs::remove_dir_all(&staging).map_err(|e| TrainError::io(&staging, e))?;
    }
    fs::create_dir_all(&staging).map_err(|e| TrainError::io(&staging, e))?;
    for (name, bytes) in files {
        write_atomic(&staging.join(name), bytes)?;
        crash_test_pause();
    }
    let manifest_json = serde_json::to_string_pretty(&Manifest::of(files))
        .map_err(TrainError::json(staging.join(CHECKPOINT_MANIFEST)))?;
    write_atomic(&staging.join(CHECKPOINT_MANIFEST), manifest_json.as_bytes())?;
    crash_test_pause();
    // Swap: dir -> .dir.old, staging -> dir, drop old. A crash between the two renames leaves
    // .dir.old, which Checkpoint::resolve falls back to.
    if old.exists() {
        fs::remove_dir_all(&old).map_err(|e| TrainError::io(&old, e))?;
    }
    if dir.exists() {
        fs::rename(dir, &old).map_err(|e| TrainError::io(dir, e))?;
        crash_test_pause();
    }
    fs::rename(&staging, dir).map_err(|e| TrainError::io(dir, e))?;
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        fsync_dir(parent)?;
    }
    crash_test_pause();
    if old.exists() {
        fs::remove_dir_all(&old).map_err(|e| TrainError::io(&old, e))?;
    }
    Ok(())
}

/// Writes a complete checkpoint folder at `dir` atomically (see the module docs).
pub fn save_checkpoint<M: Module>(
    dir: &Path,
    model: &M,
    optim: &ModuleOptimizer,
    state: &TrainState,
    config_json: &str,
) -> Result<()> {
    let weights = model_to_safetensors(model)?;
    let opt = optim.into_bytes().map_err(|e| {
        TrainError::checkpoint(dir, format!("cannot serialise optimizer state: {e}"))
    })?;
    let state_json = serde_json::to_string_pretty(state)
        .map_err(TrainError::json(dir.join(CHECKPOINT_STATE)))?;
    write_checkpoint_files(
        dir,
        &[
            (CHECKPOINT_MODEL, &weights),
            (CHECKPOINT_OPTIMIZER, &opt),
            (CHECKPOINT_CONFIG, config_json.as_bytes()),
            (CHECKPOINT_STATE, state_json.as_bytes()),
        ],
    )
}

/// The content hashes of a checkpoint's files (`manifest.json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Layout version of this file.
    pub format_version: u32,
    /// File name -> its SHA-256 (hex) and size.
    pub files: std::collections::BTreeMap<String, FileHash>,
}

/// One file's entry in a [`Manifest`].
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileHash {
    /// SHA-256 of the content, lower-case hex.
    pub sha256: String,
    /// Size in bytes.
    pub bytes: u64,
}

impl FileHash {
    /// The hash entry of `bytes`.
    pub fn of(bytes: &[u8]) -> Self {
        let digest = super::sha256::sha256(bytes);
        FileHash {
            sha256: digest.iter().map(|b| format!("{b:02x}")).collect(),
            bytes: bytes.len() as u64,
        }
    }
}

impl Manifest {
    /// Current layout version.
    pub const FORMAT_VERSION: u32 = 1;

    /// The manifest of `(file name, content)` pairs.
    pub fn of(files: &[(&str, &[u8])]) -> Self {
        Manifest {
            format_version: Self::FORMAT_VERSION,
            files: files
                .iter()
                .map(|(n, b)| ((*n).to_string(), FileHash::of(b)))
                .collect(),
        }
    }
}

/// Rewrites the file `name` of the checkpoint folder `dir` with `bytes` and its entry in the
/// folder's [`CHECKPOINT_MANIFEST`]: for a deliberate edit of a checkpoint (the fitted score
/// temperature in `config.json`). The folder is staged and swapped in as a whole, so a crash
/// never leaves a file and the manifest disagreeing. The manifest's files must still match it,
/// so that a corrupt file is never blessed. A folder without a manifest (written before
/// manifests existed) gets its file rewritten on its own.
pub fn rewrite_checkpoint_file(dir: &Path, name: &str, bytes: &[u8]) -> Result<()> {
    rewrite_checkpoint_files(dir, &[(name, bytes)])
}

/// [`rewrite_checkpoint_file`] for several files at once: all of them change in one swap (a
/// file not yet in the folder is added to it and to its manifest).
pub fn rewrite_checkpoint_files(dir: &Path, edits: &[(&str, &[u8])]) -> Result<()> {
    let path = dir.join(CHECKPOINT_MANIFEST);
    let manifest = match fs::read_to_string(&path) {
        Ok(text) => parse_json::<Manifest>(&text, &path)?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            for (name, bytes) in edits {
                write_atomic(&dir.join(name), bytes)?;
            }
            return Ok(());
        }
        Err(e) => return Err(TrainError::io(&path, e)),
    };
    let edited = |name: &str| edits.iter().find(|(n, _)| *n == name).map(|(_, b)| *b);
    let mut contents: Vec<(String, Vec<u8>)> = Vec::with_capacity(manifest.files.len() + 1);
    for (listed, want) in &manifest.files {
        let file = dir.join(listed);
        let old = fs::read(&file).map_err(|e| TrainError::io(&file, e))?;
        if FileHash::of(&old) != *want {
            return Err(TrainError::checkpoint(
                &file,
                format!("content differs from {CHECKPOINT_MANIFEST}: not rewriting the checkpoint"),
            ));
        }
        let new = edited(listed).map_or(old, <[u8]>::to_vec);
        contents.push((listed.clone(), new));
    }
    for (name, bytes) in edits {
        if !manifest.files.contains_key(*name) {
            contents.push((name.to_string(), bytes.to_vec()));
        }
    }
    let files: Vec<(&str, &[u8])> = contents
        .iter()
        .map(|(n, b)| (n.as_str(), b.as_slice()))
        .collect();
    write_checkpoint_files(dir, &files)
}

/// `(1 - alpha) * init + alpha * model`, parameter by parameter (WiSE-FT's weight-space
/// ensemble of a fine-tuned model and the weights it started from). The two must be the same
/// network: a different parameter count or shape is an error naming the first mismatch and
/// `init_path`, the file `init` was read from.
pub fn interpolate_weights<M: Module>(
    model: M,
    init: &M,
    init_path: &Path,
    alpha: f64,
) -> Result<M> {
    struct Collect(Vec<burn::tensor::TensorData>);
    impl burn::module::ModuleVisitor for Collect {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            self.0.push(param.val().into_data());
        }
    }
    let mut from = Collect(Vec::new());
    init.visit(&mut from);
    let mut to = Collect(Vec::new());
    model.visit(&mut to);
    if from.0.len() != to.0.len() {
        return Err(TrainError::checkpoint(
            init_path,
            format!(
                "interpolating weights: {} parameters here, {} in the init weights",
                to.0.len(),
                from.0.len()
            ),
        ));
    }
    for (i, (a, b)) in to.0.iter().zip(&from.0).enumerate() {
        if a.shape() != b.shape() {
            return Err(TrainError::checkpoint(
                init_path,
                format!(
                    "interpolating weights: parameter {i} has shape {:?} here, {:?} in the init weights",
                    a.shape(),
                    b.shape()
                ),
            ));
        }
    }
    struct Mix {
        init: std::vec::IntoIter<burn::tensor::TensorData>,
        alpha: f64,
    }
    impl ModuleMapper for Mix {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            let (id, tensor, mapper) = param.consume();
            let mixed = match self.init.next() {
                Some(data) => {
                    let init = Tensor::<D>::from_data(data, &tensor.device());
                    tensor
                        .mul_scalar(self.alpha)
                        .add(init.mul_scalar(1.0 - self.alpha))
                }
                None => tensor,
            };
            Param::from_mapped_value(id, mixed, mapper)
        }
    }
    Ok(model.map(&mut Mix {
        init: from.0.into_iter(),
        alpha,
    }))
}

/// Checks the files beside `weights` against the folder's [`CHECKPOINT_MANIFEST`], if there is
/// one: a listed file that is missing or whose SHA-256 differs is an error naming it.
pub fn verify_manifest(weights: &Path) -> Result<()> {
    let dir = match weights.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let path = dir.join(CHECKPOINT_MANIFEST);
    let text = match fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(TrainError::io(&path, e)),
    };
    let manifest: Manifest = parse_json(&text, &path)?;
    let versions = (manifest.format_version, Manifest::FORMAT_VERSION);
    check_format_version(&path, "format_version", versions)?;
    let weights_name = weights
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    if !manifest.files.contains_key(&weights_name) {
        return Err(TrainError::checkpoint(
            &path,
            format!("does not list the weights file {weights_name}"),
        ));
    }
    for (name, want) in &manifest.files {
        let file = dir.join(name);
        let bytes = fs::read(&file).map_err(|e| TrainError::io(&file, e))?;
        let got = FileHash::of(&bytes);
        if got != *want {
            return Err(TrainError::checkpoint(
                &file,
                format!(
                    "content differs from {CHECKPOINT_MANIFEST} (sha256 {} of {} bytes, expected \
                     {} of {} bytes): truncated or corrupt, or changed after the checkpoint \
                     was written",
                    got.sha256, got.bytes, want.sha256, want.bytes
                ),
            ));
        }
    }
    Ok(())
}

/// Errors unless every floating-point tensor of the safetensors `bytes` is finite, naming the
/// first tensor with a NaN or an infinity (NaN weights give NaN or silently wrong forecasts).
/// A file that does not parse is left to the loader, whose error says so.
pub fn check_finite_weights(bytes: &[u8], path: &Path) -> Result<()> {
    use safetensors::{Dtype, SafeTensors};
    let Ok(file) = SafeTensors::deserialize(bytes) else {
        return Ok(());
    };
    // By name, so that the tensor named is the same on every run (the header's map has no
    // order of its own).
    let mut tensors = file.tensors();
    tensors.sort_unstable_by(|a, b| a.0.cmp(&b.0));
    for (name, view) in tensors {
        let raw = view.data();
        let bad = match view.dtype() {
            Dtype::F32 => raw
                .chunks_exact(4)
                .position(|c| !f32::from_le_bytes([c[0], c[1], c[2], c[3]]).is_finite()),
            Dtype::F64 => raw.chunks_exact(8).position(|c| {
                !f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]).is_finite()
            }),
            // Exponent bits all ones: infinity or NaN.
            Dtype::F16 => raw
                .chunks_exact(2)
                .position(|c| u16::from_le_bytes([c[0], c[1]]) & 0x7c00 == 0x7c00),
            Dtype::BF16 => raw
                .chunks_exact(2)
                .position(|c| u16::from_le_bytes([c[0], c[1]]) & 0x7f80 == 0x7f80),
            _ => None,
        };
        if let Some(i) = bad {
            return Err(TrainError::checkpoint(
                path,
                format!("tensor {name}: non-finite weight at element {i}"),
            ));
        }
    }
    Ok(())
}

/// Renumbers every parameter of `model` 1, 2, 3, ... in visiting order, so that two models
/// built from the same config have the same parameter ids (the optimizer record's keys).
pub fn stable_param_ids<M: Module>(model: M) -> M {
    struct Renumber(u64);
    impl ModuleMapper for Renumber {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            let (_, tensor, mapper) = param.consume();
            self.0 += 1;
            Param::from_mapped_value(ParamId::from(self.0), tensor, mapper)
        }
    }
    model.map(&mut Renumber(0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::Module;
    use burn::nn::{Linear, LinearConfig};
    use burn::optim::{AdamConfig, GradientsParams};
    use burn::tensor::{Device, TensorData};

    #[derive(Module, Debug)]
    struct Two {
        a: Linear,
        b: Linear,
    }

    fn two(device: &Device, out: usize) -> Two {
        stable_param_ids(Two {
            a: LinearConfig::new(3, 4).init(device),
            b: LinearConfig::new(4, out).init(device),
        })
    }

    fn weights(m: &Two) -> Vec<f32> {
        let mut v: Vec<f32> = m.a.weight.val().into_data().try_to_vec::<f32>().unwrap();
        v.extend(m.b.weight.val().into_data().try_to_vec::<f32>().unwrap());
        v
    }

    #[test]
    fn atomic_write_replaces_content_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f.json");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"two");
        let names: Vec<_> = fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 1);
    }

    #[test]
    fn checkpoint_round_trips_weights_and_optimizer_exactly() {
        let _rng = crate::rng_lock();
        let device = Device::flex().autodiff();
        let dir = tempfile::tempdir().unwrap();
        let ck = dir.path().join("last");
        let mut model = two(&device, 2);
        let mut optim = AdamConfig::new().init();
        let x = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, -2.0, 0.5], [1, 3]), &device);
        let grads_of = |m: &Two| {
            GradientsParams::from_grads(m.b.forward(m.a.forward(x.clone())).sum().backward(), m)
        };
        for _ in 0..3 {
            let g = grads_of(&model);
            model = optim.step(1e-2, model, g);
        }
        let state = TrainState::new(7);
        save_checkpoint(&ck, &model, &optim, &state, "{}").unwrap();
        // Saving twice swaps cleanly.
        save_checkpoint(&ck, &model, &optim, &state, "{}").unwrap();
        let c = Checkpoint::new(&ck);
        assert_eq!(load_checkpoint_state(&c).unwrap(), state);
        // A fresh model (other random init, same stable ids) + loaded weights and optimizer.
        let fresh = load_model_weights(two(&device, 2), &c.model_path()).unwrap();
        assert_eq!(weights(&fresh), weights(&model));
        let mut optim2 = c.load_optimizer(AdamConfig::new().init()).unwrap();
        let a = optim.step(1e-2, model.clone(), grads_of(&model));
        let b = optim2.step(1e-2, fresh.clone(), grads_of(&fresh));
        assert_eq!(weights(&a), weights(&b));
        // Without the stored moments the step differs: the test can fail.
        let mut optim3 = AdamConfig::new().init();
        let c3 = optim3.step(1e-2, fresh.clone(), grads_of(&fresh));
        assert_ne!(weights(&a), weights(&c3));
    }

    #[test]
    fn truncated_and_mismatched_weights_are_clear_errors() {
        let _rng = crate::rng_lock();
        let device = Device::flex();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(CHECKPOINT_MODEL);
        let bytes = model_to_safetensors(&two(&device, 2)).unwrap();
        fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
        let e = load_model_weights(two(&device, 2), &p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("truncated or corrupt"), "{e}");
        fs::write(&p, b"not a safetensors file at all").unwrap();
        let e = load_model_weights(two(&device, 2), &p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("truncated or corrupt"), "{e}");
        fs::write(&p, &bytes).unwrap();
        let e = load_model_weights(two(&device, 5), &p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("do not fit") && e.contains("b.weight"), "{e}");
        let e = load_model_weights(two(&device, 2), &dir.path().join("nope"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("nope"), "{e}");
    }

    #[test]
    fn interpolation_mixes_each_parameter_and_refuses_another_network() {
        let _rng = crate::rng_lock();
        let device = Device::flex();
        let (init, tuned) = (two(&device, 2), two(&device, 2));
        let (wi, wt) = (weights(&init), weights(&tuned));
        assert_ne!(wi, wt);
        let mixed = interpolate_weights(tuned.clone(), &init, Path::new("init"), 0.25).unwrap();
        let wm = weights(&mixed);
        assert_eq!(wm.len(), wi.len());
        for ((m, i), t) in wm.iter().zip(&wi).zip(&wt) {
            // Hand-computed: a quarter of the way from the init to the fine-tuned weight.
            assert!((m - (i + 0.25 * (t - i))).abs() < 1e-6, "{m} {i} {t}");
        }
        // The biases too (not in `weights`).
        let b = |m: &Two| -> Vec<f32> {
            let bias = m.a.bias.as_ref().unwrap().val();
            bias.into_data().try_to_vec::<f32>().unwrap()
        };
        let (bi, bt, bm) = (b(&init), b(&tuned), b(&mixed));
        for ((m, i), t) in bm.iter().zip(&bi).zip(&bt) {
            assert!((m - (0.75 * i + 0.25 * t)).abs() < 1e-6);
        }
        // 1: the fine-tuned weights themselves.
        let same = interpolate_weights(tuned.clone(), &init, Path::new("init"), 1.0).unwrap();
        assert_eq!(weights(&same), wt);
        let e = interpolate_weights(two(&device, 3), &init, Path::new("base.safetensors"), 0.5)
            .unwrap_err()
            .to_string();
        assert!(e.contains("base.safetensors") && e.contains("shape"), "{e}");
    }

    #[test]
    fn rewriting_several_files_changes_them_and_the_manifest_in_one_swap() {
        let dir = tempfile::tempdir().unwrap();
        let ck = dir.path().join("best");
        write_checkpoint_files(&ck, &[("a.bin", b"one"), ("b.bin", b"two")]).unwrap();
        rewrite_checkpoint_files(&ck, &[("a.bin", b"uno"), ("c.bin", b"new")]).unwrap();
        assert_eq!(fs::read(ck.join("a.bin")).unwrap(), b"uno");
        assert_eq!(fs::read(ck.join("b.bin")).unwrap(), b"two");
        assert_eq!(fs::read(ck.join("c.bin")).unwrap(), b"new");
        let m: Manifest =
            serde_json::from_str(&fs::read_to_string(ck.join(CHECKPOINT_MANIFEST)).unwrap())
                .unwrap();
        assert_eq!(m.files.len(), 3);
        assert_eq!(m.files["c.bin"], FileHash::of(b"new"));
        assert_eq!(m.files["a.bin"], FileHash::of(b"uno"));
        // A file that no longer matches its manifest is never blessed.
        fs::write(ck.join("b.bin"), b"tampered").unwrap();
        let e = rewrite_checkpoint_files(&ck, &[("a.bin", b"x")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("b.bin") && e.contains("differs"), "{e}");
    }

    #[test]
    fn corrupt_optimizer_and_state_are_clear_errors() {
        let _rng = crate::rng_lock();
        let dir = tempfile::tempdir().unwrap();
        let c = Checkpoint::new(dir.path());
        fs::write(c.optimizer_path(), b"garbage").unwrap();
        let e = match c.load_optimizer(AdamConfig::new().init()) {
            Ok(_) => panic!("garbage optimizer state loaded"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains("optimizer"), "{e}");
        fs::write(c.state_path(), b"{\"epoch\": 1").unwrap();
        let e = load_checkpoint_state(&c).unwrap_err().to_string();
        assert!(e.contains("state.json") && e.contains("JSON"), "{e}");
    }

    #[test]
    fn manifest_refuses_a_flipped_byte_and_an_edited_config() {
        let _rng = crate::rng_lock();
        let device = Device::flex();
        let dir = tempfile::tempdir().unwrap();
        let ck = dir.path().join("last");
        let model = two(&device, 2);
        let optim = AdamConfig::new().init();
        save_checkpoint(&ck, &model, &optim, &TrainState::new(0), "{\"a\": 1}").unwrap();
        let c = Checkpoint::new(&ck);
        assert!(ck.join(CHECKPOINT_MANIFEST).is_file());
        load_model_weights(two(&device, 2), &c.model_path()).unwrap();
        // One flipped byte in the last weight.
        let mut bytes = fs::read(c.model_path()).unwrap();
        let n = bytes.len();
        bytes[n - 1] ^= 0x01;
        fs::write(c.model_path(), &bytes).unwrap();
        let e = load_model_weights(two(&device, 2), &c.model_path())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("model.safetensors") && e.contains(CHECKPOINT_MANIFEST),
            "{e}"
        );
        bytes[n - 1] ^= 0x01;
        fs::write(c.model_path(), &bytes).unwrap();
        fs::write(c.config_path(), "{\"a\": 2}").unwrap();
        let e = load_model_weights(two(&device, 2), &c.model_path())
            .unwrap_err()
            .to_string();
        assert!(e.contains("config.json") && e.contains("changed"), "{e}");
    }

    #[test]
    fn non_finite_weights_are_refused() {
        let _rng = crate::rng_lock();
        let device = Device::flex();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(CHECKPOINT_MODEL);
        let mut bytes = model_to_safetensors(&two(&device, 2)).unwrap();
        check_finite_weights(&bytes, &p).unwrap();
        // The first value of the data section (whatever tensor it belongs to) becomes NaN.
        let header = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        bytes[8 + header..12 + header].copy_from_slice(&f32::NAN.to_le_bytes());
        fs::write(&p, &bytes).unwrap();
        let e = load_model_weights(two(&device, 2), &p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("non-finite weight") && e.contains("tensor"),
            "{e}"
        );
    }

    #[test]
    fn resolve_falls_back_to_interrupted_swap() {
        let dir = tempfile::tempdir().unwrap();
        let ck = dir.path().join("last");
        assert!(Checkpoint::new(&ck).resolve().is_none());
        fs::create_dir(dir.path().join(".last.old")).unwrap();
        let r = Checkpoint::new(&ck).resolve().unwrap();
        assert!(r.dir.ends_with(".last.old"));
    }
}
