"""Benchmark (on demand): start-up with every FMU up to date, the way a user starts.

    python bench/startup.py [--repeat 3] [--compare DIR]

- the floor: ``python -c "import numpy, fmpy"``, what any FMI tool in Python pays, and the same
  with one OpenBLAS thread (``OPENBLAS_NUM_THREADS=1``, which `cosim` sets unless the user sets it:
  starting the BLAS thread pool is some 0.1 s CPU of the floor that `cosim` does not pay), the
  like-for-like floor;
- `cosim run` of the full-vehicle SSP (10 FMUs + evaluation, every component an FMU file) for
  one step: process start, reading the archive, resolving, instantiation and initialization,
  the step, the results and metadata written; its ratio to the floor (issue 29: at most 1.5);
- `cosim export` of every registered model when all are up to date;
- declaring EvaluationVehicle (building its sympy model) in a fresh process, which the
  cache above avoids on a warm start.

``--compare DIR`` adds the one-step run of another checkout of the repository (``python -m
orchestrator.cli`` with DIR first on the path), measured in the same rounds: before and after a
change in one run.  The first round warms the caches (and may build); the best of ``--repeat``
warm rounds is printed, wall and CPU (children's user + system time).  The children run without
PYTHONDONTWRITEBYTECODE: an installed package has its bytecode, and compiling every module anew
in each process (0.3 s here) is not what a user waits for."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed(cmd, env=None, cwd=None):
    before = os.times()
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env, cwd=cwd)
    wall = time.perf_counter() - t0
    after = os.times()
    return wall, (after.children_user - before.children_user) + (after.children_system - before.children_system)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--compare", type=Path, help="another checkout: its one-step run in the same rounds")
    args = ap.parse_args()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    cosim = Path(sys.executable).with_name("cosim")
    cosim = str(cosim) if cosim.exists() else "cosim"
    with tempfile.TemporaryDirectory() as tmp:
        from cosim.systems.ssp import write_ssp
        from fmus.vehicles import layout
        from orchestrator.systems import vehicle_system

        ssp = write_ssp(vehicle_system(layout.full_vehicle("QuarterCar"), road={"iso.class": 3, "speed": 20.0}),
                        Path(tmp) / "vehicle.ssp")
        one_step = ["run", str(ssp), "--stop-time", "0.001", "-o", str(Path(tmp) / "run.parquet")]
        floor = 'python -c "import numpy, fmpy"'
        floor_1 = f"{floor}, OPENBLAS_NUM_THREADS=1"
        run = "cosim run vehicle.ssp, one step"
        cases = {floor: ([sys.executable, "-c", "import numpy, fmpy"], None),
                 floor_1: ([sys.executable, "-c", "import numpy, fmpy"], None),
                 run: ([cosim, *one_step], None)}
        one_thread = dict(env, OPENBLAS_NUM_THREADS="1")
        if args.compare:  # python -m puts the working folder first on the path: the other checkout runs
            cases[f"{run}, {args.compare}"] = ([sys.executable, "-m", "orchestrator.cli", *one_step],
                                               args.compare.resolve())
        cases["cosim export (all up to date)"] = ([cosim, "export"], None)
        cases["declare EvaluationVehicle (fresh process)"] = ([sys.executable, "-c", "import fmus.evaluation_vehicle"],
                                                              None)
        envs = {label: one_thread if label == floor_1 else env for label in cases}
        for label, (cmd, cwd) in cases.items():
            timed(cmd, envs[label], cwd)  # warms the caches and writes the bytecode
        times = {label: [] for label in cases}
        for _ in range(args.repeat):  # in turn, so a change in the machine's load falls on every row alike
            for label, (cmd, cwd) in cases.items():
                times[label].append(timed(cmd, envs[label], cwd))
        best = {label: min(t, key=lambda r: r[1]) for label, t in times.items()}  # best CPU
        print("| start-up | wall [s] | CPU [s] | CPU / floor |")
        print("|---|---|---|---|")
        for label, (wall, cpu) in best.items():
            print(f"| {label} | {wall:.2f} | {cpu:.2f} | {cpu / best[floor][1]:.2f} |")
        print(f"one-step `cosim run` / floor, CPU: {best[run][1] / best[floor][1]:.2f} (target at most 1.5), "
              f"/ the floor with one BLAS thread: {best[run][1] / best[floor_1][1]:.2f}; "
              f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
