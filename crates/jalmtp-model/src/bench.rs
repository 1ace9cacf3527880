//! The network benchmark behind `jalmtp bench model` and the `bench` example: forward + top-K at
//! batch 1 and batch `B`, and training steps at batch `B`. JAL-MTP runs on synthetic inputs of
//! the config's shapes (a straight history, lanes along it with random offsets, random agents
//! and relations), the same inputs as the synthetic batches of the PyTorch reference
//! implementation's speed benchmark (`../shared/peers/pytorch_twin.py`, outside the repository);
//! LaneGCN on the inputs of given scenarios ([`measure_lanegcn`]), since its cost is the lane
//! graph's.

use std::time::Instant;

use burn::prelude::*;
use burn::tensor::Distribution;

use crate::error::Result;
use crate::network::config::JalMtpConfig;
use crate::network::{Inputs, JalMtp};
use crate::training::TrainConfig;
use crate::training::Trainer;

/// Synthetic inputs of `cfg`'s shapes for `b` scenarios on `dev` (random parts drawn from the
/// device's generator: seed it for repeatable numbers).
pub fn synthetic_inputs(cfg: &JalMtpConfig, b: usize, dev: &Device) -> Inputs {
    let (tp, tf, m, n, h) = cfg.input_dims();
    let nrm = |s: f64| Distribution::Normal(0.0, s);
    let along_x = |t: Tensor<1>, len: usize| {
        Tensor::cat(
            vec![
                t.clone().reshape([1, len, 1]),
                t.zeros_like().reshape([1, len, 1]),
            ],
            2,
        )
        .expand([b, len, 2])
    };
    let t = Tensor::<1, Int>::arange(0..tp as i64, dev)
        .float()
        .sub_scalar(tp as f32 - 1.0);
    let s = Tensor::<1, Int>::arange(0..h as i64, dev)
        .float()
        .mul_scalar(2.0)
        .sub_scalar(10.0);
    let lanes = along_x(s, h).reshape([b, 1, h, 2]).expand([b, n, h, 2])
        + Tensor::random([b, n, 1, 2], nrm(3.0), dev);
    let ft = Tensor::<1, Int>::arange(1..tf as i64 + 1, dev).float();
    Inputs {
        history: along_x(t, tp),
        history_mask: Tensor::ones([b, tp], dev),
        future: along_x(ft, tf),
        future_mask: Tensor::ones([b, tf], dev),
        agents: Tensor::random([b, m, tp, 2], nrm(10.0), dev),
        agents_mask: Tensor::ones([b, m, tp], dev),
        lanes,
        lanes_mask: Tensor::ones([b, n], dev),
        relation_mask: Tensor::random([b, n, h, m], Distribution::Bernoulli(0.3), dev),
        relation_offset: Tensor::random([b, n, h, m, 2], nrm(3.0), dev),
    }
}

/// Median wall time of `reps` calls of `f` (after one warm-up call), milliseconds.
pub fn median_ms(reps: usize, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    f()?;
    let mut ms = Vec::with_capacity(reps.max(1));
    for _ in 0..reps.max(1) {
        let t0 = Instant::now();
        f()?;
        ms.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    ms.sort_by(f64::total_cmp);
    Ok(ms[ms.len() / 2])
}

/// Medians of one benchmark run (`jalmtp bench model --json` prints these keys; `b32` means the
/// batch size measured, 32 unless asked otherwise).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModelTimings {
    /// Forward + top-K at batch 1, ms.
    pub forward_b1_ms: f64,
    /// Forward + top-K at batch `B`, ms.
    pub forward_b32_ms: f64,
    /// One training step (forward, loss, backward, Adam) at batch `B`, ms.
    pub train_step_b32_ms: f64,
    /// Training throughput at batch `B`, scenarios per second.
    pub train_scenarios_per_s: f64,
    /// The batch size `B`.
    pub batch: usize,
    /// Parameters of the network.
    pub params: usize,
    /// The device measured (`cpu`, `wgpu:0`, ...).
    #[serde(default)]
    pub device: String,
    /// Threads of the rayon pool the network split its work across (1 on a GPU in effect).
    #[serde(default)]
    pub threads: usize,
    /// Parts each training batch was split into.
    #[serde(default)]
    pub parts: usize,
}

impl ModelTimings {
    /// The medians `[forward at batch 1, forward at batch B, training step]` (ms) of a run on
    /// the device `name` with this rayon pool's threads, at batch `batch`, of a network of
    /// `params` parameters whose training batches were split into `parts`.
    fn measured(
        name: &str,
        [forward_b1_ms, forward_b32_ms, train_step_b32_ms]: [f64; 3],
        batch: usize,
        params: usize,
        parts: usize,
    ) -> Self {
        ModelTimings {
            forward_b1_ms,
            forward_b32_ms,
            train_step_b32_ms,
            train_scenarios_per_s: batch as f64 * 1e3 / train_step_b32_ms,
            batch,
            params,
            device: name.to_string(),
            threads: rayon::current_num_threads(),
            parts,
        }
    }
}

/// What [`measure_on`] times: the batch size, the repetitions, the batch parts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchSizes {
    /// Batch size of the batched forward and of the training steps.
    pub batch: usize,
    /// Forward passes at batch 1 (a third as many, at least 3, at `batch`).
    pub reps_forward: usize,
    /// Training steps timed.
    pub reps_train: usize,
    /// Parts of each training batch (`None`: the machine's, `TrainConfig::machine_parts`).
    pub parts: Option<usize>,
}

