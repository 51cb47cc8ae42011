"""Leaf springs as they are and solid axles (issue 24): the interleaf friction element's loop against
its closed forms, the LeafSpring corner's rate against the shackle's hand formula, the SolidAxle
under a VehicleBody against hand-written mass, damping and stiffness matrices, both at rest on a
flat road, their parameter ranges, `cosim leaf van-front` against a hand calculation, LeafEquivalent's
friction as LeafSpring's, and the van's front transverse leaf in roll against the hand rates and the beam."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from fmi_helpers import Instance
from linear_fmus import MESystem
from shared_fmus import fmu, fmus_of

from cosim import Model, export
from cosim.analysis import linearize
from cosim.analysis.modes import modes
from cosim.errors import FMUError
from fmus.errors import ParameterError
from cosim.systems import build, load_system, resolve
from fmus import interleaf_friction, leaf_spring
from fmus.constants import G
from fmus.vehicles import modal, van
from fmus.vehicles.layout import full_vehicle
from orchestrator.systems import vehicle_system

SHARE = 17 / 35


@pytest.fixture(scope="module")
def paths():
    """name -> FMU of each model, from the shared export cache (shared_fmus.py)."""
    return fmus_of(("LeafSpring", "SolidAxle", "VehicleBody", "Tire", "QuarterCar"))


# ----------------------------------------------------------------- the friction element

def _loop_model():
    """The element alone, driven by a prescribed stroke x = X sin(w t); W integrates F dx."""
    m = Model("FrictionLoop", "interleaf friction element on a prescribed sine stroke")
    X = m.parameter("X", 0.003, unit="m", min=0.0, max=1.0, description="stroke amplitude")
    w = m.parameter("w", 2 * math.pi, unit="rad/s", min=0.0, max=1e3, description="stroke frequency")
    rate = X * w * sp.cos(w * m.time)
    m.output("x", X * sp.sin(w * m.time), unit="m", description="stroke")
    pars = interleaf_friction.parameters(m, F_c=150.0, beta=0.002)
    F = interleaf_friction.declare_state(m, pars, rate)
    W = m.state("W", unit="J", nominal=1.0, description="work of the friction force")
    m.derivative(W, F * rate)
    return m


@pytest.fixture(scope="module")
def loop_fmu(fmu_dir):
    return export(_loop_model(), fmu_dir).path


def _run_loop(path, X, cycles=5, n=4000, **start):
    inst = Instance(path, "CS", start_values={"X": X, **start}).start()
    h = 1.0 / n  # one cycle per second
    rows = [(0.0, inst.get("x"), inst.get("friction.F"), inst.get("W"))]
    for k in range(cycles * n):
        inst.step(k * h, h)
        t = (k + 1) * h
        rows.append((t, inst.get("x"), inst.get("friction.F"), inst.get("W")))
    inst.free()
    return np.array(rows)


@pytest.mark.parametrize("X", [0.003, 0.02])
def test_friction_loop_has_the_exponential_envelope_closed_forms(loop_fmu, X):
    """Steady loop of the exported element on a +-X stroke (F_c 150 N, beta 2 mm), fifth cycle:
    force at the stroke end F_c tanh(X/beta), energy per cycle 4 F_c (X - beta tanh(X/beta)),
    slope just after the reversal (F_c + F_end)/beta, each within 1e-6 (measured ~1e-11), the unloading
    branch -F_c + (F_c + F_end) exp(-(X - x)/beta) within 1e-6 F_c; |F| < F_c throughout
    (saturation at the sliding force: within 1e-4 of it at X = 10 beta)."""
    F_c, beta, n = 150.0, 0.002, 4000
    r = _run_loop(loop_fmu, X, n=n)
    t, x, F, W = r.T
    end = 4 * n + n // 4  # x = +X in the fifth cycle
    assert x[end] == pytest.approx(X, rel=1e-9)
    assert F[end] == pytest.approx(interleaf_friction.end_force(F_c, beta, X), rel=1e-6)
    assert W[5 * n] - W[4 * n] == pytest.approx(interleaf_friction.energy_per_cycle(F_c, beta, X), rel=1e-6)
    assert np.max(np.abs(F)) < F_c
    if X / beta >= 10:
        assert F[end] == pytest.approx(F_c, rel=1e-4)
    k = end + 40  # just after the reversal: the stroke has come back by 0.2 % of X
    back = x[end] - x[k]
    slope = (F[end] - F[k]) / back
    # the secant of the exponential branch over `back`, whose tangent at the reversal is the stiffness
    secant = interleaf_friction.reversal_stiffness(F_c, beta, X) * beta / back * (1 - math.exp(-back / beta))
    assert slope == pytest.approx(secant, rel=1e-6)
    # the whole unloading branch, +X to -X: F = -F_c + (F_c + F_end) exp(-(X - x) / beta)
    branch = slice(end, end + n // 2 + 1)
    closed = -F_c + (F_c + F[end]) * np.exp(-(X - x[branch]) / beta)
    assert np.max(np.abs(F[branch] - closed)) < 1e-6 * F_c


def test_friction_loop_area_grows_as_coulomb_friction_minus_the_rounding(loop_fmu):
    """W(X) = 4 F_c (X - beta tanh(X/beta)): at X >> beta the Coulomb 4 F_c X less 4 F_c beta;
    the element's measured loops at 3 and 20 mm differ by 4 F_c (17 mm - beta (tanh 10 - tanh 1.5))."""
    F_c, beta, n = 150.0, 0.002, 4000
    small, large = (_run_loop(loop_fmu, X, n=n) for X in (0.003, 0.02))
    dW = (large[5 * n, 3] - large[4 * n, 3]) - (small[5 * n, 3] - small[4 * n, 3])
    assert dW == pytest.approx(4 * F_c * (0.017 - beta * (math.tanh(10) - math.tanh(1.5))), rel=1e-6)



