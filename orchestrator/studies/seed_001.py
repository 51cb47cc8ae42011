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

from .. import figures, marks, metadata, report, systems
from . import frequency
from .common import (FIDELITY_HEADING, FIDELITY_NOTE, Headline, fidelity_images, fidelity_table, format_table,
                     sweep)

SPEED, CLASS_B = systems.BUS_SPEED, 2
DURATION = 60.0  # [s] (seed 001 gives none; its field record is 25 s)
POINTS = ("driver", "middle", "rear")


def variants() -> dict:
    p = bus.axle_parameters()
    rate = {k: v for k, v in p.items() if k.endswith("_axle.leaf.rate")}
    slopes = {k: v for k, v in p.items() if ".damper." in k and ".d_" in k}
    paper_body = _differences(p, bus.axle_parameters(body=bus.PAPER_BODY))
    return {"baseline": {},
            "stiffness +10%": {k: 1.1 * v for k, v in rate.items()},
            "stiffness -10%": {k: 0.9 * v for k, v in rate.items()},
            "damping x1.5": {k: 1.5 * v for k, v in slopes.items()},
            "damping x0.67": {k: 0.67 * v for k, v in slopes.items()},
            # the body that gives the paper's bounce and pitch (bus.PAPER_BODY): is the body the cause?
            "paper's body": paper_body,
            "paper's body, stiffness -10%": dict(paper_body, **{k: 0.9 * v for k, v in rate.items()})}


def _differences(base: dict, other: dict) -> dict:
    """The overrides that turn parameter set ``base`` into ``other``, evaluation's static loads included."""
    out = {k: v for k, v in other.items() if base.get(k) != v}
    for axle, corner in (("front", "FL"), ("rear", "RL")):
        if f"{corner}_tire.F_static" in out:
            out[f"eval.F_static.{axle}"] = out[f"{corner}_tire.F_static"]
    return out


BODY_NOTE = ("Bounce and pitch: the solid-axle bus with the paper's leaf rates, fitted unsprung masses and bars has the "
             "paper's 2.85 Hz bounce and 4.99 Hz pitch with a {m:.2f} t body of I_yy {i:.3g} kg m^2 (solved here), "
             "not with the {m0:.1f} t, I_yy {i0:.3g} kg m^2 body of a 12 m bus: that miss is the body's mass and "
             "inertia, not the structure.  The variants \"paper's body\" run that body.")
SEED_STIFFER_MODES = {"roll": 2.31, "heave": 2.44, "pitch": 4.32, "rear hop": 9.70, "front hop": 11.44}  # Iteration 1
SEED_SOFTER_MODES = {"roll": 2.30, "heave": 2.60, "pitch": 4.25, "rear hop": 9.82, "front hop": 11.44}  # Iteration 2
MODE_TOLERANCE = 0.02  # of the paper's frequency: its FE modes and its measured peaks differ by 4-7 % (2.85/2.65, 9.77/9.35)
CHANGE_TOLERANCE = 5.0  # [percentage points] a variant's change on one 60 s class B realisation


HOPS = {"front axle bounce": "front hop", "rear axle bounce": "rear hop"}  # the paper's wheel hops on solid axles


def seven_dof_modes(p: dict, rate_factor=1.0) -> dict:
    """The lowest undamped frequency [Hz] per named mode of the solid-axle bus's 7-DOF matrices
    (fmus.vehicles.bus.axle_matrices), the axle bounces also under the paper's names (front / rear hop)."""
    modes = bus.axle_modes(p, rate_factor)
    return {**modes, **{hop: modes[name] for name, hop in HOPS.items()}}


def paper_body() -> dict:
    """The sprung mass and pitch inertia at which the 7-DOF bus has the paper's bounce and pitch."""
    from scipy.optimize import fsolve

    target = bus.SEED["modes"]

    def miss(x):
        got = seven_dof_modes(bus.axle_parameters(body={"m": x[0] * 1e3, "I_yy": x[1] * 1e3}))
        return [got["heave"] - target["heave"], got["pitch"] - target["pitch"]]

    m, i_yy = fsolve(miss, [bus.PAPER_BODY["m"] / 1e3, bus.PAPER_BODY["I_yy"] / 1e3], xtol=1e-12)
    return {"m": m * 1e3, "I_yy": i_yy * 1e3}


