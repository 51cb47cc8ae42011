"""Seed 002 (docs/studies/seed_002_lev.md): the LEV's split wheel carrier (3M) against the two-mass
reference (2M).

Quarter car on ISO 8608 class D at 70 km/h for 200 s: RMS tire load, RMS body acceleration,
K_ges and their % difference (the paper's quarter-car table); the full vehicle on the four-post
rig for 100 s adds RMS pitch and roll acceleration (its full-vehicle table).  Road phases are
seeded (random.seed 1) and the same for both variants, so the difference is the suspension's,
not the road's."""

from __future__ import annotations

from pathlib import Path

from .. import figures, marks, metadata, report, systems
from . import frequency, lev_vehicle
from .common import (FIDELITY_HEADING, FIDELITY_NOTE, Headline, difference_table, fidelity_images, fidelity_table,
                     format_table, run_into)

SPEED = systems.LEV_SPEED  # [m/s] 70 km/h
CLASS_D = 4
QUARTER_DURATION, FULL_DURATION = 200.0, 100.0  # [s] seed 002 Tables 2 and 3
VARIANTS = ("2M", "3M")
# the paper's quarter-car (Table 2) and full-vehicle (Table 3) values, keyed by our criterion: (2M, 3M);
# its K_ges2 (whole record) beside our K_ges, which is another definition (fmus/evaluation_quarter.py)
SEED_QUARTER = {"RMS tire load (dynamic)": (112.50, 93.30), "RMS body acceleration": (0.47, 0.43),
               "K_ges": (8.59, 7.97)}
SEED_FULL = {"RMS tire load (dynamic, mean of 4)": (702.9, 433.2), "RMS body acceleration": (1.450, 0.963),
               "RMS pitch acceleration": (2.005, 1.430), "RMS roll acceleration": (4.707, 3.462),
               "K_ges": (34.260, 26.135)}
# the same quarter-car values in the form the frequency-domain part (studies/frequency.py) reads
SEED_TABLE2 = {"RMS_fz [N]": SEED_QUARTER["RMS tire load (dynamic)"], "RMS_az [m/s2]": SEED_QUARTER["RMS body acceleration"]}
SEED_TABLE3 = {"RMS_fz [N]": SEED_FULL["RMS tire load (dynamic, mean of 4)"], "RMS_az [m/s2]": SEED_FULL["RMS body acceleration"]}
# the changes 3M vs 2M [%] the paper states (from its unrounded values); the others follow from its tables
SEED_CHANGES = {("quarter car (Table 2)", "RMS tire load (dynamic)"): -17.07,
                ("quarter car (Table 2)", "RMS body acceleration"): -7.89,
                ("full vehicle (Table 3)", "RMS tire load (dynamic, mean of 4)"): -38.37}
# what "reproduced" means (tolerances, each with its basis; never the paper's own difference)
VALUE_TOLERANCE = 0.10  # of the paper's value: a 100-200 s record's RMS scatters by a few % between road realisations
CHANGE_TOLERANCE = 3.0  # [percentage points] on a 3M vs 2M change: time-domain and spectral changes differ by up to 2 pp here


def road(seed=1):
    return systems.iso_road(CLASS_D, SPEED, seed)


def quarter(out: Path, duration=None, step_size=None):
    frames, crit = {}, {}
    for v in VARIANTS:
        system = systems.lev_quarter(v, stop_time=duration or QUARTER_DURATION)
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
        system = systems.lev_vehicle(v, stop_time=duration or FULL_DURATION)
        frames[v], crit[v], _ = run_into(system, out, f"full_{v}", ["body.middle.a", "body.pitch.a", "body.roll.a",
                                                                   "FL_tire.tire.F"], step_size)
    rows = [("RMS tire load (dynamic, mean of 4)", "N", {v: crit[v]["tire.dynamic_rms"] for v in VARIANTS}),
            ("RMS body acceleration", "m/s2", {v: crit[v]["middle.rms"] for v in VARIANTS}),
            ("RMS pitch acceleration", "rad/s2", {v: crit[v]["pitch.rms"] for v in VARIANTS}),
            ("RMS roll acceleration", "rad/s2", {v: crit[v]["roll.rms"] for v in VARIANTS}),
            ("K_ges", "-", {v: crit[v]["K_ges"] for v in VARIANTS})]
    return difference_table(rows, *VARIANTS), frames


def _level(levels, criterion, variant) -> tuple[float, str]:
    row = levels[(levels["criterion"] == criterion) & (levels["variant"] == variant)].iloc[0]
    return frequency.class_number(row["G_d(n0)_needed_m3"]), row["G_d(n0)_needed_m3"]