def _driven_corner(path, start, stop_time=2.0, h=1e-3):
    """A corner FMU alone: its mount moved 20 mm at 2 Hz, a 3 kN tire-force swing at 1.5 Hz."""
    from fmpy import simulate_fmu

    t = np.arange(0.0, stop_time + h / 2, h)
    signal = np.zeros(len(t), dtype=[("time", float), ("mount.z", float), ("mount.v", float), ("tire.F", float)])
    w = 2 * np.pi * 2.0
    signal["time"], signal["mount.z"], signal["mount.v"] = t, 0.02 * np.sin(w * t), 0.02 * w * np.cos(w * t)
    signal["tire.F"] = (start["m_b"] + start["m_w"]) * G + 3000 * np.sin(2 * np.pi * 1.5 * t)
    res = simulate_fmu(str(path), fmi_type="CoSimulation", stop_time=stop_time, step_size=h, output_interval=h,
                       start_values=start, input=signal, output=["mount.F", "travel"])
    return res["mount.F"], res["travel"]


def test_leaf_equivalent_and_leaf_spring_carry_the_one_friction_element(paths):
    """LeafEquivalent's friction is fmus/interleaf_friction.py's, at the leaf as in LeafSpring: with the
    LeafSpring reduced to a plain spring (no leaf mass, no camber, vertical 10 m shackle) both corners on
    the same drive (motion ratio 0.75, a 300 N band over 2 mm) give the same mount.F within 1 N (the
    shackle's residual u^2 term is below 0.1 N at these strokes), while the friction itself moves it by
    over 100 N (LeafEquivalent with the band at 0)."""
    equivalent = fmu("LeafEquivalent")
    common = {"m_b": 483.5, "m_w": 60.0, "d_bw": 3000.0, "leaf.rate": 100e3, "leaf.motion_ratio": 0.75,
              "friction.F_c": 300.0, "friction.beta": 0.002}
    F_leaf, travel_leaf = _driven_corner(paths["LeafSpring"], {**common, "leaf.mass": 0.0, "leaf.camber": 0.0,
                                                               "shackle.angle": 0.0, "shackle.length": 10.0})
    F_eq, travel_eq = _driven_corner(equivalent, common)
    F_free, _ = _driven_corner(equivalent, {**common, "friction.F_c": 0.0})
    assert np.max(np.abs(travel_eq)) > 0.01  # the strokes are many beta long: the band slides
    assert np.max(np.abs(F_eq - F_leaf)) < 1.0
    assert np.max(np.abs(F_eq - F_free)) > 100.0

# ----------------------------------------------------------------- the LeafSpring corner

def _design_slopes(camber, span, length, angle):
    """delta'(0), delta''(0) of the shackled leaf written out (docstring of fmus/leaf_element.py)."""
    du = 16 * camber / (3 * span)
    first = 1 - math.tan(angle) * du / 2
    second = -(du**2 / (length * math.cos(angle) ** 3) - math.tan(angle) * 16 / (3 * span)) / 2
    return first, second


