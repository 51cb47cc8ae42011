"""Cost of one Road doStep against the number of harmonics: it must be flat.

    python bench/road_dostep.py [--steps N] [--profile iso8608] [--harmonics 10 100 1000 10000]

Runs the Road FMU in FMPy (FMU2Slave, Co-Simulation, 1 ms steps at 20 m/s) and
prints a table of microseconds per doStep + getReal of the 8 outputs, and the time
to initialize (the harmonic sum evaluated once on the grid by inverse FFT)."""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    sys.path.insert(0, str(ROOT))
    import fmpy
    from fmpy.fmi2 import FMU2Slave

    from cosim import export
    from road_fmu.road import model

    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--profile", default="iso8608")
    ap.add_argument("--harmonics", type=int, nargs="+", default=[10, 100, 1000, 10000])
    args = ap.parse_args()

    path = export(model, ROOT / "build" / "fmus").path
    md = fmpy.read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [vr[f"{c}.{q}"] for c in ("FL", "FR", "RL", "RR") for q in ("z", "dz")]
    unzipped = fmpy.extract(str(path))
    print(f"profile {args.profile}, {args.steps} steps of 1 ms at 20 m/s")
    print("| harmonics | initialize [ms] | doStep + getReal(8) [us] |")
    print("|---|---|---|")
    try:
        for n in args.harmonics:
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                            instanceName="bench")
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0)
            fmu.setString([vr["profile"]], [args.profile])
            fmu.setInteger([vr["random.harmonics"]], [n])
            fmu.enterInitializationMode()
            t0 = time.perf_counter()
            fmu.exitInitializationMode()
            init_ms = (time.perf_counter() - t0) * 1e3
            h = 1e-3
            t0 = time.perf_counter()
            for k in range(args.steps):
                fmu.doStep(k * h, h)
                fmu.getReal(outputs)
            us = (time.perf_counter() - t0) / args.steps * 1e6
            fmu.terminate()
            fmu.freeInstance()
            print(f"| {n} | {init_ms:.1f} | {us:.2f} |")
    finally:
        shutil.rmtree(unzipped, ignore_errors=True)


if __name__ == "__main__":
    main()
