"""PyTorch reference of jalmtp's LaneGCN (crates/jalmtp-model/src/lanegcn/), for parity only.

Written from the LaneGCN paper (Liang et al., ECCV 2020) and the structure of its public code,
functionally over a dict of tensors keyed by burn-store's safetensors names (module paths such
as `map_net.layers.0.pre.1.weight`). It uses PyTorch's own ops, in their literal form where the
Rust side uses an exact rewrite:
- F.conv1d, F.group_norm (one group), F.linear, F.interpolate(mode="linear",
  align_corners=False, size=...) for ActorNet's pyramid (Rust: a fixed interpolation matrix);
- per relation `temp.index_add_(0, u, feat[v] @ W)` (Rust: one product of all relation
  weights, then gathers);
- Att's first message layer on the concatenation (offset, query, context) (Rust: three
  products with the weight's row blocks, before the gathers);
- fusion pairs found here from the positions and radii (Rust: `LaneGcnInputs::from_batch`).
Weight layout burn -> PyTorch: Linear `[in, out]` (so `x @ W + b`), Conv1d `[out, in, k]`
unchanged, GroupNorm `gamma` / `beta` are PyTorch's weight / bias.
"""

import torch
import torch.nn.functional as F


def gn(x, w, name):
    return F.group_norm(x, 1, w[name + ".gamma"], w[name + ".beta"], eps=1e-5)


def lin(x, w, name, bias=True):
    y = x @ w[name + ".weight"]
    if bias and (name + ".bias") in w:
        y = y + w[name + ".bias"]
    return y


def linear_gn(x, w, name, act):
    y = gn(x @ w[name + ".linear.weight"], w, name + ".norm")
    return F.relu(y) if act else y


def linear_res(x, w, name):
    h = F.relu(gn(x @ w[name + ".linear1.weight"], w, name + ".norm1"))
    return F.relu(gn(h @ w[name + ".linear2.weight"], w, name + ".norm2") + x)


