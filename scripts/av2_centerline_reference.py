#!/usr/bin/env python3
"""Reference centerlines for jalmtp's AV2 map reader, computed independently with numpy.

Re-implements av2-api's `interp_arc` and `compute_midpoint_line` (src/av2/geometry/
interpolate.py, NUM_CENTERLINE_INTERP_PTS = 10) from their documented behaviour and writes the
centerlines of a few real lanes to a JSON fixture that the Rust test compares against (CI has
no numpy, so the numbers are committed).

Usage (from /work/shared/data, paths relative to it):
    python3 scripts/av2_centerline_reference.py MAP_JSON ... > \
    crates/jalmtp-data/tests/fixtures/av2_centerline_reference.json
"""

import json
import sys

import numpy as np

NUM_CENTERLINE_INTERP_PTS = 10


def interp_arc(t, points):
    n = points.shape[0]
    eq = np.linspace(0, 1, t)
    chord = np.linalg.norm(np.diff(points, axis=0), axis=1)
    chord = chord / np.sum(chord)
    cum = np.zeros(len(chord) + 1)
    cum[1:] = np.cumsum(chord)
    bins = np.digitize(eq, bins=cum).astype(int)
    bins[np.where((bins <= 0) | (eq <= 0))] = 1
    bins[np.where((bins >= n) | (eq >= 1))] = n - 1
    s = (eq - cum[bins - 1]) / chord[bins - 1]
    return points[bins - 1, :] + (points[bins, :] - points[bins - 1, :]) * s.reshape(-1, 1)


def midpoint_line(left, right):
    if len(left) == 1:
        return ((left + right) / 2.0)[:, :2]
    if len(right) == 1:
        return ((right + left) / 2.0)[:, :2]
    return ((interp_arc(NUM_CENTERLINE_INTERP_PTS, left)
             + interp_arc(NUM_CENTERLINE_INTERP_PTS, right)) / 2.0)[:, :2]


def xyz(b):
    return np.array([[p["x"], p["y"], p["z"]] for p in b], dtype=float)


def main(paths):
    out = []
    for path in paths:
        lanes = json.load(open(path))["lane_segments"]
        # A deterministic, varied pick: the lanes with the most boundary vertices, plus the
        # first and last ids.
        ids = sorted(lanes, key=int)
        by_size = sorted(ids, key=lambda i: -(len(lanes[i]["left_lane_boundary"])
                                              + len(lanes[i]["right_lane_boundary"])))
        pick = sorted(set(by_size[:3] + [ids[0], ids[-1]]), key=int)
        for i in pick:
            l = lanes[i]
            c = midpoint_line(xyz(l["left_lane_boundary"]), xyz(l["right_lane_boundary"]))
            out.append({"file": path, "lane_id": int(i),
                        "centerline": c.tolist()})
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main(sys.argv[1:])
