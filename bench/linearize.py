"""Frequency-domain analysis costs and the long spectral-vs-time-domain check (run on demand).

    python bench/linearize.py            # timings + 400 s checks (a few minutes)
    python bench/linearize.py --quick    # timings only

1. linearizing seed 002's full vehicle (split carrier 3M: body, 4 corners, 4 tires, road, evaluation:
   11 FMUs; the evaluation feeds nothing and is left out), first time and again with loaded FMUs;
2. one spectral RMS evaluation after linearization (class D, 70 km/h, delay and coherence);
3. a 1000-point spectral sweep over two corner parameters (all four corners' c_bw and d_bw, a 25 x 40
   grid), against the time-domain sweep of the same points, estimated from a few 100 s runs;
4. 400 s time-domain runs against the spectral RMS, quarter car and full vehicle: within 3 %;
5. statistical linearization (cosim/analysis/statistical.py) against 300 s time-domain runs of systems
   with non-smooth elements, every output the evaluation watches: a quarter car with a bilinear damper,
   one whose bump stop is hit, the bus (class B, 20 m/s) within 5 %, the van with interleaf friction
   (class A, 60 km/h) within 10 %; beside each, the time-domain estimator's own standard error.

    python bench/linearize.py --statistical [CASE ...]   # only 5 (bilinear, stop, hard-stop, leaf, bus, van)

6. where the bus's travel bias comes from: the bus in the time domain as it is and with every damper
   replaced by a linear one of its statistical equivalent, road seeds 1-3, against the statistical RMS.

    python bench/linearize.py --bus-dampers [--duration 1210]"""

from __future__ import annotations

import argparse
import os
import time
import warnings

# one BLAS thread: the matrices are small, and on a shared 2-core machine threads only wait for each other
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from cosim.analysis import Linearizer  # noqa: E402
from cosim.analysis.road_spectrum import RoadSpectrum  # noqa: E402
from cosim.analysis.spectral import spectral  # noqa: E402
from cosim.simulation.simulate import simulate  # noqa: E402
from cosim.systems import build, resolve  # noqa: E402
from fmus.vehicles import lev  # noqa: E402
from fmus.vehicles.layout import CORNERS  # noqa: E402
from orchestrator.studies import lev_vehicle  # noqa: E402
from orchestrator.systems import vehicle_system  # noqa: E402

SPEED = 70 / 3.6
FULL_OUTPUTS = ["body.middle.a", "body.pitch.a", "body.roll.a", "FL_tire.tire.F", "RL_tire.tire.F", "FL.travel"]


def full_vehicle(variant="3M", stop_time=100.0, road_class=4, evaluation=True):
    veh = lev_vehicle.vehicle(variant)
    road = {"profile": "iso8608", "iso.class": road_class, "speed": SPEED, "random.seed": 1}
    return veh, vehicle_system(veh, road=road, evaluation=evaluation, stop_time=stop_time)


def spectrum_of(veh, road_class="D"):
    p = veh.parameters
    return RoadSpectrum.iso_class(road_class, SPEED, wheelbase=p["body.a"] + p["body.b"],
                                  track_width=p["body.track.front"], coherence="isotropic")


