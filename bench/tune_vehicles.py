"""Tune the seed vehicles' assumed numbers to the seeds' measured frequencies; prints the values
that fmus/vehicles/van.py and bus.py hold (re-run after changing an assumption there).

    python bench/tune_vehicles.py

Van (seed 000): the front wheel rate and the rear parabolic leaf's centre thickness are
solved (brentq) so that the damped body-mode frequency of each axle's linear two-mass
corner is 1.56 / 1.95 Hz; with the body's dynamic index 1 (I_yy = m a b) the front
and rear ends of the full vehicle are exactly those two corners.
Bus (seed 001): with the seed's leaf rates (278 / 406 N/mm) and the assumed, physically
plausible body, tires and bar geometry, the unsprung masses and the bar diameter are fitted
(least squares) to the seed's roll and in-phase wheel-hop frequencies in the 7-DOF model;
bounce and pitch are what that bus gives (printed beside the seed's)."""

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


def bus_frequencies(fitted):
    """Undamped frequencies [Hz] and mode names of the bus's 7-DOF model with ``fitted`` values."""
    p, f = bus.ASSUMED, dict(bus.FITTED, **fitted)
    corners = {c: Corner(bus.SEED["leaf_front"] if c[0] == "F" else bus.SEED["leaf_rear"], 0.0,
                         f["m_w_front"] if c[0] == "F" else f["m_w_rear"],
                         bus.tire_rate("front" if c[0] == "F" else "rear"))
               for c in ("FL", "FR", "RL", "RR")}
    M, _, K = full_vehicle(p["m"], p["m"] * p["r_roll"] ** 2, p["m"] * p["r_pitch"] ** 2, p["a"], p["b"],
                           p["track_front"], p["track_rear"], corners,
                           bus.arb_rate("front", fitted), bus.arb_rate("rear", fitted))
    freq, shapes = natural_frequencies(M, K)
    return freq, mode_names(M, shapes)


def bus_modes(fitted):
    """The first mode of each kind: roll, heave, pitch, front hop, rear hop [Hz]."""
    f, names = bus_frequencies(fitted)
    first = {}
    for fi, name in zip(f, names):
        first.setdefault({"FL": "front hop", "FR": "front hop", "RL": "rear hop", "RR": "rear hop"}.get(name, name), fi)
    return first


NAMES = ("m_w_front", "m_w_rear", "arb_d")


def tune_bus():
    """Unsprung masses and bar diameter to the seed's roll and in-phase wheel-hop frequencies; the
    rest of the bus is assumed (fmus/vehicles/bus.py), so bounce and pitch follow from it."""
    target = {k: bus.SEED["modes"][k] for k in bus.FITTED_MODES}

    def residual(x):
        got = bus_modes(dict(zip(NAMES, x)))
        return [(got.get(k, 0.0) - v) / v for k, v in target.items()]

    fit = least_squares(residual, [250.0, 600.0, 0.045], bounds=([50.0, 100.0, 0.01], [2000.0, 3000.0, 0.1]))
    fitted = dict(zip(NAMES, fit.x))
    print("bus: FITTED =", "{" + ", ".join(f'"{n}": {v:.6g}' for n, v in fitted.items()) + "}")
    f, names = bus_frequencies(fitted)
    print("bus: all frequencies", np.round(f, 3), names)
    print("bus: seed vs model", {k: (v, round(bus_modes(fitted)[k], 3)) for k, v in bus.SEED["modes"].items()})


if __name__ == "__main__":
    tune_van()
    tune_bus()