def test_leaf_corner_rate_follows_the_shackle_by_virtual_work(paths):
    """LeafSpring's design wheel rate = MR^2 (k delta'(0)^2 + F0 delta''(0)), F0 = m_b g / (MR delta'(0)),
    and the slope of its static force over +-0.1 mm of travel equals it (1e-6): the shackle at
    0.3 rad on a 60 mm camber lowers the rate by a few per cent; over -50..+100 mm the force is
    (F0 + k delta) delta' MR and the rate MR^2 (k delta'^2 + F_leaf delta''), delta = y - z_e/2 written
    out (1e-12, 1e-6), rising 21 % from design to +100 mm; camber 0 on a vertical shackle gives k MR^2."""
    start = {"leaf.rate": 120e3, "leaf.camber": 0.06, "leaf.span": 1.3, "shackle.length": 0.1,
             "shackle.angle": 0.3, "leaf.motion_ratio": 0.9, "m_b": 500.0}
    first, second = _design_slopes(0.06, 1.3, 0.1, 0.3)
    F0 = 500.0 * G / (0.9 * first)
    expected = 0.9**2 * (120e3 * first**2 + F0 * second)
    inst = Instance(paths["LeafSpring"], "ME", start_values=start).start()
    assert inst.get("wheel_rate") == pytest.approx(expected, rel=1e-12)
    assert abs(expected / (120e3 * 0.81) - 1) > 0.01  # the shackle matters here
    forces = []
    for z in (-1e-4, 1e-4):
        inst.set("mount.z", -z)  # travel = hub.z - mount.z = z, the hub at rest
        forces.append(inst.get("mount.F"))
    assert (forces[1] - forces[0]) / 2e-4 == pytest.approx(expected, rel=1e-6)
    # over the stop-to-stop travel: the leaf deflects delta = y - z_e/2 as the shackle swings (stops off)
    inst.free()
    inst = Instance(paths["LeafSpring"], "ME", start_values={**start, "stop.c": 0.0}).start()
    c0, L, l_s, th = 0.06, 1.3, 0.1, 0.3
    rates = []
    for s in (-0.05, 0.0, 0.05, 0.1):
        y = 0.9 * s
        u, du, ddu = 8 * (c0**2 - (c0 - y) ** 2) / (3 * L), 16 * (c0 - y) / (3 * L), -16 / (3 * L)
        bend = 1 / (l_s * math.cos(th) ** 3)
        z_e = math.tan(th) * u + bend * u**2 / 2
        slope = 1 - (math.tan(th) + bend * u) * du / 2
        curve = -(bend * du**2 + (math.tan(th) + bend * u) * ddu) / 2
        leaf_F = F0 + 120e3 * (y - z_e / 2)
        inst.set("mount.z", -s)
        assert inst.get("mount.F") == pytest.approx(leaf_F * slope * 0.9, rel=1e-12)
        forces = []
        for dz in (-1e-5, 1e-5):
            inst.set("mount.z", -s - dz)
            forces.append(inst.get("mount.F"))
        rates.append((forces[1] - forces[0]) / 2e-5)
        assert rates[-1] == pytest.approx(0.81 * (120e3 * slope**2 + leaf_F * curve), rel=1e-6)
    assert max(rates) / min(rates) > 1.1  # the shackle's swing changes the rate by more than 10 % here
    inst.free()
    flat = Instance(paths["LeafSpring"], "CS", start_values={**start, "leaf.camber": 0.0, "shackle.angle": 0.0}).start()
    assert flat.get("wheel_rate") == pytest.approx(120e3 * 0.81, rel=1e-12)
    assert flat.get("m_unsprung") == pytest.approx(flat.get("m_w") + SHARE * 16.0 * 0.81, rel=1e-12)
    flat.free()


def test_leaf_parameters_out_of_range_are_refused_naming_variable_and_range(paths):
    for model, name, value in (("LeafSpring", "leaf.unsprung_share", 1.5), ("SolidAxle", "friction.beta", 0.0),
                               ("SolidAxle", "spring.track", -1.0)):
        inst = Instance(paths[model], "CS")
        with pytest.raises(FMUError):
            inst.set(name, value)
        assert f"'{name}' = " in inst.log and "is outside its allowed range" in inst.log
        inst.free()
    # a shackle steep enough to make the leaf deflect against its travel: refused at initialization
    inst = Instance(paths["LeafSpring"], "CS", start_values={"shackle.angle": 1.2, "leaf.camber": 0.5, "leaf.span": 0.3})
    with pytest.raises(FMUError):
        inst.start()
    assert "'leaf.slope_at_design' = " in inst.log and "is outside its allowed range [0.1, 10]" in inst.log
    inst.free()


