"""PyTorch twin of crates/jalmtp-model (docs/SPEC.md), written functionally over a dict of tensors
named exactly like burn-store's safetensors keys (module paths), for parity checks.

Weight mapping burn -> PyTorch (explicit, the only one needed):
- Linear: burn stores `weight` as [in, out]; PyTorch's `nn.Linear.weight` is [out, in]:
  `F.linear(x, W_burn.T, b)`.
- GRU cell: burn's `GruCell` packs gates (r, z, n) as `input: Linear(in, 3d)` and
  `hidden: Linear(d, 3d)`; PyTorch's packing is `weight_ih = input.weight.T` ([3d, in]),
  `weight_hh = hidden.weight.T`, `bias_ih = input.bias`, `bias_hh = hidden.bias`, so
  `torch.gru_cell` (PyTorch's own GRU, reset after the hidden transform) runs it unchanged.
- Conv1d: identical layout [out, in, k] in both.
- `rla.mode_embedding`: [K, d] in both.
Not part of the build or CI.
"""

import math

import torch
import torch.nn.functional as F

MASKED = -1e9


def lin(P, pre, x):
    return F.linear(x, P[pre + ".weight"].t(), P.get(pre + ".bias"))


def mlp(P, pre, x):
    return lin(P, pre + ".l2", F.relu(lin(P, pre + ".l1", x)))


def conv_same(P, pre, x, dil=1):
    """x [R, L, C] -> [R, L, C'], kernel 3, zero padding = dilation."""
    y = F.conv1d(x.transpose(1, 2), P[pre + ".conv.weight"], P[pre + ".conv.bias"],
                 padding=dil, dilation=dil)
    return y.transpose(1, 2)


def gru(P, pre, x, h):
    return torch.gru_cell(x, h, P[pre + ".input.weight"].t(), P[pre + ".hidden.weight"].t(),
                          P[pre + ".input.bias"], P[pre + ".hidden.bias"])


def stacked_gru(P, pre, x, hs):
    out = []
    for i, h in enumerate(hs):
        h = gru(P, f"{pre}.layers.{i}", x, h)
        out.append(h)
        x = h
    return out


def with_disp(p):
    d = torch.zeros_like(p)
    d[:, 1:] = p[:, 1:] - p[:, :-1]
    return torch.cat([p, d], 2)


def attention(q, k, v, valid=None):
    d = q.shape[-1]
    s = torch.einsum("rd,rwd->rw", q, k) / math.sqrt(d)
    if valid is not None:
        s = s.masked_fill(~valid, MASKED)
    p = torch.softmax(s, 1)
    return torch.einsum("rw,rwd->rd", p, v)


def unit_or_x(v):
    n = v.square().sum(-1, keepdim=True).sqrt()
    ok = (n > 1e-6).float()
    u = v / n.clamp_min(1e-6)
    x = torch.zeros_like(u)
    x[..., 0] = 1.0
    return u * ok + x * (1 - ok)


def lane_encoder(P, lanes):
    b, n, h, _ = lanes.shape
    x = with_disp(lanes.reshape(b * n, h, 2))
    s = sum(conv_same(P, f"lane_encoder.cnn.branches.{i}", x, dil)
            for i, dil in enumerate([1, 2, 4]))
    y = conv_same(P, "lane_encoder.cnn.out", F.relu(s), 1)
    return y.reshape(b, n, h, -1)


def social_encoder(P, agents, mask):
    b, m, t, _ = agents.shape
    p = agents.reshape(b * m, t, 2)
    mk = mask.reshape(b * m, t, 1)
    disp = torch.zeros_like(p)
    disp[:, 1:] = (p[:, 1:] - p[:, :-1]) * mk[:, 1:] * mk[:, :-1]
    x = F.relu(conv_same(P, "social_encoder.conv", torch.cat([p * mk, disp], 2)))
    d = x.shape[2]
    h = torch.zeros(b * m, d)
    for s in range(t):
        hn = gru(P, "social_encoder.gru", x[:, s], h)
        h = h + mk[:, s] * (hn - h)
    return h.reshape(b, m, d)


