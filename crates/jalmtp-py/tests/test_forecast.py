"""Round trip: scenario -> features -> forecast -> evaluate, with a tiny trained model."""

import json

import numpy as np
import pytest

import jalmtp
from conftest import run


def test_round_trip_scenario_features_forecast_evaluate(tmp_path, tiny_run, small_dev, jalmtp_bin):
    fc = jalmtp.Forecaster.load(tiny_run)
    assert (fc.max_k, fc.horizon) == (4, 30)
    ds = jalmtp.Dataset(small_dev)
    # The model's own inputs, from its feature config.
    feats = jalmtp.features(ds, config=fc.feature_config)
    assert feats["agents"].shape == (8, 4, 20, 2) and feats["lanes"].shape == (8, 2, 20, 2)
    assert fc.feature_config["max_agents"] == 4 and "model" in fc.config

    preds = fc.predict(ds, k=4)
    assert preds["trajectories"].shape == (8, 4, 30, 2)
    assert preds["scenario_ids"] == ds.ids
    assert preds["track_ids"] == [s.focal_id for s in ds]
    assert np.allclose(preds["probabilities"].sum(axis=1), 1.0, atol=1e-12)
    assert (np.diff(preds["probabilities"], axis=1) <= 0).all()
    # Map frame: the first step is near the focal's last observed position.
    last = np.array([s.positions[s.focal_index, s.num_observed - 1] for s in ds])
    assert (np.linalg.norm(preds["trajectories"][:, 0, 0] - last, axis=1) < 50).all()

    # The same forecasts as `jalmtp predict` with the same run.
    cli_path = tmp_path / "cli.jsonl"
    run([jalmtp_bin, "predict", "--model", tiny_run, "--data", small_dev, "--out", cli_path,
         "--k", "4"])
    cli = [json.loads(line) for line in cli_path.read_text().splitlines() if line]
    cli = {c["scenario_id"]: c for c in cli}
    for i, sid in enumerate(preds["scenario_ids"]):
        assert np.allclose(cli[sid]["trajectories"], preds["trajectories"][i], atol=1e-4)
        assert np.allclose(cli[sid]["probabilities"], preds["probabilities"][i], atol=1e-6)

    # evaluate() of the dict equals `jalmtp eval` of the CLI's file up to float noise.
    report = jalmtp.evaluate(ds, preds)
    cli_report = json.loads(
        run([jalmtp_bin, "eval", "--data", small_dev, "--predictions", cli_path, "--json"])
    )
    assert report["num_scenarios"] == 8
    for a, b in zip(report["rows"], cli_report["rows"]):
        assert (a["k"], a["horizon_steps"]) == (b["k"], b["horizon_steps"])
        assert a["minFDE"] == pytest.approx(b["minFDE"], abs=1e-4)

    # Another k, as `jalmtp predict --k`; single scenarios work too.
    one = fc.predict(ds[2], k=1)
    assert one["trajectories"].shape == (1, 1, 30, 2)
    assert one["probabilities"][0, 0] == pytest.approx(1.0)
    with pytest.raises(jalmtp.JalmtpError, match=r"1..=4"):
        fc.predict(ds, k=5)
    nms = jalmtp.Forecaster.load(tiny_run, selection="nms:1.5", temperature=2.0)
    assert nms.predict(ds, k=4)["trajectories"].shape == (8, 4, 30, 2)
    with pytest.raises(jalmtp.JalmtpError, match="selection"):
        jalmtp.Forecaster.load(tiny_run, selection="best-guess")


def test_lanegcn_forecasts_as_the_cli(tmp_path, small_dev, jalmtp_bin):
    """A tiny LaneGCN trained with `jalmtp train --model lanegcn` loads as a Forecaster and
    forecasts what `jalmtp predict` does; JAL-MTP's selection rules are refused."""
    cfg = {
        "model": {"network": "lanegcn", "actor_channels": 8, "map_channels": 8,
                  "pyramid": [4, 4, 8], "num_scales": 2, "map_layers": 1, "fusion_layers": 1,
                  "modes": 3},
        "features": {"map_range": 20.0, "max_actors": 6},
        "training": {"batch_size": 4, "seed": 2},
    }
    (tmp_path / "lanegcn.json").write_text(json.dumps(cfg))
    run_dir = tmp_path / "run"
    run([jalmtp_bin, "train", "--data", small_dev, "--val", small_dev, "--out", run_dir,
         "--config", tmp_path / "lanegcn.json", "--epochs", "1", "--max-steps", "2"])
    fc = jalmtp.Forecaster.load(run_dir)
    assert (fc.network, fc.max_k, fc.horizon) == ("lanegcn", 3, 30)
    assert fc.config["model"]["network"] == "lanegcn" and "map_range" in fc.feature_config
    ds = jalmtp.Dataset(small_dev)
    preds = fc.predict(ds, k=3)
    assert preds["trajectories"].shape == (8, 3, 30, 2)
    assert np.allclose(preds["probabilities"].sum(axis=1), 1.0, atol=1e-12)
    cli_path = tmp_path / "cli.jsonl"
    run([jalmtp_bin, "predict", "--model", run_dir, "--data", small_dev, "--out", cli_path,
         "--k", "3"])
    cli = {c["scenario_id"]: c for c in
           (json.loads(line) for line in cli_path.read_text().splitlines() if line)}
    for i, sid in enumerate(preds["scenario_ids"]):
        assert np.allclose(cli[sid]["trajectories"], preds["trajectories"][i], atol=1e-4)
    with pytest.raises(jalmtp.JalmtpError, match="LaneGCN ranks its K modes"):
        jalmtp.Forecaster.load(run_dir, selection="nms:1.5")
    with pytest.raises(jalmtp.JalmtpError, match=r"1..=3"):
        fc.predict(ds, k=6)


