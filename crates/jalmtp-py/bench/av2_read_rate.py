"""Scenarios/s of the official `av2` package reading the same files (no features): the
baseline of BENCHMARKS.md, "Python bindings". Run it in a throwaway venv with `pip install av2`.

python crates/jalmtp-py/bench/av2_read_rate.py ../shared/data/av2-real-dev [REPEAT]
"""

import sys
import time
from pathlib import Path

from av2.datasets.motion_forecasting.scenario_serialization import (
    load_argoverse_scenario_parquet,
)
from av2.map.map_api import ArgoverseStaticMap


def main():
    root = Path(sys.argv[1])
    repeat = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    pairs = []
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        pairs.append((next(d.glob("scenario_*.parquet")), next(d.glob("log_map_archive_*.json"))))

    def read_all():
        for scenario, log_map in pairs:
            load_argoverse_scenario_parquet(scenario)
            ArgoverseStaticMap.from_json(log_map)

    read_all()  # warm the page cache and the imports
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        read_all()
        times.append(time.perf_counter() - t)
    t = min(times)
    n = len(pairs)
    print(f"| av2 read (scenario parquet + log map JSON), 1 thread | {t * 1e6 / n:.0f} us | "
          f"{n / t:.1f} scenarios/s |")


if __name__ == "__main__":
    main()