def headlines(q, f, levels_quarter, levels_full) -> list[Headline]:
    """Every number of the paper's Tables 2 and 3 beside ours.  Values: reproduced within 10 % or not,
    with the road level at which our vehicle gives the paper's value (the measured cause: Table 2 needs
    a class A road, Table 3 a class D road, with our vehicle data).  Changes 3M vs 2M: within 3
    percentage points or not (a linear system's % change does not depend on the road level, so the
    size of a change is the vehicle's: the paper's suspension data are not given, ours are assumed)."""
    out = []
    tables = (("quarter car (Table 2)", q, SEED_QUARTER, levels_quarter,
               {"RMS tire load (dynamic)": "RMS_fz [N]", "RMS body acceleration": "RMS_az [m/s2]"}),
              ("full vehicle (Table 3)", f, SEED_FULL, levels_full,
               {"RMS tire load (dynamic, mean of 4)": "RMS_fz [N]", "RMS body acceleration": "RMS_az [m/s2]"}))
    for label, table, seed, levels, level_key in tables:
        ours = table.set_index("criterion")
        for criterion, (two, three) in seed.items():
            unit = ours.loc[criterion, "unit"]
            if criterion != "K_ges":
                for variant, value in (("2M", two), ("3M", three)):
                    if criterion in level_key:
                        k, gd = _level(levels, level_key[criterion], variant)
                        ratio = float(ours.loc[criterion, variant]) / value
                        cause = (f"ours is {ratio:.2f} x the paper's; with our vehicle data the paper's value needs "
                                 f"G_d(n0) = {gd:.3g} m^3, ISO class {k:.2f} (A = 1, D = 4)")
                        cause += (": the stated class D, so the rest is the assumed vehicle data" if 3.5 <= k < 4.5
                                  else ", not the stated class D")
                    else:
                        cause = "our vehicle data are assumed (the paper gives no spring, damper, tire or inertia data)"
                    out.append(Headline(f"{label}: {criterion}, {variant}", unit, value, float(ours.loc[criterion, variant]),
                                        VALUE_TOLERANCE * value, "10 % of the paper's value (record-to-record scatter "
                                        "of a random-road RMS)", cause))
            paper_change = SEED_CHANGES.get((label, criterion), 100 * (three / two - 1))
            ours_change = float(ours.loc[criterion, "difference_%"])
            same_sign = (paper_change < 0) == (ours_change < 0)
            ratio = paper_change / ours_change if ours_change else float("inf")
            cause = (f"direction {'matches' if same_sign else 'differs'}, size {abs(ratio):.2g} times "
                     f"{'smaller' if abs(ratio) > 1 else 'larger'} than the paper's; the change does not depend on "
                     "the road level (linear), so it is the assumed suspension data")
            out.append(Headline(f"{label}: {criterion}, 3M vs 2M", "%", paper_change, ours_change, CHANGE_TOLERANCE,
                                "3 percentage points (time-domain and spectral changes differ by up to 2 pp)", cause))
            if criterion in level_key:  # the expected change: spectral RMS of the linearized vehicles, no record scatter
                lv = levels[levels["criterion"] == level_key[criterion]].set_index("variant")
                col = next(c for c in lv.columns if c.startswith("ours_class_"))
                spectral_change = 100 * (lv.loc["3M", col] / lv.loc["2M", col] - 1)
                ratio = paper_change / spectral_change if spectral_change else float("inf")
                out.append(Headline(f"{label}: {criterion}, 3M vs 2M, spectral (expected value)", "%", paper_change,
                                    spectral_change, CHANGE_TOLERANCE, "3 percentage points",
                                    f"direction {'matches' if (paper_change < 0) == (spectral_change < 0) else 'differs'}, "
                                    f"size {abs(ratio):.2g} times {'smaller' if abs(ratio) > 1 else 'larger'}; "
                                    "linear, so independent of the road level and the record length: the assumed "
                                    "suspension data"))
    return out


def road_level_conclusion(levels_quarter, levels_full) -> str:
    """What the road-level tables say, in one sentence with their numbers."""
    def span(levels):
        k = [frequency.class_number(g) for g in levels["G_d(n0)_needed_m3"]]
        return min(k), max(k)

    (q0, q1), (f0, f1) = span(levels_quarter), span(levels_full)
    return (f"Road level: with our vehicle data the paper's quarter-car values (Table 2) need a road of ISO 8608 class "
            f"{q0:.2f}-{q1:.2f} on the scale A = 1 .. H = 8, its full-vehicle values (Table 3) class {f0:.2f}-{f1:.2f}.  "
            "So Table 2 behaves like a class A road and Table 3 like the class D road both tables state (C-D); "
            f"the two tables are {f0 - q1:.1f}-{f1 - q0:.1f} classes (a factor 4 each in G_d(n0)) apart, so with a "
            "vehicle like ours they cannot come from one road.")


