"""Seed 000 (docs/studies/seed_000_van.md): the van with leaf springs as equivalent coil springs.

1. Roll-off drop test: all four wheels roll off a 90 mm ledge (seed 000: a 90 mm x 200 mm
   brick platform) at 2 m/s; the body height above each axle after the drop, by a
   zero-padded FFT, gives the front and rear body natural frequencies (seed: 1.56 / 1.95 Hz).
   (The FFT is of the height, not the acceleration: an acceleration spectrum of a damped
   oscillation peaks above the natural frequency.)
2. Swept sine, 5 and 10 mm, 0.5 to 20 Hz: PSD of the body acceleration at each axle (as the
   seed shows it) and its |H(f)| against the road under that axle.
3. RMS body acceleration at the body centre against speed, 10-90 km/h, ISO 8608 class A:
   the leaf-spring equivalent corner (LeafEquivalent) against a plain coil corner
   (QuarterCar with the same wheel rate, linear damper, stops)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from fmus.leaf_spring import parabolic_rate
from fmus.vehicles import van

from .. import figures, marks, metadata, report
from ..systems import vehicle_system
from . import frequency
from .common import format_table, run_into, sweep

DROP_SPEED, DROP_HEIGHT = 2.0, 0.09  # [m/s], [m]
DROP_AT = 1.0  # [m] the front wheels leave the ledge here
SPEEDS = [10, 20, 30, 40, 50, 60, 70, 80, 90]  # [km/h] seed 000 Fig. 14(b)
RANDOM_DURATION = 60.0  # [s] per speed (seed 000 gives none)
SWEEP_DURATION = 40.0  # [s] 0.5 -> 20 Hz


def axle_points():
    """Evaluation points over the axles, so driver.a / rear.a are the front / rear body accelerations."""
    p = van.ASSUMED
    return {"body.driver.x": p["a"], "body.driver.y": 0.0, "body.rear.x": -p["b"], "body.rear.y": 0.0}


def wheel_rates() -> dict:
    leaf = van.ASSUMED["rear_leaf"]
    rear = parabolic_rate(leaf["E"], leaf["n"], leaf["width"], van.REAR_LEAF_THICKNESS, leaf["span"],
                          leaf["clamp"], leaf["clamp_factor"])
    front = van.FRONT_LEAF_RATE * van.ASSUMED["front_leaf_motion_ratio"] ** 2
    return {"FL": front, "FR": front, "RL": rear, "RR": rear}


def coil_variant() -> dict:
    """The plain coil corner: QuarterCar with the leaf corner's wheel rate, damper and stops."""
    p = van.parameters()
    over = {}
    for c, rate in wheel_rates().items():
        over.update({f"{c}.model": "QuarterCar", f"{c}.c_bw": rate, f"{c}.d_bw": p[f"{c}.d_bw"],
                     f"{c}.m_w": p[f"{c}.m_w"], f"{c}.m_b": p[f"{c}.m_b"],
                     f"{c}.stop.bump": p[f"{c}.stop.bump"], f"{c}.stop.rebound": p[f"{c}.stop.rebound"]})
    return over


def peak_frequency(t, z, t_from, pad=2**17):
    keep = t >= t_from
    x = z[keep] - z[keep][-1]  # about the new rest height
    dt = t[1] - t[0]
    spectrum = np.abs(np.fft.rfft(x, pad))
    f = np.fft.rfftfreq(pad, dt)
    band = (f > 0.5) & (f < 5.0)
    return float(f[band][np.argmax(spectrum[band])])


