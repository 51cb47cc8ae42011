"""Tune the seed vehicles' assumed numbers to the seeds' measured frequencies; prints the values
that fmus/vehicles/van.py and bus.py hold (re-run after changing an assumption there).

    python bench/tune_vehicles.py

Van (seed 000): the front wheel rate and the rear parabolic leaf's centre thickness are
solved (brentq) so that the damped body-mode frequency of each axle's linear two-mass
corner is 1.56 / 1.95 Hz; with the body's dynamic index 1 (I_yy = m a b) the front
and rear ends of the full vehicle are exactly those two corners.
Bus (seed 001): with the seed's leaf rates (278 / 406 N/mm) and the assumed geometry,
unsprung masses and anti-roll bars, the sprung mass, I_xx, I_yy and the two tire rates
are fitted (least squares) to the seed's roll, bounce, pitch and wheel-hop frequencies
in the 7-DOF model."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.optimize import brentq, least_squares

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fmus.leaf_spring import parabolic_rate  # noqa: E402
from fmus.vehicles import bus, van  # noqa: E402
from fmus.vehicles.modal import (  # noqa: E402
    Corner,
    damped_frequencies,
    full_vehicle,
    mode_names,
    natural_frequencies,
    quarter_car,
)


def tune_van():
    p = van.ASSUMED
    m_front, m_rear = (p["m"] * p["b"] / (p["a"] + p["b"]) / 2, p["m"] * p["a"] / (p["a"] + p["b"]) / 2)

    def body_frequency(m_b, m_w, k, d):
        M, C, K = quarter_car(m_b, m_w, k, d, p["c_t"], p["d_t"])
        return damped_frequencies(M, C, K)[0][0]

    k_front = brentq(lambda k: body_frequency(m_front, p["m_w_front"], k, p["d_front"]) - van.SEED["f_front"], 1e4, 1e6)
    k_rear = brentq(lambda k: body_frequency(m_rear, p["m_w_rear"], k, p["d_rear"]) - van.SEED["f_rear"], 1e4, 1e6)
    leaf = p["rear_leaf"]
    t0 = brentq(lambda t: parabolic_rate(leaf["E"], leaf["n"], leaf["width"], t, leaf["span"], leaf["clamp"],
                                         leaf["clamp_factor"]) - k_rear, 1e-3, 0.1)
    front_leaf_rate = k_front / p["front_leaf_motion_ratio"] ** 2
    print(f"van: front wheel rate {k_front:.1f} N/m -> FRONT_LEAF_RATE = {front_leaf_rate:.1f}")
    print(f"van: rear wheel rate {k_rear:.1f} N/m -> REAR_LEAF_THICKNESS = {t0:.7f}")


def bus_frequencies(x):
    m, I_xx, I_yy, kt_f, kt_r = x
    p = bus.ASSUMED
    corners = {c: Corner(bus.SEED["leaf_front"] if c[0] == "F" else bus.SEED["leaf_rear"], 0.0,
                         p["m_w_front"] if c[0] == "F" else p["m_w_rear"], kt_f if c[0] == "F" else kt_r)
               for c in ("FL", "FR", "RL", "RR")}
    M, _, K = full_vehicle(m, I_xx, I_yy, p["a"], p["b"], p["track_front"], p["track_rear"], corners,
                           bus.arb_rate("front"), bus.arb_rate("rear"))
    f, shapes = natural_frequencies(M, K)
    return f, mode_names(M, shapes)


def bus_modes(x):
    f, names = bus_frequencies(x)
    first = {}
    for fi, name in zip(f, names):
        first.setdefault({"FL": "front hop", "FR": "front hop", "RL": "rear hop", "RR": "rear hop"}.get(name, name), fi)
    return first


def tune_bus():
    target = bus.SEED["modes"]

    def residual(x):
        got = bus_modes(x)
        return [(got.get(k, 0.0) - v) / v for k, v in target.items()]

    fit = least_squares(residual, [5000, 8000, 30000, 1.5e6, 1.5e6],
                        bounds=([500, 50, 500, 1e5, 1e5], [5e4, 1e5, 1e6, 1e7, 1e7]), x_scale="jac")
    names = ("m", "I_xx", "I_yy", "tire_front", "tire_rear")
    print("bus:", ", ".join(f"{n} = {v:.6g}" for n, v in zip(names, fit.x)))
    print("bus: all frequencies", np.round(bus_frequencies(fit.x)[0], 3), bus_frequencies(fit.x)[1])


if __name__ == "__main__":
    tune_van()
    tune_bus()
