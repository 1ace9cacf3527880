//! Throughput of the training loop (loader + forward + loss + backward + global-norm clip +
//! Adam) at the default size (docs/SPEC.md#sizes-and-defaults), B = 32, on seeded synthetic feature
//! batches, and inference latency at B = 1 / B = 32 through the same task; prints peak RSS at the
//! end.
//!
//! `RAYON_NUM_THREADS=2 cargo bench -p jalmtp-model --bench train_loop`

use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use jalmtp_data::features::{AgentFrame, FeatureBatch};
use jalmtp_model::JalMtpConfig;
use jalmtp_model::burn::module::Module;
use jalmtp_model::burn::optim::{AdamConfig, GradientsParams};
use jalmtp_model::burn::tensor::Device;
use jalmtp_model::training::{JalMtpTask, Task, clip_global_norm, stable_param_ids};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A seeded random batch of the config's shapes: straight histories, lanes along x.
fn batch(cfg: &JalMtpConfig, b: usize) -> FeatureBatch {
    let mut rng = ChaCha8Rng::seed_from_u64(b as u64);
    let (tp, tf, m, n, h) = cfg.input_dims();
    let mut r =
        |len: usize, s: f32| -> Vec<f32> { (0..len).map(|_| rng.random_range(-s..s)).collect() };
    let mut history = Vec::new();
    let mut future = Vec::new();
    for _ in 0..b {
        for t in 0..tp {
            history.extend([(t as f32 - (tp - 1) as f32) * 1.2, 0.0]);
        }
        for t in 1..=tf {
            future.extend([t as f32 * 1.2, 0.0]);
        }
    }
    let mut lanes = Vec::new();
    for _ in 0..b * n {
        for k in 0..h {
            lanes.extend([-10.0 + 2.0 * k as f32, 0.0]);
        }
    }
    let lanes = lanes
        .iter()
        .zip(r(b * n * h * 2, 0.5))
        .map(|(a, e)| a + e)
        .collect();
    FeatureBatch {
        batch_size: b,
        scenario_ids: (0..b).map(|i| i.to_string()).collect(),
        track_ids: vec!["f".into(); b],
        frames: vec![
            AgentFrame {
                origin: [0.0, 0.0],
                heading: 0.0
            };
            b
        ],
        history,
        history_mask: vec![1.0; b * tp],
        future,
        future_mask: vec![1.0; b * tf],
        agents: r(b * m * tp * 2, 30.0),
        agents_mask: vec![1.0; b * m * tp],
        rollouts: r(b * m * tf * 2, 30.0),
        lanes,
        lanes_mask: vec![1.0; b * n],
        relation_mask: r(b * n * h * m, 1.0)
            .into_iter()
            .map(|v| f32::from(u8::from(v > 0.6)))
            .collect(),
        relation_offset: r(b * n * h * m * 2, 7.5),
    }
}

fn peak_rss_mb() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

fn bench(c: &mut Criterion) {
    let cfg = JalMtpConfig::default();
    let task = JalMtpTask::new(cfg.clone(), Default::default());
    let device = Device::flex();
    let ad = device.clone().autodiff();
    ad.seed(0);
    let mut model = stable_param_ids(task.init_model(&ad).unwrap());
    let mut optim = AdamConfig::new().with_epsilon(1e-8).init();
    let b32 = batch(&cfg, 32);

    let mut g = c.benchmark_group("train_step");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    g.throughput(Throughput::Elements(32));
    g.bench_function("B32", |bch| {
        bch.iter(|| {
            let parts = task.loss(&model, &b32).unwrap();
            let mut grads = GradientsParams::from_grads(parts.total.backward(), &model);
            clip_global_norm(&model, &mut grads, 5.0);
            model = optim.step(1e-3, model.clone(), grads);
        })
    });
    g.finish();

    let inference = model.valid();
    let mut g = c.benchmark_group("inference");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    for b in [1usize, 32] {
        let x = batch(&cfg, b);
        g.throughput(Throughput::Elements(b as u64));
        g.bench_with_input(BenchmarkId::from_parameter(b), &x, |bch, x| {
            bch.iter(|| task.predict(&inference, x).unwrap())
        });
    }
    g.finish();
    if let Some(mb) = peak_rss_mb() {
        eprintln!("peak RSS (VmHWM): {mb:.0} MB");
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
