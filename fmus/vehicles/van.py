"""The light commercial van of seed 000: leaf-spring corners as equivalent coil springs.

From seed 000: body natural frequencies 1.56 Hz front and 1.95 Hz rear (roll-off
test); front transverse single leaf on the lower control arm, rear longitudinal
parabolic leaf on a solid axle; wheel travel limits (bump-stops) +-50 mm front,
-50/+100 mm rear.  Seed 000's Tables 2 and 3 (its dimensions and masses) are not
in the text we have, so everything else is ASSUMED (typical of a 3.5 t class van),
and the two rates are tuned to the seed's frequencies by bench/tune_vehicles.py:
FRONT_LEAF_RATE (measured-rate form, with the leaf's motion ratio on the arm) and
REAR_LEAF_THICKNESS (parabolic geometry form).  The body's dynamic index is 1
(I_yy = m a b, assumed), so the front and rear ends oscillate independently and
each end's frequency is that of its corner; dampers are linear (seed 000 gives no
damper data)."""

from __future__ import annotations

from ..constants import G
from ..leaf_spring import Element, Suspension, parabolic_rate, transverse_coupling
from ..static_loads import static_parameters
from .layout import Vehicle, full_vehicle

SEED = {"f_front": 1.56, "f_rear": 1.95, "front_stops": (-0.05, 0.05), "rear_stops": (-0.05, 0.10)}

ASSUMED = {
    "m": 2200.0,  # sprung mass [kg]
    "a": 1.45, "b": 1.85,  # CG to front / rear axle [m] (3.3 m wheelbase, front-heavy)
    "I_xx": 1100.0,  # roll inertia [kg m2]
    "track_front": 1.70, "track_rear": 1.70,
    "m_w_front": 45.0, "m_w_rear": 70.0,  # unsprung mass per corner (rear: half the solid axle) [kg]
    "c_t": 250e3, "d_t": 50.0,  # light-truck tire [N/m, N s/m]
    "d_front": 4000.0, "d_rear": 4000.0,  # linear damping at the wheel [N s/m]
    "front_leaf_motion_ratio": 0.75,  # leaf end 0.30 m out on a 0.40 m lower arm (FRONT_GEOMETRY)
    "rear_leaf": {"E": 206e9, "n": 2, "width": 0.07, "span": 1.4, "clamp": 0.1, "clamp_factor": 0.5},
}

# tuned by `python bench/tune_vehicles.py` to SEED's frequencies
FRONT_LEAF_RATE = 136661.6  # [N/m] -> wheel rate 76.9 kN/m
REAR_LEAF_THICKNESS = 0.0162458  # [m] parabolic centre thickness -> 100.5 kN/m

# why the coil van's RMS differs from the leaf van's as it does (the study page's verdict)
LEAF_VS_COIL_CAUSE = ("the rear leaves' friction band is fitted to this number on road seed 1 (60 s); the run here is "
                      "shorter or on another road")

# front view geometry for the equivalent coil spring check (fmus.leaf_spring, `cosim leaf van-front`)
FRONT_GEOMETRY = Suspension(0.40, leaf=Element(0.30), spring=Element(0.28, top=(0.25, 0.50)),
                            load=ASSUMED["m"] * ASSUMED["b"] / (ASSUMED["a"] + ASSUMED["b"]) / 2 * G)
# rear: the coil spring stands on the axle, leaning 4.3 degrees inboard (seed 000's TLCS: spring axle to body)
REAR_GEOMETRY = Suspension(None, leaf=Element(0.50), spring=Element(0.45, top=(0.42, 0.40)),
                           load=ASSUMED["m"] * ASSUMED["a"] / (ASSUMED["a"] + ASSUMED["b"]) / 2 * G)


