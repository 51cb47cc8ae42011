"""A 10,000-point sweep of 0.1 s quarter-car points: throughput, client memory, bookkeeping.

    python bench/sweep_10000.py [--points 10000] [--duration 0.1] [--workers 1 2]

The LEV quarter car on class D (systems/lev_quarter.toml), the points differ in d_bw (a grid of
one parameter). For each worker count, on a Dask LocalCluster started before the clock:
points per second (the run, after the client packed and scattered the FMUs), the client's
resident memory before and its peak during the run (sampled every 0.2 s), the client's own
bookkeeping per point (writing and counting finished points), and the overhead per point
(wall time x workers / points, minus the run loop itself, timed on the workers)."""

from __future__ import annotations

import argparse
import sys
import tempfile
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import psutil  # noqa: E402  (a dependency of dask.distributed)
from dask.distributed import Client  # noqa: E402

from orchestrator import sweep_store  # noqa: E402
from orchestrator.cluster import local_cluster  # noqa: E402
from orchestrator.sweep import run_sweep  # noqa: E402
from orchestrator.sweep_file import expand  # noqa: E402


class PeakMemory:
    def __init__(self):
        self.process = psutil.Process()
        self.start = self.peak = self.process.memory_info().rss
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)

    def _sample(self):
        while not self._stop.wait(0.2):
            self.peak = max(self.peak, self.process.memory_info().rss)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def plan(n, duration):
    return expand({"sweep": {"mode": "list", "stop_time": duration, "output_interval": 0.005,
                             "record": ["body.body.a"]},
                   "parameters": {"car.d_bw": [800.0 + 1000.0 * k / n for k in range(n)]}})


def main(points=10_000, duration=0.1):
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=points)
    ap.add_argument("--duration", type=float, default=duration, help="simulated time per point [s]")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    system = ROOT / "systems" / "lev_quarter.toml"
    points = plan(args.points, args.duration)
    print(f"{args.points} points of {args.duration:g} s (LEV quarter car, 1 ms steps, 5 ms output)")
    print("| workers | wall [s] | points/s | simulation per point [ms] | overhead per point [ms] | "
          "client bookkeeping per point [ms] | client RSS before / peak [MB] | parts |")
    print("|---|---|---|---|---|---|---|---|")
    for workers in args.workers:
        with local_cluster(workers) as cluster, Client(cluster) as client:
            with tempfile.TemporaryDirectory() as tmp:  # warm-up: each worker loads FMPy and the FMUs once
                run_sweep(system, plan(4 * workers, args.duration), tmp, client=client, progress=False)
            with tempfile.TemporaryDirectory() as tmp:
                stats = {}
                with PeakMemory() as memory:
                    table = run_sweep(system, points, tmp, client=client, progress=False, stats=stats)
                parts = len(sweep_store.parts(tmp, "points"))
        ok = int((table["status"] == "ok").sum())
        wall = stats["run_s"]
        simulation = table["simulate_s"].mean()  # the run loop alone, on the worker
        overhead = wall * workers / ok - simulation  # set-up and reset, criteria, Dask, the client
        print(f"| {workers} | {wall:.1f} | {ok / wall:.1f} | {1e3 * simulation:.2f} | {1e3 * overhead:.2f} | "
              f"{1e3 * stats['bookkeeping_s'] / stats['points']:.3f} | {memory.start / 2**20:.0f} / "
              f"{memory.peak / 2**20:.0f} | {parts} |" + ("" if ok == len(table) else f" {len(table) - ok} FAILED"))


if __name__ == "__main__":
    main()
