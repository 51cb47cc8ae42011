"""Seed 001 (docs/studies/seed_001_bus.md): the city bus at 20 m/s on an ISO 8608 class B road.

ISO 2631-1 W_k-weighted RMS vertical acceleration at the driver, the middle (passenger A)
and the rear (passenger B); the seed's variants as a Dask sweep: leaf spring stiffness
+-10 % and the dampers stiffer / softer (every slope x1.5 / x0.67; the seed's damper
tables are not in the text we have).  Seed 001: passenger A (middle) rides best, the driver
and passenger B worse; 10 % softer springs improve the driver, middle and rear by 28.5, 33 and
7 %.  The report also gives the bus's modes beside the seed's and the smallest tire force of
every wheel (the tires must keep contact on this road)."""

from __future__ import annotations

from pathlib import Path

from fmus.vehicles import bus
from fmus.vehicles.layout import CORNERS

from .. import figures, marks, metadata, report
from ..systems import vehicle_system
from . import frequency
from .common import format_table, sweep

SPEED, CLASS_B = 20.0, 2
DURATION = 60.0  # [s] (seed 001 gives none; its field record is 25 s)
POINTS = ("driver", "middle", "rear")


def variants() -> dict:
    p = bus.parameters()
    rate = {f"{c}.leaf.rate": p[f"{c}.leaf.rate"] for c in CORNERS}
    slopes = {k: v for k, v in p.items() if ".damper." in k and ".d_" in k}
    return {"baseline": {},
            "stiffness +10%": {k: 1.1 * v for k, v in rate.items()},
            "stiffness -10%": {k: 0.9 * v for k, v in rate.items()},
            "damping x1.5": {k: 1.5 * v for k, v in slopes.items()},
            "damping x0.67": {k: 0.67 * v for k, v in slopes.items()}}


SEED_SOFTER = {"driver": -28.5, "middle": -33.0, "rear": -7.0}  # [%] stiffness -10 % against baseline
TIRES = [f"{c}_tire.tire.F" for c in CORNERS]


def modes_tables():
    """(the seed's five modes beside this bus's, every mode of the 7-DOF model) as DataFrames."""
    import pandas as pd

    from fmus.vehicles import modal

    p = bus.parameters()
    corners = {c: modal.Corner(p[f"{c}.leaf.rate"], 0.0, p[f"{c}.m_w"], p[f"{c}_tire.c_t"]) for c in CORNERS}
    M, _, K = modal.full_vehicle(p["body.m"], p["body.I_xx"], p["body.I_yy"], p["body.a"], p["body.b"],
                                 p["body.track.front"], p["body.track.rear"], corners,
                                 bus.arb_rate("front"), bus.arb_rate("rear"))
    f, shapes = modal.natural_frequencies(M, K)
    names = modal.mode_names(M, shapes)
    hop = {"FL": "front hop", "FR": "front hop", "RL": "rear hop", "RR": "rear hop"}
    first = {}
    for fi, n in zip(f, names):
        first.setdefault(hop.get(n, n), fi)
    seed = pd.DataFrame([{"mode": k, "seed 001 [Hz]": v, "this bus [Hz]": first[k],
                          "difference [%]": 100 * (first[k] / v - 1),
                          "how": "fitted" if k in bus.FITTED_MODES else "follows from the assumed bus"}
                         for k, v in bus.SEED["modes"].items()])
    every = pd.DataFrame([{"mode": i + 1, "frequency [Hz]": fi, "largest kinetic energy in": n,
                           "seed counterpart": hop.get(n, n) if first.get(hop.get(n, n)) == fi else
                           ("none (anti-phase hop: independent wheels)" if n in hop else "-")}
                          for i, (fi, n) in enumerate(zip(f, names))])
    return seed, every


