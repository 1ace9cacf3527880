//! The loop driving LaneGCN at a tiny size on synthetic inputs (built directly, so these tests
//! do not depend on the feature extraction): exact resume, the run folder as a predictor, the
//! temperature fit, typed option and config errors, and the network tag of run configs.

use std::fs;
use std::path::Path;

use burn::tensor::Device;
use jalmtp_data::features::{ActorMapConfig, ActorMapFeatures, LaneNodes};

use super::*;
use crate::inference::{ModelPredictor, store_temperature};
use crate::lanegcn::LaneGcnConfig;

fn tiny() -> LaneGcnConfig {
    LaneGcnConfig {
        fut_len: 4,
        obs_len: 5,
        ..LaneGcnConfig::tiny()
    }
}

fn features(c: &LaneGcnConfig) -> ActorMapConfig {
    ActorMapConfig::new(&c.actor_map_sizes(), &Default::default())
}

/// A focal agent driving +x at one of four speeds beside a second actor, on a lane of three
/// nodes along x with a parallel neighbour.
fn item(i: usize, c: &LaneGcnConfig) -> ActorMapFeatures {
    let v = 0.5 + (i % 4) as f32 * 0.25;
    let (tp, tf) = (c.obs_len, c.fut_len);
    let mut actors = Vec::new();
    for a in 0..2 {
        for t in 0..tp {
            actors.extend([if t == 0 { 0.0 } else { v * (1 + a) as f32 }, 0.0, 1.0]);
        }
    }
    let ctrs = vec![0.0, 0.0, -6.0, 3.0];
    let mut future = Vec::new();
    for a in 0..2 {
        for t in 1..=tf {
            future.extend([ctrs[2 * a] + v * (1 + a) as f32 * t as f32, ctrs[2 * a + 1]]);
        }
    }
    let mut suc = vec![Vec::new(); c.num_scales];
    let mut pre = vec![Vec::new(); c.num_scales];
    suc[0] = vec![[0, 1], [1, 2]];
    pre[0] = vec![[1, 0], [2, 1]];
    ActorMapFeatures {
        scenario_id: format!("s{i}"),
        track_id: "focal".into(),
        frame: super::tests::TINY_FRAME,
        actor_ids: vec!["focal".into(), "other".into()],
        actors,
        actor_ctrs: ctrs,
        actor_future: Some(future),
        actor_future_mask: Some(vec![1.0; 2 * tf]),
        lane_nodes: LaneNodes {
            ctrs: vec![-4.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 3.5],
            feats: vec![4.0, 0.0, 4.0, 0.0, 4.0, 0.0, 4.0, 0.0],
            meta: vec![0.0; 16],
            pre,
            suc,
            left: vec![[1, 3]],
            right: vec![[3, 1]],
        },
    }
}

fn run_cfg(epochs: usize) -> LaneGcnRunConfig {
    LaneGcnRunConfig::for_model(tiny(), super::tests::tiny_training(epochs, 13))
}

fn train(dir: &Path, epochs: usize, resume: bool) -> TrainOutcome {
    let cfg = run_cfg(epochs);
    NetworkRunConfig::validate(&cfg).unwrap();
    super::tests::fit_synthetic(
        LaneGcnTask::new(cfg.model.clone()),
        cfg.training.clone(),
        serde_json::to_string_pretty(&cfg).unwrap(),
        dir,
        resume,
        (tiny(), item),
        || collate_actor_maps(features(&tiny())),
    )
    .unwrap()
}

#[test]
fn lanegcn_trains_and_resumes_exactly() {
    super::tests::trains_and_resumes_exactly(train, |straight, out| {
        let r = &out.records[0];
        assert!(r.train_loss_reg.is_some() && r.train_loss_traj.is_some());
        assert!(r.train_loss_lane.is_none() && r.train_loss_wp.is_none());
        // The loss falls on this easy data.
        assert!(
            out.records[1].train_loss < out.records[0].train_loss,
            "{:?}",
            out.records
        );

        // The run folder loads as a LaneGCN predictor; the temperature fit rewrites best/.
        let p = ModelPredictor::load(straight).unwrap();
        assert_eq!(p.network(), Network::LaneGcn);
        assert_eq!(p.lanegcn_config(), Some(&run_cfg(2)));
        assert!(p.jalmtp_config().is_none());
        assert_eq!((p.k(), p.max_k()), (3, 3));
        let feats: Vec<ActorMapFeatures> = (0..4).map(|i| item(i, &tiny())).collect();
        let preds = p.predict_actor_maps(&feats).unwrap();
        assert_eq!(preds.len(), 4);
        assert_eq!(preds[0].trajectories.len(), 3);
        assert_eq!(preds[0].trajectories[0].len(), 4);
        let s: f64 = preds[0].probabilities.iter().sum();
        assert!((s - 1.0).abs() < 1e-9);
        // Map frame: origin (10, 20), so no forecast starts at the local origin.
        assert!(preds[0].trajectories[0][0][0] > 5.0);
        let best = RunDir::new(straight).best().dir;
        store_temperature(&best, 0.5).unwrap();
        let p = ModelPredictor::load(straight).unwrap();
        assert_eq!(p.lanegcn_config().unwrap().model.score_temperature, 0.5);
        verify_manifest(&best.join(CHECKPOINT_MODEL)).unwrap();
    });
}