def s2l(P, lanes, agents, rel_mask, rel_off):
    """Literal eq. 3 (concatenation form, phi_agg applied per pair, then summed)."""
    b, n, h, d = lanes.shape
    m = agents.shape[1]
    off = mlp(P, "s2l.offset_mlp", rel_off)  # [b, n, h, m, d]
    cat = torch.cat([lanes.unsqueeze(3).expand(b, n, h, m, d), off,
                     agents.reshape(b, 1, 1, m, d).expand(b, n, h, m, d)], 4)
    w1 = torch.cat([P["s2l.agg_lane.weight"], P["s2l.agg_offset.weight"],
                    P["s2l.agg_agent.weight"]], 0)  # [3d, d] burn layout
    g = F.relu(F.linear(cat, w1.t(), P["s2l.agg_lane.bias"]))
    msg = lin(P, "s2l.agg_out", g)
    agg = (msg * rel_mask.unsqueeze(4)).sum(3)
    u = lanes + agg
    v = mlp(P, "s2l.res", u).reshape(b * n, h, d)
    return u + conv_same(P, "s2l.conv", v).reshape(b, n, h, d)


def motion_encoder(P, history):
    return F.relu(conv_same(P, "motion_encoder.conv", with_disp(history)))


class Rla:
    def __init__(self, P, cfg, lanes, lane_feats):
        self.P, self.cfg = P, cfg
        b, n, h, _ = lanes.shape
        d = lane_feats.shape[3]
        self.b, self.n, self.h, self.d = b, n, h, d
        self.variant = cfg["lane_attention"]
        self.w = h if self.variant == "overall" else min(cfg["window_max"], h)
        self.pos = lanes.reshape(b * n, h, 2)
        if h > 1:
            diff = self.pos[:, 1:] - self.pos[:, :-1]
            seg = torch.cat([diff, diff[:, -1:]], 1)
        else:
            seg = torch.zeros(b * n, 1, 2)
        self.dir = unit_or_x(seg.reshape(b * n * h, 2))
        self.window = self.variant in ("rla", "overall", "window_no_r")
        self.with_r = self.variant in ("rla", "overall")
        self.e_lane = (lin(P, "rla.attention.e_lane", lane_feats.reshape(b * n * h, d))
                       if self.window else None)
        self.vector = None
        if self.variant in ("pooled", "recurrent_vector"):
            f = lane_feats.reshape(b * n, h, d)
            if self.variant == "recurrent_vector":
                s = torch.zeros(b * n, d)
                for i in range(h):
                    s = gru(P, "rla.lane_vector.gru", f[:, i], s)
                v = s
            else:
                v = f.max(1).values
            self.vector = lin(P, "rla.lane_vector.proj", v)

    def rows(self, reps):
        bn = self.b * self.n
        base = (torch.arange(bn).repeat_interleave(reps) * self.h).reshape(-1, 1)
        pos = self.pos.repeat_interleave(reps, 0)
        vec = None if self.vector is None else self.vector.repeat_interleave(reps, 0)
        return pos, base, vec

    def context(self, rows, h_top, a_prev, disp, b_t):
        pos, base, vec = rows
        if vec is not None:
            return vec
        if not self.window:
            return None
        P, w, r = self.P, self.w, a_prev.shape[0]
        a_det = a_prev.detach()
        if self.variant == "overall":
            idx = torch.arange(w).reshape(1, w).expand(r, w)
            valid = None
        else:
            an = ((pos - a_det[:, None]) ** 2).sum(2).argmin(1, keepdim=True)
            bn = ((pos - b_t.detach()[:, None]) ** 2).sum(2).argmin(1, keepdim=True)
            end = torch.minimum(torch.maximum(bn, an), an + w - 1)
            offs = torch.arange(w).reshape(1, w)
            idx = (an + offs).clamp_max(self.h - 1)
            valid = offs <= (end - an)
        flat = (idx + base).reshape(-1)
        pre = self.e_lane[flat].reshape(r, w, self.d)
        if self.with_r:
            node = self.pos.reshape(-1, 2)[flat].reshape(r, w, 2)
            dr = self.dir[flat].reshape(r, w, 2)
            dist = (node - a_det[:, None]).square().sum(2, keepdim=True).sqrt()
            u = unit_or_x(disp.detach())[:, None]
            cos = u[..., :1] * dr[..., :1] + u[..., 1:] * dr[..., 1:]
            sin = u[..., :1] * dr[..., 1:] - u[..., 1:] * dr[..., :1]
            feats = torch.cat([dist, cos, sin], 2)
            pre = pre + lin(P, "rla.attention.e_rel", mlp(P, "rla.attention.rel", feats))
        e = lin(P, "rla.attention.e_out", F.relu(pre))
        return attention(lin(P, "rla.attention.wq", h_top), lin(P, "rla.attention.wk", e),
                         lin(P, "rla.attention.wv", e), valid)

    def step(self, rows, h, wp, a_prev, disp, emb):
        P = self.P
        wp = stacked_gru(P, "rla.wp_gru", emb, wp)
        b_t = a_prev + mlp(P, "rla.wp_head", wp[-1])
        alpha = self.context(rows, h[-1], a_prev, disp, b_t)
        h = list(h)
        if alpha is not None:
            h[-1] = h[-1] + alpha
        h = stacked_gru(P, "rla.gru", emb, h)
        return h, wp, b_t

    def encode(self, history, motion):
        b, tp, _ = history.shape
        n, d = self.n, self.d
        rows = self.rows(1)
        hist = history.repeat_interleave(n, 0)
        mot = motion.repeat_interleave(n, 0)
        h = [torch.zeros(b * n, d) for _ in range(2)]
        wp = [torch.zeros(b * n, d) for _ in range(2)]
        wps = []
        for s in range(tp - 1):
            a = hist[:, s]
            disp = torch.zeros(b * n, 2) if s == 0 else a - hist[:, s - 1]
            h, wp, b_t = self.step(rows, h, wp, a, disp, mot[:, s])
            wps.append(b_t)
        return h, wp, torch.stack(wps, 1).reshape(b, n, tp - 1, 2)

    def decode(self, h, wp, history, fut_len):
        P = self.P
        b, tp, _ = history.shape
        n, k, d = self.n, self.cfg["modes"], self.d
        rows = self.rows(k)
        h = [x.repeat_interleave(k, 0) for x in h]
        h[-1] = h[-1] + P["rla.mode_embedding"].repeat(b * n, 1)
        wp = [x.repeat_interleave(k, 0) for x in wp]
        a = history[:, tp - 1].repeat_interleave(n * k, 0)
        disp = a - history[:, tp - 2].repeat_interleave(n * k, 0)
        traj, wps = [], []
        for _ in range(fut_len):
            emb = F.relu(lin(P, "rla.dec_embed", torch.cat([a, disp], 1)))
            h, wp, b_t = self.step(rows, h, wp, a, disp, emb)
            a_next = a + mlp(P, "rla.traj_head", h[-1])
            disp = a_next - a
            a = a_next
            traj.append(a)
            wps.append(b_t)
        sh = (b, n, k, fut_len, 2)
        return (torch.stack(traj, 1).reshape(sh), torch.stack(wps, 1).reshape(sh),
                h[-1].reshape(b, n, k, d))


