"""Seed 001: the city bus at 20 m/s on an ISO 8608 class B road.

ISO 2631-1 W_k-weighted RMS vertical acceleration at the driver, the middle (passenger A)
and the rear (passenger B); the seed's variants as a Dask sweep: leaf spring stiffness
+-10 % and the dampers stiffer / softer (every slope x1.5 / x0.67; the seed's damper
tables are not in the text we have).  Seed 001: passenger A (middle) rides best, the driver
and passenger B worse."""

from __future__ import annotations

from pathlib import Path

from fmus.vehicles import bus
from fmus.vehicles.layout import CORNERS

from .. import figures, report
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


def main(out: Path, duration=None, step_size=None, workers=None) -> str:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    system = vehicle_system(bus.vehicle(), name="bus-class-B",
                            road={"iso.class": CLASS_B, "speed": SPEED, "random.seed": 1},
                            stop_time=duration or DURATION)
    mode_tables = frequency.seed_001(out, bus.vehicle(), bus.SEED["modes"], frequency.corner_keys(bus.parameters()))
    table = sweep(system, out / "variants", workers, variants=variants(), step_size=step_size,
                  record=["body.driver.a", "body.middle.a", "body.rear.a"])
    failed = table[table["status"] != "ok"]
    if len(failed):
        raise RuntimeError(f"bus variants: {len(failed)} failed: {failed['error'].iloc[0]}")
    cols = [f"{p}.weighted_rms" for p in POINTS]
    shown = table[["variant", *cols, "K_ges"]].copy()
    base = shown.set_index("variant").loc["baseline"]
    for p in POINTS:
        shown[f"{p}_vs_baseline_%"] = 100 * (shown[f"{p}.weighted_rms"] / base[f"{p}.weighted_rms"] - 1)
    shown.to_csv(out / "weighted_rms.csv", index=False)
    values = {c: dict(zip(shown["variant"], shown[c])) for c in cols}
    images = [(figures.bars(values, out / "weighted_rms_bars.png", title="ISO 2631-1 weighted RMS, class B, 20 m/s").name,
               "weighted RMS at driver, middle, rear for each variant (% of baseline)")]
    from ..sweep_store import point_frame

    frames = {v: point_frame(out / "variants", pid)
              for v, pid in zip(table["variant"], table["point"]) if v in ("baseline", "stiffness -10%")}
    images.append((figures.psd(frames, ["body.driver.a", "body.middle.a", "body.rear.a"], out / "psd.png",
                               title="PSD of vertical acceleration").name,
                   "PSD of the vertical acceleration at driver, middle and rear"))
    report.page(out, "Seed 001: city bus ride, ISO 2631-1", images,
                {"study": "seed 001", "road": {"class": "B", "speed_m_s": SPEED}, "duration_s": duration or DURATION},
                [("Weighted RMS [m/s2]", shown), *mode_tables])
    return "\n\n".join([format_table(shown, f"Bus, class B, 20 m/s, {duration or DURATION:g} s: W_k-weighted RMS [m/s2]"),
                        format_table(mode_tables[0][1], mode_tables[0][0])])
