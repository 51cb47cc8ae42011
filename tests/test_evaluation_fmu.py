"""Evaluation FMUs as FMUs: validation, Model Exchange, FMU state, refused input and parameters."""

import math

import numpy as np
import pytest
from evaluation_support import drive
from fmi_helpers import Instance
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu
from shared_fmus import fmu

from cosim.errors import FMUError
from fmus.evaluation_filters import W_E, analog_magnitude


@pytest.mark.parametrize("name", ["EvaluationQuarter", "EvaluationVehicle"])
def test_validates(name):
    assert validate_fmu(str(fmu(name))) == []


def test_model_exchange_matches_co_simulation():
    path = fmu("EvaluationQuarter")
    h, t_end = 1e-3, 6.0
    t = np.arange(int(round(t_end / h)) + 1) * h
    signal = np.array(list(zip(t, np.sin(2 * np.pi * 5.0 * t))), dtype=[("time", float), ("body.a", float)])
    me = simulate_fmu(str(path), fmi_type="ModelExchange", stop_time=t_end, output_interval=h, input=signal,
                      start_values={"t_settle": 2.0}, output=["body.weighted_rms", "body.rms"])
    cs = drive(path, {"body.a": lambda t: np.sin(2 * np.pi * 5.0 * t)}, t_end, h, {"t_settle": 2.0},
               read=["body.weighted_rms", "body.rms"])
    # ME updates at the end of each integrator step (here the 1 ms output grid), CS at the start:
    # the same samples up to the first and last one
    assert me["body.rms"][-1] == pytest.approx(1 / math.sqrt(2), rel=5e-3)
    assert me["body.weighted_rms"][-1] == pytest.approx(cs["body.weighted_rms"], rel=5e-3)


def test_fmu_state_restores_the_criteria():
    inst = Instance(fmu("EvaluationQuarter"), "CS").start()
    h = 1e-3
    for k in range(500):
        inst.set("body.a", math.sin(2 * math.pi * 3.0 * k * h))
        inst.fmu.doStep(k * h, h)
    state = inst.fmu.getFMUState()
    saved = [inst.get(n) for n in ("body.weighted_rms", "body.mtvv", "body.vdv", "evaluation.duration")]
    for k in range(500, 700):
        inst.set("body.a", 5.0)
        inst.fmu.doStep(k * h, h)
    inst.fmu.setFMUState(state)
    assert [inst.get(n) for n in ("body.weighted_rms", "body.mtvv", "body.vdv", "evaluation.duration")] == saved
    inst.fmu.freeFMUState(state)
    inst.free()


def test_nan_input_is_refused_with_a_message():
    inst = Instance(fmu("EvaluationQuarter"), "CS").start()
    with pytest.raises(FMUError):
        inst.set("body.a", float("nan"))
    assert "body.a" in inst.log
    inst.free()


@pytest.mark.parametrize("window", ["running_rms.tau", "K.window"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_non_positive_window_is_refused_with_a_message(window, value):
    inst = Instance(fmu("EvaluationQuarter"), "CS")
    with pytest.raises(FMUError):
        inst.set(window, value)
        inst.start()
    assert window in inst.log
    inst.free()


def test_vehicle_pitch_roll_and_combined_value():
    amp_p, amp_r, f = 2.0, 3.0, 1.0
    out = drive(fmu("EvaluationVehicle"),
                {"pitch.a": lambda t: amp_p * np.sin(2 * np.pi * f * t), "roll.a": lambda t: amp_r * np.cos(2 * np.pi * f * t),
                 "driver.a": lambda t: np.sin(2 * np.pi * 5.0 * t)},
                t_end=10.0, start_values={"t_settle": 4.0},
                read=["pitch.rms", "roll.rms", "pitch.weighted_rms", "roll.weighted_rms", "driver.weighted_rms",
                      "comfort.total", "FL.tire.dynamic.rms", "tire.dynamic_rms"])
    assert out["pitch.rms"] == pytest.approx(amp_p / math.sqrt(2), rel=5e-3)
    assert out["roll.rms"] == pytest.approx(amp_r / math.sqrt(2), rel=5e-3)
    # ISO 2631-1 8.2: seat-surface comfort factors 0.63 m/rad (roll), 0.4 m/rad (pitch), 1 (z)
    total = math.sqrt(out["driver.weighted_rms"] ** 2 + (0.63 * out["roll.weighted_rms"]) ** 2
                      + (0.4 * out["pitch.weighted_rms"]) ** 2)
    assert out["comfort.total"] == pytest.approx(total, rel=1e-9)
    # rotational weighting W_e (a-v transition at 1 Hz): 0.880 at 1 Hz in the analog chain
    assert out["pitch.weighted_rms"] / out["pitch.rms"] == pytest.approx(float(analog_magnitude(W_E, 1.0)), rel=5e-3)
    assert out["FL.tire.dynamic.rms"] == pytest.approx(0.0, abs=1e-6) and out["tire.dynamic_rms"] < 1e-6
