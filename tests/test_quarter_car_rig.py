"""QuarterBody + QuarterCar + Tire against the analytic two-mass transfer function and
against the monolithic scipy reference of the same declarations."""

import numpy as np
import pytest
import sympy as sp
from rig import MERig, analytic_body_acceleration, cs_jacobi

import fmus
from cosim.modeling.reference import Monolithic
from orchestrator.studies.quarter_car import default_parameters as default_params
from orchestrator.studies.quarter_car import fitted_amplitude

AMP = 0.005  # road amplitude [m]: small enough that the tire never lifts and no stop is hit


@pytest.mark.parametrize("freq", [0.5, 1.0, 1.2, 3.0, 10.0, 15.0])
def test_body_acceleration_matches_two_mass_transfer_function(core_fmus, freq):
    w = 2 * np.pi * freq
    rig = MERig(core_fmus, lambda t: (AMP * np.sin(w * t), AMP * w * np.cos(w * t)))
    # the slowest mode (body, zeta ~0.28 at 1.07 Hz) decays by e^-20 in 10 s
    settle, periods = 10.0, max(4, int(np.ceil(2.0 * freq)))
    t_end = settle + periods / freq
    t_eval = np.linspace(settle, t_end, 40 * periods + 1)
    t, _, acc = rig.simulate(t_end, t_eval)
    rig.free()
    measured = fitted_amplitude(t, acc, freq)
    expected = analytic_body_acceleration(freq, AMP, default_params()) * (-1j)  # sin input
    assert abs(measured) == pytest.approx(abs(expected), rel=5e-3)
    assert np.angle(measured / expected) == pytest.approx(0.0, abs=5e-3)


def reference_rig(external):
    return Monolithic(
        {"body": fmus.get("QuarterBody"), "car": fmus.get("QuarterCar"), "tire": fmus.get("Tire")},
        [("body.mount.z", "car.mount.z"), ("body.mount.v", "car.mount.v"), ("car.mount.F", "body.mount.F"),
         ("car.hub.z", "tire.hub.z"), ("car.hub.v", "tire.hub.v"), ("tire.tire.F", "car.tire.F")],
        external=external,
    )


def bump_road():
    """A 40 mm half-cosine bump 0.3 s long starting at 0.2 s, then a 3 Hz sine of 5 mm."""
    t = sp.Symbol("t", real=True)
    bump = sp.Piecewise((0.02 * (1 - sp.cos(2 * sp.pi * (t - 0.2) / 0.3)), (t > 0.2) & (t < 0.5)), (0, True))
    sine = sp.Piecewise((0.005 * sp.sin(2 * sp.pi * 3 * (t - 0.8)), t > 0.8), (0, True))
    z = bump + sine
    fz = sp.lambdify(t, [z, sp.diff(z, t), sp.diff(z, t, 2)], "numpy")
    return {"tire.road.z": z, "tire.road.dz": sp.diff(z, t)}, (lambda tt: tuple(float(v) for v in fz(tt)))


def test_cosimulation_rig_follows_monolithic_reference(core_fmus):
    external, road = bump_road()
    h, t_end = 1e-3, 2.0
    ts, xs, acc = cs_jacobi(core_fmus, road, t_end, h)
    ref = reference_rig(external).simulate(t_end, t_eval=ts, outputs=["body.body.a"], rtol=1e-10, atol=1e-13)
    names = ["body.mount.z", "body.mount.v", "car.hub.z", "car.hub.v"]
    for k, name in enumerate(names):
        scale = np.max(np.abs(ref.states[name]))
        err = np.max(np.abs(xs[:, k] - ref.states[name])) / scale
        # Jacobi with first-order extrapolation at 1 ms: measured 2e-5 (body z) to 8e-4 (hub v)
        assert err < 2e-3, f"{name}: max error {err:.2e} of its peak"
    rms_ref = np.sqrt(np.mean(ref.outputs["body.body.a"] ** 2))
    rms_cs = np.sqrt(np.mean(acc**2))
    assert rms_cs == pytest.approx(rms_ref, rel=1e-4)  # measured 1.4e-5


def test_model_exchange_rig_equals_reference_to_integration_tolerance(core_fmus):
    external, road = bump_road()
    t_eval = np.linspace(0.0, 1.5, 301)
    rig = MERig(core_fmus, lambda t: road(t)[:2])
    t, y, acc = rig.simulate(1.5, t_eval, rtol=1e-10, atol=1e-13)
    rig.free()
    ref = reference_rig(external).simulate(1.5, t_eval=t_eval, outputs=["body.body.a"])
    for k, name in enumerate(["body.mount.z", "body.mount.v", "car.hub.z", "car.hub.v"]):
        scale = np.max(np.abs(ref.states[name]))
        assert np.max(np.abs(y[k] - ref.states[name])) / scale < 1e-6, name
    assert np.max(np.abs(acc - ref.outputs["body.body.a"])) / np.max(np.abs(acc)) < 1e-6