def timings():
    veh, system = full_vehicle()
    t0 = time.perf_counter()
    resolved = resolve(build(system))
    t_resolve = time.perf_counter() - t0
    t0 = time.perf_counter()
    lz = Linearizer(resolved, outputs=FULL_OUTPUTS)
    lin = lz.linearize()
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(5):
        lin = lz.linearize()
    t_again = (time.perf_counter() - t0) / 5
    print(f"full vehicle 3M ({len(resolved.fmus)} FMUs, {len(lz.included)} linearized, {lin.A.shape[0]} states): "
          f"resolve {t_resolve:.3f} s, linearize {t_first:.3f} s the first time (loading the FMUs), "
          f"{t_again * 1e3:.1f} ms again")
    road = spectrum_of(veh)
    spectral(lin, road, FULL_OUTPUTS)
    t0 = time.perf_counter()
    for _ in range(20):
        res = spectral(lin, road, FULL_OUTPUTS)
    print(f"one spectral RMS evaluation ({len(FULL_OUTPUTS)} outputs, 4 wheels, delay + coherence): "
          f"{(time.perf_counter() - t0) / 20 * 1e3:.1f} ms; middle.a RMS {res.rms['body.middle.a']:.4g} m/s2")

    lz.free()
    lz = Linearizer(resolved, outputs=FULL_OUTPUTS, check_switches=False)  # the base point was checked above
    c_bw = np.linspace(10e3, 20e3, 25)
    d_bw = np.linspace(500.0, 2000.0, 40)
    t0 = time.perf_counter()
    table = np.zeros((len(c_bw), len(d_bw)))
    for i, c in enumerate(c_bw):
        for j, d in enumerate(d_bw):
            params = {f"{k}.{name}": v for k in CORNERS for name, v in (("c_bw", c), ("d_bw", d))}
            table[i, j] = spectral(lz.linearize(parameters=params), road, ["body.middle.a"]).rms["body.middle.a"]
    t_sweep = time.perf_counter() - t0
    lz.free()
    print(f"1000-point spectral sweep over c_bw x d_bw (25 x 40): {t_sweep:.1f} s on one core; "
          f"middle.a RMS {table.min():.3f}..{table.max():.3f} m/s2")

    runs = 2
    t0 = time.perf_counter()
    for k in range(runs):
        params = {f"{c}.c_bw": c_bw[k] for c in CORNERS}
        point = vehicle_system(lev_vehicle.vehicle("3M"), road={"profile": "iso8608", "iso.class": 4, "speed": SPEED,
                                                                "random.seed": 1}, stop_time=100.0)
        for key, value in params.items():
            comp, var = key.split(".", 1)
            point.components[comp].parameters[var] = value
        simulate(resolve(build(point)), record=["body.middle.a"], output_interval=0.005)
    per_point = (time.perf_counter() - t0) / runs
    print(f"time domain: {per_point:.1f} s per 100 s point (the seed's full-vehicle duration), so the same 1000 "
          f"points take about {1000 * per_point / 2 / 3600:.1f} h on 2 cores ({1000 * per_point / 2 / t_sweep:.0f} x "
          "the spectral sweep)")


def long_checks(duration=400.0, settle=5.0):
    """Class B (linear range): spectral RMS against a 400 s run, within 3 %."""
    worst = 0.0
    cases = []
    qc = vehicle_system(lev.vehicle("2M"), road={"profile": "iso8608", "iso.class": 2, "speed": SPEED,
                                                 "random.seed": 1}, evaluation=False, stop_time=duration)
    cases.append(("quarter car 2M", qc, RoadSpectrum.iso_class("B", SPEED), ["body.body.a", "tire.tire.F", "car.travel"]))
    veh, fv = full_vehicle("2M", duration, road_class=2, evaluation=False)
    cases.append(("full vehicle 2M", fv, spectrum_of(veh, "B"), FULL_OUTPUTS))
    for label, system, road, outputs in cases:
        resolved = resolve(build(system))
        with Linearizer(resolved, outputs=outputs) as lz:
            lin = lz.linearize()
        res = spectral(lin, road, outputs)
        t0 = time.perf_counter()
        frame = simulate(resolved, record=outputs, output_interval=0.002)
        elapsed = time.perf_counter() - t0
        kept = frame[frame["time"] >= settle]
        print(f"{label}, {duration:g} s run ({elapsed:.0f} s):")
        for name in outputs:
            x = kept[name].to_numpy()
            measured = float(np.std(x - x.mean()))
            err = measured / res.rms[name] - 1
            worst = max(worst, abs(err))
            print(f"  {name:<16} spectral {res.rms[name]:.5g}  time domain {measured:.5g}  {100 * err:+.2f} %")
    print(f"largest difference {100 * worst:.2f} % ({'within' if worst < 0.03 else 'OUTSIDE'} 3 %)")
    return worst


# ------------------------------------------------------------------ statistical linearization

def quarter_car_case(kind, duration):
    """A quarter car (the default QuarterCar corner and Tire) on class C at 20 m/s, made non-smooth:
    ``bilinear``: a bilinear damper, rebound 3000 / 800 N s/m and compression 1200 / 400 N s/m below /
    above a 0.1 m/s knee (rebound 2.5 times compression, high-speed slope a quarter to a third: the
    shape of seed 001's); ``stop``: the linear 1.5 kN s/m damper and an elastomer bump stop 15 mm from
    the design position (about one travel RMS), 100 kN/m (5 times the spring; assumed);
    ``hard-stop``: the same at the corner's default 500 kN/m (25 times the spring), where the Gaussian
    assumption fails (the body's acceleration is made of impacts)."""
    from fmus import damper
    from fmus.vehicles.layout import quarter_car

    params = {"bilinear": {f"car.{k}": v for k, v in damper.bilinear(3000, 800, 0.1, 1200, 400, 0.1).items()},
              "stop": {"car.stop.bump": 0.015, "car.stop.c": 1e5},
              "hard-stop": {"car.stop.bump": 0.015}}[kind]
    road = {"profile": "iso8608", "iso.class": 3, "speed": 20.0, "random.seed": 1}
    return vehicle_system(quarter_car(parameters=params), road=road, stop_time=duration)


