# Needs pyarrow (pip install pyarrow).
"""ece_floor.py PRED.jsonl DATA: the top-1 ECE (10 bins, as `jalmtp eval`) of a predictions file
at other temperatures (the probabilities raised to a power and renormalised, which is what a
score temperature does), and the ECE a perfectly calibrated model with the same top-1
probabilities would show on this many scenarios (500 draws of the outcomes): the sampling
floor below which a measured ECE means nothing."""
import glob, json, math, os, random, sys

import pyarrow.parquet as pq

pred, data = sys.argv[1:3]
P = {json.loads(l)["scenario_id"]: json.loads(l) for l in open(pred)}
rows = []
for d in sorted(os.listdir(data)):
    files = glob.glob(os.path.join(data, d, "scenario_*.parquet"))
    if not files:
        continue
    cols = ["scenario_id", "focal_track_id", "track_id", "timestep", "position_x", "position_y"]
    t = pq.read_table(files[0], columns=cols).to_pydict()
    sid, focal = t["scenario_id"][0], t["focal_track_id"][0]
    pts = sorted((ts, x, y) for tid, ts, x, y in
                 zip(t["track_id"], t["timestep"], t["position_x"], t["position_y"]) if tid == focal)
    if sid not in P:
        continue
    end = pts[-1][1:]
    fde = [math.dist(tr[-1], end) for tr in P[sid]["trajectories"]]
    best = min(range(len(fde)), key=lambda i: (fde[i], i))  # ties to the higher-ranked
    rows.append((P[sid]["probabilities"], best))


def ece(samples):
    bins = [[0, 0.0, 0.0] for _ in range(10)]
    for p1, hit in samples:
        b = bins[min(int(p1 * 10), 9)]
        b[0] += 1; b[1] += p1; b[2] += hit
    return sum(c / len(samples) * abs(sp / c - sh / c) for c, sp, sh in bins if c)


def temper(probs, power):
    w = [max(p, 1e-30) ** power for p in probs]
    return [x / sum(w) for x in w]


for power in [0.6, 0.8, 0.9, 1.0, 1.1, 1.25, 1.5]:
    s, nll = [], 0.0
    for probs, best in rows:
        q = temper(probs, power)
        top = max(range(len(q)), key=lambda i: q[i])
        s.append((q[top], 1.0 if top == best else 0.0))
        nll -= math.log(max(q[best], 1e-12))
    print(f"probabilities^{power}: top-1 ECE {ece(s):.3f}, NLL of the best {nll / len(rows):.3f}")
random.seed(0)
p1s = [max(p) for p, _ in rows]
draws = sorted(ece([(p, 1.0 if random.random() < p else 0.0) for p in p1s]) for _ in range(500))
print(f"perfectly calibrated, {len(rows)} scenarios: ECE median {draws[250]:.3f}, "
      f"90th percentile {draws[450]:.3f}")
