"""Writes the parity fixtures' inputs and PyTorch golden outputs.

For every folder under crates/jalmtp-model/tests/fixtures/ holding weights.safetensors +
weights.json (written by `cargo run -p jalmtp-model --example parity_weights`):
- inputs.json: a fixed small batch (seeded numpy), every array as {"shape", "data"};
- golden.json: module outputs, the network outputs, top-k probabilities, the loss terms and
  (tiny configs) the gradient of the total loss w.r.t. every weight, in burn's layout.

Usage: python3 scripts/torch_twin/make_golden.py
Needs torch, safetensors, numpy (not needed by CI: the fixtures are committed).
"""

import json
import pathlib

import numpy as np
import torch
from safetensors.torch import load_file

import jalmtp_twin as twin

ROOT = pathlib.Path(__file__).resolve().parents[2] / "crates/jalmtp-model/tests/fixtures"


def make_inputs(cfg, b, seed):
    rs = np.random.RandomState(seed)
    tp, tf, m, n, h = (cfg["obs_len"], cfg["fut_len"], cfg["max_agents"], cfg["max_lanes"],
                       cfg["lane_nodes"])
    f32 = np.float32
    hist = np.zeros((b, tp, 2), f32)
    fut = np.zeros((b, tf, 2), f32)
    for i in range(b):
        v = rs.uniform(4, 10)
        curv = rs.uniform(-0.05, 0.05)
        ts = np.arange(-tp + 1, tf + 1) * 0.1 * v
        xy = np.stack([ts, curv * ts * np.abs(ts)], 1) + rs.normal(0, 0.05, (tp + tf, 2))
        xy -= xy[tp - 1]
        hist[i], fut[i] = xy[:tp], xy[tp:]
    hmask = np.ones((b, tp), f32)
    fmask = np.ones((b, tf), f32)
    lanes = np.zeros((b, n, h, 2), f32)
    lmask = np.ones((b, n), f32)
    for i in range(b):
        for j in range(n):
            ang = rs.uniform(-0.6, 0.6)
            off = rs.uniform(-4, 4)
            bend = rs.uniform(-0.03, 0.03)
            s = -10 + 2.0 * np.arange(h) + rs.uniform(-0.3, 0.3)
            lx = s * np.cos(ang) - (off + bend * s * s) * np.sin(ang)
            ly = s * np.sin(ang) + (off + bend * s * s) * np.cos(ang)
            lanes[i, j] = np.stack([lx, ly], 1)
    agents = rs.normal(0, 8, (b, m, 1, 2)) + rs.normal(0, 0.5, (b, m, tp, 2)).cumsum(2)
    agents = agents.astype(f32)
    amask = (rs.uniform(size=(b, m, tp)) > 0.15).astype(f32)
    if b > 1:
        hmask[1, 0] = 0
        fmask[1, -2:] = 0
        lanes[1, -1] = 0
        lmask[1, -1] = 0
        amask[0, -1] = 0
    agents *= amask[..., None]
    valid = amask.max(2)
    rel = (rs.uniform(size=(b, n, h, m)) < 0.4).astype(f32) * valid[:, None, None, :]
    rel *= lmask[:, :, None, None]
    off = (rs.normal(0, 3, (b, n, h, m, 2)) * rel[..., None]).astype(f32)
    roll = rs.normal(0, 5, (b, m, tf, 2)).astype(f32)
    return {"history": hist, "history_mask": hmask, "future": fut, "future_mask": fmask,
            "agents": agents, "agents_mask": amask, "rollouts": roll, "lanes": lanes,
            "lanes_mask": lmask, "relation_mask": rel, "relation_offset": off}


def arr(t):
    t = t.detach().cpu().float()
    return {"shape": list(t.shape), "data": [round(float(v), 8) for v in t.reshape(-1)]}


def main():
    for i, d in enumerate(sorted(p for p in ROOT.iterdir() if (p / "weights.json").exists())):
        cfg = json.loads((d / "weights.json").read_text())
        tiny = cfg["hidden"] <= 16
        b = 2 if tiny else 1
        x_np = make_inputs(cfg, b, 1000 + i)
        (d / "inputs.json").write_text(json.dumps(
            {k: {"shape": list(v.shape), "data": [float(a) for a in v.reshape(-1)]}
             for k, v in x_np.items()}))
        weights = load_file(str(d / "weights.safetensors"))
        P = {k: v.float().clone().requires_grad_(True) for k, v in weights.items()}
        x = {k: torch.from_numpy(v) for k, v in x_np.items()}
        out = twin.forward(P, cfg, x)
        l = twin.loss(out, x, cfg)
        l["total"].backward()
        golden = {
            "outputs": {k: arr(v) for k, v in out.items()},
            "top_k_probs": arr(twin.top_k_probs(out, cfg["modes"])),
            "loss": {k: float(v) for k, v in l.items()},
            "grads": ({k: arr(p.grad if p.grad is not None else torch.zeros_like(p))
                       for k, p in P.items()} if tiny else {}),
            "torch": torch.__version__,
        }
        (d / "golden.json").write_text(json.dumps(golden))
        print(d.name, "loss", {k: round(float(v), 5) for k, v in l.items()},
              "params", sum(p.numel() for p in P.values()))


if __name__ == "__main__":
    main()