def parameters() -> dict:
    p = ASSUMED
    unsprung = {"FL": p["m_w_front"], "FR": p["m_w_front"], "RL": p["m_w_rear"], "RR": p["m_w_rear"]}
    out = static_parameters(p["m"], p["a"], p["b"], unsprung)
    out.update({"body.I_xx": p["I_xx"], "body.I_yy": p["m"] * p["a"] * p["b"],
                "body.track.front": p["track_front"], "body.track.rear": p["track_rear"],
                # the evaluation points where seed 000's accelerometers sit: on the body over the front and the
                # rear suspension (its Fig. 11 b, d; "driver" and "rear" here), and the body centre (its Fig. 14)
                "body.driver.x": p["a"], "body.driver.y": 0.0, "body.middle.x": 0.0, "body.rear.x": -p["b"],
                "body.rear.y": 0.0})
    leaf = p["rear_leaf"]
    for c in ("FL", "FR", "RL", "RR"):
        front = c[0] == "F"
        out[f"{c}.m_w"] = unsprung[c]
        out[f"{c}.d_bw"] = p["d_front"] if front else p["d_rear"]
        rebound, bump = SEED["front_stops"] if front else SEED["rear_stops"]
        out[f"{c}.stop.rebound"], out[f"{c}.stop.bump"] = rebound, bump
        if front:
            out[f"{c}.leaf.rate"] = FRONT_LEAF_RATE
            out[f"{c}.leaf.motion_ratio"] = p["front_leaf_motion_ratio"]
        else:
            out[f"{c}.leaf.rate"] = 0.0  # computed from the geometry
            out[f"{c}.leaf.type"] = 1
            out[f"{c}.leaf.thickness"] = REAR_LEAF_THICKNESS
            out.update({f"{c}.leaf.{k}": v for k, v in leaf.items()})
        out[f"{c}_tire.c_t"], out[f"{c}_tire.d_t"] = p["c_t"], p["d_t"]
    return out


def vehicle() -> Vehicle:
    return full_vehicle("LeafEquivalent", anti_roll_bars=False, parameters=parameters())


def wheel_rates() -> dict:
    """Each corner's leaf suspension rate at the wheel [N/m]: front leaf rate x motion ratio^2, rear the
    parabolic leaf's rate on the solid axle (motion ratio 1)."""
    leaf = ASSUMED["rear_leaf"]
    rear = parabolic_rate(leaf["E"], leaf["n"], leaf["width"], REAR_LEAF_THICKNESS, leaf["span"], leaf["clamp"],
                          leaf["clamp_factor"])
    front = FRONT_LEAF_RATE * ASSUMED["front_leaf_motion_ratio"] ** 2
    return {"FL": front, "FR": front, "RL": rear, "RR": rear}


# --------------------------------------------------------------------------- the study's two vans
# `leaf_vehicle()`: the van as seed 000 has it (systems/van_vehicle.toml): the front transverse single
# leaf on each lower arm (LeafSpring corners, motion ratio 0.75; a single leaf has no interleaf
# friction) coupled in roll by the leaf itself (front_arb, below), the rear solid axle on two longitudinal parabolic leaves with shackles and interleaf
# friction (SolidAxle).  `coil_vehicle()`: the same van with each leaf replaced by its equivalent coil
# spring by seed 000's method (systems/van_vehicle_coil.toml): the coil gives the suspension the leaf
# suspension's rate at the wheel at design, at the leaf's place (front: QuarterCar corners; rear: the
# SolidAxle with coil springs at the spring track), and the leaves' mass is gone with them (the coils'
# own mass is neglected).  `vehicle()` above stays the four-corner equivalent form (LeafEquivalent).