def headlines(shown, body, lifts_off=False) -> list[Headline]:
    """Every headline number of seed 001 beside ours: its modes (baseline, stiffer, softer), the most
    comfortable point, the softer spring's gain at the three points."""
    p = bus.axle_parameters()
    ours = {"baseline": seven_dof_modes(p), "stiffness +10%": seven_dof_modes(p, 1.1),
            "stiffness -10%": seven_dof_modes(p, 0.9)}
    body_cause = (f"the body's mass and inertia, not structure: the same solid-axle bus with a {body['m'] / 1e3:.2f} t body "
                  f"and I_yy {body['I_yy']:.3g} kg m^2 has the paper's 2.85 / 4.99 Hz; ours is a 12 m bus of "
                  f"{p['body.m'] / 1e3:.1f} t, I_yy {p['body.I_yy']:.3g} kg m^2")
    out = []
    for label, seed in (("baseline", bus.SEED["modes"]), ("stiffness +10%", SEED_STIFFER_MODES),
                        ("stiffness -10%", SEED_SOFTER_MODES)):
        for mode, f_seed in seed.items():
            got = ours[label][mode]
            if label == "baseline":
                cause = body_cause if mode in ("heave", "pitch") else "the fit (fmus.vehicles.bus.fit_axles) is stale"
            else:
                moved = 100 * (got / ours["baseline"][mode] - 1)
                seed_moved = 100 * (f_seed / bus.SEED["modes"][mode] - 1)
                cause = (f"the paper's {mode} moves {seed_moved:+.1f} % from its baseline, ours {moved:+.1f} %"
                         + ("; the paper's frequencies fall for the stiffer and the softer spring alike, which a "
                            "spring-mass system does not do" if label == "stiffness +10%" and seed_moved < 0 else "")
                         + ("; the baseline's miss (the body's mass and inertia) remains" if mode in ("heave", "pitch") else ""))
            name = {"rear hop": "rear hop (rear axle bounce)", "front hop": "front hop (front axle bounce)"}.get(mode, mode)
            out.append(Headline(f"{name} frequency, {label}", "Hz", f_seed, got, MODE_TOLERANCE * f_seed,
                                "2 % (the paper's FE modes and its measured peaks differ by 4-7 %)", cause))
    table = shown.set_index("variant")
    base = table.loc["baseline"]
    middle_best = float(base["middle.weighted_rms"] < min(base["driver.weighted_rms"], base["rear.weighted_rms"]))
    out.append(Headline("middle (passenger A) rides best (1 yes, 0 no)", "-", 1.0, middle_best, 0.0,
                        "exact", "our middle is not the lowest weighted RMS"))
    for point, seed_change in SEED_SOFTER.items():
        ours_change = float(table.loc["stiffness -10%", f"{point}_vs_baseline_%"])
        cause = "cause not measured"
        if "paper's body, stiffness -10%" in table.index:
            with_body = 100 * (table.loc["paper's body, stiffness -10%", f"{point}.weighted_rms"]
                               / table.loc["paper's body", f"{point}.weighted_rms"] - 1)
            cause = (f"with the paper's body ({body['m'] / 1e3:.2f} t) the change is {with_body:+.1f} %"
                     + (" (its wheels lift off on this road)" if lifts_off else "")
                     + (": the body explains it" if abs(with_body - seed_change) <= CHANGE_TOLERANCE else
                        ", still not the paper's: not the body alone (the paper's road, dampers and FE stiffness "
                        "paths are not in our copy)"))
        out.append(Headline(f"softer springs (-10 %): {point} weighted RMS change", "%", seed_change, ours_change,
                            CHANGE_TOLERANCE, "5 percentage points (one 60 s class B realisation)", cause))
    return out


SEED_SOFTER = {"driver": -28.5, "middle": -33.0, "rear": -7.0}  # [%] stiffness -10 % against baseline
TIRES = [f"{c}_tire.tire.F" for c in CORNERS]


