"""Times the twin at the default size with 2 threads (same shapes as
crates/jalmtp-model/examples/bench.rs): forward B = 1 and B = 32, training step B = 32."""

import json
import pathlib
import time

import numpy as np
import torch
from safetensors.torch import load_file

import jalmtp_twin as twin
from make_golden import ROOT, make_inputs

torch.set_num_threads(2)
d = ROOT / "default_size"
cfg = json.loads((d / "weights.json").read_text())
P = {k: v.float().clone().requires_grad_(True) for k, v in load_file(str(d / "weights.safetensors")).items()}
opt = torch.optim.Adam(P.values(), lr=1e-3)


def batch(b):
    x = make_inputs(cfg, 2, 5)
    return {k: torch.from_numpy(np.repeat(v[:1], b, 0)) for k, v in x.items()}


def timeit(label, reps, f):
    f()
    t0 = time.perf_counter()
    for _ in range(reps):
        f()
    print(f"{label}: {(time.perf_counter() - t0) * 1e3 / reps:.1f} ms")


for b in (1, 32):
    x = batch(b)
    with torch.no_grad():
        timeit(f"twin forward B={b}", 10 if b == 1 else 3,
               lambda: twin.top_k_probs(twin.forward(P, cfg, x), 6))
x = batch(32)


def step():
    opt.zero_grad()
    out = twin.forward(P, cfg, x)
    twin.loss(out, x, cfg)["total"].backward()
    torch.nn.utils.clip_grad_norm_(P.values(), 5.0)
    opt.step()


timeit("twin train step B=32", 3, step)
