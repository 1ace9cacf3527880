// The library API (ARCHITECTURE.md, "The library in three calls"): train a tiny JAL-MTP through
// `train_jalmtp`, load it with `Forecaster`, forecast the real dev scenarios; the baselines through
// the same calls; and `jalmtp predict --k` honoured for a learned model.

use crate::common::*;
use std::path::Path;

use jalmtp::data::Dataset;
use jalmtp::model::training::{JalMtpRunConfig, TrainError, TrainOptions, train_jalmtp};
use jalmtp::{Forecast, ForecastError, Forecaster};

use crate::train::tiny_config;

/// Trains the CLI tests' tiny network (`train::tiny_config`) for 2 steps on `data` into
/// `run`, fitting the score temperature at the end.
fn train_tiny(data: &Dataset, run: &Path) {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = JalMtpRunConfig::read(&tiny_config(dir.path()), None).unwrap();
    cfg.training.epochs = Some(1);
    cfg.training.max_steps = Some(2);
    let options = TrainOptions {
        fit_temperature: true,
        ..TrainOptions::default()
    };
    let report = train_jalmtp(&cfg, data.clone(), data.clone(), run, &options, &mut ()).unwrap();
    assert_eq!(report.outcome.state.step, 2);
    assert!(report.temperature.is_some(), "the temperature was fitted");
}

/// The same forecast up to float rounding of a different batch split (1e-4 m, 1e-5).
fn assert_close(fa: &Forecast, fb: &Forecast) {
    let (a, b) = (&fa.prediction, &fb.prediction);
    assert_eq!(
        (&a.scenario_id, a.trajectories.len()),
        (&b.scenario_id, b.trajectories.len())
    );
    for (ta, tb) in a.trajectories.iter().zip(&b.trajectories) {
        for (p, q) in ta.iter().zip(tb) {
            assert!(
                (p[0] - q[0]).abs() < 1e-4 && (p[1] - q[1]).abs() < 1e-4,
                "{p:?} vs {q:?}"
            );
        }
    }
    for (p, q) in a.probabilities.iter().zip(&b.probabilities) {
        assert!((p - q).abs() < 1e-5, "{p} vs {q}");
    }
    assert_eq!(fa.proposals, fb.proposals);
}

