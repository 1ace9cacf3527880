# Needs pyarrow (pip install pyarrow). """per_scenario.py DATA A.jsonl B.jsonl: per-scenario minFDE6 of A and B (focal track, last step), worst A-B first."""
import json, math, sys, os, glob
import pyarrow.parquet as pq
data, a, b = sys.argv[1:4]
def load(p):
    return {json.loads(l)["scenario_id"]: json.loads(l) for l in open(p)}
A, B = load(a), load(b)
rows = []
for d in sorted(os.listdir(data)):
    f = glob.glob(os.path.join(data, d, "scenario_*.parquet"))[0]
    t = pq.read_table(f).to_pydict()
    sid = t["scenario_id"][0]; focal = t["focal_track_id"][0]
    pts = [(ts, x, y) for tid, ts, x, y in zip(t["track_id"], t["timestep"], t["position_x"], t["position_y"]) if tid == focal]
    pts.sort(); last = pts[-1]
    def fde(P):
        return min(math.dist(tr[-1], (last[1], last[2])) for tr in P[sid]["trajectories"])
    if sid in A and sid in B:
        rows.append((fde(A) - fde(B), sid, fde(A), fde(B), math.dist(pts[19][1:], pts[-1][1:]) / 3.0))
rows.sort(reverse=True)
print("worse_by sid modelFDE6 refFDE6 mean_future_speed")
for r in rows[:12]: print(f"{r[0]:.2f} {r[1]} {r[2]:.2f} {r[3]:.2f} {r[4]:.1f}")
print("scenarios", len(rows), "model worse in", sum(r[0] > 0 for r in rows))