#[test]
fn options_and_features_of_the_other_network_are_typed_errors() {
    let _rng = crate::rng_lock();
    let dir = tempfile::tempdir().unwrap();
    train(dir.path(), 1, false);
    let p = || ModelPredictor::load(dir.path()).unwrap();
    let option = super::tests::invalid_option;
    assert_eq!(option(p().with_k(4).err().unwrap()), "k", "3 modes");
    assert!(p().with_k(2).is_ok());
    let nms = crate::inference::selection::Selection::Nms { radius: 2.0 };
    assert_eq!(option(p().with_selection(nms).err().unwrap()), "selection");
    assert!(
        p().with_selection(crate::inference::selection::Selection::TopK)
            .is_ok()
    );
    assert!(matches!(
        p().predict_features(&[]),
        Err(TrainError::WrongNetwork { .. })
    ));
    assert!(matches!(
        p().fit_temperature(&[]),
        Err(TrainError::WrongNetwork { .. })
    ));
    // A JAL-MTP reader refuses the LaneGCN config instead of reading defaults.
    let e = JalMtpRunConfig::read_saved(&RunDir::new(dir.path()).config_path()).unwrap_err();
    assert!(matches!(e, TrainError::WrongNetwork { .. }), "{e:?}");
    assert!(init_from(dir.path()).is_err());
    let (c, w) = <LaneGcnRunConfig as NetworkRunConfig>::init_from(dir.path()).unwrap();
    assert_eq!(c.model, tiny());
    assert!(w.ends_with("model.safetensors"));
}

#[test]
fn run_configs_name_their_network_and_old_ones_are_jalmtp() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("config.json");
    // LaneGCN's config always says so; JAL-MTP's is written as before the tag existed.
    let lane = run_cfg(1);
    let text = serde_json::to_string_pretty(&lane).unwrap();
    assert!(text.contains("\"network\": \"lanegcn\""), "{text}");
    fs::write(&p, &text).unwrap();
    assert_eq!(Network::of_config_file(&p).unwrap(), Network::LaneGcn);
    assert_eq!(
        <LaneGcnRunConfig as NetworkRunConfig>::read_saved(&p).unwrap(),
        lane
    );
    let jal = JalMtpRunConfig::for_model(Default::default(), TrainConfig::default());
    let text = serde_json::to_string_pretty(&jal).unwrap();
    assert!(!text.contains("network"), "{text}");
    fs::write(&p, &text).unwrap();
    assert_eq!(Network::of_config_file(&p).unwrap(), Network::JalMtp);
    assert_eq!(JalMtpRunConfig::read_saved(&p).unwrap(), jal);
    // A hand-written LaneGCN config of only a training part (`--model lanegcn --config`).
    fs::write(&p, r#"{"training": {"batch_size": 3}}"#).unwrap();
    let c = <LaneGcnRunConfig as NetworkRunConfig>::read(&p, None).unwrap();
    assert_eq!((c.model.actor_channels, c.training.batch_size), (128, 3));
    // The inputs' sizes are the model's; a config saved when the features section held them
    // loads when they agree (and they are dropped), and is refused, naming them, when not.
    let good = run_cfg(1);
    assert_eq!(good.feature_config().sizes(), good.model.actor_map_sizes());
    let mut old = serde_json::to_value(&good).unwrap();
    old["features"]["obs_len"] = serde_json::json!(5);
    old["features"]["fut_len"] = serde_json::json!(4);
    old["features"]["num_scales"] = serde_json::json!(2);
    fs::write(&p, old.to_string()).unwrap();
    assert_eq!(
        <LaneGcnRunConfig as NetworkRunConfig>::read_saved(&p).unwrap(),
        good
    );
    old["features"]["obs_len"] = serde_json::json!(9);
    old["features"]["num_scales"] = serde_json::json!(3);
    fs::write(&p, old.to_string()).unwrap();
    let e = <LaneGcnRunConfig as NetworkRunConfig>::read_saved(&p)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("features.num_scales: saved 3 vs model.num_scales 2"),
        "{e}"
    );
    assert!(
        e.contains("features.obs_len: saved 9 vs model.obs_len 5"),
        "{e}"
    );
    // Unknown keys are refused in every part.
    fs::write(&p, r#"{"model": {"network": "lanegcn", "chanels": 8}}"#).unwrap();
    let e = <LaneGcnRunConfig as NetworkRunConfig>::read(&p, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("chanels"), "{e}");
    fs::write(
        &p,
        r#"{"model": {"network": "lanegcn"}, "features": {"map_rang": 8}}"#,
    )
    .unwrap();
    let e = <LaneGcnRunConfig as NetworkRunConfig>::read(&p, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("map_rang"), "{e}");
    let cpu = LaneGcnRunConfig::cpu(TrainConfig::default());
    NetworkRunConfig::validate(&cpu).unwrap();
    assert_eq!(cpu.model.map_channels, 32);
}