# ----------------------------------------------------------------- the solid axle

TRACK = {"wheel": 1.80, "spring": 1.10, "damper": 1.40, "body": 1.60}
BODY = {"m": 2200.0, "a": 1.45, "b": 1.85, "I_xx": 1100.0, "I_yy": 4200.0}
AXLE = {"axle.m": 120.0, "axle.I_xx": 45.0, "leaf.rate": 100e3, "leaf.camber": 0.06, "leaf.span": 1.4,
        "shackle.length": 0.1, "shackle.angle": 0.2, "leaf.mass": 16.0, "friction.F_c": 150.0,
        "friction.beta": 0.003, "damper.d": 3000.0, "arb.rate": 30e3}
TIRE = {"c_t": 250e3, "d_t": 50.0}


def _axle_vehicle():
    m, a, b = BODY["m"], BODY["a"], BODY["b"]
    p = {f"body.{k}": v for k, v in BODY.items()}
    p.update({"body.track.front": TRACK["body"], "body.track.rear": TRACK["body"]})
    unsprung = AXLE["axle.m"] + 2 * SHARE * AXLE["leaf.mass"]
    for axle, corners, m_b in (("front", ("FL", "FR"), m * b / (a + b) / 2), ("rear", ("RL", "RR"), m * a / (a + b) / 2)):
        p.update({f"{axle}_axle.{k}": v for k, v in AXLE.items()})
        p.update({f"{axle}_axle.m_b": m_b, f"{axle}_axle.wheel.track": TRACK["wheel"],
                  f"{axle}_axle.spring.track": TRACK["spring"], f"{axle}_axle.damper.track": TRACK["damper"],
                  f"{axle}_axle.mount.track": TRACK["body"]})
        for c in corners:
            p.update({f"{c}_tire.{k}": v for k, v in TIRE.items()})
            p[f"{c}_tire.F_static"] = (m_b + unsprung / 2) * G
    return full_vehicle(parameters=p, solid_axles=("front", "rear"))


def _hand_matrices():
    """M, C, K of q = [z, pitch, roll, z_f, roll_f, z_r, roll_r], written out: a body point (x, y)
    moves z - x pitch + y roll, an axle point y moves z_axle + y roll_axle; each spring (at
    +-spring track / 2) has the rate k delta'^2 + F0 delta'' + (F_c / beta) delta'^2 of the leaf, its
    shackle and its friction element at rest; dampers at +-damper track / 2, tires at +-wheel
    track / 2, the bar k_phi on axle roll - body roll."""
    m, a, b = BODY["m"], BODY["a"], BODY["b"]
    M = np.diag([m, BODY["I_yy"], BODY["I_xx"], 0, 0, 0, 0]).astype(float)
    K, C = np.zeros((7, 7)), np.zeros((7, 7))
    first, second = _design_slopes(AXLE["leaf.camber"], AXLE["leaf.span"], AXLE["shackle.length"], AXLE["shackle.angle"])
    leaf_mass = SHARE * AXLE["leaf.mass"]
    for i, x, m_b in ((3, a, m * b / (a + b) / 2), (5, -b, m * a / (a + b) / 2)):
        M[i, i] = AXLE["axle.m"] + 2 * leaf_mass
        M[i + 1, i + 1] = AXLE["axle.I_xx"] + 2 * leaf_mass * (TRACK["spring"] / 2) ** 2
        F0 = m_b * G / first
        k = AXLE["leaf.rate"] * first**2 + F0 * second + AXLE["friction.F_c"] / AXLE["friction.beta"] * first**2
        for sign in (1, -1):
            def relative(y):  # axle point minus body point at (x, y)
                g = np.zeros(7)
                g[:3] = [-1.0, x, -y]
                g[i], g[i + 1] = 1.0, y
                return g
            gs, gd = relative(sign * TRACK["spring"] / 2), relative(sign * TRACK["damper"] / 2)
            K += k * np.outer(gs, gs)
            C += AXLE["damper.d"] * np.outer(gd, gd)
            e = np.zeros(7)
            e[i], e[i + 1] = 1.0, sign * TRACK["wheel"] / 2
            K += TIRE["c_t"] * np.outer(e, e)
            C += TIRE["d_t"] * np.outer(e, e)
        h = np.zeros(7)
        h[2], h[i + 1] = -1.0, 1.0
        K += AXLE["arb.rate"] * np.outer(h, h)
    return M, C, K


