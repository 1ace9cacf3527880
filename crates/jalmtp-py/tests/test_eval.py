"""evaluate() and metrics() against `jalmtp eval --json`."""

import json

import numpy as np
import pytest

import jalmtp
from conftest import DEV, run


def constant_velocity_guesses(dev, k=3):
    """K guesses per scenario from numpy alone: the last observed velocity, scaled."""
    trajs, probs, gts, ids, tracks = [], [], [], [], []
    for s in dev:
        f = s.focal_index
        p = s.positions[f]
        t0 = s.num_observed - 1
        v = p[t0] - p[t0 - 1]
        steps = np.arange(1, s.num_timesteps - s.num_observed + 1)[:, None]
        trajs.append([p[t0] + scale * v * steps for scale in (1.0, 0.5, 1.3)[:k]])
        probs.append([0.6, 0.3, 0.1][:k])
        gts.append(p[s.num_observed :])
        ids.append(s.id)
        tracks.append(s.focal_id)
    return {
        "trajectories": np.array(trajs),
        "probabilities": np.array(probs),
        "scenario_ids": ids,
        "track_ids": tracks,
    }, np.array(gts)


def write_jsonl(path, preds):
    with open(path, "w") as f:
        for i, sid in enumerate(preds["scenario_ids"]):
            f.write(
                json.dumps(
                    {
                        "scenario_id": sid,
                        "track_id": preds["track_ids"][i],
                        "trajectories": preds["trajectories"][i].tolist(),
                        "probabilities": preds["probabilities"][i].tolist(),
                    }
                )
                + "\n"
            )


def test_metrics_equal_jalmtp_eval(tmp_path, dev, jalmtp_bin):
    preds, gt = constant_velocity_guesses(dev)
    path = tmp_path / "cv.jsonl"
    write_jsonl(path, preds)
    cli = json.loads(
        run([jalmtp_bin, "eval", "--data", DEV, "--predictions", path, "--k", "3", "--json"])
    )
    assert cli["num_scenarios"] == 88 and len(cli["rows"]) == 6
    # The same numbers, to the last bit, from a file, from the dict and from plain arrays.
    assert jalmtp.evaluate(dev, path, k=3) == cli
    assert jalmtp.evaluate(str(DEV), preds, k=3) == cli
    assert jalmtp.metrics(preds["trajectories"], preds["probabilities"], gt) == cli
    # float32 input is accepted (and scored in float64).
    m32 = jalmtp.metrics(
        preds["trajectories"].astype(np.float32), preds["probabilities"], gt.astype(np.float32)
    )
    assert m32["rows"][0]["minFDE"] == pytest.approx(cli["rows"][0]["minFDE"], rel=1e-5)
    # Other knobs follow `jalmtp eval`'s flags.
    cli = json.loads(
        run(
            [jalmtp_bin, "eval", "--data", DEV, "--predictions", path, "--k", "3", "--json",
             "--miss-threshold", "1.0", "--horizon", "20", "--horizon-step", "0"]
        )
    )
    assert jalmtp.evaluate(
        dev, path, k=3, miss_threshold=1.0, horizon=20, horizon_step=0
    ) == cli
    assert jalmtp.metrics(
        preds["trajectories"], preds["probabilities"], gt, miss_threshold=1.0, horizon=20,
        horizon_step=0,
    ) == cli


def test_evaluation_errors_name_the_problem(tmp_path, dev):
    preds, gt = constant_velocity_guesses(dev)
    short = {k: v[:10] for k, v in preds.items()}
    with pytest.raises(jalmtp.JalmtpError, match=r"78 scenario\(s\) of the dataset have no prediction"):
        jalmtp.evaluate(dev, short)
    with pytest.raises(jalmtp.JalmtpError, match="at most k = 2"):
        jalmtp.evaluate(dev, preds, k=2)
    with pytest.raises(jalmtp.JalmtpError, match="no-such.jsonl"):
        jalmtp.evaluate(dev, tmp_path / "no-such.jsonl")
    with pytest.raises(jalmtp.JalmtpError, match=r"shapes must be"):
        jalmtp.metrics(preds["trajectories"], preds["probabilities"][:, :2], gt)
    bad = preds["probabilities"].copy()
    bad[4] = [0.5, 0.5, 0.5]
    with pytest.raises(jalmtp.JalmtpError, match="row 4"):
        jalmtp.metrics(preds["trajectories"], bad, gt)
    with pytest.raises(jalmtp.JalmtpError, match="horizon 31"):
        jalmtp.metrics(preds["trajectories"], preds["probabilities"], gt, horizon=31)
