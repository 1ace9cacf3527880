//! The network benchmark behind `jalmtp bench model` and the `bench` example: forward + top-K at
//! batch 1 and batch `B`, and training steps at batch `B`, on synthetic inputs of the config's
//! shapes (a straight history, lanes along it with random offsets, random agents and relations),
//! the same inputs as the PyTorch speed peer's synthetic batches.

use std::time::Instant;

use burn::prelude::*;
use burn::tensor::Distribution;

use crate::config::JalMtpConfig;
use crate::error::Result;
use crate::predictor::{Inputs, JalMtp};
use crate::train::Trainer;
use crate::training::TrainConfig;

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
            let top = model.top_k(&out, cfg.modes.min(6))?;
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
    Ok(ModelTimings {
        forward_b1_ms,
        forward_b32_ms,
        train_step_b32_ms,
        train_scenarios_per_s: batch as f64 * 1e3 / train_step_b32_ms,
        batch,
        params: crate::num_params(&model),
        device: name.to_string(),
        threads: rayon::current_num_threads(),
        parts: tr.parts(),
    })
}