# FITTED to seed 000's RMS difference (the coil van -12.06 % against the leaf van at 60 km/h on class A)
# by `python bench/fit_van_friction.py`: the friction band F_c of each rear leaf; beta ASSUMED (a loop that
# closes within a few mm of stroke, the shape of Fancher et al.'s truck-spring loops, SAE 800905).  No
# measured value for a two-leaf parabolic spring of this size was available to us; F_c is 3.97 % of the
# static load on each leaf.  On road seeds 1-4 the fitted van's difference is -12.06 .. -10.87 % (sd 0.50 pp).
# (Refitted with the front transverse leaf's roll coupling wired: 187.5 N before, which now gives -12.02 %.)
REAR_FRICTION = {"F_c": 188.2, "beta": 0.002}  # [N, m]
LEAF_MASS = {"front": 5.0, "rear": 16.0}  # [kg] per spring side: ASSUMED front (transverse single leaf); rear
# from the parabolic geometry (2 leaves 70 mm x 1.4 m, mean thickness 2/3 of 16.2 mm, steel: 16.6 kg)
SHACKLE = {"leaf.camber": 0.05, "shackle.length": 0.12, "shackle.angle": 0.15}  # [m, m, rad] ASSUMED (rear)
REAR_AXLE = {"spring.track": 1.10, "damper.track": 1.30, "axle.I_xx": 50.0}  # [m, m, kg m2] ASSUMED

# The front transverse leaf is one leaf across the car (seed 000: "the middle part of the TLS is installed
# on the subframe with the upper and lower rubber gasket", its ends on the lower arms; its introduction
# credits the transverse leaf with "anti-body roll performance"), so besides its rate per side in bounce
# it couples the two front wheels in roll: a spring on the left-right travel difference of
# transverse_coupling(s, L) = s / L times the bounce wheel rate (fmus.leaf_spring; Euler-Bernoulli beam,
# the two mounts as simple supports, rigid vertically).  Wired as the front axle's anti-roll stiffness
# (`front_arb`, an AntiRollBar with its rate given).  ASSUMED: the mount spacing, 0.50 m (the mounts sit on
# the subframe between the lower arms' pivots, 0.90 m apart in FRONT_GEOMETRY; range 0 to 0.90 m); the
# span, 1.50 m, from FRONT_GEOMETRY (leaf ends 0.30 m out on 0.40 m arms reaching the 1.70 m track).
# Rubber gaskets that give vertically would lower the coupling; seed 000 gives no gasket rate.
FRONT_LEAF_MOUNT_SPACING = 0.50  # [m] ASSUMED, 0 .. 0.90


def front_leaf_span() -> float:
    """End-to-end span of the front transverse leaf [m]: between the leaf ends on the two lower arms."""
    arm = FRONT_GEOMETRY.arm_length
    return 2 * (ASSUMED["track_front"] / 2 - arm + FRONT_GEOMETRY.leaf.on_arm)


def front_leaf_roll_rate() -> float:
    """The front transverse leaf's rate on the left-right wheel travel difference [N/m]: s / L times its
    bounce wheel rate (0.50 / 1.50 x 76.87 kN/m = 25.62 kN/m), so the front roll rate per side is
    1 + 2 s / L = 1.67 times the bounce rate."""
    return transverse_coupling(FRONT_LEAF_MOUNT_SPACING, front_leaf_span()) * wheel_rates()["FL"]


def _leaf_share() -> float:
    from .. import leaf_element

    return leaf_element.RAYLEIGH_SHARE


def rear_leaf_rate() -> float:
    """The rear leaf's own rate [N/m] such that, through its shackle and with its preload, the rate at
    the spring seat at design is the tuned rear wheel rate (1.95 Hz body): k = (k_wheel - F0 delta'') / delta'^2."""
    from .. import leaf_element

    leaf = leaf_element.Leaf(0.0, ASSUMED["rear_leaf"]["span"], SHACKLE["leaf.camber"], SHACKLE["shackle.length"],
                             SHACKLE["shackle.angle"], LEAF_MASS["rear"], _leaf_share(), None)
    first, second = (float(x) for x in leaf_element.design_slopes(leaf))
    load = parameters()["RL.m_b"] * G
    return (wheel_rates()["RL"] - load / first * second) / first**2


