"""Shared fixtures: the real data in ../shared/data, the `jalmtp` binary and the Rust features
reference (both built by `cargo test --workspace`), and a tiny trained run."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

import jalmtp

REPO = Path(__file__).resolve().parents[3]
DATA = Path(os.environ.get("JALMTP_SHARED_DATA", REPO.parent / "shared" / "data"))
DEV = DATA / "av2-real-dev"


def _built(env: str, *candidates: Path) -> Path:
    """A binary named by `env`, else the first candidate that exists. In CI a missing binary
    fails the test instead of skipping it."""
    if os.environ.get(env):
        return Path(os.environ[env])
    for c in candidates:
        if c.is_file():
            return c
    if os.environ.get("CI"):
        pytest.fail(f"{env} not set and none of {candidates} exists")
    pytest.skip(f"{env} not set and no built binary found (run cargo test --workspace first)")


@pytest.fixture(scope="session")
def jalmtp_bin() -> Path:
    t = REPO / "target"
    return _built("JALMTP_BIN", t / "debug" / "jalmtp", t / "release" / "jalmtp")


@pytest.fixture(scope="session")
def dump_features_bin() -> Path:
    t = REPO / "target"
    return _built(
        "JALMTP_DUMP_FEATURES",
        t / "debug" / "examples" / "dump_features",
        t / "release" / "examples" / "dump_features",
    )


def run(cmd, **kw) -> str:
    """Runs a command, failing the test with its stderr when it fails."""
    p = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    assert p.returncode == 0, f"{cmd} failed:\n{p.stderr}"
    return p.stdout


@pytest.fixture(scope="session")
def dev() -> jalmtp.Dataset:
    return jalmtp.Dataset(DEV)


@pytest.fixture(scope="session")
def small_dev(tmp_path_factory) -> Path:
    """The first 8 scenario folders of av2-real-dev, copied."""
    out = tmp_path_factory.mktemp("small-dev")
    for d in sorted(p for p in DEV.iterdir() if p.is_dir())[:8]:
        shutil.copytree(d, out / d.name)
    return out


TINY_MODEL = {"hidden": 8, "max_agents": 4, "max_lanes": 2, "modes": 2, "lane_nodes": 20}


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory, jalmtp_bin, small_dev) -> Path:
    """A tiny JAL-MTP trained for 2 steps on 8 real scenarios with `jalmtp train`."""
    d = tmp_path_factory.mktemp("tiny-run")
    # The features' sizes follow the model; the lengths the protocol (av1 by default).
    cfg = {"model": TINY_MODEL, "training": {"batch_size": 4, "seed": 5}}
    (d / "tiny.json").write_text(json.dumps(cfg))
    run_dir = d / "run"
    run(
        [
            jalmtp_bin, "train", "--data", small_dev, "--val", small_dev, "--out", run_dir,
            "--config", d / "tiny.json", "--epochs", "1", "--max-steps", "2", "--threads", "2",
        ]
    )
    return run_dir
