"""Writes golden.json beside every LaneGCN parity fixture.

For every folder crates/jalmtp-model/tests/fixtures/lanegcn_*/ holding weights.safetensors,
weights.json and inputs.json (written by
`cargo run --release -p jalmtp-model --example lanegcn_fixture`): the reference's module
outputs, the network outputs (reg, cls), the loss terms and (tiny config) the gradient of the
total loss with respect to every weight, in burn's layout, each as {"shape", "data"}.

Usage: /work/venv-torch/bin/python scripts/lanegcn_torch/make_golden.py
Needs torch, safetensors, numpy (not CI: the fixtures are committed).
"""

import json
import pathlib

import torch
from safetensors.torch import load_file

import lanegcn_ref as ref

ROOT = pathlib.Path(__file__).resolve().parents[2] / "crates/jalmtp-model/tests/fixtures"


def t(v):
    return torch.tensor(v["data"], dtype=torch.float64).reshape(v["shape"])


def edges(e):
    e = torch.tensor(e, dtype=torch.long).reshape(-1, 2)
    return e[:, 0], e[:, 1]


def enc(x):
    x = x.detach().to(torch.float32)
    return {"shape": list(x.shape), "data": [float(v) for v in x.reshape(-1)]}


def run(d):
    cfg = json.loads((d / "weights.json").read_text())
    inp = json.loads((d / "inputs.json").read_text())
    # float64 throughout: the reference's own rounding stays far below the tolerance.
    w = {k: v.double().requires_grad_(True) for k, v in load_file(d / "weights.safetensors").items()}
    x = {
        "actor_offsets": inp["actor_offsets"],
        "node_offsets": inp["node_offsets"],
        "actors": t(inp["actors"]),
        "actor_ctrs": t(inp["actor_ctrs"]),
        "graph": {
            "ctrs": t(inp["node_ctrs"]),
            "feats": t(inp["node_feats"]),
            "meta": t(inp["node_meta"]),
            "pre": [edges(e) for e in inp["pre"]],
            "suc": [edges(e) for e in inp["suc"]],
            "left": edges(inp["left"]),
            "right": edges(inp["right"]),
        },
    }
    out = ref.forward(w, x, cfg)
    total, cls_t, reg_t = ref.loss(out["reg"], out["cls"], t(inp["actor_future"]),
                                   t(inp["actor_future_mask"]), cfg)
    golden = {
        "outputs": {k: enc(v) for k, v in out.items()},
        "loss": {"total": float(total.detach()), "cls": float(cls_t.detach()),
                 "reg": float(reg_t.detach())},
        "grads": {},
    }
    # Gradients of every weight for the tiny config only (the larger fixture checks the
    # forward pass; its gradients would be megabytes).
    if cfg["map_channels"] <= 8:
        grads = torch.autograd.grad(total, list(w.values()), allow_unused=True)
        golden["grads"] = {k: enc(g if g is not None else torch.zeros_like(v))
                           for (k, v), g in zip(w.items(), grads)}
    (d / "golden.json").write_text(json.dumps(golden))
    print(f"{d.name}: loss {float(total):.6f} (cls {float(cls_t):.6f}, reg {float(reg_t):.6f}), "
          f"{len(w)} weight tensors")


if __name__ == "__main__":
    for d in sorted(ROOT.glob("lanegcn_*")):
        if (d / "inputs.json").is_file():
            run(d)
