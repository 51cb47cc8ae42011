"""Benchmark (on demand): start-up with every FMU up to date, the way a user starts.

    python bench/startup.py [--repeat 3]

- `cosim export` of every registered model when all are up to date;
- `cosim run` of a full-vehicle system file (10 FMUs + evaluation) for one step: process
  start, resolving (the FMUs found by the key of their sources, no model declared),
  instantiation and initialization, the first step, the results written;
- declaring EvaluationVehicle (building its sympy model) in a fresh process, which the
  cache above avoids on a warm start.

The first round warms the cache (and may build); the best of ``--repeat`` warm rounds is
printed, wall and CPU (children's user + system time)."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed(cmd, cwd=None):
    before = os.times()
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, cwd=cwd)
    wall = time.perf_counter() - t0
    after = os.times()
    return wall, (after.children_user - before.children_user) + (after.children_system - before.children_system)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    cosim = Path(sys.executable).with_name("cosim")
    cosim = str(cosim) if cosim.exists() else "cosim"
    with tempfile.TemporaryDirectory() as tmp:
        from cosim.systems.toml_file import write_toml
        from fmus.vehicles import layout
        from orchestrator.systems import vehicle_system

        toml = write_toml(vehicle_system(layout.full_vehicle("QuarterCar"), road={"iso.class": 3, "speed": 20.0}),
                          Path(tmp) / "vehicle.toml")
        cases = {
            "cosim export (all up to date)": [cosim, "export"],
            "cosim run vehicle.toml, one step": [cosim, "run", str(toml), "--stop-time", "0.001", "-o",
                                                 str(Path(tmp) / "run.parquet")],
            "declare EvaluationVehicle (fresh process)": [sys.executable, "-c", "import fmus.evaluation_vehicle"],
        }
        print("| start-up | wall [s] | CPU [s] |")
        print("|---|---|---|")
        for label, cmd in cases.items():
            timed(cmd)  # warms the cache
            best = min((timed(cmd) for _ in range(args.repeat)), key=lambda r: r[0])
            print(f"| {label} | {best[0]:.2f} | {best[1]:.2f} |")


if __name__ == "__main__":
    main()
