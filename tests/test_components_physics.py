"""Component library physics (issue 3): split carrier vs the three-mass matrices, LEV 2M vs 3M,
vehicle body kinematics and statics, van free decay, bus modes, leaf-spring equivalence."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from linear_fmus import MESystem
from scipy.optimize import curve_fit
from shared_fmus import fmus_of

import fmus
from cosim.modeling.reference import Monolithic, t
from cosim.simulation.algorithms import Jacobi
from cosim.simulation.simulate import simulate
from cosim.systems import System
from fmus import leaf_spring
from fmus.constants import G
from fmus.vehicles import bus, layout, lev, modal, van

MODELS = ("QuarterBody", "QuarterCar", "Tire", "SplitCarrier", "LeafEquivalent", "VehicleBody", "AntiRollBar")


@pytest.fixture(scope="module")
def paths():
    """name -> FMU of each model, from the shared export cache (shared_fmus.py)."""
    return fmus_of(MODELS)


def _linear(paths, vehicle, extra=None):
    """A and B (road z, dz of the tire) of the exported FMUs wired as ``vehicle``, at equilibrium."""
    inputs = [k for pair in vehicle.road_inputs.values() for k in pair]
    system = MESystem(paths, vehicle.components, vehicle.connections, {**vehicle.parameters, **(extra or {})}, inputs)
    A, B = system.linearize(np.zeros(len(inputs)))
    names = system.state_names
    system.free()
    return A, B, names


def _frequencies(A):
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 1e-6]
    return np.sort(lam.imag) / (2 * np.pi), lam[np.argsort(lam.imag)]


def _response(A, B, names, state, freqs):
    """Complex amplitude of ``state`` per unit road displacement (z and dz = s z fed together)."""
    i = names.index(state)
    out = []
    for f in freqs:
        s = 2j * np.pi * f
        out.append(np.linalg.solve(s * np.eye(len(A)) - A, B[:, 0] + s * B[:, 1])[i])
    return np.array(out)


# ----------------------------------------------------------------- split carrier

def _three_mass(p):
    return modal.quarter_car(p["car.m_b"], p["car.m_w"], p["car.c_bw"], p["car.d_bw"], p["tire.c_t"], p["tire.d_t"],
                             m_a=p["car.m_a"], c_aw=p["car.k"] * p["car.c_t"], d_aw=p["car.d_aw"])


def test_split_carrier_eigenfrequencies_and_response_equal_the_three_mass_matrices(paths):
    """Exported QuarterBody + SplitCarrier + Tire, linearized at rest by central differences of
    the FMUs' derivatives, against numpy's three-mass M, C, K: each damped eigenfrequency and
    damping ratio, and |body acceleration / road| at 0.5-30 Hz, within 0.5 % (they agree to ~1e-7)."""
    v = lev.vehicle("3M", k=1.0)
    A, B, names = _linear(paths, v)
    M, C, K = _three_mass(v.parameters)
    f_matrix, zeta_matrix = modal.damped_frequencies(M, C, K)
    f_fmu, lam = _frequencies(A)
    assert f_fmu == pytest.approx(f_matrix, rel=5e-3)
    assert -lam.real / np.abs(lam) == pytest.approx(zeta_matrix, rel=5e-3)
    freqs = np.array([0.5, 1.0, 1.23, 2.0, 5.0, 9.6, 12.0, 19.2, 30.0])
    body = _response(A, B, names, "body.mount.z", freqs)
    theory = modal.road_response(M, C, K, v.parameters["tire.c_t"], v.parameters["tire.d_t"], freqs)[:, 0]
    assert np.abs(body / theory - 1) == pytest.approx(np.zeros(len(freqs)), abs=5e-3)


def test_split_carrier_with_a_very_stiff_carrier_spring_is_the_two_mass_corner(paths):
    """k = 1e4 (c_aw = 1.2e9 N/m): body and wheel-hop frequencies of the SplitCarrier FMU equal
    those of the QuarterCar FMU with m_w = m_w + m_a within 0.1 % (the third mode goes to ~1 kHz)."""
    p = lev.parameters("3M", k=1e4)
    f_split, _ = _frequencies(_linear(paths, lev.vehicle("3M", k=1e4))[0])
    two = lev.parameters("2M")
    two.update({"body.m": p["body.m"], "car.m_b": p["car.m_b"], "car.m_w": p["car.m_w"] + p["car.m_a"],
                "tire.F_static": p["tire.F_static"]})
    f_two, _ = _frequencies(_linear(paths, layout.quarter_car("QuarterCar", two))[0])
    assert f_split[2] > 500.0
    assert f_split[:2] == pytest.approx(f_two, rel=1e-3)


def _wheel_hop_peak(A, B, names):
    """Largest local maximum of |body acceleration / road velocity| = |s z_b / z_r| in 6-25 Hz
    (ISO 8608 roads, w = 2, have a white velocity spectrum, so this gain shapes the body
    acceleration spectrum on a road)."""
    freqs = np.linspace(6.0, 25.0, 400)
    gain = np.abs(2j * np.pi * freqs * _response(A, B, names, "body.mount.z", freqs))
    inner = (gain[1:-1] > gain[:-2]) & (gain[1:-1] > gain[2:])
    assert inner.any(), "no wheel-hop peak in 6-25 Hz"
    k = np.argmax(np.where(inner, gain[1:-1], 0)) + 1
    return freqs[k], gain[k]


def test_lev_split_carrier_lowers_the_wheel_hop_peak_as_seed_002_fig_3(paths):
    """Seed 002 Table 1 masses, assumed springs: 3M with k = 1 lowers the wheel-hop peak of the
    body acceleration by more than 5 % (measured 12 %: 10.2 Hz 2M, 9.4 Hz 3M)."""
    f2, peak2 = _wheel_hop_peak(*_linear(paths, lev.vehicle("2M")))
    f3, peak3 = _wheel_hop_peak(*_linear(paths, lev.vehicle("3M", k=1.0)))
    assert peak3 < 0.95 * peak2, (f2, peak2, f3, peak3)
    assert f3 < f2  # the mode related to the unsprung mass moves down (seed 002: "shift the frequency")


# ----------------------------------------------------------------- vehicle body

def test_forces_through_the_centre_of_gravity_give_heave_without_pitch_or_roll(paths):
    """VehicleBody with the van's a != b and the loads scaled by 1.1 at all four mounts: heave.a
    = 0.1 g, pitch.a and roll.a below 1e-12 rad/s2; a 100 N moment pair gives the exact pitch."""
    from fmi_helpers import Instance

    p = {k.split(".", 1)[1]: v for k, v in van.parameters().items() if k.startswith("body.")}
    inst = Instance(paths["VehicleBody"], "ME", start_values=p).start()
    loads = van.parameters()
    for c in layout.CORNERS:
        inst.set(f"{c}.mount.F", 1.1 * loads[f"{c}.m_b"] * G)
    assert inst.get("heave.a") == pytest.approx(0.1 * G, rel=1e-12)
    assert abs(inst.get("pitch.a")) < 1e-12 and abs(inst.get("roll.a")) < 1e-12
    inst.set("FL.mount.F", 1.1 * loads["FL.m_b"] * G + 100.0)
    assert inst.get("pitch.a") == pytest.approx(-100.0 * p["a"] / p["I_yy"], rel=1e-12)
    assert inst.get("roll.a") == pytest.approx(100.0 * p["track.front"] / 2 / p["I_xx"], rel=1e-12)
    inst.free()


def test_four_corners_on_a_heave_road_do_not_pitch_or_roll(paths):
    """Default VehicleBody on four QuarterCars and Tires, Jacobi master at 1 ms, the same 20 mm
    bump under all four wheels: the body heaves by centimetres, pitch and roll stay below 1e-12 rad.
    (Held inputs: with first-order extrapolation the master itself currently breaks the left-right
    symmetry, FL and FR hubs differ by 2e-9 m, roll 1.7e-8 rad: reported, not a body property.)"""
    v = layout.full_vehicle("QuarterCar")
    bump = lambda tt: (0.01 * (1 - np.cos(2 * np.pi * tt)) if tt < 1 else 0.0,  # noqa: E731
                       0.02 * np.pi * np.sin(2 * np.pi * tt) if tt < 1 else 0.0)
    external = {k: (lambda tt, i=i: bump(tt)[i]) for pair in v.road_inputs.values() for i, k in enumerate(pair)}
    external = {k: (lambda tt, f=f: (f(tt), 0.0)) for k, f in external.items()}
    system = System.of({name: paths[model] for name, model in v.components.items()}, v.connections,
                       stop_time=1.5, step_size=1e-3)
    res = simulate(system, algorithm=Jacobi(1e-3, extrapolate=False),
                   record=["body.heave.z", "body.pitch.angle", "body.roll.angle"], external=external)
    assert np.max(np.abs(res["body.heave.z"])) > 0.01
    assert np.max(np.abs(res["body.pitch.angle"])) < 1e-12 and np.max(np.abs(res["body.roll.angle"])) < 1e-12


@pytest.mark.parametrize("vehicle", [van, bus])
def test_full_vehicle_starts_in_static_equilibrium(paths, vehicle):
    """The shipped van and bus (static loads from fmus.static_loads) at rest on a flat road:
    every derivative of the exported FMUs wired together is below 1e-9 (m/s2, rad/s2, m/s)."""
    v = vehicle.vehicle()
    inputs = [k for pair in v.road_inputs.values() for k in pair]
    system = MESystem(paths, v.components, v.connections, v.parameters, inputs)
    dx = system.rhs(np.zeros(system.size), np.zeros(len(inputs)))
    system.free()
    assert np.max(np.abs(dx)) < 1e-9


# ----------------------------------------------------------------- van and bus

def _fitted_frequency(tt, z, t0):
    """Frequency [Hz] of a damped cosine fitted to z(t) for t >= t0 (after the wheel-hop transient)."""
    model = lambda x, A, s, w, ph, c: A * np.exp(-s * (x - t0)) * np.cos(w * (x - t0) + ph) + c  # noqa: E731
    m = tt >= t0
    guess_w = 2 * np.pi * 1.7
    p, _ = curve_fit(model, tt[m], z[m], p0=[0.05, 1.0, guess_w, 0.0, z[-1]], maxfev=20000)
    return p[2] / (2 * np.pi)


def test_van_body_frequencies_from_a_roll_off_drop_are_the_seed_000_values():
    """Seed 000's roll-off test simulated on the declarations (scipy reference): all four wheels
    roll off a 90 mm step (20 ms cosine ramp); a damped cosine fitted to the body height above
    each axle from 0.5 s after the drop gives 1.56 +- 0.03 Hz front and 1.95 +- 0.03 Hz rear."""
    v = van.vehicle()
    t0, ramp_time, height = 0.2, 0.02, 0.09
    ramp = sp.Piecewise((0, t < t0), (-height * (1 - sp.cos(sp.pi * (t - t0) / ramp_time)) / 2, t < t0 + ramp_time),
                        (-height, True))
    external = {}
    for z_in, dz_in in v.road_inputs.values():
        external[z_in], external[dz_in] = ramp, sp.diff(ramp, t)
    ref = Monolithic({n: fmus.get(m) for n, m in v.components.items()}, v.connections, v.parameters, external)
    tt = np.arange(0.0, 3.7, 2e-3)
    sol = ref.simulate(3.7, t_eval=tt, outputs=["body.FL.mount.z", "body.RL.mount.z"], rtol=1e-8, atol=1e-10)
    front = _fitted_frequency(tt, sol.outputs["body.FL.mount.z"], t0 + 0.5)
    rear = _fitted_frequency(tt, sol.outputs["body.RL.mount.z"], t0 + 0.5)
    assert front == pytest.approx(1.56, abs=0.03) and rear == pytest.approx(1.95, abs=0.03), (front, rear)


def test_bus_modal_frequencies_match_seed_001_within_the_7dof_model(paths):
    """Undamped modes (seed 001's real eigenvalue analysis: dampers and tire damping off) of the
    exported bus: every frequency equals the numpy 7-DOF matrices within 0.1 %; roll and the rear
    and front in-phase wheel hop equal seed 001's 2.37, 9.77, 11.44 Hz within 0.5 % (fitted), while
    bounce and pitch are those of a bus of plausible mass on the seed's leaf rates, below the
    seed's 2.85 and 4.99 Hz (1.73 and 1.63 Hz; fmus/vehicles/bus.py says why).  The anti-phase
    wheel hops (10.99, 13.75 Hz) have no counterpart in the seed's solid-axle model."""
    v = bus.vehicle()
    off = {k: 0.0 for k in v.parameters if ".damper." in k and ".d_" in k}
    off.update({f"{c}.d_bw": 0.0 for c in layout.CORNERS})
    off.update({f"{c}_tire.d_t": 0.0 for c in layout.CORNERS})
    A, _, _ = _linear(paths, v, off)
    lam = np.linalg.eigvals(A)
    f_fmu = np.sort(np.abs(lam[lam.imag > 1e-3].imag)) / (2 * np.pi)
    p = bus.parameters()
    corners = {c: modal.Corner(p[f"{c}.leaf.rate"], 0.0, p[f"{c}.m_w"], p[f"{c}_tire.c_t"]) for c in layout.CORNERS}
    M, _, K = modal.full_vehicle(p["body.m"], p["body.I_xx"], p["body.I_yy"], p["body.a"], p["body.b"],
                                 p["body.track.front"], p["body.track.rear"], corners,
                                 bus.arb_rate("front"), bus.arb_rate("rear"))
    f_matrix, shapes = modal.natural_frequencies(M, K)
    assert f_fmu == pytest.approx(f_matrix, rel=1e-3)
    names = modal.mode_names(M, shapes)
    first = {}
    for f, name in zip(f_matrix, names):
        first.setdefault({"FL": "front hop", "FR": "front hop", "RL": "rear hop", "RR": "rear hop"}.get(name, name), f)
    for mode in bus.FITTED_MODES:
        assert first[mode] == pytest.approx(bus.SEED["modes"][mode], rel=5e-3), mode
    # bounce: the sprung mass on the series spring-tire rates of its corners (a rigid-body estimate)
    k = sum(p[f"{c}.leaf.rate"] * p[f"{c}_tire.c_t"] / (p[f"{c}.leaf.rate"] + p[f"{c}_tire.c_t"])
            for c in layout.CORNERS)
    assert first["heave"] == pytest.approx(np.sqrt(k / p["body.m"]) / (2 * np.pi), rel=0.05)
    assert first["heave"] < bus.SEED["modes"]["heave"] and first["pitch"] < bus.SEED["modes"]["pitch"]


# ----------------------------------------------------------------- leaf springs

@pytest.mark.parametrize("geometry, rate, travel", [
    ("front", van.FRONT_LEAF_RATE, van.SEED["front_stops"]),
    ("rear", None, van.SEED["rear_stops"])])
def test_equivalent_coil_spring_reproduces_seed_000_stiffness_check(geometry, rate, travel):
    """Seed 000's check on the van's assumed front-view geometry: the wheel rate of the leaf
    suspension and of its equivalent coil-spring suspension are each computed by virtual work
    over the bump-stop travel (k_wheel = k delta'^2 + F delta'', the element compression delta(s)
    from the arc of the lower arm or the axle's translation, preload carrying the corner);
    the error k_coil(s) / k_leaf(s) - 1 is < 0.5 % at design (here 0 by construction) and
    < 4 % over the whole travel (front 2.2 %, rear -0.9 %; seed 000: 0.41 %/-3.34 % front)."""
    g = van.FRONT_GEOMETRY if geometry == "front" else van.REAR_GEOMETRY
    if rate is None:
        leaf = van.ASSUMED["rear_leaf"]
        rate = leaf_spring.parabolic_rate(leaf["E"], leaf["n"], leaf["width"], van.REAR_LEAF_THICKNESS, leaf["span"],
                                          leaf["clamp"], leaf["clamp_factor"])
    res = leaf_spring.equivalent_rate(rate, g, travel)
    assert abs(res.design_error) < 5e-3 and abs(res.max_error) < 0.04
    assert abs(res.max_error) > 1e-3  # the geometries really differ: the check is not trivially zero
    assert res.spring_wheel_rate[np.argmin(np.abs(res.travel))] == pytest.approx(
        res.leaf_wheel_rate[np.argmin(np.abs(res.travel))], rel=1e-6)


def test_parabolic_leaf_rate_equals_integrated_beam_deflection():
    """k = 2 E n b t0^3 / l^3 against the numerically integrated deflection of one half-leaf, a
    cantilever of length l/2 with thickness t0 sqrt(x / (l/2)) and end load W/2 (within 0.1 %)."""
    E, n, b, t0, span = 206e9, 3, 0.08, 0.02, 1.2
    L = span / 2
    x = np.linspace(1e-9, L, 200001)
    inertia = b * (t0 * np.sqrt(x / L)) ** 3 / 12
    P = 0.5  # half of a unit centre load
    deflection = np.trapezoid(P * x * x / (E * n * inertia), x)  # unit-load method, M = P x
    assert leaf_spring.parabolic_rate(E, n, b, t0, span) == pytest.approx(1.0 / deflection, rel=1e-3)


def test_leaf_equivalent_fmu_computes_the_same_rates_as_the_python_formulas(paths):
    from fmi_helpers import Instance

    cases = [({"leaf.type": 1}, leaf_spring.parabolic_rate(206e9, 2, 0.07, 0.0185, 1.4, 0.1, 0.5)),
             ({"leaf.type": 2, "leaf.n": 7, "leaf.n_full": 2, "leaf.thickness": 0.008},
              leaf_spring.multi_leaf_rate(206e9, 7, 2, 0.07, 0.008, 1.4, 0.1, 0.5)),
             ({"leaf.rate": 278e3, "leaf.motion_ratio": 0.8, "leaf.angle": 0.2}, 278e3)]
    for start, rate in cases:
        inst = Instance(paths["LeafEquivalent"], "CS", start_values=start).start()
        assert inst.get("leaf.rate_used") == pytest.approx(rate, rel=1e-12)
        ratio, angle = start.get("leaf.motion_ratio", 1.0), start.get("leaf.angle", 0.0)
        assert inst.get("wheel_rate") == pytest.approx(rate * ratio**2 * np.cos(angle) ** 2, rel=1e-12)
        inst.free()


def test_cli_leaf_prints_the_check_and_passes(capsys):
    from orchestrator.cli import main

    assert main(["leaf", "van-front"]) == 0
    out = capsys.readouterr().out
    assert "within seed 000's limits" in out and "equivalent coil spring" in out