@pytest.fixture(scope="module")
def axle_linear():
    system = vehicle_system(_axle_vehicle(), evaluation=False, stop_time=1.0)
    return linearize(resolve(build(system)))


def test_solid_axles_under_a_body_have_the_modes_of_the_hand_written_matrices(axle_linear):
    """VehicleBody on a front and a rear SolidAxle (leaf springs with shackle, friction and unsprung
    leaf mass, springs, dampers, tires and bar at four different tracks) linearized by
    cosim.analysis: every damped frequency and damping ratio equals the 7-DOF hand-written model's
    within 1e-6 relative; the friction states only add zero eigenvalues (no modes)."""
    M, C, K = _hand_matrices()
    n = 7
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    lam = np.linalg.eigvals(A)
    lam = sorted(lam[lam.imag > 0], key=abs)
    found = modes(axle_linear)
    assert len(found) == 7 and axle_linear.A.shape == (18, 18)
    for mode, z in zip(found, lam):
        assert mode.frequency_hz == pytest.approx(z.imag / (2 * np.pi), rel=1e-6)
        assert mode.undamped_hz == pytest.approx(abs(z) / (2 * np.pi), rel=1e-6)
        assert mode.damping_ratio == pytest.approx(-z.real / abs(z), rel=1e-6)
    names = {mode.name for mode in found}
    assert {"front axle bounce", "rear axle bounce", "front axle roll", "rear axle roll"} <= names


def test_modal_vehicle_with_axles_is_the_hand_written_model():
    """fmus.vehicles.modal.vehicle_with_axles (the numpy oracle studies use) gives the hand-written
    M, C, K above to rounding, and names the axle DOFs as cosim modes does."""
    first, _ = _design_slopes(AXLE["leaf.camber"], AXLE["leaf.span"], AXLE["shackle.length"], AXLE["shackle.angle"])
    m, a, b = BODY["m"], BODY["a"], BODY["b"]
    M0, C0, K0 = _hand_matrices()
    axles = {}
    for name, m_b in (("front", m * b / (a + b) / 2), ("rear", m * a / (a + b) / 2)):
        _, second = _design_slopes(AXLE["leaf.camber"], AXLE["leaf.span"], AXLE["shackle.length"], AXLE["shackle.angle"])
        k = (AXLE["leaf.rate"] * first**2 + m_b * G / first * second
             + AXLE["friction.F_c"] / AXLE["friction.beta"] * first**2)
        share = SHARE * AXLE["leaf.mass"]
        axles[name] = modal.SolidAxle(k, AXLE["damper.d"], AXLE["axle.m"] + 2 * share,
                                      AXLE["axle.I_xx"] + 2 * share * (TRACK["spring"] / 2) ** 2, TIRE["c_t"],
                                      TRACK["wheel"], TRACK["spring"], TRACK["damper"], AXLE["arb.rate"], TIRE["d_t"])
    M, C, K, dof = modal.vehicle_with_axles(m, BODY["I_xx"], BODY["I_yy"], a, b, TRACK["body"], TRACK["body"], axles)
    for got, hand in ((M, M0), (C, C0), (K, K0)):
        np.testing.assert_allclose(got, hand, rtol=1e-12, atol=1e-9 * np.max(np.abs(hand)))
    assert dof[3:] == ("front axle bounce", "front axle roll", "rear axle bounce", "rear axle roll")


def test_solid_axle_vehicle_and_leaf_corners_start_at_rest(paths):
    """On a flat road every derivative of the wired FMUs is below 1e-9: the solid-axle vehicle above
    (leaf preloads at spring track, leaf mass shares, friction at 0) and the van on LeafSpring corners."""
    for v in (_axle_vehicle(), _leaf_van()):
        inputs = [k for pair in v.road_inputs.values() for k in pair]
        system = MESystem(paths, v.components, v.connections, v.parameters, inputs)
        dx = system.rhs(np.zeros(system.size), np.zeros(len(inputs)))
        system.free()
        assert system.size >= 18 and np.max(np.abs(dx)) < 1e-9


