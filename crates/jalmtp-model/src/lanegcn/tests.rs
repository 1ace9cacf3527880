//! LaneGCN at a tiny size on hand-built inputs: shapes, the empty-context paths, the loss
//! against hand-computed values, and the top-K ordering. Parity with the PyTorch reference is
//! `tests/lanegcn_parity.rs`.

use burn::prelude::*;
use jalmtp_data::features::{ActorMapBatch, AgentFrame, LaneNodes};

use super::*;

/// Two scenarios: the first with 3 actors and 4 lane nodes in a row (successors, one left
/// pair), the second with 2 actors and no node.
pub(crate) fn batch(cfg: &LaneGcnConfig) -> ActorMapBatch {
    let (tp, tf, s) = (cfg.obs_len, cfg.fut_len, cfg.num_scales);
    let a = 5;
    let actors: Vec<f32> = (0..a * tp)
        .flat_map(|i| [0.5 + 0.01 * i as f32, 0.02 * (i % 3) as f32, 1.0])
        .collect();
    let ctrs = vec![0.0, 0.0, 4.0, 1.0, -3.0, 2.0, 0.0, 0.0, 10.0, -1.0];
    let mut future = Vec::new();
    for r in 0..a {
        for t in 0..tf {
            future.extend([ctrs[2 * r] + 0.5 * (t + 1) as f32, ctrs[2 * r + 1]]);
        }
    }
    let mut mask = vec![1.0f32; a * tf];
    // Actor 2 has no future; actor 4 only its first two steps.
    for t in 0..tf {
        mask[2 * tf + t] = 0.0;
        if t >= 2 {
            mask[4 * tf + t] = 0.0;
        }
    }
    let mut suc = vec![Vec::new(); s];
    let mut pre = vec![Vec::new(); s];
    suc[0] = vec![[0, 1], [1, 2]];
    pre[0] = vec![[1, 0], [2, 1]];
    if s > 1 {
        suc[1] = vec![[0, 2]];
        pre[1] = vec![[2, 0]];
    }
    ActorMapBatch {
        batch_size: 2,
        scenario_ids: vec!["a".into(), "b".into()],
        track_ids: vec!["f".into(), "g".into()],
        frames: vec![
            AgentFrame {
                origin: [0.0, 0.0],
                heading: 0.0
            };
            2
        ],
        actor_offsets: vec![0, 3, 5],
        actors,
        actor_ctrs: ctrs,
        actor_future: future,
        actor_future_mask: mask,
        node_offsets: vec![0, 4, 4],
        lane_nodes: LaneNodes {
            ctrs: vec![-2.0, 0.0, 2.0, 0.0, 6.0, 0.0, 2.0, 3.5],
            feats: vec![4.0, 0.0, 4.0, 0.0, 4.0, 0.0, 4.0, 0.0],
            meta: [0.0, 0.0, 0.0, 1.0].repeat(4),
            pre,
            suc,
            left: vec![[1, 3]],
            right: vec![[3, 1]],
        },
    }
}

#[test]
fn shapes_and_finite_outputs_with_and_without_lane_nodes() {
    let _rng = crate::rng_lock();
    let dev = Device::flex();
    let cfg = LaneGcnConfig::tiny();
    let model = LaneGcn::new(&cfg, &dev).unwrap();
    let b = batch(&cfg);
    let x = LaneGcnInputs::from_batch(&b, &cfg, &dev).unwrap();
    assert!(x.graph.is_some());
    // Scenario 2's actors (rows 3, 4) have no node within 6 m: no lane-to-actor pair.
    let m2a = x.m2a.as_ref().unwrap();
    let rows = m2a.u.clone().try_into_vec_as::<i64>().unwrap();
    assert!(rows.iter().all(|&r| r < 3), "{rows:?}");
    let out = model.forward(&x);
    assert_eq!(out.reg.dims(), [5, cfg.modes, cfg.fut_len, 2]);
    assert_eq!(out.cls.dims(), [5, cfg.modes]);
    let v = out.reg.clone().try_into_vec_as::<f32>().unwrap();
    assert!(v.iter().all(|x| x.is_finite()));

    // No lane node in the whole batch: the map blocks are skipped, the rest runs.
    let mut nomap = batch(&cfg);
    nomap.node_offsets = vec![0, 0, 0];
    nomap.lane_nodes = LaneNodes::empty(cfg.num_scales);
    let x = LaneGcnInputs::from_batch(&nomap, &cfg, &dev).unwrap();
    assert!(x.graph.is_none() && x.a2m.is_none() && x.m2a.is_none());
    let out = model.forward(&x);
    let v = out.cls.try_into_vec_as::<f32>().unwrap();
    assert!(v.len() == 5 * cfg.modes && v.iter().all(|x| x.is_finite()));
}

