//! Loss by hand, checkpoints (round trip, corrupt files), input validation, training.

use std::path::PathBuf;

use burn::prelude::*;
use jalmtp_data::features::{AgentFrame, FeatureBatch};
use jalmtp_model::training::TrainConfig;
use jalmtp_model::{
    InferenceConfig, Inputs, JalMtp, JalMtpConfig, LaneAttention, ModelError, Output, Social,
    Trainer, loss, parity,
};

fn fixtures() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures"))
}

fn t<const D: usize>(v: Vec<f32>, shape: [usize; D], dev: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(v, shape), dev)
}

fn zero_batch(cfg: &JalMtpConfig, b: usize) -> FeatureBatch {
    let (tp, tf, m, n, h) = cfg.input_dims();
    FeatureBatch {
        batch_size: b,
        scenario_ids: vec!["s".into(); b],
        track_ids: vec!["t".into(); b],
        frames: vec![
            AgentFrame {
                origin: [0.0, 0.0],
                heading: 0.0
            };
            b
        ],
        history: (0..b * tp * 2).map(|i| (i % 7) as f32 * 0.3).collect(),
        history_mask: vec![1.0; b * tp],
        future: (0..b * tf * 2).map(|i| (i % 5) as f32).collect(),
        future_mask: vec![1.0; b * tf],
        agents: vec![0.0; b * m * tp * 2],
        agents_mask: vec![0.0; b * m * tp],
        rollouts: vec![0.0; b * m * tf * 2],
        lanes: (0..b * n * h * 2).map(|i| (i % 11) as f32 * 2.0).collect(),
        lanes_mask: vec![1.0; b * n],
        relation_mask: vec![0.0; b * n * h * m],
        relation_offset: vec![0.0; b * n * h * m * 2],
    }
}

/// B = 1, N = 2 lanes, K = 2, T_p = 2, T_f = 2, H = 2, lookahead 1; every term by hand.
#[test]
fn loss_hand_computed() {
    let dev = Device::flex();
    let cfg = JalMtpConfig {
        obs_len: 2,
        fut_len: 2,
        max_agents: 1,
        max_lanes: 2,
        lane_nodes: 2,
        modes: 2,
        waypoint_lookahead: 1,
        ..Default::default()
    };
    let x = Inputs {
        history: t(vec![-1., 0., 0., 0.], [1, 2, 2], &dev),
        history_mask: t(vec![1., 1.], [1, 2], &dev),
        future: t(vec![1., 0., 2., 0.], [1, 2, 2], &dev),
        future_mask: t(vec![1., 1.], [1, 2], &dev),
        agents: Tensor::zeros([1, 1, 2, 2], &dev),
        agents_mask: Tensor::zeros([1, 1, 2], &dev),
        // lane 0 on the x-axis (D1 = 0), lane 1 at y = 5 (D1 = 5).
        lanes: t(vec![0., 0., 10., 0., 0., 5., 10., 5.], [1, 2, 2, 2], &dev),
        lanes_mask: t(vec![1., 1.], [1, 2], &dev),
        relation_mask: Tensor::zeros([1, 2, 2, 1], &dev),
        relation_offset: Tensor::zeros([1, 2, 2, 1, 2], &dev),
    };
    // lane 0: mode 0 = (1,1),(2,1) -> L1 ade 1; mode 1 = (1,0),(3,0) -> 0.5. Lane 1 far off.
    let mut tr = vec![1., 1., 2., 1., 1., 0., 3., 0.];
    tr.extend([50.0f32; 8]);
    let out = Output {
        trajectories: t(tr, [1, 2, 2, 2, 2], &dev),
        // decoder waypoints all (1, 0): targets future[0], future[1] -> errors 0, 1 per mode.
        waypoints: t([1.0f32, 0.0].repeat(8), [1, 2, 2, 2, 2], &dev),
        // encoder waypoint (0, 0) vs history[1] = (0, 0): error 0.
        encoder_waypoints: Tensor::zeros([1, 2, 1, 2], &dev),
        lane_logits: Tensor::zeros([1, 2], &dev),
        traj_logits: Tensor::zeros([1, 2, 2], &dev),
        decoded_lane: None,
    };
    let l = loss(&out, &x, &cfg).unwrap();
    let get = |v: &Tensor<1>| v.clone().into_scalar::<f32>();
    let ln2 = std::f32::consts::LN_2;
    assert!(
        (get(&l.terms.reg) - 0.5).abs() < 1e-6,
        "reg {}",
        get(&l.terms.reg)
    );
    assert!((get(&l.terms.lane) - ln2).abs() < 1e-6);
    assert!((get(&l.terms.traj) - ln2).abs() < 1e-6);
    // (0 + 2 x (0 + 1)) / (1 + 2 x 2) = 0.4
    assert!(
        (get(&l.terms.wp) - 0.4).abs() < 1e-6,
        "wp {}",
        get(&l.terms.wp)
    );
    assert!((get(&l.total) - (0.9 + 2.0 * ln2)).abs() < 1e-5);
}