def modes_table():
    """Modes (damped, from the linearized FMUs at rest) of 2M and 3M, quarter car and full vehicle."""
    import pandas as pd

    rows = []
    for kind, vehicle in (("quarter car", lev_vehicle.lev.vehicle), ("full vehicle", lev_vehicle.vehicle)):
        for v in VARIANTS:
            for m in frequency.vehicle_modes(vehicle(v)):
                rows.append({"vehicle": kind, "variant": v, "frequency [Hz]": m.frequency_hz,
                             "undamped [Hz]": m.undamped_hz, "damping ratio [-]": m.damping_ratio,
                             "dominant": ", ".join(m.dominant)})
    return pd.DataFrame(rows)


def _bars(table):
    return {row["criterion"]: {v: row[v] for v in VARIANTS} for _, row in table.iterrows()}


def _units(table):
    return dict(zip(table["criterion"], table["unit"]))


def _with_seed(table, seed, explanation=None):
    """Our table with the paper's values beside ours (report.seed_comparison)."""
    rows = [(r["criterion"], r["unit"], dict(zip(VARIANTS, seed[r["criterion"]])) if r["criterion"] in seed else {},
             {v: r[v] for v in VARIANTS}) for _, r in table.iterrows()]
    return report.seed_comparison(rows, VARIANTS, explanation)


FULL_NAMES = {"RMS_fz [N]": "RMS tire load (dynamic, mean of 4)", "RMS_az [m/s2]": "RMS body acceleration"}


def _explain(f_tables, names=None) -> dict:
    """The gap column from the frequency-domain road-level table: the road at which our quarter
    cars give the paper's RMS values (criterion -> text); empty if it was not computed."""
    names = names or {"RMS_fz [N]": "RMS tire load (dynamic)", "RMS_az [m/s2]": "RMS body acceleration"}
    for heading, table in f_tables:
        if "G_d(n0)_needed_m3" in getattr(table, "columns", ()):
            out = {}
            for key, rows in table.groupby("criterion", sort=False):
                out[names.get(key, key)] = "; ".join(
                    f"{r['variant']}: the paper's value needs G_d(n0) = {r['G_d(n0)_needed_m3']:.3g} m^3, class "
                    f"{r['ISO_class_equivalent']}" for _, r in rows.iterrows())
            return out
    return {}


def _marks(metas):
    """Body and wheel-hop marks of both variants (label prefixed by the variant)."""
    out = {}
    for v, meta in metas.items():
        out.update({f"{k} {v}" if not k.startswith("wheelbase") else k: f
                    for k, f in marks.frequencies(meta).items()})
    return out


def runs(duration=None) -> dict[str, float]:
    """The study's runs and their lengths [s]: ``duration`` for the quarter car, half of it for the full vehicle."""
    return {"quarter-car run": duration or QUARTER_DURATION, "full-vehicle run": duration / 2 if duration else FULL_DURATION}


