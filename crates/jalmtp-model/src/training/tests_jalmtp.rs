//! The loop driving the real JAL-MTP network at a tiny size (synthetic feature batches built
//! directly, so these tests do not depend on the feature extraction), and the predictor's
//! loading errors.

use std::fs;
use std::path::Path;

use jalmtp_data::features::{FeatureBatch, ScenarioFeatures};

use super::*;
use crate::inference::ModelPredictor;
use crate::network::config::JalMtpConfig;

fn tiny() -> JalMtpConfig {
    JalMtpConfig {
        hidden: 8,
        obs_len: 4,
        fut_len: 3,
        max_agents: 2,
        max_lanes: 2,
        lane_nodes: 6,
        modes: 2,
        window_max: 3,
        waypoint_lookahead: 2,
        ..JalMtpConfig::default()
    }
}

/// Straight-driving target on lane 0 along x; lane 1 bends left; one social agent behind.
fn item(i: usize, c: &JalMtpConfig) -> ScenarioFeatures {
    let v = 1.0 + (i % 4) as f32 * 0.5;
    let (tp, tf, m, n, h) = (
        c.obs_len,
        c.fut_len,
        c.max_agents,
        c.max_lanes,
        c.lane_nodes,
    );
    let history = (0..tp)
        .flat_map(|t| [v * (t as f32 - (tp - 1) as f32), 0.0])
        .collect();
    let future = (1..=tf).flat_map(|t| [v * t as f32, 0.0]).collect();
    let mut lanes = Vec::new();
    for lane in 0..n {
        for node in 0..h {
            let x = -4.0 + 2.0 * node as f32;
            lanes.extend([x, if lane == 0 { 0.0 } else { 0.05 * x * x }]);
        }
    }
    let mut agents = vec![0.0; m * tp * 2];
    let mut agents_mask = vec![0.0; m * tp];
    for t in 0..tp {
        agents[t * 2] = -8.0 + v * t as f32;
        agents_mask[t] = 1.0;
    }
    let rollouts = (0..m * tf * 2).map(|j| j as f32 * 0.1).collect();
    ScenarioFeatures {
        scenario_id: format!("s{i}"),
        track_id: "focal".into(),
        frame: super::tests::TINY_FRAME,
        history,
        history_mask: vec![1.0; tp],
        future: Some(future),
        future_mask: Some(vec![1.0; tf]),
        agents,
        agents_mask,
        rollouts,
        lanes,
        lanes_mask: vec![1.0; n],
        lanes_virtual: false,
        relation_mask: (0..n * h * m)
            .map(|j| f32::from(u8::from(j % 3 == 0)))
            .collect(),
        relation_offset: (0..n * h * m * 2).map(|j| (j % 5) as f32 * 0.2).collect(),
    }
}

/// Concatenation along the batch axis (what `features::stack` does), local to the test.
fn stack(items: Vec<ScenarioFeatures>) -> std::result::Result<FeatureBatch, String> {
    let cat = |f: &dyn Fn(&ScenarioFeatures) -> Vec<f32>| items.iter().flat_map(f).collect();
    Ok(FeatureBatch {
        batch_size: items.len(),
        scenario_ids: items.iter().map(|s| s.scenario_id.clone()).collect(),
        track_ids: items.iter().map(|s| s.track_id.clone()).collect(),
        frames: items.iter().map(|s| s.frame).collect(),
        history: cat(&|s| s.history.clone()),
        history_mask: cat(&|s| s.history_mask.clone()),
        future: cat(&|s| s.future.clone().unwrap_or_default()),
        future_mask: cat(&|s| s.future_mask.clone().unwrap_or_default()),
        agents: cat(&|s| s.agents.clone()),
        agents_mask: cat(&|s| s.agents_mask.clone()),
        rollouts: cat(&|s| s.rollouts.clone()),
        lanes: cat(&|s| s.lanes.clone()),
        lanes_mask: cat(&|s| s.lanes_mask.clone()),
        relation_mask: cat(&|s| s.relation_mask.clone()),
        relation_offset: cat(&|s| s.relation_offset.clone()),
    })
}

fn run_cfg(epochs: usize) -> JalMtpRunConfig {
    JalMtpRunConfig::for_model(tiny(), super::tests::tiny_training(epochs, 11))
}

/// Fits the run of `cfg` into `dir`, its config saved as `config_json`.
fn fit(
    cfg: &JalMtpRunConfig,
    config_json: String,
    dir: &Path,
    resume: bool,
) -> Result<TrainOutcome> {
    super::tests::fit_synthetic(
        JalMtpTask::new(cfg.model.clone(), cfg.inference),
        cfg.training.clone(),
        config_json,
        dir,
        resume,
        (tiny(), item),
        || stack,
    )
}