def leaf_quarter_case(duration):
    """A LeafSpring quarter car (the van's rear corner: 483.5 kg sprung share, shackle, leaf mass split)
    with a 250 N interleaf friction band on class A at 60 km/h."""
    from fmus.vehicles.layout import quarter_car

    road = {"profile": "iso8608", "iso.class": 1, "speed": 60 / 3.6, "random.seed": 2}
    return vehicle_system(quarter_car("LeafSpring", parameters={"body.m": 483.5, "car.friction.F_c": 250.0}),
                          road=road, stop_time=duration)


def system_file_case(path, duration, parameters=None):
    from cosim.systems import load_system

    system = load_system(path)
    system.experiment.stop_time = duration
    for key, value in (parameters or {}).items():
        comp, var = key.split(".", 1)
        system.components[comp].parameters[var] = value
    return system


def van_friction(path):
    """Friction for the van's rear leaves where the file has LeafEquivalent corners without it: the
    interleaf friction element (fmus/interleaf_friction.py), a 250 N band at the leaf over beta = 2 mm
    (the issue's quick check; the shipped van's SolidAxle has its own fitted band)."""
    from cosim.systems import load_system

    system = load_system(path)
    leaves = [n for n, c in system.components.items() if c.model == "LeafEquivalent" and n in ("RL", "RR")]
    if leaves and not any(system.components[n].parameters.get("friction.F_c", 0) for n in leaves):
        return {f"{n}.{k}": v for n in leaves for k, v in (("friction.F_c", 250.0), ("friction.beta", 0.002))}
    return {}


def estimator_error(f, S, T):
    """Relative standard deviation of an RMS estimated over T seconds from a Gaussian record with
    one-sided PSD S (Bendat & Piersol, Random Data, 4th ed., eq. 8.119: the mean square's is
    sqrt(integral S^2 / T) / integral S, the RMS's half of it)."""
    from scipy.integrate import trapezoid

    return 0.5 * np.sqrt(trapezoid(S**2, f) / T) / trapezoid(S, f)


def statistical_check(label, system, tolerance, settle=10.0):
    from cosim.analysis.statistical import StatisticalLinearizer
    from orchestrator.analysis_cli import road_spectrum, watched_outputs

    resolved = resolve(build(system))
    with Linearizer(resolved) as lz:
        road = road_spectrum(resolved)
        base = lz.linearize()
        outputs = watched_outputs(resolved, base)
    with Linearizer(resolved, outputs=outputs, check_switches=False) as lz:
        tangent = lz.linearize()
        sl = StatisticalLinearizer(lz, road)
        result = sl.linearize()
        t0 = time.process_time()
        for _ in range(5):
            result = sl.linearize()
            spectral(result.linear_system, road, outputs)
        t_stat = (time.process_time() - t0) / 5
    lin = result.linear_system
    res = spectral(lin, road, outputs)
    res_tangent = spectral(tangent, road, outputs)
    t0 = time.perf_counter()
    frame = simulate(resolved, record=outputs, output_interval=0.002)
    elapsed = time.perf_counter() - t0
    kept = frame[frame["time"] >= settle]
    T = float(kept["time"].iloc[-1] - kept["time"].iloc[0])
    changed = {f"{k}.{v}": x for k, c in system.components.items() for v, x in c.parameters.items()
               if v.startswith("friction.")}
    if changed:
        label += " with " + ", ".join(f"{k} = {v:g}" for k, v in changed.items())
    print(f"{label}: {len(lin.states)} states, statistical linearization and spectral RMS {t_stat * 1e3:.1f} ms CPU "
          f"({result.iterations} iterations), {T:g} s run ({elapsed:.0f} s)")
    print("\n".join("    " + line for line in result.table().splitlines()))
    worst = 0.0
    for name in outputs:
        x = kept[name].to_numpy()
        measured = float(np.std(x - x.mean()))
        err = res.rms[name] / measured - 1
        sd = estimator_error(res.frequencies, res.psd[name], T)
        worst = max(worst, abs(err))
        print(f"  {name:<22} time domain {measured:.5g} (+-{100 * sd:.2f} %)  statistical {res.rms[name]:.5g} "
              f"{100 * err:+.2f} %  tangent {res_tangent.rms[name]:.5g} {100 * (res_tangent.rms[name] / measured - 1):+.2f} %")
    print(f"  largest difference {100 * worst:.2f} % ({'within' if worst <= tolerance else 'OUTSIDE'} "
          f"{100 * tolerance:g} %)")
    return worst


