"""Seed 002 (docs/studies/seed_002_lev.md): the LEV's split wheel carrier (3M) against the two-mass
reference (2M).

Quarter car on ISO 8608 class D at 70 km/h for 200 s: RMS tire load, RMS body acceleration,
K_ges and their % difference (the paper's quarter-car table); the full vehicle on the four-post
rig for 100 s adds RMS pitch and roll acceleration (its full-vehicle table).  Road phases are
seeded (random.seed 1) and the same for both variants, so the difference is the suspension's,
not the road's."""

from __future__ import annotations

from pathlib import Path

from fmus.vehicles import lev

from .. import figures, marks, metadata, report
from ..systems import vehicle_system
from . import frequency, lev_vehicle
from .common import difference_table, format_table, run_into

SPEED = 70 / 3.6  # [m/s]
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


def _units(table):
    return dict(zip(table["criterion"], table["unit"]))


def _with_seed(table, seed, explanation=None):
    """Our table with the paper's values beside ours (report.seed_comparison)."""
    rows = [(r["criterion"], r["unit"], dict(zip(VARIANTS, seed[r["criterion"]])) if r["criterion"] in seed else {},
             {v: r[v] for v in VARIANTS}) for _, r in table.iterrows()]
    return report.seed_comparison(rows, VARIANTS, explanation)


def _explain(f_tables) -> dict:
    """The gap column from the frequency-domain road-level table: the road at which our quarter
    cars give the paper's RMS values (criterion -> text); empty if it was not computed."""
    names = {"RMS_fz [N]": "RMS tire load (dynamic)", "RMS_az [m/s2]": "RMS body acceleration"}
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


def main(out: Path, duration=None, step_size=None, workers=None) -> str:
    """``duration`` shortens both runs alike (quarter car duration, full vehicle half of it)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    f_images, f_tables, f_meta = frequency.seed_002(out, SPEED, CLASS_D, SEED_TABLE2)
    q, qf = quarter(out, duration, step_size)
    f, ff = full(out, duration / 2 if duration else None, step_size)
    q.to_csv(out / "table2_quarter.csv", index=False)
    f.to_csv(out / "table3_full.csv", index=False)
    metas = {p.stem: metadata.read(p) for p in sorted(out.glob("*.parquet"))}
    qm = {v: metas[f"quarter_{v}"] for v in VARIANTS}
    fm = {v: metas[f"full_{v}"] for v in VARIANTS}
    units = report.units_for(qm["2M"], qf["2M"].columns)
    units.update(report.units_for(fm["2M"], ff["2M"].columns))
    images = [
        (figures.bars(_bars(q), out / "bars_quarter.png", title="quarter car: 3M against 2M", units=_units(q)).name,
         "quarter car: 3M's difference from 2M in % (the paper's quarter-car table)"),
        (figures.bars(_bars(f), out / "bars_full.png", title="full vehicle: 3M against 2M", units=_units(f)).name,
         "full vehicle: 3M's difference from 2M in % (the paper's full-vehicle table)"),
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
        [(f"{name} metadata", out / f"{name}.meta.json") for name in metas]
    gap = ("Not the paper's road realisation, vehicle data or K definition: the shape (sign, size of the 3M "
           "change) is what compares; the column 'gap explained' is for a road-level estimate.")
    report.page(out, "Seed 002: split wheel carrier (3M) vs two-mass (2M)", images + f_images, header=header,
                links=links,
                tables=[("Quarter car, seed values beside ours", _with_seed(q, SEED_QUARTER, _explain(f_tables)), None, gap),
                        ("Full vehicle, seed values beside ours", _with_seed(f, SEED_FULL), None, gap),
                        ("Parameters that differ: quarter car", report.parameter_table(qm)),
                        ("Parameters that differ: full vehicle", report.parameter_table(fm)), *f_tables])
    return "\n\n".join([format_table(q, f"Quarter car, class D, 70 km/h, {qf['2M']['time'].iloc[-1]:.0f} s"),
                        format_table(f, f"Full vehicle, class D, 70 km/h, {ff['2M']['time'].iloc[-1]:.0f} s"),
                        *(format_table(t, h) for h, t in f_tables)])