def main(out: Path, duration=None, step_size=None, workers=None) -> str:
    import pandas as pd

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    system = vehicle_system(bus.vehicle(), name="bus-class-B",
                            road={"iso.class": CLASS_B, "speed": SPEED, "random.seed": 1},
                            stop_time=duration or DURATION)
    mode_tables = frequency.seed_001(out, bus.vehicle(), bus.SEED["modes"], frequency.corner_keys(bus.parameters()))
    table = sweep(system, out / "variants", workers, variants=variants(), step_size=step_size,
                  record=["body.driver.a", "body.middle.a", "body.rear.a", *TIRES])
    failed = table[table["status"] != "ok"]
    if len(failed):
        raise RuntimeError(f"bus variants: {len(failed)} failed: {failed['error'].iloc[0]}")
    cols = [f"{p}.weighted_rms" for p in POINTS]
    shown = table[["variant", *cols, "K_ges"]].copy()
    base = shown.set_index("variant").loc["baseline"]
    for p in POINTS:
        shown[f"{p}_vs_baseline_%"] = 100 * (shown[f"{p}.weighted_rms"] / base[f"{p}.weighted_rms"] - 1)
    shown.to_csv(out / "weighted_rms.csv", index=False)
    from ..sweep_store import point_frame

    frames = {v: point_frame(out / "variants", pid) for v, pid in zip(table["variant"], table["point"])}
    base = metadata.describe(system)
    metas = {v: report.with_overrides(base, over) for v, over in variants().items()}
    t0 = report.settling_time(metas["baseline"], frames["baseline"])
    static = metas["baseline"]["parameters"]
    tires = pd.DataFrame([{"variant": v, **{f"min {c} [kN]": f.loc[f["time"] >= t0, t].min() / 1e3
                                            for c, t in zip(CORNERS, TIRES)},
                           "static front / rear [kN]": f"{static['FL_tire.F_static'] / 1e3:.1f} / "
                                                       f"{static['RL_tire.F_static'] / 1e3:.1f}"}
                          for v, f in frames.items()])
    tires.to_csv(out / "min_tire_force.csv", index=False)
    seed_modes, every_mode = modes_tables()
    seed_modes.to_csv(out / "modes.csv", index=False)
    units = report.units_for(metas["baseline"], frames["baseline"].columns)
    rms_units = {c: "m/s2" for c in cols}
    values = {c: dict(zip(shown["variant"], shown[c])) for c in cols}
    images = [(figures.bars(values, out / "weighted_rms_bars.png", title="ISO 2631-1 weighted RMS, class B, 20 m/s",
                            units=rms_units).name,
               "weighted RMS at driver, middle and rear: each variant's difference from the baseline in %")]
    shown_frames = {v: frames[v] for v in ("baseline", "stiffness -10%")}
    images.append((figures.psd(shown_frames, ["body.driver.a", "body.middle.a", "body.rear.a"], out / "psd.png",
                               title="PSD of vertical acceleration", t_start=t0, units=units,
                               marks=marks.frequencies(metas["baseline"])).name,
                   f"PSD of the vertical acceleration at driver, middle and rear from {t0:g} s "
                   f"({figures.psd_caption(shown_frames, ['body.driver.a'], t0)}); dashed: W_k; marked: corner "
                   "body and wheel-hop estimates and the wheelbase notches (the full modes are in the table above)"))
    ours = {p: float(shown.set_index("variant").loc["stiffness -10%", f"{p}_vs_baseline_%"]) for p in POINTS}
    softer = pd.DataFrame([{"point": p, "seed 001 [%]": SEED_SOFTER[p], "ours [%]": ours[p],
                            "gap explained": report.GAP_PLACEHOLDER} for p in POINTS])
    header = report.summary(metas["baseline"])
    header.pop("system", None)
    header.pop("run time", None)
    if duration:
        header["duration"] += f" (shortened by --duration; default {DURATION:g} s)"
    header = {"source": "seed 001: ride of an urban bus with parabolic leaf springs (docs/studies/seed_001_bus.md)",
              **header}
    flags = pd.DataFrame({c: tires[c] <= 0 for c in tires.columns if c.startswith("min")})
    report.page(out, "Seed 001: city bus ride, ISO 2631-1", images, header=header,
                links=[("criteria of every variant (CSV)", out / "variants" / "criteria.csv"),
                       ("variants (results and metadata)", out / "variants" / "points"),
                       ("weighted RMS (CSV)", out / "weighted_rms.csv")],
                tables=[("Weighted RMS [m/s²] and K_ges [-] per variant", shown),
                        ("Softer springs (-10 %) against the baseline, seed values beside ours", softer, None,
                         "The seed's values come from its FE model on its measured road spectrum; ours from the "
                         "7-DOF bus on a class B realisation."),
                        ("Modes: seed 001 beside this bus", seed_modes, None,
                         "Bounce and pitch cannot reach the seed's values with a bus of plausible mass on the "
                         "seed's leaf rates (fmus/vehicles/bus.py explains)."),
                        ("Every mode of the 7-DOF bus (undamped)", every_mode),
                        ("Smallest tire force after the settling time (0 would be lift-off)", tires, flags),
                        ("Parameters that differ between the variants", report.parameter_table(metas)),
                        *mode_tables])
    return "\n\n".join([format_table(shown, f"Bus, class B, 20 m/s, {duration or DURATION:g} s: W_k-weighted RMS [m/s2]"),
                        format_table(mode_tables[0][1], mode_tables[0][0])])