#[test]
fn loss_without_ground_truth_is_an_error() {
    let dev = Device::flex();
    let cfg = JalMtpConfig::tiny();
    let mut b = zero_batch(&cfg, 2);
    b.future_mask.iter_mut().for_each(|v| *v = 0.0);
    let x = Inputs::from_batch(&b, &cfg, &dev).unwrap();
    let model = JalMtp::new(&cfg, &dev).unwrap();
    let out = model.forward(&x);
    assert!(matches!(
        loss(&out, &x, &cfg),
        Err(ModelError::NoGroundTruth)
    ));
}

#[test]
fn inputs_reject_bad_shapes_and_nan() {
    let dev = Device::flex();
    let cfg = JalMtpConfig::tiny();
    let mut b = zero_batch(&cfg, 1);
    b.lanes.pop();
    let e = Inputs::from_batch(&b, &cfg, &dev).unwrap_err();
    assert!(matches!(e, ModelError::Shape { field: "lanes", .. }), "{e}");
    let mut b = zero_batch(&cfg, 1);
    b.history[3] = f32::NAN;
    let e = Inputs::from_batch(&b, &cfg, &dev).unwrap_err();
    assert!(matches!(e, ModelError::NonFinite("history")), "{e}");
    let mut b = zero_batch(&cfg, 1);
    b.batch_size = 0;
    assert!(Inputs::from_batch(&b, &cfg, &dev).is_err());
}

#[test]
fn forward_shapes_all_variants_and_top_k() {
    let dev = Device::flex();
    for la in [
        LaneAttention::None,
        LaneAttention::Pooled,
        LaneAttention::RecurrentVector,
        LaneAttention::Overall,
        LaneAttention::WindowNoR,
        LaneAttention::Rla,
    ] {
        for social in [Social::None, Social::Gat, Social::S2l] {
            let cfg = JalMtpConfig {
                lane_attention: la,
                social,
                ..JalMtpConfig::tiny()
            };
            let x = Inputs::from_batch(&zero_batch(&cfg, 2), &cfg, &dev).unwrap();
            let model = JalMtp::new(&cfg, &dev).unwrap();
            // Only GRU ED skips the lane features (computing them unused leaked autodiff graph).
            assert_eq!(
                model.rla.uses_lane_features(),
                la != LaneAttention::None,
                "{la:?}"
            );
            let out = model.forward(&x);
            assert_eq!(out.trajectories.dims(), [2, 3, 2, 7, 2]);
            assert_eq!(out.traj_logits.dims(), [2, 3, 2]);
            let top = InferenceConfig::default().select(&out, 2).unwrap();
            assert_eq!(top.trajectories.dims(), [2, 2, 7, 2]);
            let p = top.probabilities.try_into_vec_as::<f32>().unwrap();
            assert!(
                (p[0] + p[1] - 1.0).abs() < 1e-5 && p[0] >= p[1],
                "{la:?} {social:?} {p:?}"
            );
            assert!(InferenceConfig::default().select(&out, 7).is_err());
        }
    }
}

