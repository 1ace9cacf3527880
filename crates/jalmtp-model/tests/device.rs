//! The wgpu backend against the CPU backend (cargo feature `wgpu`; CI runs it on Mesa's
//! software Vulkan driver, lavapipe, selected with `VK_ICD_FILENAMES`).
//!
//! The same weights and inputs on both devices: the forward outputs, one training step's loss
//! values and every parameter's gradient agree, for the full model (RLA, S2L, selectors) and
//! for the plain GRU encoder-decoder. The CPU side runs the fused kernels (inference) and the
//! fused training ops, the wgpu side burn's own ops; the two differ by float rounding only.
//! Tolerances (`FORWARD_TOL`, `GRAD_TOL`) are relative to the largest magnitude of the tensor
//! compared, plus an absolute 1e-6 for tensors that are all but zero.
//! Sizes are the PyTorch twin's tiny ones: lavapipe runs a training step ~30x slower than the
//! CPU backend.
#![cfg(feature = "wgpu")]

use burn::module::{Module, ParamId};
use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::store::ModuleSnapshot;
use jalmtp_model::bench::synthetic_inputs;
use jalmtp_model::training::gradients_in_parts;
use jalmtp_model::{DeviceSpec, JalMtp, JalMtpConfig, LaneAttention, Social};

/// Forward outputs: largest |cpu - wgpu| over the largest |cpu|, at most this.
const FORWARD_TOL: f32 = 1e-4;
/// Loss values and gradients: the same ratio, per parameter, at most this.
const GRAD_TOL: f32 = 1e-3;

fn gpu() -> Device {
    DeviceSpec::Wgpu(None)
        .device()
        .expect("a wgpu adapter (CI: lavapipe through VK_ICD_FILENAMES)")
}

fn configs() -> [(&'static str, JalMtpConfig); 2] {
    [
        ("full", JalMtpConfig::tiny()),
        (
            "gru-ed",
            JalMtpConfig {
                lane_attention: LaneAttention::None,
                social: Social::None,
                selectors: false,
                ..JalMtpConfig::tiny()
            },
        ),
    ]
}

/// Largest |a - b| in units of `rel` x the largest |a| plus an absolute floor of 1e-6 (the lane
/// selector's output bias has a true gradient of exactly 0: both sides are rounding noise
/// there): at most 1 passes.
fn err(a: &[f32], b: &[f32], rel: f32) -> f32 {
    assert_eq!(a.len(), b.len());
    let scale = a.iter().fold(0.0f32, |m, x| m.max(x.abs()));
    let worst = a
        .iter()
        .zip(b)
        .fold(0.0f32, |m, (x, y)| m.max((x - y).abs()));
    worst / (rel * scale + 1e-6)
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().into_vec::<f32>().unwrap()
}

#[test]
fn forward_on_wgpu_equals_the_cpu() {
    let gpu = gpu();
    for (name, cfg) in configs() {
        let cpu = Device::flex();
        cpu.seed(3);
        let model = JalMtp::new(&cfg, &cpu).unwrap();
        let x = synthetic_inputs(&cfg, 3, &cpu);
        let on_gpu = model.clone().to_device(&gpu);
        let (a, b) = (model.forward(&x), on_gpu.forward(&x.to_device(&gpu)));
        for (what, u, v) in [
            (
                "trajectories",
                values(a.trajectories),
                values(b.trajectories),
            ),
            ("lane_logits", values(a.lane_logits), values(b.lane_logits)),
            ("traj_logits", values(a.traj_logits), values(b.traj_logits)),
        ] {
            let e = err(&u, &v, FORWARD_TOL);
            assert!(e <= 1.0, "{name} {what}: {e} x the tolerance");
        }
        // The top-k the predictions are made of.
        let rule = jalmtp_model::InferenceConfig::default();
        let (ta, tb) = (rule.select(&model.forward(&x), 2).unwrap(), {
            let o = on_gpu.forward(&x.to_device(&gpu));
            rule.select(&o, 2).unwrap()
        });
        let e = err(
            &values(ta.probabilities),
            &values(tb.probabilities),
            FORWARD_TOL,
        );
        assert!(e <= 1.0, "{name} top-k probabilities: {e} x the tolerance");
    }
}

/// Each parameter's gradient on both devices, as `(name, cpu values, wgpu values)`.
fn gradient_pairs(
    model: &JalMtp,
    g_cpu: &GradientsParams,
    g_gpu: &GradientsParams,
) -> Vec<(String, Vec<f32>, Vec<f32>)> {
    let mut out = Vec::new();
    for s in model.collect(None, None, false) {
        let id = ParamId::from(s.param_id.expect("parameters have ids"));
        let pair = match s.shape.len() {
            1 => g_cpu
                .get::<1>(id)
                .map(values)
                .zip(g_gpu.get::<1>(id).map(values)),
            2 => g_cpu
                .get::<2>(id)
                .map(values)
                .zip(g_gpu.get::<2>(id).map(values)),
            3 => g_cpu
                .get::<3>(id)
                .map(values)
                .zip(g_gpu.get::<3>(id).map(values)),
            r => panic!("{}: rank {r}", s.name),
        };
        let (a, b) = pair.unwrap_or_else(|| panic!("{}: a gradient is missing", s.name));
        out.push((s.name.clone(), a, b));
    }
    out
}

#[test]
fn one_training_step_on_wgpu_equals_the_cpu() {
    let gpu = gpu().autodiff();
    for (name, cfg) in configs() {
        let cpu = Device::flex().autodiff();
        cpu.seed(5);
        let model = JalMtp::new(&cfg, &cpu).unwrap();
        let x = synthetic_inputs(&cfg, 4, &cpu);
        let on_gpu = model.clone().fork(&gpu);
        for parts in [1, 2] {
            let (la, ga) = gradients_in_parts(&model, &x, parts).unwrap();
            let (lb, gb) = gradients_in_parts(&on_gpu, &x.to_device(&gpu), parts).unwrap();
            for (what, u, v) in [
                ("total", la.total, lb.total),
                ("reg", la.terms.reg, lb.terms.reg),
                ("lane_cls", la.terms.lane, lb.terms.lane),
                ("traj_cls", la.terms.traj, lb.terms.traj),
                ("waypoint", la.terms.wp, lb.terms.wp),
            ] {
                let e = err(&[u], &[v], GRAD_TOL);
                assert!(e <= 1.0, "{name} parts {parts} loss {what}: {u} vs {v}");
            }
            let pairs = gradient_pairs(&model, &ga, &gb);
            assert!(pairs.len() > 10, "{name}: {} gradients", pairs.len());
            for (param, u, v) in pairs {
                let e = err(&u, &v, GRAD_TOL);
                assert!(
                    e <= 1.0,
                    "{name} parts {parts} grad {param}: {e} x the tolerance"
                );
            }
        }
    }
}