def modes_tables():
    """(the paper's five modes beside this bus's, every mode of the solid-axle 7-DOF model) as DataFrames."""
    import numpy as np
    import pandas as pd

    p = bus.axle_parameters()
    first = seven_dof_modes(p)
    seed = pd.DataFrame([{"mode": k, "seed 001 [Hz]": v, "this bus [Hz]": first[k],
                          "difference [%]": 100 * (first[k] / v - 1),
                          "how": "fitted" if k in bus.FITTED_MODES else "follows from the assumed bus"}
                         for k, v in bus.SEED["modes"].items()])
    M, K = bus.axle_matrices(p)
    w2, v = np.linalg.eig(np.linalg.solve(M, K))
    rows = []
    for k in np.argsort(w2.real):
        name = bus.AXLE_DOF[int(np.argmax(np.diag(M) * v[:, k].real ** 2))]
        f = float(np.sqrt(max(w2[k].real, 0.0)) / (2 * np.pi))
        counterpart = HOPS.get(name, name) if HOPS.get(name, name) in bus.SEED["modes"] else "none in the paper"
        rows.append({"mode": len(rows) + 1, "frequency [Hz]": f, "largest kinetic energy in": name,
                     "paper's counterpart": counterpart,
                     "paper [Hz]": bus.SEED["modes"].get(counterpart, float("nan"))})
    return seed, pd.DataFrame(rows)


def runs(duration=None) -> dict[str, float]:
    """The study's runs and their lengths [s]."""
    return {"run of each variant": duration or DURATION}


def main(out: Path, duration=None, step_size=None, workers=None) -> str:
    import pandas as pd

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    system = systems.bus_vehicle(stop_time=duration or DURATION)
    mode_tables = frequency.seed_001(out, bus.axle_vehicle(), bus.SEED["modes"],
                                     frequency.corner_keys(bus.axle_parameters()))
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
    from cosim.systems import build, resolve

    # with the units of the FMUs the sweep ran (their model descriptions, from the export cache): without
    # them report.units_for looks every column up in its model's declaration, importing EvaluationVehicle's
    base = metadata.describe(system, resolve(build(system)))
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
    body = paper_body()
    lifts_off = bool((tires.set_index("variant").filter(like="min").loc[["paper's body"]] <= 0).any(axis=None))
    fidelity = fidelity_table(headlines(shown, body, lifts_off), out)
    header = report.summary(metas["baseline"])
    header.pop("system", None)
    header.pop("run time", None)
    if duration:
        header["duration"] += f" (shortened by --duration; default {DURATION:g} s)"
    header = {"source": "seed 001: ride of an urban bus with parabolic leaf springs (docs/studies/seed_001_bus.md)",
              **header}
    flags = pd.DataFrame({c: tires[c] <= 0 for c in tires.columns if c.startswith("min")})
    images = fidelity_images(fidelity, out) + images
    report.page(out, "Seed 001: city bus ride, ISO 2631-1", images, header=header,
                links=[("criteria of every variant (CSV)", out / "variants" / "criteria.csv"),
                       ("variants (results and metadata)", out / "variants" / "points"),
                       *((p.stem.replace("_", " ") + " (CSV)", p) for p in sorted(out.glob("*.csv")))],
                notes=[BODY_NOTE.format(m=body["m"] / 1e3, i=body["I_yy"], m0=bus.ASSUMED["m"] / 1e3,
                                        i0=bus.parameters()["body.I_yy"])],
                tables=[(FIDELITY_HEADING, fidelity, None, FIDELITY_NOTE),
                        ("Weighted RMS [m/s²] and K_ges [-] per variant", shown),
                        ("Every mode of the solid-axle bus (7 DOF, undamped), the paper's counterpart beside it", every_mode),
                        mode_tables[1],
                        ("Smallest tire force after the settling time (0 would be lift-off)", tires, flags),
                        ("Parameters that differ between the variants", report.parameter_table(metas))])
    return "\n\n".join([format_table(shown, f"Bus, class B, 20 m/s, {duration or DURATION:g} s: W_k-weighted RMS [m/s2]"),
                        format_table(fidelity[["quantity", "paper", "ours", "difference", "verdict"]], FIDELITY_HEADING)])