def forward(P, cfg, x):
    """x: dict of input tensors (same names as the Rust `Inputs`). Returns a dict of outputs
    plus intermediate module outputs for per-module parity."""
    out = {}
    lanes = x["lanes"]
    b, n, h, _ = lanes.shape
    d, k = cfg["hidden"], cfg["modes"]
    lf = lane_encoder(P, lanes)
    out["lane_encoder"] = lf
    agents = None
    if cfg["social"] != "none":
        agents = social_encoder(P, x["agents"], x["agents_mask"])
        out["social_encoder"] = agents
    if cfg["social"] == "s2l":
        lf = s2l(P, lf, agents, x["relation_mask"], x["relation_offset"])
        out["s2l"] = lf
    motion = motion_encoder(P, x["history"])
    out["motion_encoder"] = motion
    rla = Rla(P, cfg, lanes, lf)
    hs, wp, enc_wp = rla.encode(x["history"], motion)
    if cfg["social"] == "gat":
        valid = x["agents_mask"].max(2).values
        any_ = valid.max(1, keepdim=True).values
        q = lin(P, "gat.wq", motion[:, -1])
        ctx = attention(q, lin(P, "gat.wk", agents), lin(P, "gat.wv", agents), valid > 0.5)
        ctx = lin(P, "gat.wo", ctx) * any_
        hs = list(hs)
        hs[-1] = hs[-1] + ctx.repeat_interleave(n, 0)
    h_enc = hs[-1].reshape(b, n, d)
    out["encoder_hidden"] = h_enc
    traj, dec_wp, h_dec = rla.decode(hs, wp, x["history"], cfg["fut_len"])
    invalid = x["lanes_mask"] < 0.5
    if cfg["selectors"]:
        lane_logits = mlp(P, "lane_selector.mlp", h_enc).reshape(b, n)
        tin = torch.cat([h_dec, traj.reshape(b, n, k, -1)], 3)
        traj_logits = mlp(P, "traj_selector.mlp", tin).reshape(b, n, k)
    else:
        lane_logits = torch.zeros(b, n)
        traj_logits = torch.zeros(b, n, k)
    out.update(trajectories=traj, waypoints=dec_wp, encoder_waypoints=enc_wp,
               lane_logits=lane_logits.masked_fill(invalid, MASKED), traj_logits=traj_logits)
    return out


