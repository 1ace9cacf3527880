"""Scenarios and datasets: arrays, indexing, iteration, errors."""

import numpy as np
import pytest

import jalmtp
from conftest import DATA, DEV


def test_load_scenario_arrays_match_the_file():
    sample = next(p for p in (DATA / "av2-sample").iterdir() if p.is_dir())
    s = jalmtp.load_scenario(sample)
    a = len(s.track_ids)
    assert (s.num_timesteps, s.num_observed) == (110, 50)
    assert s.positions.shape == (a, 110, 2) and s.positions.dtype == np.float64
    assert s.valid.shape == s.observed.shape == s.headings.shape == (a, 110)
    assert s.velocities.shape == (a, 110, 2)
    # NaN exactly where a track is not seen.
    assert np.array_equal(np.isnan(s.positions[..., 0]), ~s.valid)
    # The focal track: category 3, seen at every step, observed for the first 50.
    f = s.focal_index
    assert s.track_ids[f] == s.focal_id
    assert s.categories[f] == 3 and s.categories.dtype == np.int64
    assert s.valid[f].all() and s.observed[f, :50].all() and not s.observed[f, 50:].any()
    assert set(s.object_types) <= {
        "vehicle", "pedestrian", "motorcyclist", "cyclist", "bus", "static", "background",
        "construction", "riderless_bicycle", "unknown",
    }
    lanes = s.lanes()
    assert lanes and lanes[0]["centerline"].shape[1] == 2
    assert lanes[0]["left_boundary"].shape[1] == 3
    assert s.id in repr(s)


def test_dataset_len_indexing_and_iteration(dev):
    assert len(dev) == 88
    assert dev.ids == sorted(dev.ids)
    first, last = dev[0], dev[-1]
    assert first.id == dev.ids[0] and last.id == dev.ids[87]
    assert [s.id for s in dev] == dev.ids
    assert [s.id for s in dev.load_many([3, -1])] == [dev.ids[3], dev.ids[87]]
    with pytest.raises(IndexError, match="88 scenarios"):
        dev[88]
    with pytest.raises(IndexError):
        dev[-89]


def test_errors_are_python_exceptions_naming_the_file(tmp_path):
    missing = tmp_path / "no-such-data"
    with pytest.raises(jalmtp.JalmtpError, match="no-such-data"):
        jalmtp.Dataset(missing)
    # A scenario folder whose parquet is garbage: the message names the file.
    src = sorted(p for p in DEV.iterdir() if p.is_dir())[0]
    bad = tmp_path / src.name
    bad.mkdir()
    for f in src.iterdir():
        (bad / f.name).write_bytes(f.read_bytes())
    parquet = next(bad.glob("scenario_*.parquet"))
    parquet.write_bytes(b"not a parquet file")
    with pytest.raises(jalmtp.JalmtpError, match=parquet.name):
        jalmtp.load_scenario(bad)
    ds = jalmtp.Dataset(bad)
    assert len(ds) == 1
    with pytest.raises(jalmtp.JalmtpError, match=parquet.name):
        ds[0]
    with pytest.raises(jalmtp.JalmtpError, match="88 scenarios"):
        jalmtp.load_scenario(DEV)