#[test]
fn lanegcn_configs_take_their_lengths_from_the_protocol() {
    use jalmtp_data::Protocol;
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("config.json");
    let av2 = LaneGcnRunConfig::for_protocol(Protocol::Av2);
    NetworkRunConfig::validate(&av2).unwrap();
    assert_eq!(av2.protocol, Some(Protocol::Av2));
    let f = av2.feature_config();
    assert_eq!(
        (av2.model.obs_len, av2.model.fut_len),
        (f.obs_len, f.fut_len)
    );
    assert_eq!((av2.model.obs_len, av2.model.fut_len), (50, 60));
    // A hand-written config: the protocol from the file, else the flag; the two must agree.
    fs::write(&p, r#"{"protocol": "av2", "training": {"batch_size": 3}}"#).unwrap();
    let c = <LaneGcnRunConfig as NetworkRunConfig>::read(&p, None).unwrap();
    assert_eq!(
        (c.protocol, c.model.fut_len, c.feature_config().fut_len),
        (Some(Protocol::Av2), 60, 60)
    );
    let e = <LaneGcnRunConfig as NetworkRunConfig>::read(&p, Some(Protocol::Av1)).unwrap_err();
    assert!(matches!(e, TrainError::ProtocolConflict { .. }), "{e:?}");
    // Lengths and the features' dilations follow other settings: refused, naming the source.
    for (text, key) in [
        (r#"{"model": {"obs_len": 20}}"#, "model.obs_len"),
        (r#"{"features": {"fut_len": 30}}"#, "features.fut_len"),
        (r#"{"features": {"num_scales": 2}}"#, "features.num_scales"),
    ] {
        fs::write(&p, text).unwrap();
        let e = <LaneGcnRunConfig as NetworkRunConfig>::read(&p, None).unwrap_err();
        assert!(
            matches!(e, TrainError::DerivedKey { key: k, .. } if k == key),
            "{text}: {e:?}"
        );
    }
    // Field by field over the base (here the CPU preset, as `--model lanegcn-cpu --config`):
    // what the file leaves out keeps the base's value; the dilations follow the model.
    fs::write(
        &p,
        r#"{"model": {"num_scales": 3}, "features": {"max_actors": 7}}"#,
    )
    .unwrap();
    let cpu = LaneGcnRunConfig::cpu(TrainConfig::default());
    let c = <LaneGcnRunConfig as NetworkRunConfig>::read_over(&p, &cpu, None).unwrap();
    assert_eq!((c.model.map_channels, c.model.num_scales), (32, 3));
    assert_eq!((c.features.map_range, c.features.max_actors), (50.0, 7));
    assert_eq!(c.feature_config().num_scales, 3);
    NetworkRunConfig::validate(&c).unwrap();
    // A JAL-MTP config is not read as LaneGCN's.
    fs::write(&p, r#"{"model": {"network": "jalmtp"}}"#).unwrap();
    let e = <LaneGcnRunConfig as NetworkRunConfig>::read(&p, None).unwrap_err();
    assert!(matches!(e, TrainError::WrongNetwork { .. }), "{e:?}");
    // A config saved before the protocol existed gets the protocol of its lengths.
    let mut old = serde_json::to_value(LaneGcnRunConfig::cpu(TrainConfig::default())).unwrap();
    old.as_object_mut().unwrap().remove("protocol");
    fs::write(&p, old.to_string()).unwrap();
    let c = <LaneGcnRunConfig as NetworkRunConfig>::read_saved(&p).unwrap();
    assert_eq!(c.protocol, Some(Protocol::Av1));
    // Lengths that are not the protocol's are named.
    let mut bad = av2.clone();
    bad.model.fut_len = 30;
    let e = NetworkRunConfig::validate(&bad).unwrap_err().to_string();
    assert!(
        e.contains("model.fut_len 30, but protocol av2 has 60"),
        "{e}"
    );
}

#[test]
fn lanegcn_forecasts_at_av2_lengths_loads_from_bytes_and_interpolates() {
    let _rng = crate::rng_lock();
    let dir = tempfile::tempdir().unwrap();
    train(dir.path(), 1, false);
    // From bytes, as the pretrained weights load: the same network and forecasts.
    let best = RunDir::new(dir.path()).best().dir;
    let from_disk = ModelPredictor::load(dir.path()).unwrap();
    let from_bytes = ModelPredictor::from_bytes(
        &fs::read(best.join(CHECKPOINT_CONFIG)).unwrap(),
        &fs::read(best.join(CHECKPOINT_MODEL)).unwrap(),
        Path::new("in-memory"),
        &Device::flex(),
    )
    .unwrap();
    assert_eq!(from_bytes.network(), Network::LaneGcn);
    let feats: Vec<ActorMapFeatures> = (0..2).map(|i| item(i, &tiny())).collect();
    let (a, b) = (
        from_disk.predict_actor_maps(&feats).unwrap(),
        from_bytes.predict_actor_maps(&feats).unwrap(),
    );
    assert_eq!(a[0].trajectories, b[0].trajectories);

    // WiSE-FT on LaneGCN's weights: with itself as the init, the mix is the same weights.
    fs::copy(best.join(CHECKPOINT_MODEL), dir.path().join(INIT_WEIGHTS)).unwrap();
    let task = LaneGcnTask::new(tiny());
    assert!(super::entry::interpolate_best(dir.path(), &task, &Device::flex(), 0.5).unwrap());
    assert!(best.join(FINETUNED_WEIGHTS).is_file());
    verify_manifest(&best.join(CHECKPOINT_MODEL)).unwrap();
    let mixed = ModelPredictor::load(dir.path()).unwrap();
    let c = mixed.predict_actor_maps(&feats).unwrap();
    for (x, y) in a[0]
        .trajectories
        .iter()
        .flatten()
        .zip(c[0].trajectories.iter().flatten())
    {
        assert!((x[0] - y[0]).abs() < 1e-4 && (x[1] - y[1]).abs() < 1e-4);
    }

    // Argoverse 2's 50 observed steps (odd pyramid lengths: 50 -> 25 -> 13) and 60 future.
    let model = LaneGcnConfig {
        obs_len: 50,
        fut_len: 60,
        ..tiny()
    };
    let net = crate::lanegcn::LaneGcn::new(&model, &Device::flex()).unwrap();
    let cfg = LaneGcnRunConfig::for_model(model.clone(), TrainConfig::default());
    assert_eq!(cfg.protocol, Some(jalmtp_data::Protocol::Av2));
    let p = ModelPredictor::from_lanegcn(net, cfg, "av2".into());
    let preds = p
        .predict_actor_maps(&[item(0, &model), item(1, &model)])
        .unwrap();
    assert_eq!(preds[1].trajectories[0].len(), 60);
    assert!(preds[1].trajectories[0][59][0].is_finite());
}

/// Every run config committed under `experiments/` (JAL-MTP and LaneGCN runs written before
/// the inputs' sizes derived from the model and the inference settings got a type of their
/// own) loads, validates, and keeps what it was trained with: a LaneGCN run's inputs are its
/// saved `features` section, its score temperature the saved one.
#[test]
fn committed_run_configs_load_as_they_were_saved() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments");
    let mut configs = Vec::new();
    let mut dirs = vec![root];
    while let Some(d) = dirs.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.file_name().is_some_and(|n| n == "config.json") {
                configs.push(p);
            }
        }
    }
    let mut lanegcn = 0;
    for p in &configs {
        let saved: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(p).unwrap()).unwrap();
        // As the f32 it was written from.
        let temperature = saved["model"]["score_temperature"].as_f64().unwrap() as f32;
        match Network::of_config_file(p).unwrap() {
            Network::LaneGcn => {
                lanegcn += 1;
                let c = <LaneGcnRunConfig as NetworkRunConfig>::read_saved(p).unwrap();
                NetworkRunConfig::validate(&c).unwrap();
                let inputs: ActorMapConfig =
                    serde_json::from_value(saved["features"].clone()).unwrap();
                assert_eq!(c.feature_config(), inputs, "{}", p.display());
                assert_eq!(c.model.score_temperature, temperature);
            }
            Network::JalMtp => {
                let c = JalMtpRunConfig::read_saved(p).unwrap();
                c.validate().unwrap();
                assert_eq!(c.inference.score_temperature, temperature);
                let rule: crate::inference::Selection =
                    serde_json::from_value(saved["model"]["selection"].clone()).unwrap();
                assert_eq!(c.inference.selection, rule, "{}", p.display());
            }
        }
    }
    assert!(lanegcn >= 3 && configs.len() >= 10, "{configs:?}");
}