def main(out: Path, duration=None, step_size=None, workers=None) -> str:
    """``duration`` shortens both runs alike (quarter car duration, full vehicle half of it)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    f_images, f_tables, f_meta = frequency.seed_002(out, SPEED, CLASS_D, SEED_TABLE2)
    levels_full = frequency.seed_002_full(out, SPEED, CLASS_D, SEED_TABLE3,
                                          {v: lev_vehicle.vehicle(v) for v in VARIANTS}, lev_vehicle.ASSUMED)
    f_tables.append(("Road level G_d(n0) at which our full vehicles give seed 002's Table 3 RMS values "
                     "(class D is 1.024e-3 m^3)", levels_full))
    levels_quarter = next(t for h, t in f_tables if "Table 2" in h)
    lengths = runs(duration)
    q, qf = quarter(out, lengths["quarter-car run"], step_size)
    f, ff = full(out, lengths["full-vehicle run"], step_size)
    fidelity = fidelity_table(headlines(q, f, levels_quarter, levels_full), out)
    q.to_csv(out / "table2_quarter.csv", index=False)
    f.to_csv(out / "table3_full.csv", index=False)
    metas = {p.stem: metadata.read(p) for p in sorted(out.glob("*.parquet"))}
    qm = {v: metas[f"quarter_{v}"] for v in VARIANTS}
    fm = {v: metas[f"full_{v}"] for v in VARIANTS}
    units = report.units_for(qm["2M"], qf["2M"].columns)
    units.update(report.units_for(fm["2M"], ff["2M"].columns))
    images = [
        (figures.bars(_bars(q), out / "bars_quarter.png", title="quarter car: 3M against 2M", units=_units(q)).name,
         "quarter car: our 3M's difference from 2M in % (the criteria of the paper's Table 2; its values beside ours are in the chart and table above)"),
        (figures.bars(_bars(f), out / "bars_full.png", title="full vehicle: 3M against 2M", units=_units(f)).name,
         "full vehicle: our 3M's difference from 2M in % (the criteria of the paper's Table 3; its values beside ours are in the chart and table above)"),
        (figures.time_series(qf, ["body.body.a", "tire.tire.F", "car.travel"], out / "time_series_quarter.png",
                             title="quarter car, first 10 s", t_range=(0, 10), units=units).name,
         "quarter car time series"),
    ]
    t0 = report.settling_time(qm["2M"], qf["2M"])
    images.append((figures.psd(qf, ["body.body.a", "tire.tire.F"], out / "psd_quarter.png", title="quarter car PSD",
                               t_start=t0, units=units, marks=_marks(qm)).name,
                   f"quarter car: PSD of body acceleration and tire load from {t0:g} s "
                   f"({figures.psd_caption(qf, ['body.body.a'], t0)}); dashed: W_k; body and wheel-hop marks per variant"))
    t0 = report.settling_time(fm["2M"], ff["2M"])
    images.append((figures.psd(ff, ["body.middle.a", "body.pitch.a", "body.roll.a"], out / "psd_full.png",
                               title="full vehicle PSD", t_start=t0, units=units, marks=_marks(fm)).name,
                   f"full vehicle: PSD of heave, pitch and roll acceleration from {t0:g} s "
                   f"({figures.psd_caption(ff, ['body.middle.a'], t0)}); marks per variant and the wheelbase notches"))
    header = report.summary(qm["2M"])
    header.pop("system", None)
    header.pop("run time", None)
    header["duration"] = (f"quarter car {qf['2M']['time'].iloc[-1]:.0f} s, full vehicle {ff['2M']['time'].iloc[-1]:.0f} s"
                          + (" (shortened by --duration; the paper: 200 s and 100 s)" if duration else ""))
    header = {"source": "seed 002: split wheel carrier for light-weight vehicles (docs/studies/seed_002_lev.md)",
              **header}
    links = [(f"{name} results", out / f"{name}.parquet") for name in metas] + \
        [(f"{name} metadata", out / f"{name}.meta.json") for name in metas] + \
        [(p.stem.replace("_", " ") + " (CSV)", p) for p in sorted(out.glob("*.csv"))]
    conclusion = road_level_conclusion(levels_quarter, levels_full)
    gap = ("Ours: another road realisation (harmonic synthesis, seed 1), assumed suspension data, a linear tire, a "
           "rigid body.  'gap explained': the road level at which our vehicle gives the paper's value.")
    mode_table = modes_table()
    mode_table.to_csv(out / "modes.csv", index=False)
    images = fidelity_images(fidelity, out) + images
    report.page(out, "Seed 002: split wheel carrier (3M) vs two-mass (2M)", images + f_images, header=header,
                links=links, notes=[conclusion],
                tables=[(FIDELITY_HEADING, fidelity, None, FIDELITY_NOTE),
                        ("Quarter car, seed values beside ours", _with_seed(q, SEED_QUARTER, _explain(f_tables)), None, gap),
                        ("Full vehicle, seed values beside ours",
                         _with_seed(f, SEED_FULL, _explain([("", levels_full)], FULL_NAMES)), None, gap),
                        ("Modes of the quarter cars and the full vehicles (linearized at rest)", mode_table),
                        ("Parameters that differ: quarter car", report.parameter_table(qm)),
                        ("Parameters that differ: full vehicle", report.parameter_table(fm)), *f_tables])
    return "\n\n".join([format_table(q, f"Quarter car, class D, 70 km/h, {qf['2M']['time'].iloc[-1]:.0f} s"),
                        format_table(f, f"Full vehicle, class D, 70 km/h, {ff['2M']['time'].iloc[-1]:.0f} s"),
                        *(format_table(t, h) for h, t in f_tables), conclusion,
                        format_table(fidelity[["quantity", "paper", "ours", "difference", "verdict"]], FIDELITY_HEADING)])