def drop_test(out: Path, step_size=None):
    road = {"profile": "pothole", "obstacle.position": DROP_AT, "obstacle.height": DROP_HEIGHT,
            "obstacle.length": 1000.0, "obstacle.edge_length": 0.04, "speed": DROP_SPEED}
    system = vehicle_system(van.vehicle(), name="van-drop", road=road, stop_time=9.0)
    for k, v in axle_points().items():
        system.components["body"].parameters[k.split(".", 1)[1]] = v
    frame, _, _ = run_into(system, out, "drop_test", ["body.FL.mount.z", "body.RL.mount.z", "body.driver.a",
                                                      "body.rear.a"], step_size)
    t = frame["time"].to_numpy()
    wheelbase = van.ASSUMED["a"] + van.ASSUMED["b"]
    t_front = DROP_AT / DROP_SPEED
    t_rear = (DROP_AT + wheelbase) / DROP_SPEED
    # from 0.5 s after each drop: the wheel-hop transient (about 10 Hz) has died out
    front = peak_frequency(t, frame["body.FL.mount.z"].to_numpy(), t_front + 0.5)
    rear = peak_frequency(t, frame["body.RL.mount.z"].to_numpy(), t_rear + 0.5)
    return {"front": front, "rear": rear}, frame


def swept_sine(out: Path, duration=None, step_size=None):
    frames = {}
    for amplitude in (0.005, 0.010):
        road = {"profile": "sine_sweep", "obstacle.position": 0.0, "speed": 10.0, "sweep.amplitude": amplitude,
                "sweep.f_start": 0.5, "sweep.f_end": 20.0, "sweep.duration": duration or SWEEP_DURATION}
        system = vehicle_system(van.vehicle(), name=f"van-sweep-{amplitude * 1e3:.0f}mm", road=road,
                                stop_time=duration or SWEEP_DURATION)
        for k, v in axle_points().items():
            system.components["body"].parameters[k.split(".", 1)[1]] = v
        frames[f"{amplitude * 1e3:.0f} mm"], _, _ = run_into(system, out, f"swept_sine_{amplitude * 1e3:.0f}mm",
                                                              ["body.driver.a", "body.rear.a", "road.FL.z",
                                                               "road.RL.z"], step_size)
    return frames


def speed_sweep(out: Path, workers=None, duration=None, step_size=None):
    system = vehicle_system(van.vehicle(), name="van-class-A", road={"iso.class": 1, "random.seed": 1},
                            stop_time=duration or RANDOM_DURATION)
    table = sweep(system, out / "speed_sweep", workers, variants={"leaf equivalent": {}, "coil": coil_variant()},
                  parameters={"road.speed": [v / 3.6 for v in SPEEDS]}, record=["body.middle.a"],
                  step_size=step_size)
    table["speed_kmh"] = (table["road.speed"] * 3.6).round(1)
    return table


