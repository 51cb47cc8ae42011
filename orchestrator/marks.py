"""The frequencies a ride engineer looks for on a spectrum: body and wheel-hop modes, wheelbase notches.

Estimated from a run's metadata (the models and parameter values of its system), per corner, on
the linear two- or three-mass corner of fmus.vehicles.modal; a corner that is not a built-in model
is left out.  These are marks to read a spectrum by, not the system's modes: a full vehicle's
pitch and roll, anti-roll bars and couplings between corners are not in them.

Wheelbase filtering: the rear axle sees the front's road wheelbase / speed later, so the heave
input (front + rear) / 2 vanishes at f = (2 n + 1) V / (2 L), n = 0, 1, ..."""

from __future__ import annotations

import math

import numpy as np

CORNER_MODELS = ("QuarterCar", "SplitCarrier", "LeafEquivalent")
F_RANGE = (0.5, 30.0)  # [Hz] the ride band the spectra are drawn over


def _value(meta: dict, component: str, name: str):
    """A parameter of a component: the run's value, else its model's default (None if unknown)."""
    key = f"{component}.{name}"
    if key in meta.get("parameters", {}):
        return meta["parameters"][key]
    model = meta.get("models", {}).get(component)
    try:
        import fmus

        return fmus.get(model)[name].start
    except Exception:
        return None


def _wheel_rate(meta: dict, corner: str, model: str) -> float | None:
    if model != "LeafEquivalent":
        return _value(meta, corner, "c_bw")
    from fmus.leaf_spring import parabolic_rate

    leaf = {k: _value(meta, corner, f"leaf.{k}") for k in ("rate", "E", "n", "width", "thickness", "span", "clamp",
                                                             "clamp_factor", "motion_ratio", "angle", "type")}
    rate = leaf["rate"] or 0.0
    if rate <= 0 and leaf["type"] == 1:
        rate = parabolic_rate(leaf["E"], leaf["n"], leaf["width"], leaf["thickness"], leaf["span"], leaf["clamp"],
                              leaf["clamp_factor"])
    return rate * leaf["motion_ratio"] ** 2 * math.cos(leaf["angle"]) ** 2 if rate > 0 else None


def _tire_of(meta: dict, corner: str) -> str | None:
    models = meta.get("models", {})
    for name in (f"{corner}_tire", "tire"):
        if models.get(name) == "Tire":
            return name
    return None


def corner_modes(meta: dict) -> dict:
    """corner -> (body, wheel-hop[, carrier]) undamped frequencies [Hz] of each built-in corner on
    its tire; a split carrier's second mode is its wheel hop, the third the carrier mode."""
    from fmus.vehicles.modal import natural_frequencies, quarter_car

    out = {}
    for corner, model in meta.get("models", {}).items():
        tire = _tire_of(meta, corner)
        if model not in CORNER_MODELS or tire is None:
            continue
        try:
            m_b = _value(meta, "body", "m") if corner == "car" else _value(meta, corner, "m_b")
            k, k_t, m_w = _wheel_rate(meta, corner, model), _value(meta, tire, "c_t"), _value(meta, corner, "m_w")
            if model == "SplitCarrier":
                c_aw = _value(meta, corner, "k") * (_value(meta, corner, "c_t") or k_t)
                M, _, K = quarter_car(m_b, m_w, k, 0.0, k_t, m_a=_value(meta, corner, "m_a"), c_aw=c_aw)
            else:
                M, _, K = quarter_car(m_b, m_w, k, 0.0, k_t)
            f, _ = natural_frequencies(M, K)
        except Exception:  # a parameter we cannot read: no mark rather than a wrong one
            continue
        out[corner] = tuple(float(x) for x in f)
    return out


def wheelbase_notches(meta: dict) -> list[float]:
    """Heave-input notches (2 n + 1) V / (2 L) inside F_RANGE for a full vehicle on a Road [Hz]."""
    if "VehicleBody" not in meta.get("models", {}).values() or "road" not in meta.get("models", {}):
        return []
    speed = _value(meta, "road", "speed")
    a, b = _value(meta, "body", "a"), _value(meta, "body", "b")
    wheelbase = _value(meta, "road", "wheelbase") or ((a or 0) + (b or 0))
    if not speed or not wheelbase:
        return []
    f = (2 * np.arange(6) + 1) * speed / (2 * wheelbase)
    return [float(x) for x in f if F_RANGE[0] <= x <= F_RANGE[1]][:3]


def frequencies(meta: dict) -> dict:
    """label -> frequency [Hz] to mark on a spectrum; corners with the same values are merged."""
    marks, seen = {}, {}
    for corner, modes in corner_modes(meta).items():
        key = tuple(round(f, 2) for f in modes)
        if key in seen:
            continue
        seen[key] = corner
        where = "" if corner == "car" else f" {corner}"
        for name, f in zip(("body", "wheel hop", "carrier mode"), modes):
            marks[f"{name}{where}"] = f
    for i, f in enumerate(wheelbase_notches(meta)):
        marks[f"wheelbase notch {i + 1}"] = f
    return marks
