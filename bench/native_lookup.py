"""Benchmark (on demand): finding the engine's native library (compiled loop, fault guard) in a
fresh process, as every `cosim run` does, here against another checkout in alternating rounds.

    python bench/native_lookup.py DIR [--rounds 20]

Each round runs ``native.library_path`` once in a new process of each checkout (with fmpy and the
settings already imported, so only the lookup is timed) and prints the best and median wall and
CPU times (getrusage of the process and its children: a compiler asked ``--version`` is a child).
The first round of each builds what is missing and is not counted."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

CODE = ("import resource as R, time; from cosim.simulation import native, workspace; import fmpy.fmi2, fmpy.fmi3; "
        "ws = workspace.default(); ws.settings; "
        "cpu = lambda: sum(getattr(R.getrusage(w), f) for w in (R.RUSAGE_SELF, R.RUSAGE_CHILDREN) "
        "for f in ('ru_utime', 'ru_stime')); "
        "t, c = time.perf_counter(), cpu(); native.library_path(ws); print(time.perf_counter() - t, cpu() - c)")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(allow_abbrev=False)
    ap.add_argument("other", type=Path, help="another checkout of the repository")
    ap.add_argument("--rounds", type=int, default=20)
    args = ap.parse_args(argv)
    trees = [Path(__file__).resolve().parents[1], args.other.resolve()]
    times: dict[Path, list] = {t: [] for t in trees}
    for r in range(args.rounds + 1):
        for tree in trees:
            out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, check=True, cwd=tree,
                                 env=dict(os.environ, PYTHONPATH=str(tree))).stdout.split()
            if r:
                times[tree].append(tuple(map(float, out)))
    print("| checkout | wall best [ms] | wall median [ms] | CPU best [ms] | CPU median [ms] |\n|---|---|---|---|---|")
    for tree, rows in times.items():
        wall, cpu = sorted(w for w, _ in rows), sorted(c for _, c in rows)
        print(f"| {tree} | {wall[0] * 1e3:.2f} | {wall[len(wall) // 2] * 1e3:.2f} | {cpu[0] * 1e3:.2f} | "
              f"{cpu[len(cpu) // 2] * 1e3:.2f} |")
    print(f"{args.rounds} rounds; load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