def statistical_checks(cases, duration=310.0):
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    table = {"bilinear": ("quarter car, bilinear damper, class C 20 m/s",
                          lambda: quarter_car_case("bilinear", duration), 0.05),
             "stop": ("quarter car, elastomer bump stop hit, class C 20 m/s",
                      lambda: quarter_car_case("stop", duration), 0.05),
             "hard-stop": ("quarter car, 500 kN/m bump stop hit, class C 20 m/s (beyond the method)",
                           lambda: quarter_car_case("hard-stop", duration), 0.05),
             "leaf": ("LeafSpring quarter car, 250 N friction band, class A 60 km/h",
                      lambda: leaf_quarter_case(duration), 0.10),
             "bus": ("bus (systems/bus_vehicle.toml)",
                     lambda: system_file_case(root / "systems/bus_vehicle.toml", duration), 0.05),
             "van": ("van with interleaf friction (systems/van_vehicle.toml)",
                     lambda: system_file_case(root / "systems/van_vehicle.toml", duration,
                                              van_friction(root / "systems/van_vehicle.toml")), 0.10)}
    for case in cases:
        label, make, tolerance = table[case]
        statistical_check(label, make(), tolerance)


def bus_damper_check(duration):
    """The bus's travel RMS, mean over road seeds 1-3 and both sides, in the time domain with its own
    dampers and with linear dampers of the statistical equivalents, against the statistical RMS: if
    the linear-damper runs meet the statistical value, the bias is the Gaussian closure of the dampers'
    knees, not the linear model or the spectral step."""
    from pathlib import Path

    from cosim.analysis.statistical import StatisticalLinearizer
    from orchestrator.analysis_cli import road_spectrum

    path = Path(__file__).resolve().parent.parent / "systems/bus_vehicle.toml"
    axles = ("front_axle", "rear_axle")
    travel = {axle: [f"{axle}.{side}.travel" for side in ("left", "right")] for axle in axles}
    outputs = [name for names in travel.values() for name in names]
    resolved = resolve(build(system_file_case(path, duration)))
    with Linearizer(resolved, outputs=outputs, check_switches=False) as lz:
        result = StatisticalLinearizer(lz, road_spectrum(resolved)).linearize()
        predicted = spectral(result.linear_system, road_spectrum(resolved), outputs).rms
    equivalent = {axle: float(np.mean([e.coefficient for e in result.elements
                                       if e.component == axle and e.name.endswith("damper")])) for axle in axles}
    linear = {f"{axle}.damper.{way}.{k}": equivalent[axle] for axle in axles
              for way in ("rebound", "compression") for k in ("d_low", "d_mid", "d_high")}
    print(f"bus, {duration - 10:g} s after 10 s settling, road seeds 1-3; statistical equivalent dampers "
          + ", ".join(f"{axle} {c:.5g} N.s/m" for axle, c in equivalent.items()))
    for label, dampers in (("own dampers", {}), ("linear dampers at the equivalents", linear)):
        rms = {name: [] for name in outputs}
        for seed in (1, 2, 3):
            frame = simulate(resolve(build(system_file_case(path, duration, {"road.random.seed": seed, **dampers}))),
                             record=outputs, output_interval=0.002)
            kept = frame[frame["time"] >= 10.0]
            for name in outputs:
                rms[name].append(float(np.std(kept[name])))
        for axle, names in travel.items():
            measured = float(np.mean([rms[n] for n in names]))
            print(f"  {label:<34} {axle}.travel RMS {measured:.5g} m, statistical {predicted[names[0]]:.5g} m: "
                  f"{100 * (predicted[names[0]] / measured - 1):+.2f} %")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="timings only, no 400 s runs")
    ap.add_argument("--statistical", nargs="*", metavar="CASE",
                    help="only the statistical-linearization checks (bilinear, stop, hard-stop, leaf, bus, van; "
                         "default all)")
    ap.add_argument("--duration", type=float, default=310.0,
                    help="time-domain run of the statistical checks [s] (default 310: 300 s after 10 s settling)")
    ap.add_argument("--bus-dampers", action="store_true",
                    help="only the bus's travel with its own and with equivalent linear dampers (6)")
    args = ap.parse_args()
    warnings.simplefilter("ignore")  # switch warnings of the split carrier's joint stops are shown by cosim modes
    if args.bus_dampers:
        bus_damper_check(args.duration)
        return
    if args.statistical is not None:
        statistical_checks(args.statistical or ["bilinear", "stop", "hard-stop", "leaf", "bus", "van"], args.duration)
        return
    timings()
    if not args.quick:
        long_checks()


if __name__ == "__main__":
    main()