/// Times `cfg`'s network on the CPU: `reps_forward` forward passes at batch 1 (and a third as
/// many at batch `batch`), `reps_train` training steps at batch `batch`; medians.
pub fn measure(
    cfg: &JalMtpConfig,
    batch: usize,
    reps_forward: usize,
    reps_train: usize,
) -> Result<ModelTimings> {
    let sizes = BenchSizes {
        batch,
        reps_forward,
        reps_train,
        parts: None,
    };
    measure_on(&Device::flex(), "cpu", cfg, sizes)
}

/// As [`measure`], on `dev` (named `name` in the result), with the batch split into
/// `sizes.parts` parts. On a GPU each timed call waits for the device to finish its queue.
pub fn measure_on(
    dev: &Device,
    name: &str,
    cfg: &JalMtpConfig,
    sizes: BenchSizes,
) -> Result<ModelTimings> {
    let BenchSizes {
        batch,
        reps_forward,
        reps_train,
        parts,
    } = sizes;
    let sync = |d: &Device| {
        d.sync().map_err(|e| crate::ModelError::Device {
            spec: name.to_string(),
            message: format!("the device failed to run the training step: {e:?}"),
        })
    };
    dev.seed(1);
    let model = JalMtp::new(cfg, dev)?;
    let forward = |b: usize, reps: usize| -> Result<f64> {
        let x = synthetic_inputs(cfg, b, dev);
        median_ms(reps, || {
            let out = model.forward(&x);
            let top =
                crate::inference::InferenceConfig::default().select(&out, cfg.modes.min(6))?;
            let _ = top.probabilities.into_data();
            Ok(())
        })
    };
    let forward_b1_ms = forward(1, reps_forward)?;
    let forward_b32_ms = forward(batch, (reps_forward / 3).max(3))?;
    let ad = dev.clone().autodiff();
    let tc = TrainConfig {
        parts,
        batch_size: batch,
        ..TrainConfig::default()
    };
    let mut tr = Trainer::new(JalMtp::new(cfg, &ad)?, &tc);
    let x = synthetic_inputs(cfg, batch, &ad);
    let train_step_b32_ms = median_ms(reps_train, || {
        tr.step(&x)?;
        sync(&ad)
    })?;
    let medians = [forward_b1_ms, forward_b32_ms, train_step_b32_ms];
    let params = crate::num_params(&model);
    Ok(ModelTimings::measured(
        name,
        medians,
        batch,
        params,
        tr.parts(),
    ))
}

/// Times LaneGCN (`cfg`: its run config) on `items` (real or simulated scenarios' inputs, at
/// least `batch`; LaneGCN's cost depends on the lane graph, so no synthetic stand-in): the
/// forward pass and top-6 of the first scenario and of the first `batch`, and training steps
/// (forward, loss, backward, clipping, Adam, with `cfg.training`'s optimiser) on the first
/// `batch`; medians. On `dev` (named `name` in the result); on a GPU each timed training step
/// waits for the device to finish its queue. LaneGCN computes a batch in one graph: `parts` is
/// 1.
pub fn measure_lanegcn(
    dev: &Device,
    name: &str,
    cfg: &crate::training::LaneGcnRunConfig,
    items: &[jalmtp_data::features::ActorMapFeatures],
    batch: usize,
    reps_forward: usize,
    reps_train: usize,
) -> crate::training::Result<ModelTimings> {
    use burn::optim::GradientsParams;

    use crate::lanegcn::{LaneGcn, LaneGcnInputs, lanegcn_loss};
    use crate::training::{TrainError, clip_global_norm};
    if items.len() < batch || batch == 0 {
        return Err(TrainError::InvalidOption {
            option: "batch",
            message: format!("{} scenarios for a batch of {batch}", items.len()),
        });
    }
    let features = cfg.feature_config();
    let stack = |n: usize| jalmtp_data::features::stack_actor_maps(&items[..n], &features);
    let sync = |d: &Device| {
        d.sync().map_err(|e| crate::ModelError::Device {
            spec: name.to_string(),
            message: format!("the device failed to run the training step: {e:?}"),
        })
    };
    dev.seed(1);
    let model = LaneGcn::new(&cfg.model, dev)?;
    let k = cfg.model.modes.min(6);
    let forward = |b: usize, reps: usize| -> crate::training::Result<f64> {
        let x = LaneGcnInputs::from_batch(&stack(b)?, &cfg.model, dev)?;
        Ok(median_ms(reps, || {
            let out = model.forward(&x);
            model.focal_top_k(&out, &x, k).map(|_| ())
        })?)
    };
    let forward_b1_ms = forward(1, reps_forward)?;
    let forward_b32_ms = forward(batch, (reps_forward / 3).max(3))?;
    let ad = dev.clone().autodiff();
    let mut net = Some(LaneGcn::new(&cfg.model, &ad)?);
    let mut optim = cfg.training.adam();
    let x = LaneGcnInputs::from_batch(&stack(batch)?, &cfg.model, &ad)?;
    // median_ms stops at the first error, so a failed step never leaves `net` empty for
    // the next one.
    let train_step_b32_ms = median_ms(reps_train, || {
        let m = net.take().ok_or_else(|| {
            crate::error::ModelError::Config("no network after a failed step".into())
        })?;
        let out = m.forward(&x);
        let l = lanegcn_loss(&out.reg, &out.cls, &x, &cfg.model)?;
        let mut grads = GradientsParams::from_grads(l.total.backward(), &m);
        if let Some(c) = cfg.training.grad_clip_norm {
            clip_global_norm(&m, &mut grads, c);
        }
        net = Some(optim.step(cfg.training.lr, m, grads));
        sync(&ad)
    })?;
    let medians = [forward_b1_ms, forward_b32_ms, train_step_b32_ms];
    let params = burn::module::Module::num_params(&model);
    Ok(ModelTimings::measured(name, medians, batch, params, 1))
}
