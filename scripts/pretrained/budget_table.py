#!/usr/bin/env python3
"""The pre-training budget table and curves from budget_curve.sh's scores.

    python3 scripts/pretrained/budget_table.py OUT_DIR

Prints the Markdown table of BENCHMARKS.md "Pretrained weights: the pre-training budget" and
writes OUT_DIR/budget_steps.csv and OUT_DIR/budget_scenes.csv, the tables `jalmtp plot
--sweep` draws (av2-real-dev after the recipe's fine-tuning, one line per seed). A point whose
run has not finished is left out.
"""
import csv
import math
import os
import sys

out = sys.argv[1] if len(sys.argv) > 1 else "budget-curve"
scores = os.path.join(out, "scores")


def load(name):
    """{test set: {metric: value}} of one scored run, or None before it is scored."""
    path = os.path.join(scores, f"{name}.txt")
    if not os.path.exists(path):
        return None
    sets = {}
    for line in open(path):
        q = line.split()
        if len(q) > 3:
            sets[q[0]] = {q[i]: float(q[i + 1]) for i in range(1, len(q) - 1, 2)}
    return sets or None


# (label, run, seed, steps, scenes); scenes 0 marks the both-presets point (not on a curve).
POINTS = [
    ("400 steps, 3,000 scenes", "s2-400", 2, 400, 3000),
    ("1,200 steps, 3,000 scenes", "s2-1200", 2, 1200, 3000),
    ("3,600 steps, 3,000 scenes", "s2-3600", 2, 3600, 3000),
    ("10,000 steps, 3,000 scenes", "s2-10000", 2, 10000, 3000),
    ("1,200 steps, 10,000 scenes", "s2-1200-10k", 2, 1200, 10000),
    ("1,200 steps, 30,000 scenes", "s2-1200-30k", 2, 1200, 30000),
    ("1,200 steps, 3,000 default + 3,000 av2-preset scenes", "s2-1200-both", 2, 1200, 0),
    ("seed 1: 400 steps", "s1-400", 1, 400, 3000),
    ("seed 1: 1,200 steps", "s1-1200", 1, 1200, 3000),
    ("seed 1: 3,600 steps", "s1-3600", 1, 3600, 3000),
    ("seed 1: 10,000 steps", "s1-10000", 1, 10000, 3000),
    # The shipped weights: rebuild.sh's fresh 3,600-step run (the s2-3600 point above resumed
    # the 1,200-step run, which validated at step 1,200 too, so it chose among other checkpoints).
    ("shipped: 3,600 steps, one fresh run (rebuild.sh)", "shipped-3600", 2, 3600, -1),
]
# The baselines on the same test sets (no training): scores/base-NAME.txt.
BASELINES = [("constant velocity (cv)", "base-cv"), ("lane-following cv (lane-cv)", "base-lane-cv")]
METRICS = [("minFDE6", "minFDE6"), ("MR6", "MR6"), ("minFDE1", "minFDE1"),
           ("brier-minFDE6", "brier6"), ("top-1 ECE", "ece")]

print("| pre-training (seed 2 unless said) | then | dev minFDE6 | dev MR6 | dev minFDE1 "
      "| dev brier-minFDE6 | dev ECE | sim minFDE6 | sim minFDE1 |")
print("| --- | --- | --: | --: | --: | --: | --: | --: | --: |")
ROWS = [(label, run, (("", "simulator only"), ("-ft", "+ recipe"))) for label, run, *_ in POINTS]
ROWS += [(label, run, (("", "-"),)) for label, run in BASELINES]
for label, run, variants in ROWS:
    for suffix, then in variants:
        d = load(run + suffix)
        if not d or "A" not in d or "S" not in d:
            continue
        a, s = d["A"], d["S"]
        # nan: eval reported no calibration.
        ece = "-" if math.isnan(a["ece"]) else f"{a['ece']:.3f}"
        print(f"| {label} | {then} | {a['minFDE6']:.3f} | {a['MR6']:.3f} | {a['minFDE1']:.3f} "
              f"| {a['brier6']:.3f} | {ece} | {s['minFDE6']:.3f} | {s['minFDE1']:.3f} |")


def write_curve(path, x_name, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["series", x_name] + [m for m, _ in METRICS])
        for series, x, a in rows:
            w.writerow([series, x] + [f"{a[k]:.4f}" for _, k in METRICS])
    print(f"wrote {path} ({len(rows)} points)", file=sys.stderr)


def dev(run):
    d = load(run + "-ft")
    return d["A"] if d and "A" in d else None


steps = [(f"seed {seed}, 3,000 scenes", st, dev(run))
         for _, run, seed, st, sc in POINTS if sc == 3000]
write_curve(os.path.join(out, "budget_steps.csv"), "pre-training steps",
            [r for r in steps if r[2]])
scenes = [(f"seed {seed}, 1,200 steps", sc, dev(run))
          for _, run, seed, st, sc in POINTS if st == 1200 and sc > 0]
write_curve(os.path.join(out, "budget_scenes.csv"), "simulated scenes",
            [r for r in scenes if r[2]])
