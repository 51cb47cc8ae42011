"""Benchmark (run on demand, not a test): what the fault guard costs on the Python loop's path.

Every FMI call the engine makes through FMPy goes through a guarded C wrapper (guard.py): a
sigsetjmp and two stores, and for a call that is not one of every step (guard.HOT) one more
argument, the function's address.  Measured in one process, guarded (the engine's native
library) against unguarded (a workspace with no C compiler, as a compiler-less worker runs),
alternating rounds (each first in every other round), best of the rounds:

- per call (CPU time, so a loaded machine's waiting is left out), on an exported QuarterCar
  (FMI 2.0): the engine's ``get_float64`` of one output, ``set_float64`` of one input and
  ``do_step`` (instance interface, FMPy's wrapper, ctypes);
- the full vehicle (four corners, body, road, evaluation) on the Python loop: Gauss-Seidel
  (``fast=False``) and the adaptive algorithm (step doubling with rollback through FMU state),
  CPU time of one run.

    python bench/fault_guard.py [--calls 20000] [--seconds 1] [--adaptive-seconds 0.2] [--rounds 3]
"""

import argparse
import tempfile
import time
from pathlib import Path

from fmpy import read_model_description

import fmus
from cosim import export, simulate
from cosim.settings import Settings
from cosim.simulation import algorithms
from cosim.simulation.instance import open_instance
from cosim.simulation.workspace import Workspace
from cosim.systems import build, resolve
from fmus.vehicles import layout
from orchestrator.systems import vehicle_system

H = 1e-3


def per_call(path, ws, calls):
    """Seconds per get_float64, set_float64, do_step of one instance in workspace ``ws``."""
    md = read_model_description(str(path))
    out = next(v.valueReference for v in md.modelVariables if v.causality == "output")
    inp = next(v.valueReference for v in md.modelVariables if v.causality == "input")
    inst = open_instance("q", path, md, workspace=ws)
    inst.exit_initialization_mode()
    guarded = getattr(inst.fmu, "_cosim_guarded", 0)
    times = {}
    t0 = time.process_time()
    for _ in range(calls):
        inst.get_float64([out])
    times["get_float64"] = (time.process_time() - t0) / calls
    t0 = time.process_time()
    for _ in range(calls):
        inst.set_float64([inp], [0.0])
    times["set_float64"] = (time.process_time() - t0) / calls
    t0 = time.process_time()
    for n in range(calls):
        inst.do_step(n * H, H)
    times["do_step"] = (time.process_time() - t0) / calls
    inst.free()
    return guarded, times


def vehicle_run(resolved, ws, algorithm, stop_time):
    t0 = time.process_time()
    simulate(resolved, algorithm=algorithms.make(algorithm, H, True), stop_time=stop_time, record=["body.heave.a"],
             fast=False, workspace=ws)
    return time.process_time() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--seconds", type=float, default=1.0, help="simulated time of the Gauss-Seidel run")
    ap.add_argument("--adaptive-seconds", type=float, default=0.2, help="simulated time of the adaptive run")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        quarter = export(fmus.get("QuarterCar"), f"{tmp}/fmu").path
        system = vehicle_system(layout.full_vehicle("QuarterCar"), road={"iso.class": 3, "speed": 20.0},
                                stop_time=args.seconds)
        resolved = resolve(build(system))
        guarded = Workspace()
        bare = Workspace(Settings.from_environment().but(cc="no-such-cc", cache_dir=Path(tmp) / "none"))
        best = {}
        for r in range(args.rounds):
            pair = (("guarded", guarded), ("unguarded", bare))
            for label, ws in pair if r % 2 else pair[::-1]:  # in turn first, so neither gains by its place
                n, times = per_call(quarter, ws, args.calls)
                times["gauss-seidel run"] = vehicle_run(resolved, ws, "gauss-seidel", args.seconds)
                times["adaptive run"] = vehicle_run(resolved, ws, "adaptive", args.adaptive_seconds)
                entry = best.setdefault(label, (n, {}))
                for k, v in times.items():
                    entry[1][k] = min(entry[1].get(k, float("inf")), v)
        print(f"FMPy functions guarded: {best['guarded'][0]} (unguarded workspace: {best['unguarded'][0]})")
        print(f"{'':24s}{'unguarded':>12s}{'guarded':>12s}{'cost':>12s}")
        for k in best["guarded"][1]:
            a, b = best["unguarded"][1][k], best["guarded"][1][k]
            unit, scale = ("s CPU", 1.0) if k.endswith(" run") else ("us", 1e6)
            print(f"{k + ' [' + unit + ']':24s}{a * scale:12.3f}{b * scale:12.3f}{(b - a) * scale:+12.3f}"
                  f" ({(b - a) / a:+.1%})")
        guarded.close()
        bare.close()


if __name__ == "__main__":
    main()
