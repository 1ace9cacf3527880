//! Rough timings at the default size on random inputs: forward at B = 1 and B = 32
//! (inference, no autodiff) and one training step at B = 32, for the default config and the
//! `JalMtpConfig::demo()` preset.
//!
//! `RAYON_NUM_THREADS=2 cargo run --release -p jalmtp-model --example bench [b1 | train [STEPS] | ops]`

use std::time::Instant;

use jalmtp_model::burn::prelude::*;
use jalmtp_model::burn::tensor::Distribution;
use jalmtp_model::training::TrainConfig;
use jalmtp_model::{InferenceConfig, Inputs, JalMtp, JalMtpConfig, Trainer};

/// The allocator of the `jalmtp` binary, so that these timings are the ones users get.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// The binary's allocator setting too: freed memory stays mapped unless the environment sets
/// `MIMALLOC_PURGE_DELAY` (a copy of `keep_freed_memory` in `crates/jalmtp-cli/src/main.rs`,
/// whose test pins option 15 as `purge_delay`; an example cannot call into the binary).
fn keep_freed_memory() {
    if std::env::var_os("MIMALLOC_PURGE_DELAY").is_none() {
        // SAFETY: sets a process-global integer option.
        unsafe { libmimalloc_sys::mi_option_set(15, -1) }
    }
}

/// `bench ops`: single burn-flex ops on the decoder's B = 1 row shape `[36, 64]`.
fn ops(dev: &Device) {
    use jalmtp_model::burn::tensor::activation::{relu, sigmoid, tanh};
    let r = |s: [usize; 2]| Tensor::<2>::random(s, Distribution::Normal(0.0, 1.0), dev);
    let (a, b, w, big, w64) = (
        r([36, 64]),
        r([36, 64]),
        r([64, 192]),
        r([576, 64]),
        r([64, 64]),
    );
    let us = |label: &str, f: &dyn Fn() -> Tensor<2>| {
        for _ in 0..50 {
            let _ = f();
        }
        let t0 = Instant::now();
        for _ in 0..2000 {
            let _ = f();
        }
        println!(
            "{label}: {:.2} us",
            t0.elapsed().as_secs_f64() * 1e6 / 2000.0
        );
    };
    us("add [36, 64]", &|| a.clone() + b.clone());
    us("exp [36, 64]", &|| a.clone().exp());
    us("sigmoid [36, 64] (burn)", &|| sigmoid(a.clone()));
    us("tanh [36, 64] (burn)", &|| tanh(a.clone()));
    us("relu [576, 64]", &|| relu(big.clone()));
    us("matmul [36, 64] x [64, 192]", &|| {
        a.clone().matmul(w.clone())
    });
    us("matmul [576, 64] x [64, 64]", &|| {
        big.clone().matmul(w64.clone())
    });
}

fn inputs(cfg: &JalMtpConfig, b: usize, dev: &Device) -> Inputs {
    jalmtp_model::bench::synthetic_inputs(cfg, b, dev)
}

fn time<F: FnMut()>(label: &str, reps: usize, mut f: F) -> f64 {
    f();
    let t0 = Instant::now();
    for _ in 0..reps {
        f();
    }
    let ms = t0.elapsed().as_secs_f64() * 1e3 / reps as f64;
    println!("{label}: {ms:.1} ms");
    ms
}

fn train(label: &str, cfg: &JalMtpConfig, dev: &Device) {
    let ad = dev.clone().autodiff();
    let mut tr = Trainer::new(JalMtp::new(cfg, &ad).unwrap(), &TrainConfig::default());
    let x = inputs(cfg, 32, &ad);
    let ms = time(&format!("train step B=32 ({label})"), 3, || {
        tr.step(&x).unwrap();
    });
    println!("  {:.2} steps/s, {:.0} scenarios/s", 1e3 / ms, 32e3 / ms);
}

fn main() {
    keep_freed_memory();
    let cfg = JalMtpConfig::default();
    let dev = Device::flex();
    dev.seed(1);
    let model = JalMtp::new(&cfg, &dev).unwrap();
    println!("params: {}", jalmtp_model::num_params(&model));
    if std::env::args().nth(1).as_deref() == Some("ops") {
        ops(&dev);
        return;
    }
    // `bench b1`: only the B = 1 forward, many times (for a profiler).
    if std::env::args().nth(1).as_deref() == Some("b1") {
        let x = inputs(&cfg, 1, &dev);
        time("forward B=1", 200, || {
            let out = model.forward(&x);
            let _ = out.trajectories.try_into_vec_as::<f32>().unwrap();
        });
        return;
    }
    // `bench train`: only training steps at the default size, many of them (for a profiler).
    if std::env::args().nth(1).as_deref() == Some("train") {
        let ad = dev.clone().autodiff();
        let mut tr = Trainer::new(JalMtp::new(&cfg, &ad).unwrap(), &TrainConfig::default());
        let x = inputs(&cfg, 32, &ad);
        let steps = std::env::args()
            .nth(2)
            .and_then(|s| s.parse().ok())
            .unwrap_or(10);
        time("train step B=32 (default)", steps, || {
            tr.step(&x).unwrap();
        });
        return;
    }
    for b in [1usize, 32] {
        let x = inputs(&cfg, b, &dev);
        time(
            &format!("forward B={b}"),
            if b == 1 { 20 } else { 3 },
            || {
                let out = model.forward(&x);
                let top = InferenceConfig::default().select(&out, cfg.modes).unwrap();
                let _ = top.probabilities.try_into_vec_as::<f32>().unwrap();
            },
        );
    }
    train("default", &cfg, &dev);
    let demo = JalMtpConfig::demo();
    println!(
        "demo params: {}",
        jalmtp_model::num_params(&JalMtp::new(&demo, &dev).unwrap())
    );
    train("demo d=32", &demo, &dev);
}