def main(out: Path, duration=None, step_size=None, workers=None) -> str:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    freq, drop = drop_test(out, step_size)
    sweeps = swept_sine(out, duration, step_size)
    speeds = speed_sweep(out, workers, duration, step_size)
    failed = speeds[speeds["status"] != "ok"]
    if len(failed):
        raise RuntimeError(f"speed sweep: {len(failed)} point(s) failed: {failed['error'].iloc[0]}")
    rms = speeds.pivot(index="speed_kmh", columns="variant", values="middle.rms").reset_index()
    rms["difference_%"] = 100 * (rms["coil"] / rms["leaf equivalent"] - 1)
    rms.to_csv(out / "rms_vs_speed.csv", index=False)
    freqs = pd.DataFrame([{"axle": k, "simulated_Hz": v, "seed_000_Hz": van.SEED[f"f_{k}"],
                           "difference_%": 100 * (v / van.SEED[f"f_{k}"] - 1)} for k, v in freq.items()])
    freqs.to_csv(out / "drop_test_frequencies.csv", index=False)
    body = {k: v for k, v in axle_points().items()}
    modal = frequency.seed_000(van.vehicle(), freq, {k: van.SEED[f"f_{k}"] for k in freq}, body)
    modal.to_csv(out / "body_frequencies_modes.csv", index=False)
    metas = {p.stem: metadata.read(p) for p in sorted(out.glob("*.parquet"))}
    units = report.units_for(metas["drop_test"], drop.columns)
    sweep_meta = metas.get("swept_sine_5mm", {})
    images = [
        (figures.time_series({"drop": drop}, ["body.FL.mount.z", "body.RL.mount.z", "body.driver.a", "body.rear.a"],
                             out / "drop_test.png", title="roll-off drop test from 90 mm", units=units).name,
         "roll-off drop test: body height and acceleration over the front and rear axle"),
        (figures.psd(sweeps, ["body.driver.a", "body.rear.a"], out / "swept_sine_psd.png", units=units,
                     marks=marks.frequencies(sweep_meta),
                     title="swept sine 0.5-20 Hz: body acceleration at front / rear axle").name,
         "swept sine, 5 and 10 mm: PSD of the body acceleration over the front and rear axle (the seed's figure; "
         f"{figures.psd_caption(sweeps, ['body.driver.a'])}); dashed: W_k; marked: corner estimates"),
    ]
    for axle, signal, road in (("front", "body.driver.a", "road.FL.z"), ("rear", "body.rear.a", "road.RL.z")):
        if all(road in f for f in sweeps.values()):
            images.append((figures.response(sweeps, [signal], road, out / f"swept_sine_response_{axle}.png",
                                            title=f"swept sine: {axle} body acceleration against the road",
                                            units=units, marks=marks.frequencies(sweep_meta), band=(0.5, 20.0)).name,
                           f"|H(f)| of the {axle} body acceleration against {road} "
                           f"({figures.response_frame(sweeps, [signal], road, (0.5, 20.0))[1]})"))
    images.append((figures.criteria_against(speeds[speeds["status"] == "ok"], "speed_kmh", ["middle.rms"],
                                            out / "rms_vs_speed.png", group="variant",
                                            title="RMS body acceleration, ISO 8608 class A",
                                            units={"middle.rms": "m/s2", "speed_kmh": "km/h"}).name,
                   "RMS body acceleration at the body centre against speed: leaf equivalent vs coil corner"))
    header = report.summary(metas["drop_test"])
    for key in ("system", "road", "duration", "run time"):
        header.pop(key, None)
    header = {"source": "seed 000: equivalent coil spring for leaf-spring suspensions of a van "
                        "(docs/studies/seed_000_van.md)",
              "runs": f"drop test 9 s on a 90 mm ledge at {DROP_SPEED:g} m/s; swept sine {duration or SWEEP_DURATION:g} s; "
                      f"class A {duration or RANDOM_DURATION:g} s per speed" + (" (shortened by --duration)" if duration else ""),
              **header}
    rms_table = rms.rename(columns={"leaf equivalent": "leaf equivalent [m/s²]", "coil": "coil [m/s²]",
                                    "speed_kmh": "speed [km/h]", "difference_%": "coil vs leaf [%]"})
    point_metas = {"leaf equivalent": metas["drop_test"],
                   "coil": report.with_overrides(metas["drop_test"], coil_variant())}
    tables = [("Drop test: body natural frequency (FFT), seed values beside ours",
               freqs.rename(columns={"simulated_Hz": "ours [Hz]", "seed_000_Hz": "seed 000 [Hz]",
                                     "difference_%": "difference [%]"})),
              ("Body frequencies from the modes of the linearized van, beside the drop test's FFT", modal),
              ("RMS body acceleration against speed", rms_table, None,
               f"Seed 000: the equivalent coil spring differs from the leaf spring by at most -12.06 % (at 60 km/h); "
               f"here the largest difference is {rms['difference_%'].abs().max():.3g} %.")]
    if len(point_metas) > 1:
        tables.append(("Parameters that differ: leaf equivalent vs coil", report.parameter_table(point_metas)))
    links = [(f"{name} results", out / f"{name}.parquet") for name in metas] + \
        [("speed sweep criteria (CSV)", out / "speed_sweep" / "criteria.csv")]
    report.page(out, "Seed 000: van with leaf-spring equivalent coil springs", images, header=header, links=links,
                tables=tables)
    return "\n\n".join([format_table(freqs, "Roll-off drop test from 90 mm: body natural frequency by FFT"),
                        format_table(modal, "Body frequencies from the modes (linearized) beside the drop test"),
                        format_table(rms, "RMS body acceleration [m/s2] at the body centre, class A")])