fn train(dir: &Path, epochs: usize, resume: bool) -> TrainOutcome {
    let cfg = run_cfg(epochs);
    cfg.validate().unwrap();
    fit(
        &cfg,
        serde_json::to_string_pretty(&cfg).unwrap(),
        dir,
        resume,
    )
    .unwrap()
}

#[test]
fn jalmtp_trains_and_resumes_exactly() {
    super::tests::trains_and_resumes_exactly(train, |straight, out| {
        let r = &out.records[0];
        assert!(r.train_loss_reg.is_some() && r.train_loss_wp.is_some());

        // The run folder loads as a predictor with the config beside the weights.
        let p = ModelPredictor::load(straight).unwrap();
        assert_eq!(p.jalmtp_config(), Some(&run_cfg(2)));
        assert!(p.weights().ends_with("best/model.safetensors"));
    });
}

#[test]
fn a_protocol_that_is_not_the_models_lengths_is_named() {
    let mut cfg = run_cfg(1);
    assert_eq!(cfg.protocol, None, "4 + 3 steps are no protocol");
    cfg.validate().unwrap();
    cfg.protocol = Some(jalmtp_data::Protocol::Av2);
    let e = cfg.validate().unwrap_err();
    // A typed variant with one entry per field, so a caller can tell which lengths differ.
    let TrainError::ConfigMismatch { fields } = &e else {
        panic!("expected ConfigMismatch, got {e:?}");
    };
    assert_eq!(fields.len(), 2, "{fields:?}");
    let e = e.to_string();
    assert!(
        e.contains("model.obs_len 4, but protocol av2 has 50"),
        "{e}"
    );
    assert!(
        cfg.with_protocol(jalmtp_data::Protocol::Av2)
            .validate()
            .is_ok()
    );
}

#[test]
fn errors_are_typed_and_keep_their_source() {
    let _rng = crate::rng_lock();
    let dir = tempfile::tempdir().unwrap();
    train(dir.path(), 1, false);
    // Options out of range name the option.
    let option = super::tests::invalid_option;
    let p = || ModelPredictor::load(dir.path()).unwrap();
    assert_eq!(option(p().with_k(0).err().unwrap()), "k");
    assert_eq!(option(p().with_k(5).err().unwrap()), "k", "N x K = 4");
    assert_eq!(
        option(p().with_temperature(0.0).err().unwrap()),
        "temperature"
    );
    assert!(p().with_k(4).is_ok());
    // A second fresh run into the same folder is refused as RunExists.
    let cfg = run_cfg(1);
    match fit(
        &cfg,
        serde_json::to_string(&cfg).unwrap(),
        dir.path(),
        false,
    ) {
        Err(TrainError::RunExists { path }) => assert_eq!(path, dir.path()),
        other => panic!("expected RunExists, got {:?}", other.map(|o| o.state.step)),
    }
    // A checkpoint whose config does not fit the model's own checks: the source is the
    // typed mismatch, not a string.
    let ck = RunDir::new(dir.path()).best().dir;
    let mut bad = run_cfg(1);
    bad.protocol = Some(jalmtp_data::Protocol::Av1);
    fs::write(ck.join("config.json"), serde_json::to_string(&bad).unwrap()).unwrap();
    let e = ModelPredictor::load(&ck).err().unwrap();
    match &e {
        TrainError::CheckpointConfig { path, source } => {
            assert!(path.ends_with("config.json"));
            assert!(
                matches!(**source, TrainError::ConfigMismatch { .. }),
                "{source:?}"
            );
        }
        other => panic!("expected CheckpointConfig, got {other:?}"),
    }
    assert!(std::error::Error::source(&e).is_some());
}

#[test]
fn feature_sizes_and_the_proposal_horizon_follow_the_model() {
    let model = JalMtpConfig {
        fut_len: 60,
        ..tiny()
    };
    let cfg = JalMtpRunConfig::for_model(model.clone(), TrainConfig::default());
    let f = cfg.feature_config();
    assert_eq!(f.proposals.horizon_s, 6.0);
    assert_eq!((f.obs_len, f.fut_len, f.max_agents), (4, 60, 2));
    assert_eq!((f.proposals.max_proposals, f.proposals.nodes), (2, 6));
    assert_eq!(f.relation_radius, f64::from(model.relation_radius));
    // The saved config holds no size of the features, only their own settings.
    let v = serde_json::to_value(&cfg).unwrap();
    for key in ["obs_len", "fut_len", "max_agents", "relation_radius"] {
        assert!(
            v["features"].get(key).is_none(),
            "{key} saved in features: {v}"
        );
    }
    assert!(v["features"]["proposals"].get("horizon_s").is_none());
    let av2 = JalMtpRunConfig::for_protocol(jalmtp_data::Protocol::Av2);
    assert_eq!(av2.feature_config().proposals.horizon_s, 6.0);
    assert_eq!((av2.model.obs_len, av2.model.fut_len), (50, 60));
    av2.validate().unwrap();
}