#[test]
fn a_trained_checkpoint_forecasts_the_real_dev_scenarios() {
    let dev = Dataset::open(&shared_data().join("av2-real-dev")).unwrap();
    let run = tempfile::tempdir().unwrap();
    train_tiny(&dev, run.path());
    let scenarios: Vec<_> = (0..dev.len()).map(|i| dev.load(i).unwrap()).collect();

    let fc = Forecaster::load(run.path()).unwrap();
    assert_eq!(
        fc.k(),
        4,
        "min(6, N x K) of the tiny network (2 lanes x 2 modes)"
    );
    let fc = fc.with_k(3).unwrap().with_threads(2).unwrap();
    let all = fc.predict_batch(&scenarios).unwrap();
    assert_eq!(all.len(), scenarios.len());
    for (forecast, s) in all.iter().zip(&scenarios) {
        let f = &forecast.prediction;
        assert_eq!(f.scenario_id, s.id);
        assert_eq!(f.track_id, s.focal().id);
        assert_eq!(f.trajectories.len(), 3);
        assert!(f.trajectories.iter().all(|t| t.len() == 30));
        assert!((f.probabilities.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        // Map frame: the first forecast step lies near the focal agent's last observed
        // position, and so does the start of the nearest proposal the model was given.
        let last = s
            .focal()
            .states
            .iter()
            .rfind(|st| st.timestep < s.num_observed)
            .unwrap()
            .position;
        let d = |p: [f64; 2]| (p[0] - last[0]).hypot(p[1] - last[1]);
        assert!(
            d(f.trajectories[0][0]) < 20.0,
            "{}: {:?}",
            s.id,
            f.trajectories[0][0]
        );
        assert!(!forecast.proposals.is_empty() && forecast.proposals.len() <= 2);
        let nearest = forecast
            .proposals
            .iter()
            .flatten()
            .map(|p| d(*p))
            .fold(f64::INFINITY, f64::min);
        assert!(nearest < 20.0, "{}: proposals {nearest} m away", s.id);
    }
    // One scenario alone gives what the batch gave, on any thread count.
    let one = fc.predict(&scenarios[5]).unwrap();
    assert_close(&one, &all[5]);
    let single = Forecaster::load(run.path())
        .unwrap()
        .with_k(3)
        .unwrap()
        .with_threads(1)
        .unwrap();
    for (a, b) in single
        .predict_batch(&scenarios[..8])
        .unwrap()
        .iter()
        .zip(&all)
    {
        assert_close(a, b);
    }
    // The model's own Predictor gives the same numbers.
    let p = fc.predictor().predict(&scenarios[0]).unwrap();
    assert_eq!(p, fc.predict(&scenarios[0]).unwrap().prediction);
    // K beyond the N x K = 4 candidates is refused with the model's reason as source.
    let e = Forecaster::load(run.path())
        .unwrap()
        .with_k(5)
        .err()
        .unwrap();
    match &e {
        ForecastError::Setting {
            setting: "k",
            source: TrainError::InvalidOption { option: "k", .. },
        } => {}
        other => panic!("expected the model's typed k refusal, got {other:?}"),
    }
    assert!(std::error::Error::source(&e).is_some(), "{e}");

    // The CLI honours --k for the learned model too.
    let out = run.path().join("p.jsonl");
    let dev_dir = data("av2-real-dev");
    let o = jalmtp(&[
        "predict",
        "--model",
        s(run.path()),
        "--data",
        &dev_dir,
        "--out",
        s(&out),
        "--k",
        "3",
    ]);
    ok(&o);
    let first = std::fs::read_to_string(&out).unwrap();
    let first: serde_json::Value = serde_json::from_str(first.lines().next().unwrap()).unwrap();
    assert_eq!(first["trajectories"].as_array().unwrap().len(), 3);
}

#[test]
fn baselines_forecast_through_the_same_calls() {
    let data = small_dataset(4);
    let ds = Dataset::open(data.path()).unwrap();
    let scenarios: Vec<_> = (0..ds.len()).map(|i| ds.load(i).unwrap()).collect();
    let cv = Forecaster::constant_velocity();
    assert_eq!((cv.name(), cv.k()), ("cv", 1));
    let f = cv.predict(&scenarios[0]).unwrap();
    assert_eq!(
        (
            f.prediction.trajectories.len(),
            f.prediction.probabilities[0]
        ),
        (1, 1.0)
    );
    assert!(f.proposals.is_empty());
    let option = |e: ForecastError| match e {
        ForecastError::Option { option, .. } => option,
        other => panic!("expected an option error, got {other:?}"),
    };
    assert_eq!(
        option(Forecaster::constant_velocity().with_k(2).err().unwrap()),
        "k"
    );
    assert_eq!(option(Forecaster::lane_cv().with_k(0).err().unwrap()), "k");
    assert_eq!(
        option(Forecaster::lane_cv().with_threads(0).err().unwrap()),
        "threads"
    );
    let lane = Forecaster::lane_cv().with_k(4).unwrap();
    for f in lane.predict_batch(&scenarios).unwrap() {
        assert_eq!(f.prediction.trajectories.len(), 4);
        assert!((f.prediction.probabilities.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    }
    let nn = Forecaster::nearest_neighbor(&ds)
        .unwrap()
        .with_k(2)
        .unwrap();
    assert_eq!(nn.name(), "nn");
    assert!(
        nn.predict_batch(&scenarios)
            .unwrap()
            .iter()
            .all(|f| f.prediction.trajectories.len() <= 2)
    );
    assert!(matches!(
        Forecaster::load("/no/such/run"),
        Err(ForecastError::Load {
            source: TrainError::Missing { .. },
            ..
        })
    ));
}