def _leaf_van():
    """The seed 000 van with its LeafEquivalent corners' parameters on LeafSpring corners."""
    p = van.parameters()
    for c in ("FL", "FR", "RL", "RR"):
        for key in [k for k in p if k.startswith(f"{c}.leaf.") and k not in (f"{c}.leaf.rate", f"{c}.leaf.motion_ratio")]:
            del p[key]
        if c[0] == "R":
            p[f"{c}.leaf.rate"] = 100.519e3
        p[f"{c}.friction.F_c"] = 100.0
        p[f"{c}.m_w"] -= SHARE * 16.0 * p.get(f"{c}.leaf.motion_ratio", 1.0) ** 2
    return full_vehicle("LeafSpring", parameters=p)


# ----------------------------------------------------------------- cosim leaf

def test_cosim_leaf_van_front_equals_the_hand_calculation(capsys):
    """Van front corner by hand: leaf end 0.30 m out on the 0.40 m arm, MR 0.75, leaf 136.6616 N/mm:
    leaf wheel rate 136.6616 x 0.75^2 = 76.872 N/mm (the ratio once, not 0.75^4 = 43.2 N/mm).  The coil
    spring from its lower seat 0.28 m out on the arm to (0.25, 0.50) m: D0 = |(-0.03, 0.50)|,
    delta'(0) = h r / (D0 R), delta''(0) = -(r a - (h r / D0)^2) / (D0 R^2) (r 0.28, a 0.25, h 0.50,
    R 0.40), preload F0 = W / delta'(0), W the corner's sprung weight; equivalent coil rate
    (k_wheel - F0 delta''(0)) / delta'(0)^2."""
    from orchestrator.cli import main

    k_leaf, R, r_leaf = 136661.6, 0.40, 0.30
    k_wheel = k_leaf * (r_leaf / R) ** 2
    assert k_wheel == pytest.approx(76.8722e3, rel=1e-5)
    r, a_top, h = 0.28, 0.25, 0.50
    D0 = math.hypot(a_top - r, h)
    d1 = h * r / (D0 * R)
    d2 = -(r * a_top - (h * r / D0) ** 2) / (D0 * R**2)
    W = 2200.0 * 1.85 / 3.3 / 2 * G
    k_coil = (k_wheel - W / d1 * d2) / d1**2
    assert main(["leaf", "van-front"]) == 0
    out = capsys.readouterr().out
    head = out.splitlines()[0]
    assert "leaf wheel rate 76.872 N/mm" in head and "leaf motion ratio 0.750" in head
    assert f"equivalent coil spring {k_coil / 1e3:.3f} N/mm" in head
    assert f"installed motion ratio {d1:.4f}" in head
    design = [line for line in out.splitlines() if line.split()[:1] == ["0.0"]][0].split()
    assert float(design[1]) == pytest.approx(k_wheel / 1e3, abs=1e-3)


def test_solid_axle_mounts_are_the_body_track():
    """full_vehicle gives a solid axle the body's track of its axle as mount.track, and refuses
    another value naming both parameters."""
    v = full_vehicle(parameters={"body.track.rear": 1.85}, solid_axles=("rear",))
    assert v.parameters["rear_axle.mount.track"] == 1.85
    assert v.travel("RL") == "rear_axle.left.travel" and v.travel("FL") == "FL.travel"
    with pytest.raises(ParameterError, match=r"rear_axle.mount.track.*body.track.rear = 1.85"):
        full_vehicle(parameters={"body.track.rear": 1.85, "rear_axle.mount.track": 1.7}, solid_axles=("rear",))


