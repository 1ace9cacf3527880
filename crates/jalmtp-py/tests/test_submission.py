"""`jalmtp predict --out X.parquet` at the Argoverse 2 protocol, read back by the official
`av2` package's `ChallengeSubmission.from_parquet` (what the AV2 leaderboard's scripts load),
for simulated and for real scenarios: a tiny model trained with `--protocol av2`, and lane-cv.

`.ci/run` installs `av2` without its dependencies (torch, opencv, ...: the loader needs only
numpy, pandas, pyarrow and universal-pathlib); elsewhere the test is skipped without it."""

import json
import os

import numpy as np
import pytest

from conftest import DATA, TINY_MODEL, run

REAL_11S = DATA / "av2-real-dev-11s"


def challenge_submission():
    try:
        from av2.datasets.motion_forecasting.eval.submission import ChallengeSubmission
    except ImportError:
        if os.environ.get("CI") or os.environ.get("JALMTP_REQUIRE_AV2"):
            pytest.fail("the official av2 package is not installed (.ci/run installs it)")
        pytest.skip(
            "the official av2 package is not installed: "
            "pip install --no-deps av2 && pip install pandas pyarrow universal-pathlib"
        )
    return ChallengeSubmission


def rows(probabilities, trajectories):
    """(probability, trajectory) pairs in one canonical order (the loader sorts by
    probability without a stable tie-break)."""
    pairs = [(float(p), np.asarray(t, dtype=np.float64)) for p, t in zip(probabilities, trajectories)]
    return sorted(pairs, key=lambda r: (-r[0], r[1].tobytes()))


def test_the_official_loader_reads_our_av2_submissions(tmp_path, jalmtp_bin):
    ChallengeSubmission = challenge_submission()
    sim = tmp_path / "sim"
    run([jalmtp_bin, "simulate", "--protocol", "av2", "--out", sim, "--scenarios", "3",
         "--seed", "2", "--quiet"])
    cfg = tmp_path / "tiny.json"
    cfg.write_text(json.dumps({"model": TINY_MODEL, "training": {"batch_size": 3, "seed": 5}}))
    run_dir = tmp_path / "run"
    run([jalmtp_bin, "train", "--protocol", "av2", "--data", sim, "--val", sim, "--out",
         run_dir, "--config", cfg, "--epochs", "1", "--max-steps", "2", "--threads", "2"])
    cases = [("sim", run_dir, sim, 4, 3), ("real", run_dir, REAL_11S, 4, 32),
             ("real-lane-cv", "lane-cv", REAL_11S, 6, 32)]
    for name, model, data, k, n in cases:
        out = tmp_path / f"{name}.parquet"
        ours = tmp_path / f"{name}.jsonl"
        for path in (out, ours):
            run([jalmtp_bin, "predict", "--protocol", "av2", "--model", model, "--data", data,
                 "--out", path, "--k", k])
        ours = {p["scenario_id"]: p for p in map(json.loads, ours.read_text().splitlines())}
        sub = ChallengeSubmission.from_parquet(out)
        assert len(sub.predictions) == n and set(sub.predictions) == set(ours), name
        for sid, (probabilities, tracks) in sub.predictions.items():
            ((track, trajectories),) = tracks.items()
            mine = ours[sid]
            assert track == mine["track_id"]
            assert trajectories.shape == (k, 60, 2)
            assert np.isclose(probabilities.sum(), 1.0)
            for (p, t), (q, u) in zip(rows(probabilities, trajectories),
                                      rows(mine["probabilities"], mine["trajectories"])):
                assert p == pytest.approx(q, abs=1e-9)
                np.testing.assert_allclose(t, u, atol=1e-6)
