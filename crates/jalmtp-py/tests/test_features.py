"""features(): the Rust model's batched inputs, bit for bit, and the torch wrapper."""

import json
import sys
import threading
import types

import numpy as np
import pytest

import jalmtp
from conftest import DEV, run

FLOAT_KEYS = [
    "history", "history_mask", "future", "future_mask", "agents", "agents_mask", "rollouts",
    "lanes", "lanes_mask", "relation_mask", "relation_offset",
]


@pytest.mark.parametrize("config", [None, {"max_agents": 4, "proposals": {"max_proposals": 2}}])
def test_features_equal_the_rust_loaders_bit_for_bit(tmp_path, dev, dump_features_bin, config):
    cmd = [dump_features_bin, DEV, tmp_path]
    if config:
        cmd.append(json.dumps(config))
    run(cmd)
    got = jalmtp.features(dev, config=config)
    assert got["scenario_ids"] == (tmp_path / "scenario_ids.txt").read_text().split("\n")
    assert got["skipped"] == []
    for k in FLOAT_KEYS + ["origin", "heading"]:
        want = np.load(tmp_path / f"{k}.npy")
        assert got[k].dtype == want.dtype, k
        assert got[k].shape == want.shape, k
        # Bit for bit: compare the raw bytes, not the values.
        assert got[k].tobytes() == want.tobytes(), k
    b = len(dev)
    m = 4 if config else 16
    n = 2 if config else 6
    h = jalmtp.default_feature_config()["proposals"]["nodes"]
    assert got["history"].shape == (b, 20, 2) and got["history"].dtype == np.float32
    assert got["relation_offset"].shape == (b, n, h, m, 2)
    assert got["lanes_virtual"].shape == (b,) and got["lanes_virtual"].dtype == np.bool_


def test_every_input_form_gives_the_same_batch(dev):
    idx = [5, 0, -1]
    a = jalmtp.features(dev, indices=idx)
    b = jalmtp.features(str(DEV), indices=idx)
    c = jalmtp.features([dev[5], dev[0], dev[87]])
    d = jalmtp.features(dev[5])
    e = jalmtp.features([dev[0], dev[5]], indices=[1])
    for k in FLOAT_KEYS:
        assert a[k].tobytes() == b[k].tobytes() == c[k].tobytes(), k
        assert d[k].tobytes() == a[k][:1].tobytes() == e[k].tobytes(), k
    assert a["scenario_ids"] == [dev.ids[5], dev.ids[0], dev.ids[87]]
    with pytest.raises(TypeError, match="Dataset, a path"):
        jalmtp.features(42)
    with pytest.raises(IndexError):
        jalmtp.features(dev, indices=[88])


def test_agent_frame_maps_back_to_the_scenario(dev):
    s = dev[3]
    f = jalmtp.features(s)
    c, si = np.cos(f["heading"][0]), np.sin(f["heading"][0])
    local = f["history"][0].astype(np.float64)
    world = f["origin"][0] + local @ np.array([[c, si], [-si, c]])
    hist = s.positions[s.focal_index, s.num_observed - 20 : s.num_observed]
    assert np.allclose(world, hist, atol=1e-3)


def test_bad_configs_and_failing_scenarios_raise_with_the_field(tmp_path, dev):
    with pytest.raises(jalmtp.JalmtpError, match="feature config"):
        jalmtp.features(dev, indices=[0], config={"max_agents": "many"})
    with pytest.raises(jalmtp.JalmtpError, match="obs_len"):
        jalmtp.features(dev, indices=[0], config={"obs_len": 0})
    # More observed steps than the scenarios have: each one fails; skip_errors lists them.
    with pytest.raises(jalmtp.JalmtpError, match=r"item 0: scenario " + dev.ids[0]):
        jalmtp.features(dev, indices=[0, 1], config={"obs_len": 40})
    out = jalmtp.features(dev, indices=[0, 1], config={"obs_len": 40}, skip_errors=True)
    assert out["history"].shape == (0, 40, 2)
    assert [i for i, _ in out["skipped"]] == [0, 1]
    assert dev.ids[1] in out["skipped"][1][1]


def test_proposals_are_the_features_lanes(dev):
    s = dev[2]
    p = jalmtp.proposals(s)
    f = jalmtp.features(s)
    n = len(p["nodes"])
    assert 1 <= n <= 6 and f["lanes_mask"][0, :n].all() and not f["lanes_mask"][0, n:].any()
    assert p["virtual"] == bool(f["lanes_virtual"][0])
    h = jalmtp.default_feature_config()["proposals"]["nodes"]
    assert p["nodes"][0].shape == (h, 2) and len(p["scores"]) == n == len(p["lane_ids"])
    c, si = np.cos(f["heading"][0]), np.sin(f["heading"][0])
    local = (p["nodes"][0] - f["origin"][0]) @ np.array([[c, -si], [si, c]])
    assert np.allclose(local, f["lanes"][0, 0], atol=1e-3)


def test_the_gil_is_released_while_rust_works(dev):
    ticks = [0]
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks[0] += 1

    t = threading.Thread(target=count)
    t.start()
    try:
        before = ticks[0]
        for _ in range(3):
            jalmtp.features(dev)
        during = ticks[0] - before
    finally:
        stop.set()
        t.join()
    # With the GIL held for the whole call the counter could only move at the call's edges.
    assert during > 1000, during


class _FakeTorch(types.ModuleType):
    """Just enough of torch for the wrapper: Dataset and from_numpy."""

    def __init__(self):
        super().__init__("torch")

        class Dataset:
            pass

        self.utils = types.SimpleNamespace(data=types.SimpleNamespace(Dataset=Dataset))
        self.from_numpy = _Tensor


class _Tensor:
    """A stand-in tensor: indexing gives a tensor of the indexed array."""

    def __init__(self, a):
        self.array = a

    def __getitem__(self, j):
        return _Tensor(self.array[j])


def test_torch_wrapper_is_lazy_and_splits_the_batch(monkeypatch, dev):
    import jalmtp.torch as jt  # importing needs no torch

    fake = _FakeTorch()
    monkeypatch.setitem(sys.modules, "torch", fake)
    ds = jt.FeatureDataset(dev, config={"max_agents": 4})
    assert isinstance(ds, fake.utils.data.Dataset)
    assert len(ds) == 88
    items = ds.__getitems__([3, 7])
    full = jalmtp.features(dev, indices=[3, 7], config={"max_agents": 4})
    assert [i["scenario_id"] for i in items] == full["scenario_ids"]
    agents = items[1]["agents"]
    assert isinstance(agents, _Tensor) and agents.array.shape == (4, 20, 2)
    assert agents.array.tobytes() == full["agents"][1].tobytes()
    assert ds[3]["lanes"].array.tobytes() == full["lanes"][0].tobytes()


def test_help_explains_shapes_and_units():
    doc = jalmtp.features.__doc__
    assert "[B, N, H, M, 2]" in doc and "metres" in doc and "agent frame" in doc