def _beam_end_deflections(span, spacing, elements=4, EI=1.0):
    """End deflections of a free-free beam on two pin supports at +-spacing/2 under unit end loads,
    both up (bounce) and opposite (roll): Euler-Bernoulli finite elements (cubic Hermite), ``elements``
    per overhang and between the mounts."""
    x = np.concatenate([np.linspace(-span / 2, -spacing / 2, elements + 1)[:-1],
                        np.linspace(-spacing / 2, spacing / 2, elements + 1)[:-1],
                        np.linspace(spacing / 2, span / 2, elements + 1)])
    n = len(x)
    K = np.zeros((2 * n, 2 * n))
    for i in range(n - 1):
        h = x[i + 1] - x[i]
        k = EI / h**3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                                  [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
        idx = [2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3]
        K[np.ix_(idx, idx)] += k
    fixed = [2 * elements, 4 * elements]  # the nodes at the mounts
    free = [d for d in range(2 * n) if d not in fixed]
    out = []
    for right in (1.0, -1.0):
        f = np.zeros(2 * n)
        f[0], f[2 * (n - 1)] = 1.0, right
        u = np.zeros(2 * n)
        u[free] = np.linalg.solve(K[np.ix_(free, free)], f[free])
        out.append(u[0])
    return out


@pytest.mark.parametrize("span, spacing", [(1.5, 0.5), (1.2, 0.2), (1.0, 0.6)])
def test_transverse_leaf_roll_coupling_is_mount_spacing_over_span(span, spacing):
    """A transverse leaf on two centre mounts, by beam finite elements: the per-side rate in roll
    over that in bounce is 1 + 2 s / L, i.e. the coupling leaf_spring.transverse_coupling = s / L
    (within 1e-9: cubic elements are exact for end-loaded beams)."""
    bounce, roll = _beam_end_deflections(span, spacing)
    coupling = ((1 / roll) / (1 / bounce) - 1) / 2
    assert coupling == pytest.approx(leaf_spring.transverse_coupling(spacing, span), rel=1e-9)
    a = (span - spacing) / 2
    assert bounce == pytest.approx(a**2 * spacing / 2 + a**3 / 3, rel=1e-9)
    with pytest.raises(ParameterError, match="mount spacing"):
        leaf_spring.transverse_coupling(span, span)


def test_van_front_transverse_leaf_rolls_as_the_beam_with_the_hand_rates(paths):
    """The shipped leaf van's front (systems/van_vehicle.toml: FL, FR LeafSpring corners and front_arb, the
    leaf's roll coupling) against the hand calculation and the beam: leaf 136.6616 N/mm at its end, motion
    ratio 0.75, so 76.872 N/mm per wheel in bounce; span 2 (0.85 - 0.40 + 0.30) = 1.50 m, mounts 0.50 m
    apart (assumed), coupling 0.50 / 1.50 x 76.872 = 25.624 N/mm on the travel difference, 74.05 kN m/rad
    of roll stiffness at the 1.70 m track; per wheel in roll (1 + 2 x 0.5/1.5) x 76.872 = 128.12 N/mm,
    the beam finite elements' roll / bounce ratio of that leaf.  Measured on the FMUs' forces at +-1 mm of
    wheel travel (the flat front leaf's residual shackle term is below 1e-6 of that), within 1e-5."""
    system = load_system(Path(__file__).resolve().parent.parent / "systems" / "van_vehicle.toml")
    front = ("FL", "FR", "front_arb")
    params = {f"{c}.{k}": v for c in front for k, v in system.components[c].parameters.items()}
    links = [(c.start, c.end) for c in system.connections
             if c.start.split(".")[0] in front and c.end.split(".")[0] in front]
    inputs = [f"{c}.{v}" for c in ("FL", "FR") for v in ("mount.z", "mount.v", "tire.F")]
    models = {c: system.components[c].model for c in front}
    arb_path = fmu("AntiRollBar")
    corners = MESystem({**paths, "AntiRollBar": arb_path}, models, links, params, inputs)
    hub = [corners.state_names.index(f"{c}.hub.z") for c in ("FL", "FR")]

    def forces(left, right):
        x = np.zeros(corners.size)
        x[hub[0]], x[hub[1]] = left, right
        corners.rhs(x, np.zeros(len(inputs)))
        return corners.get("FL.mount.F"), corners.get("FR.mount.F")

    s = 1e-3
    rest = forces(0.0, 0.0)[0]
    bounce = (forces(s, s)[0] - rest) / s
    roll = (forces(s, -s)[0] - rest) / s
    k_phi = corners.get("front_arb.k_phi")
    corners.free()
    k_wheel = 136661.6 * 0.75**2
    span, spacing, track = 2 * (0.85 - 0.40 + 0.30), 0.50, 1.70
    assert bounce == pytest.approx(k_wheel, rel=1e-5)
    assert roll == pytest.approx((1 + 2 * spacing / span) * k_wheel, rel=1e-5)
    assert k_phi == pytest.approx(spacing / span * k_wheel * track**2, rel=1e-9)
    fe_bounce, fe_roll = _beam_end_deflections(span, spacing)
    assert roll / bounce == pytest.approx(fe_bounce / fe_roll, rel=1e-5)
