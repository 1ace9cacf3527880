"""simulate() and plot_scene()."""

import struct

import numpy as np
import pytest

import jalmtp


def png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    return struct.unpack(">II", data[16:24])


def test_simulate_writes_a_dataset_deterministically(tmp_path):
    a = jalmtp.simulate(tmp_path / "a", 4, seed=3)
    b = jalmtp.simulate(tmp_path / "b", 4, seed=3)
    assert a == b and a["scenarios"] == 4 and a["tracks"] > 4
    da, db = jalmtp.Dataset(tmp_path / "a"), jalmtp.Dataset(tmp_path / "b")
    assert len(da) == 4 and da.ids == db.ids
    assert (tmp_path / "a" / "simulate_config.json").is_file()
    fa, fb = jalmtp.features(da), jalmtp.features(db)
    assert fa["lanes"].tobytes() == fb["lanes"].tobytes()
    s = da[0]
    assert (s.num_observed, s.num_timesteps) == (20, 50)
    av2 = jalmtp.simulate(tmp_path / "c", 1, seed=3, preset="argoverse2")
    assert av2["scenarios"] == 1
    assert jalmtp.Dataset(tmp_path / "c")[0].num_timesteps == 110


def test_simulator_config_errors_name_the_field(tmp_path):
    with pytest.raises(jalmtp.JalmtpError, match="unknown simulator preset `fast`"):
        jalmtp.simulate(tmp_path / "x", 1, preset="fast")
    with pytest.raises(jalmtp.JalmtpError, match="num_future"):
        jalmtp.simulate(tmp_path / "x", 1, config={"num_future": 0})


def test_plot_scene_writes_a_png(tmp_path, dev):
    s = dev[1]
    out = tmp_path / "scene.png"
    jalmtp.plot_scene(s, out, width=640, height=480)
    assert png_size(out) == (640, 480)
    # With predictions as a pair of arrays (map frame) and as a predict()-style dict.
    f = s.focal_index
    last = s.positions[f, s.num_observed - 1]
    traj = last + np.arange(1, 31)[:, None] * np.array([[1.0, 0.0]])
    pair = (traj[None], np.array([1.0]))
    jalmtp.plot_scene(s, tmp_path / "pair.png", predictions=pair, proposals=False)
    assert png_size(tmp_path / "pair.png") == (900, 900)
    d = {
        "trajectories": traj[None, None],
        "probabilities": np.array([[1.0]]),
        "scenario_ids": [s.id],
        "track_ids": [s.focal_id],
    }
    jalmtp.plot_scene(s, tmp_path / "dict.svg", predictions=d)
    assert (tmp_path / "dict.svg").read_text().lstrip().startswith("<svg")
    with pytest.raises(jalmtp.JalmtpError, match=r"\.png or \.svg"):
        jalmtp.plot_scene(s, tmp_path / "scene.jpg")
    with pytest.raises(jalmtp.JalmtpError, match="no prediction for scenario"):
        jalmtp.plot_scene(dev[2], tmp_path / "x.png", predictions=d)
