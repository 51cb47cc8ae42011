"""Discrete-time states: d[n+1] = f(d[n], u[n], x[n], h) once per Co-Simulation step
(after each completed integrator step in Model Exchange)."""

import math

import pytest
import sympy as sp
from fmi_helpers import Instance
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from cosim import DeclarationError, Model, export

TAU = 0.05


def lowpass():
    m = Model("Lowpass", "exactly discretized first-order low-pass, step counter and clock")
    tau = m.parameter("tau", TAU, unit="s", min=1e-6, description="time constant")
    u = m.input("u", description="signal")
    y = m.discrete("y", output=True, description="filtered signal")
    n = m.discrete("n", output=True, description="number of steps taken")
    clock = m.discrete("clock", unit="s", output=True, description="sum of step sizes")
    a = sp.exp(-m.step / tau)
    m.update(y, a * y + (1 - a) * u)
    m.update(n, n + 1)
    m.update(clock, clock + m.step)
    m.output("y2", 2 * y, description="twice the filtered signal")
    return m


@pytest.fixture(scope="module")
def lowpass_fmu(tmp_path_factory):
    return export(lowpass(), tmp_path_factory.mktemp("discrete")).path


def test_validates(lowpass_fmu):
    assert validate_fmu(str(lowpass_fmu)) == []


def test_exact_discretization_matches_the_step_response_at_every_sample(lowpass_fmu):
    inst = Instance(lowpass_fmu, "CS").start()
    inst.set("u", 1.0)
    h = 1e-3
    for k in range(200):
        inst.fmu.doStep(k * h, h)
        t = (k + 1) * h
        assert inst.get("y") == pytest.approx(1 - math.exp(-t / TAU), rel=1e-12, abs=1e-15)
    assert inst.get("n") == 200.0
    assert inst.get("clock") == pytest.approx(0.2, rel=1e-12)
    assert inst.get("y2") == pytest.approx(2 * inst.get("y"), rel=1e-15)
    inst.free()


def test_update_uses_the_input_at_the_start_of_the_step(lowpass_fmu):
    inst = Instance(lowpass_fmu, "CS").start()
    inst.set("u", 1.0)
    inst.fmu.doStep(0.0, 0.01)
    inst.set("u", 100.0)  # set for the next step; y still reflects the first step only
    assert inst.get("y") == pytest.approx(1 - math.exp(-0.01 / TAU), rel=1e-12)
    inst.free()


def test_fmu_state_restores_discrete_states(lowpass_fmu):
    inst = Instance(lowpass_fmu, "CS").start()
    inst.set("u", 1.0)
    inst.fmu.doStep(0.0, 0.01)
    state = inst.fmu.getFMUState()
    y1 = inst.get("y")
    inst.fmu.doStep(0.01, 0.01)
    inst.fmu.setFMUState(state)
    assert inst.get("y") == y1 and inst.get("n") == 1.0
    inst.fmu.freeFMUState(state)
    inst.free()


def test_model_exchange_updates_after_each_integrator_step(lowpass_fmu):
    res = simulate_fmu(str(lowpass_fmu), fmi_type="ModelExchange", stop_time=0.5, output_interval=0.01,
                       start_values={"u": 1.0}, output=["clock", "n", "y"])
    assert res["n"][-1] > 1
    assert res["clock"][-1] == pytest.approx(0.5, rel=1e-9)
    # exact discretization holds for any step sequence with u constant
    assert res["y"][-1] == pytest.approx(1 - math.exp(-0.5 / TAU), rel=1e-9)


def test_step_size_outside_a_discrete_update_is_refused():
    m = Model("Bad")
    x = m.input("x")
    m.output("y", x * m.step)
    with pytest.raises(DeclarationError, match=r"'y' uses the step size, which only discrete updates may use"):
        m.check()


def test_discrete_state_without_update_is_refused():
    m = Model("Bad")
    m.discrete("d", output=True)
    with pytest.raises(DeclarationError, match=r"discrete state 'd' has no update equation"):
        m.check()


def test_step_constants_follow_the_step_size_and_the_parameters(lowpass_fmu):
    # exp(-h/tau) is computed once per step size and parameter set, not every step: a new
    # step size, a reset with another tau and a restored FMU state must each give the
    # exact step response again
    inst = Instance(lowpass_fmu, "CS").start()
    inst.set("u", 1.0)
    inst.fmu.doStep(0.0, 1e-3)
    inst.fmu.doStep(1e-3, 4e-3)  # another h: 1 - e^{-h1/tau} e^{-h2/tau}
    assert inst.get("y") == pytest.approx(1 - math.exp(-5e-3 / TAU), rel=1e-12)
    saved = inst.fmu.getFMUstate()
    inst.fmu.doStep(5e-3, 5e-3)
    inst.fmu.setFMUstate(saved)
    inst.fmu.doStep(5e-3, 5e-3)
    assert inst.get("y") == pytest.approx(1 - math.exp(-10e-3 / TAU), rel=1e-12)
    inst.fmu.freeFMUstate(saved)
    inst.fmu.reset()
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    inst.set("tau", 2 * TAU)
    inst.fmu.exitInitializationMode()
    inst.set("u", 1.0)
    inst.fmu.doStep(0.0, 1e-3)
    assert inst.get("y") == pytest.approx(1 - math.exp(-1e-3 / (2 * TAU)), rel=1e-12)
    inst.free()


def test_a_discrete_state_that_overflows_fails_the_step_naming_it(tmp_path):
    m = Model("Grower", "a discrete state multiplied by a gain every step")
    gain = m.parameter("gain", 10.0, min=0.0, max=1e300, description="factor per step")
    other = m.discrete("other", output=True, description="stays at its start value")
    d = m.discrete("d", output=True, start=1.0, description="grows by the gain every step")
    m.update(other, other)
    m.update(d, gain * d)
    inst = Instance(export(m, tmp_path).path, "CS", start_values={"gain": 1e200}).start()
    inst.fmu.doStep(0.0, 1e-3)  # 1e200: finite
    assert inst.get("d") == 1e200
    with pytest.raises(FMICallException):
        inst.fmu.doStep(1e-3, 1e-3)  # 1e400 overflows: an error status, not a state of inf
    assert "discrete state 'd' is infinite at t = " in inst.log
    inst.free()
