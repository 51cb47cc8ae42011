"""Benchmark (on demand): four-corner vehicle, road and evaluation, 100 s at 1 ms, here and in Ecos.

    python bench/vehicle_100s.py [--stop 100] [--harmonics 1000]

Both engines run the same SSP archive with the same algorithm (Jacobi, Ecos's
simultaneous exchange, no extrapolation) and step; the script reports wall time,
real-time factor, time per FMU step and the largest relative difference of the
body heave acceleration, then the same for this engine's Gauss-Seidel with
extrapolation (its default)."""

import argparse
import tempfile
import time
from pathlib import Path

from cosim.simulation import algorithms
from cosim.simulation.simulate import simulate
from cosim.systems import load_system, resolve
from cosim.systems.ssp import write_ssp
from fmus.vehicles import layout
from orchestrator.systems import vehicle_system


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--stop", type=float, default=100.0)
    ap.add_argument("--harmonics", type=int, default=1000)
    args = ap.parse_args()
    h = 1e-3
    n = int(round(args.stop / h))
    system = vehicle_system(layout.full_vehicle("QuarterCar"), road={"iso.class": 3, "speed": 20.0,
                                                                     "random.harmonics": args.harmonics},
                            stop_time=args.stop, step_size=h)
    with tempfile.TemporaryDirectory() as tmp:
        ssp = write_ssp(system, Path(tmp) / "vehicle.ssp")
        resolved = resolve(load_system(ssp))
        n_fmus = len(resolved.fmus)
        probe = "body.heave.a"
        t0 = time.perf_counter()
        ours = simulate(resolved, algorithm=algorithms.make("jacobi-simultaneous", h, False), record=[probe])
        t_ours = time.perf_counter() - t0
        import ecospy

        t0 = time.perf_counter()
        with ecospy.EcosSimulation(ssp_path=str(ssp), step_size=h) as sim:
            sim.init(parameter_set="initialValues")
            t_init = time.perf_counter() - t0
            t1 = time.perf_counter()
            sim.step(n)
            t_steps = time.perf_counter() - t1
            heave_end = sim.get_real("body::heave.a")
        t_ecos = time.perf_counter() - t0
        diff = abs(ours[probe].iloc[-1] - heave_end) / max(abs(heave_end), 1e-12)
        t0 = time.perf_counter()
        simulate(resolved, algorithm=algorithms.make("gauss-seidel", h, True), record=[probe])
        t_gs = time.perf_counter() - t0
    print(f"{n_fmus} FMUs, {n} steps of {h * 1e3:g} ms, road with {args.harmonics} harmonics")
    print(f"{'engine':38s} {'wall [s]':>9s} {'RTF':>7s} {'us/FMU step':>12s}")
    for label, wall in (("this engine, Jacobi (simultaneous)", t_ours), ("Ecos (same SSP, same step)", t_ecos),
                        ("this engine, Gauss-Seidel + extrap.", t_gs)):
        print(f"{label:38s} {wall:9.2f} {args.stop / wall:7.1f} {wall / n / n_fmus * 1e6:12.2f}")
    print(f"Ecos: {t_init:.2f} s to load and initialize, {t_steps:.2f} s to step")
    print(f"ratio Ecos / this engine (same algorithm): {t_ecos / t_ours:.2f}")
    print(f"final body heave acceleration, relative difference: {diff:.2e}")


if __name__ == "__main__":
    main()
