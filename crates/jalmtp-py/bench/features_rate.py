"""Scenarios/s of `jalmtp.features` over a dataset (BENCHMARKS.md, "Python bindings").

python crates/jalmtp-py/bench/features_rate.py ../shared/data/av2-real-dev [LOOPS] [REPEAT]

Each pass computes the features of the whole dataset LOOPS times (read + lane graph +
proposals + features + stacking, then numpy arrays); the best of REPEAT passes is reported,
once as one call per pass over the dataset (batched, rayon inside) and once as one call per
scenario (what a torch Dataset without __getitems__ does).
"""

import os
import sys
import time

import jalmtp


def best(repeat, f):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def main():
    path = sys.argv[1]
    loops = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    repeat = int(sys.argv[3]) if len(sys.argv) > 3 else 3
    ds = jalmtp.Dataset(path)
    n = len(ds)
    jalmtp.features(ds)  # warm the page cache and the allocator

    def batched():
        for _ in range(loops):
            jalmtp.features(ds)

    def per_scenario():
        for _ in range(loops):
            for i in range(n):
                jalmtp.features(ds, indices=[i])

    print(f"{path}: {n} scenarios x {loops} loops, best of {repeat}, {os.cpu_count()} cores")
    for name, f in [("features(ds), one call per pass", batched),
                    ("features(ds, indices=[i]), one call per scenario", per_scenario)]:
        t = best(repeat, f)
        print(f"| {name} | {t * 1e6 / (n * loops):.0f} us | {n * loops / t:.0f} scenarios/s |")


if __name__ == "__main__":
    main()
