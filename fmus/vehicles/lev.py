"""The light electric vehicle of seed 002 as quarter cars: reference 2M and split carrier 3M.

From the mass table of seed 002 (docs/studies/seed_002_lev.md), front axle: 2M m_b 191,
m_w 26 kg; 3M m_b 189, m_w 23, m_a 11 kg (rear: 178/29 and 175/23/15 kg, in REAR).
c_aw = k c_t, k = 1 (seed 002 Fig. 3: "by selecting a proper value of the gain coefficient k such as k = 1.0, it is
possible to shift the frequency of the mode related to the unsprung mass and also
to reduce the magnitude of the resonance peak").  ASSUMED (seed 002 gives none):
suspension rate 14 kN/m (1.34 Hz body), damping 1 kN s/m, tire 120 kN/m, d_t 50 N s/m,
d_aw 150 N s/m (the bushing's "low damping").  With these, the body-acceleration
response to road velocity has its wheel-hop peak at 10.2 Hz (2M) and 9.4 Hz (3M),
12 % lower with the split carrier (tests/test_components_vehicles.py)."""

from __future__ import annotations

from ..constants import G
from .layout import Vehicle, quarter_car

FRONT = {"2M": {"m_b": 191.0, "m_w": 26.0}, "3M": {"m_b": 189.0, "m_w": 23.0, "m_a": 11.0}}
REAR = {"2M": {"m_b": 178.0, "m_w": 29.0}, "3M": {"m_b": 175.0, "m_w": 23.0, "m_a": 15.0}}
ASSUMED = {"c_bw": 14e3, "d_bw": 1000.0, "c_t": 120e3, "d_t": 50.0, "d_aw": 150.0}


def parameters(variant="3M", k=1.0, axle="front") -> dict:
    masses = (FRONT if axle == "front" else REAR)[variant]
    p = ASSUMED
    out = {"body.m": masses["m_b"], "car.m_b": masses["m_b"], "car.m_w": masses["m_w"],
           "car.c_bw": p["c_bw"], "car.d_bw": p["d_bw"], "tire.c_t": p["c_t"], "tire.d_t": p["d_t"]}
    unsprung = masses["m_w"] + masses.get("m_a", 0.0)
    if variant == "3M":
        out.update({"car.m_a": masses["m_a"], "car.k": k, "car.c_t": p["c_t"], "car.d_aw": p["d_aw"]})
    out["tire.F_static"] = (masses["m_b"] + unsprung) * G
    return out


def vehicle(variant="3M", k=1.0, axle="front") -> Vehicle:
    corner = "SplitCarrier" if variant == "3M" else "QuarterCar"
    return quarter_car(corner, parameters(variant, k, axle))