#[test]
fn hand_written_configs_merge_every_section_and_take_the_protocol() {
    use jalmtp_data::Protocol;
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("run.json");
    let write = |text: &str| fs::write(&p, text).unwrap();
    // A partial features object, nested one level deeper too.
    write(r#"{"features": {"proposals": {"node_spacing": 1.5}}, "model": {"hidden": 16}}"#);
    let c = JalMtpRunConfig::read(&p, None).unwrap();
    let d = JalMtpRunConfig::default();
    assert_eq!(c.features.proposals.node_spacing, 1.5);
    assert_eq!(
        c.features.proposals.start_behind,
        d.features.proposals.start_behind
    );
    assert_eq!(c.features.agent_radius, d.features.agent_radius);
    assert_eq!((c.model.hidden, c.model.max_lanes), (16, d.model.max_lanes));
    assert_eq!(c.protocol, Some(Protocol::Av1));
    // The protocol from the flag or from the file sets the lengths.
    let c = JalMtpRunConfig::read(&p, Some(Protocol::Av2)).unwrap();
    assert_eq!(
        (c.protocol, c.model.obs_len, c.model.fut_len),
        (Some(Protocol::Av2), 50, 60)
    );
    write(r#"{"protocol": "av2", "training": {"lr": 0.0003}}"#);
    let c = JalMtpRunConfig::read(&p, None).unwrap();
    assert_eq!(
        (c.model.fut_len, c.training.lr, c.training.batch_size),
        (60, 3e-4, 32)
    );
    assert_eq!(c, JalMtpRunConfig::read(&p, Some(Protocol::Av2)).unwrap());
    let e = JalMtpRunConfig::read(&p, Some(Protocol::Av1)).unwrap_err();
    assert!(matches!(e, TrainError::ProtocolConflict { .. }), "{e:?}");
    let e = e.to_string();
    assert!(e.contains("--protocol av1") && e.contains("\"av2\""), "{e}");
    write(r#"{"protocol": "av3"}"#);
    let e = JalMtpRunConfig::read(&p, None).unwrap_err().to_string();
    assert!(e.contains("av3") && e.contains("run.json"), "{e}");
    // Over another run's config (fine-tuning): what the file leaves out is that run's.
    let mut init = JalMtpRunConfig::for_protocol(Protocol::Av2);
    init.model.hidden = 32;
    init.features.agent_radius = 40.0;
    write(r#"{"training": {"batch_size": 16}}"#);
    let c = JalMtpRunConfig::read_over(&p, &init, None).unwrap();
    assert_eq!((c.model.hidden, c.features.agent_radius), (32, 40.0));
    assert_eq!(
        (c.protocol, c.training.batch_size),
        (Some(Protocol::Av2), 16)
    );
    // Lengths and feature sizes are not set by hand: each refusal names where they come from.
    for (text, key, from) in [
        (r#"{"model": {"obs_len": 50}}"#, "model.obs_len", "protocol"),
        (
            r#"{"features": {"fut_len": 60}}"#,
            "features.fut_len",
            "protocol",
        ),
        (
            r#"{"features": {"max_agents": 4}}"#,
            "features.max_agents",
            "model.max_agents",
        ),
        (
            r#"{"features": {"proposals": {"nodes": 20}}}"#,
            "features.proposals.nodes",
            "model.lane_nodes",
        ),
    ] {
        write(text);
        let e = JalMtpRunConfig::read(&p, None).unwrap_err();
        assert!(matches!(e, TrainError::DerivedKey { .. }), "{e:?}");
        let e = e.to_string();
        assert!(
            e.contains(key) && e.contains(from) && e.contains("run.json"),
            "{e}"
        );
    }
    write(r#"{"features": {"agent_radus": 4}}"#);
    let e = JalMtpRunConfig::read(&p, None).unwrap_err().to_string();
    assert!(e.contains("agent_radus"), "{e}");
    write("[1, 2]");
    let e = JalMtpRunConfig::read(&p, None).unwrap_err().to_string();
    assert!(e.contains("expected an object"), "{e}");
}

#[test]
fn a_config_saved_before_the_protocol_loads_as_the_same_run() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("config.json");
    // The old layout: the features' sizes and horizon saved beside the model's, no protocol.
    let old = |fut_len: usize, nodes: usize| {
        serde_json::json!({
            "model": {"hidden": 8, "obs_len": 50, "fut_len": fut_len, "lane_nodes": 20},
            "features": {"obs_len": 50, "fut_len": fut_len, "max_agents": 16,
                "agent_radius": 40.0, "relation_radius": 7.5, "heading_steps": 5,
                "proposals": {"max_proposals": 6, "nodes": nodes, "node_spacing": 2.0,
                    "start_behind": 10.0, "max_seed_distance": 50.0,
                    "horizon_s": jalmtp_data::time::seconds(fut_len)}},
            "training": {}
        })
    };
    fs::write(&p, old(60, 20).to_string()).unwrap();
    let c = JalMtpRunConfig::read_saved(&p).unwrap();
    assert_eq!(
        c.protocol,
        Some(jalmtp_data::Protocol::Av2),
        "from its lengths"
    );
    assert_eq!(c.features.agent_radius, 40.0);
    assert_eq!(c.feature_config().proposals.nodes, 20);
    c.validate().unwrap();
    // Lengths of no protocol load with none.
    fs::write(&p, old(30, 20).to_string()).unwrap();
    assert_eq!(JalMtpRunConfig::read_saved(&p).unwrap().protocol, None);
    // An old features section that disagrees with the model is refused, naming the field.
    fs::write(&p, old(60, 25).to_string()).unwrap();
    let e = JalMtpRunConfig::read_saved(&p).unwrap_err().to_string();
    assert!(
        e.contains("features.proposals.nodes: saved 25 vs model.lane_nodes 20"),
        "{e}"
    );
    // Today's layout round-trips.
    let now = JalMtpRunConfig::for_protocol(jalmtp_data::Protocol::Av2);
    fs::write(&p, serde_json::to_string(&now).unwrap()).unwrap();
    assert_eq!(JalMtpRunConfig::read_saved(&p).unwrap(), now);
}

/// Configs committed before the loss and inference settings became types of their own
/// (`LossConfig`, `InferenceConfig`): they keep their flat `model` object, load with the rule,
/// temperature and loss they were saved with, and the pretrained one is written back key for
/// key as it was.
#[test]
fn configs_saved_before_loss_and_inference_configs_load_as_they_were() {
    use crate::inference::{InferenceConfig, Selection};
    use crate::network::LossConfig;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let pretrained = root.join("pretrained/av1/config.json");
    let c = JalMtpRunConfig::read_saved(&pretrained).unwrap();
    assert_eq!(
        c.inference,
        InferenceConfig {
            selection: Selection::KMedians,
            score_temperature: 2.1434093,
        }
    );
    assert_eq!(c.model.loss, LossConfig::default());
    assert!(c.model.loss.traj_selector_detach && c.model.mode_input);
    c.validate().unwrap();
    let file: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&pretrained).unwrap()).unwrap();
    // Through the text, as `config.json` is written (f32 values print as they were read).
    let written: serde_json::Value =
        serde_json::from_str(&serde_json::to_string_pretty(&c).unwrap()).unwrap();
    assert_eq!(written, file, "the layout is kept");
    // A run folder saved before the protocol (and before the loss and inference types).
    let old = root.join("tests/fixtures/run_before_protocol/best/config.json");
    let c = JalMtpRunConfig::read_saved(&old).unwrap();
    assert_eq!(
        c.inference,
        InferenceConfig {
            selection: Selection::NmsClusters { radius: 2.0 },
            score_temperature: 11.704569,
        }
    );
    assert_eq!(c.model.loss, LossConfig::default());
    // A hand-written config sets them where it always did, in `model`.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("run.json");
    fs::write(
        &p,
        r#"{"model": {"selection": {"nms": {"radius": 3.0}}, "score_temperature": 2.0,
            "lambda_wp": 0.5, "traj_selector_detach": false, "hidden": 16}}"#,
    )
    .unwrap();
    let c = JalMtpRunConfig::read(&p, None).unwrap();
    assert_eq!(c.inference.selection, Selection::Nms { radius: 3.0 });
    assert_eq!(c.inference.score_temperature, 2.0);
    assert_eq!(
        (c.model.loss.lambda_wp, c.model.loss.lambda_lane),
        (0.5, 1.0)
    );
    assert!(!c.model.loss.traj_selector_detach);
    assert_eq!(c.model.hidden, 16);
    // Bad values are still refused, naming the field.
    fs::write(&p, r#"{"model": {"score_temperature": -1.0}}"#).unwrap();
    let e = JalMtpRunConfig::read(&p, None)
        .and_then(|c| c.validate())
        .unwrap_err()
        .to_string();
    assert!(e.contains("score_temperature"), "{e}");
    fs::write(&p, r#"{"model": {"selection": "nearest"}}"#).unwrap();
    let e = JalMtpRunConfig::read(&p, None).unwrap_err().to_string();
    assert!(e.contains("nearest"), "{e}");
}

#[test]
fn optimiser_settings_live_in_the_training_config_only() {
    let dir = tempfile::tempdir().unwrap();
    // A hand-written config that sets them on the model is refused, naming the new place.
    let p = dir.path().join("config.json");
    fs::write(&p, r#"{"model": {"learning_rate": 0.01}}"#).unwrap();
    let e = JalMtpRunConfig::read(&p, None).unwrap_err().to_string();
    assert!(
        e.contains("model.learning_rate") && e.contains("training.lr"),
        "{e}"
    );
    fs::write(&p, r#"{"model": {"grad_clip": 1.0}}"#).unwrap();
    let e = JalMtpRunConfig::read(&p, None).unwrap_err().to_string();
    assert!(e.contains("training.grad_clip_norm"), "{e}");
    // A config saved before the move still loads (the saved copy was never read).
    let saved = JalMtpRunConfig::for_model(tiny(), TrainConfig::default());
    let mut v = serde_json::to_value(&saved).unwrap();
    v["model"]["learning_rate"] = serde_json::json!(0.001);
    v["model"]["grad_clip"] = serde_json::json!(5.0);
    fs::write(&p, v.to_string()).unwrap();
    assert_eq!(JalMtpRunConfig::read_saved(&p).unwrap(), saved);
}

#[test]
fn predictor_loading_errors_are_clear() {
    let _rng = crate::rng_lock();
    let dir = tempfile::tempdir().unwrap();
    train(dir.path(), 1, false);
    let run = RunDir::new(dir.path());
    // Missing path.
    let e = ModelPredictor::load(&dir.path().join("nope"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("nope") && e.contains("run folder"), "{e}");
    // A folder that is no run.
    let empty = tempfile::tempdir().unwrap();
    let e = ModelPredictor::load(empty.path())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("not a checkpoint"), "{e}");
    // Missing config.json beside the weights (checkpoint copied out of its run).
    let lone = tempfile::tempdir().unwrap();
    let lone_ck = lone.path().join("ck");
    fs::create_dir(&lone_ck).unwrap();
    fs::copy(run.last().model_path(), lone_ck.join("model.safetensors")).unwrap();
    let e = ModelPredictor::load(&lone_ck).err().unwrap().to_string();
    assert!(e.contains("config.json"), "{e}");
    // One layout: a bare model config under the weights' stem (the parity fixtures' format)
    // is not a checkpoint, and neither is a run config one folder up.
    fs::write(
        lone_ck.join("model.json"),
        serde_json::to_string(&tiny()).unwrap(),
    )
    .unwrap();
    fs::write(
        lone.path().join("config.json"),
        serde_json::to_string(&run_cfg(1)).unwrap(),
    )
    .unwrap();
    for path in [lone_ck.clone(), lone_ck.join("model.safetensors")] {
        let e = ModelPredictor::load(&path).err().unwrap();
        assert!(matches!(e, TrainError::Missing { .. }), "{e:?}");
        assert!(e.to_string().contains("ck/config.json"), "{e}");
    }
    // Config / weights mismatch: a config with another hidden size.
    let mut other = run_cfg(1);
    other.model.hidden = 16;
    fs::write(
        lone_ck.join("config.json"),
        serde_json::to_string(&other).unwrap(),
    )
    .unwrap();
    let e = ModelPredictor::load(&lone_ck).err().unwrap().to_string();
    assert!(e.contains("do not fit the model config"), "{e}");
    // Malformed config.
    fs::write(lone_ck.join("config.json"), "{\"model\": ").unwrap();
    let e = ModelPredictor::load(&lone_ck).err().unwrap().to_string();
    assert!(e.contains("config.json") && e.contains("JSON"), "{e}");
    // Truncated weights in the run itself.
    let m = run.best().model_path();
    let bytes = fs::read(&m).unwrap();
    fs::write(&m, &bytes[..bytes.len() / 3]).unwrap();
    let e = ModelPredictor::load(dir.path()).err().unwrap().to_string();
    assert!(e.contains("truncated or corrupt"), "{e}");
}