/// The scenario without lane nodes (the second of [`batch`]) forecasts the same alone and
/// beside one with nodes: its actors take `Att`'s no-context branch either way.
#[test]
fn a_scenario_without_lane_nodes_forecasts_the_same_in_any_batch() {
    let _rng = crate::rng_lock();
    let dev = Device::flex();
    let cfg = LaneGcnConfig::tiny();
    let model = LaneGcn::new(&cfg, &dev).unwrap();
    let both = batch(&cfg);
    let (tp, tf) = (cfg.obs_len, cfg.fut_len);
    let alone = ActorMapBatch {
        batch_size: 1,
        scenario_ids: vec!["b".into()],
        track_ids: vec!["g".into()],
        frames: both.frames[1..].to_vec(),
        actor_offsets: vec![0, 2],
        actors: both.actors[3 * tp * 3..].to_vec(),
        actor_ctrs: both.actor_ctrs[6..].to_vec(),
        actor_future: both.actor_future[3 * tf * 2..].to_vec(),
        actor_future_mask: both.actor_future_mask[3 * tf..].to_vec(),
        node_offsets: vec![0, 0],
        lane_nodes: LaneNodes::empty(cfg.num_scales),
    };
    let x = LaneGcnInputs::from_batch(&both, &cfg, &dev).unwrap();
    let mask = x.m2a_without_map.clone().unwrap();
    let rows = mask.try_into_vec_as::<f32>().unwrap();
    let c = cfg.actor_channels;
    assert!(rows[..3 * c].iter().all(|&m| m == 0.0) && rows[3 * c..].iter().all(|&m| m == 1.0));
    let in_batch = model.forward(&x).reg.narrow(0, 3, 2);
    let xa = LaneGcnInputs::from_batch(&alone, &cfg, &dev).unwrap();
    assert!(xa.graph.is_none() && xa.m2a_without_map.is_none());
    let by_itself = model.forward(&xa).reg;
    let (a, b) = (
        in_batch.try_into_vec_as::<f32>().unwrap(),
        by_itself.try_into_vec_as::<f32>().unwrap(),
    );
    assert_eq!(a.len(), b.len());
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-5, "worst difference {worst}");
    // The first scenario has nodes and is unaffected: every batch of it alike has no mask.
    let first = LaneGcnInputs::from_batch(&batch(&cfg), &cfg, &dev).unwrap();
    assert!(first.graph.is_some());
}

#[test]
fn bad_batches_are_refused() {
    let _rng = crate::rng_lock();
    let dev = Device::flex();
    let cfg = LaneGcnConfig::tiny();
    let mut b = batch(&cfg);
    b.lane_nodes.left.push([0, 9]);
    let e = LaneGcnInputs::from_batch(&b, &cfg, &dev)
        .unwrap_err()
        .to_string();
    assert!(e.contains("past the batch's 4 nodes"), "{e}");
    let mut b = batch(&cfg);
    b.actors[3] = f32::NAN;
    let e = LaneGcnInputs::from_batch(&b, &cfg, &dev)
        .unwrap_err()
        .to_string();
    assert!(e.contains("actors") && e.contains("non-finite"), "{e}");
    let mut b = batch(&cfg);
    b.actor_offsets = vec![0, 3, 3];
    assert!(
        LaneGcnInputs::from_batch(&b, &cfg, &dev).is_err(),
        "a scenario without actors"
    );
    let mut b = batch(&cfg);
    b.actor_ctrs.pop();
    assert!(LaneGcnInputs::from_batch(&b, &cfg, &dev).is_err());
}

/// The loss on hand-set outputs (no network): worked out by hand in the comments.
#[test]
fn loss_by_hand() {
    let dev = Device::flex();
    let cfg = LaneGcnConfig {
        modes: 2,
        fut_len: 2,
        ..LaneGcnConfig::tiny()
    };
    // Three actors, two steps. Truth: actor 0 (0,0) -> (1,0); actor 1 (0,0) -> (10,0) (far
    // from both modes); actor 2 has no future.
    let reg = Tensor::<4>::from_data(
        TensorData::new(
            vec![
                0.0f32, 0.0, 1.0, 0.5, 0.0, 0.0, 4.0, 0.0, // actor 0: modes 0, 1
                0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 2.0, 0.0, // actor 1
                0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, // actor 2
            ],
            [3, 2, 2, 2],
        ),
        &dev,
    );
    let cls = Tensor::<2>::from_data([[1.0f32, 0.9], [0.3, 0.0], [5.0, -5.0]], &dev);
    let future = vec![
        0.0f32, 0.0, 1.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    ];
    let mask = vec![1.0f32, 1.0, 1.0, 1.0, 0.0, 0.0];
    let x = LaneGcnInputs {
        batch_size: 1,
        actor_offsets: vec![0, 3],
        actors: Tensor::zeros([3, cfg.obs_len, 3], &dev),
        actor_ctrs: Tensor::zeros([3, 2], &dev),
        future: Tensor::from_data(TensorData::new(future.clone(), [3, 2, 2]), &dev),
        future_mask: Tensor::from_data(TensorData::new(mask.clone(), [3, 2]), &dev),
        future_values: future,
        future_mask_values: mask,
        graph: None,
        a2m: None,
        m2a: None,
        a2a: None,
        m2a_without_map: None,
    };
    let l = lanegcn_loss(&reg, &cls, &x, &cfg).unwrap();
    // Actor 0: endpoint distances 0.5 and 3, best mode 0 (< 2 m), mode 1 is 2.5 m worse
    // (> 0.2): margin term 0.2 - (1.0 - 0.9) = 0.1, active. Actor 1: best mode 1 at 8 m,
    // beyond 2 m: no margin term. cls = 0.1 / 1.
    assert_eq!(l.num_cls, 1);
    assert!((l.cls - 0.1).abs() < 1e-6, "{}", l.cls);
    // Regression of the best modes over 4 valid steps: actor 0's (0, 0.5) -> 0.5 * 0.25;
    // actor 1's (8, 0) -> 8 - 0.5. (0.125 + 7.5) / 4.
    assert_eq!(l.num_reg, 4);
    assert!((l.reg - 7.625 / 4.0).abs() < 1e-5, "{}", l.reg);
    let total = l.total.into_scalar::<f32>();
    assert!((total - (0.1 + 7.625 / 4.0) as f32).abs() < 1e-5);
    // No future at all: a typed error, not a NaN.
    let mut none = x.clone();
    none.future_mask_values = vec![0.0; 6];
    assert!(matches!(
        lanegcn_loss(&reg, &cls, &none, &cfg),
        Err(ModelError::NoGroundTruth)
    ));
}