def top_k_probs(out, k):
    b, n = out["lane_logits"].shape
    s = torch.softmax(out["lane_logits"], 1)[:, :, None] * torch.softmax(out["traj_logits"], 2)
    top = s.reshape(b, -1).topk(k, 1).values
    return top / top.sum(1, keepdim=True).clamp_min(1e-12)


def loss(out, x, cfg):
    traj = out["trajectories"]
    b, n, k, tf, _ = traj.shape
    tp = x["history"].shape[1]
    fut, fm = x["future"], x["future_mask"]
    has = (fm.sum(1) > 0).float()
    weight = has / has.sum()
    g = fut.reshape(b, 1, tf, 1, 2)
    l = x["lanes"].reshape(b, n, 1, -1, 2)
    dist = (g - l).square().sum(4).min(3).values.sqrt()
    t = torch.arange(1, tf + 1, dtype=torch.float32)
    w = (fm * t).reshape(b, 1, tf)
    d1 = (dist * w).sum(2) / w.sum(2).clamp_min(1e-6)
    d1 = d1.masked_fill(x["lanes_mask"] < 0.5, 1e9)
    best = d1.argmin(1)
    ar = torch.arange(b)
    pred = traj[ar, best]
    diff = pred - fut[:, None]
    fmd = fm.sum(1).clamp_min(1.0)[:, None]
    ade_l1 = (diff.abs().sum(3) * fm[:, None]).sum(2) / fmd
    reg = ade_l1.min(1).values
    if cfg["selectors"]:
        y_lane = torch.softmax(-d1, 1)
        lane_cls = -(y_lane * torch.log_softmax(out["lane_logits"], 1)).sum(1)
        d2 = (diff.detach().square().sum(3).sqrt() * fm[:, None]).sum(2) / fmd
        y_traj = torch.softmax(-d2, 1)
        traj_cls = -(y_traj * torch.log_softmax(out["traj_logits"][ar, best], 1)).sum(1)
    else:
        lane_cls = traj_cls = torch.zeros(b)
    la = cfg["waypoint_lookahead"]
    total = tp + tf
    c = torch.cat([x["history"], fut], 1)
    cm = torch.cat([x["history_mask"], fm], 1)
    num = torch.zeros(b)
    den = torch.zeros(b)
    n_e = min(tp - 1, max(total - la, 0))
    if n_e > 0:
        wp = out["encoder_waypoints"][ar, best][:, :n_e]
        m = cm[:, la:la + n_e]
        e = (wp - c[:, la:la + n_e]).abs().sum(2)
        num = num + (e * m).sum(1)
        den = den + m.sum(1)
    n_d = min(tf, max(tf + 1 - la, 0))
    if n_d > 0:
        wp = out["waypoints"][ar, best][:, :, :n_d]
        tgt = c[:, tp - 1 + la:tp - 1 + la + n_d][:, None]
        m = cm[:, tp - 1 + la:tp - 1 + la + n_d][:, None]
        e = (wp - tgt).abs().sum(3)
        num = num + (e * m).sum((1, 2))
        den = den + m.sum((1, 2)) * k
    wpl = num / den.clamp_min(1.0)
    per = (reg + cfg["lambda_lane"] * lane_cls + cfg["lambda_traj"] * traj_cls
           + cfg["lambda_wp"] * wpl)
    avg = lambda v: (v * weight).sum()
    return {"total": avg(per), "reg": avg(reg), "lane_cls": avg(lane_cls),
            "traj_cls": avg(traj_cls), "waypoint": avg(wpl)}