def _axle_parameters(kind: str) -> dict:
    p, base = ASSUMED, parameters()
    share = _leaf_share()
    mass = LEAF_MASS["rear"] if kind == "leaf" else 0.0
    axle_m = 2 * p["m_w_rear"] - 2 * share * LEAF_MASS["rear"]  # the 70 kg corners less the leaves' shares
    out = {"m_b": base["RL.m_b"], "axle.m": axle_m, "wheel.track": p["track_rear"], "mount.track": p["track_rear"],
           "damper.d": p["d_rear"], "stop.rebound": SEED["rear_stops"][0], "stop.bump": SEED["rear_stops"][1],
           "leaf.span": p["rear_leaf"]["span"], "leaf.mass": mass, **REAR_AXLE}
    if kind == "leaf":
        out.update({"leaf.rate": rear_leaf_rate(), **SHACKLE, "friction.F_c": REAR_FRICTION["F_c"],
                    "friction.beta": REAR_FRICTION["beta"]})
    else:  # a coil spring: no camber (no shackle effect), no friction, the leaf's rate at the wheel
        out.update({"leaf.rate": wheel_rates()["RL"], "leaf.camber": 0.0, "shackle.angle": 0.0, "friction.F_c": 0.0})
    unsprung = axle_m + 2 * share * mass
    tire = (out["m_b"] + unsprung / 2) * G
    return {f"rear_axle.{k}": v for k, v in out.items()} | {"RL_tire.F_static": tire, "RR_tire.F_static": tire}


def _front_parameters(kind: str) -> dict:
    p, base = ASSUMED, parameters()
    ratio = p["front_leaf_motion_ratio"]
    leaf_unsprung = _leaf_share() * LEAF_MASS["front"] * ratio**2
    out = {}
    for c in ("FL", "FR"):
        common = {"m_b": base[f"{c}.m_b"], "d_bw": p["d_front"], "stop.rebound": SEED["front_stops"][0],
                  "stop.bump": SEED["front_stops"][1]}
        if kind == "leaf":  # the 45 kg corner holds the leaf's unsprung share
            common.update({"m_w": p["m_w_front"] - leaf_unsprung, "leaf.rate": FRONT_LEAF_RATE,
                           "leaf.motion_ratio": ratio, "leaf.mass": LEAF_MASS["front"], "leaf.camber": 0.0,
                           "shackle.angle": 0.0, "friction.F_c": 0.0})  # no shackle: the leaf end sits on the arm
            unsprung = p["m_w_front"]
        else:
            common.update({"m_w": p["m_w_front"] - leaf_unsprung, "c_bw": wheel_rates()[c]})
            unsprung = p["m_w_front"] - leaf_unsprung
        out.update({f"{c}.{k}": v for k, v in common.items()})
        out[f"{c}_tire.F_static"] = (base[f"{c}.m_b"] + unsprung) * G
    return out


def _study_parameters(kind: str) -> dict:
    base = parameters()
    out = {k: v for k, v in base.items() if k.startswith("body.")}
    for c in ("FL", "FR", "RL", "RR"):
        out[f"{c}_tire.c_t"], out[f"{c}_tire.d_t"] = base[f"{c}_tire.c_t"], base[f"{c}_tire.d_t"]
    if kind == "leaf":  # the transverse leaf's roll coupling, on the travel difference at the wheels
        out |= {"front_arb.rate": front_leaf_roll_rate(), "front_arb.track": ASSUMED["track_front"]}
    return out | _front_parameters(kind) | _axle_parameters(kind)


def leaf_vehicle() -> Vehicle:
    """The van on its leaf springs (the study's and systems/van_vehicle.toml's): `front_arb` is the front
    transverse leaf's roll coupling (front_leaf_roll_rate), the rear solid axle has no bar."""
    return full_vehicle("LeafSpring", anti_roll_bars=True, parameters=_study_parameters("leaf"),
                        solid_axles=("rear",))


def equivalent_coil_vehicle() -> Vehicle:
    """The van on the leaves' equivalent coil springs (the study's and systems/van_vehicle_coil.toml's).
    Seed 000's method matches the suspension rate in parallel wheel travel only, so two front coils do not
    keep the transverse leaf's roll coupling: this van has none (front roll rate per side 1 / 1.67 of the
    leaf van's)."""
    return full_vehicle("QuarterCar", anti_roll_bars=False, parameters=_study_parameters("coil"),
                        solid_axles=("rear",))
