"""Seed 002's light electric vehicle as a full vehicle (four corners on a VehicleBody), 2M or 3M.

The corners are fmus.vehicles.lev's front and rear quarter cars (the masses of seed 002,
docs/studies/seed_002_lev.md); the sprung mass and its centre of gravity follow from its
per-corner sprung masses, so the static loads hold.  ASSUMED (seed 002 gives none): wheelbase 1.9 m, track 1.3 m,
pitch inertia m a b (dynamic index 1), roll inertia m (0.4 m)^2, no anti-roll bars."""

from __future__ import annotations

from fmus.static_loads import static_parameters
from fmus.vehicles import lev
from fmus.vehicles.layout import CORNERS, Vehicle, full_vehicle

ASSUMED = {"wheelbase": 1.9, "track": 1.3, "roll_radius": 0.4}


def parameters(variant="3M", k=1.0) -> dict:
    front, rear = lev.FRONT[variant], lev.REAR[variant]
    m = 2 * (front["m_b"] + rear["m_b"])
    L = ASSUMED["wheelbase"]
    a = L * 2 * rear["m_b"] / m  # CG to front axle: the rear carries m a / L
    b = L - a
    unsprung = {c: (front if c[0] == "F" else rear)["m_w"] + (front if c[0] == "F" else rear).get("m_a", 0.0)
                for c in CORNERS}
    out = static_parameters(m, a, b, unsprung)
    out.update({"body.I_yy": m * a * b, "body.I_xx": m * ASSUMED["roll_radius"] ** 2,
                "body.track.front": ASSUMED["track"], "body.track.rear": ASSUMED["track"],
                "body.driver.x": 0.3 * a, "body.driver.y": 0.3, "body.middle.x": 0.0, "body.rear.x": -0.8 * b})
    for c in CORNERS:
        corner = lev.parameters(variant, k, "front" if c[0] == "F" else "rear")
        for key, value in corner.items():
            comp, name = key.split(".", 1)
            if comp == "car" and name != "m_b":
                out[f"{c}.{name}"] = value
            elif comp == "tire" and name != "F_static":
                out[f"{c}_tire.{name}"] = value
    return out


def vehicle(variant="3M", k=1.0) -> Vehicle:
    return full_vehicle("SplitCarrier" if variant == "3M" else "QuarterCar", False, parameters(variant, k))