def test_the_device_is_chosen_at_load(tiny_run, small_dev):
    ds = jalmtp.Dataset(small_dev)
    cpu = jalmtp.Forecaster.load(tiny_run, device="cpu")
    assert cpu.predict(ds, indices=[0], k=4)["trajectories"].shape[0] == 1
    with pytest.raises(jalmtp.JalmtpError, match="unknown device `tpu`"):
        jalmtp.Forecaster.load(tiny_run, device="tpu")
    # The default build is CPU-only: a GPU backend names the cargo feature to build with.
    with pytest.raises(jalmtp.JalmtpError, match="--features cuda"):
        jalmtp.Forecaster.load(tiny_run, device="cuda:0")


def test_loading_a_missing_model_is_a_clear_error(tmp_path):
    with pytest.raises(jalmtp.JalmtpError, match="not found"):
        jalmtp.Forecaster.load(tmp_path / "nothing-here")


def test_pretrained_weights_forecast_real_scenes_with_no_training(small_dev, jalmtp_bin, tmp_path):
    fc = jalmtp.Forecaster.pretrained()
    assert (fc.max_k, fc.horizon) == (36, 30)
    ds = jalmtp.Dataset(small_dev)
    preds = fc.predict(ds)
    assert preds["trajectories"].shape == (8, 6, 30, 2)
    assert np.allclose(preds["probabilities"].sum(axis=1), 1.0, atol=1e-12)
    # The same weights as `jalmtp predict --model pretrained`.
    cli_path = tmp_path / "pretrained.jsonl"
    run([jalmtp_bin, "predict", "--model", "pretrained", "--data", small_dev, "--out", cli_path])
    cli = {c["scenario_id"]: c for c in map(json.loads, cli_path.read_text().splitlines())}
    for i, sid in enumerate(preds["scenario_ids"]):
        assert np.allclose(cli[sid]["trajectories"], preds["trajectories"][i], atol=1e-4)
    assert jalmtp.Forecaster.pretrained("pretrained:av1").horizon == 30
    with pytest.raises(jalmtp.JalmtpError, match="Argoverse 2"):
        jalmtp.Forecaster.pretrained("pretrained:av2")


def test_baselines_forecast_as_jalmtp_predict(tmp_path, small_dev, jalmtp_bin):
    """cv, lane-cv and nn by name (the pipeline's baselines) give what `jalmtp predict
    --model NAME` writes, through the same predict / evaluate calls as a model."""
    ds = jalmtp.Dataset(small_dev)
    cases = [
        ("lane-cv", jalmtp.Forecaster.baseline("lane-cv"), []),
        ("cv", jalmtp.Forecaster.baseline("cv"), []),
        ("nn", jalmtp.Forecaster.baseline("nn", train=small_dev, k=3, exclude_same_track=True),
         ["--train", small_dev, "--nn-exclude-same-track"]),
    ]
    for name, fc, extra in cases:
        assert (fc.network, fc.horizon, fc.config, fc.feature_config) == (name, None, None, None)
        preds = fc.predict(ds)
        k = {"cv": 1, "lane-cv": 6, "nn": 3}[name]
        assert fc.k == k and preds["trajectories"].shape == (8, k, 30, 2), name
        assert np.allclose(preds["probabilities"].sum(axis=1), 1.0, atol=1e-9)
        cli_path = tmp_path / f"{name}.jsonl"
        run([jalmtp_bin, "predict", "--model", name, "--data", small_dev, "--out", cli_path,
             "--k", str(k), *extra])
        cli = {c["scenario_id"]: c for c in
               (json.loads(line) for line in cli_path.read_text().splitlines() if line)}
        for i, sid in enumerate(preds["scenario_ids"]):
            assert np.allclose(cli[sid]["trajectories"], preds["trajectories"][i], atol=1e-9)
            assert np.allclose(cli[sid]["probabilities"], preds["probabilities"][i], atol=1e-12)
        report = jalmtp.evaluate(ds, preds, k=k)
        assert report["num_scenarios"] == 8
    # Another k per call; the ranges and a missing training set are named.
    lane = jalmtp.Forecaster.baseline("lane-cv")
    assert lane.predict(ds[0], k=2)["trajectories"].shape == (1, 2, 30, 2)
    # At a protocol: forecasts of its future's length; an unknown protocol is named.
    av1 = jalmtp.Forecaster.baseline("lane-cv", protocol="av1")
    assert av1.horizon == 30 and av1.predict(ds)["trajectories"].shape == (8, 6, 30, 2)
    with pytest.raises(jalmtp.JalmtpError, match="protocol"):
        jalmtp.Forecaster.baseline("cv", protocol="av3")
    with pytest.raises(jalmtp.JalmtpError, match="one trajectory"):
        jalmtp.Forecaster.baseline("cv").predict(ds, k=2)
    with pytest.raises(jalmtp.JalmtpError, match="1 to 1000"):
        jalmtp.Forecaster.baseline("lane-cv", k=0)
    with pytest.raises(jalmtp.JalmtpError, match="training set"):
        jalmtp.Forecaster.baseline("nn")
    with pytest.raises(jalmtp.JalmtpError, match="lane-cv"):
        jalmtp.Forecaster.baseline("kalman")