#[test]
fn top_k_is_sorted_and_tempered() {
    let _rng = crate::rng_lock();
    let dev = Device::flex();
    let cfg = LaneGcnConfig::tiny();
    let model = LaneGcn::new(&cfg, &dev).unwrap();
    let x = LaneGcnInputs::from_batch(&batch(&cfg), &cfg, &dev).unwrap();
    let cls = Tensor::<2>::from_data(
        [
            [0.0f32, 2.0, 1.0],
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [3.0, 3.0, -1.0],
            [0.0, 0.0, 0.0],
        ],
        &dev,
    );
    let reg = Tensor::<4>::from_data(
        TensorData::new(
            (0..5 * 3 * cfg.fut_len * 2)
                .map(|i| i as f32)
                .collect::<Vec<_>>(),
            [5, 3, cfg.fut_len, 2],
        ),
        &dev,
    );
    let out = LaneGcnOutput { reg, cls };
    let top = model.focal_top_k(&out, &x, 2).unwrap();
    // Scenario 0: modes 1 then 2; softmax(2, 1) renormalised = (e / (e + 1), 1 / (e + 1)).
    let e = std::f32::consts::E;
    assert!((top.probabilities[0] - e / (e + 1.0)).abs() < 1e-6);
    let t2 = cfg.fut_len * 2;
    assert_eq!(top.trajectories[0], (t2) as f32, "mode 1 of actor 0 first");
    // Scenario 1 (focal row 3): a tie, kept in mode order.
    assert_eq!(top.trajectories[2 * t2], ((3 * 3) * t2) as f32);
    assert!((top.probabilities[2] - 0.5).abs() < 1e-6);
    // Temperature 2 flattens.
    let warm = model
        .clone()
        .with_temperature(2.0)
        .focal_top_k(&out, &x, 2)
        .unwrap();
    let w = (0.5f32).exp();
    assert!((warm.probabilities[0] - w / (w + 1.0)).abs() < 1e-6);
    assert!(model.focal_top_k(&out, &x, 4).is_err());
    assert!(model.focal_top_k(&out, &x, 0).is_err());
}

#[test]
fn weights_round_trip_and_param_count() {
    let _rng = crate::rng_lock();
    let dev = Device::flex();
    let m = LaneGcn::new(&LaneGcnConfig::tiny(), &dev).unwrap();
    let bytes = crate::run_folder::model_to_safetensors(&m).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("w.safetensors");
    std::fs::write(&p, bytes).unwrap();
    let other = LaneGcn::new(&LaneGcnConfig::tiny(), &dev).unwrap();
    let loaded = crate::run_folder::load_model_weights(other, &p).unwrap();
    let x = LaneGcnInputs::from_batch(&batch(&LaneGcnConfig::tiny()), &LaneGcnConfig::tiny(), &dev)
        .unwrap();
    let a = m.forward(&x).reg.try_into_vec_as::<f32>().unwrap();
    let b = loaded.forward(&x).reg.try_into_vec_as::<f32>().unwrap();
    assert_eq!(a, b);
    // The paper's network: about 3.7 M weights in LaneGCN's code; this count is for the
    // Argoverse 1 sizes (20 + 30 steps, 6 modes, 6 scales).
    let paper = LaneGcn::new(&LaneGcnConfig::default(), &dev).unwrap();
    let n = burn::module::Module::num_params(&paper);
    assert!((3_000_000..4_500_000).contains(&n), "{n}");
}