def conv(x, weight, stride):
    k = weight.shape[2]
    return F.conv1d(x, weight, stride=stride, padding=(k - 1) // 2)


def res1d(x, w, name, stride, act=True):
    h = F.relu(gn(conv(x, w[name + ".conv1.weight"], stride), w, name + ".bn1"))
    h = gn(conv(h, w[name + ".conv2.weight"], 1), w, name + ".bn2")
    if (name + ".downsample.conv.weight") in w:
        x = gn(conv(x, w[name + ".downsample.conv.weight"], stride), w, name + ".downsample.norm")
    y = h + x
    return F.relu(y) if act else y


def actor_net(actors, w, levels):
    out = actors.transpose(1, 2)
    outs = []
    for i in range(levels):
        for j in range(2):
            out = res1d(out, w, f"actor_net.groups.{i}.blocks.{j}", 1 if (i == 0 or j > 0) else 2)
        outs.append(out)
    y = gn(conv(outs[-1], w[f"actor_net.lateral.{levels - 1}.conv.weight"], 1), w,
           f"actor_net.lateral.{levels - 1}.norm")
    for i in range(levels - 2, -1, -1):
        y = F.interpolate(y, size=outs[i].shape[2], mode="linear", align_corners=False)
        y = y + gn(conv(outs[i], w[f"actor_net.lateral.{i}.conv.weight"], 1), w,
                   f"actor_net.lateral.{i}.norm")
    y = res1d(y, w, "actor_net.output", 1)
    return y[:, :, -1]


def point_embed(x, w, name, act):
    return linear_gn(F.relu(lin(x, w, name + ".l1")), w, name + ".l2", act)


def lane_conv(feat, g, w, name, scales):
    temp = feat @ w[name + ".ctr.weight"]
    for s in range(scales):
        for key in ("pre", "suc"):
            u, v = g[key][s]
            if len(u):
                temp = temp.index_add(0, u, feat[v] @ w[f"{name}.{key}.{s}.weight"])
    for key in ("left", "right"):
        u, v = g[key]
        if len(u):
            temp = temp.index_add(0, u, feat[v] @ w[f"{name}.{key}.weight"])
    h = F.relu(gn(temp, w, name + ".norm"))
    h = linear_gn(h, w, name + ".ctr2", False)
    return F.relu(h + feat)


def map_net(g, w, cfg):
    feat = F.relu(point_embed(g["ctrs"], w, "map_net.input", False)
                  + point_embed(g["feats"], w, "map_net.seg", False))
    for i in range(cfg["map_layers"]):
        feat = lane_conv(feat, g, w, f"map_net.layers.{i}", cfg["num_scales"])
    return feat


def pairs(t_ctrs, t_off, c_ctrs, c_off, radius):
    hi, wi = [], []
    for b in range(len(t_off) - 1):
        t = t_ctrs[t_off[b]:t_off[b + 1]]
        c = c_ctrs[c_off[b]:c_off[b + 1]]
        if len(t) == 0 or len(c) == 0:
            continue
        d = torch.sqrt(((t[:, None, :] - c[None, :, :]) ** 2).sum(2))
        idx = torch.nonzero(d <= radius, as_tuple=False)
        hi.append(idx[:, 0] + t_off[b])
        wi.append(idx[:, 1] + c_off[b])
    if not hi:
        return torch.zeros(0, dtype=torch.long), torch.zeros(0, dtype=torch.long)
    return torch.cat(hi), torch.cat(wi)


def att(agts, agt_ctrs, ctx, ctx_ctrs, hi, wi, w, name):
    res = agts
    a = agts @ w[name + ".agt.weight"]
    if ctx is None:
        return F.relu(linear_gn(F.relu(a), w, name + ".linear", False) + res)
    if len(hi):
        d = point_embed(agt_ctrs[hi] - ctx_ctrs[wi], w, name + ".dist", True)
        q = linear_gn(agts[hi], w, name + ".query", True)
        m = linear_gn(torch.cat([d, q, ctx[wi]], 1), w, name + ".ctx0", True)
        m = m @ w[name + ".ctx1.weight"]
        a = a.index_add(0, hi, m)
    a = F.relu(gn(a, w, name + ".norm"))
    return F.relu(linear_gn(a, w, name + ".linear", False) + res)


def pred_net(actors, ctrs, w, cfg):
    a, n = actors.shape
    k, t = cfg["modes"], cfg["fut_len"]
    reg = []
    for m in range(k):
        h = linear_res(actors, w, f"pred_net.pred.{m}.res")
        reg.append(lin(h, w, f"pred_net.pred.{m}.out").view(a, 1, t, 2))
    reg = torch.cat(reg, 1) + ctrs.view(a, 1, 1, 2)
    dest = reg[:, :, -1].detach()
    d = point_embed((ctrs.unsqueeze(1) - dest).reshape(-1, 2), w, "pred_net.att_dest.dist", True)
    rep = actors.unsqueeze(1).repeat(1, k, 1).reshape(-1, n)
    feats = linear_gn(torch.cat([d, rep], 1), w, "pred_net.att_dest.agt", True)
    cls = lin(linear_res(feats, w, "pred_net.cls_res"), w, "pred_net.cls_out").view(a, k)
    return reg, cls


def forward(w, x, cfg):
    """Module outputs and the network's (reg [A, K, T, 2], cls [A, K])."""
    out = {}
    ao, no = x["actor_offsets"], x["node_offsets"]
    ctrs = x["actor_ctrs"]
    actors = actor_net(x["actors"], w, len(cfg["pyramid"]))
    out["actor_net"] = actors
    g = x["graph"]
    layers = cfg["fusion_layers"]
    if g["ctrs"].shape[0] > 0:
        nodes = map_net(g, w, cfg)
        out["map_net"] = nodes
        meta = torch.cat([nodes, g["meta"]], 1)
        nodes = linear_gn(meta, w, "a2m.meta", True)
        hi, wi = pairs(g["ctrs"], no, ctrs, ao, cfg["actor2map_dist"])
        for i in range(layers):
            nodes = att(nodes, g["ctrs"], actors, ctrs, hi, wi, w, f"a2m.att.{i}")
        out["a2m"] = nodes
        for i in range(cfg["map_layers"]):
            nodes = lane_conv(nodes, g, w, f"m2m.layers.{i}", cfg["num_scales"])
        out["m2m"] = nodes
        hi, wi = pairs(ctrs, ao, g["ctrs"], no, cfg["map2actor_dist"])
        for i in range(layers):
            actors = att(actors, ctrs, nodes, g["ctrs"], hi, wi, w, f"m2a.att.{i}")
    else:
        for i in range(layers):
            actors = att(actors, ctrs, None, None, [], [], w, f"m2a.att.{i}")
    out["m2a"] = actors
    hi, wi = pairs(ctrs, ao, ctrs, ao, cfg["actor2actor_dist"])
    for i in range(layers):
        actors = att(actors, ctrs, actors, ctrs, hi, wi, w, f"a2a.att.{i}")
    out["a2a"] = actors
    reg, cls = pred_net(actors, ctrs, w, cfg)
    out["reg"], out["cls"] = reg, cls
    return out


def loss(reg, cls, gt, has, cfg):
    """LaneGCN's PredLoss + Loss normalisation, literally (masks by boolean indexing)."""
    k, t = cfg["modes"], cfg["fut_len"]
    last = has.float() + 0.1 * torch.arange(t).float() / float(t)
    max_last, last_idcs = last.max(1)
    mask = max_last > 1.0
    cls, reg, gt, has, last_idcs = cls[mask], reg[mask], gt[mask], has[mask], last_idcs[mask]
    rows = torch.arange(len(last_idcs))
    dist = torch.stack(
        [torch.sqrt(((reg[rows, j, last_idcs] - gt[rows, last_idcs]) ** 2).sum(1))
         for j in range(k)], 1)
    min_dist, min_idcs = dist.min(1)
    mgn = cls[rows, min_idcs].unsqueeze(1) - cls
    mask0 = (min_dist < cfg["cls_threshold"]).view(-1, 1)
    mask1 = dist - min_dist.view(-1, 1) > cfg["cls_ignore"]
    mgn = mgn[mask0 * mask1]
    m = mgn < cfg["margin"]
    cls_loss = cfg["cls_coef"] * (cfg["margin"] * m.sum() - mgn[m].sum())
    num_cls = m.sum().item()
    best = reg[rows, min_idcs]
    hb = has.bool()
    reg_loss = cfg["reg_coef"] * F.smooth_l1_loss(best[hb], gt[hb], reduction="sum")
    num_reg = hb.sum().item()
    cls_term = cls_loss / (num_cls + 1e-10)
    reg_term = reg_loss / (num_reg + 1e-10)
    return cls_term + reg_term, cls_term, reg_term
