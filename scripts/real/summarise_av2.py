"""The table of scripts/real/recipe_av2.sh over seeds: mean ± sample standard deviation of
each model's `jalmtp eval --json` on av2-real-dev-11s (6 s, K = 6), then each seed's values
and the goals set for the Argoverse 2 protocol work (the recipe beats lane-cv by >= 20% on minFDE6, MR6 and
brier-minFDE6 and cv on minFDE1, in every seed).

    python3 scripts/real/summarise_av2.py OUT_DIR [RECIPE_NAME]

RECIPE_NAME is the fine-tuned runs' name without the seed (default `default-ft`)."""

import json
import re
import statistics
import sys
from pathlib import Path

COLUMNS = [("minFDE1", 1, "minFDE"), ("minFDE6", 6, "minFDE"), ("MR6", 6, "MR"),
           ("brier-minFDE6", 6, "brier-minFDE"), ("top-1 ECE", None, "ece")]


def values(report):
    horizon = max(r["horizon_steps"] for r in report["rows"])
    out = {}
    for name, k, key in COLUMNS:
        if k is None:
            out[name] = report["calibration"][key]
        else:
            (row,) = [r for r in report["rows"] if r["k"] == k and r["horizon_steps"] == horizon]
            out[name] = row[key]
    return out


def cell(xs):
    if len(xs) == 1:
        return f"{xs[0]:.3f}"
    return f"{statistics.mean(xs):.3f} ± {statistics.stdev(xs):.3f}"


def main():
    out = Path(sys.argv[1])
    recipe = sys.argv[2] if len(sys.argv) > 2 else "default-ft"
    runs = {}
    for f in sorted((out / "eval").glob("real-*.json")):
        m = re.fullmatch(r"real-(.+?)(?:-s(\d+))?\.json", f.name)
        name, seed = m.group(1), int(m.group(2)) if m.group(2) else None
        runs.setdefault(name, {})[seed] = values(json.loads(f.read_text()))
    print("| model | seeds | " + " | ".join(c for c, _, _ in COLUMNS) + " |")
    print("| --- | --: | " + " | ".join("--:" for _ in COLUMNS) + " |")
    for name, seeds in runs.items():
        cells = [cell([v[c] for v in seeds.values()]) for c, _, _ in COLUMNS]
        print(f"| {name} | {len(seeds)} | " + " | ".join(cells) + " |")
    print()
    for name, seeds in runs.items():
        if len(seeds) > 1:
            for c, _, _ in COLUMNS:
                per = " / ".join(f"{seeds[s][c]:.3f}" for s in sorted(seeds))
                print(f"{name} {c} per seed: {per}")
    if recipe in runs and "lane-cv" in runs and "cv" in runs:
        lane, cv = runs["lane-cv"][None], runs["cv"][None]
        print()
        for s, v in sorted(runs[recipe].items()):
            checks = [f"{c} {v[c] / lane[c]:.2f}x lane-cv" for c in ("minFDE6", "MR6", "brier-minFDE6")]
            ok = all(v[c] <= 0.8 * lane[c] for c in ("minFDE6", "MR6", "brier-minFDE6"))
            ok_cv = v["minFDE1"] < cv["minFDE1"]
            print(f"seed {s}: {', '.join(checks)} ({'>= 20% better' if ok else 'NOT 20% better'}); "
                  f"minFDE1 {v['minFDE1']:.3f} vs cv {cv['minFDE1']:.3f} ({'beats' if ok_cv else 'does NOT beat'} cv)")


if __name__ == "__main__":
    main()