#[test]
fn checkpoint_round_trip_and_corrupt_files() {
    let dev = Device::flex();
    let cfg = JalMtpConfig::tiny();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.safetensors");
    let model = JalMtp::new(&cfg, &dev).unwrap();
    parity::save(&model, &path).unwrap();
    parity::save(&model, &path).unwrap(); // overwrite works
    let back = parity::load(&path, &dev).unwrap();
    assert_eq!(back.config(), &cfg);
    let x = Inputs::from_batch(&zero_batch(&cfg, 1), &cfg, &dev).unwrap();
    let a = model
        .forward(&x)
        .trajectories
        .try_into_vec_as::<f32>()
        .unwrap();
    let b = back
        .forward(&x)
        .trajectories
        .try_into_vec_as::<f32>()
        .unwrap();
    assert_eq!(a, b);

    // Truncated weights.
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.safetensors");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    std::fs::copy(parity::config_path(&path), parity::config_path(&cut)).unwrap();
    let e = parity::load(&cut, &dev).unwrap_err();
    assert!(matches!(e, ModelError::Checkpoint { .. }), "{e}");
    assert!(e.to_string().contains("cut.safetensors"), "{e}");
    // Garbage.
    std::fs::write(&cut, b"not a safetensors file").unwrap();
    assert!(parity::load(&cut, &dev).is_err());
    // Weights of another config (hidden 16) do not fit.
    let other = JalMtp::new(
        &JalMtpConfig {
            hidden: 16,
            ..cfg.clone()
        },
        &dev,
    )
    .unwrap();
    let wrong = dir.path().join("wrong.safetensors");
    parity::save(&other, &wrong).unwrap();
    std::fs::copy(parity::config_path(&path), parity::config_path(&wrong)).unwrap();
    assert!(parity::load(&wrong, &dev).is_err());
    // Missing / broken config.
    assert!(parity::load(&dir.path().join("none.safetensors"), &dev).is_err());
    std::fs::write(parity::config_path(&path), "{ hidden: ").unwrap();
    let e = parity::load(&path, &dev).unwrap_err();
    assert!(e.to_string().contains("m.json"), "{e}");
}

