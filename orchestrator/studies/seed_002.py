"""Seed 002: the LEV's split wheel carrier (3M) against the two-mass reference (2M).

Quarter car on ISO 8608 class D at 70 km/h for 200 s: RMS tire load, RMS body acceleration,
K_ges and their % difference (seed 002 Table 2); the full vehicle on the four-post rig for
100 s adds RMS pitch and roll acceleration (Table 3).  Road phases are seeded (random.seed
1) and the same for both variants, so the difference is the suspension's, not the road's."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from fmus.vehicles import lev

from .. import figures, metadata, report
from ..systems import vehicle_system
from . import frequency, lev_vehicle
from .common import difference_table, format_table, run_into

SPEED = 70 / 3.6  # [m/s]
CLASS_D = 4
QUARTER_DURATION, FULL_DURATION = 200.0, 100.0  # [s] seed 002 Tables 2 and 3
VARIANTS = ("2M", "3M")
# seed 002 Tables 2 and 3, for comparison in the report: (2M, 3M)
SEED_TABLE2 = {"RMS_fz [N]": (112.50, 93.30), "RMS_az [m/s2]": (0.47, 0.43)}
SEED_TABLE3 = {"RMS_fz [N]": (702.9, 433.2), "RMS_az [m/s2]": (1.450, 0.963), "RMS_pitch [rad/s2]": (2.005, 1.430),
               "RMS_roll [rad/s2]": (4.707, 3.462)}


def road(seed=1):
    return {"profile": "iso8608", "iso.class": CLASS_D, "speed": SPEED, "random.seed": seed}


def quarter(out: Path, duration=None, step_size=None):
    frames, crit = {}, {}
    for v in VARIANTS:
        system = vehicle_system(lev.vehicle(v), name=f"lev-quarter-{v}", road=road(),
                                stop_time=duration or QUARTER_DURATION)
        frames[v], crit[v], _ = run_into(system, out, f"quarter_{v}", ["body.body.a", "tire.tire.F", "car.travel"],
                                         step_size)
    rows = [("RMS tire load (dynamic)", "N", {v: crit[v]["tire.dynamic.rms"] for v in VARIANTS}),
            ("RMS body acceleration", "m/s2", {v: crit[v]["body.rms"] for v in VARIANTS}),
            ("weighted RMS body acceleration (W_k)", "m/s2", {v: crit[v]["body.weighted_rms"] for v in VARIANTS}),
            ("K_ges", "-", {v: crit[v]["K_ges"] for v in VARIANTS})]
    return difference_table(rows, *VARIANTS), frames


def full(out: Path, duration=None, step_size=None):
    frames, crit = {}, {}
    for v in VARIANTS:
        system = vehicle_system(lev_vehicle.vehicle(v), name=f"lev-full-{v}", road=road(),
                                stop_time=duration or FULL_DURATION)
        frames[v], crit[v], _ = run_into(system, out, f"full_{v}", ["body.middle.a", "body.pitch.a", "body.roll.a",
                                                                   "FL_tire.tire.F"], step_size)
    rows = [("RMS tire load (dynamic, mean of 4)", "N", {v: crit[v]["tire.dynamic_rms"] for v in VARIANTS}),
            ("RMS body acceleration", "m/s2", {v: crit[v]["middle.rms"] for v in VARIANTS}),
            ("RMS pitch acceleration", "rad/s2", {v: crit[v]["pitch.rms"] for v in VARIANTS}),
            ("RMS roll acceleration", "rad/s2", {v: crit[v]["roll.rms"] for v in VARIANTS}),
            ("K_ges", "-", {v: crit[v]["K_ges"] for v in VARIANTS})]
    return difference_table(rows, *VARIANTS), frames


def _bars(table):
    return {row["criterion"]: {v: row[v] for v in VARIANTS} for _, row in table.iterrows()}


def main(out: Path, duration=None, step_size=None, workers=None) -> str:
    """``duration`` shortens both runs alike (quarter car duration, full vehicle half of it)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    f_images, f_tables, f_meta = frequency.seed_002(out, SPEED, CLASS_D, SEED_TABLE2)
    q, qf = quarter(out, duration, step_size)
    f, ff = full(out, duration / 2 if duration else None, step_size)
    q.to_csv(out / "table2_quarter.csv", index=False)
    f.to_csv(out / "table3_full.csv", index=False)
    images = [
        (figures.bars(_bars(q), out / "bars_quarter.png",
                      title="quarter car: 3M against 2M").name, "quarter car, 2M vs 3M (seed 002 Table 2 shape)"),
        (figures.bars(_bars(f), out / "bars_full.png",
                      title="full vehicle: 3M against 2M").name, "full vehicle, 2M vs 3M (seed 002 Table 3 shape)"),
        (figures.time_series(qf, ["body.body.a", "tire.tire.F", "car.travel"], out / "time_series_quarter.png",
                             title="quarter car, first 10 s", t_range=(0, 10)).name, "quarter car time series"),
        (figures.psd(qf, ["body.body.a", "tire.tire.F"], out / "psd_quarter.png",
                     title="quarter car PSD").name, "quarter car: PSD of body acceleration and tire load"),
        (figures.psd(ff, ["body.middle.a", "body.pitch.a", "body.roll.a"], out / "psd_full.png",
                     title="full vehicle PSD").name, "full vehicle: PSD of heave, pitch and roll acceleration"),
    ]
    seed = pd.DataFrame([{"criterion": k, "2M": a, "3M": b, "difference_%": 100 * (b / a - 1)}
                         for table in (SEED_TABLE2, SEED_TABLE3) for k, (a, b) in table.items()])
    meta = {"study": "seed 002", "road": road(), "durations_s": [float(qf["2M"]["time"].iloc[-1]),
                                                                  float(ff["2M"]["time"].iloc[-1])],
            "runs": {p.stem: metadata.read(p) for p in sorted(out.glob("*.parquet"))}, **f_meta}
    report.page(out, "Seed 002: split wheel carrier (3M) vs two-mass (2M)", images + f_images, meta,
                [("Quarter car (Table 2 shape)", q), ("Full vehicle (Table 3 shape)", f),
                 ("Seed 002's values (Tables 2 and 3: their road realisation and vehicle data)", seed), *f_tables])
    return "\n\n".join([format_table(q, f"Quarter car, class D, 70 km/h, {qf['2M']['time'].iloc[-1]:.0f} s"),
                        format_table(f, f"Full vehicle, class D, 70 km/h, {ff['2M']['time'].iloc[-1]:.0f} s"),
                        *(format_table(t, h) for h, t in f_tables)])