/// The `rla_s2l` parity fixture: its weights on `dev` and its two input scenarios.
fn rla_s2l_fixture(dev: &Device) -> (JalMtp, FeatureBatch) {
    let dir = fixtures().join("rla_s2l");
    let model = parity::load(&dir.join("weights.safetensors"), dev).unwrap();
    let text = std::fs::read_to_string(dir.join("inputs.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let f = |k: &str| -> Vec<f32> {
        v[k]["data"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap() as f32)
            .collect()
    };
    let mut b = zero_batch(model.config(), 2);
    b.history = f("history");
    b.history_mask = f("history_mask");
    b.future = f("future");
    b.future_mask = f("future_mask");
    b.agents = f("agents");
    b.agents_mask = f("agents_mask");
    b.lanes = f("lanes");
    b.lanes_mask = f("lanes_mask");
    b.relation_mask = f("relation_mask");
    b.relation_offset = f("relation_offset");
    (model, b)
}

#[test]
fn training_reduces_loss_on_fixed_batch() {
    let dev = Device::flex().autodiff();
    dev.seed(7);
    let (model, b) = rla_s2l_fixture(&dev);
    let cfg = model.config().clone();
    let x = Inputs::from_batch(&b, &cfg, &dev).unwrap();
    let mut tr = Trainer::new(model, &TrainConfig::default());
    let first = tr.step(&x).unwrap();
    let mut last = first;
    for _ in 0..15 {
        last = tr.step(&x).unwrap();
    }
    assert!(last.total < 0.9 * first.total, "{first:?} -> {last:?}");
    assert!(last.terms.wp < first.terms.wp, "waypoint branch trains");
}

/// The worst gradient difference of each parameter, relative to `rel` of the tensor's largest
/// entry with an absolute floor of 1e-6 (the lane selector's output bias has a true gradient
/// of exactly 0, a constant added to every lane's logit, so both sides are rounding noise
/// there): `err <= 1` passes. Panics when one side has a gradient the other lacks.
fn grad_errors(
    model: &JalMtp,
    g1: &burn::optim::GradientsParams,
    g2: &burn::optim::GradientsParams,
    rel: f32,
) -> Vec<(String, f32)> {
    use burn::module::ParamId;
    use burn::store::ModuleSnapshot;
    let mut out = Vec::new();
    for s in model.collect(None, None, false) {
        let id = ParamId::from(s.param_id.unwrap());
        let diff = |a: Option<Vec<f32>>, b: Option<Vec<f32>>| match (a, b) {
            (Some(a), Some(b)) => {
                assert_eq!(a.len(), b.len(), "{}", s.name);
                let scale = a.iter().fold(0.0f32, |m, x| m.max(x.abs()));
                let worst = a
                    .iter()
                    .zip(&b)
                    .fold(0.0f32, |m, (x, y)| m.max((x - y).abs()));
                worst / (rel * scale + 1e-6)
            }
            (None, None) => 0.0,
            (a, b) => panic!(
                "{}: gradient in one only ({} / {})",
                s.name,
                a.is_some(),
                b.is_some()
            ),
        };
        let err = match s.shape.len() {
            1 => diff(
                g1.get::<1>(id).map(|t| t.try_into_vec_as::<f32>().unwrap()),
                g2.get::<1>(id).map(|t| t.try_into_vec_as::<f32>().unwrap()),
            ),
            2 => diff(
                g1.get::<2>(id).map(|t| t.try_into_vec_as::<f32>().unwrap()),
                g2.get::<2>(id).map(|t| t.try_into_vec_as::<f32>().unwrap()),
            ),
            3 => diff(
                g1.get::<3>(id).map(|t| t.try_into_vec_as::<f32>().unwrap()),
                g2.get::<3>(id).map(|t| t.try_into_vec_as::<f32>().unwrap()),
            ),
            r => panic!("rank {r}"),
        };
        out.push((s.name.clone(), err));
    }
    out
}

/// The batch split across threads gives the whole batch's loss and gradients: the same step,
/// two graphs. Also with a scenario without ground truth (its part still averages over the
/// whole batch's count).
#[test]
fn split_batch_gradients_match_the_whole_batch() {
    use jalmtp_model::training::gradients_in_parts;
    let dev = Device::flex().autodiff();
    let (model, mut b) = rla_s2l_fixture(&dev);
    let cfg = model.config().clone();
    for no_gt_second in [false, true] {
        if no_gt_second {
            let tf = cfg.fut_len;
            b.future_mask[tf..].iter_mut().for_each(|m| *m = 0.0);
        }
        let x = Inputs::from_batch(&b, &cfg, &dev).unwrap();
        let (whole, g1) = gradients_in_parts(&model, &x, 1).unwrap();
        let (split, g2) = gradients_in_parts(&model, &x, 2).unwrap();
        let close = |a: f32, b: f32| (a - b).abs() <= 1e-5 * (1.0 + a.abs());
        assert!(
            close(whole.total, split.total)
                && close(whole.terms.reg, split.terms.reg)
                && close(whole.terms.lane, split.terms.lane)
                && close(whole.terms.traj, split.terms.traj)
                && close(whole.terms.wp, split.terms.wp),
            "{whole:?} vs {split:?}"
        );
        let errs = grad_errors(&model, &g1, &g2, 1e-3);
        for (name, err) in &errs {
            assert!(
                *err <= 1.0,
                "{name} (no GT in part 2: {no_gt_second}): err/tol {err}"
            );
        }
        assert!(errs.len() > 20, "every parameter compared ({})", errs.len());
    }
}

/// Training decodes only the lane closest to the ground truth (`forward_train`); the loss and
/// every gradient equal those of the pass that decodes all lanes and picks that lane (loss terms
/// within 1e-5, gradients within 1e-4 of each tensor's largest entry), for every lane-attention
/// and social variant, with and without selectors.
#[test]
fn best_lane_decoding_matches_all_lanes() {
    let dev = Device::flex().autodiff();
    let (_, b) = rla_s2l_fixture(&dev);
    let base = rla_s2l_fixture(&dev).0.config().clone();
    let variants = [
        (LaneAttention::Rla, Social::S2l, true),
        (LaneAttention::Rla, Social::S2l, false),
        (LaneAttention::Overall, Social::Gat, true),
        (LaneAttention::WindowNoR, Social::None, true),
        (LaneAttention::Pooled, Social::S2l, true),
        (LaneAttention::RecurrentVector, Social::S2l, true),
        (LaneAttention::None, Social::None, true),
    ];
    for (att, social, selectors) in variants {
        let cfg = JalMtpConfig {
            lane_attention: att,
            social,
            selectors,
            ..base.clone()
        };
        let model = JalMtp::new(&cfg, &dev).unwrap();
        let x = Inputs::from_batch(&b, &cfg, &dev).unwrap();
        let all = model.forward(&x);
        let best = model.forward_train(&x);
        let [bs, n, k, tf, _] = all.trajectories.dims();
        assert!(n > 1, "the fixture has several lanes");
        assert_eq!(best.trajectories.dims(), [bs, 1, k, tf, 2]);
        let la = loss(&all, &x, &cfg).unwrap();
        let lb = loss(&best, &x, &cfg).unwrap();
        let v = |t: &Tensor<1>| t.clone().into_scalar::<f32>();
        for (name, a, b) in [
            ("total", &la.total, &lb.total),
            ("reg", &la.terms.reg, &lb.terms.reg),
            ("lane_cls", &la.terms.lane, &lb.terms.lane),
            ("traj_cls", &la.terms.traj, &lb.terms.traj),
            ("waypoint", &la.terms.wp, &lb.terms.wp),
        ] {
            let (a, b) = (v(a), v(b));
            assert!(
                (a - b).abs() <= 1e-5 * (1.0 + a.abs()),
                "{att:?}/{social:?}/{selectors}: {name} {a} vs {b}"
            );
        }
        let g1 = burn::optim::GradientsParams::from_grads(la.total.backward(), &model);
        let g2 = burn::optim::GradientsParams::from_grads(lb.total.backward(), &model);
        let errs = grad_errors(&model, &g1, &g2, 1e-4);
        for (name, err) in &errs {
            assert!(
                *err <= 1.0,
                "{att:?}/{social:?}/{selectors}: {name} err/tol {err}"
            );
        }
        assert!(errs.len() > 10, "parameters compared ({})", errs.len());
    }
}

/// The fused training ops (GRU update, window attention; `layers::fused_train`) give the loss
/// and every gradient of burn's own ops, in every lane-attention and social variant.
#[test]
fn fused_training_ops_match_burn_ops() {
    use jalmtp_model::network::layers::fused_train;
    let dev = Device::flex().autodiff();
    let (_, b) = rla_s2l_fixture(&dev);
    let base = rla_s2l_fixture(&dev).0.config().clone();
    let variants = [
        (LaneAttention::Rla, Social::S2l),
        (LaneAttention::Overall, Social::Gat),
        (LaneAttention::WindowNoR, Social::None),
        (LaneAttention::Pooled, Social::S2l),
        (LaneAttention::None, Social::None),
    ];
    for (att, social) in variants {
        let cfg = JalMtpConfig {
            lane_attention: att,
            social,
            ..base.clone()
        };
        let model = JalMtp::new(&cfg, &dev).unwrap();
        let x = Inputs::from_batch(&b, &cfg, &dev).unwrap();
        let before = fused_train::calls_on_this_thread();
        let fused = loss(&model.forward_train(&x), &x, &cfg).unwrap();
        let calls = fused_train::calls_on_this_thread() - before;
        let reference = fused_train::with_burn_ops(|| {
            let l = loss(&model.forward_train(&x), &x, &cfg).unwrap();
            let g = burn::optim::GradientsParams::from_grads(l.total.backward(), &model);
            (l.total.into_scalar::<f32>(), g)
        });
        assert_eq!(
            fused_train::calls_on_this_thread() - before,
            calls,
            "{att:?}: the reference pass ran burn's ops only"
        );
        // Every GRU step is fused; the window variants also fuse their attention.
        assert!(calls > 10, "{att:?}/{social:?}: {calls} fused ops ran");
        let (a, b_) = (fused.total.clone().into_scalar::<f32>(), reference.0);
        assert!(
            (a - b_).abs() <= 1e-5 * (1.0 + a.abs()),
            "{att:?}/{social:?}: loss {a} vs {b_}"
        );
        let g = burn::optim::GradientsParams::from_grads(fused.total.backward(), &model);
        let errs = grad_errors(&model, &g, &reference.1, 1e-4);
        for (name, err) in &errs {
            assert!(*err <= 1.0, "{att:?}/{social:?}: {name} err/tol {err}");
        }
        assert!(errs.len() > 10, "parameters compared ({})", errs.len());
    }
}

/// The trajectory selector learns once the modes of a lane differ: on a fixed batch, with the
/// mode embedding at every decoder step (the default), its loss falls well below ln K and its
/// logits differ between the modes; with the embedding only in the initial state (the original
/// specification, `mode_input: false`) the modes stay alike and the loss stays near ln K.
#[test]
fn trajectory_selector_learns_when_modes_differ() {
    let dev = Device::flex().autodiff();
    let (fixture, b) = rla_s2l_fixture(&dev);
    let ln_k = (fixture.config().modes as f32).ln();
    let run = |mode_input: bool| {
        let base = fixture.config().clone();
        let cfg = JalMtpConfig {
            mode_input,
            loss: jalmtp_model::LossConfig {
                traj_selector_detach: true,
                ..base.loss.clone()
            },
            ..base
        };
        dev.seed(3);
        let x = Inputs::from_batch(&b, &cfg, &dev).unwrap();
        let mut tr = Trainer::new(JalMtp::new(&cfg, &dev).unwrap(), &TrainConfig::default());
        let mut last = tr.step(&x).unwrap();
        for _ in 0..60 {
            last = tr.step(&x).unwrap();
        }
        let out = tr.model.forward(&x);
        let logits = out.traj_logits.into_data().try_to_vec::<f32>().unwrap();
        let spread = logits
            .chunks(cfg.modes)
            .map(|m| {
                m.iter().fold(f32::MIN, |a, &v| a.max(v))
                    - m.iter().fold(f32::MAX, |a, &v| a.min(v))
            })
            .fold(0.0f32, f32::max);
        (last.terms.traj, spread)
    };
    let (with, with_spread) = run(true);
    let (without, without_spread) = run(false);
    // Measured: 0.53 (spread 0.80) with, 0.69 = ln 2 (spread 0.09) without.
    assert!(with < 0.85 * ln_k, "traj loss {with} vs ln K {ln_k}");
    assert!(
        with_spread > 0.4,
        "logits differ between modes: spread {with_spread}"
    );
    assert!(
        without > 0.95 * ln_k,
        "legacy decoder: {without} vs ln K {ln_k}"
    );
    assert!(
        without_spread < 0.5 * with_spread,
        "{without_spread} vs {with_spread}"
    );
}
